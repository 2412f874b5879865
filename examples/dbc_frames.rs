//! Prints the frames of a short simulated run, and one of every other
//! message, with the values handd decodes from them, for the DBC agreement
//! check: `cargo run -q --example dbc_frames | python scripts/dbc_check.py -`.
//!
//! The default simulated hand (default model and scene) runs 200 steps
//! (0.2 s at 1 kHz) with a calibration excitation on finger 0, its sync pull
//! moved into the run so the counts move. Each step gives a SYNC (counter =
//! step index) and a SENSORS frame per finger with a sample; then come
//! ESTOP, FAULT, ACTUATOR_CMD (position, current, disabled),
//! ACTUATOR_STATUS and both heartbeats with non-trivial values.
//!
//! One JSON object per line: `{"id": <int>, "data": "<hex>", "decoded":
//! {<DBC signal name>: <value>}}`, values in the DBC's units (SI, counts,
//! °C, raw enum numbers), computed from [`decode`] and the SI helpers of
//! `handd::hand::protocol`.

use std::io::{BufWriter, Write};

use anyhow::Context;
use handd::estimation::model::HandModel;
use handd::hand::protocol::{
    ActuatorCommand, ActuatorFaults, ActuatorStatus, DeviceState, EstopSource, FaultCode, Message,
    decode, encode,
};
use handd::sim::excitation::Excitation;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::scene::Scene;
use nalgebra::Vector3;
use serde_json::{Map, Value, json};

const STEPS: u64 = 200;

fn main() -> anyhow::Result<()> {
    let config = SimConfig::default();
    let mut sim = SimHand::new(HandModel::default_sdm(), Scene::default_scene(), config);
    let mut pull =
        Excitation::calibration(1, Vector3::new(0.0, 0.0, -0.3), [0.08, 0.15, 0.08], 0.2);
    pull.pulse_at = 0.03;
    pull.random_from = 0.0;
    sim.set_excitation(0, Some(pull));

    let mut messages = Vec::new();
    for index in 0..STEPS {
        let step = sim.step().context("simulator step")?;
        messages.push(Message::Sync {
            counter: index as u16,
        });
        for (finger, counts) in step.counts.iter().enumerate() {
            if let Some(c) = counts {
                let counts: [u16; 4] = c[..]
                    .try_into()
                    .context("a finger of the default model has 4 sensors")?;
                messages.push(Message::Sensors {
                    finger: finger as u8,
                    counts,
                });
            }
        }
    }
    messages.extend(one_of_each_other());

    let mut out = BufWriter::new(std::io::stdout().lock());
    for m in &messages {
        let frame = encode(m);
        let decoded = decode(&frame).with_context(|| format!("decoding {frame}"))?;
        let signals: Map<String, Value> = signals(&decoded)
            .into_iter()
            .map(|(name, v)| (name.to_string(), json!(v)))
            .collect();
        let data: String = frame.data().iter().map(|b| format!("{b:02x}")).collect();
        let line = json!({"id": frame.id(), "data": data, "decoded": signals});
        writeln!(out, "{line}")?;
    }
    out.flush()?;
    Ok(())
}

fn one_of_each_other() -> Vec<Message> {
    vec![
        Message::Estop {
            source: EstopSource::StreamClient,
        },
        Message::Fault {
            code: FaultCode::AdcSaturated,
            node: 2,
            detail: 1,
        },
        Message::ActuatorCommand(ActuatorCommand::position_from_m(0.012_345, true, 42)),
        Message::ActuatorCommand(ActuatorCommand::current_from_a(-0.75, true, 43)),
        Message::ActuatorCommand(ActuatorCommand::disabled(44)),
        Message::ActuatorStatus(ActuatorStatus {
            position_um: -12_345,
            current_ma: 1_234,
            temperature: -7,
            faults: ActuatorFaults::OVERCURRENT | ActuatorFaults::HOST_HEARTBEAT_LOST,
            state: DeviceState::Fault,
            counter: 200,
        }),
        Message::HandHeartbeat {
            state: DeviceState::Estopped,
            fault_code: FaultCode::Estop,
            uptime_s: 3600,
        },
        Message::HostHeartbeat { counter: 250 },
    ]
}

/// The DBC signals of a message with handd's values, in the DBC's units.
fn signals(m: &Message) -> Vec<(&'static str, f64)> {
    match *m {
        Message::Estop { source } => vec![("source", f64::from(source as u8))],
        Message::Sync { counter } => vec![("counter", f64::from(counter))],
        Message::Fault { code, node, detail } => vec![
            ("code", f64::from(code as u8)),
            ("node", f64::from(node)),
            ("detail", f64::from(detail)),
        ],
        Message::Sensors { counts, .. } => {
            let names = [
                "joint0_sensor0",
                "joint0_sensor1",
                "joint1_sensor0",
                "joint1_sensor1",
            ];
            names.into_iter().zip(counts.map(f64::from)).collect()
        }
        Message::ActuatorCommand(c) => {
            let mut s = vec![
                ("mode", f64::from(c.setpoint.mode())),
                ("enable", f64::from(u8::from(c.enable))),
                ("seq", f64::from(c.seq)),
            ];
            s.extend(c.setpoint_m().map(|v| ("setpoint_position", v)));
            s.extend(c.setpoint_a().map(|v| ("setpoint_current", v)));
            s
        }
        Message::ActuatorStatus(s) => {
            let bit = |f: ActuatorFaults| f64::from(u8::from(s.faults.contains(f)));
            vec![
                ("position", s.position_m()),
                ("current", s.current_a()),
                ("temperature", s.temperature_c()),
                ("fault_overcurrent", bit(ActuatorFaults::OVERCURRENT)),
                (
                    "fault_overtemperature",
                    bit(ActuatorFaults::OVERTEMPERATURE),
                ),
                ("fault_position_limit", bit(ActuatorFaults::POSITION_LIMIT)),
                (
                    "fault_host_heartbeat_lost",
                    bit(ActuatorFaults::HOST_HEARTBEAT_LOST),
                ),
                ("fault_estop", bit(ActuatorFaults::ESTOP)),
                ("state", f64::from(s.state as u8)),
                ("counter", f64::from(s.counter)),
            ]
        }
        Message::HandHeartbeat {
            state,
            fault_code,
            uptime_s,
        } => vec![
            ("state", f64::from(state as u8)),
            ("fault_code", f64::from(fault_code as u8)),
            ("uptime", f64::from(uptime_s)),
        ],
        Message::HostHeartbeat { counter } => vec![("counter", f64::from(counter))],
    }
}
