//! A core rebuilt from its snapshot, mid-run, makes the same estimates as the
//! core that went on: every field, bit for bit (compared as the stream's
//! JSON). The events exercise every kind: samples of four fingers that
//! press past the contact threshold, timed client poses of a moving hand,
//! actuator reports, calibrations, a tare, a held contact, stale repeats of
//! a silent finger.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::replay::{decode, encode};
use super::*;
use crate::estimation::calibration::{Calibration, FeatureSpec};
use crate::hand::protocol::{ADC_SUPPLY_V, counts_to_volts};
use crate::pipeline::sensor_indices;

/// Counts of the two sensors of each joint: a slow swing, and on finger 0
/// a press that deflects the base joint well past the threshold.
fn counts(finger: usize, k: usize) -> [u16; 4] {
    let s = (k as f64 * 0.004 + finger as f64).sin();
    let press = if finger == 0 && (800..2600).contains(&k) {
        2500.0 * (((k - 800) as f64 / 300.0).min(1.0))
    } else {
        0.0
    };
    let c = |base: f64, a: f64| (base + a * s + press).round() as u16;
    [
        c(30000.0, 400.0),
        c(31000.0, -300.0),
        c(29000.0, 250.0),
        c(30500.0, 350.0),
    ]
}

/// A linear map from the V0 and V1 columns (paper features) with the rest
/// at the base counts: 2500 counts ≈ 0.19 V give ≈ 0.1 rad.
fn calibration(finger: &crate::estimation::model::Finger, joint: usize) -> JointCalibration {
    let features = FeatureSpec::Paper.resolve_for(2).unwrap();
    let sensors = &sensor_indices(finger)[joint];
    let base = counts(1, 0);
    let rest: Vec<f64> = sensors
        .iter()
        .map(|&i| counts_to_volts(base[i], ADC_SUPPLY_V))
        .collect();
    let rows: Vec<Vec<f64>> = (0..3)
        .map(|axis| {
            let mut r = vec![0.0; features.len()];
            r[0] = [0.52, 0.11, -0.23][axis] * (1.0 + joint as f64 * 0.1);
            r[3] = [0.07, 0.43, 0.19][axis];
            r
        })
        .collect();
    JointCalibration {
        map: Calibration::new(features, &rows, rest).unwrap(),
        rms: Some([1e-3, 2e-3, 1.5e-3]),
    }
}

/// The hand pose at time `t`: a slow rock about two axes and a slide.
fn pose(t: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.1 + 0.02 * (t * 2.0).sin(), 0.0, 0.1 + 0.01 * t),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.3 * (t * 3.0).sin(), 0.2 * t.cos(), 0.0)),
    )
}

/// The session's events from sample `from` to `to`.
fn events(model: &HandModel, from: usize, to: usize) -> Vec<Event> {
    let t0 = 1_800_000_000.0;
    let mut out = Vec::new();
    for k in from..to {
        let t = t0 + k as f64 * 0.001;
        if k == 0 {
            for (fi, f) in model.fingers.iter().enumerate() {
                for joint in 0..f.links.len() {
                    out.push(Event::Calibration {
                        finger: fi,
                        joint,
                        calibration: Some(calibration(f, joint)),
                    });
                }
            }
        }
        // The arm reports every 2 ms, 5 ms late.
        if k % 2 == 0 {
            let at = t - 0.005;
            out.push(Event::Pose {
                t: at,
                pose: pose(at - t0),
            });
        }
        if k % 10 == 3 {
            out.push(Event::Actuator {
                current_a: 0.05 + 0.02 * (k as f64 * 0.01).sin(),
            });
        }
        if k == 2000 {
            out.push(Event::Rest {
                finger: 1,
                joint: 0,
                rest: Some(vec![
                    counts_to_volts(counts(1, k)[0], ADC_SUPPLY_V),
                    counts_to_volts(counts(1, k)[1], ADC_SUPPLY_V),
                ]),
            });
        }
        if k == 2200 {
            out.push(Event::Hold {
                finger: 0,
                held: Some(HeldContact {
                    link: 1,
                    point_link: Vector3::new(0.01, 0.0, -0.004),
                    face: Some("distal:-z".into()),
                    uncertainty: Some(0.002),
                }),
            });
        }
        for fi in 0..model.fingers.len() {
            // Finger 2 goes silent for 40 ms: stale repeats every 1 ms.
            if fi == 2 && (1900..1940).contains(&k) {
                if k >= 1920 {
                    out.push(Event::Stale { finger: 2, t });
                }
                continue;
            }
            out.push(Event::Sample {
                finger: fi as u8,
                sync: (k % 65536) as u16,
                t: t + fi as f64 * 1e-5,
                counts: counts(fi, k),
                stale: fi == 2 && k == 1940,
            });
        }
    }
    out
}

/// Applies `events`, answering each estimate as the stream's JSON.
fn run(core: &mut Core, events: &[Event]) -> Vec<String> {
    events
        .iter()
        .filter_map(|e| core.apply(e).expect("applies"))
        .map(|e| serde_json::to_string(&*e).unwrap())
        .collect()
}

fn new_core(model: &HandModel) -> Core {
    Core::new(
        model.clone(),
        crate::pipeline::PipelineConfig::live(),
        true,
        Isometry3::identity(),
    )
    .unwrap()
}

#[test]
fn a_core_rebuilt_from_its_snapshot_makes_the_same_estimates() {
    let model = HandModel::default_sdm();
    let mut live = new_core(&model);
    let before = run(&mut live, &events(&model, 0, 1500));
    assert!(!before.is_empty());
    // Snapshot mid-press, through the file's encoding.
    let mut bytes = Vec::new();
    encode(
        &Event::Start {
            core: Box::new(live.clone()),
        },
        &mut bytes,
    )
    .unwrap();
    let Event::Start { core } = decode(&bytes).unwrap() else {
        panic!("not a start event");
    };
    let mut rebuilt = *core;
    let rest = events(&model, 1500, 3000);
    let want = run(&mut live, &rest);
    let got = run(&mut rebuilt, &rest);
    assert_eq!(want.len(), got.len());
    let differ = want.iter().zip(&got).filter(|(a, b)| a != b).count();
    assert_eq!(
        differ,
        0,
        "first: {:?}",
        want.iter().zip(&got).find(|(a, b)| a != b)
    );
    // What the continuation covered.
    let parsed: Vec<serde_json::Value> = want
        .iter()
        .map(|s| serde_json::from_str(s).unwrap())
        .collect();
    let contact = parsed
        .iter()
        .filter(|e| e["finger"] == 0 && e["contact"] == "contact")
        .count();
    assert!(contact > 500, "finger 0 in contact for {contact} samples");
    assert!(parsed.iter().any(|e| e["quality"]["stale"] == true));
    assert!(parsed.iter().any(|e| e["contact_point"]["source"] == "job"));
    // The poses come 5 ms late: every sample's pose is extrapolated.
    assert!(
        parsed
            .iter()
            .filter(|e| e["quality"]["stale"] == false)
            .all(|e| e["quality"]["pose_extrapolated"] == true)
    );
}

#[test]
fn a_pose_one_sample_late_changes_the_estimates() {
    // The negative control: the same events with one pose taken a sample
    // later than it was.
    let model = HandModel::default_sdm();
    let mut a = new_core(&model);
    let mut b = a.clone();
    let evs = events(&model, 0, 2400);
    let mut shifted = evs.clone();
    let i = shifted
        .iter()
        .enumerate()
        .position(|(i, e)| i > 4000 && matches!(e, Event::Pose { .. }))
        .unwrap();
    let j = i
        + shifted[i + 1..]
            .iter()
            .position(|e| matches!(e, Event::Sample { .. }))
            .unwrap()
        + 1;
    let p = shifted.remove(i);
    shifted.insert(j, p);
    let want = run(&mut a, &evs);
    let got = run(&mut b, &shifted);
    assert_eq!(want.len(), got.len());
    assert!(want.iter().zip(&got).any(|(x, y)| x != y));
}

#[test]
fn frames_are_told_from_their_encoding() {
    let frame = crate::bus::CanFrame::new(0x100, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
    let mut bytes = Vec::new();
    encode(&Event::frame(&frame, 1.5, false), &mut bytes).unwrap();
    assert!(super::replay::is_frame(&bytes));
    for e in [
        Event::Actuator { current_a: 1.0 },
        Event::Stale { finger: 0, t: 1.0 },
        Event::ArmPose {
            pose: Isometry3::identity(),
        },
    ] {
        encode(&e, &mut bytes).unwrap();
        assert!(!super::replay::is_frame(&bytes), "{e:?}");
    }
}

#[test]
fn the_encoding_keeps_every_float() {
    for x in [
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e-310,
        -0.0,
        0.1 + 0.2,
        f64::MAX,
    ] {
        let mut bytes = Vec::new();
        encode(&Event::Actuator { current_a: x }, &mut bytes).unwrap();
        match decode(&bytes).unwrap() {
            Event::Actuator { current_a } => assert_eq!(current_a.to_bits(), x.to_bits()),
            e => panic!("{e:?}"),
        }
    }
}

#[test]
fn nanoseconds_of_unix_seconds() {
    use super::nanos;
    assert_eq!(nanos(1.5), 1_500_000_000);
    assert_eq!(nanos(1_800_000_000.010_001), 1_800_000_000_010_001_000);
    assert_eq!(nanos(-1.0), 0);
    assert_eq!(nanos(f64::NAN), 0);
    assert_eq!(nanos(1e30), u64::MAX);
}
