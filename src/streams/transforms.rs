//! The frames of one finger for one estimate, as Foxglove's
//! `foxglove.FrameTransforms` (JSON): `world → hand` (the hand pose used)
//! and `hand → finger{i}_link0 → finger{i}_link1 → …`, each link frame at
//! its joint's pivot, rotated by the estimated deflection (the frame chain;
//! docs: conventions).
//! A 3D panel shows the fingers from these. Metres; quaternions `{x,y,z,w}`.

use nalgebra::{Isometry3, Vector3};
use serde_json::{Value, json};

use crate::estimation::kinematics::forward;
use crate::estimation::model::HandModel;
use crate::pipeline::Estimate;

/// The `foxglove.FrameTransforms` message of `e` (no link frames if the
/// model has no such finger or the joints do not fit it).
pub fn frame_transforms(model: &HandModel, e: &Estimate) -> Value {
    let stamp = timestamp(e.t);
    let mut transforms = vec![transform(&stamp, "world", "hand", &e.hand_pose)];
    if let Some(finger) = model.fingers.get(e.finger) {
        let joints: Vec<Vector3<f64>> = e.joints.iter().map(|j| Vector3::from(*j)).collect();
        if let Ok(pose) = forward(finger, &e.hand_pose, &joints) {
            let mut parent_name = "hand".to_string();
            let mut world_t_parent = e.hand_pose;
            for (j, link) in pose.links.iter().enumerate() {
                let name = format!("finger{}_link{j}", e.finger);
                let parent_t_link = world_t_parent.inverse() * link.world_t_link;
                transforms.push(transform(&stamp, &parent_name, &name, &parent_t_link));
                parent_name = name;
                world_t_parent = link.world_t_link;
            }
        }
    }
    json!({ "transforms": transforms })
}

/// Foxglove's `{sec, nsec}` of Unix time `t`, s.
pub fn timestamp(t: f64) -> Value {
    let t = if t.is_finite() && t > 0.0 { t } else { 0.0 };
    let sec = t.floor();
    let nsec = ((t - sec) * 1e9).round().min(999_999_999.0);
    json!({ "sec": sec as u64, "nsec": nsec as u32 })
}

fn transform(stamp: &Value, parent: &str, child: &str, iso: &Isometry3<f64>) -> Value {
    let p = iso.translation.vector;
    let q = iso.rotation.coords;
    json!({
        "timestamp": stamp,
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": { "x": p.x, "y": p.y, "z": p.z },
        "rotation": { "x": q.x, "y": q.y, "z": q.z, "w": q.w },
    })
}
