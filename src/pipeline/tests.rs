use nalgebra::{Isometry3, Vector3};

use super::*;
use crate::estimation::calibration::{FeatureSpec, FittedRange};
use crate::estimation::force::equilibrium_deflections;

const SUPPLY: f64 = ADC_SUPPLY_V;

fn volts(c: u16) -> f64 {
    f64::from(c) / 65535.0 * SUPPLY
}

/// A paper-feature calibration that maps the reading `at` (two voltages,
/// rest `rest`) to exactly `theta`, using only the V0 column.
fn calibration_hitting(theta: [f64; 3], at: [f64; 2], rest: [f64; 2]) -> Calibration {
    let features = FeatureSpec::Paper.resolve().unwrap();
    let dv = at[0] - rest[0];
    let rows: Vec<Vec<f64>> = theta
        .iter()
        .map(|&t| {
            let mut r = vec![0.0; 7];
            r[0] = t / dv;
            r
        })
        .collect();
    Calibration::new(features, &rows, rest.to_vec()).unwrap()
}

fn sample(sync: u16, t: f64, counts: [u16; 4]) -> Sample {
    Sample {
        finger: 0,
        sync,
        t,
        counts,
    }
}

#[test]
fn sample_clock_follows_sync_through_the_wrap_not_host_jitter() {
    let mut p = Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).unwrap();
    let id = Isometry3::identity();
    let host = [10.0, 10.004, 10.0021, 10.0035];
    let syncs = [65534u16, 65535, 0, 1];
    let ts: Vec<f64> = syncs
        .iter()
        .zip(host)
        .map(|(&s, h)| p.process(&sample(s, h, [30000; 4]), &id, false).unwrap().t)
        .collect();
    for (k, t) in ts.iter().enumerate() {
        assert!((t - (10.0 + k as f64 * 0.001)).abs() < 1e-12, "{ts:?}");
    }
    // A lost sample shows as a 2 ms step; seq still counts estimates.
    let e = p
        .process(&sample(3, 10.0051, [30000; 4]), &id, false)
        .unwrap();
    assert!((e.t - 10.005).abs() < 1e-12);
    assert_eq!(e.seq, 5);
}

#[test]
fn fingers_share_the_hands_clock() {
    let mut p = Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).unwrap();
    let id = Isometry3::identity();
    let at = |p: &mut Pipeline, finger: u8, sync: u16, host: f64| {
        let s = Sample {
            finger,
            sync,
            t: host,
            counts: [30000; 4],
        };
        p.process(&s, &id, false).unwrap().t
    };
    // Finger 2's first frame arrives 7 ms after finger 0's: same SYNC,
    // same time.
    assert_eq!(at(&mut p, 0, 100, 5.0), 5.0);
    assert!((at(&mut p, 2, 100, 5.007) - 5.0).abs() < 1e-12);
    assert!((at(&mut p, 0, 101, 5.008) - 5.001).abs() < 1e-12);
    // A late frame of an earlier SYNC steps back without moving the clock.
    assert!((at(&mut p, 3, 100, 5.009) - 5.0).abs() < 1e-12);
    assert!((at(&mut p, 2, 102, 5.010) - 5.002).abs() < 1e-12);
}

#[test]
fn uncalibrated_joints_are_flagged_and_zero() {
    let mut p = Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).unwrap();
    let e = p
        .process(
            &sample(0, 0.0, [40000, 20000, 30000, 30000]),
            &Isometry3::identity(),
            true,
        )
        .unwrap();
    assert!(e.quality.calibration_missing);
    assert!(e.quality.stale);
    assert_eq!(e.joints, vec![[0.0; 3]; 2]);
    assert_eq!(e.contact, ContactState::None);
    assert!((e.volts[0] - 40000.0 / 65535.0 * SUPPLY).abs() < 1e-12);
}

#[test]
fn tip_force_from_counts_matches_the_forward_model() {
    let model = HandModel::default_sdm();
    let finger = model.fingers[0].clone();
    let hand = Isometry3::translation(0.1, 0.0, 0.2);
    let tip = Vector3::from(finger.links[1].tip.unwrap());
    // A push on the pad (+z of the distal link, i.e. toward the back) with
    // a lateral part: both joints deflect, so all three axes are observable.
    let force = Vector3::new(0.05, 0.1, 0.6);
    let th = equilibrium_deflections(&finger, &hand, 1, &tip, &force).unwrap();
    let counts = [40000u16, 30000, 41000, 30500];
    let rest = [volts(33000), volts(33000)];
    let mut p = Pipeline::new(model, PipelineConfig::default()).unwrap();
    p.set_calibration(
        0,
        0,
        Some(calibration_hitting(
            th[0].into(),
            [volts(counts[0]), volts(counts[1])],
            rest,
        )),
    )
    .unwrap();
    p.set_calibration(
        0,
        1,
        Some(calibration_hitting(
            th[1].into(),
            [volts(counts[2]), volts(counts[3])],
            rest,
        )),
    )
    .unwrap();
    let mut last = None;
    for k in 0..12 {
        last = p.process(&sample(k, k as f64 * 1e-3, counts), &hand, false);
    }
    let e = last.unwrap();
    assert!(!e.quality.calibration_missing);
    assert_eq!(e.contact, ContactState::Contact, "{e:?}");
    let cp = e.contact_point.as_ref().unwrap();
    assert_eq!(cp.source, ContactSource::Tip);
    assert_eq!(cp.link, "distal");
    let f = Vector3::from(e.force.unwrap());
    assert!((f - force).norm() < 1e-6 * force.norm(), "{f} vs {force}");
    assert!((e.force_magnitude.unwrap() - force.norm()).abs() < 1e-6);
    assert!(e.unobservable.is_none());
}

#[test]
fn held_contact_is_used_then_dropped_when_contact_ends() {
    let model = HandModel::default_sdm();
    let finger = model.fingers[0].clone();
    let hand = Isometry3::identity();
    // A contact in the middle of the proximal pad: only joint 0 deflects.
    let c = Vector3::new(0.035, 0.0, -0.008);
    let force = Vector3::new(0.0, 0.0, 0.5);
    let th = equilibrium_deflections(&finger, &hand, 0, &c, &force).unwrap();
    let counts = [40000u16, 30000, 33000, 33000];
    let rest = [volts(33000), volts(33000)];
    let mut p = Pipeline::new(model, PipelineConfig::default()).unwrap();
    p.set_calibration(
        0,
        0,
        Some(calibration_hitting(
            th[0].into(),
            [volts(counts[0]), volts(counts[1])],
            rest,
        )),
    )
    .unwrap();
    p.hold_contact(
        0,
        Some(HeldContact {
            link: 0,
            point_link: c,
            face: Some("-z".into()),
        }),
    );
    let mut e = None;
    for k in 0..12 {
        e = p.process(&sample(k, 0.0, counts), &hand, false);
    }
    let e = e.unwrap();
    let cp = e.contact_point.clone().unwrap();
    assert_eq!(cp.source, ContactSource::Localized);
    assert_eq!(cp.link, "proximal");
    // One joint: the force along the lever is unobservable; the observable
    // part equals the true force minus its lever component.
    let pose = forward(&finger, &hand, &th).unwrap();
    let lever = (pose.to_world(0, &c) - pose.pivot(0)).normalize();
    let expected = force - lever * lever.dot(&force);
    let f = Vector3::from(e.force.unwrap());
    assert!((f - expected).norm() < 1e-6, "{f} vs {expected}");
    let u = Vector3::from(e.unobservable.unwrap());
    assert!(u.cross(&lever).norm() < 1e-9);
    // Release: after the window empties of the contact, the held point is gone.
    for k in 12..40 {
        p.process(&sample(k, 0.0, [33000; 4]), &hand, false);
    }
    for k in 40..52 {
        e_contact_tip(&mut p, k, counts, &hand);
    }
}

fn e_contact_tip(p: &mut Pipeline, k: u16, counts: [u16; 4], hand: &Isometry3<f64>) {
    let e = p.process(&sample(k, 0.0, counts), hand, false).unwrap();
    if e.contact == ContactState::Contact {
        assert_eq!(e.contact_point.unwrap().source, ContactSource::Tip);
    }
}

#[test]
fn a_tare_replaces_the_rest_voltages() {
    let mut p = Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).unwrap();
    let rest = [volts(33000), volts(33000)];
    let cal = calibration_hitting([0.0, 0.1, 0.0], [volts(34000), volts(33000)], rest);
    p.set_calibration(0, 0, Some(cal)).unwrap();
    let e = p
        .process(
            &sample(0, 0.0, [34000, 33000, 33000, 33000]),
            &Isometry3::identity(),
            false,
        )
        .unwrap();
    assert!((e.joints[0][1] - 0.1).abs() < 1e-12);
    // The sensor drifted: the new rest is where the old reading was.
    p.set_rest(0, 0, Some(vec![volts(34000), volts(33000)]))
        .unwrap();
    let e = p
        .process(
            &sample(1, 0.0, [34000, 33000, 33000, 33000]),
            &Isometry3::identity(),
            false,
        )
        .unwrap();
    assert!(e.joints[0][1].abs() < 1e-12);
    assert!(p.set_rest(0, 5, None).is_err());
    assert!(p.set_calibration(9, 0, None).is_err());
}

/// A fitted range around `at − rest` (V) of ±`half` V on each sensor.
fn range_around(at: [f64; 2], rest: [f64; 2], half: f64) -> FittedRange {
    let d = [at[0] - rest[0], at[1] - rest[1]];
    FittedRange {
        sensor_v: vec![[d[0] - half, d[0] + half], [d[1] - half, d[1] + half]],
        angles: [[-0.1, 0.1]; 3],
    }
}

#[test]
fn a_joint_outside_its_fitted_range_is_flagged_and_gives_no_force() {
    // The tip push of `tip_force_from_counts_matches_the_forward_model`,
    // with each calibration's fitted range known.
    let model = HandModel::default_sdm();
    let finger = model.fingers[0].clone();
    let hand = Isometry3::translation(0.1, 0.0, 0.2);
    let tip = Vector3::from(finger.links[1].tip.unwrap());
    let force = Vector3::new(0.05, 0.1, 0.6);
    let th = equilibrium_deflections(&finger, &hand, 1, &tip, &force).unwrap();
    let counts = [40000u16, 30000, 41000, 30500];
    let rest = [volts(33000), volts(33000)];
    let at = |j: usize| [volts(counts[2 * j]), volts(counts[2 * j + 1])];
    let run = |ranges: [Option<FittedRange>; 2]| {
        let mut p = Pipeline::new(model.clone(), PipelineConfig::default()).unwrap();
        for (j, range) in ranges.into_iter().enumerate() {
            let mut c = calibration_hitting(th[j].into(), at(j), rest);
            if let Some(r) = range {
                c = c.with_range(r).unwrap();
            }
            p.set_calibration(0, j, Some(c)).unwrap();
        }
        let mut last = None;
        for k in 0..12 {
            last = p.process(&sample(k, k as f64 * 1e-3, counts), &hand, false);
        }
        last.unwrap()
    };
    // Both readings inside (0.1 V around them): the force as before.
    let inside = [
        Some(range_around(at(0), rest, 0.1)),
        Some(range_around(at(1), rest, 0.1)),
    ];
    let e = run(inside.clone());
    assert_eq!(e.quality.out_of_range, vec![false, false]);
    assert!((Vector3::from(e.force.unwrap()) - force).norm() < 1e-6 * force.norm());
    // The distal fit saw only voltages 0.5 V above this reading: its
    // deflection is an extrapolation, and the tip force needs it.
    let mut far = range_around(at(1), rest, 0.1);
    far.sensor_v[0] = [far.sensor_v[0][0] + 0.5, far.sensor_v[0][1] + 0.5];
    let e = run([inside[0].clone(), Some(far)]);
    assert_eq!(e.quality.out_of_range, vec![false, true]);
    assert_eq!(e.contact, ContactState::Contact);
    assert!(e.contact_point.is_some());
    assert_eq!(
        (e.force, e.force_magnitude, e.unobservable),
        (None, None, None)
    );
    // The base joint's reading is 10 % of a 0.2 V span plus 1 mV beyond
    // its interval: out; the force at the tip needs it too.
    let mut edge = range_around(at(0), rest, 0.1);
    let d0 = at(0)[0] - rest[0];
    edge.sensor_v[0] = [d0 - 0.2 - 0.021, d0 - 0.021];
    let e = run([Some(edge.clone()), inside[1].clone()]);
    assert_eq!(e.quality.out_of_range, vec![true, false]);
    assert!(e.force.is_none());
    // 1 mV inside the margin: in.
    edge.sensor_v[0] = [d0 - 0.2 - 0.019, d0 - 0.019];
    let e = run([Some(edge), inside[1].clone()]);
    assert_eq!(e.quality.out_of_range, vec![false, false]);
    assert!(e.force.is_some());
    // Unknown ranges (an older calibration) are never out of range.
    let e = run([None, None]);
    assert_eq!(e.quality.out_of_range, vec![false, false]);
    assert!(e.force.is_some());
}

#[test]
fn the_fitted_range_moves_with_a_tare() {
    // Fitted on readings 0 … 0.1 V above rest. After a tare that puts rest
    // 0.2 V higher, the same voltage is 0.2 V lower relative to rest.
    let mut p = Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).unwrap();
    let rest = [volts(33000), volts(33000)];
    let reading = [volts(34000), volts(33000)];
    let cal = calibration_hitting([0.0, 0.1, 0.0], reading, rest)
        .with_range(FittedRange {
            sensor_v: vec![[0.0, 0.1], [-0.001, 0.001]],
            angles: [[0.0, 0.1]; 3],
        })
        .unwrap();
    p.set_calibration(0, 0, Some(cal)).unwrap();
    let counts = [34000, 33000, 33000, 33000];
    let e = p
        .process(&sample(0, 0.0, counts), &Isometry3::identity(), false)
        .unwrap();
    assert_eq!(e.quality.out_of_range, vec![false, false]);
    p.set_rest(0, 0, Some(vec![rest[0] + 0.2, rest[1]]))
        .unwrap();
    let e = p
        .process(&sample(1, 0.0, counts), &Isometry3::identity(), false)
        .unwrap();
    assert_eq!(e.quality.out_of_range, vec![true, false]);
}
