//! The frames of one finger for one estimate, as Foxglove's
//! `foxglove.FrameTransforms` (JSON), named and chained as the hand's URDF
//! (`GET /v1/model/urdf`) and as `robot_state_publisher` would publish it:
//! `world → hand` (the hand pose used), then for each link of the finger
//! `parent → {finger}_{link}_x_link` (the joint's rest pose, then the `_x`
//! joint's rotation), `→ {finger}_{link}_y_link` (the `_y` joint's),
//! `→ {finger}_{link}` (the `_z` joint's): the intrinsic X-Y-Z Euler angles
//! of the estimated deflection `exp(θ)`, so that each link frame is the
//! frame chain's (docs: conventions) and a 3D panel given the URDF draws
//! the links where they are. Metres; quaternions `{x,y,z,w}`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::{Value, json};

use crate::estimation::model::HandModel;
use crate::export::urdf::{intermediate_link_name, joint_positions, link_name};
use crate::pipeline::Estimate;

/// The `foxglove.FrameTransforms` message of `e` (no link frames if the
/// model has no such finger or the joints do not fit it).
pub fn frame_transforms(model: &HandModel, e: &Estimate) -> Value {
    let stamp = timestamp(e.t);
    let mut transforms = vec![transform(&stamp, "world", "hand", &e.hand_pose)];
    if let Some(finger) = model.fingers.get(e.finger)
        && finger.links.len() == e.joints.len()
        && e.joints.iter().flatten().all(|v| v.is_finite())
    {
        let mut parent = "hand".to_string();
        for (link, theta) in finger.links.iter().zip(&e.joints) {
            let [a, b, c] = joint_positions(&Vector3::from(*theta));
            let x = intermediate_link_name(&finger.name, &link.name, 'x');
            let y = intermediate_link_name(&finger.name, &link.name, 'y');
            let z = link_name(&finger.name, &link.name);
            let rest = link.joint.rest_pose().to_isometry();
            transforms.push(transform(
                &stamp,
                &parent,
                &x,
                &(rest * about(Vector3::x_axis(), a)),
            ));
            transforms.push(transform(&stamp, &x, &y, &about(Vector3::y_axis(), b)));
            transforms.push(transform(&stamp, &y, &z, &about(Vector3::z_axis(), c)));
            parent = z;
        }
    }
    json!({ "transforms": transforms })
}

fn about(axis: nalgebra::Unit<Vector3<f64>>, angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&axis, angle),
    )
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
