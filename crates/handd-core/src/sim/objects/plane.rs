//! A plane object: the half-space below `point` along `normal` is solid.
//!
//! Contact with a link box (exact): the deepest vertex along `−normal`; when
//! vertices tie within `TIE × (largest box edge)` the contact point is the
//! midpoint of the tied edge or face, so a pad lying flat on a table touches
//! at the pad's centre. The distance is the exact minimum over the box (no
//! tie rounding).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::placed::PlacedBox;
use super::{BoxContact, check_common, check_finite, normalised, unit};
use crate::estimation::geometry::Vec3;
use crate::sim::scene_error::SceneError;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// A point of the plane, world, m.
    pub point: Vec3,
    /// Outward normal (away from the solid side), normalised on validation.
    pub normal: Vec3,
}

impl Plane {
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        unit(&self.normal).dot(&(p - Vector3::from(self.point)))
    }

    pub fn normal_at(&self, _p: &Vector3<f64>) -> Vector3<f64> {
        unit(&self.normal)
    }

    pub(crate) fn contact(&self, b: &PlacedBox) -> BoxContact {
        let n = unit(&self.normal);
        let low = b.lowest_along(&n);
        let distance = low.value - n.dot(&Vector3::from(self.point));
        let point_box = b.to_world(&low.mid());
        BoxContact {
            distance,
            point_object: point_box - distance * n,
            point_box,
            normal: n,
        }
    }

    pub(crate) fn validated(mut self, path: &str) -> Result<Plane, SceneError> {
        check_common(&self.name, self.friction, path)?;
        check_finite(&self.point, format!("{path}.point"))?;
        self.normal = normalised(&self.normal, format!("{path}.normal"))?;
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::model::LinkBox;
    use crate::sim::objects::Object;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn table() -> Object {
        Object::Plane(Plane {
            name: None,
            friction: None,
            point: [0.0, 0.0, 0.0],
            normal: [0.0, 0.0, 1.0],
        })
    }

    // The distal link box of the default finger: 45 × 18 × 14 mm.
    const DISTAL: LinkBox = LinkBox {
        min: [0.0, -0.009, -0.007],
        max: [0.045, 0.009, 0.007],
    };

    #[test]
    fn box_hovering_2mm_touches_at_pad_centre() {
        // Link frame axis-aligned, pad (−z) 2 mm above the table.
        let iso = Isometry3::translation(0.1, 0.2, 0.009);
        let c = table().contact_with_box(&DISTAL, &iso);
        assert!((c.distance - 0.002).abs() < 1e-15);
        assert!((c.point_box - Vector3::new(0.1225, 0.2, 0.002)).norm() < 1e-15);
        assert!((c.point_object - Vector3::new(0.1225, 0.2, 0.0)).norm() < 1e-15);
        assert_eq!(c.normal, Vector3::z());
    }

    #[test]
    fn box_penetrating_1mm() {
        let iso = Isometry3::translation(0.0, 0.0, 0.006);
        let c = table().contact_with_box(&DISTAL, &iso);
        assert!((c.distance + 0.001).abs() < 1e-15);
        assert!((c.point_box - Vector3::new(0.0225, 0.0, -0.001)).norm() < 1e-15);
        assert!(c.point_object.z.abs() < 1e-15);
    }

    #[test]
    fn tilted_box_touches_at_the_lowest_edge_midpoint() {
        // 30° about y turns link x toward −z: the far bottom edge
        // (x = 0.045, z = −0.007, y ∈ [−9, 9] mm) is lowest.
        let th = 30f64.to_radians();
        let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), th);
        let iso = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.05), rot);
        let c = table().contact_with_box(&DISTAL, &iso);
        // Edge point in world: x = 0.045 cos + (−0.007) sin, z = 0.05 − 0.045 sin − 0.007 cos.
        let x = 0.045 * th.cos() - 0.007 * th.sin();
        let z = 0.05 - 0.045 * th.sin() - 0.007 * th.cos();
        assert!((c.distance - z).abs() < 1e-15);
        assert!((c.point_box - Vector3::new(x, 0.0, z)).norm() < 1e-15);
        assert!((c.point_object - Vector3::new(x, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn slanted_plane_deepest_vertex_closed_form() {
        // Plane through the origin with normal (0, 1, 1)/√2; a unit cube
        // [0,1]³ at (0, 1, 1): vertex (·, 1, 1) is lowest at distance √2.
        let plane = Object::Plane(Plane {
            name: None,
            friction: None,
            point: [0.0, 0.0, 0.0],
            normal: [0.0, 1.0, 1.0],
        });
        let cube = LinkBox {
            min: [0.0; 3],
            max: [1.0; 3],
        };
        let c = plane.contact_with_box(&cube, &Isometry3::translation(0.0, 1.0, 1.0));
        assert!((c.distance - 2f64.sqrt()).abs() < 1e-15);
        // The x edge ties: midpoint x = 0.5.
        assert!((c.point_box - Vector3::new(0.5, 1.0, 1.0)).norm() < 1e-15);
        assert!((c.point_object - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-15);
        assert!(
            (plane.signed_distance(&Vector3::new(3.0, 1.0, 0.0)) - 0.5f64.sqrt()).abs() < 1e-15
        );
    }
}
