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
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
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

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    /// Pushes `rest` zero samples, then `step` (on joint 0) until contact;
    /// returns the number of step samples it took (None within 100).
    fn samples_to_contact(
        det: &mut ContactDetector,
        rest: usize,
        step: Vector3<f64>,
    ) -> Option<usize> {
        let zero = [Vector3::zeros(); 2];
        for _ in 0..rest {
            assert!(!det.push(&zero).unwrap().contact);
        }
        (1..=100).find(|_| det.push(&[step, Vector3::zeros()]).unwrap().contact)
    }

    fn detector() -> ContactDetector {
        ContactDetector::new(2, &TraceOptions::default()).unwrap()
    }

    #[test]
    fn defaults_are_the_papers() {
        let o = TraceOptions::default();
        assert_eq!(o.window, 10);
        assert_eq!(o.joint, 0);
        for (t, d) in o.thresholds.iter().zip([7.5, 7.2, 2.6]) {
            assert!((t - d * DEG).abs() < 1e-15);
        }
    }

    #[test]
    fn flexion_steps_cross_after_hand_worked_sample_counts() {
        // After m samples of a step s, the full 10-sample window averages
        // s·m/10. 8°: 0.8·m° > 7.2° first at m = 10 (m = 9 gives exactly
        // 7.2°, bit for bit in f64 too, which does not exceed). 8.5°:
        // 0.85·m > 7.2 first at m = 9 (7.65°; m = 8 gives 6.8°). 10°: m = 8
        // (8.0°; m = 7 gives 7.0°).
        let y = |deg: f64| Vector3::new(0.0, deg * DEG, 0.0);
        assert_eq!(samples_to_contact(&mut detector(), 10, y(8.0)), Some(10));
        assert_eq!(samples_to_contact(&mut detector(), 10, y(8.5)), Some(9));
        assert_eq!(samples_to_contact(&mut detector(), 10, y(10.0)), Some(8));
        assert_eq!(samples_to_contact(&mut detector(), 10, y(-8.5)), Some(9));
        // 7° never exceeds 7.2°, however long it lasts.
        assert_eq!(samples_to_contact(&mut detector(), 10, y(7.0)), None);
    }

    #[test]
    fn twist_and_abduction_thresholds() {
        // Twist 7.5°: a 7.6° step gives 6.84° at m = 9, 7.6° at m = 10.
        let x = |deg: f64| Vector3::new(deg * DEG, 0.0, 0.0);
        assert_eq!(samples_to_contact(&mut detector(), 10, x(7.6)), Some(10));
        assert_eq!(samples_to_contact(&mut detector(), 10, x(-7.6)), Some(10));
        assert_eq!(samples_to_contact(&mut detector(), 10, x(7.4)), None);
        // Abduction 2.6°: a 3° step gives 2.4° at m = 8, 2.7° at m = 9.
        let z = |deg: f64| Vector3::new(0.0, 0.0, deg * DEG);
        assert_eq!(samples_to_contact(&mut detector(), 10, z(3.0)), Some(9));
        // 7° flexion + 7° twist + 2.5° abduction: every axis below its own
        // threshold, so no contact (axes are not combined into a norm).
        let all = Vector3::new(7.0, 7.0, 2.5) * DEG;
        assert_eq!(samples_to_contact(&mut detector(), 10, all), None);
    }

    #[test]
    fn before_the_window_fills_the_average_is_over_what_is_there() {
        // A step at the very first sample is its own average: 8° > 7.2°.
        let mut d = detector();
        let out = d
            .push(&[Vector3::new(0.0, 8.0 * DEG, 0.0), Vector3::zeros()])
            .unwrap();
        assert!(out.contact);
        assert!((out.averaged[0].y - 8.0 * DEG).abs() < 1e-15);
        // Two rest samples then 30°: mean of three is 10° (a full window of
        // zeros would have given 3°, no contact).
        let mut d = detector();
        assert_eq!(
            samples_to_contact(&mut d, 2, Vector3::new(0.0, 30.0 * DEG, 0.0)),
            Some(1)
        );
        let out = d
            .push(&[Vector3::zeros(), Vector3::new(0.0, 0.0, 0.3)])
            .unwrap();
        // Now four samples: (0, 0, 30°, 0) on joint 0 and (0, 0, 0, 0.3) on joint 1.
        assert!((out.averaged[0].y - 7.5 * DEG).abs() < 1e-15);
        assert!((out.averaged[1].z - 0.075).abs() < 1e-15);
        assert!(out.contact);
    }

    #[test]
    fn only_the_chosen_joint_is_thresholded() {
        let big = Vector3::new(0.0, 0.5, 0.0);
        let mut d = detector();
        let out = d.push(&[Vector3::zeros(), big]).unwrap();
        assert!(!out.contact);
        assert_eq!(out.averaged[1], big);
        let opts = TraceOptions {
            joint: 1,
            ..TraceOptions::default()
        };
        let mut d = ContactDetector::new(2, &opts).unwrap();
        assert!(d.push(&[Vector3::zeros(), big]).unwrap().contact);
    }

    #[test]
    fn window_of_one_is_no_average() {
        let opts = TraceOptions {
            window: 1,
            ..TraceOptions::default()
        };
        let mut d = ContactDetector::new(1, &opts).unwrap();
        let on = [Vector3::new(0.0, 0.2, 0.0)];
        let off = [Vector3::new(0.0, 0.01, 0.0)];
        for k in 0..5 {
            assert!(d.push(&on).unwrap().contact, "{k}");
            let out = d.push(&off).unwrap();
            assert!(!out.contact);
            assert_eq!(out.averaged[0], off[0]);
        }
    }

    #[test]
    fn rounding_does_not_accumulate_in_the_running_sums() {
        // Huge samples leave the window; an unrefreshed running sum would keep
        // an error of about ulp(1e7) ≈ 2e-9 and the mean 2e-10.
        let opts = TraceOptions {
            window: 10,
            ..TraceOptions::default()
        };
        let mut d = ContactDetector::new(1, &opts).unwrap();
        for k in 0..10 {
            d.push(&[Vector3::repeat(1e6 + k as f64 * 0.37)]).unwrap();
        }
        for k in 0..200 {
            let out = d.push(&[Vector3::repeat(1e-3)]).unwrap();
            if k >= 10 {
                assert!((out.averaged[0].x - 1e-3).abs() < 1e-15, "{k}");
            }
        }
        assert_eq!(d.samples(), 210);
        d.reset();
        assert_eq!(d.samples(), 0);
        let out = d.push(&[Vector3::repeat(0.5)]).unwrap();
        assert_eq!(out.averaged[0], Vector3::repeat(0.5));
    }

    #[test]
    fn bad_options_are_typed_errors() {
        let bad = |o: TraceOptions, n| ContactDetector::new(n, &o).unwrap_err();
        let d = TraceOptions::default();
        assert_eq!(
            bad(TraceOptions { window: 0, ..d }, 2),
            OptionsError::ZeroWindow
        );
        let e = bad(
            TraceOptions {
                thresholds: [0.1, 0.0, 0.1],
                ..d
            },
            2,
        );
        assert_eq!(
            e,
            OptionsError::Threshold {
                axis: 1,
                value: 0.0
            }
        );
        let e = bad(
            TraceOptions {
                thresholds: [0.1, 0.1, f64::NAN],
                ..d
            },
            2,
        );
        assert!(matches!(e, OptionsError::Threshold { axis: 2, .. }));
        let e = bad(
            TraceOptions {
                thresholds: [f64::INFINITY, 0.1, 0.1],
                ..d
            },
            2,
        );
        assert!(matches!(e, OptionsError::Threshold { axis: 0, .. }));
        let e = bad(TraceOptions { joint: 2, ..d }, 2);
        assert_eq!(
            e,
            OptionsError::NoSuchJoint {
                joint: 2,
                joints: 2
            }
        );
        assert_eq!(
            bad(d, 0),
            OptionsError::NoSuchJoint {
                joint: 0,
                joints: 0
            }
        );
    }

    #[test]
    fn bad_samples_are_rejected_and_leave_the_detector_unchanged() {
        let mut d = detector();
        d.push(&[Vector3::new(0.0, 0.2, 0.0), Vector3::zeros()])
            .unwrap();
        let e = d.push(&[Vector3::zeros()]).unwrap_err();
        assert_eq!(
            e,
            SurfaceError::JointCount {
                sample: 1,
                expected: 2,
                got: 1
            }
        );
        let e = d
            .push(&[Vector3::zeros(), Vector3::new(0.0, f64::NAN, 0.0)])
            .unwrap_err();
        assert_eq!(
            e,
            SurfaceError::NonFiniteJoint {
                sample: 1,
                joint: 1
            }
        );
        assert_eq!(d.samples(), 1);
        let out = d.push(&[Vector3::zeros(), Vector3::zeros()]).unwrap();
        assert!((out.averaged[0].y - 0.1).abs() < 1e-15);
    }

    #[test]
    fn options_deserialize_with_defaults() {
        let o: TraceOptions = serde_json::from_str(r#"{"window": 4}"#).unwrap();
        assert_eq!(o.window, 4);
        assert_eq!(o.thresholds, TraceOptions::default().thresholds);
        assert!(serde_json::from_str::<TraceOptions>(r#"{"windw": 4}"#).is_err());
    }
}
