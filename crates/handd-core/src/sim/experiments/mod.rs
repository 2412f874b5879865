//! The paper's experiments repeated against the simulator, as printed by
//! `handd-sim experiment {calibration|trace|localize|localize-live}` and checked by tests.
//!
//! Each drives the simulated hand the way the paper drove the real one,
//! runs the *estimation* code on what the sensors and the arm report (never
//! on simulator truth), and only then compares with the truth.
//!
//! They run on finger 0 of the hand model they are given (the built-in
//! model, or a user's: `handd-sim --hand-model FILE`), which must have two
//! links with two hall sensors each, as the paper's finger.

pub mod calibration;
pub mod localize;
pub mod localize_live;
pub mod trace;

use crate::estimation::calibration::CalibrationError;
use crate::estimation::model::{Finger, HandModel};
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

/// Finger 0 of `model`, if it is a finger the experiments can run on (see
/// [`check_two_link`]).
pub fn two_link_finger(model: &HandModel) -> Result<&Finger, ExperimentError> {
    let f = model
        .fingers
        .first()
        .ok_or_else(|| ExperimentError::Estimation("the hand model has no finger".into()))?;
    check_two_link(f)?;
    Ok(f)
}

/// Whether `f` is a finger like the paper's, which the experiments and the
/// simulator's raw streams (four counts a finger) are written for: two
/// links, and its sensors listed as two on joint 0, then two on joint 1.
pub fn check_two_link(f: &Finger) -> Result<(), ExperimentError> {
    let layout: Vec<(usize, usize)> = f.sensors.iter().map(|s| (s.joint, s.count)).collect();
    if f.links.len() != 2 || layout != [(0, 2), (1, 2)] {
        return Err(ExperimentError::Estimation(format!(
            "finger {:?}: this needs two links with two hall sensors on each joint, listed \
             joint 0 then joint 1; it has {} links and sensors (joint, count) {:?}",
            f.name,
            f.links.len(),
            layout
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_finger_the_experiments_cannot_use_is_named() {
        let model = HandModel::default_sdm();
        assert!(two_link_finger(&model).is_ok());
        let mut one_link = model.clone();
        one_link.fingers[0].links.truncate(1);
        one_link.fingers[0].sensors.retain(|s| s.joint == 0);
        let e = two_link_finger(&one_link).unwrap_err().to_string();
        assert!(e.contains("two links") && e.contains("has 1 links"), "{e}");
        let mut reordered = HandModel::default_sdm();
        reordered.fingers[0].sensors.reverse();
        assert!(two_link_finger(&reordered).is_err());
        let mut no_fingers = model;
        no_fingers.fingers.clear();
        assert!(two_link_finger(&no_fingers).is_err());
    }
}
