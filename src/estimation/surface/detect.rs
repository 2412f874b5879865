//! Contact detection while tracing (paper §3.2–3.3).
//!
//! The paper removes sensor noise with a 10-sample running average of the
//! joint deflections and thresholds the averaged deflection of the base
//! joint at 7.5°, 7.2° and 2.6° about x (twist), y (flexion) and z
//! (abduction): the finger is in contact when ANY axis exceeds its threshold
//! (strictly, `|θ̄_a| > threshold_a`).
//!
//! The average is *trailing* (the newest `window` samples, equal weights) and
//! counts samples, not seconds: it assumes the sensor's uniform rate. Before
//! `window` samples have arrived it is the mean of the samples seen so far.
//! A ring buffer and running sums make each sample O(1) with no allocation;
//! the sums are recomputed exactly from the buffer each time it wraps, so
//! rounding does not accumulate over hours of samples.
//!
//! Units: radians (rotation vectors in each joint's rest frame). Pure: no
//! I/O, no clock — the detector sees samples, never time.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::SurfaceError;

/// Tunables of contact detection, with the paper's values as defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TraceOptions {
    /// Length of the trailing running average, samples (≥ 1; 1 = none).
    pub window: usize,
    /// Contact thresholds on |averaged deflection| about x, y, z, rad (> 0).
    pub thresholds: [f64; 3],
    /// Index of the joint whose deflection is thresholded (0 = base joint).
    pub joint: usize,
}

impl TraceOptions {
    /// The paper's "10-sample running average".
    pub const DEFAULT_WINDOW: usize = 10;
    /// The paper's thresholds, 7.5°, 7.2°, 2.6°, in degrees.
    pub const DEFAULT_THRESHOLDS_DEG: [f64; 3] = [7.5, 7.2, 2.6];

    /// Checks the options against a finger with `n_joints` joints.
    pub fn validate(&self, n_joints: usize) -> Result<(), OptionsError> {
        if self.window == 0 {
            return Err(OptionsError::ZeroWindow);
        }
        for (axis, &value) in self.thresholds.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(OptionsError::Threshold { axis, value });
            }
        }
        if self.joint >= n_joints {
            return Err(OptionsError::NoSuchJoint {
                joint: self.joint,
                joints: n_joints,
            });
        }
        Ok(())
    }
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions {
            window: Self::DEFAULT_WINDOW,
            thresholds: Self::DEFAULT_THRESHOLDS_DEG.map(f64::to_radians),
            joint: 0,
        }
    }
}

/// Options that cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum OptionsError {
    #[error("window must be at least 1 sample")]
    ZeroWindow,
    #[error("threshold {axis} (0 = x, 1 = y, 2 = z) must be positive and finite, got {value}")]
    Threshold { axis: usize, value: f64 },
    #[error("joint {joint} does not exist (the finger has {joints} joints)")]
    NoSuchJoint { joint: usize, joints: usize },
}

/// What the detector says about the newest sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorOutput<'a> {
    /// Running average of every joint's deflection, rad, one per joint;
    /// borrowed from the detector (no allocation per sample).
    pub averaged: &'a [Vector3<f64>],
    /// Whether the thresholded joint's averaged deflection exceeds any
    /// axis's threshold.
    pub contact: bool,
}

/// Streaming contact detector: feed it one sample of joint deflections at a
/// time, at the sensor rate.
#[derive(Debug, Clone)]
pub struct ContactDetector {
    n_joints: usize,
    opts: TraceOptions,
    /// `window` slots of `n_joints` deflections, slot-major.
    ring: Vec<Vector3<f64>>,
    sums: Vec<Vector3<f64>>,
    averaged: Vec<Vector3<f64>>,
    /// Next slot to write.
    head: usize,
    /// Slots holding data (≤ window).
    filled: usize,
    /// Samples accepted since creation or the last reset.
    pushed: usize,
}

impl ContactDetector {
    /// A detector for a finger with `n_joints` joints.
    pub fn new(n_joints: usize, opts: &TraceOptions) -> Result<ContactDetector, OptionsError> {
        opts.validate(n_joints)?;
        Ok(ContactDetector {
            n_joints,
            opts: *opts,
            ring: vec![Vector3::zeros(); opts.window * n_joints],
            sums: vec![Vector3::zeros(); n_joints],
            averaged: vec![Vector3::zeros(); n_joints],
            head: 0,
            filled: 0,
            pushed: 0,
        })
    }

    pub fn options(&self) -> &TraceOptions {
        &self.opts
    }

    /// Number of samples accepted since creation or the last [`reset`](Self::reset).
    pub fn samples(&self) -> usize {
        self.pushed
    }

    /// Forgets every sample (e.g. after a gap in the sensor stream).
    pub fn reset(&mut self) {
        self.sums.fill(Vector3::zeros());
        self.averaged.fill(Vector3::zeros());
        self.head = 0;
        self.filled = 0;
        self.pushed = 0;
    }

    /// Adds one sample (one rotation vector per joint, rad). A rejected sample
    /// (wrong length, non-finite) leaves the detector unchanged; the error's
    /// `sample` is the number of samples accepted before it.
    pub fn push(&mut self, joints: &[Vector3<f64>]) -> Result<DetectorOutput<'_>, SurfaceError> {
        self.check(joints)?;
        let slot = &mut self.ring[self.head * self.n_joints..(self.head + 1) * self.n_joints];
        if self.filled == self.opts.window {
            for (s, old) in self.sums.iter_mut().zip(slot.iter()) {
                *s -= old;
            }
        } else {
            self.filled += 1;
        }
        slot.copy_from_slice(joints);
        for (s, new) in self.sums.iter_mut().zip(joints) {
            *s += new;
        }
        self.head = (self.head + 1) % self.opts.window;
        if self.head == 0 {
            self.resum();
        }
        self.pushed += 1;
        let n = self.filled as f64;
        for (a, s) in self.averaged.iter_mut().zip(&self.sums) {
            *a = s / n;
        }
        let watched = self.averaged[self.opts.joint];
        let contact = (0..3).any(|i| watched[i].abs() > self.opts.thresholds[i]);
        Ok(DetectorOutput {
            averaged: &self.averaged,
            contact,
        })
    }

    fn check(&self, joints: &[Vector3<f64>]) -> Result<(), SurfaceError> {
        if joints.len() != self.n_joints {
            return Err(SurfaceError::JointCount {
                sample: self.pushed,
                expected: self.n_joints,
                got: joints.len(),
            });
        }
        if let Some(joint) = joints.iter().position(|t| !t.iter().all(|v| v.is_finite())) {
            return Err(SurfaceError::NonFiniteJoint {
                sample: self.pushed,
                joint,
            });
        }
        Ok(())
    }

    /// Recomputes the running sums exactly; called when the ring is full.
    fn resum(&mut self) {
        self.sums.fill(Vector3::zeros());
        for slot in self.ring.chunks_exact(self.n_joints) {
            for (s, v) in self.sums.iter_mut().zip(slot) {
                *s += v;
            }
        }
    }
}
