//! Rigid objects of a simulated scene (plane, box, cylinder, sphere) and the
//! single contact between one of them and a link box.
//!
//! The quasi-static contact solver of the simulator (rigid objects, a
//! single-point contact, no penetration) asks,
//! for a link box at a world pose and an object, for one [`BoxContact`]: the
//! signed distance, a point pair and the object's outward normal. It uses the
//! distance as a constraint in Newton iterations, so the distance is
//! continuous in the pose, exactly zero at touching, and exact near zero on
//! both sides.
//!
//! Units: metres. Frames: everything is in world; a link box is a
//! [`LinkBox`] in its link frame placed by `world_t_link` (see
//! [`crate::estimation::kinematics`]). Pure: no I/O, no clock, no randomness.
//!
//! The distance is the *signed distance between convex sets*: the Euclidean
//! gap when separated, minus the minimal translation depth when penetrating.
//! Both are `max over unit d of g(d)` with the support gap
//! `g(d) = min_{x∈box} d·x − max_{y∈object} d·y`; every query below evaluates
//! `g` on a set of candidate directions.
//!
//! What is exact and what is not:
//!
//! | object | separated | penetrating |
//! |---|---|---|
//! | plane | exact | exact |
//! | sphere | exact | exact |
//! | cylinder (finite) | exact (rim pairs by a 1-D search, to rounding) | exact through the side, a cap, a box face on the rim or a box edge under the rim at a locally closest point; otherwise the depth is an over-estimate (see [`Cylinder`]) |
//! | box | the separating-axis gap: a lower bound of the Euclidean gap, exact for face–vertex, face–face and edge–edge pairs | exact (SAT) |
//!
//! Contact points are midpoints of tied features (a pad lying flat on a table
//! gets the pad's centre); details in each shape's module.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::estimation::geometry::{Quat, Vec3};
use crate::estimation::model::LinkBox;

use super::scene_error::SceneError;
use placed::PlacedBox;

mod cuboid;
mod cylinder;
mod placed;
mod plane;
mod sphere;
#[cfg(test)]
mod tests;

pub use cuboid::Cuboid;
pub use cylinder::Cylinder;
pub use plane::Plane;
pub use sphere::Sphere;

/// A rigid object of the scene, tagged on the wire by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Object {
    Plane(Plane),
    #[serde(rename = "box")]
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Sphere(Sphere),
}

/// The contact between a link box and an object, all in world.
///
/// `point_box = point_object + distance · normal` holds exactly (to
/// rounding).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxContact {
    /// Signed distance, m: > 0 separated by that much, < 0 penetrating by
    /// that depth.
    pub distance: f64,
    /// Contact point on the object's surface.
    pub point_object: Vector3<f64>,
    /// Contact point on (or, when penetrating, in) the box.
    pub point_box: Vector3<f64>,
    /// The object's outward unit normal at the contact: the direction in
    /// which the box must move to separate.
    pub normal: Vector3<f64>,
}

impl BoxContact {
    fn from_object_point(
        distance: f64,
        point_object: Vector3<f64>,
        normal: Vector3<f64>,
    ) -> BoxContact {
        BoxContact {
            distance,
            point_object,
            point_box: point_object + distance * normal,
            normal,
        }
    }
}

impl Object {
    /// The wire name of the kind.
    pub fn kind(&self) -> &'static str {
        match self {
            Object::Plane(_) => "plane",
            Object::Cuboid(_) => "box",
            Object::Cylinder(_) => "cylinder",
            Object::Sphere(_) => "sphere",
        }
    }

    pub fn name(&self) -> Option<&str> {
        match self {
            Object::Plane(o) => o.name.as_deref(),
            Object::Cuboid(o) => o.name.as_deref(),
            Object::Cylinder(o) => o.name.as_deref(),
            Object::Sphere(o) => o.name.as_deref(),
        }
    }

    /// The object's own friction coefficient, when it overrides the scene's.
    pub fn friction(&self) -> Option<f64> {
        match self {
            Object::Plane(o) => o.friction,
            Object::Cuboid(o) => o.friction,
            Object::Cylinder(o) => o.friction,
            Object::Sphere(o) => o.friction,
        }
    }

    /// The exact signed distance of a world point, m (negative inside).
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        match self {
            Object::Plane(o) => o.signed_distance(p),
            Object::Cuboid(o) => o.signed_distance(p),
            Object::Cylinder(o) => o.signed_distance(p),
            Object::Sphere(o) => o.signed_distance(p),
        }
    }

    /// The outward unit normal of the surface point closest to `p` (the
    /// gradient of [`Object::signed_distance`] where it exists; a
    /// deterministic choice among the candidates where it does not).
    pub fn normal_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Object::Plane(o) => o.normal_at(p),
            Object::Cuboid(o) => o.normal_at(p),
            Object::Cylinder(o) => o.normal_at(p),
            Object::Sphere(o) => o.normal_at(p),
        }
    }

    /// The contact between the link box `b` placed at `world_t_link` and
    /// this object.
    pub fn contact_with_box(&self, b: &LinkBox, world_t_link: &Isometry3<f64>) -> BoxContact {
        let placed = PlacedBox::link(b, world_t_link);
        match self {
            Object::Plane(o) => o.contact(&placed),
            Object::Cuboid(o) => o.contact(&placed),
            Object::Cylinder(o) => o.contact(&placed),
            Object::Sphere(o) => o.contact(&placed),
        }
    }

    /// Validates and normalises (unit axes, normals and quaternions); errors
    /// name the field under `path`, e.g. `objects[1].radius`.
    pub fn validated(self, path: &str) -> Result<Object, SceneError> {
        Ok(match self {
            Object::Plane(o) => Object::Plane(o.validated(path)?),
            Object::Cuboid(o) => Object::Cuboid(o.validated(path)?),
            Object::Cylinder(o) => Object::Cylinder(o.validated(path)?),
            Object::Sphere(o) => Object::Sphere(o.validated(path)?),
        })
    }
}

/// The unit vector along `v`, or +z for a zero vector (validation rejects
/// those; this keeps unvalidated input from producing NaN).
fn unit(v: &Vec3) -> Vector3<f64> {
    Vector3::from(*v)
        .try_normalize(0.0)
        .unwrap_or_else(Vector3::z)
}

fn rotation(q: &Quat) -> UnitQuaternion<f64> {
    if q.norm() > 0.0 && q.norm().is_finite() {
        q.to_unit()
    } else {
        UnitQuaternion::identity()
    }
}

fn check_common(
    name: &Option<String>,
    friction: Option<f64>,
    path: &str,
) -> Result<(), SceneError> {
    if name.as_ref().is_some_and(|n| n.trim().is_empty()) {
        return Err(SceneError::new(format!("{path}.name"), "must not be empty"));
    }
    if friction.is_some_and(|mu| !(mu.is_finite() && mu >= 0.0)) {
        return Err(SceneError::new(
            format!("{path}.friction"),
            "must be finite and non-negative",
        ));
    }
    Ok(())
}

fn check_finite(v: &Vec3, field: String) -> Result<(), SceneError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SceneError::new(field, "must be finite"))
    }
}

fn check_positive(x: f64, field: String) -> Result<(), SceneError> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(SceneError::new(
            field,
            format!("must be positive and finite (got {x})"),
        ))
    }
}

/// A finite non-zero direction, normalised (unchanged when unit to 1e-12).
fn normalised(v: &Vec3, field: String) -> Result<Vec3, SceneError> {
    check_finite(v, field.clone())?;
    let n = Vector3::from(*v).norm();
    if !(n > 1e-12 && n.is_finite()) {
        return Err(SceneError::new(field, "must be a non-zero direction"));
    }
    // As for quaternions: a unit vector is kept as given (idempotent).
    if (n - 1.0).abs() <= 1e-12 {
        return Ok(*v);
    }
    Ok([v[0] / n, v[1] / n, v[2] / n])
}

/// A unit quaternion within 1e-3 of unit norm, normalised (unchanged when
/// unit to 1e-12).
fn unit_quat(q: &Quat, field: String) -> Result<Quat, SceneError> {
    let n = q.norm();
    if !n.is_finite() || (n - 1.0).abs() > 1e-3 {
        return Err(SceneError::new(
            field,
            format!("must be a unit quaternion (norm {n})"),
        ));
    }
    // Already unit to rounding: kept as given, so that normalising is
    // idempotent and a saved scene parses back to the same numbers.
    if (n - 1.0).abs() <= 1e-12 {
        return Ok(*q);
    }
    Ok(Quat {
        x: q.x / n,
        y: q.y / n,
        z: q.z / n,
        w: q.w / n,
    })
}
