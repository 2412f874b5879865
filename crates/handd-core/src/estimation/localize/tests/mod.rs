//! Synthetic contacts: for each reading a known force at a known link-frame
//! point gives the deflections through `force::tests::equilibrium` (an
//! independent forward model that moves the kinematics with θ); the hand is
//! then translated so that the contact lands on one fixed object point in
//! world (a translation does not change the deflections).

mod live;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::*;
use crate::estimation::force::tests::equilibrium;
use crate::estimation::kinematics::forward;
use crate::estimation::model::{Face, default_finger};

/// One touch: where on the link (link frame), with what force (world, N),
/// with the hand at what orientation.
struct Touch {
    at: Vector3<f64>,
    force: Vector3<f64>,
    rot: UnitQuaternion<f64>,
}

fn readings(
    finger: &Finger,
    link: usize,
    object: &Vector3<f64>,
    touches: &[Touch],
) -> Vec<Reading> {
    touches
        .iter()
        .map(|t| {
            let hand = Isometry3::from_parts(Translation3::identity(), t.rot);
            let joints = equilibrium(finger, &hand, link, &t.at, &t.force);
            let pose = forward(finger, &hand, &joints).unwrap();
            let c = pose.to_world(link, &t.at);
            Reading {
                hand: Isometry3::from_parts(Translation3::from(object - c), t.rot),
                joints,
                tendon: Vec::new(),
            }
        })
        .collect()
}

/// The hand's orientation on approach: an arbitrary world orientation.
fn base() -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.8))
}

/// `base` perturbed by `deg` degrees about the hand-frame axis `axis`.
fn perturbed(deg: f64, axis: [f64; 3]) -> UnitQuaternion<f64> {
    base() * UnitQuaternion::from_scaled_axis(Vector3::from(axis).normalize() * deg.to_radians())
}

const OBJECT: Vector3<f64> = Vector3::new(0.31, -0.04, 0.12);

/// A force pressing into the distal pad at rest (its outward normal in the
/// hand frame is R_y(30°)(0, 0, −1) = (−0.5, 0, −0.866)), with some friction.
fn distal_press(mag: f64, tangential: [f64; 3]) -> Vector3<f64> {
    base() * ((Vector3::new(0.5, 0.0, 0.866) + Vector3::from(tangential)).normalize() * mag)
}

fn distal_touches(n: usize) -> Vec<Touch> {
    let all = [
        Touch {
            at: Vector3::new(0.025, 0.002, -0.007),
            force: distal_press(0.2, [0.05, 0.1, 0.0]),
            rot: base(),
        },
        Touch {
            at: Vector3::new(0.027, 0.001, -0.007),
            force: distal_press(0.18, [0.0, 0.08, 0.02]),
            rot: perturbed(7.0, [0.3, 1.0, 0.2]),
        },
        Touch {
            at: Vector3::new(0.023, 0.003, -0.007),
            force: distal_press(0.22, [-0.05, 0.1, 0.0]),
            rot: perturbed(6.0, [1.0, -0.4, 0.5]),
        },
    ];
    all.into_iter().take(n).collect()
}

fn pad(link: usize) -> FaceRef {
    FaceRef {
        link,
        face: Face::NegZ,
    }
}

fn run(f: &Finger, r: &[Reading], faces: Option<&[FaceRef]>) -> Localization {
    let opts = LocalizeOptions {
        max_candidates_reported: usize::MAX,
        ..Default::default()
    };
    localize(f, r, faces, &opts).unwrap()
}

fn best(loc: &Localization) -> &Candidate {
    &loc.candidates[loc.best.expect("a consistent candidate")]
}

fn dist(a: [f64; 3], b: &Vector3<f64>) -> f64 {
    (Vector3::from(a) - b).norm()
}

#[test]
fn three_noise_free_readings_give_the_point() {
    let f = default_finger("f");
    let touches = distal_touches(3);
    let r = readings(&f, 1, &OBJECT, &touches);
    let loc = run(&f, &r, None);
    assert_eq!(loc.best, Some(0));
    let b = best(&loc);
    assert_eq!(b.faces, vec!["distal:-z"; 3]);
    assert_eq!(b.kind, CandidateKind::Point);
    assert!(b.segment.is_none());
    assert!(dist(b.point, &OBJECT) < 1e-6, "{:?}", b.point);
    assert!(b.force_residual < 1e-6 && b.geometric_residual < 1e-9);
    // The force of the last reading and each reading's contact point in
    // its link frame come back.
    assert!(dist(b.force, &touches[2].force) < 1e-6, "{:?}", b.force);
    for (p, t) in b.point_link.iter().zip(&touches) {
        assert!(dist(*p, &t.at) < 1e-6, "{p:?} vs {:?}", t.at);
    }
    assert_eq!(
        loc.candidates.len() + loc.omitted + loc.pruned as usize,
        12 * 12 * 12
    );
}

#[test]
fn two_readings_give_a_segment_through_the_point() {
    let f = default_finger("f");
    let r = readings(&f, 1, &OBJECT, &distal_touches(2));
    let loc = run(&f, &r, None);
    let b = best(&loc);
    assert_eq!(b.faces, vec!["distal:-z"; 2]);
    assert_eq!(b.kind, CandidateKind::Segment);
    let [s0, s1] = b.segment.expect("a segment");
    let (s0, s1) = (Vector3::from(s0), Vector3::from(s1));
    // Distance of the object point from the segment.
    let d = s1 - s0;
    let u = ((OBJECT - s0).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
    assert!((s0 + d * u - OBJECT).norm() < 1e-6);
    assert!(u > 0.0 && u < 1.0, "the point is inside the segment");
    assert!(dist(b.point, &OBJECT) < 1e-3, "{:?}", b.point);
    // Both ends lie on the distal pad of both readings (within tolerance).
    for (i, reading) in r.iter().enumerate() {
        let pose = forward(&f, &reading.hand, &reading.joints).unwrap();
        for end in [s0, s1] {
            let q = pose.to_link(1, &end);
            assert!((q.z + 0.007).abs() < 1e-9, "reading {i}: {q:?}");
            // Clipped at the face extent plus the 1 mm tolerance (± rounding).
            assert!(
                q.x > -1.001e-3 && q.x < 0.046 && q.y.abs() < 0.010 + 1e-9,
                "{q:?}"
            );
        }
    }
    assert_eq!(loc.candidates.len() + loc.omitted, 144);
}

#[test]
fn a_distal_pad_contact_is_preferred_over_proximal_candidates() {
    let f = default_finger("f");
    for n in [2, 3] {
        let r = readings(&f, 1, &OBJECT, &distal_touches(n));
        let loc = run(&f, &r, None);
        let b = best(&loc);
        assert_eq!(b.faces, vec!["distal:-z"; n]);
        let mut proximal_tested = 0;
        for c in &loc.candidates {
            if c.stage != Stage::Force {
                continue;
            }
            for (i, link) in c.face_refs.iter().map(|fr| fr.link).enumerate() {
                if link == 0 {
                    // A proximal contact cannot deflect the distal joint, so
                    // its residual is at least that deflection.
                    let distal = r[i].joints[1].norm();
                    assert!(distal > 0.005, "the data deflect the distal joint");
                    assert!(c.force_residuals[i] >= distal - 1e-12, "{c:?}");
                    assert!(c.score > b.score);
                    proximal_tested += 1;
                }
            }
        }
        assert!(
            proximal_tested > 0,
            "some proximal candidate reached the force test"
        );
    }
}

/// A force into the proximal pad (outward normal −z in the hand frame).
fn proximal_touches(n: usize) -> Vec<Touch> {
    let press = |x: f64, y: f64, z: f64| base() * Vector3::new(x, y, z);
    let all = [
        Touch {
            at: Vector3::new(0.040, 0.003, -0.008),
            force: press(0.02, 0.01, 0.15),
            rot: base(),
        },
        Touch {
            at: Vector3::new(0.042, 0.002, -0.008),
            force: press(0.0, 0.02, 0.14),
            rot: perturbed(8.0, [0.2, 1.0, 0.1]),
        },
        Touch {
            at: Vector3::new(0.039, 0.004, -0.008),
            force: press(0.03, 0.0, 0.16),
            rot: perturbed(6.0, [1.0, 0.3, 0.0]),
        },
    ];
    all.into_iter().take(n).collect()
}

#[test]
fn a_proximal_contact_with_an_undeflected_distal_joint_is_found() {
    let f = default_finger("f");
    for (n, tol) in [(2, 1e-3), (3, 1e-6)] {
        let touches = proximal_touches(n);
        let r = readings(&f, 0, &OBJECT, &touches);
        assert!(r.iter().all(|x| x.joints[1] == Vector3::zeros()));
        let loc = run(&f, &r, None);
        let b = best(&loc);
        assert_eq!(b.faces, vec!["proximal:-z"; n]);
        assert!(dist(b.point, &OBJECT) < tol, "{n}: {:?}", b.point);
        // One joint: the force along the lever is unobservable.
        for (i, u) in b.unobservable.iter().enumerate() {
            let u = Vector3::from(u.expect("an unobservable axis"));
            let pose = forward(&f, &r[i].hand, &r[i].joints).unwrap();
            let lever = (Vector3::from(b.point) - pose.pivot(0)).normalize();
            assert!(u.cross(&lever).norm() < 1e-6);
        }
    }
}

#[test]
fn antagonistic_deflection_rules_out_a_single_proximal_contact() {
    let f = default_finger("f");
    let mut r = readings(&f, 0, &OBJECT, &proximal_touches(2));
    let faces = [pad(0)];
    // The untouched data: the proximal pad is consistent.
    assert!(run(&f, &r, Some(&faces)).candidates[0].consistent);
    // The proximal joint extends (θy < 0) under the push; flex the distal
    // joint the other way by 2°. One contact on the proximal link cannot do
    // that, and the residual is exactly the 2° it cannot explain.
    for x in &mut r {
        assert!(x.joints[0].y < -0.01);
        x.joints[1] = Vector3::new(0.0, 2f64.to_radians(), 0.0);
    }
    let loc = run(&f, &r, Some(&faces));
    let c = &loc.candidates[0];
    assert_eq!(loc.best, None);
    assert_eq!(c.stage, Stage::Force);
    assert!(dist(c.point, &OBJECT) < 1e-3, "the geometry is unchanged");
    assert_eq!(
        c.rejected_because,
        vec![
            "force residual 2.00° > 1.11° in reading 0".to_string(),
            "force residual 2.00° > 1.11° in reading 1".to_string(),
        ]
    );
}

#[test]
fn nearly_parallel_planes_are_rejected_with_the_angle() {
    let f = default_finger("f");
    let mut touches = distal_touches(2);
    touches[1].at = touches[0].at;
    touches[1].force = touches[0].force;
    touches[1].rot = perturbed(1.2, [0.0, 1.0, 0.0]);
    let r = readings(&f, 1, &OBJECT, &touches);
    // The angle between the two pad normals, from the kinematics directly.
    let normal = |x: &Reading| {
        let pose = forward(&f, &x.hand, &x.joints).unwrap();
        pose.face_plane(&f, pad(1)).normal
    };
    let angle = normal(&r[0]).angle(&normal(&r[1]));
    assert!(angle > 0.5f64.to_radians() && angle < 2f64.to_radians());
    let loc = run(&f, &r, Some(&[pad(1)]));
    assert_eq!(loc.best, None);
    let c = &loc.candidates[0];
    assert_eq!(c.stage, Stage::Conditioning);
    assert_eq!(
        c.rejected_because,
        vec![format!(
            "planes within {:.2}° of parallel (< 2.00°)",
            angle.to_degrees()
        )]
    );
}

#[test]
fn a_far_face_is_rejected_by_the_extent_test_with_the_distance() {
    let f = default_finger("f");
    let r = readings(&f, 1, &OBJECT, &distal_touches(2));
    // The proximal pad in both readings: their planes meet far from the
    // proximal rectangle.
    let loc = run(&f, &r, Some(&[pad(0)]));
    let c = &loc.candidates[0];
    assert_eq!(c.stage, Stage::Extent);
    assert!(!c.rejected_because.is_empty());
    for reason in &c.rejected_because {
        assert!(
            reason.contains("proximal:-z") && reason.contains(" mm"),
            "{reason}"
        );
    }
}

#[test]
fn pruning_keeps_the_answer() {
    let f = default_finger("f");
    let r = readings(&f, 1, &OBJECT, &distal_touches(3));
    let pruned = run(&f, &r, None);
    let opts = LocalizeOptions {
        max_candidates_reported: usize::MAX,
        ..Default::default()
    };
    let full = super::evaluate::run(&f, &r, &f.all_faces(), &opts, false).unwrap();
    assert_eq!(full.pruned, 0);
    assert!(pruned.pruned > 0);
    assert_eq!(full.candidates.len(), 12 * 12 * 12);
    let consistent = |l: &Localization| l.candidates.iter().filter(|c| c.consistent).count();
    assert_eq!(consistent(&full), consistent(&pruned));
    assert_eq!(best(&full).point, best(&pruned).point);
}

#[test]
fn the_answer_has_the_design_keys() {
    let f = default_finger("f");
    let r = readings(&f, 1, &OBJECT, &distal_touches(2));
    let loc = localize(&f, &r, None, &LocalizeOptions::default()).unwrap();
    assert_eq!(loc.candidates.len(), DEFAULT_MAX_CANDIDATES_REPORTED);
    assert_eq!(loc.omitted, 144 - DEFAULT_MAX_CANDIDATES_REPORTED);
    let v = serde_json::to_value(&loc).unwrap();
    assert_eq!(v["best"], 0);
    let c = &v["candidates"][0];
    for key in [
        "faces",
        "kind",
        "point",
        "segment",
        "geometric_residual",
        "force",
        "force_residual",
        "consistent",
        "rejected_because",
    ] {
        assert!(c.get(key).is_some(), "missing {key}");
    }
    assert_eq!(c["kind"], "segment");
    assert_eq!(c["faces"][1], "distal:-z");
    assert_eq!(c["segment"].as_array().unwrap().len(), 2);
    assert!(c.get("face_refs").is_none());
}

#[test]
fn bad_input_is_an_error() {
    let f = default_finger("f");
    let r = readings(&f, 1, &OBJECT, &distal_touches(2));
    let opts = LocalizeOptions::default();
    assert_eq!(
        localize(&f, &r[..1], None, &opts),
        Err(LocalizeError::TooFewReadings { got: 1 })
    );
    let mut short = r.clone();
    short[1].joints.pop();
    assert_eq!(
        localize(&f, &short, None, &opts),
        Err(LocalizeError::JointCount {
            reading: 1,
            expected: 2,
            got: 1
        })
    );
    let mut nan = r.clone();
    nan[0].joints[1].x = f64::NAN;
    assert!(matches!(
        localize(&f, &nan, None, &opts),
        Err(LocalizeError::NonFinite { reading: 0, .. })
    ));
    let mut nan = r.clone();
    nan[1].hand.translation.vector.y = f64::INFINITY;
    assert!(matches!(
        localize(&f, &nan, None, &opts),
        Err(LocalizeError::NonFinite { reading: 1, .. })
    ));
    let unknown = [FaceRef {
        link: 2,
        face: Face::PosX,
    }];
    assert_eq!(
        localize(&f, &r, Some(&unknown), &opts),
        Err(LocalizeError::UnknownFace { link: 2, links: 2 })
    );
    assert_eq!(
        localize(&f, &r, Some(&[]), &opts),
        Err(LocalizeError::NoFaces)
    );
    let bad = LocalizeOptions {
        min_angle: 0.0,
        ..opts
    };
    assert!(matches!(
        localize(&f, &r, None, &bad),
        Err(LocalizeError::InvalidOption {
            name: "min_angle",
            ..
        })
    ));
}

#[test]
fn a_face_subset_is_respected() {
    let f = default_finger("f");
    let r = readings(&f, 1, &OBJECT, &distal_touches(2));
    let faces = [pad(1), pad(0), pad(1)];
    let loc = run(&f, &r, Some(&faces));
    assert_eq!(
        loc.candidates.len(),
        4,
        "duplicates dropped: 2 faces, 4 pairs"
    );
    for c in &loc.candidates {
        assert!(
            c.faces
                .iter()
                .all(|x| x == "distal:-z" || x == "proximal:-z")
        );
    }
    assert_eq!(best(&loc).faces, vec!["distal:-z"; 2]);
}

#[test]
fn the_work_of_one_request_is_bounded() {
    let f = default_finger("f");
    let r = readings(&f, 1, &OBJECT, &distal_touches(2));
    let opts = LocalizeOptions::default();
    let many = vec![r[0].clone(); MAX_READINGS + 1];
    let exhaustive = LocalizeOptions {
        method: Some(Method::Exhaustive),
        ..opts
    };
    assert_eq!(
        localize(&f, &many, None, &exhaustive),
        Err(LocalizeError::TooManyReadings {
            got: MAX_READINGS + 1,
            max: MAX_READINGS
        })
    );
    // Beyond them the recursive method takes a recording, up to its own
    // bound.
    assert_eq!(
        localize(&f, &many, None, &opts).map(|l| l.method),
        Ok(Method::Recursive)
    );
    let too_many = vec![r[0].clone(); MAX_RECORDING_READINGS + 1];
    assert_eq!(
        localize(&f, &too_many, None, &opts),
        Err(LocalizeError::TooManyReadings {
            got: MAX_RECORDING_READINGS + 1,
            max: MAX_RECORDING_READINGS
        })
    );
    // Identical readings prune nothing: every face of every reading lies
    // in the same plane as in the others, so all 12^16 tuples of the
    // default faces would pass the pairwise pre-test.
    let same = vec![r[0].clone(); MAX_READINGS];
    let started = std::time::Instant::now();
    assert_eq!(
        localize(&f, &same, None, &opts),
        Err(LocalizeError::TooManyTuples { max: MAX_TUPLES })
    );
    eprintln!("over budget after {:?}", started.elapsed());
    // One face: one tuple, however many readings.
    let loc = localize(&f, &same, Some(&[pad(1)]), &opts).unwrap();
    assert_eq!(loc.candidates.len() + loc.pruned as usize, 1);
    // Two readings never run over: 12² tuples at most.
    assert!(localize(&f, &r, None, &opts).is_ok());
}
