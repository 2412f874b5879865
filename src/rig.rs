//! The instruments beside the hand that jobs drive: the arm that moves the
//! hand and the tracker that gives calibration truth.
//!
//! Jobs see them through two traits: an [`Arm`] that follows
//! [`Trajectory`]s and a [`CalibrationRig`] (the string that excites a joint
//! and the tracker that measures it). With the simulated hand both are the
//! simulator's ([`SimRig`]), reached outside the CAN bus as a real arm
//! controller and tracker would be. With real hardware the arm belongs to
//! the client: its pose arrives through `PUT /v1/hand/pose`, and tracker
//! recordings are posted to the job; the [`Rig`] then holds neither.

use std::fmt::Debug;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::time::Duration;

use nalgebra::Isometry3;
use tokio::sync::{broadcast, watch};
use tokio_util::sync::CancellationToken;

use crate::motion::Trajectory;
use crate::sim::node::{SharedFirmware, lock};
use crate::sim::string::{self, Rehearsal, StringPlan};
use crate::sim::tracker::TrackerReport;

/// The simulator's arm and tracker.
#[derive(Debug, Clone)]
pub struct SimRig {
    firmware: SharedFirmware,
    pose: watch::Receiver<(f64, Isometry3<f64>)>,
    tracker: broadcast::Sender<TrackerReport>,
    /// Unix time of the simulator's time 0, s: the tracker's clock is the
    /// simulator's plus its own offset, on this origin.
    unix0: f64,
    /// The simulator time at which a client's waypoint motion
    /// (`POST /v1/sim/arm`) ends; `None` when no such motion is under way
    /// (a job's motion or a halt replaces it).
    client_motion_until: Arc<std::sync::Mutex<Option<f64>>>,
    /// Asks the simulated hand's node to restart after its simulation
    /// failed (`None`: nothing runs it that could restart).
    restart: Option<Arc<watch::Sender<u64>>>,
}

/// Why a motion stopped early.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MotionError {
    #[error("cancelled")]
    Cancelled,
}

impl SimRig {
    pub fn new(
        firmware: SharedFirmware,
        pose: watch::Receiver<(f64, Isometry3<f64>)>,
        tracker: broadcast::Sender<TrackerReport>,
        unix0: f64,
    ) -> SimRig {
        SimRig {
            firmware,
            pose,
            tracker,
            unix0,
            client_motion_until: Arc::default(),
            restart: None,
        }
    }

    /// The rig whose [`SimRig::restart_hand`] reaches the node through
    /// `restart` (see `sim::node::run_restartable`).
    pub fn restarted_by(mut self, restart: watch::Sender<u64>) -> SimRig {
        self.restart = Some(Arc::new(restart));
        self
    }

    /// Restarts the simulated hand if its simulation failed (a hand that
    /// runs is not touched). Returns whether anything can restart it.
    pub fn restart_hand(&self) -> bool {
        self.restart.as_ref().is_some_and(|r| {
            r.send_modify(|g| *g = g.wrapping_add(1));
            true
        })
    }

    fn client_motion(&self) -> std::sync::MutexGuard<'_, Option<f64>> {
        self.client_motion_until
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// A client's motion: from the pose now through `waypoints` (pose,
    /// duration s), replacing whatever the arm was doing. Returns at once.
    pub fn drive(&self, waypoints: &[(Isometry3<f64>, f64)]) {
        let mut fw = lock(&self.firmware);
        let hand = fw.hand_mut();
        let mut trajectory = Trajectory::hold(hand.hand_pose());
        for (pose, duration) in waypoints {
            trajectory = trajectory.then(*pose, *duration);
        }
        let end = hand.time() + trajectory.duration();
        hand.set_trajectory(trajectory);
        *self.client_motion() = Some(end);
    }

    /// Whether a client's waypoint motion is under way.
    pub fn client_moving(&self) -> bool {
        let until = *self.client_motion();
        until.is_some_and(|end| self.time() < end)
    }

    /// The arm's hand pose now.
    pub fn hand_pose(&self) -> Isometry3<f64> {
        self.pose.borrow().1
    }

    /// Simulator time now, s.
    pub fn time(&self) -> f64 {
        lock(&self.firmware).hand().time()
    }

    /// Follows `trajectory` (time 0 = now) to its end, or stops the arm
    /// where it is when `cancel` fires.
    pub async fn follow(
        &self,
        trajectory: Trajectory,
        cancel: &CancellationToken,
    ) -> Result<(), MotionError> {
        let duration = trajectory.duration();
        lock(&self.firmware).hand_mut().set_trajectory(trajectory);
        *self.client_motion() = None;
        tokio::select! {
            () = tokio::time::sleep(Duration::from_secs_f64(duration.max(0.0))) => Ok(()),
            () = cancel.cancelled() => {
                self.halt();
                Err(MotionError::Cancelled)
            }
        }
    }

    /// Stops the arm where it is and removes any string excitation.
    pub fn halt(&self) {
        *self.client_motion() = None;
        let mut fw = lock(&self.firmware);
        let here = fw.hand().hand_pose();
        let hand = fw.hand_mut();
        hand.set_trajectory(Trajectory::hold(here));
        for f in 0..hand.model().fingers.len() {
            hand.set_excitation(f, None);
        }
    }

    /// The calibration string on a fingertip: a sharp pull, then random
    /// pulls for `duration` s, starting now; the tracker moves to the link.
    ///
    /// The pulls are sized by rehearsing them on a copy of the finger
    /// ([`crate::sim::string`]) so that the joint sweeps the spans the paper
    /// calibrated over ([`CALIBRATION_SPAN_DEG`]), within the string's
    /// limits; the plan says what it reached. The rehearsal takes up to a
    /// few hundred milliseconds: call this off the async threads.
    pub fn excite_for_calibration(
        &self,
        finger: usize,
        joint: usize,
        seed: u64,
        duration: f64,
    ) -> Result<StringPlan, String> {
        let (model_finger, hand, tension, lag) = {
            let fw = lock(&self.firmware);
            let r = fw
                .hand()
                .rehearsal(finger)
                .ok_or_else(|| format!("finger {finger} does not exist"))?;
            (r.finger.clone(), r.hand, r.tension, r.lag)
        };
        let rehearsal = Rehearsal {
            finger: &model_finger,
            hand,
            tension,
            lag,
        };
        let target = CALIBRATION_SPAN_DEG.map(f64::to_radians);
        let plan = string::plan(&rehearsal, joint, seed, duration, target)
            .map_err(|e| format!("the calibration string could not be sized: {e}"))?;
        let mut fw = lock(&self.firmware);
        let hand = fw.hand_mut();
        let now = hand.time();
        hand.set_tracked(finger, joint);
        hand.set_excitation(finger, Some(plan.excitation.clone().starting_at(now)));
        Ok(plan)
    }

    pub fn stop_excitation(&self, finger: usize) {
        lock(&self.firmware).hand_mut().set_excitation(finger, None);
    }

    /// Tracker reports from now on, stamped on the tracker's own clock
    /// (Unix origin).
    pub fn tracker(&self) -> TrackerFeed {
        TrackerFeed {
            rx: self.tracker.subscribe(),
            unix0: self.unix0,
        }
    }
}

/// The spans the simulated calibration string sweeps a joint over, degrees
/// (x twist, y flexion, z abduction): the ranges the paper calibrated its
/// finger's base joint over.
pub const CALIBRATION_SPAN_DEG: [f64; 3] = crate::sim::experiments::calibration::PAPER_RANGE_DEG;

/// A subscription to the tracker.
#[derive(Debug)]
pub struct TrackerFeed {
    rx: broadcast::Receiver<TrackerReport>,
    unix0: f64,
}

impl TrackerFeed {
    /// The next report, `None` when the tracker is gone. Reports lost to a
    /// slow reader are skipped.
    pub async fn next(&mut self) -> Option<TrackerReport> {
        loop {
            match self.rx.recv().await {
                Ok(mut r) => {
                    r.t += self.unix0;
                    return Some(r);
                }
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => return None,
            }
        }
    }
}

/// A motion under way: done, or stopped by its cancellation.
pub type Motion<'a> = Pin<Box<dyn Future<Output = Result<(), MotionError>> + Send + 'a>>;

/// An arm that moves the hand.
pub trait Arm: Debug + Send + Sync {
    /// The hand pose now (world).
    fn hand_pose(&self) -> Isometry3<f64>;

    /// Follows `trajectory` (time 0 = now) to its end, or stops where it is
    /// when `cancel` fires.
    fn follow<'a>(&'a self, trajectory: Trajectory, cancel: &'a CancellationToken) -> Motion<'a>;

    /// Stops where it is, and anything it drives besides (a calibration
    /// string).
    fn halt(&self);

    /// Moves in a straight line to `to` at `speed` m/s (and at most 0.5
    /// rad/s, at least 50 ms).
    fn move_to<'a>(
        &'a self,
        to: Isometry3<f64>,
        speed: f64,
        cancel: &'a CancellationToken,
    ) -> Motion<'a> {
        let from = self.hand_pose();
        let d = (to.translation.vector - from.translation.vector).norm();
        let angle = from.rotation.angle_to(&to.rotation);
        let t = (d / speed.max(1e-6)).max(angle / 0.5).max(0.05);
        self.follow(Trajectory::hold(from).then(to, t), cancel)
    }
}

/// What a calibration job drives: a string that excites a joint, and the
/// tracker that measures the link.
pub trait CalibrationRig: Debug + Send + Sync {
    /// The calibration string on `finger`'s tip for `duration` s from now,
    /// with the tracker on `joint`'s link; what the string was sized to
    /// reach. Blocks for the sizing (call it on a blocking thread).
    fn excite(
        &self,
        finger: usize,
        joint: usize,
        seed: u64,
        duration: f64,
    ) -> Result<StringPlan, String>;
    /// Takes the string off `finger`.
    fn stop_excitation(&self, finger: usize);
    /// Tracker reports from now on, on the tracker's own clock (Unix origin).
    fn tracker(&self) -> TrackerFeed;
}

impl Arm for SimRig {
    fn hand_pose(&self) -> Isometry3<f64> {
        SimRig::hand_pose(self)
    }

    fn follow<'a>(&'a self, trajectory: Trajectory, cancel: &'a CancellationToken) -> Motion<'a> {
        Box::pin(SimRig::follow(self, trajectory, cancel))
    }

    fn halt(&self) {
        SimRig::halt(self);
    }
}

impl CalibrationRig for SimRig {
    fn excite(
        &self,
        finger: usize,
        joint: usize,
        seed: u64,
        duration: f64,
    ) -> Result<StringPlan, String> {
        self.excite_for_calibration(finger, joint, seed, duration)
    }

    fn stop_excitation(&self, finger: usize) {
        SimRig::stop_excitation(self, finger);
    }

    fn tracker(&self) -> TrackerFeed {
        SimRig::tracker(self)
    }
}

/// The instruments the daemon drives, whoever provides them.
#[derive(Debug, Clone, Default)]
pub struct Rig {
    /// The arm, when the daemon moves the hand (`None`: the client does).
    pub arm: Option<Arc<dyn Arm>>,
    /// The calibration string and tracker (`None`: truth is posted).
    pub calibration: Option<Arc<dyn CalibrationRig>>,
    /// The simulator's rig, for what only the simulator has (`/v1/sim/arm`,
    /// the simulated arm setting the hand pose).
    pub sim: Option<Arc<SimRig>>,
}

impl Rig {
    /// The simulator's arm, string and tracker.
    pub fn simulated(rig: SimRig) -> Rig {
        let rig = Arc::new(rig);
        Rig {
            arm: Some(rig.clone()),
            calibration: Some(rig.clone()),
            sim: Some(rig),
        }
    }

    /// Nothing driven by the daemon: a real or replayed hand, whose arm
    /// belongs to the client.
    pub fn external() -> Rig {
        Rig::default()
    }

    /// Stops the arm (and whatever it drives), if there is one.
    pub fn halt(&self) {
        if let Some(a) = &self.arm {
            a.halt();
        }
    }
}
