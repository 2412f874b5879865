//! `POST /v1/sim/faults`: inject a fault into the simulated hand, to see
//! (and test) how the daemon and its clients live through it. Simulation
//! only (409 `sim_only` on a real or replayed bus).
//!
//! Faults start at once and last `duration_s` (at most 10 s) on the hand's
//! own clock:
//! - `silent`: one finger's sensor node sends nothing (the daemon reports
//!   it stale within 50 ms, and recovered when it returns);
//! - `bus_off`: the hand is off the bus: it sends nothing at all (the bus
//!   goes silent) and hears nothing (an enabled actuator stops when the
//!   host heartbeat lapses, after 60 ms);
//! - `corrupt`: each step's frames are corrupted with `probability` (one
//!   byte flipped: counted as undecodable, or read as a wrong value where
//!   no check can tell — the simulator's wire has no CRC);
//! - `drop`: each finger's sample is lost with `probability`;
//! - `stuck`: one sensor of one finger repeats its last count (the daemon
//!   lists it in `quality.stuck_sensors` once its joint's other sensor has
//!   moved on for 50 ms).

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};

use super::AppState;
use super::error::{ApiError, JsonBody, parse_value};
use crate::sim::hand::Window;
use crate::sim::node::lock;

/// Longest fault, s.
pub const MAX_FAULT_S: f64 = 10.0;

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
enum FaultRequest {
    Silent {
        finger: usize,
        duration_s: f64,
    },
    BusOff {
        duration_s: f64,
    },
    Corrupt {
        probability: f64,
        duration_s: f64,
    },
    Drop {
        probability: f64,
        duration_s: f64,
    },
    Stuck {
        finger: usize,
        sensor: usize,
        duration_s: f64,
    },
}

/// The fault injected, as `POST /v1/sim/faults` answers it.
#[derive(Debug, Clone, Copy, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Injected {
    Silent { finger: usize },
    Stuck { finger: usize, sensor: usize },
    BusOff,
    Corrupt { probability: f64 },
    Drop { probability: f64 },
}

/// The body of `POST /v1/sim/faults`'s 202.
#[derive(Debug, Serialize)]
pub struct FaultAnswer {
    #[serde(flatten)]
    pub fault: Injected,
    pub duration_s: f64,
    /// When it started and ends, Unix s (the estimates' clock).
    pub from: f64,
    pub to: f64,
    /// When it started on the hand's own clock, s.
    pub hand_from_t: f64,
}

/// `POST /v1/sim/faults`.
pub async fn inject(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<(StatusCode, Json<FaultAnswer>), ApiError> {
    let req: FaultRequest = parse_value(body).map_err(ApiError::invalid)?;
    let Some(fw) = s.sim.clone() else {
        return Err(ApiError::conflict(
            "sim_only",
            "faults can be injected into the simulated hand only",
        ));
    };
    let d = match &req {
        FaultRequest::Silent { duration_s, .. }
        | FaultRequest::BusOff { duration_s }
        | FaultRequest::Corrupt { duration_s, .. }
        | FaultRequest::Drop { duration_s, .. }
        | FaultRequest::Stuck { duration_s, .. } => *duration_s,
    };
    if !(d.is_finite() && d > 0.0 && d <= MAX_FAULT_S) {
        return Err(ApiError::invalid(format!(
            "duration_s must be in (0, {MAX_FAULT_S}] s"
        )));
    }
    let model = s.model();
    let fingers = model.fingers.len();
    let (from, kind) = {
        let mut g = lock(&fw);
        let from = g.hand().time();
        let w = Window { from, to: from + d };
        let faults = g.hand_mut().faults_mut();
        let kind = match req {
            FaultRequest::Silent { finger, .. } => {
                if finger >= fingers {
                    return Err(ApiError::invalid(format!(
                        "finger {finger} does not exist (the hand has {fingers})"
                    )));
                }
                faults.silent.push((finger, w));
                Injected::Silent { finger }
            }
            FaultRequest::Stuck { finger, sensor, .. } => {
                let Some(f) = model.fingers.get(finger) else {
                    return Err(ApiError::invalid(format!(
                        "finger {finger} does not exist (the hand has {fingers})"
                    )));
                };
                let sensors: usize = f.sensors.iter().map(|g| g.count).sum();
                if sensor >= sensors {
                    return Err(ApiError::invalid(format!(
                        "sensor {sensor} does not exist (finger {finger} has {sensors})"
                    )));
                }
                faults.stuck.push((finger, sensor, w));
                Injected::Stuck { finger, sensor }
            }
            FaultRequest::BusOff { .. } => {
                faults.bus_off.push(w);
                Injected::BusOff
            }
            FaultRequest::Corrupt { probability, .. } | FaultRequest::Drop { probability, .. }
                if !(0.0..=1.0).contains(&probability) =>
            {
                return Err(ApiError::invalid("probability must be in [0, 1]"));
            }
            FaultRequest::Corrupt { probability, .. } => {
                faults.corrupt_probability = probability;
                Injected::Corrupt { probability }
            }
            FaultRequest::Drop { probability, .. } => {
                faults.drop_probability = probability;
                Injected::Drop { probability }
            }
        };
        // Old windows need not pile up.
        faults.silent.retain(|(_, w)| w.to > from - 60.0);
        faults.bus_off.retain(|w| w.to > from - 60.0);
        faults.stuck.retain(|(_, _, w)| w.to > from - 60.0);
        (from, kind)
    };
    if matches!(kind, Injected::Corrupt { .. } | Injected::Drop { .. }) {
        // Probabilities have no window: end them after the duration.
        let fw = fw.clone();
        let corrupt = matches!(kind, Injected::Corrupt { .. });
        tokio::spawn(async move {
            tokio::time::sleep(std::time::Duration::from_secs_f64(d)).await;
            let mut g = lock(&fw);
            let f = g.hand_mut().faults_mut();
            if corrupt {
                f.corrupt_probability = 0.0;
            } else {
                f.drop_probability = 0.0;
            }
        });
    }
    let now = crate::link::unix_now();
    let out = FaultAnswer {
        fault: kind,
        duration_s: d,
        from: now,
        to: now + d,
        hand_from_t: from,
    };
    Ok((StatusCode::ACCEPTED, Json(out)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(fault: Injected) -> String {
        serde_json::to_string(&FaultAnswer {
            fault,
            duration_s: 0.5,
            from: 10.0,
            to: 10.5,
            hand_from_t: 2.0,
        })
        .expect("serialises")
    }

    #[test]
    fn a_fault_answer_is_its_kind_then_its_window() {
        let window = r#""duration_s":0.5,"from":10.0,"to":10.5,"hand_from_t":2.0}"#;
        for (fault, head) in [
            (
                Injected::Silent { finger: 2 },
                r#"{"kind":"silent","finger":2,"#,
            ),
            (
                Injected::Stuck {
                    finger: 1,
                    sensor: 3,
                },
                r#"{"kind":"stuck","finger":1,"sensor":3,"#,
            ),
            (Injected::BusOff, r#"{"kind":"bus_off","#),
            (
                Injected::Corrupt { probability: 0.25 },
                r#"{"kind":"corrupt","probability":0.25,"#,
            ),
            (
                Injected::Drop { probability: 1.0 },
                r#"{"kind":"drop","probability":1.0,"#,
            ),
        ] {
            assert_eq!(text(fault), format!("{head}{window}"));
        }
    }
}
