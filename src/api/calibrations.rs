//! `/v1/calibrations*`: the stored calibrations, posting one, activating one.

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde_json::Value;

use super::error::{Id, JsonBody, on_store};
use super::{ApiError, AppState};
use crate::compute;
use crate::link::{Command, unix_now};
use crate::pipeline::JointCalibration;
use crate::store::{CalibrationRecord, CalibrationSource, NewCalibration};

/// The body of `GET /v1/calibrations`.
#[derive(Debug, Serialize)]
pub struct CalibrationList {
    pub calibrations: Vec<CalibrationRecord>,
}

pub async fn list_calibrations(
    State(s): State<AppState>,
) -> Result<Json<CalibrationList>, ApiError> {
    let calibrations = on_store(&s, |st| st.calibrations()).await?;
    Ok(Json(CalibrationList { calibrations }))
}

pub async fn get_calibration(
    State(s): State<AppState>,
    Id(id): Id,
) -> Result<Json<Value>, ApiError> {
    let c = on_store(&s, move |st| st.calibration(id))
        .await?
        .ok_or_else(|| ApiError::not_found("calibration", id))?;
    Ok(Json(serde_json::to_value(c).unwrap_or(Value::Null)))
}

/// `POST /v1/calibrations`: a compute/calibration body plus `finger` and
/// `joint`; fitted, stored, not active.
pub async fn create_calibration(
    State(s): State<AppState>,
    JsonBody(mut body): JsonBody,
) -> Result<Response, ApiError> {
    let obj = body
        .as_object_mut()
        .ok_or_else(|| ApiError::invalid("the body must be a JSON object"))?;
    let index = |obj: &mut serde_json::Map<String, Value>, key: &str| -> Result<usize, ApiError> {
        let v = obj
            .remove(key)
            .ok_or_else(|| ApiError::invalid(format!("{key} is required")))?;
        v.as_u64()
            .map(|x| x as usize)
            .ok_or_else(|| ApiError::invalid(format!("{key} must be a non-negative integer")))
    };
    let finger = index(obj, "finger")?;
    let joint = index(obj, "joint")?;
    let model = s.model();
    let Some(f) = model.fingers.get(finger) else {
        return Err(ApiError::invalid(format!(
            "finger {finger} does not exist (the model has {} fingers)",
            model.fingers.len()
        )));
    };
    if joint >= f.links.len() {
        return Err(ApiError::invalid(format!(
            "joint {joint} does not exist (finger {finger} has {} joints)",
            f.links.len()
        )));
    }
    let sensors = f.sensor_count(joint);
    let answer = tokio::task::spawn_blocking(move || {
        let req = compute::calibration_request(body)?;
        if let Some((i, s)) = req.samples.iter().enumerate().find(|(_, s)| s.v.len() != sensors) {
            return Err(compute::ComputeError::invalid(format!(
                "samples[{i}].v has {} voltages; finger {finger} joint {joint} has {sensors} sensors",
                s.v.len()
            )));
        }
        compute::calibration(&req)
    })
    .await
    .map_err(|_| {
        ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "the fit failed (a bug)",
        )
    })??;
    let cal = &answer.calibration;
    let new = NewCalibration {
        finger,
        joint,
        created_at: unix_now(),
        source: CalibrationSource::Upload,
        job_id: None,
        features: cal.features().names(),
        matrix: cal.matrix_rows(),
        rest: cal.rest().to_vec(),
        report: serde_json::to_value(&answer).unwrap_or(Value::Null),
        fitted_range: cal.fitted_range().cloned(),
    };
    let rec = on_store(&s, move |st| st.insert_calibration(&new)).await?;
    let location = format!("/v1/calibrations/{}", rec.id);
    let mut r = (StatusCode::CREATED, Json(rec)).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    Ok(r)
}

pub async fn activate_calibration(
    State(s): State<AppState>,
    Id(id): Id,
) -> Result<Json<Value>, ApiError> {
    let c = on_store(&s, move |st| st.calibration(id))
        .await?
        .ok_or_else(|| ApiError::not_found("calibration", id))?;
    let model = s.model();
    let links = model.fingers.get(c.finger).map(|f| f.links.len());
    if links.is_none_or(|n| c.joint >= n) {
        return Err(ApiError::conflict(
            "conflict",
            format!(
                "calibration {id} is for finger {} joint {}, which the current model lacks",
                c.finger, c.joint
            ),
        ));
    }
    let cal = JointCalibration::try_from(&c)
        .map_err(|e| ApiError::conflict("conflict", e.to_string()))?;
    let sensors = model.fingers[c.finger].sensor_count(c.joint);
    if cal.map.rest().len() != sensors {
        return Err(ApiError::conflict(
            "conflict",
            format!(
                "calibration {id} takes {} voltages; finger {} joint {} has {sensors} sensors",
                cal.map.rest().len(),
                c.finger,
                c.joint
            ),
        ));
    }
    let rec = on_store(&s, move |st| st.activate_calibration(id)).await?;
    s.link
        .send(Command::Calibration {
            finger: c.finger,
            joint: c.joint,
            calibration: Some(cal),
        })
        .await
        .map_err(|e| {
            ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "unavailable",
                e.to_string(),
            )
        })?;
    Ok(Json(serde_json::to_value(rec).unwrap_or(Value::Null)))
}
