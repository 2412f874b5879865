//! Contact localisation cost. Budget: every sample of 4 fingers at 1 kHz in
//! a quarter of one core, i.e. one 2-reading localisation (all 144 face
//! pairings of a 2-link finger) in < 62 µs.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use handd::estimation::force::{equilibrium_deflections, estimate_force};
use handd::estimation::kinematics::forward;
use handd::estimation::localize::{LocalizeOptions, Reading, localize};
use handd::estimation::model::{Finger, default_finger};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn equilibrium(
    finger: &Finger,
    hand: &Isometry3<f64>,
    link: usize,
    c: &Vector3<f64>,
    f: &Vector3<f64>,
) -> Vec<Vector3<f64>> {
    equilibrium_deflections(finger, hand, link, c, f).expect("a valid finger and link")
}

/// A distal-pad contact at one object point from `n` hand orientations.
fn readings(finger: &Finger, n: usize) -> Vec<Reading> {
    let base = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.8));
    let force = base * (Vector3::new(0.55, 0.1, 0.866).normalize() * 0.2);
    let object = Vector3::new(0.31, -0.04, 0.12);
    let perturb = [
        Vector3::zeros(),
        Vector3::new(0.3, 1.0, 0.2).normalize() * 7f64.to_radians(),
        Vector3::new(1.0, -0.4, 0.5).normalize() * 6f64.to_radians(),
    ];
    perturb[..n]
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let rot = base * UnitQuaternion::from_scaled_axis(*d);
            let at = Vector3::new(0.025 + 0.001 * i as f64, 0.002, -0.007);
            let hand = Isometry3::from_parts(Translation3::identity(), rot);
            let joints = equilibrium(finger, &hand, 1, &at, &force);
            let pose = forward(finger, &hand, &joints).expect("joint count");
            let shift = object - pose.to_world(1, &at);
            Reading {
                hand: Isometry3::from_parts(Translation3::from(shift), rot),
                joints,
                tendon: Vec::new(),
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let finger = default_finger("f0");
    let opts = LocalizeOptions::default();
    for n in [2, 3] {
        let r = readings(&finger, n);
        c.bench_function(&format!("localize/{n}_readings"), |b| {
            b.iter(|| localize(black_box(&finger), black_box(&r), None, &opts))
        });
    }
    let r = readings(&finger, 1);
    let pose = forward(&finger, &r[0].hand, &r[0].joints).expect("joint count");
    let point = pose.to_world(1, &Vector3::new(0.025, 0.002, -0.007));
    c.bench_function("estimate_force/distal", |b| {
        b.iter(|| {
            estimate_force(
                &finger,
                black_box(&pose),
                &r[0].joints,
                1,
                black_box(&point),
            )
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .sample_size(50);
    targets = bench
}
criterion_main!(benches);
