//! The Foxglove WebSocket protocol (ws-protocol v1; subprotocols
//! `foxglove.sdk.v1` and `foxglove.websocket.v1`) as plain functions and
//! values: the channel table of the hand, the server's JSON messages, the
//! client's JSON messages, the subscriptions of one session and the binary
//! MessageData frame. No sockets here; `api::foxglove` runs the session.
//!
//! # Channels
//!
//! Every channel is `json` encoded with a `jsonschema` schema (JSON Schema
//! text). Ids are fixed by the number of fingers `n`:
//!
//! | id | topic | schema | hub topic |
//! |---|---|---|---|
//! | 1 + 3i | `/finger{i}/estimate` | `handd.Estimate` | `estimate`, finger i |
//! | 2 + 3i | `/finger{i}/joints` | `handd.Joints` | `joints`, finger i |
//! | 3 + 3i | `/finger{i}/contact` | `handd.Contact` | `contact`, finger i |
//! | 1 + 3n | `/tf` | `foxglove.FrameTransforms` | `transforms`, every finger |
//! | 2 + 3n | `/status` | `handd.Status` | `status` |
//! | 3 + 3n | `/job` | `handd.Job` | `job` |
//!
//! # MessageData (server → client, binary, little-endian)
//!
//! | bytes | type | what |
//! |---|---|---|
//! | 1 | u8 | opcode `0x01` |
//! | 4 | u32 | subscription id (the client's) |
//! | 8 | u64 | timestamp, ns since the Unix epoch (the sample's time) |
//! | rest | u8[] | payload: the hub's rendered JSON, as is |
//!
//! The payload bytes are the hub's `Published::data()`, rendered once for
//! every client; this module only frames them.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use serde::Deserialize;
use serde_json::{Value, json};

use super::Topic;
use super::schemas::{Payload, bundled};

/// The subprotocols accepted, in order of preference.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// Opcode of the server's binary MessageData frame.
pub const OP_MESSAGE_DATA: u8 = 0x01;

/// Bytes before the payload in a MessageData frame.
pub const MESSAGE_DATA_HEADER: usize = 1 + 4 + 8;

/// Largest client message accepted, bytes; a larger one closes the
/// connection (1009, "message too big").
pub const MAX_CLIENT_MESSAGE: usize = 64 * 1024;

/// What feeds a channel: one of the hub's topics, seen as Foxglove sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Feed {
    Estimate,
    Joints,
    Contact,
    Transforms,
    Status,
    Job,
    /// The simulated hand only; its channels come after the hand-wide ones.
    SimTruth,
    /// The hand's URDF (`std_msgs/msg/String`), sent once to each
    /// subscription: the last channel.
    RobotDescription,
}

impl Feed {
    /// The hub topic that carries this feed (none for the robot
    /// description, which the session sends itself).
    pub fn hub_topic(self) -> Option<Topic> {
        Some(match self {
            Feed::Estimate => Topic::Estimate,
            Feed::Joints => Topic::Joints,
            Feed::Contact => Topic::Contact,
            Feed::Transforms => Topic::Transforms,
            Feed::Status => Topic::Status,
            Feed::Job => Topic::Job,
            Feed::SimTruth => Topic::SimTruth,
            Feed::RobotDescription => return None,
        })
    }

    /// The feed of a hub topic, if Foxglove gets it.
    pub fn of_topic(topic: Topic) -> Option<Feed> {
        Some(match topic {
            Topic::Estimate => Feed::Estimate,
            Topic::Joints => Feed::Joints,
            Topic::Contact => Feed::Contact,
            Topic::Transforms => Feed::Transforms,
            Topic::Status => Feed::Status,
            Topic::Job => Feed::Job,
            Topic::SimTruth => Feed::SimTruth,
            Topic::Raw => return None,
        })
    }

    /// The per-finger channels, in id order within a finger.
    const PER_FINGER: [Feed; 3] = [Feed::Estimate, Feed::Joints, Feed::Contact];
    /// The hand-wide channels, in id order after the fingers'.
    const HAND_WIDE: [Feed; 3] = [Feed::Transforms, Feed::Status, Feed::Job];

    fn schema_name(self) -> &'static str {
        match self {
            Feed::Estimate => "handd.Estimate",
            Feed::Joints => "handd.Joints",
            Feed::Contact => "handd.Contact",
            Feed::Transforms => "foxglove.FrameTransforms",
            Feed::Status => "handd.Status",
            Feed::Job => "handd.Job",
            Feed::SimTruth => "handd.SimTruth",
            Feed::RobotDescription => "std_msgs/msg/String",
        }
    }

    fn topic(self, finger: Option<usize>) -> String {
        match (self, finger) {
            (Feed::Estimate, Some(i)) => format!("/finger{i}/estimate"),
            (Feed::Joints, Some(i)) => format!("/finger{i}/joints"),
            (Feed::Contact, Some(i)) => format!("/finger{i}/contact"),
            (Feed::Transforms, _) => "/tf".to_string(),
            (Feed::Status, _) => "/status".to_string(),
            (Feed::Job, _) => "/job".to_string(),
            (Feed::SimTruth, Some(i)) => format!("/finger{i}/sim_truth"),
            (Feed::RobotDescription, _) => ROBOT_DESCRIPTION.to_string(),
            (f, None) => format!("/{f:?}").to_lowercase(),
        }
    }
}

/// One advertised channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub id: u32,
    pub topic: String,
    pub feed: Feed,
    /// The finger of a per-finger channel.
    pub finger: Option<usize>,
}

/// The channels of a hand with `fingers` fingers (the table in the module
/// doc), and the way from a hub message to its channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Channels {
    fingers: usize,
    sim_truth: bool,
    list: Vec<Channel>,
}

impl Channels {
    pub fn new(fingers: usize) -> Channels {
        Channels::build(fingers, false)
    }

    /// With the `/finger{i}/sim_truth` channels of the simulated hand, after
    /// the hand-wide ones (the other ids stay as [`Channels::new`] gives).
    pub fn with_sim_truth(fingers: usize) -> Channels {
        Channels::build(fingers, true)
    }

    fn build(fingers: usize, sim_truth: bool) -> Channels {
        let mut list = Vec::with_capacity(4 * fingers + 3);
        for i in 0..fingers {
            for feed in Feed::PER_FINGER {
                list.push((feed, Some(i)));
            }
        }
        list.extend(Feed::HAND_WIDE.iter().map(|&f| (f, None)));
        if sim_truth {
            list.extend((0..fingers).map(|i| (Feed::SimTruth, Some(i))));
        }
        list.push((Feed::RobotDescription, None));
        let list = list
            .into_iter()
            .enumerate()
            .map(|(k, (feed, finger))| Channel {
                id: k as u32 + 1,
                topic: feed.topic(finger),
                feed,
                finger,
            })
            .collect();
        Channels {
            fingers,
            sim_truth,
            list,
        }
    }

    pub fn fingers(&self) -> usize {
        self.fingers
    }

    pub fn iter(&self) -> impl Iterator<Item = &Channel> {
        self.list.iter()
    }

    pub fn get(&self, id: u32) -> Option<&Channel> {
        let k = usize::try_from(id).ok()?.checked_sub(1)?;
        self.list.get(k)
    }

    /// The channel a hub message of `feed` (for `finger`, on per-finger
    /// hub topics) goes out on. Transforms of every finger share `/tf`.
    pub fn route(&self, feed: Feed, finger: Option<usize>) -> Option<u32> {
        let n = self.fingers as u32;
        let per = |k: u32| {
            let i = finger.filter(|&i| i < self.fingers)? as u32;
            Some(1 + 3 * i + k)
        };
        match feed {
            Feed::Estimate => per(0),
            Feed::Joints => per(1),
            Feed::Contact => per(2),
            Feed::Transforms => Some(1 + 3 * n),
            Feed::Status => Some(2 + 3 * n),
            Feed::Job => Some(3 + 3 * n),
            Feed::SimTruth if self.sim_truth => {
                let i = finger.filter(|&i| i < self.fingers)? as u32;
                Some(4 + 3 * n + i)
            }
            Feed::SimTruth | Feed::RobotDescription => None,
        }
    }

    /// The robot description's channel.
    pub fn robot_description(&self) -> u32 {
        self.list.len() as u32
    }

    /// The channel of a hub message, if it has one.
    pub fn route_topic(&self, topic: Topic, finger: Option<usize>) -> Option<u32> {
        self.route(Feed::of_topic(topic)?, finger)
    }

    /// The `advertise` message of every channel, schemas included.
    pub fn advertise(&self) -> String {
        let channels: Vec<Value> = self
            .list
            .iter()
            .map(|c| {
                json!({
                    "id": c.id,
                    "topic": c.topic,
                    "encoding": "json",
                    "schemaName": c.feed.schema_name(),
                    "schema": schema(c.feed).to_string(),
                    "schemaEncoding": "jsonschema",
                })
            })
            .collect();
        json!({"op": "advertise", "channels": channels}).to_string()
    }
}

/// The `serverInfo` message sent first on every connection. `metadata`
/// values are strings, as the protocol wants.
pub fn server_info(name: &str, session_id: &str, metadata: &BTreeMap<String, String>) -> String {
    json!({
        "op": "serverInfo",
        "name": name,
        "capabilities": CAPABILITIES,
        "metadata": metadata,
        "sessionId": session_id,
    })
    .to_string()
}

/// What this server offers beyond subscribing: reading its parameters.
pub const CAPABILITIES: [&str; 1] = ["parameters"];

/// The topic, and the parameter, of the hand's URDF, where Foxglove's 3D
/// panel looks for a robot's model.
pub const ROBOT_DESCRIPTION: &str = "/robot_description";

/// The `parameterValues` answer: each `(name, value)`, and the request's
/// `id` when it had one.
pub fn parameter_values(params: &[(String, Value)], id: Option<&str>) -> String {
    let parameters: Vec<Value> = params
        .iter()
        .map(|(name, value)| json!({"name": name, "value": value}))
        .collect();
    let mut v = json!({"op": "parameterValues", "parameters": parameters});
    if let Some(id) = id {
        v["id"] = json!(id);
    }
    v.to_string()
}

/// The `/robot_description` message: `std_msgs/msg/String` as JSON.
pub fn robot_description(urdf: &str) -> String {
    json!({ "data": urdf }).to_string()
}

/// The `unadvertise` message for `ids`.
pub fn unadvertise(ids: &[u32]) -> String {
    json!({"op": "unadvertise", "channelIds": ids}).to_string()
}

/// Severity of a `status` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info = 0,
    Warning = 1,
    Error = 2,
}

/// A `status` message to the client.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Status {
    pub level: Level,
    pub message: String,
}

impl Status {
    pub fn error(message: impl Into<String>) -> Status {
        Status {
            level: Level::Error,
            message: message.into(),
        }
    }

    pub fn warning(message: impl Into<String>) -> Status {
        Status {
            level: Level::Warning,
            message: message.into(),
        }
    }

    pub fn to_json(&self) -> String {
        json!({"op": "status", "level": self.level as u8, "message": self.message}).to_string()
    }
}

/// Timestamp of a MessageData frame from a Unix time in seconds: ns,
/// rounded; 0 for times before the epoch or not finite.
pub fn timestamp_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        // Saturates at u64::MAX (year 2554).
        (t * 1e9).round() as u64
    } else {
        0
    }
}

/// Appends a MessageData frame (layout in the module doc) to `out`.
pub fn write_message_data(out: &mut Vec<u8>, subscription: u32, timestamp_ns: u64, payload: &[u8]) {
    out.reserve(MESSAGE_DATA_HEADER + payload.len());
    out.push(OP_MESSAGE_DATA);
    out.extend_from_slice(&subscription.to_le_bytes());
    out.extend_from_slice(&timestamp_ns.to_le_bytes());
    out.extend_from_slice(payload);
}

/// A MessageData frame (layout in the module doc).
pub fn message_data(subscription: u32, timestamp_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    write_message_data(&mut out, subscription, timestamp_ns, payload);
    out
}

/// One entry of a client's `subscribe`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct ChannelSubscription {
    pub id: u32,
    pub channel_id: u32,
}

/// A client's JSON message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientMessage {
    Subscribe(Vec<ChannelSubscription>),
    Unsubscribe(Vec<u32>),
    /// `getParameters`: the names asked for (none: every parameter) and
    /// the request's id.
    GetParameters {
        names: Vec<String>,
        id: Option<String>,
    },
    /// A valid operation of the protocol this server does not offer
    /// (publishing, setting parameters, services, connection graph,
    /// assets).
    Unsupported(String),
}

/// Why a client message could not be read; the text is sent back in an
/// error `status`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ClientError {
    #[error("not a JSON object with an \"op\": {0}")]
    NotJson(String),
    #[error("unknown op {0:?}")]
    UnknownOp(String),
    #[error("{op}: {message}")]
    Invalid { op: &'static str, message: String },
    #[error(
        "binary client messages need the clientPublish or services capability, which this server does not offer"
    )]
    Binary,
}

/// The operations of ws-protocol v1 a client may send that this server
/// answers with "not supported" rather than "unknown".
const UNSUPPORTED_OPS: [&str; 10] = [
    "advertise",
    "unadvertise",
    "setParameters",
    "subscribeParameterUpdates",
    "unsubscribeParameterUpdates",
    "subscribeConnectionGraph",
    "unsubscribeConnectionGraph",
    "fetchAsset",
    "callService",
    "playbackControl",
];

#[derive(Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
struct SubscribeBody {
    #[allow(dead_code)]
    op: String,
    subscriptions: Vec<ChannelSubscription>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
struct GetParametersBody {
    #[allow(dead_code)]
    op: String,
    parameter_names: Vec<String>,
    #[serde(default)]
    id: Option<String>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
struct UnsubscribeBody {
    #[allow(dead_code)]
    op: String,
    subscription_ids: Vec<u32>,
}

/// Reads one text message of a client.
pub fn parse_client(text: &str) -> Result<ClientMessage, ClientError> {
    let v: Value = serde_json::from_str(text).map_err(|e| ClientError::NotJson(e.to_string()))?;
    let op = v
        .get("op")
        .and_then(Value::as_str)
        .ok_or_else(|| ClientError::NotJson("no string field \"op\"".to_string()))?
        .to_string();
    match op.as_str() {
        "subscribe" => serde_json::from_value::<SubscribeBody>(v)
            .map(|b| ClientMessage::Subscribe(b.subscriptions))
            .map_err(|e| ClientError::Invalid {
                op: "subscribe",
                message: e.to_string(),
            }),
        "unsubscribe" => serde_json::from_value::<UnsubscribeBody>(v)
            .map(|b| ClientMessage::Unsubscribe(b.subscription_ids))
            .map_err(|e| ClientError::Invalid {
                op: "unsubscribe",
                message: e.to_string(),
            }),
        "getParameters" => serde_json::from_value::<GetParametersBody>(v)
            .map(|b| ClientMessage::GetParameters {
                names: b.parameter_names,
                id: b.id,
            })
            .map_err(|e| ClientError::Invalid {
                op: "getParameters",
                message: e.to_string(),
            }),
        o if UNSUPPORTED_OPS.contains(&o) => Ok(ClientMessage::Unsupported(op)),
        _ => Err(ClientError::UnknownOp(op)),
    }
}

/// The subscriptions of one session: subscription id (the client's) ↔
/// channel id, at most one subscription per channel.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ChannelSubscriptions {
    by_id: BTreeMap<u32, u32>,
    by_channel: HashMap<u32, u32>,
}

impl ChannelSubscriptions {
    pub fn is_empty(&self) -> bool {
        self.by_id.is_empty()
    }

    pub fn len(&self) -> usize {
        self.by_id.len()
    }

    /// Adds what it can of `subs`; one error status per refused entry
    /// (unknown channel, subscription id in use, channel already
    /// subscribed).
    pub fn subscribe(&mut self, channels: &Channels, subs: &[ChannelSubscription]) -> Vec<Status> {
        let mut errors = Vec::new();
        for s in subs {
            if channels.get(s.channel_id).is_none() {
                errors.push(Status::error(format!(
                    "subscribe: unknown channel id {} (subscription {}); see the advertised channels",
                    s.channel_id, s.id
                )));
            } else if let Some(c) = self.by_id.get(&s.id) {
                errors.push(Status::error(format!(
                    "subscribe: subscription id {} is already in use (channel {c}); unsubscribe it first",
                    s.id
                )));
            } else if let Some(other) = self.by_channel.get(&s.channel_id) {
                errors.push(Status::error(format!(
                    "subscribe: channel {} is already subscribed as subscription {other}",
                    s.channel_id
                )));
            } else {
                self.by_id.insert(s.id, s.channel_id);
                self.by_channel.insert(s.channel_id, s.id);
            }
        }
        errors
    }

    /// Removes `ids`; one warning per id that was not subscribed.
    pub fn unsubscribe(&mut self, ids: &[u32]) -> Vec<Status> {
        let mut warnings = Vec::new();
        for id in ids {
            match self.by_id.remove(id) {
                Some(c) => {
                    self.by_channel.remove(&c);
                }
                None => warnings.push(Status::warning(format!(
                    "unsubscribe: no subscription with id {id}"
                ))),
            }
        }
        warnings
    }

    /// The subscription of `channel`, if any.
    pub fn of_channel(&self, channel: u32) -> Option<u32> {
        self.by_channel.get(&channel).copied()
    }

    /// The feeds the subscribed channels need.
    pub fn feeds(&self, channels: &Channels) -> BTreeSet<Feed> {
        self.by_id
            .values()
            .filter_map(|&c| channels.get(c).map(|c| c.feed))
            .collect()
    }
}

fn vec3() -> Value {
    json!({"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3})
}

fn nullable(v: Value) -> Value {
    json!({"anyOf": [v, {"type": "null"}]})
}

/// The JSON Schema of a feed's payload: the stream payload's own schema
/// (bundled into one document) for every feed that carries a stream
/// payload; the derived `/finger{i}/contact` message and Foxglove's
/// `FrameTransforms` have theirs here.
pub fn schema(feed: Feed) -> Value {
    let schema = "https://json-schema.org/draft/2020-12/schema";
    match feed {
        Feed::Estimate => bundled(Payload::Estimate),
        Feed::Joints => bundled(Payload::Joints),
        Feed::Status => bundled(Payload::Status),
        Feed::Job => bundled(Payload::Job),
        Feed::SimTruth => bundled(Payload::SimTruth),
        Feed::Contact => json!({
            "$schema": schema,
            "title": "handd.Contact",
            "description": "Contact state, point (world) and force (world, N) of one finger",
            "type": "object",
            "required": ["finger", "sync", "contact", "point_world", "force", "force_magnitude"],
            "properties": {
                "finger": {"type": "integer", "minimum": 0},
                "sync": {"type": "integer", "minimum": 0, "maximum": 65535},
                "contact": {"enum": ["none", "contact"]},
                "link": {"type": ["string", "null"]},
                "face": {"type": ["string", "null"]},
                "point_world": nullable(vec3()),
                "force": nullable(vec3()),
                "force_magnitude": {"type": ["number", "null"], "minimum": 0},
            },
        }),
        Feed::Transforms => frame_transforms_schema(),
        Feed::RobotDescription => json!({
            "$schema": schema,
            "title": "std_msgs/msg/String",
            "description": "The hand's URDF (GET /v1/model/urdf), for Foxglove's 3D panel",
            "type": "object",
            "required": ["data"],
            "properties": {"data": {"type": "string"}},
        }),
    }
}

/// `foxglove.FrameTransforms` in JSON Schema, the shape Foxglove's 3D panel
/// reads: times as `{sec, nsec}`, translations in m, rotations as
/// quaternions.
fn frame_transforms_schema() -> Value {
    let xyz = |names: &[&str]| {
        let props: serde_json::Map<String, Value> = names
            .iter()
            .map(|n| (n.to_string(), json!({"type": "number"})))
            .collect();
        json!({"type": "object", "properties": props})
    };
    json!({
        "title": "foxglove.FrameTransforms",
        "description": "Transforms between reference frames",
        "type": "object",
        "properties": {
            "transforms": {
                "type": "array",
                "items": {
                    "title": "foxglove.FrameTransform",
                    "type": "object",
                    "properties": {
                        "timestamp": {
                            "type": "object",
                            "title": "time",
                            "properties": {
                                "sec": {"type": "integer", "minimum": 0},
                                "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
                            },
                        },
                        "parent_frame_id": {"type": "string"},
                        "child_frame_id": {"type": "string"},
                        "translation": xyz(&["x", "y", "z"]),
                        "rotation": xyz(&["x", "y", "z", "w"]),
                    },
                },
            },
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_data_bytes_by_hand() {
        // subscription 0x01020304, timestamp 1.5 s = 1_500_000_000 ns =
        // 0x59682F00, payload "{}".
        let f = message_data(0x0102_0304, timestamp_ns(1.5), b"{}");
        assert_eq!(
            f,
            [
                0x01, // opcode
                0x04, 0x03, 0x02, 0x01, // u32 LE
                0x00, 0x2F, 0x68, 0x59, 0x00, 0x00, 0x00, 0x00, // u64 LE
                b'{', b'}',
            ]
        );
        // A present-day time: 1_700_000_000.5 s = 1_700_000_000_500_000_000
        // ns = 0x1797_9CFE_53F7_6500 (a multiple of 256, exact in f64).
        let f = message_data(7, timestamp_ns(1_700_000_000.5), b"");
        assert_eq!(
            f,
            [
                0x01, 7, 0, 0, 0, 0x00, 0x65, 0xF7, 0x53, 0xFE, 0x9C, 0x97, 0x17
            ]
        );
        assert_eq!(f.len(), MESSAGE_DATA_HEADER);
    }

    #[test]
    fn timestamps_clamp() {
        assert_eq!(timestamp_ns(-1.0), 0);
        assert_eq!(timestamp_ns(f64::NAN), 0);
        assert_eq!(timestamp_ns(f64::INFINITY), 0);
        assert_eq!(timestamp_ns(2.0e-9), 2);
        assert_eq!(timestamp_ns(1e12), u64::MAX);
    }

    #[test]
    fn channel_table_of_four_fingers() {
        let c = Channels::new(4);
        let topics: Vec<(u32, &str)> = c.iter().map(|c| (c.id, c.topic.as_str())).collect();
        assert_eq!(topics.len(), 16);
        assert_eq!(topics[0], (1, "/finger0/estimate"));
        assert_eq!(topics[1], (2, "/finger0/joints"));
        assert_eq!(topics[2], (3, "/finger0/contact"));
        assert_eq!(topics[11], (12, "/finger3/contact"));
        assert_eq!(topics[12], (13, "/tf"));
        assert_eq!(topics[13], (14, "/status"));
        assert_eq!(topics[14], (15, "/job"));
        assert_eq!(topics[15], (16, "/robot_description"));
        assert_eq!(c.robot_description(), 16);
        assert_eq!(c.route(Feed::RobotDescription, None), None);
        assert_eq!(c.route(Feed::Estimate, Some(2)), Some(7));
        assert_eq!(c.route(Feed::Joints, Some(3)), Some(11));
        assert_eq!(c.route(Feed::Contact, Some(0)), Some(3));
        assert_eq!(c.route(Feed::Transforms, Some(1)), Some(13));
        assert_eq!(c.route(Feed::Transforms, Some(3)), Some(13));
        assert_eq!(c.route(Feed::Status, None), Some(14));
        assert_eq!(c.route(Feed::Job, None), Some(15));
        assert_eq!(c.route(Feed::Estimate, Some(4)), None);
        assert_eq!(c.route(Feed::Estimate, None), None);
        assert_eq!(c.route_topic(Topic::Contact, Some(1)), Some(6));
        assert_eq!(c.route_topic(Topic::Raw, Some(1)), None);
        for f in Feed::PER_FINGER.into_iter().chain(Feed::HAND_WIDE) {
            assert_eq!(f.hub_topic().and_then(Feed::of_topic), Some(f));
        }
        assert_eq!(Feed::RobotDescription.hub_topic(), None);
        assert!(c.get(0).is_none());
        assert!(c.get(17).is_none());
        assert_eq!(
            c.get(7).map(|c| (c.feed, c.finger)),
            Some((Feed::Estimate, Some(2)))
        );
        // Every route lands on a channel of the same feed and finger.
        for ch in c.iter().filter(|ch| ch.feed != Feed::RobotDescription) {
            assert_eq!(c.route(ch.feed, ch.finger.or(Some(0))), Some(ch.id));
        }
    }

    #[test]
    fn advertise_shape() {
        let v: Value = serde_json::from_str(&Channels::new(1).advertise()).unwrap();
        assert_eq!(v["op"], "advertise");
        let chans = v["channels"].as_array().unwrap();
        assert_eq!(chans.len(), 7);
        assert_eq!(chans[6]["topic"], "/robot_description");
        assert_eq!(chans[6]["schemaName"], "std_msgs/msg/String");
        for ch in chans {
            assert_eq!(ch["encoding"], "json");
            assert_eq!(ch["schemaEncoding"], "jsonschema");
            assert!(ch["id"].is_u64());
            assert!(ch["topic"].as_str().unwrap().starts_with('/'));
            // The schema is JSON Schema *text*.
            let s: Value = serde_json::from_str(ch["schema"].as_str().unwrap()).unwrap();
            assert_eq!(s["type"], "object");
            assert_eq!(s["title"], ch["schemaName"]);
        }
        assert_eq!(chans[3]["topic"], "/tf");
        assert_eq!(chans[3]["schemaName"], "foxglove.FrameTransforms");
        let tf: Value = serde_json::from_str(chans[3]["schema"].as_str().unwrap()).unwrap();
        let item = &tf["properties"]["transforms"]["items"]["properties"];
        for k in [
            "timestamp",
            "parent_frame_id",
            "child_frame_id",
            "translation",
            "rotation",
        ] {
            assert!(item.get(k).is_some(), "{k}");
        }
        assert!(item["rotation"]["properties"].get("w").is_some());
    }

    #[test]
    fn server_messages_match_the_spec() {
        let meta = BTreeMap::from([("fingers".to_string(), "4".to_string())]);
        let v: Value = serde_json::from_str(&server_info("handd", "17", &meta)).unwrap();
        assert_eq!(
            v,
            json!({"op": "serverInfo", "name": "handd", "capabilities": ["parameters"],
                   "metadata": {"fingers": "4"}, "sessionId": "17"})
        );
        let v: Value = serde_json::from_str(&unadvertise(&[1, 2])).unwrap();
        assert_eq!(v, json!({"op": "unadvertise", "channelIds": [1, 2]}));
        let v: Value = serde_json::from_str(&Status::warning("slow").to_json()).unwrap();
        assert_eq!(v, json!({"op": "status", "level": 1, "message": "slow"}));
        let v: Value = serde_json::from_str(&Status::error("bad").to_json()).unwrap();
        assert_eq!(v["level"], 2);
    }

    #[test]
    fn parses_the_spec_examples() {
        let s =
            r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":1,"channelId":5}]}"#;
        assert_eq!(
            parse_client(s),
            Ok(ClientMessage::Subscribe(vec![
                ChannelSubscription {
                    id: 0,
                    channel_id: 3
                },
                ChannelSubscription {
                    id: 1,
                    channel_id: 5
                },
            ]))
        );
        assert_eq!(
            parse_client(r#"{"op":"unsubscribe","subscriptionIds":[0,1]}"#),
            Ok(ClientMessage::Unsubscribe(vec![0, 1]))
        );
        assert_eq!(
            parse_client(r#"{"op":"getParameters","parameterNames":[],"id":"x"}"#),
            Ok(ClientMessage::GetParameters {
                names: vec![],
                id: Some("x".into())
            })
        );
        assert_eq!(
            parse_client(r#"{"op":"getParameters","parameterNames":["/robot_description"]}"#),
            Ok(ClientMessage::GetParameters {
                names: vec!["/robot_description".into()],
                id: None
            })
        );
        assert_eq!(
            parse_client(r#"{"op":"setParameters","parameters":[]}"#),
            Ok(ClientMessage::Unsupported("setParameters".into()))
        );
        let v: Value = serde_json::from_str(&parameter_values(
            &[("/robot_description".into(), json!("<robot/>"))],
            Some("x"),
        ))
        .unwrap();
        assert_eq!(
            v,
            json!({"op": "parameterValues", "id": "x",
                   "parameters": [{"name": "/robot_description", "value": "<robot/>"}]})
        );
    }

    #[test]
    fn refuses_bad_client_messages() {
        assert!(matches!(parse_client("nope"), Err(ClientError::NotJson(_))));
        assert!(matches!(parse_client("[1]"), Err(ClientError::NotJson(_))));
        assert!(matches!(
            parse_client(r#"{"op":3}"#),
            Err(ClientError::NotJson(_))
        ));
        assert_eq!(
            parse_client(r#"{"op":"dance"}"#),
            Err(ClientError::UnknownOp("dance".into()))
        );
        for bad in [
            r#"{"op":"subscribe"}"#,
            r#"{"op":"subscribe","subscriptions":[{"id":-1,"channelId":3}]}"#,
            r#"{"op":"subscribe","subscriptions":[{"id":1}]}"#,
            r#"{"op":"subscribe","subscriptions":[{"id":1,"channel":3}]}"#,
            r#"{"op":"subscribe","subscriptions":[{"id":4294967296,"channelId":3}]}"#,
        ] {
            assert!(
                matches!(
                    parse_client(bad),
                    Err(ClientError::Invalid {
                        op: "subscribe",
                        ..
                    })
                ),
                "{bad}"
            );
        }
        assert!(matches!(
            parse_client(r#"{"op":"unsubscribe","subscriptionIds":"all"}"#),
            Err(ClientError::Invalid {
                op: "unsubscribe",
                ..
            })
        ));
    }

    #[test]
    fn subscriptions_book_keeping() {
        let ch = Channels::new(2); // ids 1..=10, the last the robot description
        let mut s = ChannelSubscriptions::default();
        let sub = |id, channel_id| ChannelSubscription { id, channel_id };
        assert!(s.subscribe(&ch, &[sub(0, 1), sub(5, 7)]).is_empty());
        assert_eq!(s.of_channel(1), Some(0));
        assert_eq!(s.of_channel(7), Some(5));
        assert_eq!(
            s.feeds(&ch),
            BTreeSet::from([Feed::Estimate, Feed::Transforms])
        );
        let errs = s.subscribe(&ch, &[sub(9, 11), sub(0, 2), sub(1, 1), sub(2, 2)]);
        assert_eq!(errs.len(), 3);
        assert!(errs.iter().all(|e| e.level == Level::Error));
        assert!(errs[0].message.contains("unknown channel id 11"));
        assert!(
            errs[1]
                .message
                .contains("subscription id 0 is already in use")
        );
        assert!(errs[2].message.contains("channel 1 is already subscribed"));
        assert_eq!(s.len(), 3);
        assert_eq!(s.of_channel(2), Some(2));
        let warn = s.unsubscribe(&[0, 42]);
        assert_eq!(warn.len(), 1);
        assert_eq!(warn[0].level, Level::Warning);
        assert_eq!(s.of_channel(1), None);
        // The id is free again.
        assert!(s.subscribe(&ch, &[sub(0, 3)]).is_empty());
        assert_eq!(
            s.feeds(&ch),
            BTreeSet::from([Feed::Joints, Feed::Contact, Feed::Transforms])
        );
        s.unsubscribe(&[0, 2, 5]);
        assert!(s.is_empty());
        assert!(s.feeds(&ch).is_empty());
    }
}
