//! `GET /foxglove`: the Foxglove WebSocket protocol (one of the live
//! streams), so Foxglove and Lichtblick plot and show the hand live.
//!
//! The protocol itself (channels, schemas, messages, the binary frame) is
//! [`crate::streams::foxglove`]; this is the session. On connect the server
//! sends `serverInfo` and one `advertise` of every channel. A `subscribe`
//! takes a hub [`Interest`] in each topic a subscribed channel needs, held
//! only while some subscription needs it; the hub's rendered payloads
//! (`Published::data()`, rendered once for all clients) go out as
//! MessageData frames. The session reads the hub's ring at its own pace: a
//! client that falls more than the ring behind loses the oldest messages
//! and gets a `status` warning with the count. Client messages over 64 KiB
//! close the connection (1009); pings every 15 s, 45 s of client silence
//! or a send blocked for 30 s end the session, and so does staying the
//! subscribe timeout without a subscription (1008). Each session holds one
//! of the daemon's session slots ([`super::limits`]); with none free, 503.
//!
//! Auth is the HTTP API's (the bearer header, or `?token=` from browsers).
//! Mount [`routes`] outside the request timeout.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::atomic::Ordering;
use std::sync::{Arc, PoisonError, RwLock};

use axum::extract::State;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use tokio::sync::broadcast::{self, error::RecvError, error::TryRecvError};
use tokio::time::Instant;

use super::AppState;
use super::error::ApiError;
use super::limits::{MaybePeer, SessionHold};
use super::ws::{self, IDLE_TIMEOUT, Incoming, PING_PERIOD, upgrade_required};
use crate::estimation::model::HandModel;
use crate::state::metrics::Endpoint;
use crate::streams::foxglove::{
    self as fg, ChannelSubscriptions, Channels, ClientMessage, Feed, Status,
};
use crate::streams::{Batch, Hub, Interest, Topic};

/// The path served.
pub const PATH: &str = "/foxglove";

/// Most payload bytes gathered before one flush to the socket.
const MAX_FLUSH_BYTES: usize = 256 * 1024;

/// `GET /foxglove` (a stream route: outside the request timeout).
pub async fn foxglove(
    State(s): State<AppState>,
    peer: MaybePeer,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Response {
    let ws = match ws {
        Ok(ws) => ws.protocols(fg::SUBPROTOCOLS),
        Err(e) => return upgrade_required(&e.body_text()),
    };
    // axum upgrades even when no subprotocol matched; Foxglove clients
    // always ask for one.
    if ws.selected_protocol().is_none() {
        let asked: Vec<String> = ws
            .requested_protocols()
            .map(|p| String::from_utf8_lossy(p.as_bytes()).into_owned())
            .collect();
        return ApiError::new(
            StatusCode::BAD_REQUEST,
            "unsupported_subprotocol",
            format!(
                "the Foxglove WebSocket protocol needs Sec-WebSocket-Protocol {} (asked for: {})",
                fg::SUBPROTOCOLS.join(" or "),
                if asked.is_empty() {
                    "none".to_string()
                } else {
                    asked.join(", ")
                }
            ),
        )
        .into_response();
    }
    let hold = match SessionHold::take(&s, peer, Endpoint::Foxglove) {
        Ok(h) => h,
        Err(refused) => return refused,
    };
    ws::configure(ws, MAX_FLUSH_BYTES).on_upgrade(move |socket| async move {
        let _hold = hold;
        session(socket, s).await;
    })
}

/// One client's channels, subscriptions and place on the hub's ring.
#[derive(Debug)]
struct Session {
    hub: Hub,
    /// The hand model in force, for the robot description.
    model: Arc<RwLock<HandModel>>,
    channels: Channels,
    subs: ChannelSubscriptions,
    interests: BTreeMap<Topic, Interest>,
    rx: Option<broadcast::Receiver<Batch>>,
    /// Per (channel, finger): the last sequence number sent, and whether
    /// the ring lagged since.
    last: HashMap<(u32, Option<usize>), (u64, bool)>,
}

/// The answer to one client message: text messages, then binary frames.
#[derive(Debug, Default)]
struct Replies {
    texts: Vec<String>,
    frames: Vec<Vec<u8>>,
}

impl Replies {
    fn statuses(list: Vec<Status>) -> Replies {
        Replies {
            texts: list.iter().map(Status::to_json).collect(),
            frames: Vec::new(),
        }
    }
}

/// What one pass over the ring produced.
#[derive(Debug, Default)]
struct Outgoing {
    frames: Vec<Vec<u8>>,
    bytes: usize,
    /// Messages skipped per channel because the client fell behind.
    dropped: BTreeMap<u32, u64>,
}

impl Session {
    fn new(hub: Hub, model: Arc<RwLock<HandModel>>) -> Session {
        let channels = if hub.has_sim_truth() {
            Channels::with_sim_truth(hub.fingers())
        } else {
            Channels::new(hub.fingers())
        };
        Session {
            hub,
            model,
            channels,
            subs: ChannelSubscriptions::default(),
            interests: BTreeMap::new(),
            rx: None,
            last: HashMap::new(),
        }
    }

    /// The hand's URDF now.
    fn urdf(&self) -> Result<String, crate::export::UrdfError> {
        let model = self.model.read().unwrap_or_else(PoisonError::into_inner);
        crate::export::urdf(&model, crate::export::urdf::DEFAULT_ROBOT_NAME)
    }

    /// Answers one text message of the client.
    fn handle_text(&mut self, text: &str) -> Replies {
        match fg::parse_client(text) {
            Ok(ClientMessage::Subscribe(list)) => {
                let rd = self.channels.robot_description();
                let before = self.subs.of_channel(rd);
                let errors = self.subs.subscribe(&self.channels, &list);
                self.follow_subscriptions();
                let mut replies = Replies::statuses(errors);
                // A new subscription to the robot description gets it at once
                // (it changes only with the model).
                if let Some(sub) = self.subs.of_channel(rd).filter(|_| before.is_none()) {
                    match self.urdf() {
                        Ok(urdf) => replies.frames.push(fg::message_data(
                            sub,
                            fg::timestamp_ns(crate::link::unix_now()),
                            fg::robot_description(&urdf).as_bytes(),
                        )),
                        Err(e) => replies.texts.push(
                            Status::error(format!("{}: {e}", fg::ROBOT_DESCRIPTION)).to_json(),
                        ),
                    }
                }
                replies
            }
            Ok(ClientMessage::Unsubscribe(ids)) => {
                let warnings = self.subs.unsubscribe(&ids);
                self.follow_subscriptions();
                Replies::statuses(warnings)
            }
            Ok(ClientMessage::GetParameters { names, id }) => {
                let wanted = names.is_empty() || names.iter().any(|n| n == fg::ROBOT_DESCRIPTION);
                let mut params = Vec::new();
                let mut replies = Replies::default();
                if wanted {
                    match self.urdf() {
                        Ok(urdf) => params.push((fg::ROBOT_DESCRIPTION.to_string(), urdf.into())),
                        Err(e) => replies.texts.push(
                            Status::error(format!("{}: {e}", fg::ROBOT_DESCRIPTION)).to_json(),
                        ),
                    }
                }
                replies
                    .texts
                    .push(fg::parameter_values(&params, id.as_deref()));
                replies
            }
            Ok(ClientMessage::Unsupported(op)) => Replies::statuses(vec![Status::error(format!(
                "{op}: not supported by this server (it streams, and its parameters, {}, can be read, not set)",
                fg::ROBOT_DESCRIPTION
            ))]),
            Err(e) => Replies::statuses(vec![Status::error(e.to_string())]),
        }
    }

    /// Takes and releases interests and the ring to match the subscriptions.
    fn follow_subscriptions(&mut self) {
        let needed: BTreeSet<Topic> = self
            .subs
            .feeds(&self.channels)
            .into_iter()
            .filter_map(Feed::hub_topic)
            .collect();
        self.interests.retain(|t, _| needed.contains(t));
        for t in needed {
            self.interests
                .entry(t)
                .or_insert_with(|| self.hub.interest(t));
        }
        let subs = &self.subs;
        self.last.retain(|(c, _), _| subs.of_channel(*c).is_some());
        if self.subs.is_empty() {
            self.rx = None;
        } else if self.rx.is_none() {
            self.rx = Some(self.hub.subscribe());
        }
    }

    /// Waits for the next batch on the ring, frames it and whatever else is
    /// already there. `false` when the hub has stopped. Cancel-safe (the
    /// only wait is the ring's); without subscriptions it waits forever.
    async fn next(&mut self, out: &mut Outgoing) -> bool {
        let Some(rx) = self.rx.as_mut() else {
            return std::future::pending().await;
        };
        let first = rx.recv().await;
        if !self.take(first, out) {
            return false;
        }
        while out.bytes < MAX_FLUSH_BYTES {
            let Some(rx) = self.rx.as_mut() else { break };
            let r = match rx.try_recv() {
                Ok(b) => Ok(b),
                Err(TryRecvError::Lagged(n)) => Err(RecvError::Lagged(n)),
                Err(TryRecvError::Closed) => Err(RecvError::Closed),
                Err(TryRecvError::Empty) => break,
            };
            if !self.take(r, out) {
                return false;
            }
        }
        true
    }

    fn take(&mut self, r: Result<Batch, RecvError>, out: &mut Outgoing) -> bool {
        match r {
            Ok(batch) => {
                for p in batch.iter() {
                    self.frame(p, out);
                }
                true
            }
            Err(RecvError::Lagged(_)) => {
                for v in self.last.values_mut() {
                    v.1 = true;
                }
                true
            }
            Err(RecvError::Closed) => false,
        }
    }

    fn frame(&mut self, p: &crate::streams::Published, out: &mut Outgoing) {
        let Some(channel) = self.channels.route_topic(p.topic, p.finger) else {
            return;
        };
        let Some(sub) = self.subs.of_channel(channel) else {
            return;
        };
        let key = (channel, p.finger);
        if let Some(&(last, true)) = self.last.get(&key)
            && p.seq > last + 1
        {
            *out.dropped.entry(channel).or_default() += p.seq - last - 1;
        }
        self.last.insert(key, (p.seq, false));
        let data = p.data().as_bytes();
        out.bytes += data.len();
        out.frames
            .push(fg::message_data(sub, fg::timestamp_ns(p.t), data));
    }

    /// The warning for messages skipped because the client fell behind.
    fn dropped_status(&self, dropped: &BTreeMap<u32, u64>) -> Option<Status> {
        let total: u64 = dropped.values().sum();
        if total == 0 {
            return None;
        }
        self.hub
            .counters()
            .dropped
            .fetch_add(total, Ordering::Relaxed);
        let per: Vec<String> = dropped
            .iter()
            .filter_map(|(c, n)| Some(format!("{} {n}", self.channels.get(*c)?.topic)))
            .collect();
        Some(Status::warning(format!(
            "this client fell behind the live data: {total} messages skipped ({}); newest data follows",
            per.join(", ")
        )))
    }
}

async fn session(socket: WebSocket, s: AppState) {
    let (mut socket, mut from_client, _reader) = ws::split(socket, "foxglove");
    let mut session = Session::new(s.hub.clone(), s.model.clone());
    let meta = BTreeMap::from([
        (
            "fingers".to_string(),
            session.channels.fingers().to_string(),
        ),
        (
            "sample_rate_hz".to_string(),
            s.hub.sample_rate_hz().to_string(),
        ),
        ("version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
    ]);
    let session_id = format!("{:.0}", s.started_at * 1e3);
    let hello = [
        fg::server_info("handd", &session_id, &meta),
        session.channels.advertise(),
    ];
    for m in hello {
        if ws::send(&mut socket, [Message::Text(m.into())], "foxglove")
            .await
            .is_err()
        {
            return;
        }
    }
    let mut ping = tokio::time::interval_at(Instant::now() + PING_PERIOD, PING_PERIOD);
    let mut heard = Instant::now();
    let mut out = Outgoing::default();
    let mut unused = ws::Unused::new(s.limits.net.subscribe_timeout);
    loop {
        tokio::select! {
            () = unused.expired() => {
                ws::close_unused(&mut socket, &s.limits).await;
                return;
            }
            () = s.shutdown.cancelled() => {
                ws::close(&mut socket, ws::CLOSE_GOING_AWAY, "the daemon is stopping").await;
                return;
            }
            m = from_client.recv() => {
                let m = match m {
                    None => return,
                    Some(Incoming::Message(m)) => m,
                    Some(Incoming::Failed { too_big }) => {
                        if too_big {
                            ws::close(&mut socket, ws::CLOSE_TOO_BIG, "message over 64 KiB").await;
                        }
                        return;
                    }
                };
                heard = Instant::now();
                let replies = match m {
                    Message::Text(t) => {
                        let replies = session.handle_text(t.as_str());
                        unused.follow(!session.subs.is_empty(), false);
                        replies
                    }
                    Message::Binary(_) => {
                        Replies::statuses(vec![Status::error(fg::ClientError::Binary.to_string())])
                    }
                    Message::Close(_) => return,
                    Message::Ping(_) | Message::Pong(_) => Replies::default(),
                };
                let replies: Vec<Message> = replies
                    .texts
                    .into_iter()
                    .map(|r| Message::Text(r.into()))
                    .chain(replies.frames.into_iter().map(|f| Message::Binary(f.into())))
                    .collect();
                if ws::send(&mut socket, replies, "foxglove").await.is_err() {
                    return;
                }
            }
            more = session.next(&mut out) => {
                if !more {
                    ws::close(&mut socket, ws::CLOSE_GOING_AWAY, "the stream ended").await;
                    return;
                }
                let warning = session
                    .dropped_status(&out.dropped)
                    .map(|w| Message::Text(w.to_json().into()));
                let messages: Vec<Message> = warning
                    .into_iter()
                    .chain(out.frames.drain(..).map(|f| Message::Binary(f.into())))
                    .collect();
                let r = ws::send(&mut socket, messages, "foxglove").await;
                out.bytes = 0;
                out.dropped.clear();
                if r.is_err() {
                    return;
                }
            }
            _ = ping.tick() => {
                if heard.elapsed() > IDLE_TIMEOUT {
                    ws::close(&mut socket, ws::CLOSE_GOING_AWAY, "no answer to pings").await;
                    return;
                }
                if ws::send(&mut socket, [Message::Ping(Default::default())], "foxglove").await.is_err() {
                    return;
                }
            }
        }
    }
}
