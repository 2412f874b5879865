//! The dashboard: one page served from assets embedded in the
//! binary (no separate server, no CDN, works offline) at `/`.
//!
//! The page is a client of the public API and `/v1/stream` only: it is also
//! the reference browser client. It subscribes to the estimates at a low
//! rate (the stream decimates exactly), so it stays light at any sensor
//! rate. The page itself carries no data, so it is served without the token;
//! it asks for the token when the API answers 401 and sends it as
//! `Authorization: Bearer` (and `?token=` on the WebSocket).
//!
//! | asset | what |
//! |---|---|
//! | `assets/index.html` | the layout |
//! | `assets/app.js` | stream client, plots (canvas), finger kinematics, jobs |
//! | `assets/style.css` | the look |

use axum::extract::Path;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

const INDEX: &str = include_str!("assets/index.html");
const APP: &str = include_str!("assets/app.js");
const STYLE: &str = include_str!("assets/style.css");

/// Whether `path` is one of the dashboard's public (token-free) paths.
pub fn is_public(path: &str) -> bool {
    path == "/" || path.starts_with("/dashboard/")
}

/// `GET /`.
pub async fn index() -> Response {
    asset("text/html; charset=utf-8", INDEX)
}

/// `GET /dashboard/{file}`.
pub async fn file(Path(name): Path<String>) -> Response {
    match name.as_str() {
        "app.js" => asset("text/javascript; charset=utf-8", APP),
        "style.css" => asset("text/css; charset=utf-8", STYLE),
        _ => crate::api::ApiError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            format!("no dashboard asset {name:?}"),
        )
        .into_response(),
    }
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            // Served from the binary: a new daemon may bring a new page.
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        body,
    )
        .into_response()
}
