//! Unit tests of the per-sample pipeline; the tendon model's, against the
//! simulated hand, are in `tendon`.

mod tendon;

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
    let features = FeatureSpec::Paper.resolve_for(2).unwrap();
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
            uncertainty: Some(0.002),
        }),
    );
    let mut e = None;
    for k in 0..12 {
        e = p.process(&sample(k, 0.0, counts), &hand, false);
    }
    let e = e.unwrap();
    let cp = e.contact_point.clone().unwrap();
    assert_eq!(cp.source, ContactSource::Job);
    assert_eq!(cp.uncertainty_m, Some(0.002));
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

mod live {
    use super::*;
    use crate::estimation::localize::synth::{contact_reading, rocking_rotation};
    use nalgebra::UnitQuaternion;

    const OBJECT: Vector3<f64> = Vector3::new(0.3, 0.05, 0.1);

    fn base() -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -0.4, 0.3))
    }

    /// A pipeline that has run for 0.3 s without contact (its white-noise
    /// meters have seen the still, noise-free finger).
    fn warmed() -> Pipeline {
        let mut p = Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).unwrap();
        for k in 0..300u16 {
            p.process_deflections(0, 60000 + k, &[Vector3::zeros(); 2], &Isometry3::identity());
        }
        p
    }

    /// One sample of a press at `q` (link 1 frame) with `force_hand`, the hand
    /// rocking ±5° about the contact at 2 Hz about `axes`.
    fn rocked(
        p: &mut Pipeline,
        k: u16,
        q: &Vector3<f64>,
        force_hand: &Vector3<f64>,
        axes: [Vector3<f64>; 2],
    ) -> Estimate {
        let f = p.model().fingers[0].clone();
        let rot = rocking_rotation(
            &base(),
            axes,
            5f64.to_radians(),
            (f64::from(k) / 500.0).fract(),
        );
        let r = contact_reading(&f, 1, q, &OBJECT, &rot, &(rot * force_hand)).unwrap();
        p.process_deflections(0, k, &r.joints, &r.hand).unwrap()
    }

    /// Pressed on the distal pad and rocked, the stream's point becomes the
    /// live one (noise-free: the true point), the force is the true force,
    /// and releasing the contact forgets it.
    #[test]
    fn a_rocked_press_becomes_a_live_point_until_released() {
        let mut p = warmed();
        let q = Vector3::new(0.02, 0.003, -0.007);
        // The distal pad's outward normal at rest is (−0.5, 0, −0.866).
        let n = Vector3::new(-0.5, 0.0, -0.866);
        let force = (-n + Vector3::new(0.866, 0.0, -0.5) * 0.2).normalize() * 0.15;
        let axes = [Vector3::y(), n.cross(&Vector3::y())];
        let mut contact_samples = 0;
        let mut last = None;
        for k in 0..1500u16 {
            let e = rocked(&mut p, k, &q, &force, axes);
            contact_samples += usize::from(e.contact == ContactState::Contact);
            last = Some(e);
        }
        let e = last.unwrap();
        let cp = e.contact_point.clone().unwrap();
        if cp.source != ContactSource::Live {
            for h in p.fingers[0].live.as_ref().unwrap().hypotheses() {
                eprintln!("{h:?}");
            }
        }
        assert_eq!(cp.source, ContactSource::Live, "{cp:?}");
        assert_eq!(
            (cp.link.as_str(), cp.face.as_deref()),
            ("distal", Some("-z"))
        );
        assert!(
            (Vector3::from(cp.point_world) - OBJECT).norm() < 1e-6,
            "{cp:?}"
        );
        assert!((Vector3::from(cp.point_link) - q).norm() < 1e-6, "{cp:?}");
        assert!(
            cp.uncertainty_m.is_some_and(|u| u > 0.0 && u < 5e-3),
            "{cp:?}"
        );
        assert_eq!(cp.readings, contact_samples);
        assert_eq!(e.quality.single_contact_consistent, Some(true));
        let rot = rocking_rotation(
            &base(),
            axes,
            5f64.to_radians(),
            (1499.0 / 500.0f64).fract(),
        );
        let truth = rot * force;
        let f = Vector3::from(e.force.unwrap());
        assert!((f - truth).norm() < 1e-6 * truth.norm(), "{f} vs {truth}");
        // Release: no contact, nothing claimed.
        let hand = Isometry3::identity();
        let mut e = None;
        for k in 1500..1530u16 {
            e = p.process_deflections(0, k, &[Vector3::zeros(); 2], &hand);
        }
        let e = e.unwrap();
        assert_eq!(e.contact, ContactState::None);
        assert!(e.contact_point.is_none());
        assert_eq!(e.quality.single_contact_consistent, None);
        // A new press starts from nothing: the tip until its readings
        // determine the point.
        let first = (1530..1600u16)
            .map(|k| rocked(&mut p, k, &q, &force, axes))
            .find(|e| e.contact == ContactState::Contact)
            .unwrap();
        let cp = first.contact_point.unwrap();
        assert_eq!(cp.source, ContactSource::Tip);
        assert_eq!(cp.readings, 1);
        assert_eq!(cp.uncertainty_m, None);
    }

    /// Pressed on the side of the distal link, the stream does not claim the
    /// tip: the live localiser finds the side face.
    #[test]
    fn a_press_on_the_side_is_located_on_the_side() {
        let mut p = warmed();
        let q = Vector3::new(0.03, 0.009, 0.001);
        // The distal +y face's outward normal is y in every frame here.
        let n = Vector3::y();
        let force = (-n + Vector3::new(0.866, 0.0, -0.5) * 0.1).normalize() * 0.3;
        let axes = [
            Vector3::new(0.866, 0.0, -0.5),
            Vector3::new(0.5, 0.0, 0.866),
        ];
        let mut last = None;
        for k in 0..1500u16 {
            last = Some(rocked(&mut p, k, &q, &force, axes));
        }
        let e = last.unwrap();
        let cp = e.contact_point.clone().unwrap();
        assert_eq!(cp.source, ContactSource::Live, "{e:?}");
        assert_eq!(
            (cp.link.as_str(), cp.face.as_deref()),
            ("distal", Some("+y"))
        );
        assert!(
            (Vector3::from(cp.point_world) - OBJECT).norm() < 1e-6,
            "{cp:?}"
        );
    }
}

mod timed_poses {
    use super::*;
    use crate::estimation::timed_pose::PoseHistory;

    /// The arm's true pose at `t`: a slow sweep (peak 3 cm/s, 0.1 m/s²)
    /// with a yaw swing, as a probing arm moves.
    fn truth(t: f64) -> Isometry3<f64> {
        let w = 2.0 * std::f64::consts::PI * 0.5;
        Isometry3::new(
            Vector3::new(0.1 + 0.01 * (w * t).sin(), 0.005 * (w * t).cos(), 0.2),
            Vector3::z() * (0.05 * (w * t).sin()),
        )
    }

    fn tip_pressing() -> (Pipeline, [u16; 4]) {
        let model = HandModel::default_sdm();
        let finger = model.fingers[0].clone();
        let tip = Vector3::from(finger.links[1].tip.unwrap());
        let th = equilibrium_deflections(
            &finger,
            &Isometry3::identity(),
            1,
            &tip,
            &Vector3::new(0.05, 0.1, 0.6),
        )
        .unwrap();
        let counts = [40000u16, 30000, 41000, 30500];
        let rest = [volts(33000), volts(33000)];
        let mut p = Pipeline::new(model, PipelineConfig::default()).unwrap();
        for j in 0..2 {
            let at = [volts(counts[2 * j]), volts(counts[2 * j + 1])];
            p.set_calibration(0, j, Some(calibration_hitting(th[j].into(), at, rest)))
                .unwrap();
        }
        (p, counts)
    }

    /// Poses reported at 1 kHz, each stamped with the time the arm was
    /// there and delivered 20 ms later, against the same poses stamped on
    /// arrival (a pose without `t`) and the true pose of every sample.
    #[test]
    fn poses_stamped_with_their_time_give_the_true_world_point_despite_a_20_ms_delay() {
        const DELAY: f64 = 0.020;
        let (mut exact, counts) = tip_pressing();
        let (mut timed, mut arrival) = (exact.clone(), exact.clone());
        let (mut timed_h, mut arrival_h) = (PoseHistory::new(), PoseHistory::new());
        let t0 = 100.0;
        let mut next_pose = 0u32;
        let (mut err_timed, mut err_arrival, mut compared) = (0.0f64, 0.0f64, 0);
        for k in 0..3000u32 {
            let t = t0 + f64::from(k) * 1e-3;
            // Deliver every pose that has arrived by this sample.
            while t0 + f64::from(next_pose) * 1e-3 + DELAY <= t + 1e-12 {
                let tp = t0 + f64::from(next_pose) * 1e-3;
                timed_h.insert(tp, truth(tp));
                arrival_h.insert(tp + DELAY, truth(tp));
                next_pose += 1;
            }
            let s = sample(k as u16, t, counts);
            let e = exact.process(&s, &truth(t), false).unwrap();
            let a = timed.process_at(&s, |t| timed_h.at(t), false).unwrap();
            let b = arrival.process_at(&s, |t| arrival_h.at(t), false).unwrap();
            assert!((e.t - t).abs() < 1e-9);
            if k < 100 {
                continue;
            }
            // 20 ms past the newest pose: extrapolated.
            assert!(a.quality.pose_extrapolated, "{:?}", a.quality);
            assert!((a.quality.pose_age_s.unwrap() - DELAY).abs() < 1.5e-3);
            let (Some(pe), Some(pa), Some(pb)) =
                (&e.contact_point, &a.contact_point, &b.contact_point)
            else {
                panic!("contact on sample {k}: {e:?}");
            };
            let w = |p: &ContactPoint| Vector3::from(p.point_world);
            err_timed = err_timed.max((w(pa) - w(pe)).norm());
            err_arrival = err_arrival.max((w(pb) - w(pe)).norm());
            compared += 1;
        }
        println!(
            "world contact point, max error over {compared} samples: timed poses {:.4} mm, \
             stamped on arrival {:.3} mm",
            err_timed * 1e3,
            err_arrival * 1e3
        );
        assert!(compared > 2500);
        assert!(err_timed < 1e-4, "timed: {err_timed} m");
        // Stamped on arrival, the pose is 20 ms behind: 0.6 mm at 3 cm/s.
        assert!(err_arrival > 5e-4, "arrival-stamped: {err_arrival} m");
    }

    #[test]
    fn without_a_pose_the_identity_is_used_and_the_age_is_null() {
        let (mut p, counts) = tip_pressing();
        let e = p
            .process_at(&sample(0, 1.0, counts), |_| None, false)
            .unwrap();
        assert_eq!(e.hand_pose, Isometry3::identity());
        assert_eq!(e.quality.pose_age_s, None);
        assert!(!e.quality.pose_extrapolated);
        let e = p
            .process(&sample(1, 1.001, counts), &truth(0.0), false)
            .unwrap();
        assert_eq!(e.hand_pose, truth(0.0));
        assert_eq!(e.quality.pose_age_s, Some(0.0));
    }
}

/// A calibration and its measured error are set and cleared together: the
/// live localiser's systematic noise of the joint is the report's error while
/// the calibration is in use, and the default once it is gone.
#[test]
fn a_joint_calibration_sets_and_clears_its_error_with_its_map() {
    let mut p = Pipeline::new(HandModel::default_sdm(), PipelineConfig::default()).unwrap();
    let map = calibration_hitting([0.0, 0.1, 0.0], [2.0, 1.65], [1.65, 1.65]);
    let rms = [0.001, 0.002, 0.003];
    let report = serde_json::json!({"per_axis": [
        {"rms_error": rms[0]}, {"rms_error": rms[1]}, {"rms_error": rms[2]}]});
    p.set_joint_calibration(0, 1, Some(JointCalibration::with_report(map, &report)))
        .unwrap();
    assert!(p.is_calibrated(0, 1));
    assert_eq!(p.noise(0).unwrap()[1].systematic, rms);
    assert_eq!(p.noise(0).unwrap()[0].systematic, [ANGLE_NOISE; 3]);
    // Two sensors for three axes: the blind combination lies along the
    // error, |rms| / ‖rms‖ = (1, 2, 3) / √14; an uncalibrated joint has none.
    let blind = p.noise(0).unwrap()[1].blind;
    for (b, k) in blind.iter().zip([1.0, 2.0, 3.0]) {
        assert!((b - k / 14f64.sqrt()).abs() < 1e-12, "{blind:?}");
    }
    assert_eq!(p.noise(0).unwrap()[0].blind, [0.0; 3]);
    p.set_joint_calibration(0, 1, None).unwrap();
    assert!(!p.is_calibrated(0, 1));
    assert_eq!(p.noise(0).unwrap()[1].systematic, [ANGLE_NOISE; 3]);
    assert_eq!(p.noise(0).unwrap()[1].blind, [0.0; 3]);
    // A joint the model lacks is refused, whatever it carries.
    assert!(p.set_joint_calibration(0, 9, None).is_err());
}

#[test]
fn a_sensor_that_stops_while_its_joint_partner_moves_is_stuck_until_it_moves() {
    let mut m = StuckMeter::default();
    let sensors = vec![vec![0, 1], vec![2, 3]];
    let window = 50;
    // Sensor 0 frozen, sensor 1 moving; the distal joint still (both of
    // its sensors frozen: nothing can be told of them).
    let mut first = None;
    for k in 0..120u16 {
        let counts = [30000, 30000 + (k % 7) * 3, 31000, 31000];
        let stuck = m.push(&counts, &sensors, window);
        if !stuck.is_empty() && first.is_none() {
            first = Some((k, stuck.clone()));
        }
        if k > 60 {
            assert_eq!(stuck, vec![0], "sample {k}");
        }
    }
    // The first sample is the reference; 50 unchanged samples after it.
    assert_eq!(first, Some((50, vec![0])));
    // It moves: cleared at once.
    assert!(
        m.push(&[30010, 30005, 31000, 31000], &sensors, window)
            .is_empty()
    );
    // Its partner moving on only a third of the samples is not enough.
    let mut m = StuckMeter::default();
    for k in 0..200u16 {
        let counts = [30000, 30000 + (k / 3) % 2, 31000, 31000];
        assert!(m.push(&counts, &sensors, window).is_empty(), "sample {k}");
    }
}
