//! `POST /v1/compute/trace`: contact detection and traced points of a
//! recorded drag, with an optional shape fit (paper §3, see
//! [`crate::estimation::surface`]).

use serde::{Deserialize, Serialize};

use super::{ComputeError, hand_isometry, joint_vectors, pick_finger, pick_model};
use crate::estimation::geometry::{Pose, Vec3, vec3};
use crate::estimation::model::HandModel;
use crate::estimation::surface::{
    self, HandTiming, ShapeFit, TraceOptions, TraceResult, TraceSample, fit_circle, fit_cylinder,
};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraceRequest {
    pub finger: usize,
    pub samples: Vec<TraceSampleIn>,
    /// Running-average length, samples (default 10, the paper's).
    #[serde(default = "default_window")]
    pub window: usize,
    /// Contact thresholds about x, y, z, rad (default 7.5°, 7.2°, 2.6°).
    #[serde(default = "default_thresholds")]
    pub thresholds: [f64; 3],
    /// The joint whose deflection is thresholded (default 0, the base).
    #[serde(default)]
    pub joint: usize,
    #[serde(default)]
    pub fit: FitKind,
    /// The cylinder axis for `"circle"`; the starting axis for `"cylinder"`.
    #[serde(default)]
    pub axis: Option<Vec3>,
    #[serde(default)]
    pub hand_timing: Timing,
    #[serde(default)]
    pub model: Option<HandModel>,
}

fn default_window() -> usize {
    TraceOptions::DEFAULT_WINDOW
}

fn default_thresholds() -> [f64; 3] {
    TraceOptions::default().thresholds
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraceSampleIn {
    pub t: f64,
    #[serde(default)]
    pub hand_pose: Pose,
    pub joints: Vec<Vec3>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitKind {
    #[default]
    None,
    /// A circle about the given `axis` (a cylinder of known direction).
    Circle,
    /// A free cylinder (axis and radius).
    Cylinder,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// Each point is the tip of its own sample: its deflections, its hand
    /// pose. The running average only decides contact.
    #[default]
    Sample,
    /// Points from the averaged deflections, with the hand pose at the
    /// centre of the averaging window.
    WindowCentre,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceAnswer {
    #[serde(flatten)]
    pub trace: TraceResult,
    pub fit: Option<ShapeFit>,
}

pub fn trace(req: &TraceRequest, default_model: &HandModel) -> Result<TraceAnswer, ComputeError> {
    let model = pick_model(&req.model, default_model)?;
    let finger = pick_finger(&model, req.finger)?;
    let samples = req
        .samples
        .iter()
        .enumerate()
        .map(|(i, s)| {
            Ok(TraceSample {
                t: s.t,
                hand: hand_isometry(&s.hand_pose, &format!("samples[{i}].hand_pose"))?,
                joints: joint_vectors(&s.joints, finger, &format!("samples[{i}].joints"))?,
            })
        })
        .collect::<Result<Vec<_>, ComputeError>>()?;
    let opts = TraceOptions {
        window: req.window,
        thresholds: req.thresholds,
        joint: req.joint,
    };
    let timing = match req.hand_timing {
        Timing::Sample => HandTiming::Sample,
        Timing::WindowCentre => HandTiming::WindowCentre,
    };
    let result = surface::trace_timed(finger, &samples, &opts, timing)
        .map_err(|e| ComputeError::invalid(e.to_string()))?;
    let fit = fit_points(req, &result)?;
    Ok(TraceAnswer { trace: result, fit })
}

fn fit_points(req: &TraceRequest, result: &TraceResult) -> Result<Option<ShapeFit>, ComputeError> {
    let points: Vec<_> = result.points.iter().map(vec3).collect();
    let axis = match req.axis {
        Some(a) if a.iter().any(|v| !v.is_finite()) => {
            return Err(ComputeError::invalid("axis: values must be finite"));
        }
        a => a.map(|a| vec3(&a)),
    };
    let fitted = match (req.fit, axis) {
        (FitKind::None, _) => return Ok(None),
        (FitKind::Circle, None) => {
            return Err(ComputeError::invalid(
                "axis: a circle fit needs the cylinder axis",
            ));
        }
        (FitKind::Circle, Some(a)) => fit_circle(&points, &a),
        (FitKind::Cylinder, a) => fit_cylinder(&points, a.as_ref()),
    };
    fitted
        .map(Some)
        .map_err(|e| ComputeError::unsolvable(format!("fit: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight (distal preshape removed) finger 0 whose base joint flexes
    /// by 10° while the hand moves along a circle so that the tip traces a
    /// known circle: the answer finds contact after the running average
    /// passes 7.2° and fits that circle.
    #[test]
    fn traces_a_circle_from_request_json() {
        let mut model = HandModel::default_sdm();
        model.fingers.truncate(1);
        model.fingers[0].links[0].joint.position = [0.0; 3];
        let finger = model.fingers[0].clone();
        let th = 10f64.to_radians();
        let joints = [
            nalgebra::Vector3::new(0.0, th, 0.0),
            nalgebra::Vector3::zeros(),
        ];
        let pose = crate::estimation::kinematics::forward(
            &finger,
            &nalgebra::Isometry3::identity(),
            &joints,
        )
        .unwrap();
        let tip = pose.tip(&finger).unwrap();
        let (r, c) = (0.0635, nalgebra::Vector3::new(0.3, 0.0, 0.1));
        let mut samples = Vec::new();
        for k in 0..60 {
            let a = -0.5 + k as f64 / 60.0;
            let on = c + nalgebra::Vector3::new(r * a.cos(), r * a.sin(), 0.0);
            let hand = on - tip;
            samples.push(serde_json::json!({
                "t": k as f64 * 0.001,
                "hand_pose": {"position": [hand.x, hand.y, hand.z],
                              "orientation": {"x":0,"y":0,"z":0,"w":1}},
                "joints": [[0.0, th, 0.0], [0.0, 0.0, 0.0]],
            }));
        }
        let body = serde_json::json!({
            "finger": 0, "samples": samples, "fit": "circle", "axis": [0, 0, 1],
            "model": model,
        });
        let req: TraceRequest = serde_json::from_value(body).unwrap();
        let a = trace(&req, &HandModel::default_sdm()).unwrap();
        // A constant 10° deflection exceeds 7.2° from the first sample on.
        assert!(a.trace.contact.iter().all(|&c| c));
        let fit = a.fit.unwrap();
        assert!((fit.radius - r).abs() < 1e-9, "{}", fit.radius);
        assert!((nalgebra::Vector3::from(fit.center).xy() - c.xy()).norm() < 1e-9);
    }

    #[test]
    fn circle_without_axis_is_a_bad_request() {
        let req: TraceRequest = serde_json::from_str(
            r#"{"finger":0,"samples":[{"t":0,"joints":[[0,0.3,0],[0,0,0]]}],"fit":"circle"}"#,
        )
        .unwrap();
        let e = trace(&req, &HandModel::default_sdm()).unwrap_err();
        assert_eq!(e.code, "invalid_request");
        assert!(e.message.contains("axis"));
    }

    #[test]
    fn defaults_are_the_papers() {
        let req: TraceRequest = serde_json::from_str(r#"{"finger":0,"samples":[]}"#).unwrap();
        assert_eq!(req.window, 10);
        assert!((req.thresholds[1] - 7.2f64.to_radians()).abs() < 1e-15);
        assert_eq!(req.fit, FitKind::None);
    }
}
