//! Tests of tracing: hand-worked tip positions and detection through
//! `trace`, and a synthetic repeat of the paper's cylinder experiment.

use super::test_rng::Rng;
use super::*;
use crate::estimation::geometry::Quat;
use crate::estimation::model::default_finger;
use nalgebra::{Rotation3, Translation3, UnitQuaternion};

/// The default finger with the distal preshape removed: both links lie
/// along the hand's x axis at rest (70 mm + 45 mm).
fn straight_finger() -> Finger {
    let mut f = default_finger("f0");
    f.links[1].joint.orientation = Quat::IDENTITY;
    f
}

/// `p` rotated by `th` about y: (x cos θ + z sin θ, y, −x sin θ + z cos θ).
fn ry(th: f64, p: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        p.x * th.cos() + p.z * th.sin(),
        p.y,
        -p.x * th.sin() + p.z * th.cos(),
    )
}

/// The straight finger's tip in the hand frame for pure flexions (θ1, θ2),
/// worked by hand: R_y(θ1) [(0.07, 0, 0) + R_y(θ2) (0.045, 0, −0.007)].
fn tip_in_hand(th1: f64, th2: f64) -> Vector3<f64> {
    ry(
        th1,
        Vector3::new(0.07, 0.0, 0.0) + ry(th2, Vector3::new(0.045, 0.0, -0.007)),
    )
}

fn flex(th1: f64, th2: f64) -> Vec<Vector3<f64>> {
    vec![Vector3::new(0.0, th1, 0.0), Vector3::new(0.0, th2, 0.0)]
}

fn sample(t: f64, hand: Isometry3<f64>, joints: Vec<Vector3<f64>>) -> TraceSample {
    TraceSample { t, hand, joints }
}

#[test]
fn flexion_moves_an_on_axis_tip_to_l_cos_minus_l_sin() {
    // A tip on the link axis at L = 0.115 m: flexion θ about y at the base
    // puts it at (L cos θ, 0, −L sin θ).
    let mut f = straight_finger();
    f.links[1].tip = Some([0.045, 0.0, 0.0]);
    let th = 0.3;
    let p = contact_point(&f, &Isometry3::identity(), &flex(th, 0.0)).unwrap();
    let l = 0.115;
    assert!((p - Vector3::new(l * th.cos(), 0.0, -l * th.sin())).norm() < 1e-15);
    // With the hand turned 90° about z ((x, y, z) → (−y, x, z)) and moved.
    let hand = Isometry3::from_parts(
        Translation3::new(0.3, 0.0, 0.1),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
    );
    let p = contact_point(&f, &hand, &flex(th, 0.0)).unwrap();
    let want = Vector3::new(0.3, l * th.cos(), 0.1 - l * th.sin());
    assert!((p - want).norm() < 1e-15);
}

#[test]
fn the_average_decides_contact_and_each_point_is_its_own_samples_tip() {
    // Three rest samples, then flexion 0.3 rad. The 10-sample average
    // after m step samples is 0.3·m/(3 + m) while the window fills:
    // 0.075, 0.12 (below 7.2° = 0.12566), 0.15 (contact at index 5). Each
    // point is the tip at the sample's own 0.3 rad and hand pose.
    let f = straight_finger();
    let hand = |i: usize| Isometry3::translation(0.01 * i as f64, -0.02, 0.003 * i as f64);
    let samples: Vec<_> = (0..16)
        .map(|i| {
            let th = if i < 3 { 0.0 } else { 0.3 };
            sample(i as f64 * 1e-3, hand(i), flex(th, 0.0))
        })
        .collect();
    let r = trace(&f, &samples, &TraceOptions::default()).unwrap();
    let want: Vec<bool> = (0..16).map(|i| i >= 5).collect();
    assert_eq!(r.contact, want);
    assert_eq!(r.point_samples, (5..16).collect::<Vec<_>>());
    let expect = |i: usize, th: f64| hand(i).translation.vector + tip_in_hand(th, 0.0);
    assert!((Vector3::from(r.points[0]) - expect(5, 0.3)).norm() < 1e-15);
    assert!((Vector3::from(r.points[1]) - expect(6, 0.3)).norm() < 1e-15);
    assert!((Vector3::from(r.points[10]) - expect(15, 0.3)).norm() < 1e-15);
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["contact"].as_array().unwrap().len(), 16);
    assert_eq!(json["points"].as_array().unwrap().len(), 11);
}

#[test]
fn empty_trace_is_empty() {
    let r = trace(&straight_finger(), &[], &TraceOptions::default()).unwrap();
    assert!(r.contact.is_empty() && r.points.is_empty() && r.point_samples.is_empty());
}

#[test]
fn bad_traces_are_typed_errors() {
    let f = straight_finger();
    let o = TraceOptions::default();
    let id = Isometry3::identity();
    let good = |t: f64| sample(t, id, flex(0.0, 0.0));
    let run = |s: Vec<TraceSample>| trace(&f, &s, &o).unwrap_err();

    let mut s = vec![good(0.0), good(0.001)];
    s[1].joints.pop();
    assert_eq!(
        run(s),
        SurfaceError::JointCount {
            sample: 1,
            expected: 2,
            got: 1
        }
    );
    let mut s = vec![good(0.0), good(0.001), good(0.002)];
    s[2].joints[0].z = f64::INFINITY;
    assert_eq!(
        run(s),
        SurfaceError::NonFiniteJoint {
            sample: 2,
            joint: 0
        }
    );
    let e = run(vec![good(0.0), good(f64::NAN)]);
    assert!(matches!(e, SurfaceError::NonFiniteTime { sample: 1, .. }));
    let e = run(vec![good(0.002), good(0.002), good(0.001)]);
    assert_eq!(
        e,
        SurfaceError::TimeNotIncreasing {
            sample: 2,
            previous: 0.002,
            t: 0.001
        }
    );
    let mut s = vec![good(0.0)];
    s[0].hand.translation.vector.y = f64::NAN;
    assert_eq!(run(s), SurfaceError::NonFiniteHandPose { sample: 0 });

    let bad = TraceOptions { joint: 5, ..o };
    let e = trace(&f, &[good(0.0)], &bad).unwrap_err();
    assert_eq!(
        e,
        SurfaceError::Options(OptionsError::NoSuchJoint {
            joint: 5,
            joints: 2
        })
    );
    let mut tipless = f.clone();
    tipless.links[1].tip = None;
    let e = trace(&tipless, &[good(0.0)], &o).unwrap_err();
    assert_eq!(
        e,
        SurfaceError::NoTip {
            finger: "f0".into()
        }
    );
}

// ---- synthetic end-to-end: the paper's experiment (§3.3) ----

/// The paper's target: a cylinder of 127 mm diameter, here lying along
/// world y.
const CENTER: Vector3<f64> = Vector3::new(0.30, 0.0, 0.10);
const RADIUS: f64 = 0.0635;

/// The surface point at angle φ about the axis (y) and height y.
fn surface(phi: f64, y: f64, lift: f64) -> Vector3<f64> {
    CENTER + (RADIUS + lift) * Vector3::new(phi.cos(), 0.0, phi.sin()) + y * Vector3::y()
}

/// A hand orientation with the finger along the surface tangent at φ and
/// its pad (−z) facing into the cylinder, perturbed by `jitter`.
fn hand_rotation(phi: f64, jitter: Vector3<f64>) -> UnitQuaternion<f64> {
    let t = Vector3::new(-phi.sin(), 0.0, phi.cos());
    let n = Vector3::new(phi.cos(), 0.0, phi.sin());
    let basis = Rotation3::from_basis_unchecked(&[t, n.cross(&t), n]);
    UnitQuaternion::from_rotation_matrix(&basis) * UnitQuaternion::from_scaled_axis(jitter)
}

/// The hand pose that puts the tip, flexed by (θ1, θ2), on `point`.
fn hand_touching(
    point: Vector3<f64>,
    rot: UnitQuaternion<f64>,
    th1: f64,
    th2: f64,
) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(point - rot * tip_in_hand(th1, th2)), rot)
}

fn jitter(rng: &mut Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma
}

fn points(r: &TraceResult) -> Vec<Vector3<f64>> {
    r.points.iter().map(|p| Vector3::from(*p)).collect()
}

#[test]
fn noise_free_sweep_over_the_cylinder_gives_127_mm() {
    // One pass over the top of the cylinder, in contact from the first
    // sample with a constant flexion of −0.2 rad (the object pushes the
    // pad toward +z), the hand jittering: every averaged deflection is
    // exact, so every point lies on the surface.
    let f = straight_finger();
    let mut rng = Rng::new(2008);
    let (th1, th2) = (-0.2, -0.03);
    let samples: Vec<_> = (0..300)
        .map(|k| {
            let phi = (150.0 - 120.0 * k as f64 / 299.0).to_radians();
            let rot = hand_rotation(phi, jitter(&mut rng, 0.02));
            let hand = hand_touching(surface(phi, 0.01, 0.0), rot, th1, th2);
            sample(k as f64 * 1e-3, hand, flex(th1, th2))
        })
        .collect();
    let r = trace(&f, &samples, &TraceOptions::default()).unwrap();
    assert!(r.contact.iter().all(|&c| c));
    for p in points(&r) {
        let radial = Vector3::new(p.x - CENTER.x, 0.0, p.z - CENTER.z).norm();
        assert!((radial - RADIUS).abs() < 1e-12);
    }
    let fit = fit_circle(&points(&r), &Vector3::y()).unwrap();
    assert!((fit.diameter - 0.127).abs() < 1e-6, "{}", fit.diameter);
    assert!((fit.center[0] - CENTER.x).abs() < 1e-9 && (fit.center[2] - CENTER.z).abs() < 1e-9);
}

/// Three passes like the paper's Fig. 6: free air, a sweep in contact
/// whose flexion ramps up, wavers and ramps down, free air again.
/// Measured deflections carry 0.2° of noise on every axis, the measured
/// hand position 0.05 mm.
fn noisy_passes(
    rng: &mut Rng,
    ramp_len: f64,
    noise: f64,
    period: f64,
) -> (Vec<TraceSample>, Vec<bool>) {
    passes(rng, ramp_len, noise, 0.05e-3, period)
}

/// [`noisy_passes`] with `hand_noise` m of noise on the measured hand
/// position.
fn passes(
    rng: &mut Rng,
    ramp_len: f64,
    noise: f64,
    hand_noise: f64,
    period: f64,
) -> (Vec<TraceSample>, Vec<bool>) {
    let (free, touch) = (100, 1000);
    let deg = 1f64.to_radians();
    let (mut samples, mut truth) = (Vec::new(), Vec::new());
    for (pass, y) in [-0.02, 0.0, 0.02].into_iter().enumerate() {
        for k in 0..free + touch + free {
            let s = (k as f64 - free as f64) / (touch - 1) as f64;
            let phi = (150.0 - 120.0 * s.clamp(0.0, 1.0)).to_radians();
            let in_contact = (free..free + touch).contains(&k);
            let ramp = |x: f64| (x / ramp_len).clamp(0.0, 1.0);
            let envelope = if in_contact {
                ramp(s).min(ramp(1.0 - s))
            } else {
                0.0
            };
            let th1 = -12.0
                * deg
                * envelope
                * (1.0 + 0.1 * (k as f64 / period * std::f64::consts::TAU).sin());
            let th2 = 0.1 * th1;
            let rot = hand_rotation(phi, jitter(rng, 0.01));
            let lift = if in_contact { 0.0 } else { 0.02 };
            let mut hand = hand_touching(surface(phi, y, lift), rot, th1, th2);
            hand.translation.vector += jitter(rng, hand_noise);
            let mut joints = flex(th1, th2);
            for j in &mut joints {
                *j += jitter(rng, noise * deg);
            }
            let t = ((pass * (touch + 2 * free) + k) as f64) * 1e-3;
            samples.push(sample(t, hand, joints));
            truth.push(in_contact);
        }
    }
    (samples, truth)
}

#[test]
fn noisy_passes_over_the_cylinder_give_127_mm_within_half_a_millimetre() {
    let f = straight_finger();
    let mut rng = Rng::new(127);
    let (samples, truth) = noisy_passes(&mut rng, 0.15, 0.2, 2000.0);
    let r = trace(&f, &samples, &TraceOptions::default()).unwrap();
    // Detection: never in contact in free air; in contact over most of
    // each sweep (all but the ends of the ramps, below 7.2°: about 18 %).
    let false_contacts = r
        .contact
        .iter()
        .zip(&truth)
        .filter(|(c, t)| **c && !**t)
        .count();
    assert_eq!(false_contacts, 0);
    let hits = r.contact.iter().filter(|c| **c).count();
    assert!(hits > 3 * 700 && hits < 3 * 1000, "{hits}");
    let fit = fit_circle(&points(&r), &Vector3::y()).unwrap();
    assert!(
        (fit.diameter - 0.127).abs() < 0.5e-3,
        "diameter {} mm",
        fit.diameter_mm
    );
    // Each point carries its own sample's noise: 0.2° on each axis of
    // both joints, on levers of 0.045–0.115 m, is about 0.4 mm RMS across
    // the surface, with 0.05 mm of hand noise beside it.
    assert!(
        fit.rms_residual > 0.2e-3 && fit.rms_residual < 0.6e-3,
        "rms {} mm",
        fit.rms_residual_mm
    );
    // The free cylinder finds the axis too.
    let cyl = fit_cylinder(&points(&r), None).unwrap();
    assert!(cyl.axis[1].abs() > (1.0 - 1e-4), "{:?}", cyl.axis);
    assert!(
        (cyl.diameter - 0.127).abs() < 1e-3,
        "cylinder diameter {} mm",
        cyl.diameter_mm
    );
}

#[test]
fn noise_free_ramps_in_and_out_of_contact_trace_the_exact_surface() {
    // Exact deflections and hand poses, the flexion ramping up over 5 % of
    // each sweep, wavering, and ramping down: the trailing average lags
    // the flexion there, but it only decides contact; every point is its
    // own sample's tip, on the surface.
    let f = straight_finger();
    let mut rng = Rng::new(3);
    let (samples, _) = passes(&mut rng, 0.05, 0.0, 0.0, 300.0);
    let r = trace(&f, &samples, &TraceOptions::default()).unwrap();
    assert!(r.points.len() > 2000, "{}", r.points.len());
    for p in points(&r) {
        let radial = Vector3::new(p.x - CENTER.x, 0.0, p.z - CENTER.z).norm();
        assert!(
            (radial - RADIUS).abs() < 1e-6,
            "{} mm off",
            (radial - RADIUS) * 1e3
        );
    }
    let fit = fit_circle(&points(&r), &Vector3::y()).unwrap();
    assert!(
        (fit.radius - RADIUS).abs() < 1e-6,
        "radius {} m",
        fit.radius
    );
}

#[test]
fn window_centre_timing_removes_the_lag_of_the_trailing_average() {
    // A contact force wavering with a 400-sample period. Points from the
    // trailing average with the sample's own hand pose would lie up to
    // 0.115 m × 0.085° ≈ 0.17 mm off the surface, in a pattern that biases
    // the diameter; `window_centre` pairs each average with the hand pose
    // at the window's centre, which removes the linear lag. The sample's
    // own deflections have no lag at all.
    let f = straight_finger();
    let mut rng = Rng::new(400);
    let (samples, _) = noisy_passes(&mut rng, 0.15, 0.0, 400.0);
    let o = TraceOptions::default();
    let bias = |timing| {
        let r = trace_timed(&f, &samples, &o, timing).unwrap();
        fit_circle(&points(&r), &Vector3::y()).unwrap().diameter - 0.127
    };
    let (own, centred) = (bias(HandTiming::Sample), bias(HandTiming::WindowCentre));
    // Only the 0.05 mm of hand-position noise is left on the own-sample
    // points.
    assert!(own.abs() < 0.05e-3, "own-sample bias {own}");
    assert!(centred.abs() < 0.15e-3, "centred bias {centred}");
}

#[test]
fn window_centre_pose_is_the_middle_sample_or_the_mean_of_two() {
    let s = |x: f64| sample(0.0, Isometry3::translation(x, 0.0, 0.0), flex(0.0, 0.0));
    let samples: Vec<_> = (0..12).map(|i| s(i as f64)).collect();
    let x = |n: usize, w: usize| window_centre_pose(&samples[..n], w).translation.vector.x;
    assert_eq!(x(1, 10), 0.0); // one sample: itself
    assert_eq!(x(3, 10), 1.0); // 0, 1, 2
    assert_eq!(x(4, 10), 1.5); // 0..=3
    assert_eq!(x(12, 10), 6.5); // 2..=11
    assert_eq!(x(12, 5), 9.0); // 7..=11
    assert_eq!(x(12, 1), 11.0);
}
