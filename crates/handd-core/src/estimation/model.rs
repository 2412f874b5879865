//! The hand model: fingers, links (box geometry, pad face), flexure joints
//! (rest pose, 3×3 stiffness), hall sensors, tendon and actuator limits.
//!
//! These keys are fixed (docs: conventions): `fingers[].name`,
//! `fingers[].links[].{name, joint{position, orientation, stiffness}, box{min,
//! max}, pad, tip}`. Added beside them: `fingers[].sensors` (which joint each
//! group of hall sensors measures and how many), `fingers[].tendon`
//! (moment arms and lag) and the hand-level `actuator` (limits, and the
//! tension per ampere of motor current).
//!
//! Units: metres, N·m/rad, metres of tendon travel, amperes, N/A, seconds.
//! Frames: `joint` is the rest pose of the joint in the parent frame (the hand
//! frame for the first link, the previous link's frame after that); `box` and
//! `tip` are in the link's own frame, whose origin is the joint pivot and whose
//! x axis points along the link toward the fingertip.
//!
//! Parsing is text in, model out (no file access here): [`HandModel::from_json`]
//! and [`HandModel::from_toml`] both validate, and every error names the field.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

use super::geometry::{Mat3, Pose, Quat, Vec3, mat3, vec3};

/// A whole hand: one or more fingers and the tendon actuator that drives them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandModel {
    pub fingers: Vec<Finger>,
    #[serde(default)]
    pub actuator: ActuatorLimits,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Finger {
    pub name: String,
    pub links: Vec<Link>,
    /// Hall sensor groups; when omitted, two sensors on every joint.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sensors: Vec<SensorGroup>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tendon: Option<Tendon>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Link {
    pub name: String,
    pub joint: Joint,
    #[serde(rename = "box")]
    pub geometry: LinkBox,
    pub pad: Face,
    /// Point assumed in contact while tracing (link frame); meaningful on the
    /// last link.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip: Option<Vec3>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    pub position: Vec3,
    pub orientation: Quat,
    /// K in τ = K θ, N·m/rad, rows.
    pub stiffness: Mat3,
}

impl Joint {
    pub fn rest_pose(&self) -> Pose {
        Pose {
            position: self.position,
            orientation: self.orientation,
        }
    }

    pub fn stiffness_matrix(&self) -> Matrix3<f64> {
        mat3(&self.stiffness)
    }
}

/// An axis-aligned box in the link frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkBox {
    pub min: Vec3,
    pub max: Vec3,
}

/// A face of a link box, named by its outward normal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Face {
    #[serde(rename = "+x")]
    PosX,
    #[serde(rename = "-x")]
    NegX,
    #[serde(rename = "+y")]
    PosY,
    #[serde(rename = "-y")]
    NegY,
    #[serde(rename = "+z")]
    PosZ,
    #[serde(rename = "-z")]
    NegZ,
}

impl Face {
    pub const ALL: [Face; 6] = [
        Face::PosX,
        Face::NegX,
        Face::PosY,
        Face::NegY,
        Face::PosZ,
        Face::NegZ,
    ];

    /// Index of the axis the face is normal to (0 = x, 1 = y, 2 = z).
    pub fn axis(self) -> usize {
        match self {
            Face::PosX | Face::NegX => 0,
            Face::PosY | Face::NegY => 1,
            Face::PosZ | Face::NegZ => 2,
        }
    }

    /// +1 for the `+` faces, −1 for the `−` faces.
    pub fn sign(self) -> f64 {
        match self {
            Face::PosX | Face::PosY | Face::PosZ => 1.0,
            _ => -1.0,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Face::PosX => "+x",
            Face::NegX => "-x",
            Face::PosY => "+y",
            Face::NegY => "-y",
            Face::PosZ => "+z",
            Face::NegZ => "-z",
        }
    }

    pub fn parse(s: &str) -> Option<Face> {
        Face::ALL.into_iter().find(|f| f.as_str() == s)
    }

    /// The outward unit normal in the link frame.
    pub fn normal(self) -> Vector3<f64> {
        let mut n = Vector3::zeros();
        n[self.axis()] = self.sign();
        n
    }
}

/// A face of one link of a finger, addressed on the wire as
/// `"<link name>:<face>"`, e.g. `"distal:-z"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct FaceRef {
    pub link: usize,
    pub face: Face,
}

impl Finger {
    /// Resolves `"<link name>:<face>"`.
    pub fn face_ref(&self, name: &str) -> Option<FaceRef> {
        let (link, face) = name.rsplit_once(':')?;
        let link = self.links.iter().position(|l| l.name == link)?;
        Some(FaceRef {
            link,
            face: Face::parse(face)?,
        })
    }

    pub fn face_name(&self, f: FaceRef) -> String {
        format!("{}:{}", self.links[f.link].name, f.face.as_str())
    }

    /// Every face of every link, link by link.
    pub fn all_faces(&self) -> Vec<FaceRef> {
        (0..self.links.len())
            .flat_map(|link| {
                Face::ALL
                    .into_iter()
                    .map(move |face| FaceRef { link, face })
            })
            .collect()
    }

    /// Number of hall sensors measuring `joint`.
    pub fn sensor_count(&self, joint: usize) -> usize {
        self.sensors
            .iter()
            .filter(|s| s.joint == joint)
            .map(|s| s.count)
            .sum()
    }
}

impl LinkBox {
    /// The outward normal and a point of the plane of `face`, link frame
    /// (the (n̂, x) pair of eq. 6–7).
    pub fn face_plane(&self, face: Face) -> (Vector3<f64>, Vector3<f64>) {
        let mut point = (vec3(&self.min) + vec3(&self.max)) / 2.0;
        let a = face.axis();
        point[a] = if face.sign() > 0.0 {
            self.max[a]
        } else {
            self.min[a]
        };
        (face.normal(), point)
    }

    /// The two in-plane axes of `face` and their [min, max] bounds.
    pub fn face_extent(&self, face: Face) -> [(usize, f64, f64); 2] {
        let a = face.axis();
        let (u, v) = ((a + 1) % 3, (a + 2) % 3);
        [(u, self.min[u], self.max[u]), (v, self.min[v], self.max[v])]
    }

    pub fn contains(&self, p: &Vector3<f64>, tol: f64) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - tol && p[i] <= self.max[i] + tol)
    }
}

/// A group of hall sensors measuring one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorGroup {
    /// Index of the joint (= link) in the finger.
    pub joint: usize,
    /// Number of sensors (voltages) on that joint.
    pub count: usize,
}

/// The tendon of a finger: torque per newton of tension about each joint,
/// expressed in that joint's rest frame (metres, one vector per joint), and
/// how fast the finger follows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tendon {
    pub moment_arms: Vec<Vec3>,
    /// Time constant with which the free finger follows a change of tension
    /// (the flexures' viscoelastic lag), s; 0 for a finger that follows at
    /// once. The expected tendon-driven deflection lags the tension by it.
    #[serde(default = "default_tendon_lag")]
    pub lag_s: f64,
}

/// 20 ms: the SDM flexures' viscoelastic time constant.
pub const DEFAULT_TENDON_LAG_S: f64 = 0.02;

fn default_tendon_lag() -> f64 {
    DEFAULT_TENDON_LAG_S
}

/// 20 N/A: the tension the default actuator's motor puts on the tendon per
/// ampere of current.
pub const DEFAULT_TENSION_PER_AMP: f64 = 20.0;

fn default_tension_per_amp() -> f64 {
    DEFAULT_TENSION_PER_AMP
}

/// Limits of the single tendon actuator, enforced before any command leaves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorLimits {
    /// Tendon travel range, metres (0 = slack).
    pub position_min: f64,
    pub position_max: f64,
    /// Largest current command, amperes.
    pub current_max: f64,
    /// Largest tendon tension the hand may apply, newtons.
    pub tension_max: f64,
    /// Tendon tension per ampere of motor current, N/A: how the host reads
    /// the tension from the actuator's reported current.
    #[serde(default = "default_tension_per_amp")]
    pub tension_per_amp: f64,
}

impl ActuatorLimits {
    /// The tendon tension the actuator's reported current means, N (never
    /// negative, at most `tension_max`; 0 for a non-finite current).
    pub fn tension_from_current(&self, current_a: f64) -> f64 {
        if current_a.is_finite() {
            (current_a * self.tension_per_amp).clamp(0.0, self.tension_max)
        } else {
            0.0
        }
    }
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        ActuatorLimits {
            position_min: 0.0,
            position_max: 0.03,
            current_max: 1.5,
            tension_max: 20.0,
            tension_per_amp: DEFAULT_TENSION_PER_AMP,
        }
    }
}

/// A model that failed to parse or validate; `field` is the path of the
/// offending value, e.g. `fingers[0].links[1].joint.stiffness`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid hand model: {field}: {message}")]
pub struct ModelError {
    pub field: String,
    pub message: String,
}

impl ModelError {
    fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        ModelError {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl HandModel {
    /// Parses and validates a JSON model.
    pub fn from_json(text: &str) -> Result<HandModel, ModelError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let model: HandModel = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            ModelError::new(path, e.into_inner().to_string())
        })?;
        model.validated()
    }

    /// Parses and validates a TOML model (same structure as JSON).
    pub fn from_toml(text: &str) -> Result<HandModel, ModelError> {
        let de = toml::Deserializer::parse(text)
            .map_err(|e| ModelError::new("(document)", e.to_string()))?;
        let model: HandModel = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            ModelError::new(path, e.into_inner().message().to_string())
        })?;
        model.validated()
    }

    /// Validates and normalises (unit quaternions, default sensors). Returns
    /// the first problem found, naming its field.
    pub fn validated(mut self) -> Result<HandModel, ModelError> {
        if self.fingers.is_empty() {
            return Err(ModelError::new(
                "fingers",
                "at least one finger is required",
            ));
        }
        for (fi, finger) in self.fingers.iter_mut().enumerate() {
            validate_finger(finger, &format!("fingers[{fi}]"))?;
        }
        for (fi, f) in self.fingers.iter().enumerate() {
            if self.fingers[..fi].iter().any(|g| g.name == f.name) {
                return Err(ModelError::new(
                    format!("fingers[{fi}].name"),
                    format!("duplicate finger name {:?}", f.name),
                ));
            }
        }
        validate_actuator(&self.actuator)?;
        Ok(self)
    }

    pub fn finger(&self, index: usize) -> Option<&Finger> {
        self.fingers.get(index)
    }

    /// The documented default: the SDM-like hand of four identical two-link
    /// fingers described in [`default_finger`], in two opposing pairs.
    ///
    /// Hand frame: x points from the palm toward the fingertips, z is the pad
    /// normal of fingers 0 and 1. Fingers 0/1 sit at y = ±25 mm with pads
    /// facing −z; fingers 2/3 sit 60 mm below them, turned 180° about x, so
    /// their pads face +z (toward fingers 0/1).
    pub fn default_sdm() -> HandModel {
        let upright = Quat::IDENTITY;
        // 180° about x: (x, y, z, w) = (1, 0, 0, 0).
        let flipped = Quat {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        let place = [
            ("f0", [0.0, 0.025, 0.0], upright),
            ("f1", [0.0, -0.025, 0.0], upright),
            ("f2", [0.0, 0.025, -0.06], flipped),
            ("f3", [0.0, -0.025, -0.06], flipped),
        ];
        let fingers = place
            .into_iter()
            .map(|(name, position, orientation)| {
                let mut f = default_finger(name);
                f.links[0].joint.position = position;
                f.links[0].joint.orientation = orientation;
                f
            })
            .collect();
        HandModel {
            fingers,
            actuator: ActuatorLimits::default(),
        }
    }
}

/// One SDM-like finger, the model example of the conventions (docs:
/// conventions): a 70 mm proximal link on a soft flexure (flexion
/// 0.05 N·m/rad, twist 0.3, abduction 0.4) and a 45 mm distal link
/// preshaped 30° toward the pad on a flexure ten times stiffer in flexion
/// (0.5, twist 1.5, abduction 2.0). Pads are the −z faces; the tip is the
/// distal pad's far edge. Two hall sensors per joint; the tendon runs on
/// the pad side so tension flexes both joints toward the pad (+θy: a positive
/// rotation about y turns x toward −z, the pad side).
pub fn default_finger(name: &str) -> Finger {
    // 30° about y: sin 15°, cos 15°.
    let preshape = Quat {
        x: 0.0,
        y: 15f64.to_radians().sin(),
        z: 0.0,
        w: 15f64.to_radians().cos(),
    };
    Finger {
        name: name.to_string(),
        links: vec![
            Link {
                name: "proximal".into(),
                joint: Joint {
                    position: [0.0, 0.0, 0.0],
                    orientation: Quat::IDENTITY,
                    stiffness: [[0.3, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.4]],
                },
                geometry: LinkBox {
                    min: [0.0, -0.01, -0.008],
                    max: [0.07, 0.01, 0.008],
                },
                pad: Face::NegZ,
                tip: None,
            },
            Link {
                name: "distal".into(),
                joint: Joint {
                    position: [0.07, 0.0, 0.0],
                    orientation: preshape,
                    stiffness: [[1.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 2.0]],
                },
                geometry: LinkBox {
                    min: [0.0, -0.009, -0.007],
                    max: [0.045, 0.009, 0.007],
                },
                pad: Face::NegZ,
                tip: Some([0.045, 0.0, -0.007]),
            },
        ],
        sensors: vec![
            SensorGroup { joint: 0, count: 2 },
            SensorGroup { joint: 1, count: 2 },
        ],
        // A tendon on the pad side (−z) pulling toward the palm (−x) makes a
        // positive rotation about y (x toward −z): flexion toward the pad.
        tendon: Some(Tendon {
            moment_arms: vec![[0.0, 0.008, 0.0], [0.0, 0.006, 0.0]],
            lag_s: DEFAULT_TENDON_LAG_S,
        }),
    }
}

fn validate_finger(finger: &mut Finger, path: &str) -> Result<(), ModelError> {
    if finger.name.trim().is_empty() {
        return Err(ModelError::new(format!("{path}.name"), "must not be empty"));
    }
    if finger.links.is_empty() {
        return Err(ModelError::new(
            format!("{path}.links"),
            "at least one link is required",
        ));
    }
    for (li, link) in finger.links.iter_mut().enumerate() {
        validate_link(link, &format!("{path}.links[{li}]"))?;
    }
    for (li, l) in finger.links.iter().enumerate() {
        if l.name.contains(':') {
            return Err(ModelError::new(
                format!("{path}.links[{li}].name"),
                "must not contain ':' (faces are addressed as \"<link>:<face>\")",
            ));
        }
        if finger.links[..li].iter().any(|m| m.name == l.name) {
            return Err(ModelError::new(
                format!("{path}.links[{li}].name"),
                format!("duplicate link name {:?}", l.name),
            ));
        }
    }
    let n = finger.links.len();
    if finger.sensors.is_empty() {
        finger.sensors = (0..n)
            .map(|joint| SensorGroup { joint, count: 2 })
            .collect();
    }
    for (si, s) in finger.sensors.iter().enumerate() {
        if s.joint >= n {
            return Err(ModelError::new(
                format!("{path}.sensors[{si}].joint"),
                format!(
                    "joint {} does not exist (the finger has {n} joints)",
                    s.joint
                ),
            ));
        }
        if s.count == 0 || s.count > 8 {
            return Err(ModelError::new(
                format!("{path}.sensors[{si}].count"),
                "must be between 1 and 8",
            ));
        }
    }
    if let Some(t) = &finger.tendon {
        if t.moment_arms.len() != n {
            return Err(ModelError::new(
                format!("{path}.tendon.moment_arms"),
                format!(
                    "needs one vector per joint ({n}), got {}",
                    t.moment_arms.len()
                ),
            ));
        }
        for (i, m) in t.moment_arms.iter().enumerate() {
            finite3(m, &format!("{path}.tendon.moment_arms[{i}]"))?;
        }
        if !(t.lag_s.is_finite() && (0.0..=10.0).contains(&t.lag_s)) {
            return Err(ModelError::new(
                format!("{path}.tendon.lag_s"),
                "must be between 0 and 10 s",
            ));
        }
    }
    Ok(())
}

fn validate_link(link: &mut Link, path: &str) -> Result<(), ModelError> {
    if link.name.trim().is_empty() {
        return Err(ModelError::new(format!("{path}.name"), "must not be empty"));
    }
    finite3(&link.joint.position, &format!("{path}.joint.position"))?;
    let q = link.joint.orientation;
    let norm = q.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > 1e-3 {
        return Err(ModelError::new(
            format!("{path}.joint.orientation"),
            format!("must be a unit quaternion (norm {norm})"),
        ));
    }
    if (norm - 1.0).abs() > 1e-12 {
        link.joint.orientation = Quat {
            x: q.x / norm,
            y: q.y / norm,
            z: q.z / norm,
            w: q.w / norm,
        };
    }
    validate_stiffness(&link.joint.stiffness, &format!("{path}.joint.stiffness"))?;
    let b = link.geometry;
    finite3(&b.min, &format!("{path}.box.min"))?;
    finite3(&b.max, &format!("{path}.box.max"))?;
    if (0..3).any(|i| b.max[i] <= b.min[i]) {
        return Err(ModelError::new(
            format!("{path}.box"),
            "max must exceed min on every axis",
        ));
    }
    if let Some(tip) = &link.tip {
        finite3(tip, &format!("{path}.tip"))?;
        if !b.contains(&vec3(tip), 1e-6) {
            return Err(ModelError::new(
                format!("{path}.tip"),
                "must lie on or inside the link box",
            ));
        }
    }
    Ok(())
}

fn validate_stiffness(k: &Mat3, path: &str) -> Result<(), ModelError> {
    if k.iter().flatten().any(|v| !v.is_finite()) {
        return Err(ModelError::new(path, "must be finite"));
    }
    let m = mat3(k);
    let scale = m.abs().max();
    if (m - m.transpose()).abs().max() > 1e-9 * scale.max(1.0) {
        return Err(ModelError::new(path, "must be symmetric"));
    }
    let eig = SymmetricEigen::new(m).eigenvalues;
    if eig.min() <= 0.0 {
        return Err(ModelError::new(
            path,
            format!(
                "must be positive definite (smallest eigenvalue {:.3e})",
                eig.min()
            ),
        ));
    }
    Ok(())
}

fn validate_actuator(a: &ActuatorLimits) -> Result<(), ModelError> {
    let fields = [
        ("actuator.position_min", a.position_min),
        ("actuator.position_max", a.position_max),
        ("actuator.current_max", a.current_max),
        ("actuator.tension_max", a.tension_max),
        ("actuator.tension_per_amp", a.tension_per_amp),
    ];
    for (name, v) in fields {
        if !v.is_finite() {
            return Err(ModelError::new(name, "must be finite"));
        }
    }
    if a.position_max <= a.position_min {
        return Err(ModelError::new(
            "actuator.position_max",
            "must exceed position_min",
        ));
    }
    if a.current_max <= 0.0 {
        return Err(ModelError::new("actuator.current_max", "must be positive"));
    }
    if a.tension_max <= 0.0 {
        return Err(ModelError::new("actuator.tension_max", "must be positive"));
    }
    if a.tension_per_amp <= 0.0 {
        return Err(ModelError::new(
            "actuator.tension_per_amp",
            "must be positive",
        ));
    }
    Ok(())
}

fn finite3(v: &Vec3, path: &str) -> Result<(), ModelError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::new(path, "must be finite"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC_EXAMPLE: &str = r#"{"fingers": [{
   "name": "f0",
   "links": [
     {"name": "proximal",
      "joint": {"position": [0,0,0], "orientation": {"x":0,"y":0,"z":0,"w":1},
                "stiffness": [[0.3,0,0],[0,0.05,0],[0,0,0.4]]},
      "box": {"min": [0,-0.01,-0.008], "max": [0.07,0.01,0.008]},
      "pad": "-z"},
     {"name": "distal",
      "joint": {"position": [0.07,0,0], "orientation": {"x":0,"y":0.2588,"z":0,"w":0.9659},
                "stiffness": [[1.5,0,0],[0,0.5,0],[0,0,2.0]]},
      "box": {"min": [0,-0.009,-0.007], "max": [0.045,0.009,0.007]},
      "pad": "-z",
      "tip": [0.045, 0, -0.007]}
   ]}]}"#;

    #[test]
    fn doc_example_parses_and_gets_default_sensors() {
        let m = HandModel::from_json(DOC_EXAMPLE).unwrap();
        assert_eq!(m.fingers.len(), 1);
        let f = &m.fingers[0];
        assert_eq!(f.links[1].pad, Face::NegZ);
        assert_eq!(f.sensors.len(), 2);
        assert!((f.links[1].joint.orientation.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn default_finger_matches_design_example_geometry() {
        let m = HandModel::from_json(DOC_EXAMPLE).unwrap();
        let d = default_finger("f0");
        for (a, b) in m.fingers[0].links.iter().zip(&d.links) {
            assert_eq!(a.geometry, b.geometry);
            assert_eq!(a.joint.stiffness, b.joint.stiffness);
            let (qa, qb) = (a.joint.orientation, b.joint.orientation);
            assert!((qa.y - qb.y).abs() < 1e-4 && (qa.w - qb.w).abs() < 1e-4);
        }
    }

    #[test]
    fn default_model_is_valid_and_round_trips_json_and_toml() {
        let m = HandModel::default_sdm().validated().unwrap();
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(HandModel::from_json(&json).unwrap(), m);
        let toml = toml::to_string(&m).unwrap();
        assert_eq!(HandModel::from_toml(&toml).unwrap(), m);
    }

    #[test]
    fn default_flexure_is_softest_in_flexion_and_proximal_softer() {
        let f = default_finger("f");
        let (kp, kd) = (&f.links[0].joint.stiffness, &f.links[1].joint.stiffness);
        assert!(kp[1][1] < kp[0][0] && kp[1][1] < kp[2][2]);
        assert!(kd[1][1] < kd[0][0] && kd[1][1] < kd[2][2]);
        for i in 0..3 {
            assert!(kp[i][i] * 3.0 < kd[i][i]);
        }
    }

    #[test]
    fn errors_name_the_field() {
        let bad = DOC_EXAMPLE.replace("[0,0.5,0]", "[0,-0.5,0]");
        let e = HandModel::from_json(&bad).unwrap_err();
        assert_eq!(e.field, "fingers[0].links[1].joint.stiffness");
        assert!(e.message.contains("positive definite"), "{e}");

        let bad = DOC_EXAMPLE.replace(r#""pad": "-z","#, r#""pad": "-q","#);
        let e = HandModel::from_json(&bad).unwrap_err();
        assert_eq!(e.field, "fingers[0].links[1].pad", "{e}");

        let bad = DOC_EXAMPLE.replace(
            r#""max": [0.07,0.01,0.008]"#,
            r#""max": [0.07,-0.02,0.008]"#,
        );
        let e = HandModel::from_json(&bad).unwrap_err();
        assert_eq!(e.field, "fingers[0].links[0].box");

        let bad = DOC_EXAMPLE.replace(r#""w":0.9659"#, r#""w":0.5"#);
        let e = HandModel::from_json(&bad).unwrap_err();
        assert_eq!(e.field, "fingers[0].links[1].joint.orientation");

        let bad = DOC_EXAMPLE.replace("stiffness", "stifness");
        let e = HandModel::from_json(&bad).unwrap_err();
        assert!(e.field.starts_with("fingers[0].links[0].joint"), "{e}");
        assert!(e.message.contains("stifness"), "{e}");

        let bad = DOC_EXAMPLE.replace("[0.045, 0, -0.007]", "[0.06, 0, -0.007]");
        let e = HandModel::from_json(&bad).unwrap_err();
        assert_eq!(e.field, "fingers[0].links[1].tip");
    }

    #[test]
    fn toml_errors_name_the_field() {
        let mut m = HandModel::default_sdm();
        m.fingers[2].links[0].joint.stiffness[0][1] = 0.2;
        let text = toml::to_string(&m).unwrap();
        let e = HandModel::from_toml(&text).unwrap_err();
        assert_eq!(e.field, "fingers[2].links[0].joint.stiffness");
        assert!(e.message.contains("symmetric"));
    }

    #[test]
    fn face_planes_and_extents() {
        let b = LinkBox {
            min: [0.0, -0.01, -0.008],
            max: [0.07, 0.01, 0.008],
        };
        let (n, p) = b.face_plane(Face::NegZ);
        assert_eq!(n, Vector3::new(0.0, 0.0, -1.0));
        assert!((p - Vector3::new(0.035, 0.0, -0.008)).norm() < 1e-15);
        let ext = b.face_extent(Face::NegZ);
        assert_eq!(ext[0], (0, 0.0, 0.07));
        assert_eq!(ext[1], (1, -0.01, 0.01));
        for f in Face::ALL {
            assert_eq!(Face::parse(f.as_str()), Some(f));
        }
    }
}
