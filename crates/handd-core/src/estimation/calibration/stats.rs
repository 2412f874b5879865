//! Per-axis fit errors of a calibration over a data set (a second pass),
//! and whether each axis was fitted over a span wide enough for use.
//!
//! An axis's span (max − min of the truth on it) is **wide enough for use**
//! when it is at least [`MIN_SPAN_TO_RMS_ERROR`] times the axis's RMS fit
//! error and at least [`MIN_USABLE_SPAN_RAD`]. Below the first, the fit's
//! error is a large part of what it can tell apart; below the second, the
//! fit mostly saw sensor noise and flexure lag, and any use that deflects
//! the joint further reads out of range.

use serde::{Deserialize, Serialize};

use super::CalibrationError;
use super::apply::Calibration;

/// Least ratio of an axis's span to its RMS fit error for the span to be
/// wide enough for use.
pub const MIN_SPAN_TO_RMS_ERROR: f64 = 10.0;
/// Least span of an axis for it to be wide enough for use, rad (1°).
pub const MIN_USABLE_SPAN_RAD: f64 = 0.017_453_292_519_943_295;

/// Fit errors on one axis of θ, radians, with degree copies beside them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisError {
    /// Mean of |θ̂ − θ| (rad).
    pub mean_abs_error: f64,
    /// Max of |θ̂ − θ| (rad).
    pub max_abs_error: f64,
    /// Root mean square of θ̂ − θ (rad).
    pub rms_error: f64,
    /// max − min of the truth on this axis (rad).
    pub range: f64,
    pub mean_abs_error_deg: f64,
    pub max_abs_error_deg: f64,
    pub rms_error_deg: f64,
    pub range_deg: f64,
    /// `range` is wide enough for use: at least [`MIN_SPAN_TO_RMS_ERROR`]
    /// × `rms_error` and at least [`MIN_USABLE_SPAN_RAD`].
    #[serde(default)]
    pub wide_enough: bool,
}

impl AxisError {
    /// From the SI values; fills the degree copies and `wide_enough`.
    pub fn new(mean_abs_error: f64, max_abs_error: f64, rms_error: f64, range: f64) -> AxisError {
        AxisError {
            mean_abs_error,
            max_abs_error,
            rms_error,
            range,
            mean_abs_error_deg: mean_abs_error.to_degrees(),
            max_abs_error_deg: max_abs_error.to_degrees(),
            rms_error_deg: rms_error.to_degrees(),
            range_deg: range.to_degrees(),
            wide_enough: range >= MIN_SPAN_TO_RMS_ERROR * rms_error && range >= MIN_USABLE_SPAN_RAD,
        }
    }
}

/// Streaming error statistics: push (prediction, truth) pairs one at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorAccumulator {
    n: usize,
    sum_abs: [f64; 3],
    sum_sq: [f64; 3],
    max_abs: [f64; 3],
    min_truth: [f64; 3],
    max_truth: [f64; 3],
}

impl Default for ErrorAccumulator {
    fn default() -> Self {
        ErrorAccumulator {
            n: 0,
            sum_abs: [0.0; 3],
            sum_sq: [0.0; 3],
            max_abs: [0.0; 3],
            min_truth: [f64::INFINITY; 3],
            max_truth: [f64::NEG_INFINITY; 3],
        }
    }
}

impl ErrorAccumulator {
    pub fn new() -> ErrorAccumulator {
        ErrorAccumulator::default()
    }

    /// Adds one sample: the calibrated prediction and the truth (rad).
    pub fn push(&mut self, predicted: &[f64; 3], truth: &[f64; 3]) {
        for a in 0..3 {
            let e = (predicted[a] - truth[a]).abs();
            self.sum_abs[a] += e;
            self.sum_sq[a] += e * e;
            self.max_abs[a] = self.max_abs[a].max(e);
            self.min_truth[a] = self.min_truth[a].min(truth[a]);
            self.max_truth[a] = self.max_truth[a].max(truth[a]);
        }
        self.n += 1;
    }

    /// Number of samples pushed.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The statistics; `InsufficientSamples` when nothing was pushed.
    pub fn finish(&self) -> Result<[AxisError; 3], CalibrationError> {
        if self.n == 0 {
            return Err(CalibrationError::InsufficientSamples { needed: 1, got: 0 });
        }
        let n = self.n as f64;
        Ok([0, 1, 2].map(|a| {
            AxisError::new(
                self.sum_abs[a] / n,
                self.max_abs[a],
                (self.sum_sq[a] / n).sqrt(),
                self.max_truth[a] - self.min_truth[a],
            )
        }))
    }
}

/// Errors of `calibration` over in-memory data: `volts` row-major (one row of
/// `calibration.rest().len()` voltages per sample), `truth` one θ per sample.
pub fn evaluate(
    calibration: &Calibration,
    volts: &[f64],
    truth: &[[f64; 3]],
) -> Result<[AxisError; 3], CalibrationError> {
    let s = calibration.rest().len();
    if volts.len() != truth.len() * s {
        return Err(CalibrationError::LengthMismatch {
            what: "voltages (rows × sensors)",
            expected: truth.len() * s,
            got: volts.len(),
        });
    }
    let mut acc = ErrorAccumulator::new();
    for (row, t) in volts.chunks_exact(s.max(1)).zip(truth) {
        acc.push(&calibration.apply(row)?, t);
    }
    acc.finish()
}
