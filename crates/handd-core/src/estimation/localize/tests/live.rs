//! Tests of the recursive localiser on synthetic contacts: readings in
//! exact static equilibrium ([`crate::estimation::localize::synth`], through the independent
//! forward model `equilibrium_deflections`), with seeded Gaussian noise
//! where it says so. Expectations are the synthetic truth.

use nalgebra::{UnitQuaternion, Vector3};

use crate::estimation::localize::live::{
    JointNoise, LiveLocalizer, LiveOptions, LiveStatus, cone_violation, within_cone,
};
use crate::estimation::localize::synth::{contact_reading, rocking_readings, rocking_rotation};
use crate::estimation::localize::{ANGLE_NOISE, Reading};
use crate::estimation::model::{Face, FaceRef, Finger, default_finger};
use crate::sim::rng::SimRng;

const OBJECT: Vector3<f64> = Vector3::new(0.31, -0.04, 0.12);
const ROCK: f64 = 5.0 * std::f64::consts::PI / 180.0;

fn base() -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.8))
}

/// Weights only: noise-free readings with a systematic-only model are
/// solved exactly (no regressor-noise correction applies).
fn weights_only(finger: &Finger) -> Vec<JointNoise> {
    weights_of(finger, ANGLE_NOISE)
}

/// [`weights_only`] with a calibration error of `sd` (rad) on every axis.
fn weights_of(finger: &Finger, sd: f64) -> Vec<JointNoise> {
    vec![
        JointNoise {
            white: [0.0; 3],
            systematic: [sd; 3],
            blind: [0.0; 3],
        };
        finger.links.len()
    ]
}

/// A point of `face` (fractions `u`, `v` of its two in-plane extents, kept
/// 1.5 mm from the edges), and the face's outward normal in the hand frame
/// with the finger at rest.
fn face_point(finger: &Finger, face: FaceRef, u: f64, v: f64) -> (Vector3<f64>, Vector3<f64>) {
    let geometry = &finger.links[face.link].geometry;
    let (normal, mut q) = geometry.face_plane(face.face);
    for ((axis, lo, hi), s) in geometry.face_extent(face.face).into_iter().zip([u, v]) {
        q[axis] = lo + 1.5e-3 + (hi - lo - 3e-3) * s;
    }
    let rest = crate::estimation::kinematics::forward(
        finger,
        &nalgebra::Isometry3::identity(),
        &vec![Vector3::zeros(); finger.links.len()],
    )
    .unwrap();
    let n_hand = rest.link_rotation(face.link) * normal;
    (q, n_hand)
}

/// Two unit axes perpendicular to `n` (and to each other).
fn rocking_axes(n: &Vector3<f64>) -> [Vector3<f64>; 2] {
    let a = n
        .cross(&Vector3::y())
        .try_normalize(1e-6)
        .unwrap_or_else(|| n.cross(&Vector3::x()).normalize());
    [a, n.cross(&a).normalize()]
}

/// Pressing into a face with outward normal `n` (hand frame): `mag` N
/// along −n with a tangential part of 0.2 of it.
fn press(n: &Vector3<f64>, mag: f64) -> Vector3<f64> {
    let [t, _] = rocking_axes(n);
    (-n + t * 0.2).normalize() * mag
}

fn feed(
    loc: &mut LiveLocalizer,
    finger: &Finger,
    readings: &[Reading],
    noise: &[JointNoise],
) -> LiveStatus {
    let mut last = None;
    for r in readings {
        last = Some(loc.update(finger, r, noise));
    }
    last.expect("at least one reading")
}

fn with_noise(readings: &mut [Reading], rng: &mut SimRng, sigma: f64) {
    for r in readings {
        for th in &mut r.joints {
            for k in 0..3 {
                th[k] += rng.normal(sigma);
            }
        }
    }
}

#[test]
fn noise_free_readings_give_the_point_on_every_face() {
    let f = default_finger("f");
    let noise = weights_only(&f);
    let mut other_best = Vec::new();
    for (k, face) in f.all_faces().into_iter().enumerate() {
        let (u, v) = (0.2 + 0.05 * k as f64, 0.7 - 0.04 * k as f64);
        let (q, n) = face_point(&f, face, u, v);
        let readings = rocking_readings(
            &f,
            face.link,
            &q,
            &OBJECT,
            &base(),
            rocking_axes(&n),
            ROCK,
            &press(&n, 0.1),
            100,
        )
        .unwrap();
        let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
        let status = feed(&mut loc, &f, &readings, &noise);
        let h = loc.hypotheses().find(|h| h.face == face).unwrap();
        assert!(h.determined() && h.consistent(), "{face:?}: {h:?}");
        let err = (h.point.unwrap() - OBJECT).norm();
        assert!(err < 1e-6, "{face:?}: {err:e} m");
        // Noise-free: zero but for the cancellation in s − 2bᵀc + cᵀAc.
        assert!(h.residual.unwrap() < 1e-4, "{face:?}: {h:?}");
        // Another answer, where the friction test could not tell the faces
        // apart: its twice radius must cover the truth.
        let covered = status.best.is_some_and(|b| {
            let answer = loc.hypotheses().find(|o| o.face == b.face).unwrap();
            answer.friction_within_errors && (b.point - OBJECT).norm() <= 2.0 * b.uncertainty
        });
        if status.best.map(|b| b.face) != Some(face) && !covered {
            other_best.push((face, status.best.map(|b| b.face)));
        }
    }
    // The true face is the best answer (or covered by it), except where
    // another face explains the readings as well (none of the pads).
    assert!(
        other_best.iter().all(|(f, _)| f.face != Face::NegZ),
        "{other_best:?}"
    );
    assert!(other_best.len() <= 2, "{other_best:?}");
}

/// Random pad contacts with 0.3° white noise: the 1-σ radius covers the
/// error as a 3-D Gaussian's would (≥ 90 % within 2σ), and 200 readings of a
/// ±5° rocking give the point to about a millimetre.
#[test]
fn the_uncertainty_covers_the_error_under_white_noise() {
    let f = default_finger("f");
    let noise = vec![JointNoise::white(ANGLE_NOISE); 2];
    let mut rng = SimRng::new(7);
    let (mut within, mut errors, mut best_right) = (0usize, Vec::new(), 0usize);
    let cases = 120;
    for case in 0..cases {
        let face = FaceRef {
            link: case % 2,
            face: Face::NegZ,
        };
        let (q, n) = face_point(&f, face, rng.uniform(), rng.uniform());
        let base = base()
            * UnitQuaternion::from_scaled_axis(Vector3::new(
                rng.normal(0.5),
                rng.normal(0.5),
                rng.normal(0.5),
            ));
        let mut readings = rocking_readings(
            &f,
            face.link,
            &q,
            &OBJECT,
            &base,
            rocking_axes(&n),
            ROCK,
            &press(&n, rng.range(0.05, 0.3)),
            200,
        )
        .unwrap();
        with_noise(&mut readings, &mut rng, ANGLE_NOISE);
        let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
        let status = feed(&mut loc, &f, &readings, &noise);
        best_right += usize::from(status.best.map(|b| b.face) == Some(face));
        let h = loc.hypotheses().find(|h| h.face == face).unwrap();
        if status.best.map(|b| b.face) != Some(face) {
            let err = |p: Option<Vector3<f64>>| p.map(|p| (p - OBJECT).norm() * 1e3);
            eprintln!(
                "case {case} {face:?}: true ρ {:?} {:?} err {:?} mm; best {:?}",
                h.residual,
                h.verdict,
                err(h.point),
                status
                    .best
                    .map(|b| (b.face, b.residual, (b.point - OBJECT).norm() * 1e3)),
            );
        }
        let (Some(p), Some(r)) = (h.point, h.uncertainty) else {
            panic!("case {case}: {h:?}");
        };
        let err = (p - OBJECT).norm();
        within += usize::from(err <= 2.0 * r);
        errors.push(err);
    }
    errors.sort_by(f64::total_cmp);
    let coverage = within as f64 / cases as f64;
    let median = errors[cases / 2];
    assert!(coverage >= 0.9, "coverage {coverage}, median {median}");
    assert!(median < 1.5e-3, "median {median}");
    assert!(best_right as f64 >= 0.9 * cases as f64, "{best_right}");
}

/// A calibration error is the same in every reading of a contact: it does
/// not average out, and the radius says so.
#[test]
fn the_uncertainty_covers_a_systematic_error() {
    let f = default_finger("f");
    let (white, systematic) = (0.02f64.to_radians(), ANGLE_NOISE);
    let noise = vec![
        JointNoise {
            white: [white; 3],
            systematic: [systematic; 3],
            blind: [0.0; 3],
        };
        2
    ];
    let mut rng = SimRng::new(11);
    let (mut within, mut radii) = (0usize, Vec::new());
    let cases = 120;
    for case in 0..cases {
        let face = FaceRef {
            link: case % 2,
            face: Face::NegZ,
        };
        let (q, n) = face_point(&f, face, rng.uniform(), rng.uniform());
        let mut readings = rocking_readings(
            &f,
            face.link,
            &q,
            &OBJECT,
            &base(),
            rocking_axes(&n),
            ROCK,
            &press(&n, rng.range(0.05, 0.3)),
            400,
        )
        .unwrap();
        let bias: Vec<Vector3<f64>> = (0..2)
            .map(|_| Vector3::from_fn(|_, _| rng.normal(systematic)))
            .collect();
        for r in &mut readings {
            for (th, b) in r.joints.iter_mut().zip(&bias) {
                *th += b;
            }
        }
        with_noise(&mut readings, &mut rng, white);
        let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
        feed(&mut loc, &f, &readings, &noise);
        let h = loc.hypotheses().find(|h| h.face == face).unwrap();
        let err = (h.point.unwrap() - OBJECT).norm();
        let r = h.uncertainty.unwrap();
        within += usize::from(err <= 2.0 * r);
        radii.push(r);
        if case < 12 {
            eprintln!(
                "case {case} {face:?}: err {:.3} mm radius {:.3} mm ρ {:?} err vector {:?} bias {:?}",
                err * 1e3,
                r * 1e3,
                h.residual,
                (h.point.unwrap() - OBJECT) * 1e3,
                bias.iter()
                    .map(|b| b.map(f64::to_degrees))
                    .collect::<Vec<_>>()
            );
        }
    }
    let coverage = within as f64 / cases as f64;
    // A correct linear model would cover 95–99 %; the systematic terms are
    // linearised at the running estimate, and with white noise a fifteenth
    // of the bias (a worst case: the pipeline never assumes less than a
    // quarter) distal contacts come out about 10 % optimistic.
    assert!(coverage >= 0.85, "coverage {coverage}");
    // More readings would not shrink it: the radius stays at the bias's
    // effect (a few tenths of a millimetre), not white noise's.
    radii.sort_by(f64::total_cmp);
    assert!(radii[cases / 2] > 2e-4, "{radii:?}");
}

/// The contact slides 10 mm along the distal pad (and over the object) in
/// 2 s while the hand rocks, with 0.3° noise: with a 0.2 s memory the live
/// point follows it within the lag of its memory (v · τ = 1 mm) and the
/// noise; without forgetting it stays behind.
#[test]
fn a_sliding_contact_is_tracked() {
    let f = default_finger("f");
    let noise = vec![JointNoise::white(ANGLE_NOISE); 2];
    let face = FaceRef {
        link: 1,
        face: Face::NegZ,
    };
    let (q0, n) = face_point(&f, face, 0.15, 0.5);
    let axes = rocking_axes(&n);
    // Over the object along the pad's length.
    let along = base() * (f.links[1].joint.orientation.to_unit() * Vector3::x());
    let rate = 1000.0;
    let track = |memory_s: f64| -> (Vec<f64>, f64) {
        let opts = LiveOptions {
            forgetting: LiveOptions::forgetting_for(memory_s, rate),
            ..LiveOptions::default()
        };
        let mut loc = LiveLocalizer::new(&f, Some(&[face]), opts).unwrap();
        let mut rng = SimRng::new(17);
        let mut late = Vec::new();
        let mut last = 0.0;
        for k in 0..2000 {
            let t = k as f64 / rate;
            let slide = Vector3::new(0.005 * t, 0.0, 0.0);
            let rot = rocking_rotation(&base(), axes, ROCK, (t * 4.0).fract());
            let c = OBJECT + along * slide.x;
            let mut r = vec![
                contact_reading(&f, 1, &(q0 + slide), &c, &rot, &(rot * press(&n, 0.2))).unwrap(),
            ];
            with_noise(&mut r, &mut rng, ANGLE_NOISE);
            let st = loc.update(&f, &r[0], &noise);
            if k >= 1000 {
                late.push(st.best.map_or(f64::INFINITY, |b| (b.point - c).norm()));
                let h = loc.hypotheses().next().unwrap();
                last = h.point.map_or(f64::INFINITY, |p| (p - c).norm());
            }
        }
        late.sort_by(f64::total_cmp);
        (late, last)
    };
    let (late, _) = track(0.2);
    let median = late[late.len() / 2];
    assert!(median < 2e-3, "with forgetting: median {median}");
    // Reported (consistent) nearly throughout.
    assert!(late[late.len() * 9 / 10].is_finite(), "{late:?}");
    let (_, last) = track(f64::INFINITY);
    assert!(last > 3e-3, "without forgetting: {last}");
}

#[test]
fn a_reset_forgets_the_previous_contact() {
    let f = default_finger("f");
    let noise = weights_only(&f);
    let contact = |face: FaceRef, u: f64, at: Vector3<f64>| {
        let (q, n) = face_point(&f, face, u, 0.5);
        rocking_readings(
            &f,
            face.link,
            &q,
            &at,
            &base(),
            rocking_axes(&n),
            ROCK,
            &press(&n, 0.1),
            100,
        )
        .unwrap()
    };
    let distal = FaceRef {
        link: 1,
        face: Face::NegZ,
    };
    let first = contact(distal, 0.2, OBJECT);
    let second_at = OBJECT + Vector3::new(0.0, 0.03, 0.0);
    let second = contact(distal, 0.8, second_at);
    let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
    feed(&mut loc, &f, &first, &noise);
    loc.reset();
    assert_eq!(loc.readings(), 0);
    assert!(
        loc.hypotheses()
            .all(|h| h.point.is_none() && !h.determined())
    );
    let st = feed(&mut loc, &f, &second, &noise);
    assert_eq!(st.readings, second.len());
    let best = st.best.unwrap();
    assert!((best.point - second_at).norm() < 1e-6, "{best:?}");
    // Without the reset the two contacts mix.
    let mut mixed = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
    feed(&mut mixed, &f, &first, &noise);
    let st = feed(&mut mixed, &f, &second, &noise);
    let h = mixed.hypotheses().find(|h| h.face == distal).unwrap();
    let err = h.point.map_or(f64::INFINITY, |p| (p - second_at).norm());
    assert!(err > 1e-3 || !h.consistent(), "{err} {st:?}");
}

/// Without motion a proximal contact is a line on the pad (one face plane,
/// one torque plane): it is not reported.
#[test]
fn a_still_hand_does_not_determine_a_proximal_contact() {
    let f = default_finger("f");
    let face = FaceRef {
        link: 0,
        face: Face::NegZ,
    };
    let (q, n) = face_point(&f, face, 0.5, 0.4);
    let r = contact_reading(&f, 0, &q, &OBJECT, &base(), &(base() * press(&n, 0.1))).unwrap();
    let mut rng = SimRng::new(3);
    let mut readings = vec![r; 500];
    with_noise(&mut readings, &mut rng, 0.01f64.to_radians());
    let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
    let noise = vec![JointNoise::white(0.01f64.to_radians()); 2];
    feed(&mut loc, &f, &readings, &noise);
    let h = loc.hypotheses().find(|h| h.face == face).unwrap();
    assert!(!h.determined(), "{h:?}");
}

/// Deflections in equilibrium with several contacts `(link, q, force)` (q
/// in the link frame, force world): every joint balances the torques of the
/// contacts on it and distal to it, with the kinematics moving with θ.
fn equilibrium_of(
    f: &Finger,
    hand: &nalgebra::Isometry3<f64>,
    contacts: &[(usize, Vector3<f64>, Vector3<f64>)],
) -> Vec<Vector3<f64>> {
    let mut th = vec![Vector3::zeros(); f.links.len()];
    for _ in 0..400 {
        let pose = crate::estimation::kinematics::forward(f, hand, &th).unwrap();
        th = (0..f.links.len())
            .map(|j| {
                let tau: Vector3<f64> = contacts
                    .iter()
                    .filter(|(l, _, _)| *l >= j)
                    .map(|(l, q, fw)| (pose.to_world(*l, q) - pose.pivot(j)).cross(fw))
                    .sum();
                let k = f.links[j].joint.stiffness_matrix().try_inverse().unwrap();
                k * (pose.rest_rotation(j).inverse() * tau)
            })
            .collect();
    }
    th
}

/// Two contacts, on the distal pad (the hand rocking about it) and on the
/// back of the proximal link pushing the other way (the joints deflect
/// against each other, the paper's antagonistic case), are not one contact
/// on any face: no hypothesis is consistent. (Not every second contact is
/// seen: one in the finger's plane of flexion that does not reverse a joint
/// is explained by one force at the distal point with a different component
/// along its lever.)
#[test]
fn two_contacts_are_inconsistent_with_every_face() {
    let f = default_finger("f");
    let noise = vec![JointNoise::white(ANGLE_NOISE); 2];
    let distal = FaceRef {
        link: 1,
        face: Face::NegZ,
    };
    let back = FaceRef {
        link: 0,
        face: Face::PosZ,
    };
    let (q1, n1) = face_point(&f, distal, 0.6, 0.5);
    let (q0, n0) = face_point(&f, back, 0.5, 0.5);
    let mut rng = SimRng::new(5);
    let axes = rocking_axes(&n1);
    let mut readings = Vec::new();
    for k in 0..400 {
        let rot = rocking_rotation(&base(), axes, ROCK, k as f64 / 400.0);
        let turned = nalgebra::Isometry3::from_parts(nalgebra::Translation3::identity(), rot);
        // From behind the proximal link (its +z face), against the distal
        // press: the joints deflect against each other.
        let second = rot * (-n0 * 0.4 + Vector3::y() * 0.1);
        let contacts = [(1, q1, rot * press(&n1, 0.1)), (0, q0, second)];
        let joints = equilibrium_of(&f, &turned, &contacts);
        let pose = crate::estimation::kinematics::forward(&f, &turned, &joints).unwrap();
        let shift = OBJECT - pose.to_world(1, &q1);
        readings.push(Reading {
            hand: nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(shift), rot),
            joints,
            tendon: Vec::new(),
        });
    }
    // The single-contact case of the same motion is consistent.
    let single: Vec<Reading> = readings
        .iter()
        .map(|r| {
            let rot = r.hand.rotation;
            contact_reading(&f, 1, &q1, &OBJECT, &rot, &(rot * press(&n1, 0.1))).unwrap()
        })
        .collect();
    for (set, expect_consistent) in [(single, true), (readings, false)] {
        let mut set = set;
        with_noise(&mut set, &mut rng, ANGLE_NOISE);
        let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
        let st = feed(&mut loc, &f, &set, &noise);
        for h in loc.hypotheses().filter(|h| h.determined()) {
            eprintln!("{:?} ρ {:?} {:?}", h.face, h.residual, h.verdict);
        }
        assert!(st.determined > 0, "{st:?}");
        assert_eq!(st.consistent > 0, expect_consistent, "{st:?}");
    }
}

#[test]
fn the_friction_cone_by_hand() {
    let n = Vector3::z();
    // Pressing with a tangential part of half the normal one.
    let f = Vector3::new(0.5, 0.0, -1.0);
    assert!(within_cone(&f, None, &n, 1.0));
    assert!(!within_cone(&f, None, &n, 0.4));
    assert!(!within_cone(&-f, None, &n, 10.0));
    // An unobservable axis in the face plane cannot change the normal part.
    let x = Vector3::x();
    assert!(within_cone(
        &Vector3::new(0.0, 0.0, -1.0),
        Some(&x),
        &n,
        0.1
    ));
    assert!(!within_cone(
        &Vector3::new(0.0, 0.0, 1.0),
        Some(&x),
        &n,
        10.0
    ));
    // An axis at 45° to the face: adding −λ of it presses, with a ratio
    // that falls to 1 as λ grows, so μ = 1.2 admits it and μ ≤ 1 does not.
    let u = Vector3::new(1.0, 0.0, 1.0).normalize();
    let pull = Vector3::new(0.0, 0.0, 0.1);
    assert!(within_cone(&pull, Some(&u), &n, 1.2));
    assert!(!within_cone(&pull, Some(&u), &n, 1.0));
    assert!(!within_cone(&pull, Some(&u), &n, 0.9));
    // A steeper axis (60° from the face) reaches inside a cone of μ = 0.9:
    // tan 30° = 0.58.
    let steep = Vector3::new(0.5, 0.0, 3f64.sqrt() / 2.0);
    assert!(within_cone(&pull, Some(&steep), &n, 0.9));
    assert!(!within_cone(&pull, Some(&steep), &n, 0.5));
}

/// `cone_violation`'s least excess over the unobservable axis, against a
/// search over λ (a fine grid, then golden sections), and its verdict
/// against `within_cone`'s (the quadratic's roots) on random forces, axes
/// and friction coefficients.
#[test]
fn the_least_friction_excess_agrees_with_a_search_and_with_the_cone() {
    let mut rng = SimRng::new(5);
    let unit = |rng: &mut SimRng| {
        Vector3::new(rng.normal(1.0), rng.normal(1.0), rng.normal(1.0)).normalize()
    };
    let (mut inside, mut outside) = (0, 0);
    for case in 0..400 {
        let n = unit(&mut rng);
        let force = unit(&mut rng) * rng.range(0.1, 3.0);
        let u = (case % 2 == 0).then(|| unit(&mut rng));
        let mu = rng.range(0.2, 1.5);
        let excess = |l: f64| {
            let f = force + u.unwrap_or_else(Vector3::zeros) * l;
            let a = -f.dot(&n);
            (f + n * a).norm() - mu * a
        };
        let got = cone_violation(&force, u.as_ref(), &n, mu);
        let verdict = within_cone(&force, u.as_ref(), &n, mu);
        match got {
            None => {
                // Unbounded below: far along the axis the force is inside.
                assert!(u.is_some() && verdict, "{case}");
                assert!(excess(1e6) < -1e3 || excess(-1e6) < -1e3, "{case}");
                inside += 1;
            }
            Some((least, grad)) => {
                assert_eq!(least <= 0.0, verdict, "{case}: {least}");
                if least <= 0.0 {
                    inside += 1;
                } else {
                    outside += 1;
                }
                let searched = match u {
                    None => excess(0.0),
                    Some(_) => {
                        // Convex in λ: golden sections over a wide bracket.
                        let (mut lo, mut hi) = (-1e4, 1e4);
                        for _ in 0..200 {
                            let (m1, m2) = (lo + (hi - lo) * 0.382, hi - (hi - lo) * 0.382);
                            if excess(m1) < excess(m2) {
                                hi = m2
                            } else {
                                lo = m1
                            }
                        }
                        excess(0.5 * (lo + hi))
                    }
                };
                assert!(
                    (least - searched).abs() < 1e-9,
                    "{case}: {least} vs {searched}"
                );
                // The gradient in the force: the least excess's own central
                // differences (off the cone's axis, where it is smooth).
                if let Some(u) = u {
                    assert!(grad.dot(&u).abs() < 1e-6, "{case}: {grad} ⟂ {u}");
                }
                let t_part = force - n * force.dot(&n);
                if t_part.norm() > 1e-3 {
                    for k in 0..3 {
                        let mut e = Vector3::zeros();
                        e[k] = 1e-6;
                        let at =
                            |f: Vector3<f64>| cone_violation(&f, u.as_ref(), &n, mu).unwrap().0;
                        let numeric = (at(force + e) - at(force - e)) / 2e-6;
                        assert!((numeric - grad[k]).abs() < 1e-5, "{case}: {k}");
                    }
                }
            }
        }
    }
    assert!(inside > 50 && outside > 50, "{inside} {outside}");
    // By hand, n = z. An axis at 45° to the face with μ = 1 (c = −1): the
    // excess falls towards −μ (a + b l₀) far along it without reaching it.
    // A pull of 0.1 N: l₀ = 0, so the bound is 0.1 N: outside.
    let n = Vector3::z();
    let u = Vector3::new(1.0, 0.0, 1.0).normalize();
    let pull = Vector3::new(0.0, 0.0, 0.1);
    let (least, _) = cone_violation(&pull, Some(&u), &n, 1.0).unwrap();
    assert!((least - 0.1).abs() < 1e-12, "{least}");
    // A press of 0.1 N along −z with the same axis: the bound is −0.1 N.
    let (least, _) = cone_violation(&-pull, Some(&u), &n, 1.0).unwrap();
    assert!((least + 0.1).abs() < 1e-12, "{least}");
    // μ = 1.2 (c < −1): unbounded below, inside.
    assert!(cone_violation(&pull, Some(&u), &n, 1.2).is_none());
    // An axis along the normal frees the normal part: inside.
    assert!(cone_violation(&pull, Some(&n), &n, 0.5).is_none());
    // An axis in the face plane (c = 0): the tangential part along it is
    // free, the excess is the rest: |(0, 0.3)| − 0.5·1 = −0.2.
    let f = Vector3::new(0.4, 0.3, -1.0);
    let (least, _) = cone_violation(&f, Some(&Vector3::x()), &n, 0.5).unwrap();
    assert!((least + 0.2).abs() < 1e-12, "{least}");
}

/// A press of 1 N on the proximal pad with the force on the edge of the
/// friction cone sideways (the pad slipping on the object), read through
/// a base joint whose calibration errs by a constant 0.5° of twist and of
/// abduction, each sign: the noise model says the calibration may err by
/// that much. The pad is the answer, at the point, in every case; without
/// the allowance for the force's error (`friction_sigmas` 0, the negative
/// control) a bias that tilts the fitted force outward gets the pad
/// rejected by its friction.
#[test]
fn the_friction_test_allows_for_the_calibrations_error() {
    let f = default_finger("f");
    let pad = FaceRef {
        link: 0,
        face: f.links[0].pad,
    };
    let (q, n) = face_point(&f, pad, 0.6, 0.5);
    let rest = crate::estimation::kinematics::forward(
        &f,
        &nalgebra::Isometry3::identity(),
        &[Vector3::zeros(); 2],
    )
    .unwrap();
    // Sideways: across the lever, which the unobservable axis cannot undo.
    let lever = rest.to_world(0, &q) - rest.to_world(0, &Vector3::zeros());
    let side = n.cross(&lever).normalize();
    let force = (-n + side).normalize();
    let clean = rocking_readings(
        &f,
        0,
        &q,
        &OBJECT,
        &base(),
        rocking_axes(&n),
        ROCK,
        &force,
        400,
    )
    .unwrap();
    let sd = 0.5f64.to_radians();
    let noise = weights_of(&f, sd);
    let mut rejected_without = 0;
    for (twist, abduction) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let bias = Vector3::new(twist, abduction, 0.0) * sd;
        let mut readings = clean.clone();
        for r in &mut readings {
            r.joints[0] += bias;
        }
        let run = |friction_sigmas: f64| {
            let opts = LiveOptions {
                friction_sigmas,
                ..LiveOptions::default()
            };
            let mut loc = LiveLocalizer::new(&f, None, opts).unwrap();
            let status = feed(&mut loc, &f, &readings, &noise);
            let h = loc.hypotheses().find(|h| h.face == pad).unwrap().clone();
            (status, h)
        };
        let (status, h) = run(LiveOptions::default().friction_sigmas);
        let best = status.best.expect("an answer");
        assert_eq!(best.face, pad, "{bias}: {h:?}");
        let err = (best.point - OBJECT).norm();
        assert!(
            err < 2e-3 && err <= 2.0 * best.uncertainty,
            "{bias}: {err} {best:?}"
        );
        let (_, h) = run(0.0);
        rejected_without += usize::from(h.verdict.friction.is_some());
    }
    assert!(rejected_without > 0);
}

/// A second of readings at 1 kHz, 1.25 cycles of ±5° rocking, of the pad
/// of `link` pressed on a sphere of `radius` (centre `OBJECT`): the last
/// one at the end of a swing, the contact farthest from its mean. With
/// each reading's true contact, o − ρ n for the pad's normal n of that
/// reading.
fn rolling_readings(
    f: &Finger,
    link: usize,
    radius: f64,
) -> (FaceRef, Vec<Reading>, Vec<Vector3<f64>>) {
    use crate::estimation::force::equilibrium_deflections;
    use crate::estimation::kinematics::forward;
    use nalgebra::{Isometry3, Translation3};
    let face = FaceRef {
        link,
        face: f.links[link].pad,
    };
    let (q, n) = face_point(f, face, 0.4, 0.6);
    let axes = rocking_axes(&n);
    let force_hand = press(&n, 0.2);
    let outward = f.links[link].geometry.face_plane(face.face).0;
    let (readings, contacts) = (0..1000)
        .map(|k| {
            let rot = rocking_rotation(&base(), axes, ROCK, k as f64 / 800.0);
            let force = rot * force_hand;
            // The pad's normal at this orientation and load (the hand's
            // position does not change either).
            let turned = Isometry3::from_parts(Translation3::identity(), rot);
            let joints = equilibrium_deflections(f, &turned, link, &q, &force).unwrap();
            let pose = forward(f, &turned, &joints).unwrap();
            let c = OBJECT - pose.link_rotation(link) * outward * radius;
            (contact_reading(f, link, &q, &c, &rot, &force).unwrap(), c)
        })
        .unzip();
    (face, readings, contacts)
}

/// A localiser of `face` alone after `readings`.
fn last_status(
    f: &Finger,
    face: FaceRef,
    readings: &[Reading],
    noise: &[JointNoise],
    opts: LiveOptions,
) -> LiveStatus {
    let mut loc = LiveLocalizer::new(f, Some(&[face]), opts).unwrap();
    feed(&mut loc, f, readings, noise)
}

/// A pad pressed on a sphere of 6 mm radius and rocked ±5°: the contact
/// moves over the sphere, 0.5–1 mm over the motion. With the rolling model
/// the reported point is the contact of the latest reading, exactly; a
/// localiser of a point fixed in the world (`rolling_sd` 0) is a tenth of a
/// millimetre or more off it, on either pad.
#[test]
fn a_contact_moving_over_a_sphere_is_followed() {
    let f = default_finger("f");
    let noise = weights_only(&f);
    for link in 0..f.links.len() {
        let (face, readings, contacts) = rolling_readings(&f, link, 0.006);
        let first = contacts[0];
        let moved = contacts
            .iter()
            .map(|c| (c - first).norm())
            .fold(0.0, f64::max);
        assert!(moved > 4e-4, "the contact moves {moved} m");
        for rolling_sd in [LiveOptions::default().rolling_sd, 0.0] {
            let opts = LiveOptions {
                rolling_sd,
                ..LiveOptions::default()
            };
            let best = last_status(&f, face, &readings, &noise, opts)
                .best
                .expect("a point");
            let err = (best.point - contacts[contacts.len() - 1]).norm();
            if rolling_sd > 0.0 {
                assert!(err < 1e-6, "link {link}, rolling: {err:e} m");
            } else {
                assert!(err > 1e-4, "link {link}, fixed point: {err:e} m");
            }
        }
    }
}

/// A rolling the readings do not show beyond doubt: a pad pressed on a
/// knob of 6 mm rocked ±5° (the contact moves 0.5 mm) with the sensors'
/// white noise. Where the fixed point is reported, its radius reaches the
/// rolling contact's too: wider than the fixed point's own radius (the
/// localiser without the rolling model), by more than half in most cases,
/// and covering the error at least as often.
#[test]
fn an_unshown_rolling_widens_the_uncertainty() {
    let f = default_finger("f");
    let noise = vec![JointNoise::white(ANGLE_NOISE); f.links.len()];
    let (mut widened, mut cases) = (0, 0);
    let (mut covered_with, mut covered_without) = (0, 0);
    for seed in 0..4 {
        let mut rng = SimRng::new(seed);
        for link in 0..f.links.len() {
            let (face, mut readings, contacts) = rolling_readings(&f, link, 0.006);
            with_noise(&mut readings, &mut rng, ANGLE_NOISE);
            let truth = contacts[contacts.len() - 1];
            let fixed_only = LiveOptions {
                rolling_sd: 0.0,
                ..LiveOptions::default()
            };
            let with = last_status(&f, face, &readings, &noise, LiveOptions::default());
            let without = last_status(&f, face, &readings, &noise, fixed_only);
            let (with, without) = (with.best.expect("a point"), without.best.expect("a point"));
            cases += 1;
            assert!(
                with.uncertainty >= without.uncertainty,
                "seed {seed}, link {link}: {} < {}",
                with.uncertainty,
                without.uncertainty
            );
            widened += usize::from(with.uncertainty > 1.5 * without.uncertainty);
            covered_with += usize::from((with.point - truth).norm() <= 2.0 * with.uncertainty);
            covered_without +=
                usize::from((without.point - truth).norm() <= 2.0 * without.uncertainty);
        }
    }
    assert!(2 * widened > cases, "widened in {widened} of {cases}");
    assert!(
        covered_with >= covered_without,
        "covered {covered_with} with the rolling model, {covered_without} without"
    );
}

/// Readings of a press at the point (fractions `u`, `v`) of `link`'s pad,
/// rocked ±5°, the force's magnitude swinging by ±80 % over the motion
/// (the object's stiffness meeting a pad that rocks), 0.1 mrad of white
/// noise added; the readings and the pad's face.
fn swinging_press(f: &Finger, link: usize, u: f64, v: f64, n: usize) -> (Vec<Reading>, FaceRef) {
    let face = FaceRef {
        link,
        face: f.links[link].pad,
    };
    let (q, normal) = face_point(f, face, u, v);
    let axes = rocking_axes(&normal);
    let mut readings: Vec<Reading> = (0..n)
        .map(|k| {
            let s = k as f64 / n as f64;
            let rot = rocking_rotation(&base(), axes, ROCK, s);
            let mag = 0.1 * (1.0 + 0.8 * (std::f64::consts::TAU * 3.0 * s).sin());
            contact_reading(f, link, &q, &OBJECT, &rot, &(rot * press(&normal, mag))).unwrap()
        })
        .collect();
    let mut rng = SimRng::new(17);
    with_noise(&mut readings, &mut rng, 1e-4);
    (readings, face)
}

/// The point of the distal pad nearest its joint's pivot (1.5 mm in from
/// the edges): the fractions (u, v) of [`face_point`].
fn near_the_distal_pivot(f: &Finger) -> (f64, f64) {
    let face = FaceRef {
        link: 1,
        face: f.links[1].pad,
    };
    let mut best = (0.0, 0.0, f64::INFINITY);
    for u in [0.0, 0.5, 1.0] {
        for v in [0.0, 0.5, 1.0] {
            // The link frame's origin is the joint's pivot.
            let d = face_point(f, face, u, v).0.norm();
            if d < best.2 {
                best = (u, v, d);
            }
        }
    }
    (best.0, best.1)
}

/// A distal press close to the distal pivot: the small lever leaves the
/// joint's mean load within its calibration's error (a 2σ bias could fake
/// it), but the rocking swings the force and so the torque, far more than
/// the joint's noise lets an unloaded joint's deflection vary. The joint
/// counts as loaded and the distal pad is preferred. A proximal press with
/// the same noise leaves the distal joint unloaded (the negative control).
#[test]
fn a_load_that_varies_with_the_motion_marks_its_joint_loaded() {
    let f = default_finger("f");
    let (u, v) = near_the_distal_pivot(&f);
    let (readings, face) = swinging_press(&f, 1, u, v, 2000);
    // The distal deflection's mean, against which the bias is set: the mean
    // stands 2σ out of the systematic error, under the 3σ bar.
    let mean = readings.iter().map(|r| r.joints[1]).sum::<Vector3<f64>>() / readings.len() as f64;
    let sys = 0.5 * mean.norm();
    let noise = vec![
        JointNoise {
            white: [1e-4; 3],
            systematic: [sys; 3],
            blind: [0.0; 3],
        };
        2
    ];
    let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
    let status = feed(&mut loc, &f, &readings, &noise);
    assert_eq!(loc.loaded(), &[true, true], "sys {sys:e} rad");
    let best = status.best.expect("a point");
    assert_eq!(best.face, face, "{best:?}");
    assert!((best.point - OBJECT).norm() < 2e-3, "{best:?}");

    let (readings, _) = swinging_press(&f, 0, 0.5, 0.5, 2000);
    let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
    feed(&mut loc, &f, &readings, &noise);
    assert_eq!(loc.loaded(), &[true, false]);
}

/// A base joint read by two sensors misses the deflection's change along
/// one combination of its axes (here mostly twist and abduction, a tenth
/// flexion, which the swinging force moves by degrees): its
/// reading is the truth less that combination's excursion from its mean
/// over the contact, which follows the motion and does not average out.
/// Pads of both links, the force swinging by ±80 %: the radius of a noise
/// model that knows the blind combination covers the error as a 3-D
/// Gaussian's would; one that does not is optimistic (the negative
/// control).
#[test]
fn the_uncertainty_covers_a_change_the_sensors_cannot_see() {
    let f = default_finger("f");
    let n = Vector3::new(0.6, 0.1, 0.8).normalize();
    let noise = |blind: [f64; 3]| {
        vec![
            JointNoise {
                white: [1e-4; 3],
                systematic: [1e-4; 3],
                blind,
            };
            2
        ]
    };
    let (with, without) = (noise(n.into()), noise([0.0; 3]));
    let mut rng = SimRng::new(23);
    let (mut covered_with, mut covered_without, mut cases, mut moved) = (0, 0, 0, 0.0f64);
    for case in 0..40 {
        let link = case % 2;
        let (mut readings, face) =
            swinging_press(&f, link, rng.range(0.1, 0.9), rng.range(0.1, 0.9), 400);
        let mean = readings.iter().map(|r| r.joints[0]).sum::<Vector3<f64>>() / 400.0;
        for r in &mut readings {
            let blind = n.dot(&(r.joints[0] - mean));
            moved = moved.max(blind.abs());
            r.joints[0] -= n * blind;
        }
        let solve = |noise: &[JointNoise]| {
            let mut loc = LiveLocalizer::new(&f, None, LiveOptions::default()).unwrap();
            feed(&mut loc, &f, &readings, noise);
            let h = loc.hypotheses().find(|h| h.face == face).unwrap().clone();
            h.point.zip(h.uncertainty)
        };
        let (Some((p_with, r_with)), Some((p_without, r_without))) =
            (solve(&with), solve(&without))
        else {
            continue;
        };
        cases += 1;
        covered_with += usize::from((p_with - OBJECT).norm() <= 2.0 * r_with);
        covered_without += usize::from((p_without - OBJECT).norm() <= 2.0 * r_without);
    }
    // The blind excursion is of the size seen in the simulator (tenths of a
    // degree), not a degenerate case.
    assert!(moved > 0.1f64.to_radians(), "{moved}");
    assert!(cases >= 30, "{cases} cases solved");
    let share = |k: usize| k as f64 / cases as f64;
    assert!(
        share(covered_with) >= 0.9,
        "with: {covered_with} of {cases}"
    );
    assert!(
        share(covered_without) < 0.5,
        "without: {covered_without} of {cases}"
    );
}
