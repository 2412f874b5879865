//! The simulated hand as a node on a bus: the one async part of the
//! simulator. Every sample period it runs the firmware one tick, sends the
//! frames, and hands every frame the host sent to the firmware.
//!
//! Time comes from tokio: at real time under a normal runtime, and as fast
//! as the host keeps up under a paused test clock (`tokio::time::pause`),
//! so end-to-end tests run faster than real time and deterministically.

use std::time::Duration;

use tokio::time::{MissedTickBehavior, interval};

use super::finger::SimError;
use super::firmware::Firmware;
use crate::bus::{Bus, BusError};

/// Why the node stopped.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    #[error("bus: {0}")]
    Bus(#[from] BusError),
}

/// Runs `firmware` on `bus` for `ticks` sample periods (forever with
/// `None`), returning the firmware at the end.
/// A tick this late means the machine, not the host, stalled: the
/// simulator and the host share it (see [`Firmware::forgive_stall`]).
const STALL: Duration = Duration::from_millis(20);

pub async fn run<B: Bus>(
    mut firmware: Firmware,
    mut bus: B,
    ticks: Option<u64>,
) -> Result<Firmware, NodeError> {
    let period = Duration::from_secs_f64(1.0 / firmware.hand().rate_hz());
    let mut clock = interval(period);
    // A late tick is run at once and the schedule kept (no burst catch-up
    // beyond what was missed).
    clock.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let mut done = 0u64;
    while ticks.is_none_or(|n| done < n) {
        let due = clock.tick().await;
        if due.elapsed() > STALL {
            firmware.forgive_stall();
        }
        for frame in firmware.tick()? {
            bus.send(frame).await?;
        }
        // Whatever the host sent since the last tick.
        loop {
            tokio::select! {
                biased;
                r = bus.recv() => match r {
                    Ok(rx) => firmware.receive(&rx.frame),
                    Err(BusError::Lagged { .. }) => continue,
                    Err(e) => return Err(e.into()),
                },
                () = tokio::task::yield_now() => break,
            }
        }
        done += 1;
    }
    Ok(firmware)
}

/// The firmware shared between the node loop and whoever drives the
/// simulated arm and tracker (the daemon's jobs). The lock is held for one
/// tick at a time.
pub type SharedFirmware = std::sync::Arc<std::sync::Mutex<Firmware>>;

/// What the node reports besides its CAN frames: the instruments that are
/// not on the bus.
#[derive(Debug, Clone)]
pub struct NodeTaps {
    /// The arm's reported hand pose after every tick, with the tick's
    /// sensor-clock time.
    pub pose: tokio::sync::watch::Sender<(f64, nalgebra::Isometry3<f64>)>,
    /// Every tracker report.
    pub tracker: tokio::sync::broadcast::Sender<super::tracker::TrackerReport>,
    /// Every tick's truth, sent before the tick's frames go on the bus (so
    /// a reader of both has the truth of a sample before its estimate).
    pub truth: tokio::sync::broadcast::Sender<std::sync::Arc<super::firmware::TickTruth>>,
}

/// Locks the shared firmware, recovering from a poisoned lock (a panic
/// elsewhere must not stop the hand).
pub fn lock(fw: &SharedFirmware) -> std::sync::MutexGuard<'_, Firmware> {
    fw.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// As [`run`], forever, on firmware shared with the caller; the arm pose
/// and tracker reports go to `taps`.
pub async fn run_shared<B: Bus>(
    firmware: SharedFirmware,
    mut bus: B,
    taps: NodeTaps,
) -> Result<(), NodeError> {
    let rate = lock(&firmware).hand().rate_hz();
    let mut clock = interval(Duration::from_secs_f64(1.0 / rate));
    clock.set_missed_tick_behavior(MissedTickBehavior::Burst);
    loop {
        let due = clock.tick().await;
        let stalled = due.elapsed() > STALL;
        let (frames, pose, report, truth) = {
            let mut fw = lock(&firmware);
            if stalled {
                fw.forgive_stall();
            }
            let frames = fw.tick()?;
            let hand = fw.hand();
            let pose = (hand.time(), hand.hand_pose());
            (frames, pose, fw.take_tracker(), fw.take_truth())
        };
        if let Some(t) = truth.filter(|_| taps.truth.receiver_count() > 0) {
            let _ = taps.truth.send(std::sync::Arc::new(t));
        }
        taps.pose.send_replace(pose);
        if let Some(r) = report {
            // Nobody listening is fine.
            let _ = taps.tracker.send(r);
        }
        for frame in frames {
            bus.send(frame).await?;
        }
        loop {
            tokio::select! {
                biased;
                r = bus.recv() => match r {
                    Ok(rx) => lock(&firmware).receive(&rx.frame),
                    Err(BusError::Lagged { .. }) => continue,
                    Err(e) => return Err(e.into()),
                },
                () = tokio::task::yield_now() => break,
            }
        }
    }
}
