//! `GET /` and `GET /dashboard/{file}`: the dashboard's embedded page and
//! assets ([`crate::dashboard`]), without the token.

use axum::extract::Path;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::ApiError;
use crate::dashboard::{Asset, PAGE, asset};

/// `GET /`.
pub async fn index() -> Response {
    serve(PAGE)
}

/// `GET /dashboard/{file}`.
pub async fn file(Path(name): Path<String>) -> Response {
    match asset(&name) {
        Some(a) => serve(a),
        None => ApiError::new(
            StatusCode::NOT_FOUND,
            "not_found",
            format!("no dashboard asset {name:?}"),
        )
        .into_response(),
    }
}

fn serve(a: Asset) -> Response {
    (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(a.content_type),
            ),
            // Served from the binary: a new daemon may bring a new page.
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        a.body,
    )
        .into_response()
}
