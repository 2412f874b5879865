//! A box object (`kind = "box"`): `center`, full edge lengths `size` and an
//! `orientation`.
//!
//! Contact with a link box: the separating-axis test over 15 axes (3 + 3 face
//! normals and the 9 edge cross products, skipping cross products shorter
//! than 1e-8, i.e. nearly parallel edges, whose axis is then already covered
//! by the face normals to within ~1e-9 m). The axis of largest gap gives the
//! distance and the normal; ties within `TIE × scale` keep the earlier axis
//! (object faces, then link faces, then edges). Contact point: the midpoint of
//! the deepest link-box feature for an object face axis, of the deepest
//! object feature for a link face axis, the closest points of the two edges
//! for an edge axis.
//!
//! Exactness: when penetrating or touching the SAT value is the exact
//! penetration depth (zero at touching). When separated it is a lower bound
//! of the Euclidean gap — exact for face–vertex, face–face and edge–edge
//! closest pairs, smaller for vertex–vertex or vertex–edge pairs — and
//! continuous.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::placed::{PlacedBox, TIE, closest_points_segments};
use super::{BoxContact, check_common, check_finite, check_positive, rotation, unit_quat};
use crate::estimation::geometry::{Quat, Vec3};
use crate::sim::scene_error::SceneError;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cuboid {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    pub center: Vec3,
    /// Full edge lengths along the box's own x, y, z, m.
    pub size: Vec3,
    #[serde(default)]
    pub orientation: Quat,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Axis {
    ObjectFace,
    LinkFace,
    Edge,
}

impl Cuboid {
    fn placed(&self) -> PlacedBox {
        let rot: Matrix3<f64> = rotation(&self.orientation)
            .to_rotation_matrix()
            .into_inner();
        PlacedBox::centred(
            Vector3::from(self.center),
            Vector3::from(self.size) / 2.0,
            rot,
        )
    }

    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        let b = self.placed();
        let q = b.to_local(p).abs() - b.hi;
        let outside = q.map(|v| v.max(0.0)).norm();
        outside + q.max().min(0.0)
    }

    pub fn normal_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let b = self.placed();
        let pl = b.to_local(p);
        let q = pl.abs() - b.hi;
        let sign = pl.map(|v| if v < 0.0 { -1.0 } else { 1.0 });
        let local = if q.max() > 0.0 {
            q.map(|v| v.max(0.0)).component_mul(&sign).normalize()
        } else {
            let i = q.imax();
            Vector3::from_fn(|k, _| if k == i { sign[i] } else { 0.0 })
        };
        b.rot * local
    }

    pub(crate) fn contact(&self, link: &PlacedBox) -> BoxContact {
        let obj = self.placed();
        let delta = link.center() - obj.center();
        let tol = TIE * link.scale().max(obj.scale());
        let mut best: Option<(f64, Vector3<f64>, Axis)> = None;
        let mut consider = |axis: Vector3<f64>, kind: Axis| {
            let n = if axis.dot(&delta) < 0.0 { -axis } else { axis };
            let gap = n.dot(&delta) - obj.radius_along(&n) - link.radius_along(&n);
            if best.is_none_or(|(g, _, _)| gap > g + tol) {
                best = Some((gap, n, kind));
            }
        };
        for i in 0..3 {
            consider(obj.axis(i), Axis::ObjectFace);
        }
        for j in 0..3 {
            consider(link.axis(j), Axis::LinkFace);
        }
        for i in 0..3 {
            for j in 0..3 {
                let c = obj.axis(i).cross(&link.axis(j));
                if c.norm() >= 1e-8 {
                    consider(c.normalize(), Axis::Edge);
                }
            }
        }
        let (gap, n, kind) = best.unwrap_or((f64::INFINITY, Vector3::z(), Axis::ObjectFace));
        feature_contact(&obj, link, gap, n, kind)
    }

    pub(crate) fn validated(mut self, path: &str) -> Result<Cuboid, SceneError> {
        check_common(&self.name, self.friction, path)?;
        check_finite(&self.center, format!("{path}.center"))?;
        for (i, s) in self.size.iter().enumerate() {
            check_positive(*s, format!("{path}.size[{i}]"))?;
        }
        self.orientation = unit_quat(&self.orientation, format!("{path}.orientation"))?;
        Ok(self)
    }
}

/// The contact point pair of the winning axis `n` (object → link box).
fn feature_contact(
    obj: &PlacedBox,
    link: &PlacedBox,
    gap: f64,
    n: Vector3<f64>,
    kind: Axis,
) -> BoxContact {
    match kind {
        Axis::ObjectFace => {
            let point_box = link.to_world(&link.lowest_along(&n).mid());
            BoxContact {
                distance: gap,
                point_object: point_box - gap * n,
                point_box,
                normal: n,
            }
        }
        Axis::LinkFace => {
            let top = obj.to_world(&obj.lowest_along(&-n).mid());
            BoxContact::from_object_point(gap, top, n)
        }
        Axis::Edge => {
            let (fo, fl) = (obj.lowest_along(&-n), link.lowest_along(&n));
            let (po, _) = closest_points_segments(
                &obj.to_world(&fo.lo),
                &obj.to_world(&fo.hi),
                &link.to_world(&fl.lo),
                &link.to_world(&fl.hi),
            );
            BoxContact::from_object_point(gap, po, n)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::model::LinkBox;
    use crate::sim::objects::Object;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use std::f64::consts::FRAC_PI_4;

    fn block(center: Vec3, size: Vec3, orientation: Quat) -> Object {
        Object::Cuboid(Cuboid {
            name: None,
            friction: None,
            center,
            size,
            orientation,
        })
    }

    const CUBE: LinkBox = LinkBox {
        min: [-0.01, -0.01, -0.01],
        max: [0.01, 0.01, 0.01],
    };

    #[test]
    fn face_contact_on_top_of_a_block() {
        // Block 0.2 × 0.2 × 0.1 centred at the origin: top face z = 0.05.
        let o = block([0.0; 3], [0.2, 0.2, 0.1], Quat::IDENTITY);
        let c = o.contact_with_box(&CUBE, &Isometry3::translation(0.03, -0.02, 0.0615));
        assert!((c.distance - 0.0015).abs() < 1e-15);
        assert!((c.normal - Vector3::z()).norm() < 1e-15);
        // Midpoint of the cube's bottom face.
        assert!((c.point_box - Vector3::new(0.03, -0.02, 0.0515)).norm() < 1e-15);
        assert!((c.point_object - Vector3::new(0.03, -0.02, 0.05)).norm() < 1e-15);
        let c = o.contact_with_box(&CUBE, &Isometry3::translation(0.03, -0.02, 0.058));
        assert!((c.distance + 0.002).abs() < 1e-15);
    }

    #[test]
    fn edge_edge_crossing_depth() {
        // Block 45° about x: top edge along x at z = h√2 (h = 0.02).
        // Link cube 45° about y: bottom edge along y at z_c − 0.01√2.
        let qx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_4);
        let o = block([0.0; 3], [0.3, 0.04, 0.04], Quat::from_unit(&qx));
        let zc = 0.02 * 2f64.sqrt() + 0.01 * 2f64.sqrt() - 0.001;
        let qy = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_4);
        let iso = Isometry3::from_parts(Translation3::new(0.004, 0.003, zc), qy);
        let c = o.contact_with_box(&CUBE, &iso);
        assert!((c.distance + 0.001).abs() < 1e-14, "{}", c.distance);
        assert!((c.normal - Vector3::z()).norm() < 1e-12);
        // Closest points of the crossing edges: x = 0.004 (link edge), y = 0.003.
        assert!((c.point_object - Vector3::new(0.004, 0.0, 0.02 * 2f64.sqrt())).norm() < 1e-12);
        assert!((c.point_box - Vector3::new(0.004, 0.0, zc - 0.01 * 2f64.sqrt())).norm() < 1e-12);
    }

    #[test]
    fn link_face_against_object_corner() {
        // Object block turned so a vertex points up: the link's −z face
        // rests on it; the contact is the object's top vertex.
        let q =
            UnitQuaternion::rotation_between(&Vector3::new(1.0, 1.0, 1.0), &Vector3::z()).unwrap();
        let o = block([0.0; 3], [0.02, 0.02, 0.02], Quat::from_unit(&q));
        // Highest vertex of a unit-half cube stood on a corner: z = 0.01√3.
        let top = o.contact_with_box(&CUBE, &Isometry3::translation(0.0, 0.0, 1.0));
        let zt = 1.0 - 0.01 - top.distance;
        let h = 0.01 * 3f64.sqrt();
        assert!((zt - h).abs() < 1e-9, "{zt} vs {h}");
        assert!((top.point_object - Vector3::new(0.0, 0.0, h)).norm() < 1e-9);
    }

    #[test]
    fn sdf_inside_and_outside() {
        let o = block([1.0, 0.0, 0.0], [0.2, 0.4, 0.6], Quat::IDENTITY);
        assert!((o.signed_distance(&Vector3::new(1.0, 0.0, 0.0)) + 0.1).abs() < 1e-15);
        // Local (0.4, 0.5, 0) is beyond the x and y faces by 0.3 each.
        let d = o.signed_distance(&Vector3::new(1.4, 0.5, 0.0));
        assert!((d - 0.18f64.sqrt()).abs() < 1e-15);
        assert!((o.normal_at(&Vector3::new(1.0, 0.0, 0.29)) - Vector3::z()).norm() < 1e-15);
    }
}
