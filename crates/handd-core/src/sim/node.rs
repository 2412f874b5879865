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

/// As [`run`], forever, on firmware shared with the caller (the arm pose,
/// tracker reports and truth go to `taps`); a hand whose simulation failed
/// is not gone: it stays silent (as a real hand that crashed would) until `restart`
/// changes, then is power-cycled ([`Firmware::power_cycle`]) and runs
/// again. `stopped` hears of every stop. Returns when the bus fails
/// (nothing to restart on) or when no one can ask for a restart any more.
pub async fn run_restartable<B: Bus>(
    firmware: SharedFirmware,
    mut bus: B,
    taps: NodeTaps,
    mut restart: tokio::sync::watch::Receiver<u64>,
    mut stopped: impl FnMut(&NodeError),
) -> NodeError {
    loop {
        let e = serve(&firmware, &mut bus, &taps).await;
        stopped(&e);
        if matches!(e, NodeError::Bus(_)) {
            return e;
        }
        // Only a request made after the stop restarts the hand.
        restart.borrow_and_update();
        if restart.changed().await.is_err() {
            return e;
        }
        lock(&firmware).power_cycle();
    }
}

/// The node's loop; it ends only with why it stopped.
async fn serve<B: Bus>(firmware: &SharedFirmware, bus: &mut B, taps: &NodeTaps) -> NodeError {
    let rate = lock(firmware).hand().rate_hz();
    let mut clock = interval(Duration::from_secs_f64(1.0 / rate));
    clock.set_missed_tick_behavior(MissedTickBehavior::Burst);
    loop {
        let due = clock.tick().await;
        let stalled = due.elapsed() > STALL;
        let (frames, pose, report, truth) = {
            let mut fw = lock(firmware);
            if stalled {
                fw.forgive_stall();
            }
            let frames = match fw.tick() {
                Ok(f) => f,
                Err(e) => return e.into(),
            };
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
            if let Err(e) = bus.send(frame).await {
                return e.into();
            }
        }
        loop {
            tokio::select! {
                biased;
                r = bus.recv() => match r {
                    Ok(rx) => lock(firmware).receive(&rx.frame),
                    Err(BusError::Lagged { .. }) => continue,
                    Err(e) => return e.into(),
                },
                () = tokio::task::yield_now() => break,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};

    use nalgebra::{Isometry3, Translation3};
    use tokio::sync::{broadcast, watch};

    use super::*;
    use crate::bus::InProcessBus;
    use crate::estimation::geometry::Quat;
    use crate::estimation::model::HandModel;
    use crate::motion::Trajectory;
    use crate::sim::hand::{SimConfig, SimHand};
    use crate::sim::objects::{Cuboid, Object};
    use crate::sim::scene::Scene;

    /// Frames that reach the host within `ms` milliseconds.
    async fn frames_within(host: &mut crate::bus::Endpoint, ms: u64) -> usize {
        let end = tokio::time::Instant::now() + Duration::from_millis(ms);
        let mut n = 0;
        while let Ok(r) = tokio::time::timeout_at(end, host.recv()).await {
            if r.is_ok() {
                n += 1;
            }
        }
        n
    }

    #[tokio::test(start_paused = true)]
    async fn a_failed_simulation_stays_silent_until_restarted_then_runs_again() {
        // A strict simulator (failures not released) whose arm jumps the
        // hand into a block that swallows the fingers: the solve fails.
        let scene = Scene {
            objects: vec![Object::Cuboid(Cuboid {
                name: None,
                friction: None,
                center: [0.4, 0.0, 0.1],
                size: [0.2, 0.2, 0.2],
                orientation: Quat::IDENTITY,
            })],
            ..Scene::default_scene()
        };
        let hand = SimHand::new(HandModel::default_sdm(), scene, SimConfig::default());
        let start = hand.hand_pose();
        let inside = Isometry3::from_parts(Translation3::new(0.3, 0.0, 0.1), start.rotation);
        let fw: SharedFirmware = Arc::new(std::sync::Mutex::new(Firmware::new(hand, 1)));
        let bus = InProcessBus::new();
        let mut host = bus.endpoint();
        let taps = NodeTaps {
            pose: watch::channel((0.0, Isometry3::identity())).0,
            tracker: broadcast::channel(16).0,
            truth: broadcast::channel(16).0,
        };
        let (restart, restart_rx) = watch::channel(0u64);
        let stops = Arc::new(AtomicUsize::new(0));
        let counted = stops.clone();
        let node = tokio::spawn(run_restartable(
            fw.clone(),
            bus.endpoint(),
            taps,
            restart_rx,
            move |_| {
                counted.fetch_add(1, Ordering::SeqCst);
            },
        ));

        assert!(frames_within(&mut host, 50).await > 100, "the hand runs");
        // A restart asked for while it runs changes nothing later.
        restart.send_modify(|g| *g += 1);
        lock(&fw)
            .hand_mut()
            .set_trajectory(Trajectory::hold(start).then(inside, 0.001));
        frames_within(&mut host, 100).await;
        assert_eq!(stops.load(Ordering::SeqCst), 1, "the solve failed once");
        let stopped_at = lock(&fw).hand().time();
        assert_eq!(
            frames_within(&mut host, 500).await,
            0,
            "silent after the failure"
        );
        assert_eq!(lock(&fw).hand().time(), stopped_at, "and not stepped");

        // The cause removed (the arm back out), a restart: it runs again,
        // power-cycled, and does not fail again.
        lock(&fw).hand_mut().set_trajectory(Trajectory::hold(start));
        restart.send_modify(|g| *g += 1);
        assert!(frames_within(&mut host, 100).await > 300, "running again");
        assert_eq!(stops.load(Ordering::SeqCst), 1);
        assert!(lock(&fw).hand().time() > stopped_at + 0.05);
        assert_eq!(
            lock(&fw).state(),
            crate::hand::protocol::DeviceState::Disabled
        );

        // No one left to restart it: a second failure ends the node.
        drop(restart);
        lock(&fw)
            .hand_mut()
            .set_trajectory(Trajectory::hold(start).then(inside, 0.001));
        let end = tokio::time::timeout(Duration::from_secs(1), node).await;
        assert!(matches!(end, Ok(Ok(NodeError::Sim(_)))), "{end:?}");
        assert_eq!(stops.load(Ordering::SeqCst), 2);
    }
}
