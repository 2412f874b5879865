//! Hall-sensor calibration of a flexure joint (paper §2.2, eq. 1–2) and the
//! clock synchronisation of the calibration recording.
//!
//! The joint deflection (rotation vector θ in the joint's rest frame, rad) is
//! modelled as a linear map of monomial features of the rest-relative sensor
//! voltages:
//!
//! ```text
//!     θ = A · φ(V − V_rest)          A: 3 × m,  φ: m monomials (volts^k)
//! ```
//!
//! With `"paper"` features φ is eq. 1–2, `[V0, V0², V0³, V1, V1², V1³, V0·V1]`
//! (the paper prints the last term as `V1·V2`, a typo for `V0·V1`; there is no
//! `V2` with two sensors; for one sensor or more than two the same form is
//! taken, see [`FeatureSpec::resolve_for`]). A is found by least squares. The paper uses an SVD
//! of the whole design matrix; here the normal equations are accumulated in a
//! streaming [`CalibrationAccumulator`] (m×m Gram, m×3 AᵀY), columns are
//! scaled by their RMS, and the scaled Gram is solved by Cholesky. Because
//! normal equations square the condition number, a design whose scaled
//! condition number exceeds [`MAX_CHOLESKY_CONDITION`] is solved by a
//! rank-revealing method instead: an SVD of the scaled design matrix when the
//! data are in memory ([`fit`]), a truncated eigen pseudo-inverse of the Gram
//! when only the accumulator exists ([`CalibrationAccumulator::solve`]). Both
//! give the minimum-norm solution in the column-scaled coordinates.
//!
//! [`calibrate`] is the whole `POST /v1/compute/calibration` computation:
//! rest voltages, clock sync (see [`sync`]: `time_offset_s` is *added to the
//! truth timestamps* to put them on the sensor clock), resampling of truth
//! onto sample times, fit, and per-axis errors on the fitted data.
//!
//! Units: volts, radians, seconds. Pure: no I/O, no clock reads, no logging.

mod accumulator;
mod apply;
mod features;
mod fit;
mod input;
pub mod range;
mod samples;
mod stats;
mod svd;
pub mod sync;

#[cfg(test)]
mod tests;

pub use accumulator::{BLOCK, CalibrationAccumulator};
pub use apply::Calibration;
pub use features::{
    FeatureError, FeatureSet, FeatureSpec, MAX_FEATURES, MAX_POWER, MAX_SENSOR, Monomial,
    parse_monomial,
};
pub use fit::{CalibrationFit, MAX_CHOLESKY_CONDITION, SolveMethod, fit};
pub use input::{
    CalibrationInput, CalibrationOutcome, CalibrationReport, DEFAULT_MAX_OFFSET_S,
    DEFAULT_REST_WINDOW_S, DEFAULT_SYNC_STEP_S, DEFAULT_SYNC_WINDOW_S, TruthSample, VoltageSample,
    calibrate,
};
pub use range::FittedRange;
pub use stats::{
    AxisError, ErrorAccumulator, MIN_SPAN_TO_RMS_ERROR, MIN_USABLE_SPAN_RAD, evaluate,
};
pub use sync::{SyncMethod, SyncMode};

/// Everything that can go wrong while calibrating.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error("need at least {needed} samples, got {got}")]
    InsufficientSamples { needed: usize, got: usize },
    #[error("non-finite value in {what} at index {index}")]
    NonFinite { what: &'static str, index: usize },
    #[error("length mismatch in {what}: expected {expected}, got {got}")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error(transparent)]
    Feature(#[from] FeatureError),
    #[error("feature `{feature}` uses sensor {sensor} but only {sensors} sensors are given")]
    SensorOutOfRange {
        feature: String,
        sensor: usize,
        sensors: usize,
    },
    #[error("{what} timestamps must increase: index {index} is not after index {}", index.saturating_sub(1))]
    NotMonotonic { what: &'static str, index: usize },
    #[error("option {name} = {value} is invalid: {reason}")]
    InvalidOption {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("every feature is zero over the data: the sensors never left rest")]
    NoExcitation,
    #[error("clock sync failed: {reason}")]
    SyncFailed { reason: String },
    #[error("least-squares solve failed: {reason}")]
    SolveFailed { reason: String },
    #[error("calibrations differ: {reason}")]
    Incompatible { reason: &'static str },
}
