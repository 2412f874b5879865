//! The hand: health, state, enable/disable/estop/recover, the hand pose,
//! the model, the newest estimates.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use serde_json::{Value, json};

use super::error::{JsonBody, on_store};
use super::{ApiError, AppState, parse_value};
use crate::estimation::geometry::Pose;
use crate::estimation::model::HandModel;
use crate::hand::device::fault_names;
use crate::hand::protocol::EstopSource;
use crate::link::{Command, LinkError};
use crate::rig::Rig;

pub async fn health(State(s): State<AppState>) -> Json<Value> {
    Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "uptime_s": s.started.elapsed().as_secs_f64(),
        "source": s.config.source.name(),
    }))
}

/// The body of `GET /v1/hand`.
pub async fn hand_json(s: &AppState) -> Result<Value, ApiError> {
    let active = on_store(s, |st| st.active_calibrations()).await?;
    let snap = s.link.snapshot();
    let model = s.model();
    let latest = s.link.latest();
    let (pose_t, pose) = *s.link.live.pose.borrow();
    let fingers: Vec<Value> = model
        .fingers
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let n = snap.device.nodes.get(i).cloned().unwrap_or_default();
            let cals: Vec<Value> = (0..f.links.len())
                .map(|j| {
                    active
                        .iter()
                        .find(|c| c.finger == i && c.joint == j)
                        .map_or(Value::Null, |c| json!(c.id))
                })
                .collect();
            let newest = latest.get(i).and_then(Option::as_ref);
            let contact =
                newest.is_some_and(|e| e.contact == crate::pipeline::ContactState::Contact);
            let stuck = newest.map_or_else(Vec::new, |e| e.quality.stuck_sensors.clone());
            json!({
                "index": i,
                "name": f.name,
                "link_health": n.link_health,
                "frames": n.frames,
                "gaps": n.gaps,
                "stale": n.stale,
                "stale_events": n.stale_events,
                "calibrations": cals,
                "contact": contact,
                "stuck_sensors": stuck,
            })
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
    let bus = &snap.device.bus;
    let actuator = snap.actuator.map(|a| {
        json!({
            "position": f64::from(a.position_um) * 1e-6,
            "current": f64::from(a.current_ma) * 1e-3,
            "temperature": f64::from(a.temperature),
            "state": format!("{:?}", a.state).to_lowercase(),
            "faults": fault_names(a.faults),
        })
    });
    let pose_age = match &s.rig {
        Rig::Sim(_) => Some(0.0),
        Rig::External => (pose_t > 0.0).then(|| (s.link.live.now() - pose_t).max(0.0)),
    };
    Ok(json!({
        "state": state,
        "fault": snap.device.hand_fault,
        "enabled": snap.host.enabled,
        "source": s.config.source.name(),
        "bus": {
            "frames": bus.frames,
            "error_frames": bus.error_frames,
            "undecodable": bus.undecodable,
            "unknown_id": bus.unknown_id,
            "sync_gaps": bus.sync_gaps,
            "silent": bus.silent,
            "silent_events": bus.silent_events,
            "recoveries": bus.recoveries,
            "bus_off_events": snap.bus_off_events,
            "error": snap.bus_error,
            "ended": snap.ended,
        },
        "fingers": fingers,
        "actuator": actuator,
        "hand_pose": Pose::from_isometry(&pose),
        "hand_pose_age_s": pose_age,
        "sample_rate_hz": 1000.0,
    }))
}

pub async fn get_hand(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    hand_json(&s).await.map(Json)
}

fn link_error(e: LinkError) -> ApiError {
    match e {
        LinkError::ReadOnly => ApiError::conflict("read_only", e.to_string()),
        LinkError::Estopped => ApiError::conflict("estopped", e.to_string()),
        LinkError::NotEnabled => ApiError::conflict("not_enabled", e.to_string()),
        LinkError::ActuatorFault(_) => ApiError::conflict("actuator_fault", e.to_string()),
        LinkError::Gone => ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "unavailable",
            e.to_string(),
        ),
    }
}

/// Waits up to `ms` for the hand to report `state`.
async fn await_state(s: &AppState, state: &str, ms: u64) {
    let until = tokio::time::Instant::now() + std::time::Duration::from_millis(ms);
    while tokio::time::Instant::now() < until {
        if s.link.snapshot().device.hand_state.as_deref() == Some(state) {
            return;
        }
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
}

pub async fn enable(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    s.link.enable().await.map_err(link_error)?;
    await_state(&s, "enabled", 300).await;
    hand_json(&s).await.map(Json)
}

pub async fn disable(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    s.jobs.stop_motion("the hand was disabled");
    if let Rig::Sim(r) = &s.rig {
        r.halt();
    }
    s.link.send(Command::Disable).await.map_err(link_error)?;
    await_state(&s, "disabled", 300).await;
    hand_json(&s).await.map(Json)
}

pub async fn estop(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    // The stop goes out first; jobs are told after.
    s.link
        .send(Command::Estop(EstopSource::HostApi))
        .await
        .map_err(link_error)?;
    s.jobs.stop_motion("emergency stop");
    if let Rig::Sim(r) = &s.rig {
        r.halt();
    }
    // Answer with the state after the stop: the host's at once, the hand's
    // actuator status within a few of its 10 ms periods.
    let until = tokio::time::Instant::now() + std::time::Duration::from_millis(300);
    while tokio::time::Instant::now() < until {
        let snap = s.link.snapshot();
        let hand_stopped = snap
            .actuator
            .is_none_or(|a| a.state != crate::hand::protocol::DeviceState::Enabled);
        if snap.host.estopped && (hand_stopped || s.link.live.read_only) {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(2)).await;
    }
    hand_json(&s).await.map(Json)
}

pub async fn recover(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    s.link.send(Command::Recover).await.map_err(link_error)?;
    // The state comes with the 100 Hz status, the cleared fault with the
    // 10 Hz heartbeat.
    let until = tokio::time::Instant::now() + std::time::Duration::from_millis(400);
    while tokio::time::Instant::now() < until {
        let d = s.link.snapshot().device;
        if d.hand_state.as_deref() == Some("disabled") && d.hand_fault.is_none() {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    }
    hand_json(&s).await.map(Json)
}

/// How far a timed pose's `t` may lie from the daemon's clock, s: beyond,
/// it is a time on another clock (a monotonic or ROS time by mistake).
pub const POSE_CLOCK_WINDOW_S: f64 = 60.0;

pub async fn put_pose(
    State(s): State<AppState>,
    JsonBody(mut body): JsonBody,
) -> Result<Json<Value>, ApiError> {
    // `t`, when given, is when the arm was at the pose (Unix s, the
    // daemon's clock); the rest is the pose.
    let t = match body.as_object_mut().and_then(|o| o.remove("t")) {
        None | Some(Value::Null) => None,
        Some(v) => Some(v.as_f64().filter(|t| t.is_finite()).ok_or_else(|| {
            ApiError::invalid(format!("t: expected a number (Unix time, s), got {v}"))
        })?),
    };
    let pose: Pose = parse_value(body).map_err(ApiError::invalid)?;
    let iso = crate::compute::hand_isometry(&pose, "pose")?;
    if matches!(s.rig, Rig::Sim(_)) {
        return Err(ApiError::conflict(
            "conflict",
            "the simulated arm sets the hand pose; PUT /v1/hand/pose is for real arms (--can, --replay)",
        ));
    }
    let now = s.link.live.now();
    let t = match t {
        None => now,
        Some(t) if (t - now).abs() <= POSE_CLOCK_WINDOW_S => t,
        Some(t) => {
            return Err(ApiError::invalid(format!(
                "t: {t} is {:.3} s from the daemon's clock (Unix time, now {now:.3}); a pose's t \
                 is when the arm was there, on the daemon's clock, within {POSE_CLOCK_WINDOW_S} s \
                 of now",
                t - now
            )));
        }
    };
    s.link.push_pose(t, iso);
    s.link.live.pose.send_if_modified(|cur| {
        let newer = t >= cur.0;
        if newer {
            *cur = (t, iso);
        }
        newer
    });
    Ok(Json(json!({"hand_pose": Pose::from_isometry(&iso)})))
}

pub async fn get_model(State(s): State<AppState>) -> Json<Value> {
    Json(serde_json::to_value(s.model()).unwrap_or(Value::Null))
}

pub async fn put_model(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Json<Value>, ApiError> {
    let model =
        HandModel::from_json(&body.to_string()).map_err(|e| ApiError::invalid(e.to_string()))?;
    if s.jobs.busy()? {
        return Err(ApiError::conflict(
            "busy",
            "a job is queued or running; change the model when the hand is idle",
        ));
    }
    let value = serde_json::to_value(&model).map_err(|e| ApiError::invalid(e.to_string()))?;
    crate::pipeline::Pipeline::new(model.clone(), crate::pipeline::PipelineConfig::default())
        .map_err(|e| ApiError::invalid(e.to_string()))?;
    let stored = value.clone();
    on_store(&s, move |st| st.set_setting("model", &stored)).await?;
    *s.model
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner) = model.clone();
    s.link
        .send(Command::Model(model))
        .await
        .map_err(link_error)?;
    // Calibrations of joints the new model still has are kept.
    crate::api::records::reload_calibrations(&s).await?;
    Ok(Json(value))
}

/// `GET /v1/estimates/latest`: the newest estimate of every finger, aged
/// to now and marked stale while its finger's node is silent.
pub async fn latest_estimates(State(s): State<AppState>) -> Json<Value> {
    let latest = s.link.latest();
    let snap = s.link.snapshot();
    let now = s.link.live.now();
    let estimates: Vec<Value> = latest
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let Some(e) = e else { return Value::Null };
            let silent = snap.device.nodes.get(i).is_some_and(|n| n.stale);
            let mut e = if silent {
                e.gone_stale(now)
            } else {
                (**e).clone()
            };
            e.age_s = (now - e.t).max(0.0);
            serde_json::to_value(&e).unwrap_or(Value::Null)
        })
        .collect();
    Json(json!({ "estimates": estimates }))
}
