//! The bearer token of the HTTP API: when one is configured, every request
//! but `GET /v1/health` and the dashboard's page and assets (which carry no
//! data) must carry `Authorization: Bearer <token>` (or, for
//! browsers' WebSockets, a `token` query parameter). Compared in constant
//! time.

use axum::extract::{Request, State};
use axum::http::{Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use subtle::ConstantTimeEq;

use super::{ApiError, AppState};

pub async fn require_token(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let Some(token) = state.config.token.as_deref() else {
        return next.run(req).await;
    };
    if req.method() == Method::GET
        && (req.uri().path() == "/v1/health" || crate::dashboard::is_public(req.uri().path()))
    {
        return next.run(req).await;
    }
    let from_header = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim);
    let from_query = req.uri().query().and_then(|q| {
        q.split('&')
            .filter_map(|kv| kv.split_once('='))
            .find(|(k, _)| *k == "token")
            .map(|(_, v)| v)
    });
    let ok = from_header
        .or(from_query)
        .is_some_and(|given| matches(given, token));
    if ok {
        next.run(req).await
    } else {
        let mut r = ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "this daemon needs a token: Authorization: Bearer <token>",
        )
        .into_response();
        r.headers_mut().insert(
            header::WWW_AUTHENTICATE,
            axum::http::HeaderValue::from_static("Bearer"),
        );
        r
    }
}

/// Constant-time equality (the length is not secret).
fn matches(given: &str, token: &str) -> bool {
    given.len() == token.len() && bool::from(given.as_bytes().ct_eq(token.as_bytes()))
}

#[cfg(test)]
mod tests {
    #[test]
    fn compares_exactly() {
        assert!(super::matches("0123456789abcdef", "0123456789abcdef"));
        assert!(!super::matches("0123456789abcdeF", "0123456789abcdef"));
        assert!(!super::matches("0123456789abcde", "0123456789abcdef"));
        assert!(!super::matches("", "0123456789abcdef"));
    }
}
