//! Accuracy study of contact localisation (paper §4) on synthetic data.
//!
//! 1000 seeded random cases per configuration: a contact on the distal pad
//! of the default finger at one fixed object point, a force of 0.05–0.3 N
//! pressing into the pad (friction up to μ = 0.3), the hand approaching at a
//! random orientation and then tilted by 5–10° about random axes
//! perpendicular to the pad normal for each further reading; the contact rolls by up to ±1 mm on the pad between
//! readings. Every deflection component gets 0.3° Gaussian noise. Printed:
//! median and 90th percentile of the best point's error, the fraction of
//! cases with a consistent best, the fraction whose best is the pad, and
//! the time per localisation (median over batches, this machine).
//!
//! Run: `cargo run --release --example localize_accuracy [cases] [seed]`.

use std::time::Instant;

use handd::estimation::force::equilibrium_deflections;
use handd::estimation::kinematics::forward;
use handd::estimation::localize::{LocalizeOptions, Reading, localize};
use handd::estimation::model::{Face, FaceRef, Finger, default_finger};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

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

    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    fn unit_vector(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(self.normal(), self.normal(), self.normal());
            if v.norm() > 1e-6 {
                return v.normalize();
            }
        }
    }

    fn rotation(&mut self) -> UnitQuaternion<f64> {
        let q = Quaternion::new(self.normal(), self.normal(), self.normal(), self.normal());
        UnitQuaternion::from_quaternion(q)
    }
}

fn equilibrium(
    finger: &Finger,
    hand: &Isometry3<f64>,
    link: usize,
    c: &Vector3<f64>,
    f: &Vector3<f64>,
) -> Vec<Vector3<f64>> {
    equilibrium_deflections(finger, hand, link, c, f).expect("a valid finger and link")
}

/// One random case: the readings and the true object point.
fn case(rng: &mut Rng, finger: &Finger, n: usize, noise: f64) -> (Vec<Reading>, Vector3<f64>) {
    let base = rng.rotation();
    let object = Vector3::new(
        rng.range(-0.3, 0.3),
        rng.range(-0.3, 0.3),
        rng.range(0.0, 0.4),
    );
    let at = Vector3::new(rng.range(0.005, 0.040), rng.range(-0.007, 0.007), -0.007);
    // Into the distal pad at rest (outward normal (−0.5, 0, −0.866) in the
    // hand frame), tangential part up to 0.3 of the normal part.
    let normal = Vector3::new(0.5, 0.0, 0.866);
    let t1 = Vector3::y();
    let t2 = normal.cross(&t1);
    let (mu, phi) = (
        0.3 * rng.uniform().sqrt(),
        rng.range(0.0, std::f64::consts::TAU),
    );
    let dir = (normal + (t1 * phi.cos() + t2 * phi.sin()) * mu).normalize();
    let mag = rng.range(0.05, 0.3);
    let normal = normal.normalize();
    let readings = (0..n)
        .map(|i| {
            let rot = if i == 0 {
                base
            } else {
                // A tilt of the approach direction: about an axis
                // perpendicular to the pad normal (a turn about the normal
                // itself would leave the pad plane unchanged).
                let angle = rng.range(5.0, 10.0).to_radians();
                let axis = normal.cross(&rng.unit_vector()).normalize();
                base * UnitQuaternion::from_scaled_axis(axis * angle)
            };
            let roll = Vector3::new(rng.range(-1e-3, 1e-3), rng.range(-1e-3, 1e-3), 0.0);
            let c = at + if i == 0 { Vector3::zeros() } else { roll };
            let force = base * dir * (mag * rng.range(0.9, 1.1));
            let hand = Isometry3::from_parts(Translation3::identity(), rot);
            let mut joints = equilibrium(finger, &hand, 1, &c, &force);
            let pose = forward(finger, &hand, &joints).expect("joint count");
            let shift = object - pose.to_world(1, &c);
            for th in &mut joints {
                for k in 0..3 {
                    th[k] += noise * rng.normal();
                }
            }
            Reading {
                hand: Isometry3::from_parts(Translation3::from(shift), rot),
                joints,
                tendon: Vec::new(),
            }
        })
        .collect();
    (readings, object)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

struct Study<'a> {
    label: &'a str,
    readings: usize,
    faces: Option<&'a [FaceRef]>,
    noise: f64,
}

fn run(finger: &Finger, study: &Study, cases: usize, seed: u64) {
    let mut rng = Rng(seed);
    let opts = LocalizeOptions::default();
    let (mut errors, mut consistent, mut on_pad) = (Vec::new(), 0usize, 0usize);
    let mut times = Vec::new();
    for _ in 0..cases {
        let (readings, object) = case(&mut rng, finger, study.readings, study.noise);
        let start = Instant::now();
        let loc = localize(finger, &readings, study.faces, &opts).expect("valid input");
        times.push(start.elapsed().as_secs_f64());
        let Some(best) = loc.best.map(|b| &loc.candidates[b]) else {
            if std::env::var("SHOW").is_ok() && study.faces.map(|f| f.len()) == Some(1) {
                let c = &loc.candidates[0];
                let err = (Vector3::from(c.point) - object).norm();
                println!(
                    "  rejected ({:.1} mm off): {:?}",
                    err * 1e3,
                    c.rejected_because
                );
            }
            continue;
        };
        consistent += 1;
        if best.faces.iter().all(|f| f == "distal:-z") {
            on_pad += 1;
        }
        errors.push((Vector3::from(best.point) - object).norm());
    }
    errors.sort_by(f64::total_cmp);
    times.sort_by(f64::total_cmp);
    println!(
        "{:<28} {} readings, noise {:.1}°: median {:6.2} mm, p90 {:6.2} mm, consistent best {:5.1} %, \
         best on distal pad {:5.1} %, {:6.1} µs median per localisation",
        study.label,
        study.readings,
        study.noise.to_degrees(),
        percentile(&errors, 0.5) * 1e3,
        percentile(&errors, 0.9) * 1e3,
        100.0 * consistent as f64 / cases as f64,
        100.0 * on_pad as f64 / cases as f64,
        percentile(&times, 0.5) * 1e6,
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let cases = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let seed = args
        .next()
        .and_then(|a| a.parse().ok())
        .unwrap_or(20_260_701);
    let finger = default_finger("f0");
    let pads = [
        FaceRef {
            link: 0,
            face: Face::NegZ,
        },
        FaceRef {
            link: 1,
            face: Face::NegZ,
        },
    ];
    let noise = 0.3f64.to_radians();
    for readings in [2, 3] {
        for (label, faces, noise) in [
            ("all faces, no noise", None, 0.0),
            ("all faces", None, noise),
            ("pads only (approach known)", Some(&pads[..]), noise),
            ("distal pad only (face known)", Some(&pads[1..]), noise),
        ] {
            let study = Study {
                label,
                readings,
                faces,
                noise,
            };
            run(&finger, &study, cases, seed);
        }
    }
}
