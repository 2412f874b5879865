//! Decode + calibrate + estimate throughput, frames per second on one core.
//!
//! Each iteration handles one SENSORS frame as the live pipeline will: decode
//! the frame, convert counts to volts, apply both joints' calibrations,
//! push the deflections through the contact detector, and estimate the
//! contact force at the tip. The target is 1,000,000 frames/s (over 100× a
//! saturated 1 Mbit/s bus, which carries at most ~7,400 8-byte frames/s).
//! The frames come from the simulated firmware, with the calibration
//! excitation on finger 0 so the values move.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use handd::bus::CanFrame;
use handd::estimation::calibration::{Calibration, FeatureSpec};
use handd::estimation::force::estimate_force;
use handd::estimation::kinematics::forward;
use handd::estimation::model::HandModel;
use handd::estimation::surface::{ContactDetector, TraceOptions};
use handd::hand::protocol::{ADC_SUPPLY_V, Message, counts_to_volts, decode};
use handd::sim::excitation::Excitation;
use handd::sim::firmware::Firmware;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::scene::Scene;
use nalgebra::{Isometry3, Vector3};

fn frames(n: usize) -> Vec<CanFrame> {
    let scene = Scene {
        objects: Vec::new(),
        ..Scene::default_scene()
    };
    let mut hand = SimHand::new(HandModel::default_sdm(), scene, SimConfig::default());
    hand.set_excitation(
        0,
        Some(Excitation::calibration(
            1,
            Vector3::new(0.0, 0.0, -0.3),
            [0.1; 3],
            10.0,
        )),
    );
    let mut fw = Firmware::new(hand, 1);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        for f in fw.tick().expect("simulator step") {
            if (0x100..0x104).contains(&f.id()) {
                out.push(f);
            }
        }
    }
    out
}

/// A plausible calibration (linear in each voltage, small cubic terms).
fn calibration(rest: [f64; 2]) -> Calibration {
    let features = FeatureSpec::Paper.resolve().expect("paper features");
    let rows = vec![
        vec![0.2, 0.01, 0.0, -0.2, 0.01, 0.0, 0.01],
        vec![0.5, -0.02, 0.01, 0.5, -0.02, 0.01, 0.0],
        vec![0.1, 0.0, 0.0, -0.1, 0.0, 0.0, 0.0],
    ];
    Calibration::new(features, &rows, rest.to_vec()).expect("calibration")
}

fn bench(c: &mut Criterion) {
    let frames = frames(4000);
    let model = HandModel::default_sdm();
    let cal = [calibration([2.4, 2.4]), calibration([2.4, 2.4])];
    let hand = Isometry3::identity();
    let mut detectors: Vec<ContactDetector> = (0..4)
        .map(|_| ContactDetector::new(2, &TraceOptions::default()).expect("options"))
        .collect();
    let mut g = c.benchmark_group("pipeline");
    g.throughput(Throughput::Elements(1));
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(4));
    let mut i = 0usize;
    g.bench_function("decode_calibrate_detect_force_per_frame", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            let Ok(Message::Sensors { finger, counts }) = decode(black_box(f)) else {
                return;
            };
            let v = counts.map(|c| counts_to_volts(c, ADC_SUPPLY_V));
            let (Ok(a), Ok(b2)) = (cal[0].apply(&v[0..2]), cal[1].apply(&v[2..4])) else {
                return;
            };
            let joints = [Vector3::from(a), Vector3::from(b2)];
            let finger_model = &model.fingers[usize::from(finger)];
            let det = &mut detectors[usize::from(finger)];
            let Ok(out) = det.push(&joints) else { return };
            let avg = [out.averaged[0], out.averaged[1]];
            let Ok(pose) = forward(finger_model, &hand, &avg) else {
                return;
            };
            if let Some(tip) = pose.tip(finger_model) {
                black_box(estimate_force(finger_model, &pose, &avg, 1, &tip).ok());
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
