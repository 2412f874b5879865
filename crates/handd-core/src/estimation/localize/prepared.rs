//! Everything about one reading that does not depend on the candidate:
//! forward kinematics, link frames, the world planes of the faces (eq. 6–7)
//! and the per-joint maps of the force model (eq. 8), computed once per
//! localisation instead of once per face tuple.
//!
//! World positions are stored relative to a reference origin (the first
//! pivot of the first reading) so that the plane offsets and line parameters
//! stay small numbers whatever the hand's distance from the world origin.

use nalgebra::{Matrix3, Vector3};

use super::Reading;
use crate::estimation::geometry::skew;
use crate::estimation::kinematics::{FingerPose, forward};
use crate::estimation::model::{FaceRef, Finger};

/// The fixed description of one face of the face list, in its link frame.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub(super) struct FaceGeom {
    pub face: FaceRef,
    /// Index of the axis the face is normal to.
    pub axis: usize,
    /// The face's coordinate along `axis` (the plane `q[axis] = level`).
    pub level: f64,
    /// The two in-plane axes and their bounds.
    pub extent: [(usize, f64, f64); 2],
    /// Outward unit normal, link frame.
    pub normal: Vector3<f64>,
}

impl FaceGeom {
    pub fn new(finger: &Finger, face: FaceRef) -> FaceGeom {
        let geometry = &finger.links[face.link].geometry;
        let (normal, point) = geometry.face_plane(face.face);
        let axis = face.face.axis();
        FaceGeom {
            face,
            axis,
            level: point[axis],
            extent: geometry.face_extent(face.face),
            normal,
        }
    }
}

/// A link frame with its translation relative to the reference origin:
/// `x_rel = rot · q + origin`.
#[derive(Debug, Clone, Copy)]
pub(super) struct LinkFrame {
    pub rot: Matrix3<f64>,
    pub origin: Vector3<f64>,
}

impl LinkFrame {
    /// A point relative to the reference origin, in the link frame.
    pub fn link_point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rot.tr_mul(&(x - self.origin))
    }

    /// A direction, in the link frame.
    pub fn link_dir(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rot.tr_mul(v)
    }
}

/// One joint of the force model `θ̂_j = A_j ((c − p_j) × F)`, with
/// `A_j = K_j⁻¹ R_jᵀ` (R_j the joint's rest rotation in world).
#[derive(Debug, Clone, Copy)]
pub(super) struct JointModel {
    pub a: Matrix3<f64>,
    /// The pivot, relative to the reference origin.
    pub pivot: Vector3<f64>,
    pub theta: Vector3<f64>,
    /// `Aᵀ A` and `Aᵀ θ`, for the normal equations.
    pub w: Matrix3<f64>,
    pub h: Vector3<f64>,
}

/// A reading with everything the candidate tests need.
#[derive(Debug, Clone)]
pub(super) struct Prepared {
    pub links: Vec<LinkFrame>,
    /// World normal and offset `n · x_rel = d` of every face of the list.
    pub planes: Vec<(Vector3<f64>, f64)>,
    pub joints: Vec<JointModel>,
    /// Per contact link L, sums over the joints j ≤ L.
    pub sums: Vec<LeverSums>,
    /// Σ |θ_j|² over all joints.
    pub theta_sq: f64,
}

/// Sums over the joints proximal to a contact link that make the normal
/// equations of a contact at c quadratic in c: with S_c = [c]×,
/// `Σ_j [c − p_j]×ᵀ W_j [c − p_j]× = S_cᵀ w S_c − S_cᵀ cw − cwᵀ S_c + d`
/// and `Σ_j h_j × (c − p_j) = h × c − hp`.
#[derive(Debug, Clone, Copy)]
pub(super) struct LeverSums {
    /// Σ W_j.
    pub w: Matrix3<f64>,
    /// Σ W_j [p_j]×.
    pub cw: Matrix3<f64>,
    /// Σ [p_j]×ᵀ W_j [p_j]×.
    pub d: Matrix3<f64>,
    /// Σ h_j.
    pub h: Vector3<f64>,
    /// Σ h_j × p_j.
    pub hp: Vector3<f64>,
}

impl LeverSums {
    fn new(joints: &[JointModel]) -> LeverSums {
        let mut s = LeverSums {
            w: Matrix3::zeros(),
            cw: Matrix3::zeros(),
            d: Matrix3::zeros(),
            h: Vector3::zeros(),
            hp: Vector3::zeros(),
        };
        for j in joints {
            let sp = skew(&j.pivot);
            s.w += j.w;
            s.cw += j.w * sp;
            s.d += sp.tr_mul(&(j.w * sp));
            s.h += j.h;
            s.hp += j.h.cross(&j.pivot);
        }
        s
    }
}

/// Why a reading could not be prepared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum PrepareError {
    Kinematics,
    SingularStiffness { link: usize },
}

impl Prepared {
    pub fn new(
        finger: &Finger,
        reading: &Reading,
        faces: &[FaceGeom],
        origin: &Vector3<f64>,
    ) -> Result<Prepared, PrepareError> {
        let pose = forward(finger, &reading.hand, &reading.joints)
            .map_err(|_| PrepareError::Kinematics)?;
        Prepared::from_pose(finger, &pose, &reading.load(), faces, origin)
    }

    /// As [`Prepared::new`], from the reading's forward kinematics.
    pub fn from_pose(
        finger: &Finger,
        pose: &FingerPose,
        joints: &[Vector3<f64>],
        faces: &[FaceGeom],
        origin: &Vector3<f64>,
    ) -> Result<Prepared, PrepareError> {
        let links: Vec<LinkFrame> = pose
            .links
            .iter()
            .map(|l| LinkFrame {
                rot: l.world_t_link.rotation.to_rotation_matrix().into_inner(),
                origin: l.world_t_link.translation.vector - origin,
            })
            .collect();
        let planes = faces
            .iter()
            .map(|g| {
                let frame = &links[g.face.link];
                let n = frame.rot * g.normal;
                let mut on_plane = Vector3::zeros();
                on_plane[g.axis] = g.level;
                (n, n.dot(&(frame.rot * on_plane + frame.origin)))
            })
            .collect();
        let joints = joint_models(finger, pose, joints, origin)?;
        let sums = (0..joints.len())
            .map(|l| LeverSums::new(&joints[..=l]))
            .collect();
        let theta_sq = joints.iter().map(|j| j.theta.norm_squared()).sum();
        Ok(Prepared {
            links,
            planes,
            joints,
            sums,
            theta_sq,
        })
    }

    /// Σ |θ_j|² over the joints distal to `link` (which a contact on `link`
    /// cannot deflect).
    pub fn distal_theta_sq(&self, link: usize) -> f64 {
        self.joints[link + 1..]
            .iter()
            .map(|j| j.theta.norm_squared())
            .sum()
    }
}

fn joint_models(
    finger: &Finger,
    pose: &FingerPose,
    joints: &[Vector3<f64>],
    origin: &Vector3<f64>,
) -> Result<Vec<JointModel>, PrepareError> {
    finger
        .links
        .iter()
        .enumerate()
        .map(|(j, link)| {
            let k_inv = link
                .joint
                .stiffness_matrix()
                .try_inverse()
                .ok_or(PrepareError::SingularStiffness { link: j })?;
            let r = pose.rest_rotation(j).to_rotation_matrix().into_inner();
            let a = k_inv * r.transpose();
            Ok(JointModel {
                a,
                pivot: pose.pivot(j) - origin,
                theta: joints[j],
                w: a.tr_mul(&a),
                h: a.tr_mul(&joints[j]),
            })
        })
        .collect()
}
