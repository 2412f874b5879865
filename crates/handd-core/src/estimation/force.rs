//! Contact force from joint deflections and a contact point (paper §5).
//!
//! Eq. 8: each flexure is a linear spring about its rest pose, `τ_j = K_j θ_j`
//! in joint j's rest frame. A single contact force F (world, the force the
//! object applies to the finger) at the contact point c balances every joint
//! proximal to the contacted link:
//!
//! ```text
//!     (c − p_j) × F = R_j K_j θ_j          for every joint j ≤ contacted link
//!     0             = R_j K_j θ_j          for every joint j distal to it
//! ```
//!
//! Eq. 9 of the paper writes `F = τ × R`. That drops a factor: for one joint
//! with lever r = c − p, the force of least norm satisfying `r × F = τ` is
//! `F = (τ × r) / |r|²`, and the component of F along r produces no torque at
//! all, so it cannot be observed from that joint. We solve the general case by
//! least squares over all proximal joints and report the unobservable axis
//! (unit vector, world) when the stacked system has rank 2.
//!
//! The least squares is done in *angle space*: the prediction for joint j is
//! `θ̂_j = K_j⁻¹ R_jᵀ [r_j]× F`, and we minimise `Σ |θ̂_j − θ_j|²`. Sensor noise
//! is a noise on angles, so this weights a stiff distal joint (whose torque is
//! noisier for the same angle noise) correctly. For consistent data it gives
//! the same force as solving the torques directly. The torque misfit is
//! reported as `residual` (N·m), the angle misfit as `angle_residual` (rad).
//!
//! Units: N, N·m, m, rad. Pure: no I/O.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::geometry::skew;
use super::kinematics::FingerPose;
use super::model::Finger;

/// Relative eigenvalue threshold below which a force direction is taken as
/// unobservable (eigenvalues of the 3×3 normal matrix, so σ ratio ≈ 3e-5).
const RANK_TOL: f64 = 1e-9;

/// The force that best explains the measured deflections.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceEstimate {
    /// Force of the object on the finger at the contact point, world, N.
    pub force: Vector3<f64>,
    /// Measured joint torques `K_j θ_j`, each in its joint's rest frame, N·m.
    pub torques: Vec<Vector3<f64>>,
    /// Unit direction (world) along which the force cannot be observed, when
    /// only one independent lever constrains it; `force` is then the
    /// minimum-norm solution (no component along this axis).
    pub unobservable: Option<Vector3<f64>>,
    /// Norm of the torque misfit over all joints, N·m.
    pub residual: f64,
    /// Norm of the angle misfit over all joints, rad.
    pub angle_residual: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ForceError {
    #[error("contact link {link} does not exist (the finger has {links} links)")]
    NoSuchLink { link: usize, links: usize },
    #[error("expected {expected} joint deflections, got {got}")]
    JointCount { expected: usize, got: usize },
    #[error("the contact point coincides with every proximal pivot: no lever arm")]
    NoLever,
}

/// Per-joint linear model `θ̂_j = G_j F`, with `G_j = 0` for joints distal to
/// the contact. Reused by localisation, which evaluates many contact points.
#[derive(Debug, Clone, Copy)]
struct JointMap {
    g: Matrix3<f64>,
    k_world: Matrix3<f64>,
}

/// Estimates the contact force for a contact on link `contact_link` at the
/// world point `contact`. `joints` are the deflections the contact causes
/// (the measured ones, less any share of the tendon's); `pose` is the
/// forward kinematics of the finger as measured (of `joints` when the
/// tendon is slack).
pub fn estimate_force(
    finger: &Finger,
    pose: &FingerPose,
    joints: &[Vector3<f64>],
    contact_link: usize,
    contact: &Vector3<f64>,
) -> Result<ForceEstimate, ForceError> {
    let n = finger.links.len();
    if contact_link >= n {
        return Err(ForceError::NoSuchLink {
            link: contact_link,
            links: n,
        });
    }
    if joints.len() != n || pose.links.len() != n {
        return Err(ForceError::JointCount {
            expected: n,
            got: joints.len(),
        });
    }
    let maps: Vec<JointMap> = (0..n)
        .map(|j| joint_map(finger, pose, j, contact_link, contact))
        .collect();
    let mut normal = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    for (m, th) in maps.iter().zip(joints) {
        normal += m.g.transpose() * m.g;
        rhs += m.g.transpose() * th;
    }
    let (force, unobservable) = solve_pseudo(&normal, &rhs).ok_or(ForceError::NoLever)?;
    let mut residual2 = 0.0;
    let mut angle2 = 0.0;
    for (m, th) in maps.iter().zip(joints) {
        let d = m.g * force - th;
        angle2 += d.norm_squared();
        residual2 += (m.k_world * d).norm_squared();
    }
    let torques = finger
        .links
        .iter()
        .zip(joints)
        .map(|(l, th)| l.joint.stiffness_matrix() * th)
        .collect();
    Ok(ForceEstimate {
        force,
        torques,
        unobservable,
        residual: residual2.sqrt(),
        angle_residual: angle2.sqrt(),
    })
}

fn joint_map(
    finger: &Finger,
    pose: &FingerPose,
    j: usize,
    contact_link: usize,
    contact: &Vector3<f64>,
) -> JointMap {
    let k = finger.links[j].joint.stiffness_matrix();
    let r = pose.rest_rotation(j).to_rotation_matrix().into_inner();
    let k_world = r * k;
    let g = if j <= contact_link {
        let k_inv = k.try_inverse().unwrap_or_else(Matrix3::zeros);
        let lever = contact - pose.pivot(j);
        k_inv * r.transpose() * skew(&lever)
    } else {
        Matrix3::zeros()
    };
    JointMap { g, k_world }
}

/// The forward model of [`estimate_force`]: the deflections in equilibrium
/// with force `force` (world, N) at the point `c_link` of link `link`, for
/// the hand at `world_t_hand`. Joints distal to the link stay undeflected.
///
/// The kinematics move with θ, so this iterates θ ← K⁻¹ Rᵀ (r × F) from
/// rest until the update is below 1e-15 rad (at most 400 times). It
/// converges for loads that deflect the finger less than its stiffness
/// resists — every compliant-finger case of interest (|r||F| ≪ K). Used to
/// synthesise readings for tests, benchmarks and accuracy studies.
pub fn equilibrium_deflections(
    finger: &Finger,
    world_t_hand: &nalgebra::Isometry3<f64>,
    link: usize,
    c_link: &Vector3<f64>,
    force: &Vector3<f64>,
) -> Result<Vec<Vector3<f64>>, ForceError> {
    let n = finger.links.len();
    if link >= n {
        return Err(ForceError::NoSuchLink { link, links: n });
    }
    let mut th = vec![Vector3::zeros(); n];
    for _ in 0..400 {
        let pose = super::kinematics::forward(finger, world_t_hand, &th).map_err(|_| {
            ForceError::JointCount {
                expected: n,
                got: th.len(),
            }
        })?;
        let c = pose.to_world(link, c_link);
        let next: Vec<_> = (0..n)
            .map(|j| {
                if j > link {
                    return Vector3::zeros();
                }
                let k = finger.links[j].joint.stiffness_matrix();
                let r = pose.rest_rotation(j).to_rotation_matrix().into_inner();
                k.try_inverse().unwrap_or_else(Matrix3::zeros)
                    * r.transpose()
                    * (c - pose.pivot(j)).cross(force)
            })
            .collect();
        let delta: f64 = next.iter().zip(&th).map(|(a, b)| (a - b).norm()).sum();
        th = next;
        if delta < 1e-15 {
            break;
        }
    }
    Ok(th)
}

/// Minimum-norm solution of the symmetric positive semi-definite system
/// `M x = b` by eigen-decomposition. Returns the solution and, when exactly
/// one direction is unobservable, that direction; `None` when two or more
/// are (no useful force).
fn solve_pseudo(
    m: &Matrix3<f64>,
    b: &Vector3<f64>,
) -> Option<(Vector3<f64>, Option<Vector3<f64>>)> {
    let eig = SymmetricEigen::new(*m);
    let lmax = eig.eigenvalues.max();
    if lmax <= 0.0 || !lmax.is_finite() {
        return None;
    }
    let mut x = Vector3::zeros();
    let mut null = Vec::new();
    for i in 0..3 {
        let v = eig.eigenvectors.column(i).into_owned();
        let l = eig.eigenvalues[i];
        if l > RANK_TOL * lmax {
            x += v * (v.dot(b) / l);
        } else {
            null.push(v);
        }
    }
    match null.len() {
        0 => Some((x, None)),
        1 => Some((x, Some(null[0].normalize()))),
        _ => None,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::estimation::kinematics::forward;
    use crate::estimation::model::default_finger;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use proptest::prelude::*;

    /// Deflections in equilibrium with force `f` at `c_link` (link frame of
    /// `link`); see [`equilibrium_deflections`].
    pub(crate) fn equilibrium(
        finger: &Finger,
        hand: &Isometry3<f64>,
        link: usize,
        c_link: &Vector3<f64>,
        f: &Vector3<f64>,
    ) -> Vec<Vector3<f64>> {
        equilibrium_deflections(finger, hand, link, c_link, f).unwrap()
    }

    #[test]
    fn single_flexion_torque_hand_worked() {
        // Straight finger along x, contact on the proximal pad at x = 0.05 m
        // (z = −0.008), force F = (0, 0, +0.1) N pushing the pad up. With the
        // pose evaluated at θ, (c − p) × F = (0.05, 0, −0.008) × (0, 0, 0.1)
        // = (0, −0.005, 0): a torque of −0.005 N·m about y at rest. Given the
        // exact deflection, the force comes back and y is the only torque axis.
        let mut f = default_finger("f");
        f.links[1].joint.orientation = Default::default();
        let fw = Vector3::new(0.0, 0.0, 0.1);
        let c = Vector3::new(0.05, 0.0, -0.008);
        let th = equilibrium(&f, &Isometry3::identity(), 0, &c, &fw);
        // Near rest the flexion is about −0.005 / 0.05 = −0.1 rad.
        assert!((th[0].y + 0.1).abs() < 0.01, "{:?}", th[0]);
        let pose = forward(&f, &Isometry3::identity(), &th).unwrap();
        let est = estimate_force(&f, &pose, &th, 0, &pose.to_world(0, &c)).unwrap();
        let u = est
            .unobservable
            .expect("one joint leaves the lever axis unobservable");
        let lever = (pose.to_world(0, &c) - pose.pivot(0)).normalize();
        assert!(u.cross(&lever).norm() < 1e-9);
        // Minimum-norm force = the true force minus its lever component.
        let expect = fw - lever * lever.dot(&fw);
        assert!(
            (est.force - expect).norm() < 1e-9 * fw.norm(),
            "{:?}",
            est.force
        );
        assert!(est.residual < 1e-12);
        assert!((est.torques[0] - f.links[0].joint.stiffness_matrix() * th[0]).norm() < 1e-15);
    }

    #[test]
    fn one_joint_min_norm_is_tau_cross_r_over_r_squared() {
        // The corrected eq. 9 in closed form: F = (τ × r) / |r|², τ in world.
        let f = default_finger("f");
        let hand = Isometry3::from_parts(
            Translation3::new(0.1, 0.2, -0.1),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 0.5, -0.2)),
        );
        let c_link = Vector3::new(0.04, 0.002, -0.008);
        let th = equilibrium(&f, &hand, 0, &c_link, &Vector3::new(0.05, -0.02, 0.12));
        let pose = forward(&f, &hand, &th).unwrap();
        let c = pose.to_world(0, &c_link);
        let est = estimate_force(&f, &pose, &th, 0, &c).unwrap();
        let tau = pose.rest_rotation(0) * (f.links[0].joint.stiffness_matrix() * th[0]);
        let r = c - pose.pivot(0);
        let closed = tau.cross(&r) / r.norm_squared();
        assert!(
            (est.force - closed).norm() < 1e-12,
            "{:?} vs {:?}",
            est.force,
            closed
        );
        assert!(est.force.dot(&r).abs() < 1e-12);
    }

    #[test]
    fn distal_deflection_is_a_residual_for_a_proximal_contact() {
        let f = default_finger("f");
        let th = [Vector3::new(0.0, -0.1, 0.0), Vector3::new(0.0, 0.05, 0.0)];
        let pose = forward(&f, &Isometry3::identity(), &th).unwrap();
        let c = pose.to_world(0, &Vector3::new(0.05, 0.0, -0.008));
        let est = estimate_force(&f, &pose, &th, 0, &c).unwrap();
        // τ2 = 0.5 · 0.05 = 0.025 N·m cannot be explained.
        assert!((est.residual - 0.025).abs() < 1e-3, "{}", est.residual);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let f = default_finger("f");
        let th = [Vector3::zeros(); 2];
        let pose = forward(&f, &Isometry3::identity(), &th).unwrap();
        assert!(matches!(
            estimate_force(&f, &pose, &th, 5, &Vector3::zeros()),
            Err(ForceError::NoSuchLink { .. })
        ));
        assert!(matches!(
            estimate_force(&f, &pose, &th[..1], 1, &Vector3::zeros()),
            Err(ForceError::JointCount { .. })
        ));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// A synthetic force on the distal link is recovered to 1e-9 from
        /// the two joints' deflections, for random hand poses, contact points
        /// and forces.
        #[test]
        fn two_joint_force_round_trip(
            rot in prop::array::uniform3(-1.0..1.0f64),
            pos in prop::array::uniform3(-0.5..0.5f64),
            u in 0.005..0.045f64, v in -0.009..0.009f64,
            fd in prop::array::uniform3(-1.0..1.0f64),
            mag in 0.01..0.3f64,
        ) {
            let f = default_finger("f");
            let hand = Isometry3::from_parts(
                Translation3::new(pos[0], pos[1], pos[2]),
                UnitQuaternion::from_scaled_axis(Vector3::from(rot)),
            );
            let dir = Vector3::from(fd);
            prop_assume!(dir.norm() > 0.1);
            let fw = dir.normalize() * mag;
            let c_link = Vector3::new(u, v, -0.007);
            let th = equilibrium(&f, &hand, 1, &c_link, &fw);
            let pose = forward(&f, &hand, &th).unwrap();
            let est = estimate_force(&f, &pose, &th, 1, &pose.to_world(1, &c_link)).unwrap();
            prop_assert!(est.unobservable.is_none());
            prop_assert!((est.force - fw).norm() <= 1e-9 * fw.norm(), "{:?} vs {:?}", est.force, fw);
            prop_assert!(est.residual < 1e-12);
        }
    }
}
