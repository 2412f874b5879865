//! The recorded data a calibration is fitted on: sensor voltages on the
//! sensor clock and tracker angles on the tracker clock.

use serde::{Deserialize, Serialize};

/// One sensor reading on the sensor clock: time (s) and one voltage per
/// sensor (V).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VoltageSample {
    pub t: f64,
    pub v: Vec<f64>,
}

/// One tracker reading on the tracker clock: time (s) and the joint rotation
/// vector (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthSample {
    pub t: f64,
    pub angles: [f64; 3],
}
