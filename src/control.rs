//! What changes the hand, the same for every caller: enable, disable,
//! emergency stop, recover, a new hand model, and the active calibrations
//! sent to the link. The HTTP handlers, the stream's `command` operation and
//! start-up all come here; each answers with the hand's [`crate::status`]
//! afterwards.
//!
//! Each action returns once the hand has reported its new state, or after
//! a short bound (a few periods of its 100 Hz status) if it does not.

use std::time::Duration;

use crate::estimation::model::HandModel;
use crate::hand::protocol::{DeviceState, EstopSource};
use crate::link::{Command, LinkError, LinkHandle};
use crate::pipeline::{JointCalibration, Pipeline, PipelineConfig};
use crate::state::State;
use crate::store::{CalibrationRecord, StoreError, on_blocking_thread};

/// Why an action was not taken.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The link refused the command or is gone.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// A job is queued or running.
    #[error("a job is queued or running; change the model when the hand is idle")]
    Busy,
    /// The model does not make a pipeline.
    #[error("{0}")]
    InvalidModel(String),
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Waits up to `ms` for `done` to hold, checking every `step_ms`.
async fn wait_for(ms: u64, step_ms: u64, mut done: impl FnMut() -> bool) {
    let until = tokio::time::Instant::now() + Duration::from_millis(ms);
    while tokio::time::Instant::now() < until {
        if done() {
            return;
        }
        tokio::time::sleep(Duration::from_millis(step_ms)).await;
    }
}

fn hand_state_is(link: &LinkHandle, state: &str) -> bool {
    link.snapshot().device.hand_state.as_deref() == Some(state)
}

/// Enables the tendon motor; waits for the hand to say `enabled`.
pub async fn enable(s: &State) -> Result<(), ControlError> {
    s.link.enable().await?;
    wait_for(300, 10, || hand_state_is(&s.link, "enabled")).await;
    Ok(())
}

/// Stops the motion jobs and the simulated arm, then disables the motor.
pub async fn disable(s: &State) -> Result<(), ControlError> {
    s.jobs.stop_motion("the hand was disabled");
    s.rig.halt();
    s.link.send(Command::Disable).await?;
    wait_for(300, 10, || hand_state_is(&s.link, "disabled")).await;
    Ok(())
}

/// The emergency stop: the stop goes out first, jobs and the arm are told
/// after. Returns once the host is stopped and the hand's actuator says so
/// (within a few of its 10 ms periods), or after 300 ms.
pub async fn estop(s: &State) -> Result<(), ControlError> {
    s.link.send(Command::Estop(EstopSource::HostApi)).await?;
    s.jobs.stop_motion("emergency stop");
    s.rig.halt();
    wait_for(300, 2, || {
        let snap = s.link.snapshot();
        let hand_stopped = snap
            .actuator
            .is_none_or(|a| a.state != DeviceState::Enabled);
        snap.host.estopped && (hand_stopped || s.link.live.read_only)
    })
    .await;
    Ok(())
}

/// Clears an e-stop or a fault, and restarts a simulated hand whose
/// simulation stopped; the hand is then disabled. The state comes
/// with the 100 Hz status, the cleared fault with the 10 Hz heartbeat.
pub async fn recover(s: &State) -> Result<(), ControlError> {
    // A simulated hand whose simulation failed is power-cycled first (a
    // running one is left alone), so that it hears the recover.
    if let Some(sim) = &s.rig.sim {
        sim.restart_hand();
    }
    s.link.send(Command::Recover).await?;
    wait_for(400, 5, || {
        let d = s.link.snapshot().device;
        d.hand_state.as_deref() == Some("disabled") && d.hand_fault.is_none()
    })
    .await;
    Ok(())
}

/// A new hand model, while no job is queued or running: checked (it must
/// make a pipeline), stored, given to the link and to the state; the active
/// calibrations of joints it still has are sent again. Returns the model as
/// stored.
pub async fn set_model(s: &State, model: HandModel) -> Result<serde_json::Value, ControlError> {
    if s.jobs.busy().await? {
        return Err(ControlError::Busy);
    }
    Pipeline::new(model.clone(), PipelineConfig::default())
        .map_err(|e| ControlError::InvalidModel(e.to_string()))?;
    let stored =
        serde_json::to_value(&model).map_err(|e| ControlError::InvalidModel(e.to_string()))?;
    let value = stored.clone();
    on_blocking_thread(&s.store, move |st| st.set_setting("model", &stored)).await?;
    *s.model
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner) = model.clone();
    s.link.send(Command::Model(model.clone())).await?;
    let active = on_blocking_thread(&s.store, |st| st.active_calibrations()).await?;
    apply_calibrations(&s.link, &model, &active).await?;
    Ok(value)
}

/// Sends the stored calibrations that fit `model` to the link; one that
/// cannot be used is logged and skipped. Returns how many were sent.
pub async fn apply_calibrations(
    link: &LinkHandle,
    model: &HandModel,
    calibrations: &[CalibrationRecord],
) -> Result<usize, LinkError> {
    let mut sent = 0;
    for c in calibrations {
        let fits = model
            .fingers
            .get(c.finger)
            .is_some_and(|f| c.joint < f.links.len());
        if !fits {
            continue;
        }
        match JointCalibration::try_from(c) {
            Ok(cal) => {
                link.send(Command::Calibration {
                    finger: c.finger,
                    joint: c.joint,
                    calibration: Some(cal),
                })
                .await?;
                sent += 1;
            }
            Err(e) => {
                tracing::error!(calibration = c.id, error = %e, "stored calibration unusable")
            }
        }
    }
    Ok(sent)
}
