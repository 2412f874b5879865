//! Geometric primitives shared by the whole estimation core.
//!
//! Conventions (fixed; docs: conventions): SI units; vectors are `[x, y, z]`;
//! rotations are unit quaternions serialised as `{"x","y","z","w"}`; a pose
//! is `{"position", "orientation"}`; matrices are arrays of rows. A joint
//! deflection is a rotation vector θ whose rotation is the exponential map
//! `exp([θ]×)` (axis θ/|θ|, angle |θ|). No Euler angles anywhere.
//!
//! The serde types here are plain data; the math uses `nalgebra`.

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A 3-vector as it appears on the wire: `[x, y, z]`.
pub type Vec3 = [f64; 3];

/// A 3×3 matrix as it appears on the wire: an array of rows.
pub type Mat3 = [[f64; 3]; 3];

/// A rotation as a unit quaternion in ROS / Foxglove order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quat {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quat {
    pub const IDENTITY: Quat = Quat {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// Norm of the raw (possibly not normalised) quaternion.
    pub fn norm(&self) -> f64 {
        (self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w).sqrt()
    }

    /// The rotation, normalising the quaternion. Callers validate the norm
    /// first where a non-unit quaternion must be an error.
    pub fn to_unit(self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_quaternion(Quaternion::new(self.w, self.x, self.y, self.z))
    }

    pub fn from_unit(q: &UnitQuaternion<f64>) -> Quat {
        Quat {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }
    }
}

impl Default for Quat {
    fn default() -> Self {
        Quat::IDENTITY
    }
}

/// A rigid transform: `position` of the child origin in the parent frame and
/// the `orientation` of the child frame relative to the parent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    pub position: Vec3,
    pub orientation: Quat,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        position: [0.0; 3],
        orientation: Quat::IDENTITY,
    };

    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            self.orientation.to_unit(),
        )
    }

    pub fn from_isometry(iso: &Isometry3<f64>) -> Pose {
        Pose {
            position: to_array(&iso.translation.vector),
            orientation: Quat::from_unit(&iso.rotation),
        }
    }

    /// True when every number is finite and the quaternion has unit norm
    /// within `tol`.
    pub fn is_valid(&self, tol: f64) -> bool {
        self.position.iter().all(|v| v.is_finite())
            && [
                self.orientation.x,
                self.orientation.y,
                self.orientation.z,
                self.orientation.w,
            ]
            .iter()
            .all(|v| v.is_finite())
            && (self.orientation.norm() - 1.0).abs() <= tol
    }
}

pub fn vec3(a: &Vec3) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

pub fn to_array(v: &Vector3<f64>) -> Vec3 {
    [v.x, v.y, v.z]
}

pub fn mat3(rows: &Mat3) -> Matrix3<f64> {
    Matrix3::new(
        rows[0][0], rows[0][1], rows[0][2], rows[1][0], rows[1][1], rows[1][2], rows[2][0],
        rows[2][1], rows[2][2],
    )
}

pub fn to_rows(m: &Matrix3<f64>) -> Mat3 {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// The exponential map of a rotation vector: the rotation by `|θ|` about
/// `θ/|θ|` (identity for θ = 0).
pub fn exp_map(theta: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*theta)
}

/// The logarithm of a rotation: the rotation vector with angle in [0, π].
pub fn log_map(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

/// The skew-symmetric cross-product matrix `[v]×` with `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn exp_map_of_quarter_turn_about_z_maps_x_to_y() {
        let q = exp_map(&Vector3::new(0.0, 0.0, FRAC_PI_2));
        let v = q * Vector3::x();
        assert!((v - Vector3::y()).norm() < 1e-15);
    }

    #[test]
    fn log_inverts_exp_for_moderate_angles() {
        let theta = Vector3::new(0.1, -0.4, 0.25);
        let back = log_map(&exp_map(&theta));
        assert!((back - theta).norm() < 1e-14);
    }

    #[test]
    fn skew_matches_cross_product() {
        let a = Vector3::new(1.0, -2.0, 0.5);
        let b = Vector3::new(0.3, 0.7, -1.1);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }

    #[test]
    fn quat_wire_order_is_xyzw() {
        // 30° about y, as in the model example of the conventions.
        let q: Quat = serde_json::from_str(r#"{"x":0,"y":0.2588,"z":0,"w":0.9659}"#).unwrap();
        let r = q.to_unit() * Vector3::x();
        let c = 30f64.to_radians();
        assert!((r - Vector3::new(c.cos(), 0.0, -c.sin())).norm() < 1e-4);
    }

    #[test]
    fn matrix_rows_round_trip() {
        let rows = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]];
        let m = mat3(&rows);
        assert_eq!(m[(0, 1)], 2.0);
        assert_eq!(m[(1, 0)], 4.0);
        assert_eq!(to_rows(&m), rows);
    }
}
