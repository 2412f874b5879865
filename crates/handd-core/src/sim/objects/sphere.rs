//! A solid sphere object.
//!
//! Contact with a link box (exact): the box point closest to the centre
//! (clamping the centre in the link frame); the gap is that distance minus
//! the radius. When the centre is inside the box the depth is the radius
//! plus the centre's distance to the nearest box face, and the box must move
//! out through that face.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::placed::PlacedBox;
use super::{BoxContact, check_common, check_finite, check_positive};
use crate::estimation::geometry::Vec3;
use crate::sim::scene_error::SceneError;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sphere {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    pub center: Vec3,
    pub radius: f64,
}

impl Sphere {
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        (p - Vector3::from(self.center)).norm() - self.radius
    }

    /// Radial direction; +z at the centre itself.
    pub fn normal_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        (p - Vector3::from(self.center))
            .try_normalize(0.0)
            .unwrap_or_else(Vector3::z)
    }

    pub(crate) fn contact(&self, b: &PlacedBox) -> BoxContact {
        let s = Vector3::from(self.center);
        let sl = b.to_local(&s);
        let q = Vector3::from_fn(|i, _| sl[i].clamp(b.lo[i], b.hi[i]));
        if q == sl {
            return self.centre_inside(b, &s, &sl);
        }
        let diff = b.to_world(&q) - s;
        let dc = diff.norm();
        let normal = diff / dc;
        BoxContact::from_object_point(dc - self.radius, s + self.radius * normal, normal)
    }

    /// The centre is in the (closed) box: leave through the nearest face.
    fn centre_inside(&self, b: &PlacedBox, s: &Vector3<f64>, sl: &Vector3<f64>) -> BoxContact {
        let mut best = (f64::INFINITY, Vector3::zeros());
        for i in 0..3 {
            for (depth, sign) in [(sl[i] - b.lo[i], -1.0), (b.hi[i] - sl[i], 1.0)] {
                if depth < best.0 {
                    best = (depth, sign * b.axis(i));
                }
            }
        }
        let (f, face_normal) = best;
        let normal = -face_normal;
        BoxContact::from_object_point(-(f + self.radius), s + self.radius * normal, normal)
    }

    pub(crate) fn validated(self, path: &str) -> Result<Sphere, SceneError> {
        check_common(&self.name, self.friction, path)?;
        check_finite(&self.center, format!("{path}.center"))?;
        check_positive(self.radius, format!("{path}.radius"))?;
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::model::LinkBox;
    use crate::sim::objects::Object;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn ball(center: [f64; 3], radius: f64) -> Object {
        Object::Sphere(Sphere {
            name: None,
            friction: None,
            center,
            radius,
        })
    }

    // A 20 × 10 × 6 mm box centred on its link origin.
    const B: LinkBox = LinkBox {
        min: [-0.01, -0.005, -0.003],
        max: [0.01, 0.005, 0.003],
    };

    #[test]
    fn touching_a_face_edge_and_corner() {
        let id = Isometry3::identity();
        // Face +z: centre 0.005 + r above the face.
        let c = ball([0.002, 0.001, 0.003 + 0.005 + 0.02], 0.02).contact_with_box(&B, &id);
        assert!((c.distance - 0.005).abs() < 1e-15);
        assert!((c.point_box - Vector3::new(0.002, 0.001, 0.003)).norm() < 1e-15);
        assert!((c.normal + Vector3::z()).norm() < 1e-15);
        // Edge (+x, +z): offsets 3 mm and 4 mm → 5 mm.
        let c = ball([0.013, 0.0, 0.007], 0.002).contact_with_box(&B, &id);
        assert!((c.distance - 0.003).abs() < 1e-15);
        assert!((c.point_box - Vector3::new(0.01, 0.0, 0.003)).norm() < 1e-15);
        // Corner (+,+,+): offsets 1, 2, 2 mm → 3 mm; radius 1 mm.
        let c = ball([0.011, 0.007, 0.005], 0.001).contact_with_box(&B, &id);
        assert!((c.distance - 0.002).abs() < 1e-15);
        assert!((c.point_box - Vector3::new(0.01, 0.005, 0.003)).norm() < 1e-15);
        let on_ball = Vector3::new(0.011, 0.007, 0.005) - Vector3::new(1.0, 2.0, 2.0) * 0.001 / 3.0;
        assert!((c.point_object - on_ball).norm() < 1e-15);
        assert!((c.normal - Vector3::new(-1.0, -2.0, -2.0) / 3.0).norm() < 1e-13);
    }

    #[test]
    fn penetration_outside_and_inside_the_box() {
        // Rotated box: 90° about z swaps x and y extents.
        let iso = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        // Centre 4 mm beyond the world +y face (link +x face at y = 2.01).
        let c = ball([1.0, 2.014, 3.0], 0.005).contact_with_box(&B, &iso);
        assert!((c.distance + 0.001).abs() < 1e-14);
        assert!((c.normal + Vector3::y()).norm() < 1e-12);
        // Centre inside, 1 mm under the +z face: depth r + 1 mm, out via +z.
        let c = ball([1.0, 2.0, 3.002], 0.004).contact_with_box(&B, &iso);
        assert!((c.distance + 0.005).abs() < 1e-14);
        assert!((c.normal + Vector3::z()).norm() < 1e-15);
        assert!((c.point_box - Vector3::new(1.0, 2.0, 3.003)).norm() < 1e-14);
    }
}
