//! Sessions: everything the live estimates are computed from, as a stream of
//! events that recomputes them exactly.
//!
//! The link task owns one [`Core`] (the pipeline, the hand-pose history and
//! the latest estimate of each finger) and changes it only by
//! [`Core::apply`]ing an [`Event`]: a sensor sample as decoded from the bus,
//! an actuator report, a hand pose, a stale repeat, a calibration, a tare, a
//! held contact, a model. A session recording stores a snapshot of the core
//! ([`Event::Start`]) and every event after it, in the order the link applied
//! them; [`replay`] applies them again to a core rebuilt from the snapshot,
//! and because [`Core::apply`] is the only way the core changes, the
//! recomputed estimates equal the recorded ones bit for bit.
//!
//! Raw CAN frames ([`Event::Frame`]) travel in the same stream, for the
//! record: the samples and reports they decode to are events of their own,
//! so a replay needs no bus state.
//!
//! Nothing here does I/O; the recording writes the events to MCAP and
//! [`replay`] reads them back.

use std::sync::Arc;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::bus::CanFrame;
use crate::estimation::model::HandModel;
use crate::estimation::timed_pose::PoseHistory;
use crate::hand::device::Sample;
use crate::pipeline::{
    Estimate, HeldContact, JointCalibration, Pipeline, PipelineConfig, PipelineError,
};

#[cfg(feature = "daemon")]
pub mod replay;
#[cfg(test)]
mod tests;

/// Unix seconds to the nearest microsecond: an f64 Unix time carries
/// about 0.24 µs, so finer digits would be noise. Before the epoch (or not
/// a number) is the epoch. Recordings and exports stamp with it.
pub fn micros(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e6).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

/// Unix seconds as MCAP (and ROS) nanoseconds: whole microseconds, see
/// [`micros`].
pub fn nanos(t: f64) -> u64 {
    micros(t).saturating_mul(1000)
}

/// The state the live estimates are computed in.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Core {
    pipeline: Pipeline,
    /// Whether hand poses come from clients with their times (each sample
    /// takes the pose at its time) or from the simulated arm (each sample
    /// takes the newest).
    client_poses: bool,
    poses: PoseHistory,
    pose: Isometry3<f64>,
    latest: Vec<Option<Arc<Estimate>>>,
}

/// One change of the [`Core`], or a frame seen on the bus.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Event {
    /// The state when the session began.
    Start { core: Box<Core> },
    /// A CAN frame received (or, `sent`, put on the bus by the host), at
    /// `t` (Unix s, the link's clock). For the record; changes nothing.
    Frame {
        t: f64,
        id: u32,
        extended: bool,
        error: bool,
        data: Vec<u8>,
        sent: bool,
    },
    /// A sensor sample, and whether its node was stale when it came.
    Sample {
        finger: u8,
        sync: u16,
        t: f64,
        counts: [u16; 4],
        stale: bool,
    },
    /// A new actuator report's motor current, A.
    Actuator { current_a: f64 },
    /// A client's hand pose at time `t` (Unix s).
    Pose { t: f64, pose: Isometry3<f64> },
    /// The simulated arm's hand pose, from now on.
    ArmPose { pose: Isometry3<f64> },
    /// The silent finger's last estimate again, at `t`, marked stale.
    Stale { finger: usize, t: f64 },
    Calibration {
        finger: usize,
        joint: usize,
        calibration: Option<JointCalibration>,
    },
    Rest {
        finger: usize,
        joint: usize,
        rest: Option<Vec<f64>>,
    },
    Hold {
        finger: usize,
        held: Option<HeldContact>,
    },
    /// A new hand model: the pipeline starts again with it.
    Model { model: Box<HandModel> },
}

impl Event {
    /// The event of a frame on the bus.
    pub fn frame(frame: &CanFrame, t: f64, sent: bool) -> Event {
        Event::Frame {
            t,
            id: frame.id(),
            extended: frame.is_extended(),
            error: frame.is_error(),
            data: frame.data().to_vec(),
            sent,
        }
    }

    /// The event of a decoded sample.
    pub fn sample(s: &Sample, stale: bool) -> Event {
        Event::Sample {
            finger: s.finger,
            sync: s.sync,
            t: s.t,
            counts: s.counts,
            stale,
        }
    }

    /// The time the event carries, Unix s.
    pub fn time(&self) -> Option<f64> {
        match self {
            Event::Frame { t, .. }
            | Event::Sample { t, .. }
            | Event::Pose { t, .. }
            | Event::Stale { t, .. } => Some(*t),
            _ => None,
        }
    }

    /// Whether the event changes the core (all but frames).
    pub fn changes_state(&self) -> bool {
        !matches!(self, Event::Frame { .. })
    }
}

/// Why an event could not be applied (the core is unchanged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ApplyError {
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

impl Core {
    /// A core for `model`; `client_poses` as in [`Core`]; the arm's pose
    /// until a pose event says otherwise.
    pub fn new(
        model: HandModel,
        config: PipelineConfig,
        client_poses: bool,
        pose: Isometry3<f64>,
    ) -> Result<Core, PipelineError> {
        let n = model.fingers.len();
        Ok(Core {
            pipeline: Pipeline::new(model, config)?,
            client_poses,
            poses: PoseHistory::new(),
            pose,
            latest: vec![None; n],
        })
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// The latest estimate of each finger.
    pub fn latest(&self) -> &[Option<Arc<Estimate>>] {
        &self.latest
    }

    /// The pose the next sample takes when poses are the arm's.
    pub fn arm_pose(&self) -> &Isometry3<f64> {
        &self.pose
    }

    /// Applies one event; answers the estimate it made, if any. An event
    /// that cannot be applied leaves the core as it was.
    pub fn apply(&mut self, event: &Event) -> Result<Option<Arc<Estimate>>, ApplyError> {
        match event {
            Event::Start { .. } | Event::Frame { .. } => {}
            Event::Sample {
                finger,
                sync,
                t,
                counts,
                stale,
            } => {
                let s = Sample {
                    finger: *finger,
                    sync: *sync,
                    t: *t,
                    counts: *counts,
                };
                let e = if self.client_poses {
                    let poses = &self.poses;
                    self.pipeline.process_at(&s, |t| poses.at(t), *stale)
                } else {
                    self.pipeline.process(&s, &self.pose, *stale)
                };
                return Ok(e.map(|e| self.keep(usize::from(*finger), e)));
            }
            Event::Actuator { current_a } => self.pipeline.actuator_current(*current_a),
            Event::Pose { t, pose } => self.poses.insert(*t, *pose),
            Event::ArmPose { pose } => self.pose = *pose,
            Event::Stale { finger, t } => {
                let Some(last) = self.latest.get(*finger).cloned().flatten() else {
                    return Ok(None);
                };
                let e = self.pipeline.stale(&last, *t);
                return Ok(Some(self.keep(*finger, e)));
            }
            Event::Calibration {
                finger,
                joint,
                calibration,
            } => self
                .pipeline
                .set_joint_calibration(*finger, *joint, calibration.clone())?,
            Event::Rest {
                finger,
                joint,
                rest,
            } => self.pipeline.set_rest(*finger, *joint, rest.clone())?,
            Event::Hold { finger, held } => self.pipeline.hold_contact(*finger, held.clone()),
            Event::Model { model } => {
                let config = *self.pipeline.config();
                self.pipeline = Pipeline::new((**model).clone(), config)?;
                self.latest = vec![None; model.fingers.len()];
            }
        }
        Ok(None)
    }

    fn keep(&mut self, finger: usize, e: Estimate) -> Arc<Estimate> {
        let e = Arc::new(e);
        if let Some(slot) = self.latest.get_mut(finger) {
            *slot = Some(e.clone());
        }
        e
    }
}
