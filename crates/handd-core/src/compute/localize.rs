//! `POST /v1/compute/localize`: contact localisation from two or more
//! readings (paper §4, algorithm 4.1.1; see
//! [`crate::estimation::localize`]).
//!
//! Up to 16 readings are searched exhaustively (every tuple of faces, one
//! per reading: the paper's method for a handful of perturbations); 17 to
//! 5000 readings are taken as a continuous recording of one held contact
//! and go through the recursive localiser, in time order, with cost linear
//! in their number. `"method"` forces either.

use serde::{Deserialize, Serialize};

use super::{ComputeError, hand_isometry, joint_vectors, pick_finger, pick_model};
use crate::estimation::geometry::{Pose, Vec3};
use crate::estimation::localize::{
    self, Localization, LocalizeError, LocalizeOptions, Method, Reading,
};
use crate::estimation::model::HandModel;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalizeRequest {
    pub finger: usize,
    pub readings: Vec<ReadingIn>,
    /// Faces to consider, as `"<link>:<face>"`; every face by default.
    #[serde(default)]
    pub faces: Option<Vec<String>>,
    /// Conditioning test: least angle between planes, rad.
    #[serde(default)]
    pub min_angle: Option<f64>,
    /// Extent test tolerance, m.
    #[serde(default)]
    pub extent_tolerance: Option<f64>,
    /// Minimum-energy test: largest angle-space force residual, rad.
    #[serde(default)]
    pub angle_tolerance: Option<f64>,
    /// How many candidates to list (the rest are counted).
    #[serde(default)]
    pub max_candidates: Option<usize>,
    /// `"exhaustive"` or `"recursive"`; by default exhaustive up to 16
    /// readings, recursive beyond.
    #[serde(default)]
    pub method: Option<Method>,
    /// White noise of every deflection component, rad (default 0.3°).
    #[serde(default)]
    pub angle_noise: Option<f64>,
    #[serde(default)]
    pub model: Option<HandModel>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReadingIn {
    #[serde(default)]
    pub hand_pose: Pose,
    pub joints: Vec<Vec3>,
}

pub fn localize(
    req: &LocalizeRequest,
    default_model: &HandModel,
) -> Result<Localization, ComputeError> {
    let model = pick_model(&req.model, default_model)?;
    let finger = pick_finger(&model, req.finger)?;
    let readings = req
        .readings
        .iter()
        .enumerate()
        .map(|(i, r)| {
            Ok(Reading {
                hand: hand_isometry(&r.hand_pose, &format!("readings[{i}].hand_pose"))?,
                joints: joint_vectors(&r.joints, finger, &format!("readings[{i}].joints"))?,
                tendon: Vec::new(),
            })
        })
        .collect::<Result<Vec<_>, ComputeError>>()?;
    let faces = match &req.faces {
        None => None,
        Some(names) => Some(
            names
                .iter()
                .map(|n| {
                    finger.face_ref(n).ok_or_else(|| {
                        ComputeError::invalid(format!(
                            "faces: {n:?} is not \"<link>:<face>\" of this finger"
                        ))
                    })
                })
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let d = LocalizeOptions::default();
    let opts = LocalizeOptions {
        min_angle: req.min_angle.unwrap_or(d.min_angle),
        extent_tolerance: req.extent_tolerance.unwrap_or(d.extent_tolerance),
        angle_tolerance: req.angle_tolerance.unwrap_or(d.angle_tolerance),
        max_candidates_reported: req.max_candidates.unwrap_or(d.max_candidates_reported),
        angle_noise: req.angle_noise.unwrap_or(d.angle_noise),
        method: req.method,
    };
    localize::localize(finger, &readings, faces.as_deref(), &opts).map_err(|e| match e {
        LocalizeError::SingularStiffness { .. } => ComputeError::unsolvable(e.to_string()),
        _ => ComputeError::invalid(e.to_string()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_reading_is_a_bad_request() {
        let req: LocalizeRequest =
            serde_json::from_str(r#"{"finger":0,"readings":[{"joints":[[0,-0.1,0],[0,0,0]]}]}"#)
                .unwrap();
        let e = localize(&req, &HandModel::default_sdm()).unwrap_err();
        assert_eq!(e.code, "invalid_request");
    }

    #[test]
    fn unknown_face_is_named() {
        let req: LocalizeRequest = serde_json::from_str(
            r#"{"finger":0,"faces":["distal:-w"],"readings":[
                {"joints":[[0,-0.1,0],[0,0,0]]},{"joints":[[0,-0.12,0],[0,0,0]]}]}"#,
        )
        .unwrap();
        let e = localize(&req, &HandModel::default_sdm()).unwrap_err();
        assert!(e.message.contains("distal:-w"), "{e}");
    }

    #[test]
    fn answer_has_the_design_keys() {
        let req: LocalizeRequest = serde_json::from_str(
            r#"{"finger":0,"readings":[
                {"joints":[[0,-0.1,0],[0,0,0]]},
                {"hand_pose":{"position":[0,0,0],"orientation":{"x":0,"y":0.05,"z":0,"w":0.99875}},
                 "joints":[[0,-0.14,0],[0,0,0]]}]}"#,
        )
        .unwrap();
        let a = localize(&req, &HandModel::default_sdm()).unwrap();
        let v = serde_json::to_value(&a).unwrap();
        assert!(v.get("candidates").is_some() && v.get("best").is_some());
        if let Some(c) = v["candidates"].as_array().and_then(|c| c.first()) {
            for key in [
                "faces",
                "kind",
                "point",
                "segment",
                "geometric_residual",
                "force",
                "force_residual",
                "consistent",
                "rejected_because",
            ] {
                assert!(c.get(key).is_some(), "missing {key}");
            }
        }
    }

    /// 200 readings of a ±5° rocking with 0.3° Gaussian noise on every
    /// deflection component, posted as a recording: the point to within
    /// 1.5 mm (median) on either pad. (The 1000-case study beside the paper's
    /// 2- and 3-reading method is `examples/localize_live.rs`.)
    #[test]
    fn a_rocking_recording_gives_the_point_to_a_millimetre() {
        use crate::estimation::geometry::to_array;
        use crate::estimation::localize::synth::PadPress;
        use crate::sim::rng::SimRng;
        use nalgebra::{UnitQuaternion, Vector3};
        let model = HandModel::default_sdm();
        let finger = &model.fingers[0];
        let mut rng = SimRng::new(2026);
        let noise = 0.3f64.to_radians();
        for link in [0, 1] {
            let mut errors = Vec::new();
            for _ in 0..60 {
                let press = PadPress::new(finger, link, [(); 5].map(|_| rng.uniform()));
                let base =
                    UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| rng.range(-1.0, 1.0)));
                let c = Vector3::from_fn(|_, _| rng.range(-0.3, 0.3));
                let readings = press
                    .readings(finger, &c, &base, 5f64.to_radians(), 200)
                    .unwrap();
                let req = LocalizeRequest {
                    finger: 0,
                    readings: readings
                        .iter()
                        .map(|r| ReadingIn {
                            hand_pose: Pose::from_isometry(&r.hand),
                            joints: r
                                .joints
                                .iter()
                                .map(|j| to_array(&j.map(|x| x + rng.normal(noise))))
                                .collect(),
                        })
                        .collect(),
                    faces: None,
                    min_angle: None,
                    extent_tolerance: None,
                    angle_tolerance: None,
                    max_candidates: Some(2),
                    method: None,
                    angle_noise: None,
                    model: None,
                };
                let a = localize(&req, &model).unwrap();
                assert_eq!(a.method, Method::Recursive);
                let err = a.best.map_or(f64::INFINITY, |b| {
                    (Vector3::from(a.candidates[b].point) - c).norm()
                });
                errors.push(err);
            }
            errors.sort_by(f64::total_cmp);
            let median = errors[errors.len() / 2];
            assert!(
                median <= 1.5e-3,
                "link {link}: median {median} m, {errors:?}"
            );
        }
    }
}
