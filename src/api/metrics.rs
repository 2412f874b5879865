//! `GET /metrics` and the middleware that counts every response; the
//! registry itself is [`crate::state::metrics`]. A scrape runs on a blocking
//! thread, since it reads SQLite.

use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::{ApiError, AppState};

/// Counts every response by status class (outermost, so a refusal by the
/// token check or a panic turned 500 is counted too).
pub async fn count(State(s): State<AppState>, req: Request, next: Next) -> Response {
    let r = next.run(req).await;
    s.metrics.response(r.status().as_u16());
    r
}

/// `GET /metrics`.
pub async fn metrics(State(s): State<AppState>) -> Response {
    let rendered = tokio::task::spawn_blocking(move || {
        let jobs = s.store.job_counts().map_err(|e| e.to_string())?;
        s.metrics.render(&jobs).map_err(|e| e.to_string())
    })
    .await;
    match rendered {
        Ok(Ok(text)) => (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static(
                    prometheus_client::encoding::prometheus_text::CONTENT_TYPE,
                ),
            )],
            text,
        )
            .into_response(),
        Ok(Err(e)) => {
            tracing::error!(error = %e, "metrics not rendered");
            ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "storage",
                format!("the metrics could not be read: {e}"),
            )
            .into_response()
        }
        Err(e) => {
            tracing::error!(error = %e, "the metrics task failed");
            ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                "internal error (a bug in handd; the daemon keeps running)",
            )
            .into_response()
        }
    }
}
