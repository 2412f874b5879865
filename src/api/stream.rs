//! `GET /v1/stream` (WebSocket, JSON) and `GET /v1/estimates/stream`
//! (Server-Sent Events): the live messages of the hub, as described by
//! `api/asyncapi.yaml`.
//!
//! A session reads the hub's ring at its own pace and writes to its socket;
//! the hub never waits for it. While a send is blocked (the client does not
//! read) the ring moves on, and the client later gets the newest data and a
//! `dropped` notice. A send blocked for [`ws::SEND_TIMEOUT`], a client silent
//! for [`IDLE_TIMEOUT`] (pings go out every [`PING_PERIOD`]), a client
//! frame over [`ws::MAX_CLIENT_MESSAGE`], or a WebSocket session that stays
//! the subscribe timeout without a subscription (a successful `publish` or
//! `command` counts as use) ends the session. Each session holds one of the
//! daemon's session slots ([`super::limits`]); with none free, 503.

use std::convert::Infallible;

use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use futures_util::stream::Stream;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use tokio::time::Instant;

use super::AppState;
use super::error::{ApiError, JsonBody, Query};
use super::limits::{MaybePeer, SessionHold};
pub use super::ws::upgrade_required;
use super::ws::{self, IDLE_TIMEOUT, Incoming, PING_PERIOD, Sender};
use crate::state::metrics::Endpoint;
use crate::streams::Topic;
use crate::streams::subscription::{Frame, Subscribed, Subscription};

/// Most bytes gathered into one outgoing frame.
const MAX_FRAME_BYTES: usize = 256 * 1024;

/// `GET /v1/stream`.
pub async fn stream(
    State(s): State<AppState>,
    peer: MaybePeer,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Response {
    let ws = match ws {
        Ok(ws) => ws,
        Err(e) => return upgrade_required(&e.body_text()),
    };
    let hold = match SessionHold::take(&s, peer, Endpoint::Stream) {
        Ok(h) => h,
        Err(refused) => return refused,
    };
    ws::configure(ws, MAX_FRAME_BYTES).on_upgrade(move |socket| async move {
        let _hold = hold;
        session(socket, s).await;
    })
}

async fn session(socket: WebSocket, s: AppState) {
    let (mut socket, mut from_client, _reader) = ws::split(socket, "stream");
    run_session(&mut socket, &mut from_client, &s).await;
}

async fn run_session(
    socket: &mut Sender,
    from_client: &mut tokio::sync::mpsc::Receiver<Incoming>,
    s: &AppState,
) {
    let mut sub = Subscription::new(s.hub.clone());
    let hello = Reply::Hello {
        version: env!("CARGO_PKG_VERSION"),
        topics: Topic::STREAMED
            .iter()
            .filter(|t| **t != Topic::SimTruth || s.hub.has_sim_truth())
            .map(|t| t.name())
            .collect(),
        fingers: s.hub.fingers(),
        rate_hz: s.hub.sample_rate_hz(),
    };
    if send(socket, hello.to_text()).await.is_err() {
        return;
    }
    let mut ping = tokio::time::interval_at(Instant::now() + PING_PERIOD, PING_PERIOD);
    let mut heard = Instant::now();
    let mut frame = Frame::default();
    let mut unused = ws::Unused::new(s.limits.net.subscribe_timeout);
    loop {
        tokio::select! {
            () = unused.expired() => {
                ws::close_unused(socket, &s.limits).await;
                return;
            }
            () = s.shutdown.cancelled() => {
                ws::close(socket, ws::CLOSE_GOING_AWAY, "the daemon is stopping").await;
                return;
            }
            m = from_client.recv() => {
                let m = match m {
                    None => return,
                    Some(Incoming::Message(m)) => m,
                    Some(Incoming::Failed { too_big }) => {
                        if too_big {
                            ws::close(socket, ws::CLOSE_TOO_BIG, "message over 64 KiB").await;
                        }
                        return;
                    }
                };
                heard = Instant::now();
                let reply = match m {
                    Message::Text(t) => {
                        let reply = handle(s, &mut sub, t.as_str()).await;
                        // A publish or a command is a use of the session too.
                        let used = matches!(reply, Some(Reply::Ok { .. }));
                        unused.follow(!sub.is_empty(), used);
                        reply
                    }
                    Message::Binary(_) => Some(error_op(None, None, "invalid_request", "send JSON in text frames")),
                    Message::Close(_) => return,
                    Message::Ping(_) | Message::Pong(_) => None,
                };
                if let Some(r) = reply
                    && send(socket, r.to_text()).await.is_err()
                {
                    return;
                }
            }
            more = sub.next(&mut frame, MAX_FRAME_BYTES) => {
                if !more {
                    ws::close(socket, ws::CLOSE_GOING_AWAY, "the stream ended").await;
                    return;
                }
                if send(socket, frame.take()).await.is_err() {
                    return;
                }
            }
            _ = ping.tick() => {
                if heard.elapsed() > IDLE_TIMEOUT {
                    ws::close(socket, ws::CLOSE_GOING_AWAY, "no answer to pings").await;
                    return;
                }
                if ws::send(socket, [Message::Ping(Default::default())], "stream").await.is_err() {
                    return;
                }
            }
        }
    }
}

async fn send(socket: &mut Sender, text: String) -> Result<(), ()> {
    ws::send(socket, [Message::Text(text.into())], "stream").await
}

/// A message of the server's own (`api/schemas/server/`), not a topic's:
/// `op` first, then the fields in order, then the client's `id` when its
/// message had one.
#[derive(Debug, Serialize)]
#[serde(tag = "op", rename_all = "snake_case")]
enum Reply {
    Hello {
        version: &'static str,
        topics: Vec<&'static str>,
        fingers: usize,
        rate_hz: f64,
    },
    Subscribed {
        topics: Vec<&'static str>,
        fingers: Vec<usize>,
        rate_hz: f64,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<Value>,
    },
    Unsubscribed {
        topics: Vec<&'static str>,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<Value>,
    },
    Ok {
        request: &'static str,
        data: Value,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<Value>,
    },
    Error {
        /// The op answered, when the message named one.
        request: Option<String>,
        code: String,
        message: String,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<Value>,
    },
}

impl Reply {
    fn to_text(&self) -> String {
        // Only string keys and JSON values: it cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// What a client may send.
#[derive(Debug, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
enum ClientOp {
    Subscribe {
        #[serde(default)]
        id: Option<Value>,
        topics: Vec<String>,
        #[serde(default)]
        fingers: Option<Vec<usize>>,
        #[serde(default)]
        rate_hz: Option<f64>,
    },
    Unsubscribe {
        #[serde(default)]
        id: Option<Value>,
        #[serde(default)]
        topics: Option<Vec<String>>,
    },
    Publish {
        #[serde(default)]
        id: Option<Value>,
        topic: String,
        data: Value,
    },
    Command {
        #[serde(default)]
        id: Option<Value>,
        command: String,
    },
}

/// The answer to one client message, if any.
async fn handle(s: &AppState, sub: &mut Subscription, text: &str) -> Option<Reply> {
    let v: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => {
            return Some(error_op(
                None,
                None,
                "invalid_request",
                format!("not JSON: {e}"),
            ));
        }
    };
    let id = v.get("id").cloned();
    let op = v.get("op").and_then(Value::as_str).map(str::to_string);
    let parsed: ClientOp = match serde_json::from_value(v) {
        Ok(p) => p,
        Err(e) => {
            return Some(error_op(
                id,
                op.as_deref(),
                "invalid_request",
                format!("{e}; ops are subscribe, unsubscribe, publish, command"),
            ));
        }
    };
    Some(match parsed {
        ClientOp::Subscribe {
            id,
            topics,
            fingers,
            rate_hz,
        } => match streamed_topics(&topics, s.hub.has_sim_truth()).and_then(|t| {
            sub.subscribe(&t, fingers.as_deref(), rate_hz)
                .map_err(|e| e.to_string())
        }) {
            Ok(Subscribed {
                topics,
                fingers,
                rate_hz,
            }) => Reply::Subscribed {
                topics: topics.iter().map(|t| t.name()).collect(),
                fingers,
                rate_hz,
                id,
            },
            Err(m) => error_op(id, Some("subscribe"), "invalid_request", m),
        },
        ClientOp::Unsubscribe { id, topics } => {
            match streamed_topics(topics.as_deref().unwrap_or(&[]), true) {
                Ok(t) => {
                    let gone = sub.unsubscribe(&t);
                    Reply::Unsubscribed {
                        topics: gone.iter().map(|t| t.name()).collect(),
                        id,
                    }
                }
                Err(m) => error_op(id, Some("unsubscribe"), "invalid_request", m),
            }
        }
        ClientOp::Publish { id, topic, data } => {
            if topic != "pose" {
                error_op(
                    id,
                    Some("publish"),
                    "invalid_request",
                    format!("cannot publish {topic:?}; clients publish \"pose\""),
                )
            } else {
                answer(
                    id,
                    "publish",
                    super::hand::put_pose(State(s.clone()), JsonBody(data)).await,
                )
            }
        }
        ClientOp::Command { id, command } => {
            let r = match super::hand::HandAction::parse(&command) {
                Some(a) => super::hand::action(s, a).await,
                None => Err(ApiError::invalid(format!(
                    "unknown command {command:?}; commands are estop, enable, disable, recover"
                ))),
            };
            answer(id, "command", r)
        }
    })
}

/// The topics named, each one the stream offers (`sim_truth` only with the
/// simulated hand).
fn streamed_topics(names: &[String], sim: bool) -> Result<Vec<Topic>, String> {
    names
        .iter()
        .map(
            |n| match Topic::parse(n).filter(|t| Topic::STREAMED.contains(t)) {
                Some(Topic::SimTruth) if !sim => Err(
                    "topic \"sim_truth\" is the simulator's truth: the simulated hand only"
                        .to_string(),
                ),
                Some(t) => Ok(t),
                None => Err(format!(
                    "unknown topic {n:?}; topics are estimate, joints, raw, status, job, sim_truth"
                )),
            },
        )
        .collect()
}

/// A handler's answer to a `publish` or `command`, as the stream's `ok`
/// (the body the HTTP endpoint answers) or `error`.
fn answer<T: Serialize>(
    id: Option<Value>,
    request: &'static str,
    r: Result<axum::Json<T>, ApiError>,
) -> Reply {
    match r {
        Ok(axum::Json(data)) => Reply::Ok {
            request,
            data: serde_json::to_value(data).unwrap_or(Value::Null),
            id,
        },
        Err(e) => error_op(id, Some(request), &e.code, e.message),
    }
}

fn error_op(
    id: Option<Value>,
    request: Option<&str>,
    code: &str,
    message: impl Into<String>,
) -> Reply {
    Reply::Error {
        request: request.map(str::to_string),
        code: code.to_string(),
        message: message.into(),
        id,
    }
}

/// The query of `GET /v1/estimates/stream`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SseQuery {
    /// Comma-separated finger indices (default: all).
    fingers: Option<String>,
    /// Hz (default: the sensor rate).
    rate_hz: Option<f64>,
    /// Comma-separated topics (default: `estimate`).
    topics: Option<String>,
    #[serde(rename = "token")]
    _token: Option<String>,
}

/// `GET /v1/estimates/stream`: the same messages as Server-Sent Events.
pub async fn sse(
    State(s): State<AppState>,
    peer: MaybePeer,
    Query(q): Query<SseQuery>,
) -> Result<Response, ApiError> {
    let topics = match &q.topics {
        None => vec![Topic::Estimate],
        Some(t) => streamed_topics(&split_list("topics", t)?, s.hub.has_sim_truth())
            .map_err(ApiError::invalid)?,
    };
    let fingers = match &q.fingers {
        None => None,
        Some(f) => Some(
            split_list("fingers", f)?
                .iter()
                .map(|x| {
                    x.parse::<usize>().map_err(|_| {
                        ApiError::invalid(format!(
                            "fingers: {x:?} is not a finger index (use e.g. fingers=0,2)"
                        ))
                    })
                })
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let mut sub = Subscription::new(s.hub.clone());
    sub.subscribe(&topics, fingers.as_deref(), q.rate_hz)
        .map_err(|e| ApiError::invalid(e.to_string()))?;
    let hold = match SessionHold::take(&s, peer, Endpoint::Sse) {
        Ok(h) => h,
        Err(refused) => return Ok(refused),
    };
    let shutdown = s.shutdown.clone();
    Ok(Sse::new(events(sub, shutdown, hold))
        .keep_alive(KeepAlive::new().interval(PING_PERIOD).text("keepalive"))
        .into_response())
}

/// The entries of a comma-separated query list; an empty list or entry
/// (`fingers=`, `fingers=0,,2`) is refused: leave the parameter out for
/// its default.
fn split_list(name: &str, s: &str) -> Result<Vec<String>, ApiError> {
    let items: Vec<String> = s.split(',').map(str::to_string).collect();
    if items.iter().any(String::is_empty) {
        return Err(ApiError::invalid(format!(
            "{name}: an empty entry in {s:?}; list them as e.g. {name}=0,2, or leave {name} out \
             for the default"
        )));
    }
    Ok(items)
}

/// The session's events; `hold` (its slots) goes with the stream.
fn events(
    sub: Subscription,
    shutdown: tokio_util::sync::CancellationToken,
    hold: SessionHold,
) -> impl Stream<Item = Result<Event, Infallible>> {
    let queue: std::collections::VecDeque<String> = Default::default();
    futures_util::stream::unfold(
        (sub, queue, shutdown, hold),
        |(mut sub, mut queue, shutdown, hold)| async move {
            loop {
                if let Some(m) = queue.pop_front() {
                    return Some((Ok(sse_event(&m)), (sub, queue, shutdown, hold)));
                }
                let mut batch: Vec<String> = Vec::new();
                let more = tokio::select! {
                    () = shutdown.cancelled() => false,
                    more = sub.next(&mut batch, MAX_FRAME_BYTES) => more,
                };
                if !more {
                    return None;
                }
                queue.extend(batch);
            }
        },
    )
}

/// One message as an event: its topic as the event name and its `seq` as
/// the id; a `dropped` notice as event `dropped`.
fn sse_event(message: &str) -> Event {
    let e = Event::default().data(message);
    if message.starts_with("{\"op\"") {
        return e.event("dropped");
    }
    let topic = message
        .strip_prefix("{\"topic\":\"")
        .and_then(|r| r.split('"').next())
        .unwrap_or("message");
    let seq = message
        .split_once("\"seq\":")
        .and_then(|(_, r)| r.split(',').next())
        .unwrap_or("");
    e.event(topic).id(seq)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_are_op_first_and_id_last_when_given() {
        let hello = Reply::Hello {
            version: "1.2.3",
            topics: vec!["estimate", "status"],
            fingers: 3,
            rate_hz: 1000.0,
        };
        assert_eq!(
            hello.to_text(),
            r#"{"op":"hello","version":"1.2.3","topics":["estimate","status"],"fingers":3,"rate_hz":1000.0}"#
        );
        let subscribed = Reply::Subscribed {
            topics: vec!["joints"],
            fingers: vec![0, 2],
            rate_hz: 50.0,
            id: Some(Value::from(7)),
        };
        assert_eq!(
            subscribed.to_text(),
            r#"{"op":"subscribed","topics":["joints"],"fingers":[0,2],"rate_hz":50.0,"id":7}"#
        );
        let gone = Reply::Unsubscribed {
            topics: vec![],
            id: None,
        };
        assert_eq!(gone.to_text(), r#"{"op":"unsubscribed","topics":[]}"#);
        let ok = answer(
            Some(Value::from("a")),
            "publish",
            Ok(axum::Json(serde_json::json!({"x": 1}))),
        );
        assert_eq!(
            ok.to_text(),
            r#"{"op":"ok","request":"publish","data":{"x":1},"id":"a"}"#
        );
        // No op named: `request` is null, not absent; an id of null stays.
        let e = error_op(Some(Value::Null), None, "invalid_request", "not JSON");
        assert_eq!(
            e.to_text(),
            r#"{"op":"error","request":null,"code":"invalid_request","message":"not JSON","id":null}"#
        );
        let refused = answer::<Value>(None, "command", Err(ApiError::invalid("no")));
        assert_eq!(
            refused.to_text(),
            r#"{"op":"error","request":"command","code":"invalid_request","message":"no"}"#
        );
    }
}
