//! The hand: health, state, enable/disable/estop/recover, the hand pose,
//! the model, the newest estimates.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use serde::Serialize;
use serde_json::Value;

use super::error::JsonBody;
use super::{ApiError, AppState, parse_value};
use crate::control::{self, ControlError};
use crate::estimation::geometry::Pose;
use crate::estimation::model::HandModel;
use crate::link::LinkError;
use crate::pipeline::Estimate;
use crate::status;

/// The body of `GET /v1/health`.
#[derive(Debug, Serialize)]
pub struct Health {
    /// Always `ok`.
    pub status: &'static str,
    pub version: &'static str,
    pub uptime_s: f64,
    /// `sim`, `can` or `replay`.
    pub source: &'static str,
}

/// The body of `PUT /v1/hand/pose` (and of the stream's `publish`).
#[derive(Debug, Serialize)]
pub struct HandPose {
    pub hand_pose: Pose,
}

/// The body of `GET /v1/estimates/latest`: one per finger, `None` before
/// its first.
#[derive(Debug, Serialize)]
pub struct LatestEstimates {
    pub estimates: Vec<Option<Estimate>>,
}

pub async fn health(State(s): State<AppState>) -> Json<Health> {
    Json(Health {
        status: "ok",
        version: env!("CARGO_PKG_VERSION"),
        uptime_s: s.started.elapsed().as_secs_f64(),
        source: s.config.source.name(),
    })
}

/// The body of `GET /v1/hand` and of the hand actions' answers.
pub async fn hand_json(s: &AppState) -> Result<Value, ApiError> {
    let status = status::hand_status(s).await?;
    Ok(serde_json::to_value(status).unwrap_or(Value::Null))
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

impl From<ControlError> for ApiError {
    fn from(e: ControlError) -> ApiError {
        match e {
            ControlError::Link(l) => link_error(l),
            ControlError::Busy => ApiError::conflict("busy", e.to_string()),
            ControlError::InvalidModel(m) => ApiError::invalid(m),
            ControlError::Store(st) => ApiError::from(st),
        }
    }
}

/// A hand action: done through [`control`], answered with the status after.
pub async fn action(s: &AppState, command: HandAction) -> Result<Json<Value>, ApiError> {
    match command {
        HandAction::Enable => control::enable(s).await?,
        HandAction::Disable => control::disable(s).await?,
        HandAction::Estop => control::estop(s).await?,
        HandAction::Recover => control::recover(s).await?,
    }
    hand_json(s).await.map(Json)
}

/// The actions of `POST /v1/hand/{action}` and the stream's `command`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandAction {
    Enable,
    Disable,
    Estop,
    Recover,
}

impl HandAction {
    /// The action a stream `command` names.
    pub fn parse(name: &str) -> Option<HandAction> {
        match name {
            "enable" => Some(HandAction::Enable),
            "disable" => Some(HandAction::Disable),
            "estop" => Some(HandAction::Estop),
            "recover" => Some(HandAction::Recover),
            _ => None,
        }
    }
}

pub async fn enable(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    action(&s, HandAction::Enable).await
}

pub async fn disable(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    action(&s, HandAction::Disable).await
}

pub async fn estop(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    action(&s, HandAction::Estop).await
}

pub async fn recover(State(s): State<AppState>) -> Result<Json<Value>, ApiError> {
    action(&s, HandAction::Recover).await
}

/// How far a timed pose's `t` may lie from the daemon's clock, s: beyond,
/// it is a time on another clock (a monotonic or ROS time by mistake).
pub const POSE_CLOCK_WINDOW_S: f64 = 60.0;

pub async fn put_pose(
    State(s): State<AppState>,
    JsonBody(mut body): JsonBody,
) -> Result<Json<HandPose>, ApiError> {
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
    if s.rig.sim.is_some() {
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
    Ok(Json(HandPose {
        hand_pose: Pose::from_isometry(&iso),
    }))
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
    Ok(Json(control::set_model(&s, model).await?))
}

/// `GET /v1/estimates/latest`: the newest estimate of every finger, aged
/// to now and marked stale while its finger's node is silent.
pub async fn latest_estimates(State(s): State<AppState>) -> Json<LatestEstimates> {
    let latest = s.link.latest();
    let snap = s.link.snapshot();
    let now = s.link.live.now();
    let estimates = latest
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let e = e.as_ref()?;
            let silent = snap.device.nodes.get(i).is_some_and(|n| n.stale);
            let mut e = if silent {
                e.gone_stale(now)
            } else {
                (**e).clone()
            };
            e.age_s = (now - e.t).max(0.0);
            Some(e)
        })
        .collect();
    Json(LatestEstimates { estimates })
}
