//! A session as a rosbag2 directory, for ROS 2 tools (`ros2 bag play`,
//! RViz, Foxglove, `rosbags`): `metadata.yaml` and one MCAP file (profile
//! `ros2`, `cdr` messages, `ros2msg` schemas).
//!
//! The session's estimates are recomputed from its events (as `handd
//! replay` does, so they equal the recorded ones), which gives each its
//! hand pose and the model in force; per estimate of finger `i`:
//!
//! | topic | type | what |
//! |---|---|---|
//! | `/handd/finger{i}/joint_states` | `sensor_msgs/msg/JointState` | names `{finger}_{link}_{x,y,z}` as in the URDF; positions the intrinsic X-Y-Z Euler angles of each joint's `exp(θ)`; efforts the elastic torque `Kθ` as the generalised forces of those three joints, N·m |
//! | `/handd/finger{i}/wrench` | `geometry_msgs/msg/WrenchStamped` | in contact with a force: the force on the finger, N, in frame `{finger}_contact` (at the contact point, world axes), no torque |
//! | `/handd/finger{i}/contact_point` | `geometry_msgs/msg/PointStamped` | in contact: the contact point in `world`, m |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | `world` → `hand`, `hand` → `{finger}_{link}` for each link, and `world` → `{finger}_contact` while in contact |
//!
//! Stamps are the estimate's `t`. The CDR encoding is `cdr-encoding`'s
//! (the serde CDR of RustDDS and ros2-client) behind the 4-byte
//! little-endian encapsulation header.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

use nalgebra::{Isometry3, Rotation3, Vector3};
use serde::Serialize;

use crate::estimation::kinematics::forward;
use crate::estimation::model::HandModel;
use crate::pipeline::{ContactState, Estimate};
use crate::session::replay::{ReplayError, events};
use crate::session::{Core, Event};

use super::urdf::{joint_name, joint_positions, link_name};

/// The bag's frames.
pub const WORLD_FRAME: &str = "world";
pub const HAND_FRAME: &str = "hand";

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum Rosbag2Error {
    #[error(transparent)]
    Session(#[from] ReplayError),
    #[error("{0} exists and is not an empty directory: rosbag2 writes a new one")]
    Exists(String),
    #[error("writing {path}: {message}")]
    Io { path: String, message: String },
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("CDR: {0}")]
    Cdr(String),
}

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Exported {
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    pub messages: u64,
    /// First and last stamp, ns since the epoch.
    pub start_ns: u64,
    pub end_ns: u64,
}

// The messages, field for field as their definitions below.

#[derive(Serialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}

#[derive(Serialize)]
struct Header {
    stamp: Time,
    frame_id: String,
}

#[derive(Serialize)]
struct JointState {
    header: Header,
    name: Vec<String>,
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}

#[derive(Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Wrench {
    force: Vec3,
    torque: Vec3,
}

#[derive(Serialize)]
struct WrenchStamped {
    header: Header,
    wrench: Wrench,
}

#[derive(Serialize)]
struct PointStamped {
    header: Header,
    point: Vec3,
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct Transform {
    translation: Vec3,
    rotation: Quaternion,
}

#[derive(Serialize)]
struct TransformStamped {
    header: Header,
    child_frame_id: String,
    transform: Transform,
}

#[derive(Serialize)]
struct TfMessage {
    transforms: Vec<TransformStamped>,
}

const SEPARATOR: &str =
    "================================================================================\n";
const TIME_MSG: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER_MSG: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const VECTOR3_MSG: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

/// The `ros2msg` definition of each type: its own fields, then each type it
/// uses after a separator line.
fn definition(kind: &str) -> String {
    let parts: Vec<&str> = match kind {
        "sensor_msgs/msg/JointState" => vec![
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
            HEADER_MSG,
            TIME_MSG,
        ],
        "geometry_msgs/msg/WrenchStamped" => vec![
            "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
            HEADER_MSG,
            TIME_MSG,
            "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n",
            VECTOR3_MSG,
        ],
        "geometry_msgs/msg/PointStamped" => vec![
            "std_msgs/Header header\ngeometry_msgs/Point point\n",
            HEADER_MSG,
            TIME_MSG,
            "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n",
        ],
        _ => vec![
            "geometry_msgs/TransformStamped[] transforms\n",
            "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
            HEADER_MSG,
            TIME_MSG,
            "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
            VECTOR3_MSG,
            "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
        ],
    };
    parts.join(SEPARATOR)
}

const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
const WRENCH: &str = "geometry_msgs/msg/WrenchStamped";
const POINT: &str = "geometry_msgs/msg/PointStamped";
const TF: &str = "tf2_msgs/msg/TFMessage";

/// The stamp of `t` (Unix s).
fn stamp(t: f64) -> Time {
    let ns = crate::session::nanos(t);
    Time {
        sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

fn header(t: f64, frame: &str) -> Header {
    Header {
        stamp: stamp(t),
        frame_id: frame.to_string(),
    }
}

fn vec3(v: &Vector3<f64>) -> Vec3 {
    Vec3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn transform(t: f64, parent: &str, child: String, pose: &Isometry3<f64>) -> TransformStamped {
    let q = pose.rotation.quaternion();
    TransformStamped {
        header: header(t, parent),
        child_frame_id: child,
        transform: Transform {
            translation: vec3(&pose.translation.vector),
            rotation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    }
}

/// The generalised forces of the `_x`, `_y`, `_z` joints for the elastic
/// torque `τ = Kθ` (rest frame): with `R = Rx(a)·Ry(b)·Rz(c)`, the angular
/// velocity is `ȧ·x + ḃ·Rx(a)y + ċ·Rx(a)Ry(b)z`, so joint i's effort is τ
/// along its axis.
fn efforts(k: &nalgebra::Matrix3<f64>, theta: &Vector3<f64>) -> [f64; 3] {
    let tau = k * theta;
    let [a, b, _] = joint_positions(theta);
    let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), a);
    let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), b);
    [
        tau.dot(&Vector3::x()),
        tau.dot(&(rx * Vector3::y())),
        tau.dot(&(rx * ry * Vector3::z())),
    ]
}

/// The ROS messages of one estimate: (topic, type, message).
fn messages(model: &HandModel, e: &Estimate, out: &mut Vec<(String, &'static str, Vec<u8>)>) {
    let Some(finger) = model.fingers.get(e.finger) else {
        return;
    };
    let t = e.t;
    let prefix = format!("/handd/finger{}", e.finger);
    let thetas: Vec<Vector3<f64>> = e.joints.iter().map(|j| Vector3::from(*j)).collect();
    let mut js = JointState {
        header: header(t, ""),
        name: Vec::new(),
        position: Vec::new(),
        velocity: Vec::new(),
        effort: Vec::new(),
    };
    for (link, theta) in finger.links.iter().zip(&thetas) {
        let q = joint_positions(theta);
        let f = efforts(&link.joint.stiffness_matrix(), theta);
        for (k, axis) in ['x', 'y', 'z'].into_iter().enumerate() {
            js.name.push(joint_name(&finger.name, &link.name, axis));
            js.position.push(q[k]);
            js.effort.push(f[k]);
        }
    }
    out.push((format!("{prefix}/joint_states"), JOINT_STATE, cdr(&js)));
    let mut tf = vec![transform(t, WORLD_FRAME, HAND_FRAME.into(), &e.hand_pose)];
    if let Ok(pose) = forward(finger, &Isometry3::identity(), &thetas) {
        for (link, frame) in finger.links.iter().zip(&pose.links) {
            tf.push(transform(
                t,
                HAND_FRAME,
                link_name(&finger.name, &link.name),
                &frame.world_t_link,
            ));
        }
    }
    let contact_frame = format!("{}_contact", finger.name);
    if e.contact == ContactState::Contact
        && let Some(cp) = &e.contact_point
    {
        let p = Vector3::from(cp.point_world);
        tf.push(transform(
            t,
            WORLD_FRAME,
            contact_frame.clone(),
            &Isometry3::translation(p.x, p.y, p.z),
        ));
        out.push((
            format!("{prefix}/contact_point"),
            POINT,
            cdr(&PointStamped {
                header: header(t, WORLD_FRAME),
                point: vec3(&p),
            }),
        ));
        if let Some(force) = e.force {
            out.push((
                format!("{prefix}/wrench"),
                WRENCH,
                cdr(&WrenchStamped {
                    header: header(t, &contact_frame),
                    wrench: Wrench {
                        force: vec3(&Vector3::from(force)),
                        torque: vec3(&Vector3::zeros()),
                    },
                }),
            ));
        }
    }
    out.push(("/tf".into(), TF, cdr(&TfMessage { transforms: tf })));
}

/// CDR, little endian, behind its encapsulation header.
fn cdr(m: &impl Serialize) -> Vec<u8> {
    let body = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(m)
        // The messages are plain structs of numbers, strings and sequences:
        // their serialisation cannot fail.
        .unwrap_or_default();
    let mut v = Vec::with_capacity(body.len() + 4);
    v.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    v.extend_from_slice(&body);
    v
}

/// Writes the bag of the session in `file` into the new directory `dir`;
/// `name` names its MCAP file (`{name}_0.mcap`).
pub fn export(file: &[u8], dir: &Path, name: &str) -> Result<Exported, Rosbag2Error> {
    let io = |path: &Path, e: std::io::Error| Rosbag2Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut events = events(file)?;
    if dir.exists() {
        let empty = std::fs::read_dir(dir)
            .map_err(|e| io(dir, e))?
            .next()
            .is_none();
        if !dir.is_dir() || !empty {
            return Err(Rosbag2Error::Exists(dir.display().to_string()));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let bag_name = format!("{name}_0.mcap");
    let bag = dir.join(&bag_name);
    let out = std::io::BufWriter::new(std::fs::File::create(&bag).map_err(|e| io(&bag, e))?);
    let Event::Start { core } = events.remove(0) else {
        return Err(ReplayError::NoStart.into());
    };
    let exported = write_bag(*core, &events, out)?;
    let meta = dir.join("metadata.yaml");
    std::fs::write(&meta, metadata(&bag_name, &exported)).map_err(|e| io(&meta, e))?;
    Ok(exported)
}

fn write_bag<W: Write + Seek>(
    mut core: Core,
    events: &[Event],
    out: W,
) -> Result<Exported, Rosbag2Error> {
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(None)
        .library(concat!("handd ", env!("CARGO_PKG_VERSION")))
        .create(out)?;
    let mut schemas: BTreeMap<&'static str, u16> = BTreeMap::new();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    let mut seq: BTreeMap<u16, u32> = BTreeMap::new();
    let mut exported = Exported::default();
    let mut batch = Vec::new();
    for event in events {
        let Ok(Some(e)) = core.apply(event) else {
            continue;
        };
        messages(core.pipeline().model(), &e, &mut batch);
        let ns = crate::session::nanos(e.t);
        for (topic, kind, data) in batch.drain(..) {
            let schema = match schemas.get(kind) {
                Some(s) => *s,
                None => {
                    let s = w.add_schema(kind, "ros2msg", definition(kind).as_bytes())?;
                    schemas.insert(kind, s);
                    s
                }
            };
            let channel = match channels.get(&topic) {
                Some(c) => *c,
                None => {
                    let meta =
                        BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
                    let c = w.add_channel(schema, &topic, "cdr", &meta)?;
                    channels.insert(topic.clone(), c);
                    c
                }
            };
            let s = seq.entry(channel).or_insert(0);
            *s = s.wrapping_add(1);
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: *s,
                    log_time: ns,
                    publish_time: ns,
                },
                &data,
            )?;
            if exported.messages == 0 {
                exported.start_ns = ns;
            }
            exported.start_ns = exported.start_ns.min(ns);
            exported.end_ns = exported.end_ns.max(ns);
            exported.messages += 1;
            *exported.topics.entry(topic).or_insert(0) += 1;
        }
    }
    w.finish()?;
    Ok(exported)
}

/// `metadata.yaml`, rosbag2 version 8.
fn metadata(bag: &str, e: &Exported) -> String {
    let kinds = |topic: &str| {
        if topic.ends_with("/joint_states") {
            JOINT_STATE
        } else if topic.ends_with("/wrench") {
            WRENCH
        } else if topic.ends_with("/contact_point") {
            POINT
        } else {
            TF
        }
    };
    let duration = e.end_ns.saturating_sub(e.start_ns);
    let mut s = String::from("rosbag2_bagfile_information:\n");
    s += "  version: 8\n  storage_identifier: mcap\n";
    s += &format!("  duration:\n    nanoseconds: {duration}\n");
    s += &format!(
        "  starting_time:\n    nanoseconds_since_epoch: {}\n",
        e.start_ns
    );
    s += &format!("  message_count: {}\n", e.messages);
    s += "  topics_with_message_count:\n";
    for (topic, n) in &e.topics {
        s += &format!(
            "    - topic_metadata:\n        name: {topic}\n        type: {}\n        \
             serialization_format: cdr\n        offered_qos_profiles: \"\"\n        \
             type_description_hash: \"\"\n      message_count: {n}\n",
            kinds(topic)
        );
    }
    s += "  compression_format: \"\"\n  compression_mode: \"\"\n";
    s += &format!("  relative_file_paths:\n    - {bag}\n");
    s += &format!(
        "  files:\n    - path: {bag}\n      starting_time:\n        nanoseconds_since_epoch: {}\n      \
         duration:\n        nanoseconds: {duration}\n      message_count: {}\n",
        e.start_ns, e.messages
    );
    s += "  custom_data: ~\n  ros_distro: \"\"\n";
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_stamped_encodes_as_ros_does() {
        // Hand-worked plain CDR, little endian: the encapsulation header
        // 00 01 00 00, then the body: stamp sec 7 and nanosec 9 (offsets
        // 0 and 4), frame_id "world" as its length 6 (with the NUL, at 8)
        // and its bytes (12..18), padding to the float64 alignment, and the
        // three float64 at 24, 32, 40.
        let m = PointStamped {
            header: Header {
                stamp: Time { sec: 7, nanosec: 9 },
                frame_id: "world".into(),
            },
            point: Vec3 {
                x: 1.0,
                y: -2.0,
                z: 0.5,
            },
        };
        let mut want = vec![0, 1, 0, 0, 7, 0, 0, 0, 9, 0, 0, 0, 6, 0, 0, 0];
        want.extend_from_slice(b"world\0");
        want.extend_from_slice(&[0; 6]);
        for v in [1.0f64, -2.0, 0.5] {
            want.extend_from_slice(&v.to_le_bytes());
        }
        assert_eq!(cdr(&m), want);
    }

    #[test]
    fn efforts_are_the_torque_along_each_euler_axis() {
        // A pure rotation about x: only the x joint moves; its effort is
        // the torque's x component, and the others its components along
        // the rotated y and the (unrotated by b = 0) z axes.
        let k = nalgebra::Matrix3::new(2.0, 0.1, 0.0, 0.1, 3.0, 0.2, 0.0, 0.2, 4.0);
        let theta = Vector3::new(0.3, 0.0, 0.0);
        let tau = k * theta;
        let f = efforts(&k, &theta);
        let (s, c) = 0.3f64.sin_cos();
        assert!((f[0] - tau.x).abs() < 1e-15);
        assert!((f[1] - (tau.y * c + tau.z * s)).abs() < 1e-15);
        assert!((f[2] - (tau.y * -s + tau.z * c)).abs() < 1e-15);
        // Power balance at a general deflection: τ·ω equals Σ effort·rate
        // for the angular velocity of a small step of the Euler angles.
        let theta = Vector3::new(0.2, -0.4, 0.7);
        let q = joint_positions(&theta);
        let f = efforts(&k, &theta);
        let h = 1e-7;
        let rate = [0.3, -1.1, 0.8];
        let r = |q: [f64; 3]| {
            Rotation3::from_axis_angle(&Vector3::x_axis(), q[0])
                * Rotation3::from_axis_angle(&Vector3::y_axis(), q[1])
                * Rotation3::from_axis_angle(&Vector3::z_axis(), q[2])
        };
        let r0 = r(q);
        let r1 = r([q[0] + h * rate[0], q[1] + h * rate[1], q[2] + h * rate[2]]);
        // ω from (R1·R0ᵀ − I)/h, the skew part (an angle read through
        // acos would lose the small step).
        let d = (r1.matrix() * r0.matrix().transpose() - nalgebra::Matrix3::identity()) / h;
        let w = Vector3::new(d[(2, 1)], d[(0, 2)], d[(1, 0)]);
        let tau = k * theta;
        let power: f64 = (0..3).map(|i| f[i] * rate[i]).sum();
        assert!(
            (tau.dot(&w) - power).abs() < 1e-6,
            "{} vs {power}",
            tau.dot(&w)
        );
    }
}
