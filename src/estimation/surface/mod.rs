//! Surface tracing (paper §3): drag a compliant finger over an object, detect
//! when it is in contact from its joint deflections, put each contact at the
//! fingertip through the kinematic chain (eq. 3), and fit a shape to the
//! traced points.
//!
//! - [`detect`]: the streaming contact detector (running average of the joint
//!   deflections, per-axis thresholds on one joint; §3.3).
//! - [`trace`]: the batch entry point, detection + eq. 3 for a recording.
//! - [`shape`]: circle fit about a known axis and free cylinder fit, on
//!   geometric distance (the paper's target is a 127 mm diameter cylinder).
//!
//! The assumption of §3.2 is kept: while in contact, the single contact is
//! at the finger's `tip` (the model's tip point on the distal link). Nothing
//! here checks it; §4 (`localize`) can.
//!
//! Frames: hand poses are `world_T_hand`; joint deflections are rotation
//! vectors in each joint's rest frame; traced points and fits are in world.
//! Units: metres, radians, seconds (timestamps are data). Pure: no I/O, no
//! clock, no logging.

pub mod detect;
pub mod shape;

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use super::geometry::to_array;
use super::kinematics::{self, KinematicsError};
use super::model::Finger;

pub use detect::{ContactDetector, DetectorOutput, OptionsError, TraceOptions};
pub use shape::{FitError, ShapeFit, fit_circle, fit_cylinder};

/// One sample of a trace: its time, the hand pose the arm reported, and the
/// finger's joint deflections (one rotation vector per link, rad).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceSample {
    /// Seconds; must be finite and non-decreasing along a trace.
    pub t: f64,
    /// `world_T_hand`.
    pub hand: Isometry3<f64>,
    pub joints: Vec<Vector3<f64>>,
}

/// What a trace found. `contact` and `points` are the keys of the
/// `/v1/compute/trace` answer (DESIGN.md §5).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceResult {
    /// One flag per input sample.
    pub contact: Vec<bool>,
    /// The tip in world (m) for every sample in contact, in sample order.
    pub points: Vec<[f64; 3]>,
    /// Index of the input sample of each point.
    pub point_samples: Vec<usize>,
}

/// Why a trace could not be computed; `sample` is the index of the offending
/// sample.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SurfaceError {
    #[error(transparent)]
    Options(#[from] OptionsError),
    #[error("sample {sample}: expected {expected} joint deflections (one per link), got {got}")]
    JointCount {
        sample: usize,
        expected: usize,
        got: usize,
    },
    #[error("sample {sample}: deflection of joint {joint} is not finite")]
    NonFiniteJoint { sample: usize, joint: usize },
    #[error("sample {sample}: the hand pose is not finite")]
    NonFiniteHandPose { sample: usize },
    #[error("sample {sample}: time {t} is not finite")]
    NonFiniteTime { sample: usize, t: f64 },
    #[error("sample {sample}: time {t} s is before the previous sample's {previous} s")]
    TimeNotIncreasing { sample: usize, previous: f64, t: f64 },
    #[error("finger {finger:?} has no tip point: tracing needs one on its distal link")]
    NoTip { finger: String },
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

/// The contact point of eq. 3: the finger's tip in world, for the hand at
/// `world_t_hand` and the (averaged) deflections `joints`.
pub fn contact_point(
    finger: &Finger,
    world_t_hand: &Isometry3<f64>,
    joints: &[Vector3<f64>],
) -> Result<Vector3<f64>, SurfaceError> {
    let pose = kinematics::forward(finger, world_t_hand, joints)?;
    pose.tip(finger).ok_or_else(|| SurfaceError::NoTip {
        finger: finger.name.clone(),
    })
}

/// Traces a recording: runs the contact detector over `samples` and, for
/// every sample in contact, puts the contact at the tip through the chain of
/// eq. 3 using the *averaged* deflections and the sample's *own* hand pose.
///
/// The hand pose is not averaged: the running average is there to remove
/// hall-sensor noise from the deflections, while the hand pose is measured by
/// the arm, whose motion is real. Averaging it would drag every point back
/// along the hand's path by half a window. (The averaged deflections do lag a
/// changing deflection by (window − 1)/2 samples; at the paper's 1 kHz and 10
/// samples that is 4.5 ms.)
///
/// An empty recording gives an empty result.
pub fn trace(
    finger: &Finger,
    samples: &[TraceSample],
    opts: &TraceOptions,
) -> Result<TraceResult, SurfaceError> {
    if finger.links.iter().all(|l| l.tip.is_none()) {
        return Err(SurfaceError::NoTip {
            finger: finger.name.clone(),
        });
    }
    let mut detector = ContactDetector::new(finger.links.len(), opts)?;
    let mut result = TraceResult {
        contact: Vec::with_capacity(samples.len()),
        points: Vec::new(),
        point_samples: Vec::new(),
    };
    let mut previous: Option<f64> = None;
    for (i, s) in samples.iter().enumerate() {
        check_sample(i, s, previous)?;
        previous = Some(s.t);
        let out = detector.push(&s.joints)?;
        result.contact.push(out.contact);
        if out.contact {
            let tip = contact_point(finger, &s.hand, out.averaged)?;
            result.points.push(to_array(&tip));
            result.point_samples.push(i);
        }
    }
    Ok(result)
}

fn check_sample(i: usize, s: &TraceSample, previous: Option<f64>) -> Result<(), SurfaceError> {
    if !s.t.is_finite() {
        return Err(SurfaceError::NonFiniteTime { sample: i, t: s.t });
    }
    if let Some(p) = previous.filter(|&p| s.t < p) {
        return Err(SurfaceError::TimeNotIncreasing {
            sample: i,
            previous: p,
            t: s.t,
        });
    }
    let q = s.hand.rotation.coords;
    let finite = s.hand.translation.vector.iter().chain(q.iter()).all(|v| v.is_finite());
    if !finite {
        return Err(SurfaceError::NonFiniteHandPose { sample: i });
    }
    Ok(())
}
