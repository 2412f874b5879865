//! What the host knows about the hand from the frames it receives: link
//! health per sensor node, sample gaps, stale sensors, bus errors, and the
//! hand's own state and fault codes.
//!
//! Pure: frames and their receive times (s, any monotonic clock) in, state
//! out. The task that owns the bus feeds every received frame to
//! [`DeviceView::on_frame`] and calls [`DeviceView::poll`] periodically
//! (every millisecond or so) so that silence is noticed even when nothing
//! arrives.
//!
//! - **Samples.** Each SYNC (counter u16) opens a sample; each finger's
//!   SENSORS frame belongs to the latest SYNC. A finger with no frame for a
//!   SYNC, or a jump in the SYNC counter, is a gap.
//! - **Link health** per finger: the fraction of the SYNCs of the last
//!   second for which its frame arrived (1.0 = perfect).
//! - **Stale**, judged on the hand's own clock: a finger whose frame is
//!   missing from [`STALE_AFTER_SYNCS`] consecutive SYNCs while the hand
//!   goes on is stale (one stale event); it is fresh again with its next
//!   frame. A host that is late reading the bus (a busy machine, an
//!   emulated CPU) sees the frames late, not missing, so lateness alone
//!   never makes a finger stale. When nothing arrives at all, the host's
//!   clock is all there is: see the bus below.
//! - **Bus.** Error frames are counted, frames that do not decode are
//!   counted by reason, and a bus with no frame at all for
//!   [`BUS_SILENT_AFTER`] of the host's clock is reported silent (bus-off
//!   or unplugged; one silent event) and every finger is stale until its
//!   next frame.

use std::collections::VecDeque;

use serde::Serialize;

use super::protocol::{
    ActuatorFaults, ActuatorStatus, DecodeError, DeviceState as HandState, FaultCode, Message,
    decode,
};
use crate::bus::CanFrame;

/// A finger missing from this many consecutive SYNCs is stale (20 ms of
/// the hand's 1 kHz clock).
pub const STALE_AFTER_SYNCS: u32 = 20;
/// No frame at all for this long: the bus is silent, s.
pub const BUS_SILENT_AFTER: f64 = 0.050;
/// The hand's SYNC rate, Hz (the protocol's, `api/hand.dbc`).
const SYNC_HZ: f64 = 1000.0;
/// SYNC jumps up to this many samples are always believed; larger ones
/// only if that much time has passed (a flipped bit in the counter is not
/// an hour of lost samples).
const SYNC_JUMP_SLACK: u64 = 64;
/// Window of the link-health fraction, s.
const HEALTH_WINDOW: f64 = 1.0;

/// One decoded sensor sample, ready for the pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub finger: u8,
    /// The SYNC counter of the sample.
    pub sync: u16,
    /// Host receive time, s.
    pub t: f64,
    pub counts: [u16; 4],
}

/// Per-finger link state.
#[derive(Debug, Clone, Default, Serialize)]
pub struct NodeHealth {
    /// Fraction of the last second's SYNCs with this finger's frame.
    pub link_health: f64,
    pub frames: u64,
    /// Samples missed (no frame for a SYNC).
    pub gaps: u64,
    pub stale: bool,
    /// Times the node went stale while the hand went on (a silent bus is
    /// counted as the bus's silent event instead).
    pub stale_events: u64,
    #[serde(skip)]
    last_seen: Option<f64>,
    /// Consecutive SYNCs without this node's frame.
    #[serde(skip)]
    missed_syncs: u32,
    #[serde(skip)]
    seen_this_sync: bool,
    #[serde(skip)]
    history: VecDeque<(f64, bool)>,
}

impl NodeHealth {
    /// `k` more SYNCs without this node's frame.
    fn missed(&mut self, k: u64) {
        let k = u32::try_from(k).unwrap_or(u32::MAX);
        self.missed_syncs = self.missed_syncs.saturating_add(k);
        if self.missed_syncs >= STALE_AFTER_SYNCS && !self.stale {
            self.stale = true;
            if self.last_seen.is_some() {
                self.stale_events += 1;
            }
        }
    }
}

/// Bus-level counters.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BusHealth {
    pub frames: u64,
    pub error_frames: u64,
    /// Frames that do not decode, and SYNC counters that contradict the
    /// sequence (a corrupted counter).
    pub undecodable: u64,
    pub unknown_id: u64,
    /// SYNC counter jumps (whole samples lost on the bus).
    pub sync_gaps: u64,
    pub silent: bool,
    /// Times the bus went silent, and came back.
    pub silent_events: u64,
    pub recoveries: u64,
}

/// The host's view of the hand.
#[derive(Debug, Clone, Serialize)]
pub struct DeviceView {
    pub nodes: Vec<NodeHealth>,
    pub bus: BusHealth,
    /// The hand's actuator state and fault code, from its status and
    /// heartbeat frames.
    pub hand_state: Option<String>,
    pub hand_fault: Option<String>,
    /// Why the hand's actuator has stopped on a fault of its own (a lost
    /// host heartbeat, overcurrent, …), from the FAULT frame at once or
    /// the state its status and heartbeat frames report; `None` while it
    /// is not faulted.
    pub actuator_fault: Option<String>,
    #[serde(skip)]
    pub actuator: Option<ActuatorStatus>,
    #[serde(skip)]
    last_sync: Option<u16>,
    /// When the last believed SYNC arrived, s.
    last_sync_t: Option<f64>,
    #[serde(skip)]
    last_frame: Option<f64>,
}

impl DeviceView {
    pub fn new(fingers: usize) -> DeviceView {
        DeviceView {
            nodes: vec![NodeHealth::default(); fingers],
            bus: BusHealth::default(),
            hand_state: None,
            hand_fault: None,
            actuator_fault: None,
            actuator: None,
            last_sync: None,
            last_sync_t: None,
            last_frame: None,
        }
    }

    /// Takes one received frame; returns the sensor sample it carried.
    pub fn on_frame(&mut self, frame: &CanFrame, t: f64) -> Option<Sample> {
        self.bus.frames += 1;
        if self.bus.silent {
            self.bus.silent = false;
            self.bus.recoveries += 1;
        }
        self.last_frame = Some(t);
        match decode(frame) {
            Ok(Message::Sync { counter }) => {
                self.on_sync(counter, t);
                None
            }
            Ok(Message::Sensors { finger, counts }) => self.on_sensors(finger, counts, t),
            Ok(Message::ActuatorStatus(s)) => {
                self.hand_state = Some(format!("{:?}", s.state).to_lowercase());
                self.follow_actuator(
                    s.state,
                    fault_names(s.faults).first().map(|n| n.to_string()),
                );
                self.actuator = Some(s);
                None
            }
            Ok(Message::HandHeartbeat {
                state, fault_code, ..
            }) => {
                self.hand_state = Some(format!("{state:?}").to_lowercase());
                self.hand_fault = fault_name(fault_code);
                self.follow_actuator(state, fault_name(fault_code));
                None
            }
            Ok(Message::Fault { code, .. }) => {
                self.hand_fault = fault_name(code);
                if stops_the_actuator(code) {
                    self.hand_state = Some("fault".into());
                    self.actuator_fault = fault_name(code);
                }
                None
            }
            Ok(_) => None,
            Err(DecodeError::ErrorFrame { .. }) => {
                self.bus.error_frames += 1;
                None
            }
            Err(DecodeError::UnknownId { .. }) => {
                self.bus.unknown_id += 1;
                None
            }
            Err(_) => {
                self.bus.undecodable += 1;
                None
            }
        }
    }

    fn on_sync(&mut self, counter: u16, t: f64) {
        // A counter that repeats, or jumps further than the time since the
        // last one allows, is a corrupted frame: counted, not believed.
        if let (Some(prev), Some(pt)) = (self.last_sync, self.last_sync_t) {
            let d = u64::from(counter.wrapping_sub(prev));
            let allowed = ((t - pt).max(0.0) * SYNC_HZ * 1.5) as u64 + SYNC_JUMP_SLACK;
            if d == 0 || d > allowed {
                self.bus.undecodable += 1;
                return;
            }
        }
        self.last_sync_t = Some(t);
        // Close the previous sample: who missed it?
        if self.last_sync.is_some() {
            for n in &mut self.nodes {
                if !n.seen_this_sync {
                    n.gaps += 1;
                    n.missed(1);
                }
                n.history.push_back((t, n.seen_this_sync));
                n.seen_this_sync = false;
                while n
                    .history
                    .front()
                    .is_some_and(|&(s, _)| t - s > HEALTH_WINDOW)
                {
                    n.history.pop_front();
                }
                let ok = n.history.iter().filter(|(_, seen)| *seen).count();
                n.link_health = ok as f64 / n.history.len().max(1) as f64;
            }
        }
        if let Some(prev) = self.last_sync {
            let missed = u64::from(counter.wrapping_sub(prev).wrapping_sub(1));
            if missed > 0 {
                self.bus.sync_gaps += missed;
                // Lost on the whole bus: the bus's loss, not a node's.
                for n in &mut self.nodes {
                    n.gaps += missed;
                }
            }
        }
        self.last_sync = Some(counter);
    }

    fn on_sensors(&mut self, finger: u8, counts: [u16; 4], t: f64) -> Option<Sample> {
        let n = self.nodes.get_mut(usize::from(finger))?;
        n.frames += 1;
        n.last_seen = Some(t);
        n.stale = false;
        n.missed_syncs = 0;
        // Before the first SYNC (a log or a capture that starts mid-period)
        // the frame was received but has no sample time.
        let sync = self.last_sync?;
        n.seen_this_sync = true;
        Some(Sample {
            finger,
            sync,
            t,
            counts,
        })
    }

    /// Notices a silent bus, as of time `t` (host clock): then every
    /// finger is stale, and a finger never heard from is stale anyway.
    pub fn poll(&mut self, t: f64) {
        let silent = self.last_frame.is_none_or(|s| t - s > BUS_SILENT_AFTER);
        if silent && !self.bus.silent && self.last_frame.is_some() {
            self.bus.silent_events += 1;
        }
        self.bus.silent = silent;
        for n in &mut self.nodes {
            if silent || n.last_seen.is_none() {
                n.stale = true;
            }
        }
    }

    /// Total sample gaps over all fingers.
    pub fn gaps(&self) -> u64 {
        self.nodes.iter().map(|n| n.gaps).sum()
    }
}

/// The names of the fault bits of an actuator status.
pub fn fault_names(f: ActuatorFaults) -> Vec<&'static str> {
    [
        (ActuatorFaults::OVERCURRENT, "overcurrent"),
        (ActuatorFaults::OVERTEMPERATURE, "overtemperature"),
        (ActuatorFaults::POSITION_LIMIT, "position_limit"),
        (ActuatorFaults::HOST_HEARTBEAT_LOST, "host_heartbeat_lost"),
        (ActuatorFaults::ESTOP, "estop"),
    ]
    .into_iter()
    .filter(|(b, _)| f.contains(*b))
    .map(|(_, n)| n)
    .collect()
}

/// The fault codes on which the hand's firmware stops the motor.
fn stops_the_actuator(code: FaultCode) -> bool {
    matches!(
        code,
        FaultCode::HostHeartbeatLost
            | FaultCode::Overcurrent
            | FaultCode::Overtemperature
            | FaultCode::PositionLimit
    )
}

impl DeviceView {
    /// Follows the actuator state a status or heartbeat frame reports:
    /// faulted (keeping the known reason, else `why`, else `"fault"`) or
    /// not.
    fn follow_actuator(&mut self, state: HandState, why: Option<String>) {
        if state == HandState::Fault {
            if self.actuator_fault.is_none() {
                self.actuator_fault = Some(why.unwrap_or_else(|| "fault".into()));
            }
        } else {
            self.actuator_fault = None;
        }
    }
}

fn fault_name(code: FaultCode) -> Option<String> {
    (code != FaultCode::None).then(|| format!("{code:?}").to_lowercase())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::model::HandModel;
    use crate::sim::firmware::Firmware;
    use crate::sim::hand::{SimConfig, SimHand, Window};
    use crate::sim::scene::Scene;

    fn firmware() -> Firmware {
        let scene = Scene {
            objects: Vec::new(),
            ..Scene::default_scene()
        };
        Firmware::new(
            SimHand::new(HandModel::default_sdm(), scene, SimConfig::default()),
            1,
        )
    }

    /// Runs `ms` ticks, feeding frames to the device state at 1 ms spacing
    /// and polling after each; returns the samples.
    fn run(fw: &mut Firmware, dev: &mut DeviceView, from_ms: u64, ms: u64) -> Vec<Sample> {
        let mut out = Vec::new();
        for k in from_ms..from_ms + ms {
            let t = k as f64 * 1e-3;
            for f in fw.tick().unwrap() {
                out.extend(dev.on_frame(&f, t));
            }
            dev.poll(t + 0.0005);
        }
        out
    }

    #[test]
    fn clean_link_has_full_health_and_no_gaps() {
        let (mut fw, mut dev) = (firmware(), DeviceView::new(4));
        let samples = run(&mut fw, &mut dev, 0, 1500);
        assert_eq!(samples.len(), 4 * 1500);
        assert_eq!(dev.gaps(), 0);
        assert!(
            dev.nodes
                .iter()
                .all(|n| (n.link_health - 1.0).abs() < 1e-12 && !n.stale)
        );
        assert_eq!(dev.hand_state.as_deref(), Some("disabled"));
    }

    #[test]
    fn a_sensors_frame_before_the_first_sync_is_received_but_not_a_sample() {
        use crate::hand::protocol::encode;
        let sensors = |finger: u8| {
            encode(&Message::Sensors {
                finger,
                counts: [1, 2, 3, 4],
            })
        };
        let mut dev = DeviceView::new(4);
        // A capture that starts mid-period: finger 1's frame, then SYNC.
        assert!(dev.on_frame(&sensors(1), 0.0).is_none());
        assert_eq!(dev.nodes[1].frames, 1);
        assert!(dev.nodes[1].last_seen.is_some());
        dev.on_frame(&encode(&Message::Sync { counter: 7 }), 0.001);
        let s = dev.on_frame(&sensors(1), 0.0011).expect("a sample");
        assert_eq!((s.finger, s.sync), (1, 7));
        assert_eq!(dev.nodes[1].frames, 2);
        assert_eq!(dev.nodes[0].frames, 0);
    }

    #[test]
    fn a_corrupted_sync_counter_is_not_a_loss() {
        use crate::hand::protocol::encode;
        let sync = |c: u16| encode(&Message::Sync { counter: c });
        let mut dev = DeviceView::new(4);
        let mut t = 0.0;
        for c in 1..=10u16 {
            dev.on_frame(&sync(c), t);
            t += 1e-3;
        }
        // A flipped high byte: 10 → 0x800B, 1 ms later.
        dev.on_frame(&sync(0x800B), t);
        t += 1e-3;
        // A repeat.
        dev.on_frame(&sync(10), t);
        for c in 11..=20u16 {
            dev.on_frame(&sync(c), t);
            t += 1e-3;
        }
        assert_eq!(dev.bus.sync_gaps, 0);
        assert_eq!(dev.bus.undecodable, 2);
        // A real loss of 30 samples, 31 ms later, is believed.
        t += 30e-3;
        dev.on_frame(&sync(51), t);
        assert_eq!(dev.bus.sync_gaps, 30);
        // And a long silence: 5 s later, 5000 on.
        dev.on_frame(&sync(5051), t + 5.0);
        assert_eq!(dev.bus.sync_gaps, 30 + 4999);
    }

    #[test]
    fn silent_node_is_stale_within_50_ms_and_recovers() {
        let (mut fw, mut dev) = (firmware(), DeviceView::new(4));
        fw.hand_mut().faults_mut().silent.push((
            2,
            Window {
                from: 0.200,
                to: 0.400,
            },
        ));
        run(&mut fw, &mut dev, 0, 200);
        assert!(!dev.nodes[2].stale);
        let mut stale_at = None;
        for k in 200..400 {
            run(&mut fw, &mut dev, k, 1);
            if stale_at.is_none() && dev.nodes[2].stale {
                stale_at = Some(k);
            }
        }
        let k = stale_at.expect("reported stale");
        assert!(k - 200 <= 50, "stale after {} ms", k - 200);
        assert!(dev.nodes[2].gaps >= 199);
        assert!(dev.nodes[2].link_health < 0.85);
        run(&mut fw, &mut dev, 400, 5);
        assert!(!dev.nodes[2].stale, "fresh again");
        assert_eq!(dev.nodes[2].stale_events, 1);
        assert_eq!(dev.nodes[0].gaps, 0);
    }

    /// A host that reads the bus late (descheduled, or on an emulated CPU)
    /// gets every frame, in a burst: nothing was stale on the hand's clock.
    /// A stall past [`BUS_SILENT_AFTER`] is a silent bus on the host's
    /// clock, and still no finger's stale event.
    #[test]
    fn a_late_host_sees_no_stale_finger() {
        for (stall_ms, silent_events) in [(40u64, 0u64), (120, 1)] {
            let (mut fw, mut dev) = (firmware(), DeviceView::new(4));
            run(&mut fw, &mut dev, 0, 100);
            // `stall_ms` of the hand's frames queue up unread while the host
            // polls its clock every millisecond, then arrive at once.
            let mut queued = Vec::new();
            for k in 100..100 + stall_ms {
                queued.extend(fw.tick().unwrap());
                dev.poll(k as f64 * 1e-3 + 0.0005);
            }
            let t = (100 + stall_ms) as f64 * 1e-3;
            let got = queued.iter().filter_map(|f| dev.on_frame(f, t)).count();
            assert_eq!(got, 4 * stall_ms as usize);
            run(&mut fw, &mut dev, 100 + stall_ms, 50);
            assert_eq!(dev.gaps(), 0, "stall {stall_ms} ms");
            assert_eq!(dev.bus.silent_events, silent_events, "stall {stall_ms} ms");
            for n in &dev.nodes {
                assert_eq!(n.stale_events, 0, "stall {stall_ms} ms: {n:?}");
                assert!(!n.stale);
            }
        }
    }

    /// The negative control of the test above: a finger whose frames stop
    /// while the others go on is stale after exactly
    /// [`STALE_AFTER_SYNCS`] SYNCs, however fast the host reads.
    #[test]
    fn a_finger_missing_from_20_syncs_is_stale_on_the_hand_clock() {
        use crate::hand::protocol::encode;
        let mut dev = DeviceView::new(2);
        let sensors = |finger: u8| {
            encode(&Message::Sensors {
                finger,
                counts: [0; 4],
            })
        };
        for c in 0..100u16 {
            // All frames at one host instant: only the SYNC counter moves.
            dev.on_frame(&encode(&Message::Sync { counter: c }), 0.0);
            dev.on_frame(&sensors(0), 0.0);
            if c < 50 {
                dev.on_frame(&sensors(1), 0.0);
            }
            let missed = u32::from(c.saturating_sub(50));
            assert_eq!(dev.nodes[1].stale, missed >= STALE_AFTER_SYNCS, "SYNC {c}");
        }
        assert_eq!(dev.nodes[1].stale_events, 1);
        assert!(!dev.nodes[0].stale);
        dev.on_frame(&sensors(1), 0.0);
        assert!(!dev.nodes[1].stale);
    }

    #[test]
    fn bus_off_is_reported_and_recovered_and_corruption_counted() {
        let (mut fw, mut dev) = (firmware(), DeviceView::new(4));
        fw.hand_mut().faults_mut().bus_off.push(Window {
            from: 0.100,
            to: 0.300,
        });
        run(&mut fw, &mut dev, 0, 200);
        assert!(dev.bus.silent, "silent during bus-off");
        run(&mut fw, &mut dev, 200, 200);
        assert!(!dev.bus.silent);
        assert_eq!((dev.bus.silent_events, dev.bus.recoveries), (1, 1));
        assert_eq!(
            dev.bus.sync_gaps, 200,
            "the SYNC counter shows the lost samples"
        );

        let (mut fw, mut dev) = (firmware(), DeviceView::new(4));
        fw.hand_mut().faults_mut().corrupt_probability = 0.05;
        run(&mut fw, &mut dev, 0, 2000);
        assert!(
            dev.bus.undecodable + dev.bus.unknown_id > 20,
            "{:?}",
            dev.bus
        );
        dev.on_frame(&CanFrame::error(0x40, &[0; 8]).unwrap(), 2.0);
        assert_eq!(dev.bus.error_frames, 1);
    }
}
