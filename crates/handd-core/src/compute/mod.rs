//! The stateless compute requests of the HTTP API (`POST /v1/compute/*`) as
//! serde types, and the functions that answer them from [`crate::estimation`].
//!
//! Requests and answers use the wire conventions (docs: conventions): SI
//! units, `[x, y, z]` vectors, `{x, y, z, w}` quaternions, poses as
//! `{"position", "orientation"}`. Each request takes an optional `model`
//! (defaults to the caller's, i.e. the daemon's current model).
//!
//! Pure like the estimation core: JSON-shaped data in, data out, errors as
//! [`ComputeError`] with a machine-readable code, meant for a 4xx answer.

mod calibration;
mod force;
mod localize;
mod trace;

pub use calibration::{CalibrationAnswer, calibration, calibration_request};
pub use force::{ContactSpec, ForceAnswer, ForceRequest, LinkSpec, force};
pub use localize::{LocalizeRequest, ReadingIn, localize};
pub use trace::{FitKind, Timing, TraceAnswer, TraceRequest, TraceSampleIn, trace};

use nalgebra::{Isometry3, Vector3};

use crate::estimation::geometry::{Pose, Vec3, vec3};
use crate::estimation::model::{Finger, HandModel};

/// A request that cannot be answered. `code` is stable and machine-readable;
/// `message` says what to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{code}: {message}")]
pub struct ComputeError {
    pub code: &'static str,
    pub message: String,
}

impl ComputeError {
    pub fn invalid(message: impl Into<String>) -> Self {
        ComputeError {
            code: "invalid_request",
            message: message.into(),
        }
    }

    pub fn unsolvable(message: impl Into<String>) -> Self {
        ComputeError {
            code: "unsolvable",
            message: message.into(),
        }
    }
}

/// The model of the request if it brings one (validated), else `default`.
pub(crate) fn pick_model<'a>(
    given: &'a Option<HandModel>,
    default: &'a HandModel,
) -> Result<std::borrow::Cow<'a, HandModel>, ComputeError> {
    match given {
        Some(m) => m
            .clone()
            .validated()
            .map(std::borrow::Cow::Owned)
            .map_err(|e| ComputeError::invalid(format!("model: {e}"))),
        None => Ok(std::borrow::Cow::Borrowed(default)),
    }
}

pub(crate) fn pick_finger(model: &HandModel, index: usize) -> Result<&Finger, ComputeError> {
    model.finger(index).ok_or_else(|| {
        ComputeError::invalid(format!(
            "finger: {index} does not exist (the model has {} fingers)",
            model.fingers.len()
        ))
    })
}

/// A hand pose from the wire, rejecting non-finite numbers and quaternions
/// that are not unit within 1e-3.
pub fn hand_isometry(pose: &Pose, field: &str) -> Result<Isometry3<f64>, ComputeError> {
    if !pose.is_valid(1e-3) {
        return Err(ComputeError::invalid(format!(
            "{field}: position must be finite and orientation a unit quaternion"
        )));
    }
    Ok(pose.to_isometry())
}

/// One rotation vector per link, finite.
pub(crate) fn joint_vectors(
    joints: &[Vec3],
    finger: &Finger,
    field: &str,
) -> Result<Vec<Vector3<f64>>, ComputeError> {
    if joints.len() != finger.links.len() {
        return Err(ComputeError::invalid(format!(
            "{field}: expected {} rotation vectors (one per link), got {}",
            finger.links.len(),
            joints.len()
        )));
    }
    if joints.iter().flatten().any(|v| !v.is_finite()) {
        return Err(ComputeError::invalid(format!(
            "{field}: values must be finite"
        )));
    }
    Ok(joints.iter().map(vec3).collect())
}
