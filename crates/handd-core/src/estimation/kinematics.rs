//! Forward kinematics of a finger (the paper's eq. 3–7).
//!
//! The frame chain (docs: conventions): `world_T_link1 = world_T_hand ·
//! hand_T_j1 · Rot(exp(θ1))`, then `world_T_link(k+1) = world_T_link(k) ·
//! link(k)_T_j(k+1) · Rot(exp(θ(k+1)))`. Each link frame's origin is its
//! joint's pivot. The *rest frame* of joint k is the link frame before the
//! deflection rotation, `world_T_link(k−1) · link(k−1)_T_jk`; joint torques
//! τ = K θ are expressed in it.
//!
//! Eq. 3 and 5 are the same chain written out for a point on link 2:
//! `c_w = R_h (R_1 (R_2 c_2 + P_2) + P_1) + P_h`, with `R_k` including the
//! joint's rest orientation and its deflection. Eq. 6–7 move a face plane
//! (n̂, x) the same way (normals by rotation only).
//!
//! Units: metres and radians. Pure: no I/O.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::geometry::exp_map;
use super::model::{FaceRef, Finger};

/// The frames of one link for one configuration, all in world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkFrame {
    /// The joint's rest frame (origin at the pivot).
    pub world_t_rest: Isometry3<f64>,
    /// The link frame (rest frame rotated by exp(θ)).
    pub world_t_link: Isometry3<f64>,
}

/// A plane with outward unit normal `normal` through `point` (eq. 6–7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: Vector3<f64>,
    pub point: Vector3<f64>,
}

impl Plane {
    /// Signed distance of `p` from the plane, positive on the outward side.
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(&(p - self.point))
    }

    /// The plane as `n · x = d`.
    pub fn offset(&self) -> f64 {
        self.normal.dot(&self.point)
    }
}

/// Why a configuration could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    #[error("expected {expected} joint deflections (one per link), got {got}")]
    JointCount { expected: usize, got: usize },
    #[error("joint deflection {joint} is not finite")]
    NonFinite { joint: usize },
}

/// Forward kinematics of a finger in one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerPose {
    pub links: Vec<LinkFrame>,
}

/// Evaluates the frame chain for `joints` (one rotation vector per link, rad)
/// with the hand at `world_t_hand`.
pub fn forward(
    finger: &Finger,
    world_t_hand: &Isometry3<f64>,
    joints: &[Vector3<f64>],
) -> Result<FingerPose, KinematicsError> {
    if joints.len() != finger.links.len() {
        return Err(KinematicsError::JointCount {
            expected: finger.links.len(),
            got: joints.len(),
        });
    }
    let mut links = Vec::with_capacity(joints.len());
    let mut parent = *world_t_hand;
    for (k, (link, theta)) in finger.links.iter().zip(joints).enumerate() {
        if !theta.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::NonFinite { joint: k });
        }
        let world_t_rest = parent * link.joint.rest_pose().to_isometry();
        let world_t_link =
            world_t_rest * Isometry3::from_parts(Translation3::identity(), exp_map(theta));
        links.push(LinkFrame {
            world_t_rest,
            world_t_link,
        });
        parent = world_t_link;
    }
    Ok(FingerPose { links })
}

impl FingerPose {
    /// The pivot of joint `k` (origin of link k's frame) in world.
    pub fn pivot(&self, k: usize) -> Vector3<f64> {
        self.links[k].world_t_link.translation.vector
    }

    /// The rotation from joint `k`'s rest frame to world (R_w,j_rest).
    pub fn rest_rotation(&self, k: usize) -> UnitQuaternion<f64> {
        self.links[k].world_t_rest.rotation
    }

    /// The rotation matrix of link `k`'s frame in world.
    pub fn link_rotation(&self, k: usize) -> Rotation3<f64> {
        self.links[k].world_t_link.rotation.to_rotation_matrix()
    }

    /// A point given in link `k`'s frame, in world (eq. 4–5).
    pub fn to_world(&self, k: usize, p: &Vector3<f64>) -> Vector3<f64> {
        (self.links[k].world_t_link * Point3::from(*p)).coords
    }

    /// A world point in link `k`'s frame.
    pub fn to_link(&self, k: usize, p: &Vector3<f64>) -> Vector3<f64> {
        (self.links[k]
            .world_t_link
            .inverse_transform_point(&Point3::from(*p)))
        .coords
    }

    /// The plane of a face in world (eq. 6–7).
    pub fn face_plane(&self, finger: &Finger, f: FaceRef) -> Plane {
        let (n, x) = finger.links[f.link].geometry.face_plane(f.face);
        let iso = &self.links[f.link].world_t_link;
        Plane {
            normal: iso.rotation * n,
            point: (iso * Point3::from(x)).coords,
        }
    }

    /// The finger's tip point in world: the `tip` of the last link that has
    /// one (the model puts it on the distal link).
    pub fn tip(&self, finger: &Finger) -> Option<Vector3<f64>> {
        finger
            .links
            .iter()
            .enumerate()
            .rev()
            .find_map(|(k, l)| l.tip.map(|t| self.to_world(k, &Vector3::from(t))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::geometry::{Pose, Quat};
    use crate::estimation::model::{Face, default_finger};
    use proptest::prelude::*;

    fn straight_finger() -> Finger {
        let mut f = default_finger("f");
        f.links[1].joint.orientation = Quat::IDENTITY;
        f
    }

    #[test]
    fn rest_pose_tip_is_at_link_lengths() {
        let f = straight_finger();
        let p = forward(&f, &Isometry3::identity(), &[Vector3::zeros(); 2]).unwrap();
        let tip = p.tip(&f).unwrap();
        assert!((tip - Vector3::new(0.115, 0.0, -0.007)).norm() < 1e-15);
        assert!((p.pivot(1) - Vector3::new(0.07, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn flexion_moves_the_tip_by_l_sin_theta() {
        // A single flexion θ about y at the base: a point at distance L along x
        // moves to (L cos θ, 0, −L sin θ).
        let f = straight_finger();
        let th = 0.3_f64;
        let p = forward(
            &f,
            &Isometry3::identity(),
            &[Vector3::new(0.0, th, 0.0), Vector3::zeros()],
        )
        .unwrap();
        let on_axis = p.to_world(1, &Vector3::new(0.045, 0.0, 0.0));
        let l = 0.115;
        assert!((on_axis - Vector3::new(l * th.cos(), 0.0, -l * th.sin())).norm() < 1e-15);
    }

    #[test]
    fn distal_preshape_is_thirty_degrees_toward_the_pad() {
        let f = default_finger("f");
        let p = forward(&f, &Isometry3::identity(), &[Vector3::zeros(); 2]).unwrap();
        let dir = p.to_world(1, &Vector3::new(1.0, 0.0, 0.0)) - p.pivot(1);
        let c = 30f64.to_radians();
        assert!((dir - Vector3::new(c.cos(), 0.0, -c.sin())).norm() < 1e-12);
    }

    #[test]
    fn hand_pose_translates_and_rotates_everything() {
        let f = default_finger("f");
        let joints = [Vector3::new(0.05, 0.2, -0.03), Vector3::new(0.0, 0.1, 0.02)];
        let base = forward(&f, &Isometry3::identity(), &joints).unwrap();
        let hand = Pose {
            position: [0.3, -0.1, 0.2],
            orientation: Quat::from_unit(&UnitQuaternion::from_scaled_axis(Vector3::new(
                0.3, -0.2, 1.0,
            ))),
        }
        .to_isometry();
        let moved = forward(&f, &hand, &joints).unwrap();
        let t = base.tip(&f).unwrap();
        assert!(((hand * Point3::from(t)).coords - moved.tip(&f).unwrap()).norm() < 1e-14);
    }

    #[test]
    fn wrong_joint_count_is_an_error() {
        let f = default_finger("f");
        let e = forward(&f, &Isometry3::identity(), &[Vector3::zeros()]).unwrap_err();
        assert_eq!(
            e,
            KinematicsError::JointCount {
                expected: 2,
                got: 1
            }
        );
    }

    #[test]
    fn pad_plane_of_straight_finger_faces_down() {
        let f = straight_finger();
        let p = forward(&f, &Isometry3::identity(), &[Vector3::zeros(); 2]).unwrap();
        let plane = p.face_plane(
            &f,
            FaceRef {
                link: 1,
                face: Face::NegZ,
            },
        );
        assert!((plane.normal - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        assert!((plane.offset() - 0.007).abs() < 1e-15);
    }

    proptest! {
        #[test]
        fn world_link_round_trip(
            hx in -1.0..1.0f64, hy in -1.0..1.0f64, hz in -1.0..1.0f64,
            a in prop::array::uniform3(-0.3..0.3f64),
            b in prop::array::uniform3(-0.3..0.3f64),
            px in -0.05..0.05f64, py in -0.05..0.05f64, pz in -0.05..0.05f64,
        ) {
            let f = default_finger("f");
            let hand = Isometry3::from_parts(
                Translation3::new(px, py, pz),
                UnitQuaternion::from_scaled_axis(Vector3::new(hx, hy, hz)),
            );
            let pose = forward(&f, &hand, &[Vector3::from(a), Vector3::from(b)]).unwrap();
            let p = Vector3::new(0.01, -0.002, 0.004);
            for k in 0..2 {
                let back = pose.to_link(k, &pose.to_world(k, &p));
                prop_assert!((back - p).norm() < 1e-13);
            }
            // Points on a face stay on its world plane (eq. 6–7 agree with eq. 4–5).
            for fr in f.all_faces() {
                let (_, x) = f.links[fr.link].geometry.face_plane(fr.face);
                let plane = pose.face_plane(&f, fr);
                let w = pose.to_world(fr.link, &x);
                prop_assert!(plane.signed_distance(&w).abs() < 1e-14);
                prop_assert!((plane.normal.norm() - 1.0).abs() < 1e-14);
            }
            // The distal pivot is where link 1's frame puts the joint position.
            let j2 = pose.to_world(0, &Vector3::from(f.links[1].joint.position));
            prop_assert!((j2 - pose.pivot(1)).norm() < 1e-14);
        }
    }
}
