//! The HTTP side of the caps in [`crate::state::limits`]: the 503 of a
//! refused stream session, the request's peer, and a session's hold on its
//! slots.

use std::net::IpAddr;

use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::{ApiError, AppState};
use crate::config::NetLimits;
use crate::state::limits::{Peer, RETRY_AFTER_S, SessionSlot};
use crate::state::metrics::{Endpoint, Refused};

/// The 503 of a refused session.
fn session_refusal(why: Refused, net: &NetLimits) -> Response {
    let message = match why {
        Refused::AddressLimit => format!(
            "this address already has {} stream sessions open, the most one address may; \
             close one or retry later",
            net.max_sessions_per_address
        ),
        _ => format!(
            "the daemon already serves {} stream sessions, the most it takes; retry later",
            net.max_sessions
        ),
    };
    let mut r = ApiError::new(
        StatusCode::SERVICE_UNAVAILABLE,
        "too_many_sessions",
        message,
    )
    .into_response();
    r.headers_mut()
        .insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_S));
    r
}

/// The request's [`Peer`], if it came through the daemon's listener.
#[derive(Debug, Clone, Default)]
pub struct MaybePeer(pub Option<Peer>);

impl MaybePeer {
    pub fn ip(&self) -> Option<IpAddr> {
        self.0.as_ref().map(|p| p.addr.ip())
    }
}

impl FromRequestParts<AppState> for MaybePeer {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(parts: &mut Parts, _: &AppState) -> Result<Self, Self::Rejection> {
        Ok(MaybePeer(parts.extensions.get::<Peer>().cloned()))
    }
}

/// A stream session's hold on its slots: the session's own and its
/// connection's.
#[derive(Debug)]
pub struct SessionHold {
    _session: SessionSlot,
    _peer: MaybePeer,
}

impl SessionHold {
    /// Takes a session slot for `endpoint` for the client `peer`.
    pub fn take(
        s: &AppState,
        peer: MaybePeer,
        endpoint: Endpoint,
    ) -> Result<SessionHold, Response> {
        let session = s
            .limits
            .session(peer.ip(), endpoint)
            .map_err(|why| session_refusal(why, &s.limits.net))?;
        Ok(SessionHold {
            _session: session,
            _peer: peer,
        })
    }
}
