//! Synthetic contacts: for each reading a known force at a known link-frame
//! point gives the deflections through `force::tests::equilibrium` (an
//! independent forward model that moves the kinematics with θ); the hand is
//! then translated so that the contact lands on one fixed object point in
//! world (a translation does not change the deflections).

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

fn readings(finger: &Finger, link: usize, object: &Vector3<f64>, touches: &[Touch]) -> Vec<Reading> {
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

fn print(loc: &Localization) {
    for (i, c) in loc.candidates.iter().enumerate() {
        eprintln!(
            "{i}: {:?} {:?} {:?} geo {:.2e} res {:.3}° score {:.3} {:?} {:?}",
            c.faces,
            c.kind,
            c.stage,
            c.geometric_residual,
            c.force_residual.to_degrees(),
            c.score,
            c.point,
            c.rejected_because
        );
    }
    eprintln!("best {:?} omitted {} pruned {}", loc.best, loc.omitted, loc.pruned);
}

#[test]
fn explore() {
    let f = default_finger("f");
    for n in [2, 3] {
        let r = readings(&f, 1, &OBJECT, &distal_touches(n));
        let loc = localize(
            &f,
            &r,
            None,
            &LocalizeOptions {
                max_candidates_reported: 40,
                ..Default::default()
            },
        )
        .unwrap();
        print(&loc);
    }
    let _ = Face::NegZ;
}

#[test]
fn explore_counts() {
    let f = default_finger("f");
    for n in [2, 3] {
        let r = readings(&f, 1, &OBJECT, &distal_touches(n));
        let loc = localize(&f, &r, None, &LocalizeOptions { max_candidates_reported: 100000, ..Default::default() }).unwrap();
        eprintln!("evals {}", super::energy::EVALS.with(|c| c.replace(0)));
        let count = |s: Stage| loc.candidates.iter().filter(|c| c.stage == s).count();
        eprintln!("n={n} cond {} extent {} force {} consistent {} segs {}", count(Stage::Conditioning), count(Stage::Extent), count(Stage::Force),
            loc.candidates.iter().filter(|c| c.consistent).count(),
            loc.candidates.iter().filter(|c| c.stage == Stage::Force && c.kind == CandidateKind::Segment).count());
    }
}
