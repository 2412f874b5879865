//! `/v1/recordings*`: start, list, stop and download recordings of the bus
//! (candump) and of the estimates (MCAP); see [`crate::recording`].

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::{Id, JsonBody};
use super::{ApiError, AppState, parse_value};
use crate::recording::{MAX_ACTIVE, MAX_DURATION_S, RecordingError};
use crate::store::{RecordingKind, RecordingRecord};

impl From<RecordingError> for ApiError {
    fn from(e: RecordingError) -> ApiError {
        let message = e.to_string();
        match e {
            RecordingError::TooMany { .. } => ApiError::conflict("too_many_recordings", message),
            RecordingError::Finished { .. } => ApiError::conflict("recording_finished", message),
            RecordingError::Active { .. } => ApiError::conflict("recording_active", message),
            RecordingError::NotFound { id } => ApiError::not_found("recording", id),
            RecordingError::ShuttingDown => {
                ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "unavailable", message)
            }
            RecordingError::File { .. } => {
                tracing::error!(error = %message, "recording file");
                ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "storage", message)
            }
            RecordingError::Store(e) => ApiError::from(e),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartBody {
    kind: RecordingKind,
    #[serde(default)]
    duration_s: Option<f64>,
}

/// The body of `GET /v1/recordings`.
#[derive(Debug, Serialize)]
pub struct RecordingList {
    /// Newest first.
    pub recordings: Vec<RecordingRecord>,
    /// How many are running, of at most `max_running`.
    pub running: usize,
    pub max_running: usize,
}

fn record(r: &RecordingRecord) -> Value {
    serde_json::to_value(r).unwrap_or(Value::Null)
}

/// `POST /v1/recordings` → 201 and the record.
pub async fn create(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Response, ApiError> {
    let b: StartBody = parse_value(body).map_err(ApiError::invalid)?;
    if let Some(d) = b.duration_s {
        if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
            return Err(ApiError::invalid(format!(
                "duration_s must be a number of seconds in (0, {MAX_DURATION_S}]"
            )));
        }
    }
    let rec = s.recordings.start(b.kind, b.duration_s).await?;
    let mut r = (StatusCode::CREATED, Json(record(&rec))).into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/v1/recordings/{}", rec.id)) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    Ok(r)
}

/// `GET /v1/recordings` → `{"recordings": [...]}`, newest first.
pub async fn list(State(s): State<AppState>) -> Result<Json<RecordingList>, ApiError> {
    let recordings = s.recordings.list().await?;
    Ok(Json(RecordingList {
        recordings,
        running: s.recordings.running(),
        max_running: MAX_ACTIVE,
    }))
}

pub async fn one(State(s): State<AppState>, Id(id): Id) -> Result<Json<Value>, ApiError> {
    Ok(Json(record(&s.recordings.get(id).await?)))
}

/// `POST /v1/recordings/{id}/stop` → the final record, once the file is
/// complete.
pub async fn stop(State(s): State<AppState>, Id(id): Id) -> Result<Json<Value>, ApiError> {
    Ok(Json(record(&s.recordings.stop(id).await?)))
}

/// `GET /v1/recordings/{id}/file`: the file, streamed.
pub async fn file(State(s): State<AppState>, Id(id): Id) -> Result<Response, ApiError> {
    let (rec, path) = s.recordings.file(id).await?;
    let f = tokio::fs::File::open(&path).await.map_err(|e| {
        ApiError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            format!(
                "the file of recording {id} ({}) cannot be read: {e}",
                rec.file
            ),
        )
    })?;
    let len = f.metadata().await.map(|m| m.len()).ok();
    let content_type = match rec.kind {
        RecordingKind::Candump => "text/plain; charset=utf-8",
        RecordingKind::Mcap => "application/x-mcap",
    };
    let body = axum::body::Body::from_stream(tokio_util::io::ReaderStream::new(f));
    let mut r = (StatusCode::OK, body).into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{}\"", rec.file)) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    if let Some(n) = len {
        h.insert(header::CONTENT_LENGTH, HeaderValue::from(n));
    }
    Ok(r)
}
