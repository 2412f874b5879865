//! Surface tracing (paper §3): drag a compliant finger over an object, detect
//! when it is in contact from its joint deflections, put each contact at the
//! fingertip through the kinematic chain (eq. 3), and fit a shape to the
//! traced points.
//!
//! - [`detect`]: the streaming contact detector (running average of the joint
//!   deflections, per-axis thresholds on one joint; §3.3).
//! - [`trace`]: the batch entry point, detection + eq. 3 for a recording
//!   ([`trace_timed`] chooses what a point is computed from); for
//!   the live pipeline, [`ContactDetector`] + [`contact_point`] per sample.
//! - [`shape`]: circle fit about a known axis and free cylinder fit, on
//!   geometric distance (the paper's target is a 127 mm diameter cylinder).
//!
//! Eq. 3 as printed, `c_w = R_hand(R_1(R_2 c_2 + T_1) + T_hand`, drops the
//! link-2 offset T_2 and a parenthesis; the chain is eq. 5,
//! `c_w = R_h(R_1(R_2 c_2 + P_2) + P_1) + P_h`, which
//! [`kinematics::forward`] evaluates.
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
/// `/v1/compute/trace` answer.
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
    TimeNotIncreasing {
        sample: usize,
        previous: f64,
        t: f64,
    },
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

/// What a traced point is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HandTiming {
    /// The sample's own deflections and its own hand pose: each point is
    /// the tip at that sample ([`trace`]). Exact input gives points exactly
    /// on the surface, however fast the deflection changes.
    #[default]
    Sample,
    /// The running average of the deflections, paired with the hand pose
    /// at the centre of the averaging window (the mean of the poses of the
    /// two middle samples for an even count: translations averaged,
    /// rotations slerped). The trailing average estimates the deflection
    /// (n − 1)/2 samples back, so pairing it with the hand pose of that
    /// instant removes its lag for deflections that change linearly; it
    /// trades that residual error for less sensor noise on the points.
    WindowCentre,
}

/// Traces a recording: runs the contact detector over `samples` and, for
/// every sample in contact, puts the contact at the tip through the chain of
/// eq. 3 using that sample's *own* deflections and hand pose.
///
/// The running average decides contact only (it removes hall-sensor noise
/// from the test against the thresholds). The point is not computed from
/// it: the average lags a changing deflection by (window − 1)/2 samples
/// (4.5 ms at the paper's 1 kHz and 10 samples), which would put points off
/// the surface by (tip lever) × (deflection rate) × lag while the contact
/// force rises or falls. [`trace_timed`] with [`HandTiming::WindowCentre`]
/// computes points from the average instead (less noise, a residual lag).
///
/// An empty recording gives an empty result.
pub fn trace(
    finger: &Finger,
    samples: &[TraceSample],
    opts: &TraceOptions,
) -> Result<TraceResult, SurfaceError> {
    trace_timed(finger, samples, opts, HandTiming::Sample)
}

/// [`trace`], choosing which hand pose each point is paired with.
pub fn trace_timed(
    finger: &Finger,
    samples: &[TraceSample],
    opts: &TraceOptions,
    timing: HandTiming,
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
    for (i, s) in samples.iter().enumerate() {
        check_sample(i, s, i.checked_sub(1).map(|p| samples[p].t))?;
        let out = detector.push(&s.joints)?;
        result.contact.push(out.contact);
        if out.contact {
            let tip = match timing {
                HandTiming::Sample => contact_point(finger, &s.hand, &s.joints)?,
                HandTiming::WindowCentre => {
                    let hand = window_centre_pose(&samples[..=i], opts.window);
                    contact_point(finger, &hand, out.averaged)?
                }
            };
            result.points.push(to_array(&tip));
            result.point_samples.push(i);
        }
    }
    Ok(result)
}

/// The hand pose at the centre of the trailing window that ends with the
/// last of `samples` (which holds at least one sample).
fn window_centre_pose(samples: &[TraceSample], window: usize) -> Isometry3<f64> {
    let n = window.min(samples.len());
    let last = samples.len() - 1;
    let first = last + 1 - n;
    let (a, b) = (first + (n - 1) / 2, first + n / 2);
    let (pa, pb) = (&samples[a].hand, &samples[b].hand);
    if a == b {
        return *pa;
    }
    // Two consecutive hand poses half a turn apart have no defined middle;
    // keep the earlier one then.
    let rotation = pa
        .rotation
        .try_slerp(&pb.rotation, 0.5, 1e-9)
        .unwrap_or(pa.rotation);
    let translation = (pa.translation.vector + pb.translation.vector) / 2.0;
    Isometry3::from_parts(translation.into(), rotation)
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
    let finite = s
        .hand
        .translation
        .vector
        .iter()
        .chain(q.iter())
        .all(|v| v.is_finite());
    if !finite {
        return Err(SurfaceError::NonFiniteHandPose { sample: i });
    }
    Ok(())
}

/// A tiny seeded generator for tests (SplitMix64 + Box–Muller).
#[cfg(test)]
pub(crate) mod test_rng {
    #[derive(Debug)]
    pub struct Rng(u64);

    impl Rng {
        pub fn new(seed: u64) -> Rng {
            Rng(seed)
        }

        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        /// Uniform in (0, 1].
        pub fn uniform(&mut self) -> f64 {
            ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
        }

        /// Standard normal.
        pub fn normal(&mut self) -> f64 {
            let (u1, u2) = (self.uniform(), self.uniform());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }

    #[test]
    fn moments_are_those_of_a_standard_normal() {
        let mut r = Rng::new(7);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard errors: 0.007 for the mean, 0.01 for the variance.
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.04, "{var}");
    }
}

#[cfg(test)]
mod tests;
