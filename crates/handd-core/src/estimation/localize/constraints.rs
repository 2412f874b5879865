//! The linear constraints one reading puts on a contact point, and how the
//! angle noise moves them (see [`super::live`] for the derivation).
//!
//! For a contact on link L at the world point c, one reading gives the rows
//! `a_r · c = d_r`:
//!
//! | row | a | d | holds because |
//! |---|---|---|---|
//! | face | n (outward normal, world) | n · x_f | c lies on the face plane (eq. 6–7) |
//! | torque j ≤ L | τ_j = R_j K_j θ_j | τ_j · p_j | τ_j = (c − p_j) × F is ⊥ c − p_j |
//! | pair 1 ≤ j ≤ L | 0 | −(τ_{j−1} − τ_j) · (p_j − p_{j−1}) | τ_{j−1} − τ_j = (p_j − p_{j−1}) × F |
//!
//! and each row's noise: `δa_r = Σ_i Da_ri δθ_i`, `δd_r = Σ_i Dd_ri · δθ_i`
//! for the deflection errors δθ_i (rad, joint i's rest frame) of the joints
//! i ≤ L. An error δθ_i turns everything distal to joint i by the world
//! rotation `ω_i = M_i δθ_i` about the pivot p_i, with `M_i = R_i J_l(θ_i)`
//! (R_i the joint's rest rotation, J_l the left Jacobian of SO(3)); a plane
//! (a, d) carried by that rotation changes by `δa = ω × a`,
//! `δd = ω · (a × p_i)`. A torque also changes directly, `δτ_i = R_i K_i δθ_i`.
//!
//! A contact that rolls on a curved object (a pad rocked on a knob) is not
//! one point: it stays at `o − ρ n` for the object's centre of curvature o
//! and radius ρ, n the face's outward normal of the reading. Both rows are
//! linear in (o, ρ): the face row `n · o − ρ = n · x_f` and the torque rows
//! `τ_j · o − ρ τ_j · n = τ_j · p_j` (b = −1 and −τ_j · n; the pair rows
//! hold no point). b of a torque row is as noisy as the row:
//! `δb = −(δτ · n + τ · δn)`, δn the face row's δa (`Db`).
//!
//! Positions are relative to the localiser's reference origin.

use nalgebra::{Matrix3, Vector3};

use super::prepared::{FaceGeom, Prepared};
use crate::estimation::geometry::skew;
use crate::estimation::kinematics::FingerPose;
use crate::estimation::model::Finger;

/// The most links a finger may have for the recursive localiser.
pub const MAX_LINKS: usize = 4;

/// The most rows of one reading: face, L + 1 torque rows and L pair rows for
/// a contact on link L ≤ MAX_LINKS − 1.
pub(super) const MAX_ROWS: usize = 2 * MAX_LINKS;

/// One joint of one reading.
#[derive(Debug, Clone, Copy)]
pub(super) struct JointFrame {
    /// The pivot, relative to the reference origin.
    pub pivot: Vector3<f64>,
    /// Rest rotation R_j (joint frame → world).
    pub rest: Matrix3<f64>,
    pub stiffness: Matrix3<f64>,
    /// The measured torque R_j K_j θ_j, world, N·m.
    pub tau: Vector3<f64>,
    /// M_j = R_j J_l(θ_j): a deflection error → world rotation.
    pub omega: Matrix3<f64>,
}

/// One reading, prepared once for every face hypothesis.
#[derive(Debug, Clone)]
pub(super) struct ReadingFrame {
    pub prepared: Prepared,
    pub joints: Vec<JointFrame>,
}

impl ReadingFrame {
    /// `None` when the stiffness of a joint is singular.
    pub fn new(
        finger: &Finger,
        pose: &FingerPose,
        theta: &[Vector3<f64>],
        origin: &Vector3<f64>,
    ) -> Option<ReadingFrame> {
        let prepared = Prepared::from_pose(finger, pose, theta, &[], origin).ok()?;
        let joints = finger
            .links
            .iter()
            .enumerate()
            .map(|(j, link)| {
                let rest = pose.rest_rotation(j).to_rotation_matrix().into_inner();
                let stiffness = link.joint.stiffness_matrix();
                JointFrame {
                    pivot: prepared.joints[j].pivot,
                    rest,
                    stiffness,
                    tau: rest * (stiffness * theta[j]),
                    omega: rest * left_jacobian(&theta[j]),
                }
            })
            .collect();
        Some(ReadingFrame { prepared, joints })
    }
}

/// The left Jacobian of SO(3): `exp([θ + δ]×) ≈ exp([J_l(θ) δ]×) exp([θ]×)`.
pub(super) fn left_jacobian(theta: &Vector3<f64>) -> Matrix3<f64> {
    let a2 = theta.norm_squared();
    let (p, q) = if a2 < 1e-8 {
        (0.5 - a2 / 24.0, 1.0 / 6.0 - a2 / 120.0)
    } else {
        let a = a2.sqrt();
        ((1.0 - a.cos()) / a2, (a - a.sin()) / (a2 * a))
    };
    let s = skew(theta);
    Matrix3::identity() + s * p + s * s * q
}

/// The rows of one reading for one face hypothesis.
#[derive(Debug, Clone)]
pub(super) struct Rows {
    /// Rows in use.
    pub m: usize,
    /// Joints whose noise moves the rows (L + 1).
    pub joints: usize,
    pub a: [Vector3<f64>; MAX_ROWS],
    pub d: [f64; MAX_ROWS],
    /// The coefficient of the rolling radius ρ (see [`super::information`]):
    /// a contact rolling on a curved object of radius ρ about its centre o
    /// is at `o − ρ n`, so the rows read `a · o + b ρ = d`.
    pub b: [f64; MAX_ROWS],
    /// `Da[r][i]`: δa_r per δθ_i.
    pub da: [[Matrix3<f64>; MAX_LINKS]; MAX_ROWS],
    /// `Dd[r][i]`: δd_r = Dd · δθ_i.
    pub dd: [[Vector3<f64>; MAX_LINKS]; MAX_ROWS],
    /// `Db[r][i]`: δb_r = Db · δθ_i (the rolling coefficient of a torque
    /// plane, `−τ · n`, moves with both).
    pub db: [[Vector3<f64>; MAX_LINKS]; MAX_ROWS],
}

impl Rows {
    fn empty(joints: usize) -> Rows {
        Rows {
            m: 0,
            joints,
            a: [Vector3::zeros(); MAX_ROWS],
            d: [0.0; MAX_ROWS],
            b: [0.0; MAX_ROWS],
            da: [[Matrix3::zeros(); MAX_LINKS]; MAX_ROWS],
            dd: [[Vector3::zeros(); MAX_LINKS]; MAX_ROWS],
            db: [[Vector3::zeros(); MAX_LINKS]; MAX_ROWS],
        }
    }

    /// Adds a plane (a, d) carried by the links distal to every joint
    /// i < `carried` (the rotation part of its noise).
    fn push_carried(&mut self, frame: &ReadingFrame, a: Vector3<f64>, d: f64, carried: usize) {
        let r = self.m;
        self.a[r] = a;
        self.d[r] = d;
        let sa = skew(&a);
        for (i, j) in frame.joints[..carried].iter().enumerate() {
            self.da[r][i] = -sa * j.omega;
            self.dd[r][i] = j.omega.tr_mul(&a.cross(&j.pivot));
        }
        self.m += 1;
    }

    /// The noise Jacobian of row r's residual `a · x − d` at `x`, per joint.
    pub fn residual_jacobian(&self, r: usize, i: usize, x: &Vector3<f64>) -> Vector3<f64> {
        self.da[r][i].tr_mul(x) - self.dd[r][i]
    }
}

/// The rows of a contact on face `g` (link L) in one reading. Needs
/// L < [`MAX_LINKS`].
pub(super) fn rows(frame: &ReadingFrame, g: &FaceGeom) -> Rows {
    let link = g.face.link;
    let mut rows = Rows::empty(link + 1);
    // Face plane, carried by every joint up to L.
    let lf = &frame.prepared.links[link];
    let n = lf.rot * g.normal;
    let mut on_plane = Vector3::zeros();
    on_plane[g.axis] = g.level;
    let xf = lf.rot * on_plane + lf.origin;
    rows.push_carried(frame, n, n.dot(&xf), link + 1);
    rows.b[0] = -1.0;
    // Torque planes through each pivot: carried by the joints proximal to
    // j, plus the direct change of τ_j.
    for (j, jf) in frame.joints[..=link].iter().enumerate() {
        let r = rows.m;
        rows.push_carried(frame, jf.tau, jf.tau.dot(&jf.pivot), j);
        rows.b[r] = -jf.tau.dot(&n);
        let rk = jf.rest * jf.stiffness;
        rows.da[r][j] = rk;
        rows.dd[r][j] = rk.tr_mul(&jf.pivot);
        // δb = −(δτ · n + τ · δn), δn the face row's δa.
        for i in 0..=link {
            rows.db[r][i] = -(rows.da[r][i].tr_mul(&n) + rows.da[0][i].tr_mul(&jf.tau));
        }
    }
    // Torque differences across each pair of joints (no c).
    for j in 1..=link {
        let (a, b) = (&frame.joints[j - 1], &frame.joints[j]);
        let e = b.pivot - a.pivot;
        let r = rows.m;
        rows.d[r] = -(a.tau - b.tau).dot(&e);
        // d = −h: Dd = −Dh with Dh_{j−1} = K Rᵀ e + Mᵀ (e × τ_{j−1}),
        // Dh_j = −K Rᵀ e.
        rows.dd[r][j - 1] = -((a.rest * a.stiffness).tr_mul(&e) + a.omega.tr_mul(&e.cross(&a.tau)));
        rows.dd[r][j] = (b.rest * b.stiffness).tr_mul(&e);
        rows.m += 1;
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::kinematics::forward;
    use crate::estimation::localize::prepared::FaceGeom;
    use crate::estimation::model::{Face, FaceRef, default_finger};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn frame(
        finger: &Finger,
        hand: &Isometry3<f64>,
        theta: &[Vector3<f64>],
        origin: &Vector3<f64>,
    ) -> ReadingFrame {
        let pose = forward(finger, hand, theta).unwrap();
        ReadingFrame::new(finger, &pose, theta, origin).unwrap()
    }

    #[test]
    fn left_jacobian_matches_a_finite_difference() {
        let th = Vector3::new(0.2, -0.35, 0.1);
        let jl = left_jacobian(&th);
        let r0 = UnitQuaternion::from_scaled_axis(th);
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = 1e-7;
            let r1 = UnitQuaternion::from_scaled_axis(th + d);
            let w = (r1 * r0.inverse()).scaled_axis() / 1e-7;
            assert!((w - jl.column(k)).norm() < 1e-6, "{w} vs {}", jl.column(k));
        }
    }

    /// The analytic noise Jacobians of every row equal central differences
    /// of the rows under a perturbation of each deflection component, for
    /// every face of both links.
    #[test]
    fn row_jacobians_match_finite_differences() {
        let f = default_finger("f");
        let hand = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.2)),
        );
        let theta = vec![
            Vector3::new(0.04, -0.2, 0.06),
            Vector3::new(-0.02, 0.05, 0.03),
        ];
        let origin = Vector3::new(0.05, -0.1, 0.2);
        let base = frame(&f, &hand, &theta, &origin);
        let h = 1e-6;
        for face in f.all_faces() {
            let g = FaceGeom::new(&f, face);
            let r0 = rows(&base, &g);
            assert_eq!(r0.m, 2 * face.link + 2);
            for i in 0..=face.link {
                for k in 0..3 {
                    let mut plus = theta.clone();
                    let mut minus = theta.clone();
                    plus[i][k] += h;
                    minus[i][k] -= h;
                    let rp = rows(&frame(&f, &hand, &plus, &origin), &g);
                    let rm = rows(&frame(&f, &hand, &minus, &origin), &g);
                    for r in 0..r0.m {
                        let da = (rp.a[r] - rm.a[r]) / (2.0 * h);
                        let dd = (rp.d[r] - rm.d[r]) / (2.0 * h);
                        let an_a = r0.da[r][i].column(k).into_owned();
                        let an_d = r0.dd[r][i][k];
                        let scale = 1.0 + an_a.norm() + an_d.abs();
                        assert!(
                            (da - an_a).norm() < 1e-6 * scale,
                            "{face:?} row {r} joint {i} axis {k}: {da} vs {an_a}"
                        );
                        assert!(
                            (dd - an_d).abs() < 1e-6 * scale,
                            "{face:?} row {r} joint {i} axis {k}: {dd} vs {an_d}"
                        );
                    }
                }
            }
        }
    }

    /// A contact in equilibrium satisfies every row of its face exactly.
    #[test]
    fn the_true_contact_satisfies_its_rows() {
        let f = default_finger("f");
        let hand = Isometry3::from_parts(
            Translation3::new(0.2, 0.1, -0.1),
            UnitQuaternion::from_scaled_axis(Vector3::new(-0.4, 0.2, 0.7)),
        );
        let origin = Vector3::new(0.2, 0.1, -0.1);
        for (link, face, q) in [
            (1, Face::NegZ, Vector3::new(0.02, 0.003, -0.007)),
            (0, Face::NegZ, Vector3::new(0.04, -0.004, -0.008)),
            (1, Face::PosY, Vector3::new(0.03, 0.009, 0.002)),
        ] {
            let force = Vector3::new(0.05, -0.1, 0.2);
            let theta =
                crate::estimation::force::equilibrium_deflections(&f, &hand, link, &q, &force)
                    .unwrap();
            let fr = frame(&f, &hand, &theta, &origin);
            let pose = forward(&f, &hand, &theta).unwrap();
            let c = pose.to_world(link, &q) - origin;
            let r = rows(&fr, &FaceGeom::new(&f, FaceRef { link, face }));
            for k in 0..r.m {
                // Rows are in m (face) or N·m·m (torque, pair) with torques
                // of about 0.01 N·m: 1e-13 is rounding.
                let e = (r.a[k].dot(&c) - r.d[k]).abs();
                assert!(e < 1e-13, "{face:?} row {k}: {e}");
            }
        }
    }
}
