//! The bearer token: when one is configured, every request but
//! `GET /v1/health` and the dashboard's page and assets (which carry no
//! data) must carry `Authorization: Bearer <token>`. Only where a browser
//! cannot set that header — the WebSocket upgrades (`/v1/stream`,
//! `/foxglove`) and Server-Sent Events (`/v1/estimates/stream`) — may the
//! token come as a `token` query parameter instead; anywhere else a query
//! token is refused (401), so that tokens stay out of the URLs that logs,
//! histories and `Referer` headers keep. Compared in constant time.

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
    if from_query.is_some() && !takes_query_token(req.method(), req.uri().path()) {
        return unauthorized(
            "a token in the URL is accepted only by /v1/stream, /foxglove and \
             /v1/estimates/stream (where browsers cannot send headers); send it as the \
             header Authorization: Bearer <token>",
        );
    }
    let ok = from_header
        .or(from_query)
        .is_some_and(|given| matches(given, token));
    if ok {
        next.run(req).await
    } else {
        unauthorized("this daemon needs a token: Authorization: Bearer <token>")
    }
}

/// The routes a browser reaches without being able to set a header: the
/// WebSocket upgrades and the event stream (the stream routes of the route
/// table).
fn takes_query_token(method: &Method, path: &str) -> bool {
    super::is_stream(method.as_str(), path)
}

fn unauthorized(message: &str) -> Response {
    let mut r = ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", message).into_response();
    r.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        axum::http::HeaderValue::from_static("Bearer"),
    );
    r
}

/// Constant-time equality (the length is not secret).
fn matches(given: &str, token: &str) -> bool {
    given.len() == token.len() && bool::from(given.as_bytes().ct_eq(token.as_bytes()))
}

#[cfg(test)]
mod tests {
    use axum::http::Method;

    #[test]
    fn only_browser_streams_take_a_query_token() {
        for p in ["/v1/stream", "/foxglove", "/v1/estimates/stream"] {
            assert!(super::takes_query_token(&Method::GET, p), "{p}");
            assert!(!super::takes_query_token(&Method::POST, p), "POST {p}");
        }
        for p in [
            "/v1/jobs",
            "/v1/hand",
            "/metrics",
            "/v1/stream/",
            "/foxglove/x",
            "/",
        ] {
            assert!(!super::takes_query_token(&Method::GET, p), "{p}");
        }
    }

    #[test]
    fn compares_exactly() {
        assert!(super::matches("0123456789abcdef", "0123456789abcdef"));
        assert!(!super::matches("0123456789abcdeF", "0123456789abcdef"));
        assert!(!super::matches("0123456789abcde", "0123456789abcdef"));
        assert!(!super::matches("", "0123456789abcdef"));
    }
}
