//! `POST /v1/sim/arm`, `GET /v1/sim/arm`: the simulated arm, driven by a
//! client, so that a user without an arm can press a finger on an object,
//! rock the hand about the contact and watch the estimates. Simulation only
//! (409 `sim_only` on a real or replayed bus).
//!
//! A motion starts at the hand's pose now and goes through the waypoints in
//! order, each segment moving the position linearly and the orientation by
//! slerp over its `duration_s`. A new request replaces the rest of the
//! current one. Like a motion job it needs the hand enabled and not
//! emergency-stopped, and it is refused (409 `busy`) while a motion job
//! drives the arm; e-stop and disable stop the arm where it is.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::AppState;
use super::error::{ApiError, JsonBody, parse_value};
use crate::estimation::geometry::Pose;
use crate::rig::SimRig;

/// Most waypoints in one request.
pub const MAX_WAYPOINTS: usize = 1000;
/// Longest segment, s.
pub const MAX_SEGMENT_S: f64 = 600.0;
/// Farthest a waypoint may be from the world origin, m: the simulated
/// arm's reach, generous.
pub const MAX_REACH_M: f64 = 10.0;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Waypoint {
    pose: Pose,
    duration_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmRequest {
    waypoints: Vec<Waypoint>,
}

fn sim_rig(s: &AppState) -> Result<&SimRig, ApiError> {
    s.rig.sim.as_deref().ok_or_else(|| {
        ApiError::conflict(
            "sim_only",
            "the arm belongs to the client on a real or replayed bus: report its pose with PUT /v1/hand/pose",
        )
    })
}

/// The body of `GET /v1/sim/arm` and of `POST /v1/sim/arm`'s 202.
#[derive(Debug, Serialize)]
pub struct ArmState {
    /// The hand's pose now.
    pub pose: Pose,
    /// Whether a client's motion is under way.
    pub moving: bool,
}

impl ArmState {
    fn of(r: &SimRig) -> ArmState {
        ArmState {
            pose: Pose::from_isometry(&r.hand_pose()),
            moving: r.client_moving(),
        }
    }
}

/// `GET /v1/sim/arm`.
pub async fn get_arm(State(s): State<AppState>) -> Result<Json<ArmState>, ApiError> {
    sim_rig(&s).map(|r| Json(ArmState::of(r)))
}

/// `POST /v1/sim/arm`.
pub async fn post_arm(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<(StatusCode, Json<ArmState>), ApiError> {
    let req: ArmRequest = parse_value(body).map_err(ApiError::invalid)?;
    let rig = sim_rig(&s)?;
    let waypoints = validate(&req)?;
    if s.jobs.motion_running() {
        return Err(ApiError::conflict(
            "busy",
            "a motion job drives the arm; cancel it or wait for it to end",
        ));
    }
    let snap = s.link.snapshot();
    if snap.host.estopped {
        return Err(ApiError::conflict(
            "estopped",
            "the hand is emergency-stopped: POST /v1/hand/recover, then enable",
        ));
    }
    if !snap.host.enabled {
        return Err(ApiError::conflict(
            "not_enabled",
            "moving the arm moves the hand: POST /v1/hand/enable first",
        ));
    }
    rig.drive(&waypoints);
    let out = ArmState {
        moving: true,
        ..ArmState::of(rig)
    };
    Ok((StatusCode::ACCEPTED, Json(out)))
}

fn validate(req: &ArmRequest) -> Result<Vec<(Isometry3<f64>, f64)>, ApiError> {
    if req.waypoints.is_empty() || req.waypoints.len() > MAX_WAYPOINTS {
        return Err(ApiError::invalid(format!(
            "waypoints: 1 to {MAX_WAYPOINTS} waypoints, got {}",
            req.waypoints.len()
        )));
    }
    req.waypoints
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let iso = crate::compute::hand_isometry(&w.pose, &format!("waypoints[{i}].pose"))?;
            if iso.translation.vector.norm() > MAX_REACH_M {
                return Err(ApiError::invalid(format!(
                    "waypoints[{i}].pose: position beyond the arm's reach of {MAX_REACH_M} m"
                )));
            }
            if !(w.duration_s.is_finite() && w.duration_s > 0.0 && w.duration_s <= MAX_SEGMENT_S) {
                return Err(ApiError::invalid(format!(
                    "waypoints[{i}].duration_s must be in (0, {MAX_SEGMENT_S}] s"
                )));
            }
            Ok((iso, w.duration_s))
        })
        .collect()
}
