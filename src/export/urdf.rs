//! The hand model as URDF.
//!
//! The tree, from the root link [`ROOT_LINK`] (`hand`, the hand frame):
//! for every finger `{finger}` and every link `{link}` of it, in link order,
//!
//! ```text
//! parent ─{finger}_{link}_x─▶ {finger}_{link}_x_link ─{finger}_{link}_y─▶
//!        {finger}_{link}_y_link ─{finger}_{link}_z─▶ {finger}_{link}
//! ```
//!
//! where `parent` is `hand` for the first link and the previous link
//! `{finger}_{previous}` after that. The three joints are revolute about
//! their own x, y and z axes, in that order; the `_x` joint's origin is the
//! compliant joint's rest pose in the parent frame (`joint.position`,
//! `joint.orientation`), the `_y` and `_z` joints sit at the identity, and
//! the two links between them are massless and have no geometry. The link
//! `{finger}_{link}` is therefore exactly handd's link frame (origin at the
//! pivot, x toward the fingertip), and carries the link's box as its visual
//! and its collision geometry.
//!
//! A deflection θ (a rotation vector in the joint's rest frame, rotation
//! `exp([θ]×)`) is the joint positions (a, b, c) with
//! `Rx(a)·Ry(b)·Rz(c) = exp([θ]×)`: the intrinsic X-Y-Z Euler angles of the
//! deflection ([`joint_positions`]). Zero positions are the rest pose, and a
//! URDF tool's forward kinematics at those positions equals handd's
//! (`estimation::kinematics::forward` with the hand at the identity).
//!
//! URDF has no place for a 3×3 joint stiffness, so it is recorded beside the
//! joints, one element per compliant joint in the namespace [`NAMESPACE`]
//! (URDF parsers skip elements they do not know):
//!
//! ```xml
//! <handd:compliant_joint name="f0_proximal" finger="f0" link="proximal"
//!     parent="hand" child="f0_proximal"
//!     x="f0_proximal_x" y="f0_proximal_y" z="f0_proximal_z">
//!   <handd:stiffness>0.3 0 0 0 0.05 0 0 0 0.4</handd:stiffness>
//! </handd:compliant_joint>
//! ```
//!
//! The stiffness is K of τ = K θ in the joint's rest frame, N·m/rad, its
//! nine entries row by row. The model has no joint limits, so every
//! revolute joint gets the range [−π, π] (which holds every Euler angle of
//! [`joint_positions`]); effort and velocity are 0: the joints are passive
//! flexures, driven by no actuator of their own.
//!
//! Pure: text out, no I/O. Names are escaped for XML; a model whose names
//! would give two links (or two joints) the same URDF name, or that holds a
//! character XML cannot carry, is refused with the field named.

use std::collections::HashMap;
use std::fmt::Write as _;

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::estimation::geometry::exp_map;
use crate::estimation::model::{HandModel, LinkBox};

/// The root link: the hand frame.
pub const ROOT_LINK: &str = "hand";

/// The robot name the daemon and `handd model urdf` use by default.
pub const DEFAULT_ROBOT_NAME: &str = "handd";

/// The XML namespace of handd's own elements (prefix `handd`).
pub const NAMESPACE: &str = "urn:handd:urdf";

/// The range of every revolute joint, rad (the model has no joint limits).
pub const JOINT_LIMIT: f64 = std::f64::consts::PI;

/// The URDF name of link `link` of finger `finger`.
pub fn link_name(finger: &str, link: &str) -> String {
    format!("{finger}_{link}")
}

/// The URDF name of the revolute joint about `axis` (`'x'`, `'y'`, `'z'`)
/// of the compliant joint of link `link`.
pub fn joint_name(finger: &str, link: &str, axis: char) -> String {
    format!("{finger}_{link}_{axis}")
}

/// The massless link after the `_x` (`axis = 'x'`) or `_y` joint.
pub fn intermediate_link_name(finger: &str, link: &str, axis: char) -> String {
    format!("{finger}_{link}_{axis}_link")
}

/// A model that cannot be written as URDF; `field` is the offending value's
/// path in the model, e.g. `fingers[1].links[0].name`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot write the hand model as URDF: {field}: {message}")]
pub struct UrdfError {
    pub field: String,
    pub message: String,
}

impl UrdfError {
    fn new(field: impl Into<String>, message: impl Into<String>) -> UrdfError {
        UrdfError {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// The joint positions (a, b, c) of the `_x`, `_y`, `_z` joints for a
/// deflection θ: the intrinsic X-Y-Z Euler angles of `exp([θ]×)`, so that
/// `Rx(a)·Ry(b)·Rz(c) = exp([θ]×)`, with b in [−π/2, π/2] and a, c in
/// [−π, π]. Zero for θ = 0.
pub fn joint_positions(theta: &Vector3<f64>) -> [f64; 3] {
    intrinsic_xyz(exp_map(theta).to_rotation_matrix().matrix())
}

/// Intrinsic X-Y-Z Euler angles of a rotation matrix: R = Rx(a)·Ry(b)·Rz(c),
/// whose first row is (cos b cos c, −cos b sin c, sin b). b and c come from
/// that row; a is then read off `R·Rz(c)ᵀ·Ry(b)ᵀ = Rx(a)`, which stays
/// accurate near b = ±π/2 (where a and c alone are not determined).
fn intrinsic_xyz(r: &Matrix3<f64>) -> [f64; 3] {
    let cb = r[(0, 0)].hypot(r[(0, 1)]);
    let b = r[(0, 2)].atan2(cb);
    let c = if cb > 1e-12 {
        (-r[(0, 1)]).atan2(r[(0, 0)])
    } else {
        0.0
    };
    let m = r
        * Rotation3::from_axis_angle(&Vector3::z_axis(), c)
            .matrix()
            .transpose()
        * Rotation3::from_axis_angle(&Vector3::y_axis(), b)
            .matrix()
            .transpose();
    let a = m[(2, 1)].atan2(m[(1, 1)]);
    [a, b, c]
}

/// URDF's `rpy` of a rotation matrix: R = Rz(yaw)·Ry(pitch)·Rx(roll), whose
/// first column is (cos p cos y, cos p sin y, −sin p). Pitch and yaw come
/// from that column; roll is then read off `Ry(p)ᵀ·Rz(y)ᵀ·R = Rx(roll)`.
fn rpy(r: &Matrix3<f64>) -> [f64; 3] {
    let cp = r[(0, 0)].hypot(r[(1, 0)]);
    let pitch = (-r[(2, 0)]).atan2(cp);
    let yaw = if cp > 1e-12 {
        r[(1, 0)].atan2(r[(0, 0)])
    } else {
        0.0
    };
    let m = Rotation3::from_axis_angle(&Vector3::y_axis(), pitch)
        .matrix()
        .transpose()
        * Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
            .matrix()
            .transpose()
        * r;
    let roll = m[(2, 1)].atan2(m[(1, 1)]);
    [roll, pitch, yaw]
}

/// The model as a URDF document with robot name `name`.
pub fn urdf(model: &HandModel, name: &str) -> Result<String, UrdfError> {
    check_text(name, "(robot name)")?;
    check_names(model)?;
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        out,
        "<robot name=\"{}\" xmlns:handd=\"{NAMESPACE}\">",
        escape(name)
    );
    let _ = writeln!(out, "  <link name=\"{ROOT_LINK}\"/>");
    for finger in &model.fingers {
        let f = finger.name.as_str();
        let mut parent = ROOT_LINK.to_string();
        for link in &finger.links {
            let l = link.name.as_str();
            let child = link_name(f, l);
            let rest = link.joint.orientation.to_unit().to_rotation_matrix();
            let stages = [
                ('x', [1.0, 0.0, 0.0], intermediate_link_name(f, l, 'x')),
                ('y', [0.0, 1.0, 0.0], intermediate_link_name(f, l, 'y')),
                ('z', [0.0, 0.0, 1.0], child.clone()),
            ];
            let mut from = parent.clone();
            for (i, (axis, dir, to)) in stages.iter().enumerate() {
                let (xyz, rot) = if i == 0 {
                    (link.joint.position, rpy(rest.matrix()))
                } else {
                    ([0.0; 3], [0.0; 3])
                };
                write_joint(
                    &mut out,
                    &joint_name(f, l, *axis),
                    &from,
                    to,
                    xyz,
                    rot,
                    *dir,
                );
                if i < 2 {
                    let _ = writeln!(out, "  <link name=\"{}\"/>", escape(to));
                }
                from = to.clone();
            }
            write_link(&mut out, &child, &link.geometry);
            let k = link.joint.stiffness;
            let entries: Vec<String> = k.iter().flatten().map(|v| num(*v)).collect();
            let _ = writeln!(
                out,
                "  <handd:compliant_joint name=\"{}\" finger=\"{}\" link=\"{}\" parent=\"{}\" \
                 child=\"{}\" x=\"{}\" y=\"{}\" z=\"{}\">",
                escape(&child),
                escape(f),
                escape(l),
                escape(&parent),
                escape(&child),
                escape(&joint_name(f, l, 'x')),
                escape(&joint_name(f, l, 'y')),
                escape(&joint_name(f, l, 'z')),
            );
            let _ = writeln!(
                out,
                "    <handd:stiffness>{}</handd:stiffness>",
                entries.join(" ")
            );
            out.push_str("  </handd:compliant_joint>\n");
            parent = child;
        }
    }
    out.push_str("</robot>\n");
    Ok(out)
}

fn write_joint(
    out: &mut String,
    name: &str,
    parent: &str,
    child: &str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
) {
    let _ = writeln!(out, "  <joint name=\"{}\" type=\"revolute\">", escape(name));
    let _ = writeln!(out, "    <parent link=\"{}\"/>", escape(parent));
    let _ = writeln!(out, "    <child link=\"{}\"/>", escape(child));
    let _ = writeln!(
        out,
        "    <origin xyz=\"{}\" rpy=\"{}\"/>",
        triple(xyz),
        triple(rpy)
    );
    let _ = writeln!(out, "    <axis xyz=\"{}\"/>", triple(axis));
    let _ = writeln!(
        out,
        "    <limit lower=\"{}\" upper=\"{}\" effort=\"0\" velocity=\"0\"/>",
        num(-JOINT_LIMIT),
        num(JOINT_LIMIT)
    );
    out.push_str("  </joint>\n");
}

fn write_link(out: &mut String, name: &str, b: &LinkBox) {
    let center = [0, 1, 2].map(|i| (b.min[i] + b.max[i]) / 2.0);
    let size = [0, 1, 2].map(|i| b.max[i] - b.min[i]);
    let _ = writeln!(out, "  <link name=\"{}\">", escape(name));
    for element in ["visual", "collision"] {
        let _ = writeln!(out, "    <{element}>");
        let _ = writeln!(
            out,
            "      <origin xyz=\"{}\" rpy=\"0 0 0\"/>",
            triple(center)
        );
        let _ = writeln!(
            out,
            "      <geometry><box size=\"{}\"/></geometry>",
            triple(size)
        );
        let _ = writeln!(out, "    </{element}>");
    }
    out.push_str("  </link>\n");
}

/// Every URDF name once per kind (links, joints), and text XML can carry.
fn check_names(model: &HandModel) -> Result<(), UrdfError> {
    let mut links: HashMap<String, String> = HashMap::new();
    let mut joints: HashMap<String, String> = HashMap::new();
    links.insert(ROOT_LINK.to_string(), "the root link".to_string());
    fn claim(
        names: &mut HashMap<String, String>,
        kind: &str,
        name: String,
        field: &str,
    ) -> Result<(), UrdfError> {
        if let Some(first) = names.get(&name) {
            return Err(UrdfError::new(
                field,
                format!("gives the URDF {kind} name {name:?}, which {first} has already"),
            ));
        }
        names.insert(name, field.to_string());
        Ok(())
    }
    for (fi, finger) in model.fingers.iter().enumerate() {
        check_text(&finger.name, &format!("fingers[{fi}].name"))?;
        for (li, link) in finger.links.iter().enumerate() {
            let field = format!("fingers[{fi}].links[{li}].name");
            check_text(&link.name, &field)?;
            let (f, l) = (finger.name.as_str(), link.name.as_str());
            claim(&mut links, "link", link_name(f, l), &field)?;
            for axis in ['x', 'y'] {
                claim(
                    &mut links,
                    "link",
                    intermediate_link_name(f, l, axis),
                    &field,
                )?;
            }
            for axis in ['x', 'y', 'z'] {
                claim(&mut joints, "joint", joint_name(f, l, axis), &field)?;
            }
        }
    }
    Ok(())
}

/// XML 1.0 carries tab, newline, carriage return and everything from U+0020
/// but U+FFFE and U+FFFF.
fn check_text(s: &str, field: &str) -> Result<(), UrdfError> {
    match s.chars().find(|&c| {
        (c < ' ' && !matches!(c, '\t' | '\n' | '\r')) || c == '\u{FFFE}' || c == '\u{FFFF}'
    }) {
        Some(c) => Err(UrdfError::new(
            field,
            format!("holds U+{:04X}, which XML cannot carry", c as u32),
        )),
        None => Ok(()),
    }
}

/// Text for an attribute value (or element content): the markup characters
/// as entities, and tab, newline and carriage return as character
/// references so that attribute normalisation keeps them.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            c => out.push(c),
        }
    }
    out
}

/// The shortest decimal that parses back to `v` (no exponent; −0 as 0).
fn num(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else {
        format!("{v}")
    }
}

fn triple(v: [f64; 3]) -> String {
    format!("{} {} {}", num(v[0]), num(v[1]), num(v[2]))
}
