//! `POST /v1/compute/force`: the contact force from joint deflections and a
//! contact point (paper §5, see [`crate::estimation::force`]).

use serde::{Deserialize, Serialize};

use super::{ComputeError, hand_isometry, joint_vectors, pick_finger, pick_model};
use crate::estimation::force::estimate_force;
use crate::estimation::geometry::{Pose, Vec3, to_array, vec3};
use crate::estimation::kinematics::forward;
use crate::estimation::model::{Finger, HandModel};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceRequest {
    pub finger: usize,
    /// One rotation vector per link, rad, in each joint's rest frame.
    pub joints: Vec<Vec3>,
    #[serde(default)]
    pub hand_pose: Pose,
    pub contact: ContactSpec,
    #[serde(default)]
    pub model: Option<HandModel>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// The contacted link, by name (`"distal"`) or index.
    pub link: LinkSpec,
    /// The contact point in that link's frame, m.
    pub point: Vec3,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LinkSpec {
    Index(usize),
    Name(String),
}

impl LinkSpec {
    pub fn resolve(&self, finger: &Finger) -> Result<usize, ComputeError> {
        let found = match self {
            LinkSpec::Index(i) => (*i < finger.links.len()).then_some(*i),
            LinkSpec::Name(n) => finger.links.iter().position(|l| &l.name == n),
        };
        found.ok_or_else(|| {
            let names: Vec<_> = finger.links.iter().map(|l| l.name.as_str()).collect();
            ComputeError::invalid(format!(
                "contact.link: {self:?} is not a link of this finger ({})",
                names.join(", ")
            ))
        })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForceAnswer {
    /// Force of the object on the finger, world, N.
    pub force: Vec3,
    pub force_magnitude: f64,
    /// Measured `K θ` per joint, each in its joint's rest frame, N·m.
    pub torques: Vec<Vec3>,
    /// Unit axis (world) along which the force is unobservable, or null.
    pub unobservable: Option<Vec3>,
    /// Torque misfit over all joints, N·m.
    pub residual: f64,
    /// Angle misfit over all joints, rad.
    pub angle_residual: f64,
    /// The contact point in world, m.
    pub contact_world: Vec3,
}

pub fn force(req: &ForceRequest, default_model: &HandModel) -> Result<ForceAnswer, ComputeError> {
    let model = pick_model(&req.model, default_model)?;
    let finger = pick_finger(&model, req.finger)?;
    let joints = joint_vectors(&req.joints, finger, "joints")?;
    let hand = hand_isometry(&req.hand_pose, "hand_pose")?;
    let link = req.contact.link.resolve(finger)?;
    if req.contact.point.iter().any(|v| !v.is_finite()) {
        return Err(ComputeError::invalid(
            "contact.point: values must be finite",
        ));
    }
    let pose = forward(finger, &hand, &joints).map_err(|e| ComputeError::invalid(e.to_string()))?;
    let c = pose.to_world(link, &vec3(&req.contact.point));
    let est = estimate_force(finger, &pose, &joints, link, &c)
        .map_err(|e| ComputeError::unsolvable(e.to_string()))?;
    Ok(ForceAnswer {
        force: to_array(&est.force),
        force_magnitude: est.force.norm(),
        torques: est.torques.iter().map(to_array).collect(),
        unobservable: est.unobservable.as_ref().map(to_array),
        residual: est.residual,
        angle_residual: est.angle_residual,
        contact_world: to_array(&c),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proximal_contact_reports_unobservable_axis() {
        // Straight default finger at rest pose, flexion only on joint 0, a
        // contact on the proximal pad: the lever is along x (plus the pad
        // offset), the unobservable axis is the lever direction.
        let model = HandModel::default_sdm();
        let req: ForceRequest = serde_json::from_str(
            r#"{"finger":0,"joints":[[0,-0.1,0],[0,0,0]],
                "contact":{"link":"proximal","point":[0.05,0,-0.008]}}"#,
        )
        .unwrap();
        let a = force(&req, &model).unwrap();
        let u = a.unobservable.expect("one joint: unobservable axis");
        let lever = nalgebra::Vector3::from(a.contact_world)
            - nalgebra::Vector3::from(model.fingers[0].links[0].joint.position);
        assert!(nalgebra::Vector3::from(u).cross(&lever.normalize()).norm() < 1e-9);
        // τ = K θ = (0, −0.005, 0) in the joint's rest frame.
        assert!((a.torques[0][1] + 0.005).abs() < 1e-15);
    }

    #[test]
    fn bad_requests_are_invalid_not_panics() {
        let model = HandModel::default_sdm();
        for body in [
            r#"{"finger":9,"joints":[[0,0,0],[0,0,0]],"contact":{"link":1,"point":[0,0,0]}}"#,
            r#"{"finger":0,"joints":[[0,0,0]],"contact":{"link":1,"point":[0,0,0]}}"#,
            r#"{"finger":0,"joints":[[0,0,0],[0,0,0]],"contact":{"link":"nail","point":[0,0,0]}}"#,
            r#"{"finger":0,"joints":[[0,0,0],[0,0,0]],"contact":{"link":7,"point":[0,0,0]}}"#,
            r#"{"finger":0,"joints":[[0,0,0],[0,0,0]],"contact":{"link":1,"point":[0,0,0]},
                "hand_pose":{"position":[0,0,0],"orientation":{"x":0,"y":0,"z":0,"w":2}}}"#,
        ] {
            let req: ForceRequest = serde_json::from_str(body).unwrap();
            let e = force(&req, &model).unwrap_err();
            assert_eq!(e.code, "invalid_request", "{body}: {e}");
        }
    }
}
