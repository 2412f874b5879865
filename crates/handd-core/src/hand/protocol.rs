//! The hand's CAN wire protocol: typed messages, [`encode`] and [`decode`].
//!
//! Bytes in, values out: no I/O, no clock, no state. [`decode`] is total — it
//! never panics, whatever the frame — and reports anything it cannot accept
//! as a [`DecodeError`] a caller can act on. `api/hand.dbc` describes the
//! same frames for standard CAN tools; `scripts/dbc_check.py` proves the two
//! agree.
//!
//! # Bus
//!
//! Classic CAN at 1 Mbit/s, 11-bit identifiers only. Every multi-byte signal
//! is little-endian; signed values are two's complement. A frame must carry
//! exactly the DLC listed; reserved bits and bytes are sent as 0 and a frame
//! with any of them set is rejected (it is from another protocol version).
//!
//! # Messages
//!
//! | id | name | dir | rate | DLC | layout |
//! |---|---|---|---|---|---|
//! | 0x010 | ESTOP | host→hand | on event | 1 | source u8 |
//! | 0x080 | SYNC | hand→host | 1 kHz | 2 | counter u16 |
//! | 0x090 | FAULT | hand→host | on event | 4 | code u16, node u8, detail u8 |
//! | 0x100+f | SENSORS_F0..F3 | hand→host | 1 kHz | 8 | j0s0 u16, j0s1 u16, j1s0 u16, j1s1 u16 |
//! | 0x200 | ACTUATOR_CMD | host→hand | ≤ 100 Hz | 8 | mode u8, flags u8, setpoint i32, seq u8, reserved u8 |
//! | 0x210 | ACTUATOR_STATUS | hand→host | 100 Hz | 8 | position i16, current i16, temperature i8, faults u8, state u8, counter u8 |
//! | 0x700 | HAND_HEARTBEAT | hand→host | 10 Hz | 4 | state u8, fault_code u8, uptime u16 |
//! | 0x710 | HOST_HEARTBEAT | host→hand | 50 Hz | 1 | counter u8 |
//!
//! # Byte layout
//!
//! | message | byte 0 | 1 | 2 | 3 | 4 | 5 | 6 | 7 |
//! |---|---|---|---|---|---|---|---|---|
//! | ESTOP | source | | | | | | | |
//! | SYNC | counter lo | counter hi | | | | | | |
//! | FAULT | code lo | code hi | node | detail | | | | |
//! | SENSORS_Ff | j0s0 lo | j0s0 hi | j0s1 lo | j0s1 hi | j1s0 lo | j1s0 hi | j1s1 lo | j1s1 hi |
//! | ACTUATOR_CMD | mode | flags | setpoint b0 | b1 | b2 | setpoint b3 | seq | reserved = 0 |
//! | ACTUATOR_STATUS | position lo | position hi | current lo | current hi | temperature | faults | state | counter |
//! | HAND_HEARTBEAT | state | fault_code | uptime lo | uptime hi | | | | |
//! | HOST_HEARTBEAT | counter | | | | | | | |
//!
//! # Fields
//!
//! - ESTOP `source`: 0 host API, 1 dashboard, 2 stream client, 3 other.
//! - SYNC `counter` wraps at 65535 and marks one sample instant; the sensor
//!   frames of that sample follow it. A gap in the counter is a lost sample.
//! - SENSORS: 16-bit ADC counts of finger `f`'s hall sensors, joint 0 sensor
//!   0, joint 0 sensor 1, joint 1 sensor 0, joint 1 sensor 1. Volts =
//!   counts × 5 / 65535 ([`counts_to_volts`]).
//! - ACTUATOR_CMD `mode`: 0 disabled, 1 position, 2 current. `flags` bit 0
//!   enable, bits 1–7 reserved. `setpoint`: tendon travel in µm (position)
//!   or motor current in mA (current); ignored when disabled. `seq` counts
//!   commands (wraps).
//! - ACTUATOR_STATUS: `position` µm of tendon travel, `current` mA,
//!   `temperature` °C; `faults` bit 0 overcurrent, 1 overtemperature, 2
//!   position limit, 3 host heartbeat lost, 4 estop, bits 5–7 reserved;
//!   `state` 0 disabled, 1 enabled, 2 estopped, 3 fault; `counter` wraps.
//! - HAND_HEARTBEAT: `state` as above, `fault_code` as below, `uptime` s
//!   (wraps).
//! - HOST_HEARTBEAT `counter` wraps. The hand stops the motor when it lapses.
//!
//! Fault codes (FAULT `code`, HAND_HEARTBEAT `fault_code`): 0 none, 1 host
//! heartbeat lost, 2 overcurrent, 3 overtemperature, 4 position limit, 5
//! sensor node silent (`node` = finger), 6 ADC saturated (`node` = finger,
//! `detail` = sensor), 7 estop.
//!
//! # Units
//!
//! The wire carries integers (µm, mA, °C, counts); the message types keep
//! them as sent, and every physical field has an SI helper beside it
//! ([`ActuatorStatus::position_m`], [`ActuatorStatus::current_a`],
//! [`ActuatorCommand::position_from_m`], …). Temperature stays in °C.
//!
//! # Bus-load budget
//!
//! Worst case for classic CAN with standard ids: a frame of DLC bytes is
//! 44 + 8·DLC bits, bit stuffing adds up to ⌊(34 + 8·DLC − 1)/4⌋, and the
//! interframe space 3, so a DLC-8 frame takes 135 bits, DLC 4 95, DLC 2 75,
//! DLC 1 65.
//!
//! | message | frames/s | bits/frame | bit/s |
//! |---|---|---|---|
//! | SYNC | 1000 | 75 | 75 000 |
//! | SENSORS_F0..F3 | 4 × 1000 | 135 | 540 000 |
//! | ACTUATOR_CMD | 100 | 135 | 13 500 |
//! | ACTUATOR_STATUS | 100 | 135 | 13 500 |
//! | HAND_HEARTBEAT | 10 | 95 | 950 |
//! | HOST_HEARTBEAT | 50 | 65 | 3 250 |
//! | total | | | 646 200 |
//!
//! 646 200 bit/s is 64.6 % of 1 Mbit/s ([`bus_load_budget`]), under the
//! 70 % the bus may carry. ESTOP and FAULT are events outside the
//! periodic budget; the remaining 5.4 % below the limit leaves room for
//! about 380 of them per second.

use crate::bus::CanFrame;

/// ESTOP, host→hand, on event.
pub const ESTOP_ID: u32 = 0x010;
/// SYNC, hand→host, 1 kHz.
pub const SYNC_ID: u32 = 0x080;
/// FAULT, hand→host, on event.
pub const FAULT_ID: u32 = 0x090;
/// SENSORS_F0; finger `f` uses `SENSORS_ID + f`.
pub const SENSORS_ID: u32 = 0x100;
/// ACTUATOR_CMD, host→hand, at most 100 Hz.
pub const ACTUATOR_CMD_ID: u32 = 0x200;
/// ACTUATOR_STATUS, hand→host, 100 Hz.
pub const ACTUATOR_STATUS_ID: u32 = 0x210;
/// HAND_HEARTBEAT, hand→host, 10 Hz.
pub const HAND_HEARTBEAT_ID: u32 = 0x700;
/// HOST_HEARTBEAT, host→hand, 50 Hz.
pub const HOST_HEARTBEAT_ID: u32 = 0x710;

/// Fingers with a SENSORS frame.
pub const FINGERS: u8 = 4;
/// Bit rate of the bus, bit/s.
pub const BIT_RATE: f64 = 1_000_000.0;
/// Supply (full-scale) voltage of the sensor ADC, V.
pub const ADC_SUPPLY_V: f64 = 5.0;
/// Largest ADC count (16 bits).
pub const ADC_FULL_SCALE: u16 = u16::MAX;

/// Volts of a 16-bit ADC count, 0..65535 ↔ 0..`supply` V (as
/// `sim::hall::HallElectrical::to_volts` with 16 bits).
pub fn counts_to_volts(counts: u16, supply: f64) -> f64 {
    f64::from(counts) / f64::from(ADC_FULL_SCALE) * supply
}

/// One message of the protocol, with its fields as on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    Estop {
        source: EstopSource,
    },
    Sync {
        counter: u16,
    },
    Fault {
        code: FaultCode,
        /// The node the fault concerns (the finger for codes 5 and 6).
        node: u8,
        /// Code-specific detail (the sensor for code 6).
        detail: u8,
    },
    /// One sample of finger `finger` (0–3; [`encode`] of a larger index
    /// gives an id [`decode`] rejects).
    Sensors {
        finger: u8,
        /// j0s0, j0s1, j1s0, j1s1, ADC counts.
        counts: [u16; 4],
    },
    ActuatorCommand(ActuatorCommand),
    ActuatorStatus(ActuatorStatus),
    HandHeartbeat {
        state: DeviceState,
        fault_code: FaultCode,
        /// Time since the hand started, s (wraps).
        uptime_s: u16,
    },
    HostHeartbeat {
        counter: u8,
    },
}

/// Who asked for an emergency stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum EstopSource {
    HostApi = 0,
    Dashboard = 1,
    StreamClient = 2,
    Other = 3,
}

/// State of the actuator (ACTUATOR_STATUS, HAND_HEARTBEAT).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum DeviceState {
    Disabled = 0,
    Enabled = 1,
    Estopped = 2,
    Fault = 3,
}

/// Fault codes of FAULT and HAND_HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FaultCode {
    None = 0,
    HostHeartbeatLost = 1,
    Overcurrent = 2,
    Overtemperature = 3,
    PositionLimit = 4,
    /// `node` = finger.
    SensorNodeSilent = 5,
    /// `node` = finger, `detail` = sensor.
    AdcSaturated = 6,
    Estop = 7,
}

/// What an ACTUATOR_CMD asks for; the setpoint's unit depends on the mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Setpoint {
    /// Mode 0; the wire setpoint is 0 and ignored on receipt.
    Disabled,
    /// Mode 1: tendon travel, µm.
    PositionUm(i32),
    /// Mode 2: motor current, mA.
    CurrentMa(i32),
}

impl Setpoint {
    /// The wire `mode` byte.
    pub fn mode(&self) -> u8 {
        match self {
            Setpoint::Disabled => 0,
            Setpoint::PositionUm(_) => 1,
            Setpoint::CurrentMa(_) => 2,
        }
    }

    fn raw(&self) -> i32 {
        match *self {
            Setpoint::Disabled => 0,
            Setpoint::PositionUm(v) | Setpoint::CurrentMa(v) => v,
        }
    }
}

/// ACTUATOR_CMD (0x200).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ActuatorCommand {
    pub setpoint: Setpoint,
    /// `flags` bit 0.
    pub enable: bool,
    pub seq: u8,
}

impl ActuatorCommand {
    /// Mode 0: motor off.
    pub fn disabled(seq: u8) -> ActuatorCommand {
        ActuatorCommand {
            setpoint: Setpoint::Disabled,
            enable: false,
            seq,
        }
    }

    /// A position command of `metres` of tendon travel, rounded to 1 µm and
    /// saturated to the i32 range (NaN → 0).
    pub fn position_from_m(metres: f64, enable: bool, seq: u8) -> ActuatorCommand {
        ActuatorCommand {
            setpoint: Setpoint::PositionUm((metres * 1e6).round() as i32),
            enable,
            seq,
        }
    }

    /// A current command of `amperes`, rounded to 1 mA and saturated to the
    /// i32 range (NaN → 0).
    pub fn current_from_a(amperes: f64, enable: bool, seq: u8) -> ActuatorCommand {
        ActuatorCommand {
            setpoint: Setpoint::CurrentMa((amperes * 1e3).round() as i32),
            enable,
            seq,
        }
    }

    /// The position setpoint, m, when in position mode.
    pub fn setpoint_m(&self) -> Option<f64> {
        match self.setpoint {
            Setpoint::PositionUm(um) => Some(f64::from(um) * 1e-6),
            _ => None,
        }
    }

    /// The current setpoint, A, when in current mode.
    pub fn setpoint_a(&self) -> Option<f64> {
        match self.setpoint {
            Setpoint::CurrentMa(ma) => Some(f64::from(ma) * 1e-3),
            _ => None,
        }
    }
}

/// The fault bits of ACTUATOR_STATUS (bits 5–7 reserved).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ActuatorFaults(u8);

impl ActuatorFaults {
    pub const NONE: ActuatorFaults = ActuatorFaults(0);
    pub const OVERCURRENT: ActuatorFaults = ActuatorFaults(1 << 0);
    pub const OVERTEMPERATURE: ActuatorFaults = ActuatorFaults(1 << 1);
    pub const POSITION_LIMIT: ActuatorFaults = ActuatorFaults(1 << 2);
    pub const HOST_HEARTBEAT_LOST: ActuatorFaults = ActuatorFaults(1 << 3);
    pub const ESTOP: ActuatorFaults = ActuatorFaults(1 << 4);
    /// Every defined bit.
    pub const ALL: ActuatorFaults = ActuatorFaults(0x1F);

    /// The faults of a wire byte, or `None` if a reserved bit is set.
    pub fn from_bits(bits: u8) -> Option<ActuatorFaults> {
        (bits & !Self::ALL.0 == 0).then_some(ActuatorFaults(bits))
    }

    pub fn bits(&self) -> u8 {
        self.0
    }

    pub fn contains(&self, other: ActuatorFaults) -> bool {
        self.0 & other.0 == other.0
    }

    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }
}

impl std::ops::BitOr for ActuatorFaults {
    type Output = ActuatorFaults;
    fn bitor(self, rhs: ActuatorFaults) -> ActuatorFaults {
        ActuatorFaults(self.0 | rhs.0)
    }
}

/// ACTUATOR_STATUS (0x210), fields as on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ActuatorStatus {
    /// Tendon travel, µm.
    pub position_um: i16,
    /// Motor current, mA.
    pub current_ma: i16,
    /// Motor temperature, °C.
    pub temperature: i8,
    pub faults: ActuatorFaults,
    pub state: DeviceState,
    pub counter: u8,
}

impl ActuatorStatus {
    /// Tendon travel, m.
    pub fn position_m(&self) -> f64 {
        f64::from(self.position_um) * 1e-6
    }

    /// Motor current, A.
    pub fn current_a(&self) -> f64 {
        f64::from(self.current_ma) * 1e-3
    }

    /// Motor temperature, °C.
    pub fn temperature_c(&self) -> f64 {
        f64::from(self.temperature)
    }
}

/// A frame [`decode`] does not accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("error frame (class {class:#x})")]
    ErrorFrame { class: u32 },
    #[error("extended identifier {id:#x}; the hand uses 11-bit ids only")]
    ExtendedId { id: u32 },
    #[error("unknown identifier {id:#05x}")]
    UnknownId { id: u32 },
    #[error("frame {id:#05x}: {got} data bytes, expected {expected}")]
    BadLength { id: u32, expected: u8, got: u8 },
    #[error("frame {id:#05x}: {field} = {value} is not a valid value")]
    BadValue {
        id: u32,
        field: &'static str,
        value: u32,
    },
}

impl Message {
    /// The CAN identifier this message is sent with.
    pub fn id(&self) -> u32 {
        match self {
            Message::Estop { .. } => ESTOP_ID,
            Message::Sync { .. } => SYNC_ID,
            Message::Fault { .. } => FAULT_ID,
            Message::Sensors { finger, .. } => SENSORS_ID + u32::from(*finger),
            Message::ActuatorCommand(_) => ACTUATOR_CMD_ID,
            Message::ActuatorStatus(_) => ACTUATOR_STATUS_ID,
            Message::HandHeartbeat { .. } => HAND_HEARTBEAT_ID,
            Message::HostHeartbeat { .. } => HOST_HEARTBEAT_ID,
        }
    }
}

/// The frame of a message.
pub fn encode(message: &Message) -> CanFrame {
    let mut b = [0u8; 8];
    let len = match *message {
        Message::Estop { source } => {
            b[0] = source as u8;
            1
        }
        Message::Sync { counter } => {
            b[..2].copy_from_slice(&counter.to_le_bytes());
            2
        }
        Message::Fault { code, node, detail } => {
            b[..2].copy_from_slice(&u16::from(code as u8).to_le_bytes());
            b[2] = node;
            b[3] = detail;
            4
        }
        Message::Sensors { counts, .. } => {
            for (chunk, c) in b.chunks_exact_mut(2).zip(counts) {
                chunk.copy_from_slice(&c.to_le_bytes());
            }
            8
        }
        Message::ActuatorCommand(c) => {
            b[0] = c.setpoint.mode();
            b[1] = u8::from(c.enable);
            b[2..6].copy_from_slice(&c.setpoint.raw().to_le_bytes());
            b[6] = c.seq;
            8
        }
        Message::ActuatorStatus(s) => {
            b[..2].copy_from_slice(&s.position_um.to_le_bytes());
            b[2..4].copy_from_slice(&s.current_ma.to_le_bytes());
            b[4] = s.temperature.to_le_bytes()[0];
            b[5] = s.faults.bits();
            b[6] = s.state as u8;
            b[7] = s.counter;
            8
        }
        Message::HandHeartbeat {
            state,
            fault_code,
            uptime_s,
        } => {
            b[0] = state as u8;
            b[1] = fault_code as u8;
            b[2..4].copy_from_slice(&uptime_s.to_le_bytes());
            4
        }
        Message::HostHeartbeat { counter } => {
            b[0] = counter;
            1
        }
    };
    // Every id above is at most 0x100 + 255 < 0x7FF and every length ≤ 8.
    CanFrame::new(message.id(), &b[..len]).expect("protocol ids are 11-bit, DLC ≤ 8")
}

/// The message of a frame; never panics.
pub fn decode(frame: &CanFrame) -> Result<Message, DecodeError> {
    let id = frame.id();
    if frame.is_error() {
        return Err(DecodeError::ErrorFrame { class: id });
    }
    if frame.is_extended() {
        return Err(DecodeError::ExtendedId { id });
    }
    let d = frame.data();
    let want = expected_len(id).ok_or(DecodeError::UnknownId { id })?;
    if d.len() != usize::from(want) {
        return Err(DecodeError::BadLength {
            id,
            expected: want,
            got: d.len() as u8,
        });
    }
    let u16_at = |i: usize| u16::from_le_bytes([d[i], d[i + 1]]);
    let bad = |field: &'static str, value: u32| DecodeError::BadValue { id, field, value };
    let message = match id {
        ESTOP_ID => Message::Estop {
            source: estop_source(d[0]).ok_or(bad("source", d[0].into()))?,
        },
        SYNC_ID => Message::Sync { counter: u16_at(0) },
        FAULT_ID => {
            let code = u16_at(0);
            Message::Fault {
                code: u8::try_from(code)
                    .ok()
                    .and_then(fault_code)
                    .ok_or(bad("code", code.into()))?,
                node: d[2],
                detail: d[3],
            }
        }
        ACTUATOR_CMD_ID => Message::ActuatorCommand(decode_command(d, bad)?),
        ACTUATOR_STATUS_ID => Message::ActuatorStatus(ActuatorStatus {
            position_um: u16_at(0) as i16,
            current_ma: u16_at(2) as i16,
            temperature: d[4] as i8,
            faults: ActuatorFaults::from_bits(d[5]).ok_or(bad("faults", d[5].into()))?,
            state: device_state(d[6]).ok_or(bad("state", d[6].into()))?,
            counter: d[7],
        }),
        HAND_HEARTBEAT_ID => Message::HandHeartbeat {
            state: device_state(d[0]).ok_or(bad("state", d[0].into()))?,
            fault_code: fault_code(d[1]).ok_or(bad("fault_code", d[1].into()))?,
            uptime_s: u16_at(2),
        },
        HOST_HEARTBEAT_ID => Message::HostHeartbeat { counter: d[0] },
        _ => Message::Sensors {
            // expected_len admitted only SENSORS ids here.
            finger: (id - SENSORS_ID) as u8,
            counts: [u16_at(0), u16_at(2), u16_at(4), u16_at(6)],
        },
    };
    Ok(message)
}

fn decode_command(
    d: &[u8],
    bad: impl Fn(&'static str, u32) -> DecodeError,
) -> Result<ActuatorCommand, DecodeError> {
    if d[1] & !1 != 0 {
        return Err(bad("flags", d[1].into()));
    }
    if d[7] != 0 {
        return Err(bad("reserved", d[7].into()));
    }
    let raw = i32::from_le_bytes([d[2], d[3], d[4], d[5]]);
    let setpoint = match d[0] {
        0 => Setpoint::Disabled,
        1 => Setpoint::PositionUm(raw),
        2 => Setpoint::CurrentMa(raw),
        m => return Err(bad("mode", m.into())),
    };
    Ok(ActuatorCommand {
        setpoint,
        enable: d[1] & 1 == 1,
        seq: d[6],
    })
}

/// The DLC of a known id, `None` for ids outside the protocol.
fn expected_len(id: u32) -> Option<u8> {
    match id {
        ESTOP_ID | HOST_HEARTBEAT_ID => Some(1),
        SYNC_ID => Some(2),
        FAULT_ID | HAND_HEARTBEAT_ID => Some(4),
        ACTUATOR_CMD_ID | ACTUATOR_STATUS_ID => Some(8),
        _ if (SENSORS_ID..SENSORS_ID + u32::from(FINGERS)).contains(&id) => Some(8),
        _ => None,
    }
}

fn estop_source(v: u8) -> Option<EstopSource> {
    use EstopSource::*;
    [HostApi, Dashboard, StreamClient, Other]
        .get(usize::from(v))
        .copied()
}

fn device_state(v: u8) -> Option<DeviceState> {
    use DeviceState::*;
    [Disabled, Enabled, Estopped, Fault]
        .get(usize::from(v))
        .copied()
}

fn fault_code(v: u8) -> Option<FaultCode> {
    use FaultCode::*;
    [
        None,
        HostHeartbeatLost,
        Overcurrent,
        Overtemperature,
        PositionLimit,
        SensorNodeSilent,
        AdcSaturated,
        Estop,
    ]
    .get(usize::from(v))
    .copied()
}

/// Worst-case bits on the wire of one standard-id classic CAN frame of
/// `dlc` data bytes: 44 + 8·DLC frame bits, up to ⌊(34 + 8·DLC − 1)/4⌋
/// stuff bits, and 3 bits of interframe space.
pub fn frame_bits_worst_case(dlc: u8) -> u32 {
    let payload = 8 * u32::from(dlc);
    44 + payload + (34 + payload - 1) / 4 + 3
}

/// The periodic traffic of the protocol: (name, frames per second, DLC).
/// ESTOP and FAULT are events and not part of it.
pub const PERIODIC_TRAFFIC: [(&str, f64, u8); 6] = [
    ("SYNC", 1000.0, 2),
    ("SENSORS_F0..F3", 4.0 * 1000.0, 8),
    ("ACTUATOR_CMD", 100.0, 8),
    ("ACTUATOR_STATUS", 100.0, 8),
    ("HAND_HEARTBEAT", 10.0, 4),
    ("HOST_HEARTBEAT", 50.0, 1),
];

/// Worst-case load of the periodic traffic as a fraction of 1 Mbit/s.
pub fn bus_load_budget() -> f64 {
    PERIODIC_TRAFFIC
        .iter()
        .map(|&(_, rate, dlc)| rate * f64::from(frame_bits_worst_case(dlc)))
        .sum::<f64>()
        / BIT_RATE
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame(id: u32, data: &[u8]) -> CanFrame {
        CanFrame::new(id, data).unwrap()
    }

    fn status() -> ActuatorStatus {
        ActuatorStatus {
            position_um: -2,
            current_ma: 300,
            temperature: -5,
            faults: ActuatorFaults::OVERCURRENT | ActuatorFaults::ESTOP,
            state: DeviceState::Fault,
            counter: 0x80,
        }
    }

    /// Each message against bytes worked out by hand from the layout table.
    fn worked_examples() -> Vec<(Message, u32, Vec<u8>)> {
        vec![
            (
                Message::Estop {
                    source: EstopSource::Dashboard,
                },
                0x010,
                vec![0x01],
            ),
            (Message::Sync { counter: 0x1234 }, 0x080, vec![0x34, 0x12]),
            (
                Message::Fault {
                    code: FaultCode::AdcSaturated,
                    node: 2,
                    detail: 3,
                },
                0x090,
                vec![0x06, 0x00, 0x02, 0x03],
            ),
            (
                Message::Sensors {
                    finger: 2,
                    counts: [1, 0x1234, 65535, 0],
                },
                0x102,
                vec![0x01, 0x00, 0x34, 0x12, 0xFF, 0xFF, 0x00, 0x00],
            ),
            (
                Message::ActuatorCommand(ActuatorCommand {
                    setpoint: Setpoint::PositionUm(-1000),
                    enable: true,
                    seq: 7,
                }),
                0x200,
                vec![0x01, 0x01, 0x18, 0xFC, 0xFF, 0xFF, 0x07, 0x00],
            ),
            (
                Message::ActuatorCommand(ActuatorCommand {
                    setpoint: Setpoint::CurrentMa(1500),
                    enable: false,
                    seq: 255,
                }),
                0x200,
                vec![0x02, 0x00, 0xDC, 0x05, 0x00, 0x00, 0xFF, 0x00],
            ),
            (
                Message::ActuatorCommand(ActuatorCommand::disabled(3)),
                0x200,
                vec![0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x03, 0x00],
            ),
            (
                Message::ActuatorStatus(status()),
                0x210,
                vec![0xFE, 0xFF, 0x2C, 0x01, 0xFB, 0x11, 0x03, 0x80],
            ),
            (
                Message::HandHeartbeat {
                    state: DeviceState::Enabled,
                    fault_code: FaultCode::Overtemperature,
                    uptime_s: 0x0102,
                },
                0x700,
                vec![0x01, 0x03, 0x02, 0x01],
            ),
            (Message::HostHeartbeat { counter: 0xAB }, 0x710, vec![0xAB]),
        ]
    }

    #[test]
    fn hand_worked_byte_layouts() {
        for (m, id, data) in worked_examples() {
            let f = encode(&m);
            assert_eq!((f.id(), f.data()), (id, &data[..]), "{m:?}");
            assert!(!f.is_extended() && !f.is_error());
            assert_eq!(decode(&frame(id, &data)), Ok(m));
        }
    }

    #[test]
    fn si_helpers() {
        let s = status();
        assert_eq!(s.position_m(), -2e-6);
        assert_eq!(s.current_a(), 0.3);
        assert_eq!(s.temperature_c(), -5.0);
        let p = ActuatorCommand::position_from_m(0.0123456, true, 1);
        assert_eq!(p.setpoint, Setpoint::PositionUm(12346));
        assert!((p.setpoint_m().unwrap() - 0.012346).abs() < 1e-15);
        assert_eq!(p.setpoint_a(), None);
        let c = ActuatorCommand::current_from_a(-1.2345, true, 1);
        assert_eq!(c.setpoint, Setpoint::CurrentMa(-1235));
        assert_eq!(c.setpoint_a(), Some(-1.235));
        assert_eq!(c.setpoint_m(), None);
        let sat = ActuatorCommand::position_from_m(1e9, true, 0);
        assert_eq!(sat.setpoint, Setpoint::PositionUm(i32::MAX));
        let nan = ActuatorCommand::current_from_a(f64::NAN, true, 0);
        assert_eq!(nan.setpoint, Setpoint::CurrentMa(0));
    }

    #[test]
    fn counts_to_volts_matches_the_simulated_adc() {
        let e = crate::sim::hall::HallElectrical::default();
        assert_eq!(counts_to_volts(0, ADC_SUPPLY_V), 0.0);
        assert_eq!(counts_to_volts(65535, ADC_SUPPLY_V), 5.0);
        for c in [1u16, 1000, 32768, 65534] {
            assert_eq!(counts_to_volts(c, e.supply), e.to_volts(c));
        }
    }

    #[test]
    fn bus_load_budget_matches_the_hand_computed_figure() {
        assert_eq!([1, 2, 4, 8].map(frame_bits_worst_case), [65, 75, 95, 135]);
        // 1000·75 + 4000·135 + 100·135 + 100·135 + 10·95 + 50·65 bit/s.
        let by_hand = (75_000 + 540_000 + 13_500 + 13_500 + 950 + 3_250) as f64 / 1e6;
        assert!((bus_load_budget() - by_hand).abs() < 1e-12);
        assert!((bus_load_budget() - 0.6462).abs() < 1e-12);
        assert!(bus_load_budget() <= 0.70);
    }

    #[test]
    fn rejects_bad_lengths() {
        let cases = [
            (0x010, 1),
            (0x080, 2),
            (0x090, 4),
            (0x103, 8),
            (0x200, 8),
            (0x210, 8),
            (0x700, 4),
            (0x710, 1),
        ];
        for (id, want) in cases {
            for got in (0..=8u8).filter(|&n| n != want) {
                assert_eq!(
                    decode(&frame(id, &vec![0; usize::from(got)])),
                    Err(DecodeError::BadLength {
                        id,
                        expected: want,
                        got
                    })
                );
            }
        }
    }

    #[test]
    fn rejects_unknown_extended_and_error_frames() {
        for id in [0x000, 0x011, 0x0FF, 0x104, 0x1FF, 0x201, 0x7FF] {
            assert_eq!(
                decode(&frame(id, &[0; 8])),
                Err(DecodeError::UnknownId { id })
            );
        }
        let ext = CanFrame::new_extended(0x100, &[0; 8]).unwrap();
        assert_eq!(decode(&ext), Err(DecodeError::ExtendedId { id: 0x100 }));
        let err = CanFrame::error(0x040, &[0; 8]).unwrap();
        assert_eq!(decode(&err), Err(DecodeError::ErrorFrame { class: 0x040 }));
        // A finger index without a SENSORS frame encodes to an id decode rejects.
        let f = encode(&Message::Sensors {
            finger: 4,
            counts: [0; 4],
        });
        assert_eq!(decode(&f), Err(DecodeError::UnknownId { id: 0x104 }));
    }

    #[test]
    fn rejects_bad_values() {
        let bad = |id, field, value| Err(DecodeError::BadValue { id, field, value });
        assert_eq!(decode(&frame(0x010, &[4])), bad(0x010, "source", 4));
        assert_eq!(decode(&frame(0x090, &[8, 0, 0, 0])), bad(0x090, "code", 8));
        assert_eq!(
            decode(&frame(0x090, &[1, 1, 0, 0])),
            bad(0x090, "code", 0x101)
        );
        let cmd = |b: [u8; 8]| decode(&frame(0x200, &b));
        assert_eq!(cmd([3, 0, 0, 0, 0, 0, 0, 0]), bad(0x200, "mode", 3));
        assert_eq!(cmd([1, 2, 0, 0, 0, 0, 0, 0]), bad(0x200, "flags", 2));
        assert_eq!(cmd([1, 1, 0, 0, 0, 0, 0, 9]), bad(0x200, "reserved", 9));
        let st = |faults, state| decode(&frame(0x210, &[0, 0, 0, 0, 0, faults, state, 0]));
        assert_eq!(st(0x20, 0), bad(0x210, "faults", 0x20));
        assert_eq!(st(0, 4), bad(0x210, "state", 4));
        let hb = |b: [u8; 4]| decode(&frame(0x700, &b));
        assert_eq!(hb([4, 0, 0, 0]), bad(0x700, "state", 4));
        assert_eq!(hb([0, 8, 0, 0]), bad(0x700, "fault_code", 8));
    }

    #[test]
    fn disabled_command_ignores_its_setpoint() {
        let m = decode(&frame(0x200, &[0, 0, 1, 2, 3, 4, 9, 0])).unwrap();
        assert_eq!(m, Message::ActuatorCommand(ActuatorCommand::disabled(9)));
    }

    fn any_message() -> impl Strategy<Value = Message> {
        let source = (0u8..4).prop_map(|v| estop_source(v).unwrap());
        let state = || (0u8..4).prop_map(|v| device_state(v).unwrap());
        let code = || (0u8..8).prop_map(|v| fault_code(v).unwrap());
        let setpoint = prop_oneof![
            Just(Setpoint::Disabled),
            any::<i32>().prop_map(Setpoint::PositionUm),
            any::<i32>().prop_map(Setpoint::CurrentMa),
        ];
        let command = (setpoint, any::<bool>(), any::<u8>()).prop_map(|(setpoint, enable, seq)| {
            Message::ActuatorCommand(ActuatorCommand {
                setpoint,
                enable,
                seq,
            })
        });
        let status = (
            any::<i16>(),
            any::<i16>(),
            any::<i8>(),
            0u8..32,
            state(),
            any::<u8>(),
        )
            .prop_map(|(p, c, t, f, state, counter)| {
                Message::ActuatorStatus(ActuatorStatus {
                    position_um: p,
                    current_ma: c,
                    temperature: t,
                    faults: ActuatorFaults::from_bits(f).unwrap(),
                    state,
                    counter,
                })
            });
        prop_oneof![
            source.prop_map(|source| Message::Estop { source }),
            any::<u16>().prop_map(|counter| Message::Sync { counter }),
            (code(), any::<u8>(), any::<u8>()).prop_map(|(code, node, detail)| Message::Fault {
                code,
                node,
                detail
            }),
            (0..FINGERS, any::<[u16; 4]>())
                .prop_map(|(finger, counts)| Message::Sensors { finger, counts }),
            command,
            status,
            (state(), code(), any::<u16>()).prop_map(|(state, fault_code, uptime_s)| {
                Message::HandHeartbeat {
                    state,
                    fault_code,
                    uptime_s,
                }
            }),
            any::<u8>().prop_map(|counter| Message::HostHeartbeat { counter }),
        ]
    }

    /// Ids near and on the protocol's, and anywhere in the 11-bit range.
    fn any_id() -> impl Strategy<Value = u32> {
        prop_oneof![
            prop::sample::select(vec![
                0x010, 0x080, 0x090, 0x100, 0x101, 0x102, 0x103, 0x104, 0x200, 0x210, 0x700, 0x710
            ]),
            0u32..=0x7FF,
        ]
    }

    proptest! {
        #[test]
        fn encode_then_decode_is_identity(m in any_message()) {
            let f = encode(&m);
            prop_assert_eq!(f.id(), m.id());
            prop_assert_eq!(decode(&f), Ok(m));
        }

        #[test]
        fn decode_never_panics_and_accepted_frames_reencode(
            id in any_id(),
            data in prop::collection::vec(any::<u8>(), 0..=8),
            kind in 0u8..3,
        ) {
            let f = match kind {
                0 => CanFrame::new(id, &data).unwrap(),
                1 => CanFrame::new_extended(id, &data).unwrap(),
                _ => CanFrame::error(id, &data).unwrap(),
            };
            if let Ok(m) = decode(&f) {
                prop_assert_eq!(kind, 0);
                prop_assert_eq!(decode(&encode(&m)), Ok(m));
                let ignored = matches!(
                    m,
                    Message::ActuatorCommand(ActuatorCommand { setpoint: Setpoint::Disabled, .. })
                );
                if !ignored {
                    prop_assert_eq!(encode(&m), f);
                }
            }
        }
    }
}
