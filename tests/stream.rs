//! `/v1/stream` and `/v1/estimates/stream` against the real daemon with the
//! simulated hand at 1 kHz, through an independent WebSocket client
//! (tokio-tungstenite) and plain HTTP (reqwest).
//!
//! The rate test reads every finger's estimates at the full rate for 10 s
//! while a second client stops reading: the reader must see at least 990
//! estimates per second per finger with no sequence gap, and the stalled
//! client, when it reads again, the newest data after a `dropped` notice
//! whose count is exactly its gap.

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::{Daemon, TempDir};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(d: &Daemon) -> Ws {
    let url = d.url("/v1/stream").replacen("http://", "ws://", 1);
    let (mut ws, _) = tokio_tungstenite::connect_async(url)
        .await
        .expect("connect");
    let hello = next_json(&mut ws).await;
    assert_eq!(hello[0]["op"], "hello", "{hello:?}");
    assert_eq!(hello[0]["fingers"], 4);
    assert_eq!(hello[0]["rate_hz"], 1000.0);
    ws
}

/// The messages of the next text frame (one object or an array).
async fn next_json(ws: &mut Ws) -> Vec<Value> {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(5), ws.next())
            .await
            .expect("a frame within 5 s")
            .expect("open")
            .expect("no error");
        match m {
            Message::Text(t) => {
                return match serde_json::from_str::<Value>(t.as_str()).expect("JSON") {
                    Value::Array(a) => a,
                    v => vec![v],
                };
            }
            Message::Ping(_) | Message::Pong(_) => continue,
            other => panic!("unexpected frame {other:?}"),
        }
    }
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into()))
        .await
        .expect("send");
}

/// The next reply op (skipping data messages).
async fn reply(ws: &mut Ws) -> Value {
    loop {
        for m in next_json(ws).await {
            if m.get("op").is_some() && m["op"] != "dropped" {
                return m;
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn full_rate_for_ten_seconds_with_a_stalled_client_beside() {
    let dir = TempDir::new("stream-rate");
    let d = Daemon::start(&dir.0, &[]);
    let mut reader = connect(&d).await;
    let mut stalled = connect(&d).await;
    send(
        &mut reader,
        json!({"op": "subscribe", "id": 1, "topics": ["estimate"]}),
    )
    .await;
    let ack = reply(&mut reader).await;
    assert_eq!(ack["op"], "subscribed", "{ack}");
    assert_eq!(ack["id"], 1);
    assert_eq!(ack["fingers"], json!([0, 1, 2, 3]));
    send(
        &mut stalled,
        json!({"op": "subscribe", "topics": ["estimate", "joints", "raw"]}),
    )
    .await;
    assert_eq!(reply(&mut stalled).await["op"], "subscribed");
    // The stalled client reads up to a joints message of finger 0, then
    // nothing for 10 s.
    let mut last_before = None;
    while last_before.is_none() {
        last_before = next_json(&mut stalled)
            .await
            .iter()
            .filter(|m| m["topic"] == "joints" && m["finger"] == 0)
            .map(|m| m["seq"].as_u64().unwrap())
            .next_back();
    }

    let mut last: BTreeMap<u64, u64> = BTreeMap::new();
    let mut count: BTreeMap<u64, u64> = BTreeMap::new();
    let mut gaps = 0u64;
    let mut latencies = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        for m in next_json(&mut reader).await {
            assert!(m["op"] != "dropped", "the reader fell behind: {m}");
            if m["topic"] != "estimate" {
                continue;
            }
            let f = m["finger"].as_u64().unwrap();
            let seq = m["seq"].as_u64().unwrap();
            assert_eq!(m["data"]["seq"], seq);
            assert_eq!(m["data"]["finger"], f);
            if let Some(prev) = last.insert(f, seq) {
                gaps += seq - prev - 1;
            }
            *count.entry(f).or_default() += 1;
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_secs_f64();
            latencies.push(now - m["t"].as_f64().unwrap());
        }
    }
    let secs = start.elapsed().as_secs_f64();
    latencies.sort_by(f64::total_cmp);
    let p = |q: f64| latencies[((latencies.len() - 1) as f64 * q) as usize] * 1e3;
    println!(
        "per finger: {:?} in {secs:.2} s; gaps {gaps}; latency p50 {:.2} ms p99 {:.2} ms",
        count,
        p(0.5),
        p(0.99)
    );
    assert_eq!(count.len(), 4, "every finger streams");
    for (f, n) in &count {
        let rate = *n as f64 / secs;
        assert!(rate >= 990.0, "finger {f}: {rate:.1} estimates/s");
    }
    assert_eq!(gaps, 0, "no sequence gap at the full rate");

    // The stalled client now reads: what its socket buffers held, then a
    // notice, then the newest data; the notice counts exactly the gap.
    let mut seen = last_before.expect("joints of finger 0 before the stall");
    let mut notice: Option<u64> = None;
    let mut jump = None;
    let deadline = Instant::now() + Duration::from_secs(20);
    while jump.is_none() && Instant::now() < deadline {
        for m in next_json(&mut stalled).await {
            if m["op"] == "dropped" && m["topic"] == "joints" && m["finger"] == 0 {
                assert!(notice.is_none(), "one notice for joints of finger 0");
                notice = Some(m["count"].as_u64().unwrap());
            } else if m["topic"] == "joints" && m["finger"] == 0 {
                let seq = m["seq"].as_u64().unwrap();
                if notice.is_some() && jump.is_none() {
                    jump = Some((seen, seq));
                } else {
                    assert_eq!(seq, seen + 1, "consecutive until the notice");
                }
                seen = seq;
            }
        }
    }
    let (Some(count), Some((before, after))) = (notice, jump) else {
        panic!("the stalled client got no notice");
    };
    assert_eq!(count, after - before - 1);
    assert!(
        count > 1000,
        "the stalled client skipped ahead to new data ({before} → {after})"
    );
    // The daemon counted them.
    let metrics = reqwest::get(d.url("/metrics"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(metrics.contains("handd_stream_dropped_total"), "{metrics}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn protocol_ops_and_errors() {
    let dir = TempDir::new("stream-ops");
    let d = Daemon::start(&dir.0, &[]);
    let mut ws = connect(&d).await;

    ws.send(Message::Text("{not json".into())).await.unwrap();
    let e = reply(&mut ws).await;
    assert_eq!(
        (e["op"].as_str(), e["code"].as_str()),
        (Some("error"), Some("invalid_request"))
    );

    send(&mut ws, json!({"op": "dance", "id": "a"})).await;
    let e = reply(&mut ws).await;
    assert_eq!(e["op"], "error");
    assert_eq!(e["id"], "a");
    assert!(e["message"].as_str().unwrap().contains("dance"), "{e}");

    for bad in [
        json!({"op": "subscribe", "topics": ["forces"]}),
        json!({"op": "subscribe", "topics": ["transforms"]}),
        json!({"op": "subscribe", "topics": []}),
        json!({"op": "subscribe", "topics": ["joints"], "fingers": [7]}),
        json!({"op": "subscribe", "topics": ["joints"], "rate_hz": 0}),
        json!({"op": "subscribe", "topics": ["joints"], "rate": 10}),
        json!({"op": "publish", "topic": "force", "data": {}}),
        json!({"op": "command", "command": "explode"}),
    ] {
        send(&mut ws, bad.clone()).await;
        let e = reply(&mut ws).await;
        assert_eq!(e["op"], "error", "{bad} → {e}");
        assert_eq!(e["code"], "invalid_request", "{bad} → {e}");
    }

    // In simulation the simulated arm owns the pose.
    send(
        &mut ws,
        json!({"op": "publish", "topic": "pose", "data": {"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}}),
    )
    .await;
    let e = reply(&mut ws).await;
    assert_eq!(
        (e["op"].as_str(), e["code"].as_str()),
        (Some("error"), Some("conflict")),
        "{e}"
    );

    // Commands act on the hand and answer with its state.
    send(
        &mut ws,
        json!({"op": "command", "command": "enable", "id": 5}),
    )
    .await;
    let ok = reply(&mut ws).await;
    assert_eq!(ok["op"], "ok", "{ok}");
    assert_eq!(ok["id"], 5);
    assert_eq!(ok["data"]["state"], "enabled", "{ok}");
    send(&mut ws, json!({"op": "command", "command": "estop"})).await;
    let ok = reply(&mut ws).await;
    assert_eq!(ok["data"]["state"], "estopped", "{ok}");

    // A decimated subscription: 100 Hz, consecutive, every 10th sample.
    send(
        &mut ws,
        json!({"op": "subscribe", "topics": ["joints"], "fingers": [1], "rate_hz": 100}),
    )
    .await;
    let ack = reply(&mut ws).await;
    assert_eq!(ack["rate_hz"], 100.0);
    assert_eq!(ack["fingers"], json!([1]));
    let mut seqs = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(2) {
        for m in next_json(&mut ws).await {
            if m["topic"] == "joints" {
                assert_eq!(m["finger"], 1);
                assert_eq!(m["data"]["joints"].as_array().unwrap().len(), 2);
                seqs.push(m["seq"].as_u64().unwrap());
            }
        }
    }
    let rate = seqs.len() as f64 / start.elapsed().as_secs_f64();
    assert!((90.0..=110.0).contains(&rate), "{rate} Hz");
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{seqs:?}");

    // Status at 10 Hz, the hand's state inside.
    send(&mut ws, json!({"op": "subscribe", "topics": ["status"]})).await;
    let _ = reply(&mut ws).await;
    let mut status = Vec::new();
    while status.len() < 3 {
        for m in next_json(&mut ws).await {
            if m["topic"] == "status" {
                assert!(m.get("finger").is_none());
                status.push(m["data"]["state"].clone());
            }
        }
    }
    assert!(status.iter().all(|s| s == "estopped"), "{status:?}");

    send(&mut ws, json!({"op": "unsubscribe"})).await;
    let ack = reply(&mut ws).await;
    assert_eq!(ack["op"], "unsubscribed");
    assert_eq!(ack["topics"], json!(["joints", "status"]));

    // A message over 64 KiB closes the connection with 1009.
    let big = format!(
        "{{\"op\":\"subscribe\",\"topics\":[\"{}\"]}}",
        "x".repeat(70_000)
    );
    let _ = ws.send(Message::Text(big.into())).await;
    let mut code = None;
    while let Ok(Some(m)) = tokio::time::timeout(Duration::from_secs(5), ws.next()).await {
        match m {
            Ok(Message::Close(Some(f))) => {
                code = Some(u16::from(f.code));
                break;
            }
            Ok(_) => continue,
            Err(_) => break,
        }
    }
    assert_eq!(code, Some(1009));

    // A plain GET is told to upgrade.
    let r = reqwest::get(d.url("/v1/stream")).await.unwrap();
    assert_eq!(r.status().as_u16(), 426);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["error"]["code"], "upgrade_required");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_sent_events() {
    let dir = TempDir::new("stream-sse");
    let d = Daemon::start(&dir.0, &[]);
    let c = reqwest::Client::new();
    let mut r = c
        .get(d.url("/v1/estimates/stream?fingers=0&rate_hz=50&topics=estimate,joints"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/event-stream")
    );
    let mut text = String::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(2) {
        match tokio::time::timeout(Duration::from_secs(2), r.chunk()).await {
            Ok(Ok(Some(b))) => text.push_str(&String::from_utf8_lossy(&b)),
            _ => break,
        }
    }
    drop(r);
    // Parse the events by hand: "event:", "id:", "data:" lines, blank line.
    let mut by_topic: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for block in text.split("\n\n").filter(|b| b.contains("data:")) {
        let field = |name: &str| {
            block
                .lines()
                .find_map(|l| l.strip_prefix(name).map(|v| v.trim().to_string()))
        };
        let (Some(event), Some(id), Some(data)) = (field("event:"), field("id:"), field("data:"))
        else {
            continue;
        };
        let m: Value = serde_json::from_str(&data).expect("each event's data is JSON");
        assert_eq!(m["topic"], event.as_str());
        assert_eq!(m["seq"].to_string(), id);
        assert_eq!(m["finger"], 0);
        by_topic
            .entry(event)
            .or_default()
            .push(m["seq"].as_u64().unwrap());
    }
    for topic in ["estimate", "joints"] {
        let seqs = by_topic.get(topic).cloned().unwrap_or_default();
        assert!(
            (70..=130).contains(&seqs.len()),
            "{topic}: {} in 2 s at 50 Hz",
            seqs.len()
        );
        assert!(
            seqs.windows(2).all(|w| w[1] == w[0] + 1),
            "{topic}: {seqs:?}"
        );
    }

    for bad in [
        "/v1/estimates/stream?fingers=x",
        "/v1/estimates/stream?fingers=9",
        "/v1/estimates/stream?fingers=",
        "/v1/estimates/stream?fingers=0,,2",
        "/v1/estimates/stream?topics=",
        "/v1/estimates/stream?rate_hz=-3",
        "/v1/estimates/stream?topics=forces",
        "/v1/estimates/stream?colour=blue",
    ] {
        let r = c.get(d.url(bad)).send().await.unwrap();
        assert_eq!(r.status().as_u16(), 400, "{bad}");
        let v: Value = r.json().await.unwrap();
        assert_eq!(v["error"]["code"], "invalid_request", "{bad}");
    }
}
