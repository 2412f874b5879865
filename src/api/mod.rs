//! The v1 HTTP API (axum), described by `openapi.yaml`.
//!
//! Every error is `{"error": {"code", "message"}}`: 4xx for anything the
//! client can fix, never a stack trace; a panic in a handler becomes a 500
//! with a generic message (a bug, logged). Bodies are JSON only, size
//! limited; with a token configured every request but `GET /v1/health`
//! needs it.
//!
//! | module | what |
//! |---|---|
//! | [`error`] | the error body, JSON body extraction with clear messages |
//! | [`auth`] | bearer-token check (constant time) |
//! | [`hand`] | `/v1/hand*`, `/v1/model`, `/v1/estimates/latest`, `/v1/health` |
//! | [`model_export`] | `/v1/model/urdf` (the hand model as URDF) |
//! | [`calibrations`] | `/v1/calibrations*` |
//! | [`jobs`] | `/v1/jobs*` |
//! | [`recordings`] | `/v1/recordings*` (candump and MCAP files) |
//! | [`compute`] | the stateless `/v1/compute/*` |
//! | [`limits`] | the 503 beyond the caps on stream sessions; the request's peer |
//! | [`metrics`] | `/metrics` (Prometheus text), the response counter |
//! | [`sim`] | `/v1/sim/faults` (fault injection into the simulated hand) |
//! | [`stream`] | `/v1/stream` (WebSocket) and `/v1/estimates/stream` (SSE) |
//! | [`foxglove`] | `/foxglove` (the Foxglove WebSocket protocol) |
//! | [`dashboard`] | `/` and `/dashboard/*` (the embedded page) |
//! | [`arm`] | `/v1/sim/arm` (the simulated arm) |
//! | [`ws`] | the WebSocket plumbing `/v1/stream` and `/foxglove` share |

pub mod arm;
pub mod auth;
pub mod calibrations;
pub mod compute;
pub mod dashboard;
pub mod error;
pub mod foxglove;
pub mod hand;
pub mod jobs;
pub mod limits;
pub mod metrics;
pub mod model_export;
pub mod recordings;
pub mod sim;
pub mod stream;
pub mod ws;

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::timeout::TimeoutLayer;

use crate::config::SMALL_BODY;
use crate::state::State;
pub use error::{ApiError, parse_value};

/// Every route served, as `(method, path)` in OpenAPI's path syntax; the
/// route-drift test checks it against `openapi.yaml` and the router.
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/v1/health"),
    ("get", "/v1/hand"),
    ("post", "/v1/hand/enable"),
    ("post", "/v1/hand/disable"),
    ("post", "/v1/hand/estop"),
    ("post", "/v1/hand/recover"),
    ("put", "/v1/hand/pose"),
    ("get", "/v1/model"),
    ("put", "/v1/model"),
    ("get", "/v1/model/urdf"),
    ("get", "/v1/calibrations"),
    ("post", "/v1/calibrations"),
    ("get", "/v1/calibrations/{id}"),
    ("post", "/v1/calibrations/{id}/activate"),
    ("get", "/v1/jobs"),
    ("post", "/v1/jobs"),
    ("get", "/v1/jobs/{id}"),
    ("post", "/v1/jobs/{id}/cancel"),
    ("post", "/v1/jobs/{id}/renew"),
    ("post", "/v1/jobs/{id}/truth"),
    ("get", "/v1/estimates/latest"),
    ("get", "/v1/recordings"),
    ("post", "/v1/recordings"),
    ("get", "/v1/recordings/{id}"),
    ("post", "/v1/recordings/{id}/stop"),
    ("get", "/v1/recordings/{id}/file"),
    ("get", "/v1/estimates/stream"),
    ("get", "/v1/stream"),
    ("get", "/foxglove"),
    ("post", "/v1/compute/calibration"),
    ("post", "/v1/compute/force"),
    ("post", "/v1/compute/localize"),
    ("post", "/v1/compute/trace"),
    ("post", "/v1/sim/faults"),
    ("get", "/v1/sim/arm"),
    ("post", "/v1/sim/arm"),
    ("get", "/"),
    ("get", "/dashboard/{file}"),
    ("get", "/metrics"),
    ("get", "/openapi.yaml"),
    ("get", "/docs"),
];

/// The OpenAPI document, as served.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

/// Longest any request may take (a large compute body), s.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(60);

pub type AppState = Arc<State>;

/// The whole API.
pub fn router(state: AppState) -> Router {
    let big = state.config.max_body;
    let small = DefaultBodyLimit::max(SMALL_BODY);
    let large = DefaultBodyLimit::max(big);
    let api = Router::new()
        .route("/v1/health", get(hand::health))
        .route("/v1/hand", get(hand::get_hand))
        .route("/v1/hand/enable", post(hand::enable))
        .route("/v1/hand/disable", post(hand::disable))
        .route("/v1/hand/estop", post(hand::estop))
        .route("/v1/hand/recover", post(hand::recover))
        .route("/v1/hand/pose", axum::routing::put(hand::put_pose))
        .route("/v1/model", get(hand::get_model).put(hand::put_model))
        .route("/v1/model/urdf", get(model_export::get_urdf))
        .route("/v1/estimates/latest", get(hand::latest_estimates))
        .route("/v1/calibrations/{id}", get(calibrations::get_calibration))
        .route(
            "/v1/calibrations/{id}/activate",
            post(calibrations::activate_calibration),
        )
        .route("/v1/jobs", get(jobs::list_jobs).post(jobs::create_job))
        .route("/v1/jobs/{id}", get(jobs::get_job))
        .route("/v1/jobs/{id}/cancel", post(jobs::cancel_job))
        .route("/v1/jobs/{id}/renew", post(jobs::renew_job))
        .route("/v1/jobs/{id}/truth", post(jobs::post_truth))
        .route("/v1/sim/faults", post(sim::inject))
        .route("/v1/sim/arm", get(arm::get_arm).post(arm::post_arm))
        .route("/", get(dashboard::index))
        .route("/dashboard/{file}", get(dashboard::file))
        .route("/metrics", get(metrics::metrics))
        .route("/openapi.yaml", get(openapi))
        .layer(small);
    let compute = Router::new()
        .route("/v1/compute/calibration", post(compute::calibration))
        .route("/v1/compute/force", post(compute::force))
        .route("/v1/compute/localize", post(compute::localize))
        .route("/v1/compute/trace", post(compute::trace))
        // An uploaded recording is as large as a compute body.
        .route(
            "/v1/calibrations",
            get(calibrations::list_calibrations).post(calibrations::create_calibration),
        )
        .layer(large);
    let docs: Router<AppState> = utoipa_swagger_ui::SwaggerUi::new("/docs")
        .config(utoipa_swagger_ui::Config::from("/openapi.yaml"))
        .into();
    // Streams are long-lived: no request timeout on them.
    let streams = Router::new()
        .route("/v1/stream", get(stream::stream))
        .route("/v1/estimates/stream", get(stream::sse))
        .merge(foxglove::routes())
        .layer(small);
    let timed = Router::new()
        .merge(api)
        .merge(compute)
        .merge(recordings::routes())
        .merge(docs)
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            REQUEST_TIMEOUT,
        ));
    Router::new()
        .merge(timed)
        .merge(streams)
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            auth::require_token,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            metrics::count,
        ))
        .layer(CatchPanicLayer::custom(panic_response))
        .layer(tower_http::trace::TraceLayer::new_for_http().on_failure(log_failure))
        .with_state(state)
}

/// Logs a 5xx, but not a 503 refusal at a cap (a flood of them would flood
/// the log; `/metrics` counts them).
fn log_failure(
    class: tower_http::classify::ServerErrorsFailureClass,
    latency: Duration,
    _: &tracing::Span,
) {
    use tower_http::classify::ServerErrorsFailureClass as F;
    match class {
        F::StatusCode(StatusCode::SERVICE_UNAVAILABLE) => {}
        F::StatusCode(status) => {
            tracing::error!(%status, latency_ms = latency.as_millis(), "response failed")
        }
        F::Error(e) => {
            tracing::error!(error = %e, latency_ms = latency.as_millis(), "response failed")
        }
    }
}

async fn openapi() -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/yaml"),
        )],
        OPENAPI_YAML,
    )
        .into_response()
}

async fn not_found() -> ApiError {
    ApiError::new(
        StatusCode::NOT_FOUND,
        "unknown_route",
        "no such endpoint; see /openapi.yaml or /docs",
    )
}

async fn method_not_allowed() -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        "this endpoint does not take that method; see /openapi.yaml",
    )
}

fn panic_response(_: Box<dyn std::any::Any + Send + 'static>) -> Response {
    tracing::error!("a request handler panicked (a bug)");
    ApiError::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        "internal",
        "internal error (a bug in handd; the daemon keeps running)",
    )
    .into_response()
}
