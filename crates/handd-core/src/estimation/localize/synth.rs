//! Noise-free synthetic readings of a held contact, for tests, benchmarks
//! and accuracy studies: the finger in static equilibrium with a force at a
//! known point, the hand placed so that the point is where it should be in
//! the world.
//!
//! The equilibrium deflections depend on the hand's orientation but not on
//! its position, so a reading is built by solving the equilibrium at the
//! wanted orientation and then translating the hand until the contact point
//! of the link lands on the wanted world point. Exact to the convergence of
//! [`equilibrium_deflections`] (1e-15 rad).
//!
//! Units: m, rad, N; world frame. Pure.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::Reading;
use crate::estimation::force::{ForceError, equilibrium_deflections};
use crate::estimation::kinematics::forward;
use crate::estimation::model::Finger;

/// One reading: the hand at orientation `rotation`, the point `q` of link
/// `link` (link frame) at the world point `c`, the object pushing on it with
/// `force` (world, N).
pub fn contact_reading(
    finger: &Finger,
    link: usize,
    q: &Vector3<f64>,
    c: &Vector3<f64>,
    rotation: &UnitQuaternion<f64>,
    force: &Vector3<f64>,
) -> Result<Reading, ForceError> {
    let turned = Isometry3::from_parts(Translation3::identity(), *rotation);
    let joints = equilibrium_deflections(finger, &turned, link, q, force)?;
    let pose = forward(finger, &turned, &joints).map_err(|_| ForceError::JointCount {
        expected: finger.links.len(),
        got: joints.len(),
    })?;
    let shift = c - pose.to_world(link, q);
    Ok(Reading {
        hand: Isometry3::from_parts(Translation3::from(shift), *rotation),
        joints,
        tendon: Vec::new(),
    })
}

/// A rocking motion about the contact: `n` readings with the hand turned
/// from `base` by `amplitude · (sin φ, sin 2φ)` (rad) about the two axes
/// `axes` (hand frame, unit), φ = 2πk/n, so each axis sweeps ±amplitude.
/// The force is `force_hand` in the hand frame (it turns with the hand).
#[allow(clippy::too_many_arguments)]
pub fn rocking_readings(
    finger: &Finger,
    link: usize,
    q: &Vector3<f64>,
    c: &Vector3<f64>,
    base: &UnitQuaternion<f64>,
    axes: [Vector3<f64>; 2],
    amplitude: f64,
    force_hand: &Vector3<f64>,
    n: usize,
) -> Result<Vec<Reading>, ForceError> {
    (0..n)
        .map(|k| {
            let rot = rocking_rotation(base, axes, amplitude, k as f64 / n as f64);
            contact_reading(finger, link, q, c, &rot, &(rot * force_hand))
        })
        .collect()
}

/// The hand orientation of [`rocking_readings`] at the fraction `s` of the
/// cycle.
pub fn rocking_rotation(
    base: &UnitQuaternion<f64>,
    axes: [Vector3<f64>; 2],
    amplitude: f64,
    s: f64,
) -> UnitQuaternion<f64> {
    let phi = std::f64::consts::TAU * s;
    let turn = axes[0] * (amplitude * phi.sin()) + axes[1] * (amplitude * (2.0 * phi).sin());
    base * UnitQuaternion::from_scaled_axis(turn)
}

/// A press on the pad of `link` rocked about the contact: the study case of
/// the accuracy tests. `u` are five numbers in [0, 1): the point on the pad
/// (2 mm from its edges), the force (0.05–0.3 N into the pad, a tangential
/// part of up to 0.3 of it in any direction). The rocking turns the hand by
/// ±`amplitude` about two axes perpendicular to the pad normal.
#[derive(Debug, Clone, PartialEq)]
pub struct PadPress {
    pub link: usize,
    /// The contact point, link frame.
    pub q: Vector3<f64>,
    /// The force on the finger, hand frame.
    pub force_hand: Vector3<f64>,
    /// Rocking axes, hand frame.
    pub axes: [Vector3<f64>; 2],
}

impl PadPress {
    pub fn new(finger: &Finger, link: usize, u: [f64; 5]) -> PadPress {
        let l = &finger.links[link];
        let (normal, mut q) = l.geometry.face_plane(l.pad);
        for ((axis, lo, hi), s) in l.geometry.face_extent(l.pad).into_iter().zip([u[0], u[1]]) {
            q[axis] = lo + 2e-3 + (hi - lo - 4e-3) * s;
        }
        let zero = vec![Vector3::zeros(); finger.links.len()];
        let rest = forward(finger, &Isometry3::identity(), &zero).expect("joint count");
        let n = rest.link_rotation(link) * normal;
        let a = n
            .cross(&Vector3::y())
            .try_normalize(1e-6)
            .unwrap_or_else(|| n.cross(&Vector3::x()).normalize());
        let b = n.cross(&a);
        let phi = std::f64::consts::TAU * u[3];
        let mu = 0.3 * u[4].sqrt();
        let dir = (-n + (a * phi.cos() + b * phi.sin()) * mu).normalize();
        PadPress {
            link,
            q,
            force_hand: dir * (0.05 + 0.25 * u[2]),
            axes: [a, b],
        }
    }

    /// `n` readings of the rocking with the contact at the world point `c`.
    pub fn readings(
        &self,
        finger: &Finger,
        c: &Vector3<f64>,
        base: &UnitQuaternion<f64>,
        amplitude: f64,
        n: usize,
    ) -> Result<Vec<Reading>, ForceError> {
        rocking_readings(
            finger,
            self.link,
            &self.q,
            c,
            base,
            self.axes,
            amplitude,
            &self.force_hand,
            n,
        )
    }
}
