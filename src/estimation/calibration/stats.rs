//! Per-axis fit errors of a calibration over a data set (a second pass).

use serde::{Deserialize, Serialize};

use super::CalibrationError;
use super::apply::Calibration;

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
}

impl AxisError {
    /// From the SI values; fills the degree copies.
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
