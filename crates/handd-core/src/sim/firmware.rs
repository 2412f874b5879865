//! The hand's firmware, simulated: it puts the simulated hand's samples on
//! the bus exactly as `crate::hand::protocol` says, obeys the host's
//! commands, and stops the motor when the host heartbeat lapses.
//!
//! Bytes in, frames out, on the virtual clock: [`Firmware::receive`] takes
//! every frame the host sends, [`Firmware::tick`] advances one sample
//! period and returns the frames the hand sends in it — SYNC, then one
//! SENSORS frame per finger (1 kHz), ACTUATOR_STATUS every 10th tick
//! (100 Hz), HAND_HEARTBEAT every 100th (10 Hz), and FAULT on events. The
//! bus backend (in-process, SocketCAN, or a log) carries them.
//!
//! The tendon actuator: a position- or current-controlled motor winding
//! the tendon. Tendon travel follows the position setpoint at up to
//! 50 mm/s; tension is 1000 N/m of travel (clamped to the model's
//! `tension_max`) in position mode, or the model's `tension_per_amp` of
//! current in current mode; current is tension / `tension_per_amp`; the
//! winding warms by I²·R with a 30 s
//! thermal time constant. Setpoints are clamped to the model's actuator
//! limits before they act. Safety: the motor runs only in the enabled
//! state; an ESTOP frame stops it at once (state estopped); no host
//! heartbeat for [`HEARTBEAT_TIMEOUT`] while enabled stops it (state fault,
//! code 1). A disabling command clears estop and fault.
//!
//! Injected bus faults of the simulator apply here: while the bus is off the
//! hand sends nothing and hears nothing (so an enabled motor stops when the
//! host heartbeat lapses); a corrupted step flips one byte of one frame.

use super::finger::SimError;
use super::hand::SimHand;
use super::rng::SimRng;
use super::tracker::TrackerReport;
use crate::bus::CanFrame;
use crate::hand::protocol::{
    ActuatorCommand, ActuatorFaults, ActuatorStatus, DeviceState, EstopSource, FaultCode, Message,
    Setpoint, decode, encode,
};

/// A lapse of the host heartbeat longer than this stops the motor, s (the
/// host sends one every 20 ms).
pub const HEARTBEAT_TIMEOUT: f64 = 0.060;
/// Tendon stiffness in position mode, N/m.
const TENDON_STIFFNESS: f64 = 1000.0;
/// Largest tendon speed, m/s.
const MAX_SPEED: f64 = 0.05;

/// The motor and tendon.
#[derive(Debug, Clone, PartialEq)]
struct Actuator {
    position: f64,
    tension: f64,
    current: f64,
    temperature: f64,
    setpoint: Setpoint,
}

#[derive(Debug)]
pub struct Firmware {
    hand: SimHand,
    state: DeviceState,
    fault: FaultCode,
    actuator: Actuator,
    last_host_heartbeat: Option<f64>,
    sync_counter: u16,
    status_counter: u8,
    corrupt_rng: SimRng,
    /// The tracker's report of the last tick, if it made one.
    last_tracker: Option<TrackerReport>,
    /// The truth of the last tick.
    last_truth: Option<TickTruth>,
    /// Frames received that did not decode, or decoded to a hand→host
    /// message (the hand ignores them).
    pub ignored_frames: u64,
    /// Host frames lost while the hand was off the bus.
    pub lost_frames: u64,
    /// Times the hand was power-cycled after its simulation stopped.
    pub power_cycles: u64,
}

/// What the simulator knew during one tick, and the SYNC counter of the
/// sample its frames carried.
#[derive(Debug, Clone, PartialEq)]
pub struct TickTruth {
    pub sync: u16,
    /// Sensor-clock time, s.
    pub t: f64,
    pub truth: super::hand::SimTruth,
}

impl Firmware {
    pub fn new(hand: SimHand, seed: u64) -> Firmware {
        Firmware {
            hand,
            state: DeviceState::Disabled,
            fault: FaultCode::None,
            actuator: Actuator {
                position: 0.0,
                tension: 0.0,
                current: 0.0,
                temperature: 25.0,
                setpoint: Setpoint::Disabled,
            },
            last_host_heartbeat: None,
            sync_counter: 0,
            status_counter: 0,
            corrupt_rng: SimRng::fork(seed, "corrupt"),
            last_tracker: None,
            last_truth: None,
            ignored_frames: 0,
            lost_frames: 0,
            power_cycles: 0,
        }
    }

    pub fn hand(&self) -> &SimHand {
        &self.hand
    }

    pub fn hand_mut(&mut self) -> &mut SimHand {
        &mut self.hand
    }

    pub fn state(&self) -> DeviceState {
        self.state
    }

    /// Tendon tension now, N.
    pub fn tension(&self) -> f64 {
        self.actuator.tension
    }

    /// Tendon travel now, m.
    pub fn tendon_position(&self) -> f64 {
        self.actuator.position
    }

    /// The tracker report made during the last tick (the tracker is a
    /// separate instrument: it does not speak on the CAN bus).
    pub fn take_tracker(&mut self) -> Option<TrackerReport> {
        self.last_tracker.take()
    }

    /// The simulator's truth of the last tick, with the SYNC counter its
    /// frames carried (for the `sim_truth` topic; never for an estimate).
    pub fn take_truth(&mut self) -> Option<TickTruth> {
        self.last_truth.take()
    }

    /// A frame from the host; lost while the hand is off the bus.
    pub fn receive(&mut self, frame: &CanFrame) {
        let now = self.hand.time();
        if self.hand.bus_off_at(now) {
            self.lost_frames += 1;
            return;
        }
        match decode(frame) {
            Ok(Message::HostHeartbeat { .. }) => self.last_host_heartbeat = Some(now),
            Ok(Message::Estop { .. }) => self.stop(DeviceState::Estopped, FaultCode::Estop),
            Ok(Message::ActuatorCommand(c)) => self.command(c, now),
            _ => self.ignored_frames += 1,
        }
    }

    fn command(&mut self, c: ActuatorCommand, now: f64) {
        if !c.enable || c.setpoint == Setpoint::Disabled {
            // Disabling is always allowed and clears estop and faults.
            self.state = DeviceState::Disabled;
            self.fault = FaultCode::None;
            self.actuator.setpoint = Setpoint::Disabled;
            return;
        }
        let heartbeat_fresh = self
            .last_host_heartbeat
            .is_some_and(|t| now - t <= HEARTBEAT_TIMEOUT);
        if matches!(self.state, DeviceState::Estopped | DeviceState::Fault) || !heartbeat_fresh {
            return;
        }
        self.state = DeviceState::Enabled;
        self.actuator.setpoint = c.setpoint;
    }

    fn stop(&mut self, state: DeviceState, fault: FaultCode) {
        self.state = state;
        self.fault = fault;
        self.actuator.setpoint = Setpoint::Disabled;
        self.actuator.tension = 0.0;
        self.actuator.current = 0.0;
    }

    /// The hand switched off and on again, after its simulation stopped:
    /// disabled without a fault, the motor off at its home position, no
    /// host heartbeat seen yet, every finger back at rest. Its clocks (the
    /// simulator's time, the SYNC counter) go on from where they stopped.
    pub fn power_cycle(&mut self) {
        self.stop(DeviceState::Disabled, FaultCode::None);
        self.actuator.position = 0.0;
        self.last_host_heartbeat = None;
        self.hand.reseat();
        self.power_cycles += 1;
    }

    /// The machine that runs the simulator stalled: its ticks are late and
    /// it is catching up on the ones it missed. The host shares that
    /// machine, so no host heartbeat could have come meanwhile, and the
    /// lapse is not held against the host: the heartbeat watchdog counts
    /// from now. (A real hand has a processor of its own; this keeps a
    /// loaded machine from faulting its simulated hand. A host that falls
    /// silent while the simulator keeps time still faults it.)
    pub fn forgive_stall(&mut self) {
        let now = self.hand.time();
        if let Some(t) = &mut self.last_host_heartbeat {
            *t = t.max(now);
        }
    }

    /// One sample period: the hand's frames for it.
    pub fn tick(&mut self) -> Result<Vec<CanFrame>, SimError> {
        let now = self.hand.time();
        let mut out = Vec::with_capacity(8);
        if self.state == DeviceState::Enabled
            && self
                .last_host_heartbeat
                .is_none_or(|t| now - t > HEARTBEAT_TIMEOUT)
        {
            self.stop(DeviceState::Fault, FaultCode::HostHeartbeatLost);
            out.push(encode(&Message::Fault {
                code: FaultCode::HostHeartbeatLost,
                node: 0,
                detail: 0,
            }));
        }
        let dt = 1.0 / self.hand.rate_hz();
        self.run_actuator(dt);
        self.hand.set_tension(self.actuator.tension);
        let step = self.hand.step()?;
        self.last_tracker = step.tracker;
        out.push(encode(&Message::Sync {
            counter: self.sync_counter,
        }));
        let sync = self.sync_counter;
        self.sync_counter = self.sync_counter.wrapping_add(1);
        // A frame carries four counts: a finger with fewer sensors leaves
        // the rest 0 (the pipeline reads only its model's slots); one
        // without sensors sends none.
        for (finger, counts) in step.counts.iter().enumerate() {
            if let Some(c) = counts.as_ref().filter(|c| !c.is_empty()) {
                out.push(encode(&Message::Sensors {
                    finger: finger as u8,
                    counts: std::array::from_fn(|k| c.get(k).copied().unwrap_or(0)),
                }));
            }
        }
        if step.index % 10 == 0 {
            out.push(encode(&Message::ActuatorStatus(self.status())));
        }
        if step.index % 100 == 0 {
            out.push(encode(&Message::HandHeartbeat {
                state: self.state,
                fault_code: self.fault,
                uptime_s: (now as u64 % 65536) as u16,
            }));
        }
        let (bus_off, corrupt) = (step.bus_off, step.corrupt);
        self.last_truth = Some(TickTruth {
            sync,
            t: step.t,
            truth: step.sim_truth,
        });
        if bus_off {
            return Ok(Vec::new());
        }
        if corrupt && !out.is_empty() {
            self.corrupt(&mut out);
        }
        Ok(out)
    }

    fn run_actuator(&mut self, dt: f64) {
        let limits = self.hand.model().actuator;
        let a = &mut self.actuator;
        match a.setpoint {
            Setpoint::Disabled => {
                a.tension = 0.0;
                a.current = 0.0;
            }
            Setpoint::PositionUm(um) => {
                let target = (f64::from(um) * 1e-6).clamp(limits.position_min, limits.position_max);
                let step = (target - a.position).clamp(-MAX_SPEED * dt, MAX_SPEED * dt);
                a.position += step;
                a.tension = (TENDON_STIFFNESS * a.position).clamp(0.0, limits.tension_max);
                a.current = a.tension / limits.tension_per_amp;
            }
            Setpoint::CurrentMa(ma) => {
                let current = (f64::from(ma) * 1e-3).clamp(0.0, limits.current_max);
                a.current = current;
                a.tension = (current * limits.tension_per_amp).min(limits.tension_max);
            }
        }
        // 2 Ω winding, 5 K/W to ambient, 30 s thermal time constant.
        let target = 25.0 + 5.0 * 2.0 * a.current * a.current;
        a.temperature += (target - a.temperature) * (dt / 30.0);
    }

    fn status(&mut self) -> ActuatorStatus {
        self.status_counter = self.status_counter.wrapping_add(1);
        let mut faults = ActuatorFaults::NONE;
        if self.fault == FaultCode::HostHeartbeatLost {
            faults = faults | ActuatorFaults::HOST_HEARTBEAT_LOST;
        }
        if self.state == DeviceState::Estopped {
            faults = faults | ActuatorFaults::ESTOP;
        }
        let a = &self.actuator;
        ActuatorStatus {
            position_um: (a.position * 1e6).round().clamp(-32768.0, 32767.0) as i16,
            current_ma: (a.current * 1e3).round().clamp(-32768.0, 32767.0) as i16,
            temperature: a.temperature.round().clamp(-128.0, 127.0) as i8,
            faults,
            state: self.state,
            counter: self.status_counter,
        }
    }

    /// Flips one byte of one frame (a CRC the bus failed to catch, or a
    /// buggy node): the receiver must count it, not crash.
    fn corrupt(&mut self, frames: &mut [CanFrame]) {
        let i = (self.corrupt_rng.next_u64() % frames.len() as u64) as usize;
        let f = frames[i];
        let mut data = f.data().to_vec();
        if data.is_empty() {
            return;
        }
        let j = (self.corrupt_rng.next_u64() % data.len() as u64) as usize;
        data[j] ^= 0xFF;
        // Truncating one byte breaks the length check as well.
        if self.corrupt_rng.chance(0.5) {
            data.pop();
        }
        if let Ok(c) = CanFrame::new(f.id(), &data) {
            frames[i] = c;
        }
    }
}

/// The host's side of an emergency stop, for tests and tools.
pub fn estop_frame(source: EstopSource) -> CanFrame {
    encode(&Message::Estop { source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::model::HandModel;
    use crate::sim::hand::SimConfig;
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

    fn heartbeat(fw: &mut Firmware) {
        fw.receive(&encode(&Message::HostHeartbeat { counter: 0 }));
    }

    fn decode_all(frames: &[CanFrame]) -> Vec<Message> {
        frames.iter().map(|f| decode(f).unwrap()).collect()
    }

    #[test]
    fn every_tick_sends_sync_then_four_sensor_frames() {
        let mut fw = firmware();
        let m = decode_all(&fw.tick().unwrap());
        assert_eq!(m[0], Message::Sync { counter: 0 });
        let sensors = m
            .iter()
            .filter(|m| matches!(m, Message::Sensors { .. }))
            .count();
        assert_eq!(sensors, 4);
        assert!(m.iter().any(|m| matches!(m, Message::ActuatorStatus(_))));
        let m = decode_all(&fw.tick().unwrap());
        assert_eq!(m[0], Message::Sync { counter: 1 });
        assert_eq!(m.len(), 5);
    }

    /// A finger with three sensors (two on its base joint, one on its
    /// distal joint) still sends its frame, the fourth slot 0; the first
    /// three are its sensors' counts at rest, in model order.
    #[test]
    fn a_finger_with_fewer_than_four_sensors_sends_them_in_its_frame() {
        use crate::estimation::model::SensorGroup;
        use crate::sim::hall::{HallElectrical, JointSensors};
        let mut model = HandModel::default_sdm();
        model.fingers[2].sensors = vec![
            SensorGroup { joint: 0, count: 2 },
            SensorGroup { joint: 1, count: 1 },
        ];
        let scene = Scene {
            objects: Vec::new(),
            ..Scene::default_scene()
        };
        let config = SimConfig {
            hall: HallElectrical {
                noise_rms: 0.0,
                ..HallElectrical::default()
            },
            ..SimConfig::default()
        };
        let mut fw = Firmware::new(SimHand::new(model, scene, config), 1);
        let m = decode_all(&fw.tick().unwrap());
        let counts = m
            .iter()
            .find_map(|m| match m {
                Message::Sensors { finger: 2, counts } => Some(*counts),
                _ => None,
            })
            .expect("finger 2's frame");
        let e = HallElectrical::default();
        let rest = nalgebra::Vector3::zeros();
        let base = JointSensors::layout(2).volts(&rest, &e);
        let distal = JointSensors::layout(1).volts(&rest, &e);
        let want = [
            e.to_counts(base[0]),
            e.to_counts(base[1]),
            e.to_counts(distal[0]),
            0,
        ];
        assert_eq!(counts, want);
    }

    #[test]
    fn motor_needs_heartbeat_and_enable() {
        let mut fw = firmware();
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 1),
        )));
        fw.tick().unwrap();
        assert_eq!(fw.state(), DeviceState::Disabled, "no heartbeat yet");
        heartbeat(&mut fw);
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 2),
        )));
        fw.tick().unwrap();
        assert_eq!(fw.state(), DeviceState::Enabled);
        // 0.5 A × 20 N/A.
        assert!((fw.tension() - 10.0).abs() < 1e-12);
    }

    #[test]
    fn a_power_cycle_leaves_the_hand_disabled_unpowered_and_at_rest() {
        let mut fw = firmware();
        heartbeat(&mut fw);
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 1),
        )));
        for _ in 0..50 {
            fw.tick().unwrap();
        }
        assert_eq!(fw.state(), DeviceState::Enabled);
        let flexion = |fw: &mut Firmware| {
            let j = fw.take_truth().unwrap().truth.fingers[0].joints[0];
            j.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let flexed = flexion(&mut fw);
        assert!(flexed > 1e-3, "10 N of tension flexes the finger: {flexed}");
        let (t, sync) = (fw.hand().time(), fw.sync_counter);
        fw.power_cycle();
        assert_eq!(fw.state(), DeviceState::Disabled);
        assert_eq!(fw.fault, FaultCode::None);
        assert_eq!(fw.tension(), 0.0);
        assert_eq!(fw.tendon_position(), 0.0);
        // Not enabled again by the old command's heartbeat: a new one is due.
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 2),
        )));
        fw.tick().unwrap();
        assert_eq!(
            fw.state(),
            DeviceState::Disabled,
            "no heartbeat since the restart"
        );
        assert!(
            (fw.hand().time() - (t + 0.001)).abs() < 1e-12,
            "the clock goes on"
        );
        assert_eq!(fw.sync_counter, sync.wrapping_add(1));
        // One step from rest without tension or contact: still at rest.
        let after = flexion(&mut fw);
        assert!(
            after < flexed / 100.0,
            "{after} after a restart, {flexed} before"
        );
    }

    #[test]
    fn a_stall_of_the_machine_is_not_a_lost_heartbeat() {
        let mut fw = firmware();
        heartbeat(&mut fw);
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 1),
        )));
        // 200 late ticks of a stalled machine, each forgiven: still enabled.
        for _ in 0..200 {
            fw.forgive_stall();
            fw.tick().unwrap();
        }
        assert_eq!(fw.state(), DeviceState::Enabled);
        // Back on time and the host silent: the watchdog stops the motor
        // 60 ms on.
        let mut k = 0;
        while fw.state() == DeviceState::Enabled && k < 200 {
            fw.tick().unwrap();
            k += 1;
        }
        assert_eq!(fw.state(), DeviceState::Fault);
        assert!((60..=62).contains(&k), "stopped after {k} ticks");
    }

    #[test]
    fn motor_stops_within_100_ms_of_the_last_heartbeat() {
        let mut fw = firmware();
        heartbeat(&mut fw);
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 1),
        )));
        let mut stopped_at = None;
        let mut fault_sent = false;
        for k in 0..200 {
            let frames = fw.tick().unwrap();
            fault_sent |= decode_all(&frames).iter().any(|m| {
                matches!(
                    m,
                    Message::Fault {
                        code: FaultCode::HostHeartbeatLost,
                        ..
                    }
                )
            });
            if stopped_at.is_none() && fw.tension() == 0.0 {
                stopped_at = Some(k);
            }
        }
        let k = stopped_at.expect("the motor stopped");
        assert!(k <= 100, "stopped after {k} ms");
        assert!(k as f64 * 1e-3 >= HEARTBEAT_TIMEOUT - 1e-9);
        assert!(fault_sent);
        assert_eq!(fw.state(), DeviceState::Fault);
        // Re-enabling needs a disable first (clears the fault), then enable.
        heartbeat(&mut fw);
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 2),
        )));
        assert_eq!(fw.state(), DeviceState::Fault);
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::disabled(3),
        )));
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(0.5, true, 4),
        )));
        assert_eq!(fw.state(), DeviceState::Enabled);
    }

    #[test]
    fn estop_works_in_every_state_and_limits_clamp() {
        let mut fw = firmware();
        fw.receive(&estop_frame(EstopSource::HostApi));
        assert_eq!(fw.state(), DeviceState::Estopped);
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::disabled(1),
        )));
        heartbeat(&mut fw);
        // 5 A asks for more than current_max (1.5 A) and tension_max (20 N).
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::current_from_a(5.0, true, 2),
        )));
        fw.tick().unwrap();
        // Clamped to 1.5 A → 30 N, then to the 20 N tension limit.
        assert!((fw.tension() - 20.0).abs() < 1e-12, "{}", fw.tension());
        fw.receive(&estop_frame(EstopSource::Dashboard));
        fw.tick().unwrap();
        assert_eq!(fw.state(), DeviceState::Estopped);
        assert_eq!(fw.tension(), 0.0);
    }

    #[test]
    fn bad_frames_are_counted_not_fatal() {
        let mut fw = firmware();
        fw.receive(&CanFrame::new(0x7FF, &[1, 2, 3]).unwrap());
        fw.receive(&CanFrame::new(0x200, &[1]).unwrap());
        assert_eq!(fw.ignored_frames, 2);
        assert!(fw.tick().is_ok());
    }
}
