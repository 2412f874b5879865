//! The URDF export checked from the outside: the document is parsed back
//! with an XML parser (roxmltree), and its joints are composed here, with
//! nalgebra's own Euler-angle conventions, into link frames that must equal
//! `estimation::kinematics::forward` at random deflections.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::urdf::{self, NAMESPACE, ROOT_LINK};
use crate::estimation::geometry::{Quat, exp_map};
use crate::estimation::kinematics::forward;
use crate::estimation::model::{HandModel, LinkBox, default_finger};
use crate::sim::rng::SimRng;

/// Intrinsic X-Y-Z Euler angles (a, b, c) of exp(θ), R = Rx(a)·Ry(b)·Rz(c),
/// derived from nalgebra's `euler_angles`, which returns (roll, pitch, yaw)
/// with R = Rz(yaw)·Ry(pitch)·Rx(roll): applied to R⁻¹ = Rz(−c)·Ry(−b)·Rx(−a)
/// it returns (−a, −b, −c).
fn intrinsic_xyz(theta: &Vector3<f64>) -> [f64; 3] {
    let r = UnitQuaternion::from_scaled_axis(*theta);
    let (roll, pitch, yaw) = r.inverse().euler_angles();
    [-roll, -pitch, -yaw]
}

fn rot(axis: Vector3<f64>, angle: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
}

fn xyz_rotation(a: [f64; 3]) -> UnitQuaternion<f64> {
    rot(Vector3::x(), a[0]) * rot(Vector3::y(), a[1]) * rot(Vector3::z(), a[2])
}

fn random_theta(rng: &mut SimRng, scale: f64) -> Vector3<f64> {
    Vector3::new(
        rng.range(-scale, scale),
        rng.range(-scale, scale),
        rng.range(-scale, scale),
    )
}

#[test]
fn the_test_decomposition_is_intrinsic_xyz() {
    let mut rng = SimRng::new(7);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        let theta = random_theta(&mut rng, 1.2);
        let angles = intrinsic_xyz(&theta);
        let back = xyz_rotation(angles);
        worst = worst.max(back.angle_to(&UnitQuaternion::from_scaled_axis(theta)));
    }
    assert!(
        worst < 1e-12,
        "Rx·Ry·Rz of the angles is off exp(θ) by {worst:e} rad"
    );
    // A pure rotation about one axis is that angle on its joint only.
    let a = intrinsic_xyz(&Vector3::new(0.0, 0.4, 0.0));
    assert!((a[0]).abs() < 1e-15 && (a[1] - 0.4).abs() < 1e-15 && a[2].abs() < 1e-15);
    // Intrinsic, not extrinsic: for x then y the two differ.
    let r = rot(Vector3::x(), 0.5) * rot(Vector3::y(), 0.3);
    let a = intrinsic_xyz(&r.scaled_axis());
    assert!((a[0] - 0.5).abs() < 1e-12 && (a[1] - 0.3).abs() < 1e-12 && a[2].abs() < 1e-12);
}

#[test]
fn joint_positions_are_the_intrinsic_xyz_angles() {
    let mut rng = SimRng::new(11);
    for _ in 0..2000 {
        let theta = random_theta(&mut rng, 1.2);
        let got = urdf::joint_positions(&theta);
        let want = intrinsic_xyz(&theta);
        for i in 0..3 {
            assert!(
                (got[i] - want[i]).abs() < 1e-12,
                "θ {theta:?}: {got:?} vs {want:?}"
            );
        }
    }
    assert_eq!(urdf::joint_positions(&Vector3::zeros()), [0.0; 3]);
    // Near and at gimbal lock (b = ±π/2) the angles still compose to exp(θ).
    let h = std::f64::consts::FRAC_PI_2;
    for theta in [
        Vector3::new(0.0, h, 0.0),
        Vector3::new(0.0, -h, 0.0),
        (rot(Vector3::x(), 0.3) * rot(Vector3::y(), h - 1e-9) * rot(Vector3::z(), 0.2))
            .scaled_axis(),
        (rot(Vector3::x(), -0.7) * rot(Vector3::y(), -h) * rot(Vector3::z(), 0.4)).scaled_axis(),
    ] {
        let a = urdf::joint_positions(&theta);
        let err = xyz_rotation(a).angle_to(&exp_map(&theta));
        assert!(err < 1e-12, "θ {theta:?}: {a:?} off by {err:e}");
    }
}

/// A joint as read back from the document.
#[derive(Debug)]
struct UrdfJoint {
    name: String,
    kind: String,
    parent: String,
    xyz: Vector3<f64>,
    rpy: [f64; 3],
    axis: Vector3<f64>,
    limit: (f64, f64),
}

/// A box as (origin xyz, size).
type UrdfBox = (Vector3<f64>, Vector3<f64>);

#[derive(Debug)]
struct Parsed {
    robot: String,
    /// Link name → its visual and collision boxes.
    links: HashMap<String, Vec<UrdfBox>>,
    /// Child link → the joint that makes it.
    joints: HashMap<String, UrdfJoint>,
    /// Child link → stiffness entries, and (finger, link, parent, x, y, z).
    stiffness: HashMap<String, ([f64; 9], [String; 6])>,
}

fn numbers(s: &str) -> Vec<f64> {
    s.split_whitespace()
        .map(|v| {
            v.parse::<f64>()
                .unwrap_or_else(|_| panic!("not a number: {v:?}"))
        })
        .collect()
}

fn vector(s: &str) -> Vector3<f64> {
    let v = numbers(s);
    assert_eq!(v.len(), 3, "{s:?}");
    Vector3::new(v[0], v[1], v[2])
}

fn child<'a>(node: roxmltree::Node<'a, 'a>, tag: &str) -> roxmltree::Node<'a, 'a> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
        .unwrap_or_else(|| panic!("<{}> has no <{tag}>", node.tag_name().name()))
}

fn attr(node: roxmltree::Node<'_, '_>, name: &str) -> String {
    node.attribute(name)
        .unwrap_or_else(|| panic!("<{}> has no {name}", node.tag_name().name()))
        .to_string()
}

fn parse(text: &str) -> Parsed {
    let doc = roxmltree::Document::parse(text).expect("the URDF is well-formed XML");
    let robot = doc.root_element();
    assert_eq!(robot.tag_name().name(), "robot");
    assert_eq!(robot.tag_name().namespace(), None);
    let mut p = Parsed {
        robot: attr(robot, "name"),
        links: HashMap::new(),
        joints: HashMap::new(),
        stiffness: HashMap::new(),
    };
    let mut joint_names = Vec::new();
    for node in robot.children().filter(|c| c.is_element()) {
        match (node.tag_name().namespace(), node.tag_name().name()) {
            (None, "link") => {
                let name = attr(node, "name");
                let mut boxes = Vec::new();
                for tag in ["visual", "collision"] {
                    if let Some(g) = node
                        .children()
                        .find(|c| c.is_element() && c.tag_name().name() == tag)
                    {
                        let origin = child(g, "origin");
                        assert_eq!(vector(&attr(origin, "rpy")), Vector3::zeros());
                        let size = attr(child(child(g, "geometry"), "box"), "size");
                        boxes.push((vector(&attr(origin, "xyz")), vector(&size)));
                    }
                }
                assert!(
                    p.links.insert(name.clone(), boxes).is_none(),
                    "link {name} twice"
                );
            }
            (None, "joint") => {
                let origin = child(node, "origin");
                let rpy = vector(&attr(origin, "rpy"));
                let limit = child(node, "limit");
                let j = UrdfJoint {
                    name: attr(node, "name"),
                    kind: attr(node, "type"),
                    parent: attr(child(node, "parent"), "link"),
                    xyz: vector(&attr(origin, "xyz")),
                    rpy: [rpy.x, rpy.y, rpy.z],
                    axis: vector(&attr(child(node, "axis"), "xyz")),
                    limit: (
                        attr(limit, "lower").parse().unwrap(),
                        attr(limit, "upper").parse().unwrap(),
                    ),
                };
                joint_names.push(j.name.clone());
                let c = attr(child(node, "child"), "link");
                assert!(
                    p.joints.insert(c.clone(), j).is_none(),
                    "{c} is the child of two joints"
                );
            }
            (Some(NAMESPACE), "compliant_joint") => {
                let k = numbers(child(node, "stiffness").text().unwrap_or(""));
                assert_eq!(k.len(), 9);
                let names = ["finger", "link", "parent", "x", "y", "z"].map(|a| attr(node, a));
                let c = attr(node, "child");
                assert_eq!(attr(node, "name"), c);
                let k: [f64; 9] = k.try_into().unwrap();
                assert!(p.stiffness.insert(c, (k, names)).is_none());
            }
            other => panic!("unexpected element {other:?}"),
        }
    }
    joint_names.sort();
    let n = joint_names.len();
    joint_names.dedup();
    assert_eq!(joint_names.len(), n, "joint names repeat");
    p
}

/// The link frame of `link` in the hand frame, composed from the document's
/// joints at the positions `q` (joint name → rad): each joint is
/// `origin(xyz, rpy) · rotation(axis, q)`, with URDF's rpy as nalgebra's
/// `from_euler_angles(roll, pitch, yaw)` (= Rz(yaw)·Ry(pitch)·Rx(roll)).
fn frame(p: &Parsed, link: &str, q: &HashMap<String, f64>) -> Isometry3<f64> {
    if link == ROOT_LINK {
        return Isometry3::identity();
    }
    let j = &p.joints[link];
    let origin = Isometry3::from_parts(
        Translation3::from(j.xyz),
        UnitQuaternion::from_euler_angles(j.rpy[0], j.rpy[1], j.rpy[2]),
    );
    let motion = Isometry3::from_parts(Translation3::identity(), rot(j.axis, q[&j.name]));
    frame(p, &j.parent, q) * origin * motion
}

/// Checks the document against the model; returns the largest FK error
/// (m, rad) over `samples` random configurations.
fn check(model: &HandModel, samples: usize, seed: u64) -> (f64, f64) {
    let text = urdf::urdf(model, "test hand").expect("the model exports");
    let p = parse(&text);
    assert_eq!(p.robot, "test hand");
    let links: usize = model.fingers.iter().map(|f| f.links.len()).sum();
    assert_eq!(p.links.len(), 1 + 3 * links, "links: {:?}", p.links.keys());
    assert_eq!(p.joints.len(), 3 * links);
    assert_eq!(p.stiffness.len(), links);
    assert!(p.links[ROOT_LINK].is_empty());
    for finger in &model.fingers {
        let mut parent = ROOT_LINK.to_string();
        for link in &finger.links {
            let name = format!("{}_{}", finger.name, link.name);
            // The chain parent → _x → _y → _z → link, axes x, y, z.
            let jz = &p.joints[&name];
            let jy = &p.joints[&jz.parent];
            let jx = &p.joints[&jy.parent];
            assert_eq!(jx.parent, parent, "{name}");
            for (j, axis, suffix) in [
                (jx, Vector3::x(), "x"),
                (jy, Vector3::y(), "y"),
                (jz, Vector3::z(), "z"),
            ] {
                assert_eq!(j.name, format!("{name}_{suffix}"));
                assert_eq!(j.kind, "revolute");
                assert_eq!(j.axis, axis);
                assert!(j.limit.0 <= -std::f64::consts::PI && j.limit.1 >= std::f64::consts::PI);
            }
            for j in [jy, jz] {
                assert_eq!((j.xyz, j.rpy), (Vector3::zeros(), [0.0; 3]));
            }
            assert!(p.links[&jz.parent].is_empty() && p.links[&jy.parent].is_empty());
            // Boxes as visual and collision.
            let b: LinkBox = link.geometry;
            let boxes = &p.links[&name];
            assert_eq!(boxes.len(), 2, "{name}: visual and collision");
            for (origin, size) in boxes {
                for i in 0..3 {
                    assert!((origin[i] - (b.min[i] + b.max[i]) / 2.0).abs() < 1e-15);
                    assert!((size[i] - (b.max[i] - b.min[i])).abs() < 1e-15);
                }
            }
            // The stiffness, entry by entry.
            let (k, names) = &p.stiffness[&name];
            let want: Vec<f64> = link.joint.stiffness.iter().flatten().copied().collect();
            assert_eq!(&k[..], &want[..], "{name} stiffness");
            assert_eq!(names[0], finger.name);
            assert_eq!(names[1], link.name);
            assert_eq!(names[2], parent);
            assert_eq!(
                names[3..],
                [jx.name.clone(), jy.name.clone(), jz.name.clone()]
            );
            parent = name;
        }
    }
    // Forward kinematics at rest and at random deflections.
    let mut rng = SimRng::new(seed);
    let (mut worst_m, mut worst_rad): (f64, f64) = (0.0, 0.0);
    for s in 0..samples {
        let scale = if s == 0 { 0.0 } else { 1.0 };
        let mut q = HashMap::new();
        let mut thetas = Vec::new();
        for finger in &model.fingers {
            let th: Vec<Vector3<f64>> = finger
                .links
                .iter()
                .map(|_| random_theta(&mut rng, scale))
                .collect();
            for (link, theta) in finger.links.iter().zip(&th) {
                let a = intrinsic_xyz(theta);
                for (axis, v) in ['x', 'y', 'z'].iter().zip(a) {
                    q.insert(format!("{}_{}_{axis}", finger.name, link.name), v);
                }
            }
            thetas.push(th);
        }
        for (finger, th) in model.fingers.iter().zip(&thetas) {
            let pose = forward(finger, &Isometry3::identity(), th).unwrap();
            for (k, link) in finger.links.iter().enumerate() {
                let got = frame(&p, &format!("{}_{}", finger.name, link.name), &q);
                let want = pose.links[k].world_t_link;
                worst_m = worst_m.max((got.translation.vector - want.translation.vector).norm());
                worst_rad = worst_rad.max(got.rotation.angle_to(&want.rotation));
            }
        }
    }
    assert!(
        worst_m < 1e-9 && worst_rad < 1e-9,
        "URDF FK is off handd's by {worst_m:e} m, {worst_rad:e} rad"
    );
    (worst_m, worst_rad)
}

/// A model unlike the default: three fingers of 3, 2 and 1 links, other
/// dimensions, rest rotations that are not the identity (one at URDF's
/// gimbal lock, pitch = π/2, one a half turn), coupled stiffness, and names
/// XML must escape.
fn odd_model() -> HandModel {
    let mut rng = SimRng::new(3);
    let mut model = HandModel::default_sdm();
    let mut thumb = default_finger("thumb");
    let mut third = thumb.links[1].clone();
    third.name = "tip <&>".into();
    third.joint.position = [0.05, 0.001, -0.002];
    third.geometry = LinkBox {
        min: [0.0, -0.006, -0.005],
        max: [0.03, 0.006, 0.004],
    };
    third.tip = Some([0.03, 0.0, -0.005]);
    thumb.links[1].tip = None;
    thumb.links.push(third);
    thumb.sensors.clear();
    thumb.tendon = None;
    let mut index = default_finger("index \"a\"&'b'");
    index.links[0].name = "base\tlink".into();
    let mut stub = default_finger("stub");
    stub.links.truncate(1);
    stub.sensors.clear();
    stub.tendon = None;
    stub.links[0].geometry = LinkBox {
        min: [-0.01, -0.02, -0.01],
        max: [0.09, 0.015, 0.012],
    };
    model.fingers = vec![thumb, index, stub];
    for (fi, finger) in model.fingers.iter_mut().enumerate() {
        for (li, link) in finger.links.iter_mut().enumerate() {
            let q = match (fi, li) {
                (0, 0) => rot(Vector3::y(), std::f64::consts::FRAC_PI_2),
                (1, 0) => rot(Vector3::new(1.0, 0.0, 0.0), std::f64::consts::PI),
                _ => UnitQuaternion::from_scaled_axis(random_theta(&mut rng, 2.0)),
            };
            link.joint.orientation = Quat::from_unit(&q);
            if li == 0 {
                link.joint.position = [
                    rng.range(-0.05, 0.05),
                    rng.range(-0.05, 0.05),
                    rng.range(-0.05, 0.05),
                ];
            } else {
                link.joint.position[0] += 0.013 * fi as f64;
            }
            link.joint.stiffness = [[0.4, 0.05, -0.02], [0.05, 0.3, 0.01], [-0.02, 0.01, 0.5]];
        }
    }
    model.validated().expect("the odd model is valid")
}

#[test]
fn default_model_fk_equals_handd() {
    let (m, rad) = check(&HandModel::default_sdm(), 300, 1);
    eprintln!("default model: largest FK error {m:e} m, {rad:e} rad");
}

#[test]
fn odd_model_fk_equals_handd() {
    let (m, rad) = check(&odd_model(), 300, 2);
    eprintln!("odd model: largest FK error {m:e} m, {rad:e} rad");
}

#[test]
fn names_are_escaped_and_round_trip() {
    let model = odd_model();
    let text = urdf::urdf(&model, "a<b>&\"c\"").unwrap();
    let p = parse(&text);
    assert_eq!(p.robot, "a<b>&\"c\"");
    assert!(p.links.contains_key("thumb_tip <&>"));
    assert!(p.links.contains_key("index \"a\"&'b'_base\tlink"));
    assert!(text.contains("&amp;") && text.contains("&#9;"));
}

#[test]
fn names_that_collide_in_urdf_are_refused() {
    // Finger "a" link "b_c" and finger "a_b" link "c" are both "a_b_c".
    let mut model = HandModel::default_sdm();
    model.fingers.truncate(2);
    model.fingers[0].name = "a".into();
    model.fingers[0].links[0].name = "b_c".into();
    model.fingers[1].name = "a_b".into();
    model.fingers[1].links[0].name = "c".into();
    let model = model.validated().unwrap();
    let e = urdf::urdf(&model, "h").unwrap_err();
    assert_eq!(e.field, "fingers[1].links[0].name", "{e}");
    assert!(e.to_string().contains("\"a_b_c\""), "{e}");
    assert!(e.to_string().contains("fingers[0].links[0].name"), "{e}");
    // A link name that is another link's intermediate frame.
    let mut model = HandModel::default_sdm();
    model.fingers[0].links[1].name = "proximal_x_link".into();
    let e = urdf::urdf(&model.validated().unwrap(), "h").unwrap_err();
    assert_eq!(e.field, "fingers[0].links[1].name", "{e}");
}

#[test]
fn text_xml_cannot_carry_is_refused() {
    let mut model = HandModel::default_sdm();
    model.fingers[2].links[1].name = "dis\u{1}tal".into();
    let e = urdf::urdf(&model.validated().unwrap(), "h").unwrap_err();
    assert_eq!(e.field, "fingers[2].links[1].name");
    assert!(e.message.contains("U+0001"), "{e}");
    let e = urdf::urdf(&HandModel::default_sdm(), "h\u{FFFF}").unwrap_err();
    assert_eq!(e.field, "(robot name)");
}

#[test]
fn default_export_is_stable_text() {
    let text = urdf::urdf(&HandModel::default_sdm(), urdf::DEFAULT_ROBOT_NAME).unwrap();
    assert!(text.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<robot name=\"handd\""));
    assert!(!text.contains("<!--"));
    // f2 is turned a half turn about x: rpy (π, 0, 0).
    assert!(
        text.contains("<origin xyz=\"0 0.025 -0.06\" rpy=\"3.141592653589793 0 0\"/>"),
        "{text}"
    );
    assert!(text.contains("<handd:stiffness>0.3 0 0 0 0.05 0 0 0 0.4</handd:stiffness>"));
    assert!(text.contains("<box size=\"0.07 0.02 0.016\"/>"));
}
