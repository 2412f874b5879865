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
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::timeout::TimeoutLayer;

use crate::config::SMALL_BODY;
use crate::state::State;
pub use error::{ApiError, parse_value};

/// How a route is served.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Serving {
    /// A body of at most `SMALL_BODY`, within the request timeout.
    Small,
    /// A body of at most the configured `max_body` (a compute body, an
    /// uploaded recording), within the request timeout.
    Large,
    /// Long-lived (a WebSocket or an event stream): a small body, no
    /// request timeout; a browser opens it, so the token may come as a
    /// query parameter.
    Stream,
    /// The Swagger UI's page (and its assets below it), within the request
    /// timeout.
    Docs,
}

/// The route table, written once: `ROUTES` and `ROUTE_SERVING` for the
/// checks and the token rule, and the routes [`router`] serves.
macro_rules! route_table {
    ($( $method:ident $path:expr => $serving:ident $(($handler:expr))?; )*) => {
        /// Every route served, as `(method, path)` in OpenAPI's path syntax,
        /// in the order of the table the router is built from; the
        /// route-drift test checks it against `openapi.yaml` and the router.
        pub const ROUTES: &[(&str, &str)] = &[$((stringify!($method), $path)),*];

        /// How each route of [`ROUTES`] is served, in the same order.
        pub const ROUTE_SERVING: &[Serving] = &[$(Serving::$serving),*];

        /// Each route with its handler, by how it is served (the docs are
        /// the Swagger UI's router, merged on their own).
        fn routed() -> [Router<AppState>; 3] {
            let [mut small, mut large, mut streams] =
                [Router::new(), Router::new(), Router::new()];
            $($(
                let r = axum::routing::$method($handler);
                match Serving::$serving {
                    Serving::Small => small = small.route($path, r),
                    Serving::Large => large = large.route($path, r),
                    Serving::Stream => streams = streams.route($path, r),
                    Serving::Docs => unreachable!("the docs have no handler here"),
                }
            )?)*
            [small, large, streams]
        }
    };
}

route_table! {
    get "/v1/health" => Small(hand::health);
    get "/v1/hand" => Small(hand::get_hand);
    post "/v1/hand/enable" => Small(hand::enable);
    post "/v1/hand/disable" => Small(hand::disable);
    post "/v1/hand/estop" => Small(hand::estop);
    post "/v1/hand/recover" => Small(hand::recover);
    put "/v1/hand/pose" => Small(hand::put_pose);
    get "/v1/model" => Small(hand::get_model);
    put "/v1/model" => Small(hand::put_model);
    get "/v1/model/urdf" => Small(model_export::get_urdf);
    // An uploaded recording is as large as a compute body.
    get "/v1/calibrations" => Large(calibrations::list_calibrations);
    post "/v1/calibrations" => Large(calibrations::create_calibration);
    get "/v1/calibrations/{id}" => Small(calibrations::get_calibration);
    post "/v1/calibrations/{id}/activate" => Small(calibrations::activate_calibration);
    get "/v1/jobs" => Small(jobs::list_jobs);
    post "/v1/jobs" => Small(jobs::create_job);
    get "/v1/jobs/{id}" => Small(jobs::get_job);
    post "/v1/jobs/{id}/cancel" => Small(jobs::cancel_job);
    post "/v1/jobs/{id}/renew" => Small(jobs::renew_job);
    post "/v1/jobs/{id}/truth" => Small(jobs::post_truth);
    get "/v1/estimates/latest" => Small(hand::latest_estimates);
    get "/v1/recordings" => Small(recordings::list);
    post "/v1/recordings" => Small(recordings::create);
    get "/v1/recordings/{id}" => Small(recordings::one);
    post "/v1/recordings/{id}/stop" => Small(recordings::stop);
    get "/v1/recordings/{id}/file" => Small(recordings::file);
    get "/v1/estimates/stream" => Stream(stream::sse);
    get "/v1/stream" => Stream(stream::stream);
    get foxglove::PATH => Stream(foxglove::foxglove);
    post "/v1/compute/calibration" => Large(compute::calibration);
    post "/v1/compute/force" => Large(compute::force);
    post "/v1/compute/localize" => Large(compute::localize);
    post "/v1/compute/trace" => Large(compute::trace);
    post "/v1/sim/faults" => Small(sim::inject);
    get "/v1/sim/arm" => Small(arm::get_arm);
    post "/v1/sim/arm" => Small(arm::post_arm);
    get "/" => Small(dashboard::index);
    get "/dashboard/{file}" => Small(dashboard::file);
    get "/metrics" => Small(metrics::metrics);
    get "/openapi.yaml" => Small(openapi);
    get DOCS_PATH => Docs;
}

/// Where the Swagger UI is served.
const DOCS_PATH: &str = "/docs";

/// Whether `method` `path` is a long-lived stream of [`ROUTES`].
pub fn is_stream(method: &str, path: &str) -> bool {
    ROUTES
        .iter()
        .zip(ROUTE_SERVING)
        .any(|(&(m, p), &s)| s == Serving::Stream && m.eq_ignore_ascii_case(method) && p == path)
}

/// The OpenAPI document, as served.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

/// Longest any request may take (a large compute body), s.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(60);

pub type AppState = Arc<State>;

/// The whole API.
pub fn router(state: AppState) -> Router {
    let [small_routes, large_routes, stream_routes] = routed();
    let small = DefaultBodyLimit::max(SMALL_BODY);
    let large = DefaultBodyLimit::max(state.config.max_body);
    let docs: Router<AppState> = utoipa_swagger_ui::SwaggerUi::new(DOCS_PATH)
        .config(utoipa_swagger_ui::Config::from("/openapi.yaml"))
        .into();
    let timed = Router::new()
        .merge(small_routes.layer(small))
        .merge(large_routes.layer(large))
        .merge(docs)
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            REQUEST_TIMEOUT,
        ));
    // Streams are long-lived: no request timeout on them.
    let streams = stream_routes.layer(small);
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
