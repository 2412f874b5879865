//! The paper's experiments repeated against the simulator, as printed by
//! `handd-sim experiment {calibration|trace|localize|localize-live}` and checked by tests.
//!
//! Each drives the simulated hand the way the paper drove the real one,
//! runs the *estimation* code on what the sensors and the arm report (never
//! on simulator truth), and only then compares with the truth.

pub mod calibration;
pub mod localize;
pub mod localize_live;
pub mod trace;

use crate::estimation::calibration::CalibrationError;
use crate::sim::finger::SimError;

/// Why an experiment could not be completed.
///
/// The message carries the cause's own (no `source`, so that a printed
/// chain does not repeat it).
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("simulation: {0}")]
    Sim(SimError),
    #[error("calibration: {0}")]
    Calibration(CalibrationError),
    #[error("{0}")]
    Estimation(String),
}

impl From<SimError> for ExperimentError {
    fn from(e: SimError) -> Self {
        ExperimentError::Sim(e)
    }
}

impl From<CalibrationError> for ExperimentError {
    fn from(e: CalibrationError) -> Self {
        ExperimentError::Calibration(e)
    }
}
