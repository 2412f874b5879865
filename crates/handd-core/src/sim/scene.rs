//! The simulator's scene file: where the hand is mounted at
//! the start, which rigid objects stand around it, the friction coefficient
//! and the seed of the simulator's noise.
//!
//! ```toml
//! seed = 1                 # optional
//! friction = 0.5           # optional, Coulomb μ for objects without their own
//! [mount]                  # world_T_hand at start (optional, default identity)
//! position = [0.1, 0.0, 0.1]
//! orientation = {x = 0, y = 0, z = 0, w = 1}
//! [[objects]]
//! kind = "cylinder"        # also: plane, box, sphere
//! center = [0.30, 0.00, 0.10]
//! axis = [0.0, 0.0, 1.0]
//! radius = 0.0635
//! length = 0.30
//! ```
//!
//! Object keys: plane `{point, normal}`; box `{center, size (full edge
//! lengths), orientation (optional)}`; cylinder `{center, axis, radius,
//! length}`; sphere `{center, radius}`; any object may add `name` and
//! `friction`. Units: metres; the world frame is the simulator's.
//!
//! Parsing is text in, scene out (no file access here). [`Scene::from_toml`]
//! validates and normalises (unit axes, normals and quaternions); every
//! error names its field, e.g. `objects[1].radius`.

use serde::{Deserialize, Serialize};

use super::objects::{Cylinder, Object};
use crate::estimation::geometry::{Pose, Quat};

/// A validated scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// `world_T_hand` at the start.
    #[serde(default)]
    pub mount: Pose,
    #[serde(default)]
    pub objects: Vec<Object>,
    /// Coulomb friction coefficient of objects without their own.
    #[serde(default = "default_friction")]
    pub friction: f64,
}

/// The friction coefficient when the scene does not give one.
pub const DEFAULT_FRICTION: f64 = 0.5;

fn default_friction() -> f64 {
    DEFAULT_FRICTION
}

pub use super::scene_error::SceneError;

impl Scene {
    /// Parses and validates a TOML scene.
    pub fn from_toml(text: &str) -> Result<Scene, SceneError> {
        let de = toml::Deserializer::parse(text)
            .map_err(|e| SceneError::new("(document)", e.to_string()))?;
        let scene: Scene = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            SceneError::new(path, e.into_inner().message().to_string())
        })?;
        scene.validated()
    }

    /// Validates and normalises; returns the first problem found.
    pub fn validated(mut self) -> Result<Scene, SceneError> {
        if !self.mount.position.iter().all(|v| v.is_finite()) {
            return Err(SceneError::new("mount.position", "must be finite"));
        }
        self.mount.orientation = unit_orientation(&self.mount.orientation)?;
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(SceneError::new(
                "friction",
                "must be finite and non-negative",
            ));
        }
        self.objects = std::mem::take(&mut self.objects)
            .into_iter()
            .enumerate()
            .map(|(i, o)| o.validated(&format!("objects[{i}]")))
            .collect::<Result<_, _>>()?;
        for (i, o) in self.objects.iter().enumerate() {
            let dup = o
                .name()
                .is_some_and(|n| self.objects[..i].iter().any(|p| p.name() == Some(n)));
            if dup {
                return Err(SceneError::new(
                    format!("objects[{i}].name"),
                    format!("duplicate object name {:?}", o.name().unwrap_or_default()),
                ));
            }
        }
        Ok(self)
    }

    /// The friction coefficient of object `index` (its own, else the
    /// scene's); `None` when there is no such object.
    pub fn friction_of(&self, index: usize) -> Option<f64> {
        let o = self.objects.get(index)?;
        Some(o.friction().unwrap_or(self.friction))
    }

    /// The paper's experiment (§3, Fig. 5): a 127 mm diameter cylinder,
    /// 0.30 m long, standing on its axis (world +z) with its centre at
    /// (0.30, 0, 0.10), and the hand mounted at (0.10, 0, 0.10) pointing
    /// along +x toward it. The default finger reaches x ≈ 0.218 m at rest,
    /// clear of the cylinder's side at x = 0.2365 m.
    pub fn default_scene() -> Scene {
        Scene {
            seed: Some(1),
            mount: Pose {
                position: [0.10, 0.0, 0.10],
                orientation: Quat::IDENTITY,
            },
            objects: vec![Object::Cylinder(Cylinder {
                name: None,
                friction: None,
                center: [0.30, 0.00, 0.10],
                axis: [0.0, 0.0, 1.0],
                radius: 0.0635,
                length: 0.30,
            })],
            friction: DEFAULT_FRICTION,
        }
    }
}

fn unit_orientation(q: &Quat) -> Result<Quat, SceneError> {
    let n = q.norm();
    if !n.is_finite() || (n - 1.0).abs() > 1e-3 {
        return Err(SceneError::new(
            "mount.orientation",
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::kinematics::forward;
    use crate::estimation::model::HandModel;
    use nalgebra::Vector3;

    const DEFAULT_TOML: &str = include_str!("../../../../scenes/default.toml");

    #[test]
    fn default_file_parses_to_default_scene() {
        assert_eq!(
            Scene::from_toml(DEFAULT_TOML).unwrap(),
            Scene::default_scene()
        );
    }

    /// Found by `fuzz/` (target `scene`): orientations and directions given
    /// a little off unit were normalised on every parse, and normalising an
    /// already normalised value moves its last bits, so a saved scene did
    /// not parse back to itself.
    #[test]
    fn normalised_scenes_parse_back_to_themselves() {
        let text = "[mount]\nposition = [0.1, 0.0, 0.1]\n\
                    orientation = {x = 0, y = 0, z = 0.2588, w = 0.9659}\n\
                    [[objects]]\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0.2, 1]\n\
                    [[objects]]\nkind = \"box\"\ncenter = [0.25, 0, 0.05]\n\
                    size = [0.05, 0.08, 0.1]\norientation = {x = 0, y = 0.6, z = 0, w = 0.8001}\n\
                    [[objects]]\nkind = \"cylinder\"\ncenter = [0.3, 0, 0.1]\n\
                    axis = [0.0, 0.3, 1.0]\nradius = 0.06\nlength = 0.3\n";
        let s = Scene::from_toml(text).unwrap();
        // The first parse normalises: |q| = 1 and |axis| = 1 to rounding.
        assert!((s.mount.orientation.norm() - 1.0).abs() < 1e-15);
        assert!((s.mount.orientation.z - 0.2588 / 0.2588f64.hypot(0.9659)).abs() < 1e-15);
        let again = Scene::from_toml(&toml::to_string(&s).unwrap()).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn scenes_round_trip_through_toml() {
        let mut s = Scene::default_scene();
        s.objects.push(Object::Cuboid(crate::sim::objects::Cuboid {
            name: Some("block".into()),
            friction: Some(0.3),
            center: [0.1, 0.2, 0.3],
            size: [0.1, 0.2, 0.05],
            orientation: Quat {
                x: 0.0,
                y: 0.6,
                z: 0.0,
                w: 0.8,
            },
        }));
        let text = toml::to_string(&s).unwrap();
        assert!(text.contains("kind = \"box\""), "{text}");
        assert_eq!(Scene::from_toml(&text).unwrap(), s);
    }

    #[test]
    fn design_example_parses_with_defaults() {
        let s = Scene::from_toml(
            "[[objects]]\nkind = \"cylinder\"\ncenter = [0.30, 0.00, 0.10]\n\
             axis = [0.0, 0.0, 2.0]\nradius = 0.0635\nlength = 0.30\n",
        )
        .unwrap();
        assert_eq!(s.seed, None);
        assert_eq!(s.mount, Pose::IDENTITY);
        assert_eq!(s.friction, 0.5);
        match &s.objects[0] {
            Object::Cylinder(c) => assert_eq!(c.axis, [0.0, 0.0, 1.0]),
            o => panic!("parsed as {}", o.kind()),
        }
    }

    #[test]
    fn all_kinds_names_and_friction_overrides() {
        let s = Scene::from_toml(
            r#"
            friction = 0.8
            [[objects]]
            kind = "plane"
            name = "table"
            point = [0, 0, 0]
            normal = [0, 0, 3]
            [[objects]]
            kind = "box"
            center = [0.3, 0.1, 0.05]
            size = [0.1, 0.1, 0.1]
            friction = 0.2
            [[objects]]
            kind = "sphere"
            center = [0.3, -0.1, 0.05]
            radius = 0.05
            "#,
        )
        .unwrap();
        let kinds: Vec<_> = s.objects.iter().map(|o| o.kind()).collect();
        assert_eq!(kinds, ["plane", "box", "sphere"]);
        assert_eq!(s.objects[0].name(), Some("table"));
        assert_eq!(s.friction_of(0), Some(0.8));
        assert_eq!(s.friction_of(1), Some(0.2));
        assert_eq!(s.friction_of(3), None);
        let p = Vector3::new(0.0, 0.0, 0.25);
        assert!((s.objects[0].signed_distance(&p) - 0.25).abs() < 1e-15);
        match &s.objects[1] {
            Object::Cuboid(b) => assert_eq!(b.orientation, Quat::IDENTITY),
            o => panic!("parsed as {}", o.kind()),
        }
    }

    fn field_of(text: &str) -> String {
        Scene::from_toml(text).unwrap_err().field
    }

    #[test]
    fn errors_name_the_field() {
        let two = |second: &str| {
            format!(
                "[[objects]]\nkind = \"sphere\"\ncenter = [0, 0, 0]\nradius = 0.1\n\
                 [[objects]]\n{second}\n"
            )
        };
        let cyl = "kind = \"cylinder\"\ncenter = [0, 0, 0]\naxis = [0, 0, 1]\n";
        assert_eq!(
            field_of(&two(&format!("{cyl}radius = -0.1\nlength = 1"))),
            "objects[1].radius"
        );
        assert_eq!(
            field_of(&two(&format!("{cyl}radius = 0.1\nlength = 0"))),
            "objects[1].length"
        );
        let zero_axis =
            "kind = \"cylinder\"\ncenter = [0, 0, 0]\naxis = [0, 0, 0]\nradius = 1\nlength = 1";
        assert_eq!(field_of(&two(zero_axis)), "objects[1].axis");
        let plane = "kind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 0]";
        assert_eq!(field_of(&two(plane)), "objects[1].normal");
        let bad_size = "kind = \"box\"\ncenter = [0, 0, 0]\nsize = [1, -1, 1]";
        assert_eq!(field_of(&two(bad_size)), "objects[1].size[1]");
        let bad_q = "kind = \"box\"\ncenter = [0, 0, 0]\nsize = [1, 1, 1]\norientation = {x = 0, y = 0, z = 0, w = 2}";
        assert_eq!(field_of(&two(bad_q)), "objects[1].orientation");
        let nan = "kind = \"sphere\"\ncenter = [0, nan, 0]\nradius = 1";
        assert_eq!(field_of(&two(nan)), "objects[1].center");
        let mu = "kind = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nfriction = -1";
        assert_eq!(field_of(&two(mu)), "objects[1].friction");
        let dup = "kind = \"sphere\"\nname = \"a\"\ncenter = [0, 0, 0]\nradius = 1";
        assert_eq!(
            field_of(&format!("{}\n[[objects]]\n{dup}", two(dup))),
            "objects[2].name"
        );
        assert!(field_of(&two("kind = \"cone\"\nradius = 1")).starts_with("objects[1]"));
        assert!(
            field_of(&two(
                "kind = \"sphere\"\ncenter = [0,0,0]\nradius = 1\ncolour = 3"
            ))
            .starts_with("objects[1]")
        );
        assert_eq!(field_of("friction = -0.1"), "friction");
        assert_eq!(
            field_of("[mount]\nposition = [0, 0, 0]\norientation = {x = 1, y = 1, z = 0, w = 0}"),
            "mount.orientation"
        );
        assert_eq!(field_of("sed = 3"), "sed");
    }

    #[test]
    fn default_hand_starts_clear_of_the_cylinder() {
        let scene = Scene::default_scene();
        let hand = HandModel::default_sdm();
        let mount = scene.mount.to_isometry();
        for finger in &hand.fingers {
            let pose = forward(finger, &mount, &[Vector3::zeros(); 2]).unwrap();
            for (link, frame) in finger.links.iter().zip(&pose.links) {
                let c = scene.objects[0].contact_with_box(&link.geometry, &frame.world_t_link);
                // Independent bound: every box corner is at least 15 mm from the side.
                let b = &link.geometry;
                for k in 0..8 {
                    let corner =
                        Vector3::from_fn(|i, _| if k >> i & 1 == 1 { b.max[i] } else { b.min[i] });
                    let w = frame.world_t_link * nalgebra::Point3::from(corner);
                    assert!(scene.objects[0].signed_distance(&w.coords) > 0.015);
                }
                assert!(
                    c.distance > 0.015,
                    "{} {}: {}",
                    finger.name,
                    link.name,
                    c.distance
                );
            }
        }
    }
}
