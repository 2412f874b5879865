//! The hand's status, typed: the body of `GET /v1/hand`, the answer of
//! enable, disable, estop and recover (over HTTP and the stream's
//! `command`), and the stream's `status` topic.

use serde::Serialize;

use crate::estimation::geometry::Pose;
use crate::hand::device::{BusHealth, NodeHealth, fault_names};
use crate::pipeline::ContactState;
use crate::state::State;
use crate::store::{StoreError, on_blocking_thread};

/// The sensor rate the hand runs at, Hz.
const SAMPLE_RATE_HZ: f64 = 1000.0;

/// The whole status (`Hand` in `openapi.yaml`).
#[derive(Debug, Clone, Serialize)]
pub struct HandStatus {
    /// `estopped`, `fault`, or the hand's own state (`disabled`, `enabled`,
    /// …); `unknown` before it has said.
    pub state: String,
    /// The hand's fault, if it reports one.
    pub fault: Option<String>,
    /// Whether the host has the motor enabled.
    pub enabled: bool,
    /// `sim`, `can` or `replay`.
    pub source: &'static str,
    pub bus: BusStatus,
    pub fingers: Vec<FingerStatus>,
    pub actuator: Option<ActuatorStatus>,
    /// The hand's pose in the world.
    pub hand_pose: Pose,
    /// How old the pose is, s: 0 with the simulated arm, `None` before a
    /// real arm has sent one.
    pub hand_pose_age_s: Option<f64>,
    pub sample_rate_hz: f64,
}

/// The bus's counters: the device view's, then the link's.
#[derive(Debug, Clone, Serialize)]
pub struct BusStatus {
    #[serde(flatten)]
    pub health: BusHealth,
    pub bus_off_events: u64,
    /// The interface's failure, while it lasts.
    pub error: Option<String>,
    /// A replayed log has ended.
    pub ended: bool,
}

/// One finger's node and estimates.
#[derive(Debug, Clone, Serialize)]
pub struct FingerStatus {
    pub index: usize,
    pub name: String,
    /// The node's link state.
    #[serde(flatten)]
    pub node: NodeHealth,
    /// The active calibration's id per joint, `None` where uncalibrated.
    pub calibrations: Vec<Option<i64>>,
    /// Whether the newest estimate is in contact.
    pub contact: bool,
    /// Sensors that do not move while their joint's other sensor does.
    pub stuck_sensors: Vec<usize>,
}

/// The tendon actuator's last report, in SI units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActuatorStatus {
    /// Tendon travel, m.
    pub position: f64,
    /// Motor current, A.
    pub current: f64,
    /// Motor temperature, °C.
    pub temperature: f64,
    pub state: String,
    pub faults: Vec<&'static str>,
}

/// The status now (reads the active calibrations on a blocking thread).
pub async fn hand_status(s: &State) -> Result<HandStatus, StoreError> {
    let active = on_blocking_thread(&s.store, |st| st.active_calibrations()).await?;
    let snap = s.link.snapshot();
    let model = s.model();
    let latest = s.link.latest();
    let (pose_t, pose) = *s.link.live.pose.borrow();
    let fingers = model
        .fingers
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let node = snap.device.nodes.get(i).cloned().unwrap_or_default();
            let calibrations = (0..f.links.len())
                .map(|j| {
                    active
                        .iter()
                        .find(|c| c.finger == i && c.joint == j)
                        .map(|c| c.id)
                })
                .collect();
            let newest = latest.get(i).and_then(Option::as_ref);
            FingerStatus {
                index: i,
                name: f.name.clone(),
                node,
                calibrations,
                contact: newest.is_some_and(|e| e.contact == ContactState::Contact),
                stuck_sensors: newest.map_or_else(Vec::new, |e| e.quality.stuck_sensors.clone()),
            }
        })
        .collect();
    let state = if snap.host.estopped {
        "estopped".to_string()
    } else if snap.device.actuator_fault.is_some() {
        "fault".to_string()
    } else {
        snap.device
            .hand_state
            .clone()
            .unwrap_or_else(|| "unknown".to_string())
    };
    let actuator = snap.actuator.map(|a| ActuatorStatus {
        position: f64::from(a.position_um) * 1e-6,
        current: f64::from(a.current_ma) * 1e-3,
        temperature: f64::from(a.temperature),
        state: format!("{:?}", a.state).to_lowercase(),
        faults: fault_names(a.faults),
    });
    let hand_pose_age_s = if s.rig.sim.is_some() {
        Some(0.0)
    } else {
        (pose_t > 0.0).then(|| (s.link.live.now() - pose_t).max(0.0))
    };
    Ok(HandStatus {
        state,
        fault: snap.device.hand_fault.clone(),
        enabled: snap.host.enabled,
        source: s.config.source.name(),
        bus: BusStatus {
            health: snap.device.bus.clone(),
            bus_off_events: snap.bus_off_events,
            error: snap.bus_error.clone(),
            ended: snap.ended,
        },
        fingers,
        actuator,
        hand_pose: Pose::from_isometry(&pose),
        hand_pose_age_s,
        sample_rate_hz: SAMPLE_RATE_HZ,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(v: &serde_json::Value) -> Vec<&str> {
        v.as_object()
            .map(|m| m.keys().map(String::as_str).collect())
            .unwrap_or_default()
    }

    #[test]
    fn the_bus_keys_come_in_their_order() {
        let bus = BusStatus {
            health: BusHealth::default(),
            bus_off_events: 0,
            error: None,
            ended: false,
        };
        let v = serde_json::to_value(bus).expect("serialises");
        assert_eq!(
            keys(&v),
            [
                "frames",
                "error_frames",
                "undecodable",
                "unknown_id",
                "sync_gaps",
                "silent",
                "silent_events",
                "recoveries",
                "bus_off_events",
                "error",
                "ended",
            ]
        );
        assert_eq!(v["error"], serde_json::Value::Null);
    }

    #[test]
    fn the_finger_keys_come_in_their_order() {
        let finger = FingerStatus {
            index: 1,
            name: "index".into(),
            node: NodeHealth::default(),
            calibrations: vec![Some(3), None],
            contact: false,
            stuck_sensors: vec![],
        };
        let v = serde_json::to_value(finger).expect("serialises");
        assert_eq!(
            keys(&v),
            [
                "index",
                "name",
                "link_health",
                "frames",
                "gaps",
                "stale",
                "stale_events",
                "calibrations",
                "contact",
                "stuck_sensors",
            ]
        );
        assert_eq!(v["calibrations"], serde_json::json!([3, null]));
    }
}
