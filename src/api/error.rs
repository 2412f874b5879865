//! The error body and the JSON extraction every handler uses.

use axum::extract::rejection::{BytesRejection, PathRejection, QueryRejection};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::compute::ComputeError;
use crate::store::StoreError;

/// `{"error": {"code", "message"}}` with a status.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    pub status: StatusCode,
    pub code: String,
    pub message: String,
}

impl ApiError {
    pub fn new(status: StatusCode, code: &str, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            code: code.to_string(),
            message: message.into(),
        }
    }

    pub fn invalid(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, "invalid_request", message)
    }

    pub fn not_found(what: &str, id: i64) -> ApiError {
        ApiError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            format!("no {what} with id {id}"),
        )
    }

    pub fn conflict(code: &str, message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::CONFLICT, code, message)
    }
}

/// The body of an error response.
#[derive(Debug, Serialize)]
pub struct ErrorBody<'a> {
    pub error: ErrorDetail<'a>,
}

/// What went wrong: a stable code and a message for people.
#[derive(Debug, Serialize)]
pub struct ErrorDetail<'a> {
    pub code: &'a str,
    pub message: &'a str,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = ErrorBody {
            error: ErrorDetail {
                code: &self.code,
                message: &self.message,
            },
        };
        (self.status, axum::Json(body)).into_response()
    }
}

impl From<ComputeError> for ApiError {
    fn from(e: ComputeError) -> ApiError {
        let status = if e.code == "unsolvable" {
            StatusCode::UNPROCESSABLE_ENTITY
        } else {
            StatusCode::BAD_REQUEST
        };
        ApiError::new(status, e.code, e.message)
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> ApiError {
        match e {
            StoreError::NotFound { what, id } => ApiError::not_found(what, id),
            StoreError::InvalidTransition { .. } => {
                ApiError::conflict("job_finished", e.to_string())
            }
            StoreError::Invalid { .. } => ApiError::invalid(e.to_string()),
            StoreError::Task(_) => ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                "a storage task failed (a bug in handd; the daemon keeps running)",
            ),
            other => {
                tracing::error!(error = %other, "storage failed");
                ApiError::new(
                    StatusCode::SERVICE_UNAVAILABLE,
                    "storage",
                    format!("storage failed: {other}"),
                )
            }
        }
    }
}

pub use crate::json::parse_value;

/// A request body that paused longer than the connection's body timeout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("no data of the request body for {} s", .0.as_secs_f64())]
pub struct BodyTimedOut(pub std::time::Duration);

/// The [`BodyTimedOut`] somewhere in `e`'s chain of sources.
fn body_timeout(e: &(dyn std::error::Error + 'static)) -> Option<BodyTimedOut> {
    let mut at = Some(e);
    while let Some(e) = at {
        if let Some(t) = e.downcast_ref::<BodyTimedOut>() {
            return Some(*t);
        }
        at = e.source();
    }
    None
}

/// A JSON body: `application/json`, valid JSON, within the route's size
/// limit; anything else is a 4xx naming the problem.
#[derive(Debug)]
pub struct JsonBody(pub Value);

impl<S: Send + Sync> FromRequest<S> for JsonBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let ct = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        let mime = ct
            .split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_ascii_lowercase();
        if mime != "application/json"
            && !(mime.starts_with("application/") && mime.ends_with("+json"))
        {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                "the body must be JSON with Content-Type: application/json",
            ));
        }
        let bytes =
            axum::body::Bytes::from_request(req, state)
                .await
                .map_err(|e: BytesRejection| {
                    if let Some(t) = body_timeout(&e) {
                        ApiError::new(
                            StatusCode::REQUEST_TIMEOUT,
                            "body_timeout",
                            format!("{t}: send the whole body without pausing"),
                        )
                    } else if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                        ApiError::new(
                            StatusCode::PAYLOAD_TOO_LARGE,
                            "payload_too_large",
                            "the request body is larger than this endpoint accepts",
                        )
                    } else {
                        ApiError::invalid(format!("could not read the body: {e}"))
                    }
                })?;
        if bytes.is_empty() {
            return Err(ApiError::invalid(
                "the body is empty; a JSON value is required",
            ));
        }
        let v: Value = serde_json::from_slice(&bytes)
            .map_err(|e| ApiError::invalid(format!("malformed JSON: {e}")))?;
        Ok(JsonBody(v))
    }
}

/// A positive integer id from the path.
#[derive(Debug, Clone, Copy)]
pub struct Id(pub i64);

impl<S: Send + Sync> FromRequestParts<S> for Id {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        let axum::extract::Path(raw) =
            axum::extract::Path::<String>::from_request_parts(parts, state)
                .await
                .map_err(|e: PathRejection| ApiError::invalid(e.body_text()))?;
        // Nothing has an id that is not a positive integer: such an id
        // names no record (404), like an unknown one.
        match raw.parse::<i64>() {
            Ok(id) if id >= 1 => Ok(Id(id)),
            _ => Err(ApiError::new(
                axum::http::StatusCode::NOT_FOUND,
                "not_found",
                format!("no record has the id {raw:?}: ids are positive integers"),
            )),
        }
    }
}

/// Query parameters, with 400 on bad ones.
#[derive(Debug)]
pub struct Query<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for Query<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| Query(q.0))
            .map_err(|e: QueryRejection| ApiError::invalid(e.body_text()))
    }
}

/// Runs `f` on the store on a blocking thread: SQLite blocks, and the async
/// workers serve the streams and every other request meanwhile.
pub(crate) async fn on_store<T, F>(s: &super::AppState, f: F) -> Result<T, ApiError>
where
    T: Send + 'static,
    F: FnOnce(&crate::store::Store) -> Result<T, StoreError> + Send + 'static,
{
    crate::store::on_blocking_thread(&s.store, f)
        .await
        .map_err(ApiError::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn an_error_body_is_code_then_message() {
        let r = ApiError::conflict("busy", "a job runs").into_response();
        assert_eq!(r.status(), StatusCode::CONFLICT);
        let bytes = axum::body::to_bytes(r.into_body(), 1024)
            .await
            .expect("a body");
        assert_eq!(
            std::str::from_utf8(&bytes).expect("UTF-8"),
            r#"{"error":{"code":"busy","message":"a job runs"}}"#
        );
    }
}
