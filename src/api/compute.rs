//! The stateless `/v1/compute/*` endpoints: the [`crate::compute`] bodies
//! over HTTP, run off the async threads (a large fit takes milliseconds to
//! seconds).

use axum::Json;
use axum::extract::State;
use serde_json::Value;

use super::error::JsonBody;
use super::{ApiError, AppState, parse_value};
use crate::compute as c;

async fn blocking<F>(f: F) -> Result<Json<Value>, ApiError>
where
    F: FnOnce() -> Result<Value, ApiError> + Send + 'static,
{
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|_| {
            ApiError::new(
                axum::http::StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                "the computation failed (a bug)",
            )
        })?
        .map(Json)
}

fn to_value<T: serde::Serialize>(t: &T) -> Result<Value, ApiError> {
    serde_json::to_value(t)
        .map_err(|e| ApiError::invalid(format!("the answer is not representable: {e}")))
}

pub async fn calibration(JsonBody(body): JsonBody) -> Result<Json<Value>, ApiError> {
    blocking(move || {
        let req = c::calibration_request(body)?;
        to_value(&c::calibration(&req)?)
    })
    .await
}

pub async fn force(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Json<Value>, ApiError> {
    let model = s.model();
    blocking(move || {
        let req: c::ForceRequest = parse_value(body).map_err(ApiError::invalid)?;
        to_value(&c::force(&req, &model)?)
    })
    .await
}

pub async fn localize(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Json<Value>, ApiError> {
    let model = s.model();
    blocking(move || {
        let req: c::LocalizeRequest = parse_value(body).map_err(ApiError::invalid)?;
        to_value(&c::localize(&req, &model)?)
    })
    .await
}

pub async fn trace(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Json<Value>, ApiError> {
    let model = s.model();
    blocking(move || {
        let req: c::TraceRequest = parse_value(body).map_err(ApiError::invalid)?;
        to_value(&c::trace(&req, &model)?)
    })
    .await
}
