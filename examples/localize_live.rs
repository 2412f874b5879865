//! Accuracy of contact localisation from a rocking motion, beside the
//! paper's 2- and 3-reading method, on the same synthetic contacts.
//!
//! Per case: a press on one pad of the default finger at a random point
//! (0.05–0.3 N, a tangential part up to 0.3 of it), the hand at a random
//! orientation, rocked ±5° about two axes perpendicular to the pad normal
//! about the contact ([`PadPress`]), 0.3° Gaussian noise on every
//! deflection component. Compared on the same contacts:
//!
//! - `POST /v1/compute/localize` (the same function) with the 200 readings
//!   of one rocking cycle: the recursive method, every face;
//! - the live localiser's point after the same 200 readings in one pass (what
//!   the stream shows);
//! - the paper's method: 2 readings (rest, +5° about the first axis) and 3
//!   (and +5° about the second), exhaustive search, every face or the pads.
//!
//! Printed per pad: median and 90th percentile of the best point's error,
//! the share of cases with a consistent best, the share of errors within
//! twice the reported 1-σ radius, and the time per localisation.
//!
//! Run: `cargo run --release --example localize_live [cases] [seed]`.

use std::time::Instant;

use handd::compute::{LocalizeRequest, ReadingIn, localize as compute_localize};
use handd::estimation::geometry::{Pose, to_array};
use handd::estimation::localize::live::{JointNoise, LiveLocalizer, LiveOptions};
use handd::estimation::localize::synth::{PadPress, rocking_rotation};
use handd::estimation::localize::{ANGLE_NOISE, LocalizeOptions, Reading, localize};
use handd::estimation::model::{FaceRef, HandModel};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// SplitMix64 with Box–Muller normals.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    fn rotation(&mut self) -> UnitQuaternion<f64> {
        let q = Quaternion::new(self.normal(), self.normal(), self.normal(), self.normal());
        UnitQuaternion::from_quaternion(q)
    }
}

/// Errors (m, infinite when no consistent best), coverage hits, times (s).
#[derive(Default)]
struct Tally {
    errors: Vec<f64>,
    covered: usize,
    with_radius: usize,
    times: Vec<f64>,
}

impl Tally {
    fn add(&mut self, err: Option<f64>, radius: Option<f64>, time: f64) {
        self.errors.push(err.unwrap_or(f64::INFINITY));
        if let (Some(e), Some(r)) = (err, radius) {
            self.with_radius += 1;
            self.covered += usize::from(e <= 2.0 * r);
        }
        self.times.push(time);
    }

    fn row(&mut self, label: &str, pad: &str) {
        self.errors.sort_by(f64::total_cmp);
        self.times.sort_by(f64::total_cmp);
        let n = self.errors.len();
        let pct = |p: f64| self.errors[((n - 1) as f64 * p).round() as usize] * 1e3;
        let found = self.errors.iter().filter(|e| e.is_finite()).count();
        let coverage = if self.with_radius > 0 {
            format!(
                "{:5.1} %",
                100.0 * self.covered as f64 / self.with_radius as f64
            )
        } else {
            "    —  ".into()
        };
        println!(
            "| {label:<36} | {pad:<8} | {:8.2} | {:8.2} | {:5.1} % | {coverage} | {:8.1} |",
            pct(0.5),
            pct(0.9),
            100.0 * found as f64 / n as f64,
            self.times[n / 2] * 1e6,
        );
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let cases: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let seed: u64 = args
        .next()
        .and_then(|a| a.parse().ok())
        .unwrap_or(20_261_217);
    let model = HandModel::default_sdm();
    let finger = &model.fingers[0];
    let pads: Vec<FaceRef> = (0..finger.links.len())
        .map(|link| FaceRef {
            link,
            face: finger.links[link].pad,
        })
        .collect();
    let amplitude = 5f64.to_radians();
    let noise = ANGLE_NOISE;
    println!(
        "{cases} cases per pad, 0.3° Gaussian noise on every deflection component, \
         rocking ±5° about two axes (seed {seed})\n"
    );
    println!(
        "| method | pad | median mm | p90 mm | best found | within 2σ | µs per localisation |"
    );
    println!("|---|---|---|---|---|---|---|");
    for link in 0..finger.links.len() {
        let pad = finger.links[link].name.clone();
        let mut rng = Rng(seed ^ (link as u64) << 32);
        let mut recursive = Tally::default();
        let mut live = Tally::default();
        let mut paper = [
            Tally::default(),
            Tally::default(),
            Tally::default(),
            Tally::default(),
        ];
        for _ in 0..cases {
            let press = PadPress::new(finger, link, [(); 5].map(|_| rng.uniform()));
            let base = rng.rotation();
            let c = Vector3::from_fn(|_, _| rng.uniform() * 0.6 - 0.3);
            let mut readings = press
                .readings(finger, &c, &base, amplitude, 200)
                .expect("equilibrium");
            let mut paper_readings: Vec<Reading> = [
                base,
                rocking_rotation(&base, press.axes, amplitude, 0.25),
                rocking_rotation(&base, [press.axes[1], press.axes[0]], amplitude, 0.25),
            ]
            .iter()
            .map(|rot| {
                handd::estimation::localize::synth::contact_reading(
                    finger,
                    link,
                    &press.q,
                    &c,
                    rot,
                    &(rot * press.force_hand),
                )
                .expect("equilibrium")
            })
            .collect();
            for r in readings.iter_mut().chain(paper_readings.iter_mut()) {
                for th in &mut r.joints {
                    for k in 0..3 {
                        th[k] += noise * rng.normal();
                    }
                }
            }
            // The compute endpoint on the recording.
            let req = LocalizeRequest {
                finger: 0,
                readings: readings
                    .iter()
                    .map(|r| ReadingIn {
                        hand_pose: Pose::from_isometry(&r.hand),
                        joints: r.joints.iter().map(to_array).collect(),
                    })
                    .collect(),
                faces: None,
                min_angle: None,
                extent_tolerance: None,
                angle_tolerance: None,
                max_candidates: Some(1),
                method: None,
                angle_noise: None,
                model: None,
            };
            let start = Instant::now();
            let answer = compute_localize(&req, &model).expect("valid request");
            let time = start.elapsed().as_secs_f64();
            let best = answer.best.map(|b| &answer.candidates[b]);
            recursive.add(
                best.map(|b| (Vector3::from(b.point) - c).norm()),
                best.and_then(|b| b.uncertainty_m),
                time,
            );
            // The live localiser, one pass, as the stream has it.
            let start = Instant::now();
            let mut loc = LiveLocalizer::new(finger, None, LiveOptions::default())
                .expect("a two-link finger");
            let jn = vec![JointNoise::white(noise); finger.links.len()];
            let mut status = None;
            for r in &readings {
                status = Some(loc.update(finger, r, &jn));
            }
            let time = start.elapsed().as_secs_f64() / readings.len() as f64;
            let fix = status.and_then(|s| s.best);
            live.add(
                fix.map(|f| (f.point - c).norm()),
                fix.map(|f| f.uncertainty),
                time,
            );
            // The paper's method.
            let opts = LocalizeOptions::default();
            for (k, (n, faces)) in [
                (2, None),
                (2, Some(&pads[..])),
                (3, None),
                (3, Some(&pads[..])),
            ]
            .into_iter()
            .enumerate()
            {
                let start = Instant::now();
                let loc = localize(finger, &paper_readings[..n], faces, &opts).expect("valid");
                let time = start.elapsed().as_secs_f64();
                let best = loc.best.map(|b| &loc.candidates[b]);
                paper[k].add(
                    best.map(|b| (Vector3::from(b.point) - c).norm()),
                    best.and_then(|b| b.uncertainty_m),
                    time,
                );
            }
        }
        recursive.row("compute/localize, 200 readings, all faces", &pad);
        live.row("live localiser, 200 readings (per reading)", &pad);
        let labels = [
            "paper, 2 readings, all faces",
            "paper, 2 readings, pads",
            "paper, 3 readings, all faces",
            "paper, 3 readings, pads",
        ];
        for (t, label) in paper.iter_mut().zip(labels) {
            t.row(label, &pad);
        }
    }
}
