//! The live localiser's cost per reading under three noise models, timed
//! interleaved so that a noisy machine slows all three alike: the model the
//! pipeline gives a calibrated joint (white noise, calibration error, the
//! blind combination of two sensors), the same without the blind
//! combination, and white noise alone. The readings are those of the
//! `pipeline` bench (a distal-pad press rocked ±5°, 0.3° noise, 2000
//! readings, 1 s memory); each model runs them 15 times, and the fastest
//! round of each is printed. The budget is 4 fingers at 1 kHz within a
//! quarter of a core: 62.5 µs a reading.
//!
//!     cargo run --release --example live_cost

#[path = "../benches/common/live_press.rs"]
mod live_press;

use std::hint::black_box;
use std::time::Instant;

use handd::estimation::localize::live::LiveLocalizer;
use handd::estimation::model::HandModel;

const ROUNDS: usize = 15;

fn main() {
    let model = HandModel::default_sdm();
    let finger = &model.fingers[0];
    let readings = live_press::readings(finger);
    let opts = live_press::options();
    let models = [
        ("pipeline's model", live_press::calibrated(true)),
        (
            "without the blind combination",
            live_press::calibrated(false),
        ),
        ("white noise alone", live_press::white()),
    ];
    let mut best = [f64::INFINITY; 3];
    for _ in 0..ROUNDS {
        for ((_, noise), best) in models.iter().zip(best.iter_mut()) {
            let mut loc = LiveLocalizer::new(finger, None, opts).expect("localiser");
            let t = Instant::now();
            for r in &readings {
                black_box(loc.update(finger, black_box(r), noise));
            }
            *best = best.min(t.elapsed().as_secs_f64() / readings.len() as f64);
        }
    }
    for ((name, _), best) in models.iter().zip(best) {
        println!(
            "{name}: {:.1} µs per reading, 4 fingers at 1 kHz = {:.1} % of a core",
            best * 1e6,
            best * 4000.0 * 100.0
        );
    }
}
