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

use std::hint::black_box;
use std::time::Instant;

use handd::estimation::localize::live::{JointNoise, LiveLocalizer, LiveOptions};
use handd::estimation::localize::synth::PadPress;
use handd::estimation::model::HandModel;
use nalgebra::{UnitQuaternion, Vector3};

const ROUNDS: usize = 15;

fn main() {
    let model = HandModel::default_sdm();
    let finger = &model.fingers[0];
    let press = PadPress::new(finger, 1, [0.4, 0.6, 0.5, 0.3, 0.5]);
    let base = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.8));
    let c = Vector3::new(0.3, 0.0, 0.1);
    let mut readings = press
        .readings(finger, &c, &base, 5f64.to_radians(), 2000)
        .expect("equilibrium");
    // The bench's noise: uniform, 0.3° RMS (xorshift, fixed seed).
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for r in &mut readings {
        for th in &mut r.joints {
            for k in 0..3 {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                let u = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                th[k] += u * 0.3f64.to_radians() * 12f64.sqrt();
            }
        }
    }
    let opts = LiveOptions {
        forgetting: LiveOptions::forgetting_for(1.0, 1000.0),
        ..LiveOptions::default()
    };
    let sigma = 0.3f64.to_radians();
    let calibrated = |blind: [f64; 3]| {
        vec![
            JointNoise {
                white: [sigma; 3],
                systematic: [sigma; 3],
                blind,
            };
            2
        ]
    };
    let models = [
        (
            "pipeline's model",
            calibrated(JointNoise::blind_from_error(&[sigma; 3])),
        ),
        ("without the blind combination", calibrated([0.0; 3])),
        ("white noise alone", vec![JointNoise::white(sigma); 2]),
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
