//! `GET /foxglove` in process, over a real loopback socket, with
//! tokio-tungstenite as the client: subprotocol negotiation and refusal,
//! serverInfo and advertise, subscribe → MessageData frames with the
//! client's subscription id, unsubscribe stops them, errors come back as
//! `status` messages, an oversized message closes the connection, hub
//! interest lives only as long as a subscription, and the token applies.
//!
//! Expected values are the Foxglove WebSocket protocol's (docs/spec.md of
//! foxglove/ws-protocol): the frame layout is decoded here by hand.

mod common;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use handd::config::Overrides;
use handd::state::State;
use handd::streams::Topic;
use serde_json::{Value, json};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::{Error as WsError, Message};
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

const WITHIN: Duration = Duration::from_secs(10);

struct Daemon {
    state: Arc<State>,
    addr: SocketAddr,
    server: tokio::task::JoinHandle<()>,
    dir: PathBuf,
}

impl Daemon {
    async fn start(name: &str, token: Option<&str>) -> Daemon {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir = std::env::temp_dir().join(format!(
            "handd-foxglove-{name}-{}-{nanos}",
            std::process::id()
        ));
        let common::InProcess {
            state,
            addr,
            server,
        } = common::in_process(Overrides {
            data_dir: Some(dir.clone()),
            token: token.map(str::to_string),
            ..Default::default()
        })
        .await;
        Daemon {
            state,
            addr,
            server,
            dir,
        }
    }

    async fn stop(self) {
        self.state.shutdown.cancel();
        let _ = tokio::time::timeout(Duration::from_secs(5), self.server).await;
        let _ = std::fs::remove_dir_all(&self.dir);
    }

    /// Connects asking for `protocols` (comma-separated, or none).
    async fn connect(&self, query: &str, protocols: Option<&str>) -> Result<Ws, WsError> {
        let mut req = format!("ws://{}/foxglove{query}", self.addr)
            .into_client_request()
            .expect("a request");
        if let Some(p) = protocols {
            req.headers_mut().insert(
                "Sec-WebSocket-Protocol",
                HeaderValue::from_str(p).expect("a header"),
            );
        }
        let (ws, resp) = tokio::time::timeout(WITHIN, tokio_tungstenite::connect_async(req))
            .await
            .expect("connects in time")?;
        if let Some(p) = protocols {
            // The server picks one it speaks, of those asked for.
            let chosen = resp
                .headers()
                .get("sec-websocket-protocol")
                .and_then(|v| v.to_str().ok())
                .expect("a chosen subprotocol")
                .to_string();
            assert!(p.split(',').any(|a| a.trim() == chosen), "{chosen} of {p}");
        }
        Ok(ws)
    }

    /// Connects with `foxglove.websocket.v1` and reads serverInfo and
    /// advertise.
    async fn open(&self) -> (Ws, Value, Vec<Value>) {
        let mut ws = self
            .connect("", Some("foxglove.websocket.v1"))
            .await
            .expect("the upgrade succeeds");
        let info = next_text(&mut ws).await;
        let adv = next_text(&mut ws).await;
        assert_eq!(adv["op"], "advertise", "{adv}");
        let channels = adv["channels"].as_array().expect("channels").clone();
        (ws, info, channels)
    }
}

/// The next text message as JSON (binary frames before it are skipped).
async fn next_text(ws: &mut Ws) -> Value {
    tokio::time::timeout(WITHIN, async {
        loop {
            match ws.next().await {
                Some(Ok(Message::Text(t))) => return serde_json::from_str(&t).expect("JSON text"),
                Some(Ok(_)) => continue,
                other => panic!("connection ended: {other:?}"),
            }
        }
    })
    .await
    .expect("a text message in time")
}

/// A decoded MessageData frame: subscription id, timestamp ns, payload.
fn decode(frame: &[u8]) -> (u32, u64, Value) {
    assert!(frame.len() > 13, "frame of {} bytes", frame.len());
    assert_eq!(frame[0], 0x01, "MessageData opcode");
    let sub = u32::from_le_bytes(frame[1..5].try_into().expect("4 bytes"));
    let t = u64::from_le_bytes(frame[5..13].try_into().expect("8 bytes"));
    let payload = serde_json::from_slice(&frame[13..]).expect("a JSON payload");
    (sub, t, payload)
}

/// Binary frames received within `d`, decoded; text messages go to `texts`.
async fn collect(ws: &mut Ws, d: Duration, texts: &mut Vec<Value>) -> Vec<(u32, u64, Value)> {
    let mut out = Vec::new();
    let until = tokio::time::Instant::now() + d;
    while let Ok(m) = tokio::time::timeout_at(until, ws.next()).await {
        match m {
            Some(Ok(Message::Binary(b))) => out.push(decode(&b)),
            Some(Ok(Message::Text(t))) => texts.push(serde_json::from_str(&t).expect("JSON")),
            Some(Ok(_)) => {}
            other => panic!("connection ended: {other:?}"),
        }
    }
    out
}

fn channel_id(channels: &[Value], topic: &str) -> u64 {
    channels
        .iter()
        .find(|c| c["topic"] == topic)
        .and_then(|c| c["id"].as_u64())
        .unwrap_or_else(|| panic!("no channel {topic}"))
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn subprotocols_are_negotiated_or_refused() {
    let d = Daemon::start("proto", None).await;
    for bad in [None, Some("json"), Some("foxglove.websocket.v2, soap")] {
        match d.connect("", bad).await {
            Err(WsError::Http(resp)) => {
                assert_eq!(resp.status(), 400, "{bad:?}");
                let body: Value =
                    serde_json::from_slice(resp.body().as_deref().unwrap_or_default())
                        .expect("a JSON error body");
                assert_eq!(body["error"]["code"], "unsupported_subprotocol", "{body}");
                let m = body["error"]["message"].as_str().unwrap_or_default();
                assert!(m.contains("foxglove.websocket.v1"), "{m}");
            }
            other => panic!("{bad:?}: expected a 400, got {:?}", other.map(|_| ())),
        }
    }
    // Either subprotocol, alone or among others.
    for good in [
        "foxglove.sdk.v1",
        "foxglove.websocket.v1",
        "soap, foxglove.websocket.v1",
    ] {
        let mut ws = d.connect("", Some(good)).await.expect(good);
        let info = next_text(&mut ws).await;
        assert_eq!(info["op"], "serverInfo", "{good}: {info}");
        let _ = ws.close(None).await;
    }
    // A plain request is told to upgrade.
    let plain = reqwest::get(format!("http://{}/foxglove", d.addr))
        .await
        .expect("an answer");
    assert_eq!(plain.status(), 426);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_info_and_advertise() {
    let d = Daemon::start("advertise", None).await;
    let (mut ws, info, channels) = d.open().await;
    assert_eq!(info["op"], "serverInfo");
    assert!(info["name"].as_str().is_some_and(|n| n.contains("handd")));
    assert_eq!(info["capabilities"], json!(["parameters"]));
    assert_eq!(info["metadata"]["fingers"], "4");
    assert!(info["sessionId"].is_string());
    // The default model has four fingers.
    let mut topics: Vec<String> = channels
        .iter()
        .map(|c| c["topic"].as_str().expect("a topic").to_string())
        .collect();
    topics.sort();
    // The simulated hand adds the simulator's truth per finger.
    let mut want: Vec<String> = (0..4)
        .flat_map(|i| {
            ["estimate", "joints", "contact", "sim_truth"].map(|k| format!("/finger{i}/{k}"))
        })
        .chain(["/tf", "/status", "/job", "/robot_description"].map(String::from))
        .collect();
    want.sort();
    assert_eq!(topics, want);
    let mut ids: Vec<u64> = channels.iter().filter_map(|c| c["id"].as_u64()).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), 20, "ids are unique");
    for c in &channels {
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        let schema: Value =
            serde_json::from_str(c["schema"].as_str().expect("schema text")).expect("JSON Schema");
        assert_eq!(schema["type"], "object", "{}", c["topic"]);
    }
    let tf = channels.iter().find(|c| c["topic"] == "/tf").expect("/tf");
    assert_eq!(tf["schemaName"], "foxglove.FrameTransforms");
    let _ = ws.close(None).await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn subscribe_stream_unsubscribe() {
    let d = Daemon::start("subscribe", None).await;
    let (mut ws, _, channels) = d.open().await;
    assert!(!d.state.hub.wanted(Topic::Estimate));
    let est1 = channel_id(&channels, "/finger1/estimate");
    let contact0 = channel_id(&channels, "/finger0/contact");
    let tf = channel_id(&channels, "/tf");
    let sub = json!({"op": "subscribe", "subscriptions": [
        {"id": 7, "channelId": est1},
        {"id": 9, "channelId": contact0},
        {"id": 11, "channelId": tf},
    ]});
    ws.send(Message::Text(sub.to_string().into()))
        .await
        .expect("sent");
    let mut texts = Vec::new();
    let frames = collect(&mut ws, Duration::from_millis(600), &mut texts).await;
    assert!(texts.is_empty(), "no status expected: {texts:?}");
    assert!(d.state.hub.wanted(Topic::Estimate));
    assert!(d.state.hub.wanted(Topic::Contact));
    assert!(d.state.hub.wanted(Topic::Transforms));
    assert!(!d.state.hub.wanted(Topic::Joints));
    let est: Vec<&Value> = frames.iter().filter(|f| f.0 == 7).map(|f| &f.2).collect();
    let contact: Vec<&Value> = frames.iter().filter(|f| f.0 == 9).map(|f| &f.2).collect();
    let tfs: Vec<&Value> = frames.iter().filter(|f| f.0 == 11).map(|f| &f.2).collect();
    assert!(
        frames.iter().all(|f| [7, 9, 11].contains(&f.0)),
        "only the client's subscription ids"
    );
    // 1 kHz per finger: hundreds in 0.6 s.
    assert!(est.len() > 100, "{} estimates", est.len());
    assert!(contact.len() > 100, "{} contacts", contact.len());
    assert!(tfs.len() > 4 * 100, "{} transforms", tfs.len());
    for w in est.windows(2) {
        assert!(w[1]["seq"].as_u64() > w[0]["seq"].as_u64(), "seq increases");
    }
    for e in &est {
        assert_eq!(e["finger"], 1);
        assert!(e.get("force_magnitude").is_some() && e.get("joints").is_some());
    }
    for c in &contact {
        assert_eq!(c["finger"], 0);
        assert!(["none", "contact"].contains(&c["contact"].as_str().unwrap_or_default()));
        for k in ["point_world", "force", "force_magnitude"] {
            assert!(c.get(k).is_some(), "contact lacks {k}: {c}");
        }
    }
    for t in &tfs {
        let first = &t["transforms"][0];
        assert_eq!(first["parent_frame_id"], "world");
        assert_eq!(first["child_frame_id"], "hand");
    }
    // The frames' timestamps are the samples' times: now, within seconds.
    let now = now_ns();
    for f in &frames {
        assert!(
            f.1.abs_diff(now) < 5_000_000_000,
            "timestamp {} vs now {now}",
            f.1
        );
    }
    // Unsubscribing stops a subscription; the others go on.
    let unsub = json!({"op": "unsubscribe", "subscriptionIds": [7, 11]});
    ws.send(Message::Text(unsub.to_string().into()))
        .await
        .expect("sent");
    let _ = collect(&mut ws, Duration::from_millis(200), &mut texts).await;
    let after = collect(&mut ws, Duration::from_millis(400), &mut texts).await;
    assert!(texts.is_empty(), "no status expected: {texts:?}");
    assert!(
        after.iter().all(|f| f.0 == 9),
        "only subscription 9 remains"
    );
    assert!(after.len() > 50, "{} contacts after", after.len());
    assert!(!d.state.hub.wanted(Topic::Estimate));
    assert!(!d.state.hub.wanted(Topic::Transforms));
    // Closing the connection releases the rest.
    let _ = ws.close(None).await;
    let mut released = false;
    for _ in 0..50 {
        if !d.state.hub.wanted(Topic::Contact) {
            released = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(released, "the contact interest outlived the session");
    d.stop().await;
}

/// The hand's URDF as the daemon serves it.
async fn urdf_of(d: &Daemon) -> String {
    reqwest::get(format!("http://{}/v1/model/urdf", d.addr))
        .await
        .expect("GET /v1/model/urdf")
        .text()
        .await
        .expect("the URDF")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robot_description_is_a_topic_and_a_parameter() {
    let d = Daemon::start("robot-description", None).await;
    let (mut ws, _, channels) = d.open().await;
    let urdf = urdf_of(&d).await;
    assert!(urdf.contains("<robot"), "{urdf}");
    let rd = channels
        .iter()
        .find(|c| c["topic"] == "/robot_description")
        .expect("advertised");
    assert_eq!(rd["schemaName"], "std_msgs/msg/String");
    // Subscribed: the URDF at once, and once.
    let sub = json!({"op": "subscribe", "subscriptions": [{"id": 5, "channelId": rd["id"]}]});
    ws.send(Message::Text(sub.to_string().into()))
        .await
        .expect("sent");
    let mut texts = Vec::new();
    let frames = collect(&mut ws, Duration::from_millis(500), &mut texts).await;
    assert!(texts.is_empty(), "{texts:?}");
    assert_eq!(frames.len(), 1, "{frames:?}");
    assert_eq!(frames[0].0, 5);
    assert_eq!(frames[0].2, json!({"data": urdf}));
    // As a parameter, by name, and among all of them; other names are not
    // there.
    for (names, id) in [(json!(["/robot_description"]), "a"), (json!([]), "b")] {
        let get = json!({"op": "getParameters", "parameterNames": names, "id": id});
        ws.send(Message::Text(get.to_string().into()))
            .await
            .expect("sent");
        let v = next_text(&mut ws).await;
        assert_eq!(v["op"], "parameterValues", "{v}");
        assert_eq!(v["id"], id);
        assert_eq!(
            v["parameters"],
            json!([{"name": "/robot_description", "value": urdf}])
        );
    }
    let get = json!({"op": "getParameters", "parameterNames": ["/other"]});
    ws.send(Message::Text(get.to_string().into()))
        .await
        .expect("sent");
    let v = next_text(&mut ws).await;
    assert_eq!(v, json!({"op": "parameterValues", "parameters": []}));
    let _ = ws.close(None).await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_get_status_errors() {
    let d = Daemon::start("status", None).await;
    let (mut ws, _, channels) = d.open().await;
    let job = channel_id(&channels, "/job");
    for (msg, want) in [
        (
            json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999}]}).to_string(),
            "unknown channel id 999",
        ),
        ("not json".to_string(), "not a JSON object"),
        (json!({"op": "jump"}).to_string(), "unknown op"),
        (json!({"op": "subscribe"}).to_string(), "subscribe:"),
        (
            json!({"op": "setParameters", "parameters": []}).to_string(),
            "not supported",
        ),
        (json!({"op": "getParameters"}).to_string(), "getParameters:"),
    ] {
        ws.send(Message::Text(msg.clone().into()))
            .await
            .expect("sent");
        let s = next_text(&mut ws).await;
        assert_eq!(s["op"], "status", "{msg}: {s}");
        assert_eq!(s["level"], 2, "{msg}: {s}");
        let m = s["message"].as_str().unwrap_or_default();
        assert!(m.contains(want), "{msg}: {m}");
    }
    ws.send(Message::Binary(vec![1, 0, 0, 0, 0].into()))
        .await
        .expect("sent");
    let s = next_text(&mut ws).await;
    assert_eq!(s["level"], 2, "{s}");
    // A subscription id in use is refused; the first one stands.
    let sub = json!({"op": "subscribe", "subscriptions": [{"id": 3, "channelId": job}]});
    ws.send(Message::Text(sub.to_string().into()))
        .await
        .expect("sent");
    ws.send(Message::Text(sub.to_string().into()))
        .await
        .expect("sent");
    let s = next_text(&mut ws).await;
    assert_eq!(s["level"], 2, "{s}");
    assert!(
        s["message"]
            .as_str()
            .unwrap_or_default()
            .contains("already in use"),
        "{s}"
    );
    // Unsubscribing what is not subscribed is a warning.
    let unsub = json!({"op": "unsubscribe", "subscriptionIds": [42]});
    ws.send(Message::Text(unsub.to_string().into()))
        .await
        .expect("sent");
    let s = next_text(&mut ws).await;
    assert_eq!(s["level"], 1, "{s}");
    // The session is still alive after all that.
    let est = channel_id(&channels, "/finger0/estimate");
    let sub = json!({"op": "subscribe", "subscriptions": [{"id": 4, "channelId": est}]});
    ws.send(Message::Text(sub.to_string().into()))
        .await
        .expect("sent");
    let mut texts = Vec::new();
    let frames = collect(&mut ws, Duration::from_millis(300), &mut texts).await;
    assert!(frames.iter().any(|f| f.0 == 4));
    let _ = ws.close(None).await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_message_closes() {
    let d = Daemon::start("oversize", None).await;
    let (mut ws, _, _) = d.open().await;
    let big = format!(
        "{{\"op\":\"subscribe\",\"subscriptions\":[],\"pad\":\"{}\"}}",
        "x".repeat(70 * 1024)
    );
    // The send may already fail if the server closes first.
    let _ = ws.send(Message::Text(big.into())).await;
    let end = tokio::time::timeout(WITHIN, async {
        loop {
            match ws.next().await {
                Some(Ok(Message::Close(frame))) => return frame.map(|f| u16::from(f.code)),
                Some(Ok(_)) => continue,
                Some(Err(_)) | None => return None,
            }
        }
    })
    .await
    .expect("the server closes in time");
    assert_eq!(end, Some(1009), "close code for a message over 64 KiB");
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_applies() {
    let token = "0123456789abcdef0123456789abcdef";
    let d = Daemon::start("token", Some(token)).await;
    match d.connect("", Some("foxglove.websocket.v1")).await {
        Err(WsError::Http(resp)) => assert_eq!(resp.status(), 401),
        other => panic!("expected a 401, got {:?}", other.map(|_| ())),
    }
    let mut ws = d
        .connect(&format!("?token={token}"), Some("foxglove.websocket.v1"))
        .await
        .expect("the token opens it");
    assert_eq!(next_text(&mut ws).await["op"], "serverInfo");
    let _ = ws.close(None).await;
    d.stop().await;
}
