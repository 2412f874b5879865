//! Physics checks of the quasi-static finger: hand-worked free responses,
//! and for contacts the balance of the estimator's equation
//! `(c − p_j) × F = R_j τ_j`, non-penetration, sticking and sliding.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::*;
use crate::estimation::geometry::Quat;
use crate::estimation::model::default_finger;
use crate::sim::objects::{Cuboid, Plane};

fn straight() -> Finger {
    let mut f = default_finger("f");
    f.links[1].joint.orientation = Quat::IDENTITY;
    f
}

fn loads<'a>(hand: Isometry3<f64>, objects: &'a [Object], mu: &'a [f64]) -> Loads<'a> {
    Loads {
        hand,
        tension: 0.0,
        tip_force: Vector3::zeros(),
        objects,
        friction: mu,
        dt: 0.001,
        lag: 0.0,
    }
}

/// max over joints ≤ link of |(c − p_j) × F − R_j τ_j| (N·m), and the
/// distal joints' |τ_j| (which no load explains).
fn balance_residual(
    finger: &Finger,
    hand: &Isometry3<f64>,
    st: &FingerState,
    rep: &StepReport,
) -> f64 {
    let pose = forward(finger, hand, &st.theta).unwrap();
    let c = rep.contact.expect("in contact");
    let point = pose.to_world(c.link, &c.material);
    let mut worst: f64 = 0.0;
    for j in 0..finger.links.len() {
        let tau_w = pose.rest_rotation(j) * rep.flexure_torques[j];
        let load = if j <= c.link {
            (point - pose.pivot(j)).cross(&c.force)
        } else {
            Vector3::zeros()
        };
        worst = worst.max((load - tau_w).norm());
    }
    worst
}

fn table() -> Vec<Object> {
    vec![Object::Plane(Plane {
        point: [0.0, 0.0, 0.0],
        normal: [0.0, 0.0, 1.0],
        name: None,
        friction: None,
    })]
}

#[test]
fn tendon_tension_flexes_by_t_m_over_k() {
    // T = 2 N through m = (0, 8 mm, 0): τ_y = 0.016 N·m, θ_y = 0.016/0.05.
    let f = straight();
    let mut st = FingerState::at_rest(&f);
    let mut l = loads(Isometry3::identity(), &[], &[]);
    l.tension = 2.0;
    st.step(&f, &l).unwrap();
    assert!((st.theta[0].y - 0.32).abs() < 1e-15);
    assert!((st.theta[1].y - 2.0 * 0.006 / 0.5).abs() < 1e-15);
}

#[test]
fn viscoelastic_lag_is_first_order() {
    // Implicit Euler of τ_v θ' + θ = θ*: θ_n = θ* (1 − (β/(1+β))^n).
    let f = straight();
    let mut st = FingerState::at_rest(&f);
    let mut l = loads(Isometry3::identity(), &[], &[]);
    l.tension = 2.0;
    l.lag = 0.02;
    let beta: f64 = 20.0;
    for n in 1..=50 {
        st.step(&f, &l).unwrap();
        let expect = 0.32 * (1.0 - (beta / (1.0 + beta)).powi(n));
        assert!((st.theta[0].y - expect).abs() < 1e-14, "step {n}");
    }
}

#[test]
fn tip_force_free_equilibrium_matches_the_estimator() {
    let f = default_finger("f");
    let mut st = FingerState::at_rest(&f);
    let mut l = loads(Isometry3::identity(), &[], &[]);
    l.tip_force = Vector3::new(0.05, -0.1, 0.2);
    st.step(&f, &l).unwrap();
    let pose = forward(&f, &Isometry3::identity(), &st.theta).unwrap();
    let tip = pose.tip(&f).unwrap();
    let est = crate::estimation::force::estimate_force(&f, &pose, &st.theta, 1, &tip).unwrap();
    assert!((est.force - l.tip_force).norm() < 1e-9, "{:?}", est.force);
}

/// The finger held horizontally above a table, pad down, lowered until the
/// tip presses into it: equilibrium, no penetration, the force pushes up.
#[test]
fn pressing_on_a_table_balances_and_does_not_penetrate() {
    let f = default_finger("f");
    let objects = table();
    let mu = [0.5];
    let mut st = FingerState::at_rest(&f);
    // At rest the lowest point is the distal box's far bottom corner, at
    // z = −(0.045 sin 30° + 0.007 cos 30°) ≈ −0.0286 below the hand.
    for k in 0..40 {
        let z = 0.030 - k as f64 * 0.0002;
        let hand = Isometry3::translation(0.0, 0.0, z);
        let rep = st.step(&f, &loads(hand, &objects, &mu)).unwrap();
        assert!(rep.penetration < 1e-5, "step {k}: {}", rep.penetration);
        if let Some(c) = rep.contact {
            assert!(balance_residual(&f, &hand, &st, &rep) < 1e-6);
            assert!(c.force.z > 0.0);
        }
    }
    assert!(st.contact.is_some(), "the finger reached the table");
    // Pushed 6.6 mm past first touch, the finger has flexed back (θy < 0).
    assert!(st.theta[0].y < -0.01, "{:?}", st.theta[0]);
}

/// A box edge under the proximal pad: while the hand pivots by a few
/// degrees the contact sticks on the edge (fixed in world within 0.1 mm).
#[test]
fn sticking_contact_stays_on_the_object() {
    let f = straight();
    let edge = Cuboid {
        center: [0.04, 0.0, -0.02],
        size: [0.01, 0.1, 0.02],
        orientation: Quat::from_unit(&UnitQuaternion::from_scaled_axis(Vector3::new(
            0.0,
            std::f64::consts::FRAC_PI_4,
            0.0,
        ))),
        name: None,
        friction: None,
    };
    let objects = vec![Object::Cuboid(edge)];
    let mu = [2.0];
    let mut st = FingerState::at_rest(&f);
    let mut anchor: Option<Vector3<f64>> = None;
    // Lower the hand until it presses on the ridge, then pivot it about y.
    let mut hand = Isometry3::translation(0.0, 0.0, 0.0);
    for k in 0..60 {
        hand = if k < 30 {
            Isometry3::translation(0.0, 0.0, -0.0005 * k as f64 + 0.005)
        } else {
            let a = 0.002 * (k - 30) as f64;
            Isometry3::from_parts(
                Translation3::new(0.0, 0.0, -0.0095),
                UnitQuaternion::from_scaled_axis(Vector3::new(0.0, -a, 0.0)),
            )
        };
        let rep = st.step(&f, &loads(hand, &objects, &mu)).unwrap();
        assert!(rep.penetration < 1e-5, "step {k}: {}", rep.penetration);
        if let Some(c) = rep.contact {
            assert!(balance_residual(&f, &hand, &st, &rep) < 1e-6);
            if k >= 30 {
                assert!(!c.sliding, "step {k} slid");
                let a = *anchor.get_or_insert(c.anchor);
                assert!(
                    (c.anchor - a).norm() < 1e-4,
                    "step {k}: moved {}",
                    (c.anchor - a).norm()
                );
            }
        }
    }
    assert!(anchor.is_some(), "contact during the pivot");
    let _ = hand;
}

/// Dragging the pressed finger along a slippery table: it slides, with the
/// friction force at μ times the normal force, opposing the motion.
#[test]
fn dragging_with_low_friction_slides_at_the_cone() {
    let f = default_finger("f");
    let objects = table();
    let mu = [0.2];
    let mut st = FingerState::at_rest(&f);
    let mut slid = false;
    for k in 0..80 {
        let z = 0.030 - (k.min(30) as f64) * 0.0002;
        let x = if k > 30 {
            (k - 30) as f64 * 0.0002
        } else {
            0.0
        };
        let hand = Isometry3::translation(-x, 0.0, z);
        let rep = st.step(&f, &loads(hand, &objects, &mu)).unwrap();
        assert!(rep.penetration < 1e-5, "step {k}: {}", rep.penetration);
        if let Some(c) = rep.contact {
            assert!(balance_residual(&f, &hand, &st, &rep) < 1e-6, "step {k}");
            if c.sliding {
                slid = true;
                let fn_ = c.force.z;
                let ft = Vector3::new(c.force.x, c.force.y, 0.0).norm();
                assert!(
                    (ft - 0.2 * fn_).abs() < 1e-9 * fn_.max(1e-12),
                    "{ft} vs {fn_}"
                );
                // Once the drag toward −x is under way, friction on the
                // finger points +x (while pressing, the tip slid forward).
                if k > 40 {
                    assert!(c.force.x > 0.0, "step {k}: {:?}", c.force);
                }
            }
        }
    }
    assert!(slid, "the drag slid");
}
