//! Decode + calibrate + estimate throughput, frames per second on one core.
//!
//! Each iteration handles one SENSORS frame as the live pipeline will: decode
//! the frame, convert counts to volts, apply both joints' calibrations,
//! push the deflections through the contact detector, and estimate the
//! contact force at the tip. The target is 1,000,000 frames/s (over 100× a
//! saturated 1 Mbit/s bus, which carries at most ~7,400 8-byte frames/s).
//! The frames come from the simulated firmware, with the calibration
//! excitation on finger 0 so the values move.
//!
//! Beside it, in the same run: the daemon's own [`Pipeline::process`] on the
//! same frames without contact (decode, volts, calibrations, white-noise
//! meters, contact detection; target ≥ 1,000,000 frames/s), and one
//! reading of the live localiser as the pipeline makes it during a contact
//! (every face hypothesis of a two-link finger, and the force at the point;
//! the budget is 4 fingers at 1 kHz within a quarter of a core, 62.5 µs a
//! reading), under the noise model the pipeline gives calibrated joints and,
//! beside it, under white noise alone.

#[path = "common/live_press.rs"]
mod live_press;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use handd::bus::CanFrame;
use handd::estimation::calibration::{Calibration, FeatureSpec};
use handd::estimation::force::estimate_force;
use handd::estimation::kinematics::forward;
use handd::estimation::localize::live::LiveLocalizer;
use handd::estimation::model::HandModel;
use handd::estimation::surface::{ContactDetector, TraceOptions};
use handd::hand::device::Sample;
use handd::hand::protocol::{ADC_SUPPLY_V, Message, counts_to_volts, decode};
use handd::pipeline::{Pipeline, PipelineConfig};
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
    let features = FeatureSpec::Paper.resolve_for(2).expect("paper features");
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
    // Calibrations that keep every deflection a hundredth of the above, far
    // below the contact thresholds: no contact on any finger (checked).
    let quiet = Calibration::new(
        FeatureSpec::Paper.resolve_for(2).expect("paper features"),
        &cal[0]
            .matrix_rows()
            .iter()
            .map(|r| r.iter().map(|x| x * 0.01).collect())
            .collect::<Vec<Vec<f64>>>(),
        vec![2.4, 2.4],
    )
    .expect("calibration");
    let mut pipeline =
        Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).expect("pipeline");
    for finger in 0..4 {
        for joint in 0..2 {
            pipeline
                .set_calibration(finger, joint, Some(quiet.clone()))
                .expect("joint");
        }
    }
    let mut sync = 0u16;
    for (n, f) in frames.iter().enumerate() {
        if let Ok(Message::Sensors { finger, counts }) = decode(f) {
            let sample = Sample {
                finger,
                sync: n as u16,
                t: n as f64 * 1e-3,
                counts,
            };
            let e = pipeline
                .process(&sample, &hand, false)
                .expect("a finger of the model");
            assert!(e.contact_point.is_none(), "contact in the no-contact bench");
        }
    }
    g.bench_function("pipeline_process_no_contact_per_frame", |b| {
        b.iter(|| {
            let f = &frames[i % frames.len()];
            i += 1;
            let Ok(Message::Sensors { finger, counts }) = decode(black_box(f)) else {
                return;
            };
            if finger == 0 {
                sync = sync.wrapping_add(1);
            }
            let sample = Sample {
                finger,
                sync,
                t: f64::from(sync) * 1e-3,
                counts,
            };
            black_box(pipeline.process(&sample, &hand, false));
        })
    });
    // A distal-pad press rocked ±5°, 0.3° noise: 2000 readings, cycled;
    // under the noise model the pipeline gives a calibrated joint, and
    // under white noise alone (what the compute path uses) for the cost of
    // the calibration terms side by side.
    let finger = &model.fingers[0];
    let readings = live_press::readings(finger);
    for (name, noise) in [
        (
            "live_localisation_per_reading",
            live_press::calibrated(true),
        ),
        (
            "live_localisation_white_noise_model_per_reading",
            live_press::white(),
        ),
    ] {
        let mut live = LiveLocalizer::new(finger, None, live_press::options()).expect("localiser");
        let mut k = 0usize;
        g.bench_function(name, |b| {
            b.iter(|| {
                let r = &readings[k % readings.len()];
                k += 1;
                let status = live.update(finger, black_box(r), &noise);
                if let Some(fix) = status.best {
                    let pose = forward(finger, &r.hand, &r.joints).expect("pose");
                    black_box(
                        estimate_force(finger, &pose, &r.joints, fix.face.link, &fix.point).ok(),
                    );
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
