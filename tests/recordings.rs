//! Recordings end to end against the real daemon: both kinds over the API
//! for 2 s, downloaded; the candump log parses, holds the bus's frames at
//! the rates the protocol sets (4 fingers × 1 kHz SENSORS, 1 kHz SYNC, ± 10 %: frames are counted by when they arrive) and
//! replays through `handd --replay`; the MCAP is read back with the `mcap`
//! crate's reader. Also: the limit on running recordings, stopping, the
//! files completed at shutdown, and a recording a crash interrupted.

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::{Daemon, TempDir, get, post};
use handd::bus::candump::parse_log;
use serde_json::{Value, json};

/// SENSORS frames carry ids 0x100 + finger (api/hand.dbc); SYNC is 0x080.
const SENSORS_BASE: u32 = 0x100;
const SYNC: u32 = 0x080;
const FINGERS: u32 = 4;
const RATE_HZ: f64 = 1000.0;

fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .expect("a client")
}

async fn start(c: &reqwest::Client, d: &Daemon, body: Value) -> Value {
    let r = c
        .post(d.url("/v1/recordings"))
        .json(&body)
        .send()
        .await
        .expect("POST");
    let status = r.status().as_u16();
    let location = r
        .headers()
        .get("location")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let v: Value = r.json().await.unwrap_or(Value::Null);
    assert_eq!(status, 201, "{body} → {v}");
    assert_eq!(location, format!("/v1/recordings/{}", v["id"]));
    assert_eq!(v["status"], "recording");
    v
}

async fn wait_finished(c: &reqwest::Client, d: &Daemon, id: i64, timeout: Duration) -> Value {
    let until = Instant::now() + timeout;
    loop {
        let (s, v) = get(c, &d.url(&format!("/v1/recordings/{id}"))).await;
        assert_eq!(s, 200, "{v}");
        if v["status"] != "recording" {
            return v;
        }
        assert!(Instant::now() < until, "recording {id} still running: {v}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn download(c: &reqwest::Client, d: &Daemon, id: i64) -> (String, String, Vec<u8>) {
    let r = c
        .get(d.url(&format!("/v1/recordings/{id}/file")))
        .send()
        .await
        .expect("GET file");
    assert_eq!(r.status().as_u16(), 200);
    let header = |name: &str| {
        r.headers()
            .get(name)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string()
    };
    let (ct, cd) = (header("content-type"), header("content-disposition"));
    let body = r.bytes().await.expect("body").to_vec();
    (ct, cd, body)
}

fn within(n: f64, want: f64, frac: f64) -> bool {
    (n - want).abs() <= want * frac
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn both_kinds_record_for_two_seconds_and_the_log_replays() {
    let dir = TempDir::new("recordings");
    let d = Daemon::start(&dir.0, &[]);
    let c = client();
    let seconds = 2.0;
    let bus = start(&c, &d, json!({"kind": "candump", "duration_s": seconds})).await;
    let est = start(&c, &d, json!({"kind": "mcap", "duration_s": seconds})).await;
    let (bus_id, est_id) = (bus["id"].as_i64().unwrap(), est["id"].as_i64().unwrap());
    assert_eq!(bus["file"], format!("recording-{bus_id}.log"));
    assert_eq!(est["file"], format!("recording-{est_id}.mcap"));

    // Not downloadable while it records.
    let (s, v) = get(&c, &d.url(&format!("/v1/recordings/{bus_id}/file"))).await;
    assert_eq!(
        (s, v["error"]["code"].as_str()),
        (409, Some("recording_active"))
    );

    let bus = wait_finished(&c, &d, bus_id, Duration::from_secs(15)).await;
    let est = wait_finished(&c, &d, est_id, Duration::from_secs(15)).await;
    for r in [&bus, &est] {
        assert_eq!(r["status"], "finished", "{r}");
        assert_eq!(r["stop_reason"], "duration", "{r}");
        assert_eq!(r["lost"], 0, "{r}");
        let took = r["stopped_at"].as_f64().unwrap() - r["started_at"].as_f64().unwrap();
        assert!((seconds..seconds + 1.0).contains(&took), "{r}");
    }
    let (s, v) = post(&c, &d.url(&format!("/v1/recordings/{bus_id}/stop")), None).await;
    assert_eq!(
        (s, v["error"]["code"].as_str()),
        (409, Some("recording_finished"))
    );

    // The candump log.
    let (ct, cd, body) = download(&c, &d, bus_id).await;
    assert!(ct.starts_with("text/plain"), "{ct}");
    assert_eq!(
        cd,
        format!("attachment; filename=\"recording-{bus_id}.log\"")
    );
    assert_eq!(body.len() as u64, bus["bytes"].as_u64().unwrap());
    let text = String::from_utf8(body).expect("a candump log is text");
    let entries = parse_log(&text).expect("the log parses");
    assert_eq!(entries.len() as u64, bus["messages"].as_u64().unwrap());
    let mut by_id: BTreeMap<u32, usize> = BTreeMap::new();
    for e in &entries {
        *by_id.entry(e.frame.id()).or_default() += 1;
        assert_eq!(e.interface, "sim0");
    }
    let per_finger: Vec<usize> = (0..FINGERS)
        .map(|f| by_id.get(&(SENSORS_BASE + f)).copied().unwrap_or(0))
        .collect();
    let sensors: usize = per_finger.iter().sum();
    let want = f64::from(FINGERS) * RATE_HZ * seconds;
    println!(
        "candump: {} frames in {seconds} s, {sensors} SENSORS {per_finger:?}, {} SYNC, {} bytes",
        entries.len(),
        by_id.get(&SYNC).copied().unwrap_or(0),
        text.len()
    );
    assert!(
        within(sensors as f64, want, 0.1),
        "{sensors} SENSORS frames, want ≈ {want}"
    );
    let sync = by_id.get(&SYNC).copied().unwrap_or(0) as f64;
    assert!(within(sync, RATE_HZ * seconds, 0.1), "{sync} SYNC frames");
    let span = entries.last().unwrap().timestamp - entries[0].timestamp;
    assert!(within(span.as_secs_f64(), seconds, 0.05), "{span:?}");
    let t0 = entries[0].timestamp.as_secs_f64();
    assert!(
        (t0 - bus["started_at"].as_f64().unwrap()).abs() < 1.0,
        "Unix timestamps"
    );

    // The MCAP, read back with the mcap crate.
    let (ct, cd, mcap) = download(&c, &d, est_id).await;
    assert_eq!(ct, "application/x-mcap");
    assert_eq!(
        cd,
        format!("attachment; filename=\"recording-{est_id}.mcap\"")
    );
    assert_eq!(mcap.len() as u64, est["bytes"].as_u64().unwrap());
    let summary = mcap::Summary::read(&mcap)
        .expect("the MCAP reads")
        .expect("the MCAP has a summary");
    let stats = summary.stats.expect("statistics");
    assert_eq!(stats.message_count, est["messages"].as_u64().unwrap());
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    for (id, n) in &stats.channel_message_counts {
        counts.insert(summary.channels[id].topic.clone(), *n);
    }
    println!("mcap: {counts:?}, {} bytes", mcap.len());
    for f in 0..FINGERS {
        for topic in ["estimate", "joints"] {
            let n = counts
                .get(&format!("/finger{f}/{topic}"))
                .copied()
                .unwrap_or(0);
            assert!(
                within(n as f64, RATE_HZ * seconds, 0.1),
                "/finger{f}/{topic}: {n}"
            );
        }
    }
    assert!(summary.channels.values().any(|c| c.topic == "/job"));
    drop(d);

    // The log replays: every frame reaches the replaying daemon.
    let replay_dir = TempDir::new("recordings-replay");
    let log = replay_dir.0.join("bus.log");
    std::fs::write(&log, &text).unwrap();
    let log_arg = log.to_str().unwrap();
    let r = Daemon::start(&replay_dir.0, &["--replay", log_arg, "--replay-fast"]);
    let until = Instant::now() + Duration::from_secs(20);
    let hand = loop {
        let (s, h) = get(&c, &r.url("/v1/hand")).await;
        assert_eq!(s, 200);
        if h["bus"]["ended"] == true {
            break h;
        }
        assert!(Instant::now() < until, "the replay did not end: {h}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(hand["bus"]["frames"].as_u64(), Some(entries.len() as u64));
    for f in 0..FINGERS as usize {
        assert_eq!(
            hand["fingers"][f]["frames"].as_u64(),
            Some(per_finger[f] as u64),
            "finger {f}"
        );
    }
    let (_, latest) = get(&c, &r.url("/v1/estimates/latest")).await;
    for f in 0..FINGERS as usize {
        let seq = latest["estimates"][f]["seq"].as_u64().expect("an estimate");
        assert!(seq + 3 >= per_finger[f] as u64, "finger {f}: seq {seq}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn at_most_four_run_and_stopping_answers_the_final_record() {
    let dir = TempDir::new("recordings-limit");
    let d = Daemon::start(&dir.0, &[]);
    let c = client();
    let mut ids = Vec::new();
    for kind in ["candump", "mcap", "candump", "mcap"] {
        ids.push(
            start(&c, &d, json!({"kind": kind})).await["id"]
                .as_i64()
                .unwrap(),
        );
    }
    let (s, v) = post(&c, &d.url("/v1/recordings"), Some(json!({"kind": "mcap"}))).await;
    assert_eq!(
        (s, v["error"]["code"].as_str()),
        (409, Some("too_many_recordings")),
        "{v}"
    );
    for (body, field) in [
        (json!({"kind": "wav"}), "kind"),
        (json!({"kind": "mcap", "duration_s": 0}), "duration_s"),
        (json!({"kind": "mcap", "duration_s": -1}), "duration_s"),
        (json!({"kind": "mcap", "duration_s": 1e9}), "duration_s"),
        (json!({"kind": "mcap", "rate": 3}), "rate"),
        (json!({}), "kind"),
    ] {
        let (s, v) = post(&c, &d.url("/v1/recordings"), Some(body.clone())).await;
        assert_eq!(s, 400, "{body} → {v}");
        let m = v["error"]["message"].as_str().unwrap_or("");
        assert!(m.contains(field), "{body} → {m}");
    }
    let (_, list) = get(&c, &d.url("/v1/recordings")).await;
    assert_eq!(list["running"], 4);
    assert_eq!(list["recordings"].as_array().map(Vec::len), Some(4));
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (_, live) = get(&c, &d.url(&format!("/v1/recordings/{}", ids[1]))).await;
    assert!(
        live["messages"].as_u64().unwrap() > 0,
        "live counts: {live}"
    );

    let (s, stopped) = post(&c, &d.url(&format!("/v1/recordings/{}/stop", ids[1])), None).await;
    assert_eq!(s, 200, "{stopped}");
    assert_eq!(stopped["status"], "finished");
    assert_eq!(stopped["stop_reason"], "request");
    assert!(stopped["messages"].as_u64().unwrap() >= live["messages"].as_u64().unwrap());
    let (_, _, m) = download(&c, &d, ids[1]).await;
    assert!(mcap::Summary::read(&m).expect("the MCAP reads").is_some());
    // A slot is free again.
    start(&c, &d, json!({"kind": "candump", "duration_s": 0.2})).await;
    let (s, _) = get(&c, &d.url("/v1/recordings/999")).await;
    assert_eq!(s, 404);
    let (s, _) = post(&c, &d.url("/v1/recordings/999/stop"), None).await;
    assert_eq!(s, 404);
    let (s, _) = get(&c, &d.url("/v1/recordings/999/file")).await;
    assert_eq!(s, 404);
}

fn terminate(d: &mut Daemon) {
    let pid = d.child.id().to_string();
    let ok = std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill runs");
    assert!(ok.success());
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        if d.child.try_wait().expect("wait").is_some() {
            return;
        }
        assert!(Instant::now() < until, "handd did not stop on SIGTERM");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_completes_the_files_and_a_crash_leaves_a_failed_record() {
    let dir = TempDir::new("recordings-stop");
    let c = client();
    let mut d = Daemon::start(&dir.0, &[]);
    let clean = start(&c, &d, json!({"kind": "mcap"})).await["id"]
        .as_i64()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(700)).await;
    terminate(&mut d);
    drop(d);
    let file = dir
        .0
        .join("recordings")
        .join(format!("recording-{clean}.mcap"));
    let bytes = std::fs::read(&file).expect("the file is kept");
    let summary = mcap::Summary::read(&bytes)
        .expect("reads")
        .expect("a summary: the file was completed");
    assert!(summary.stats.expect("stats").message_count > 0);

    let d = Daemon::start(&dir.0, &[]);
    let (_, r) = get(&c, &d.url(&format!("/v1/recordings/{clean}"))).await;
    assert_eq!(
        (r["status"].as_str(), r["stop_reason"].as_str()),
        (Some("finished"), Some("shutdown")),
        "{r}"
    );
    assert_eq!(r["bytes"].as_u64(), Some(bytes.len() as u64));
    let crashed = start(&c, &d, json!({"kind": "candump"})).await["id"]
        .as_i64()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    d.kill9();

    let d = Daemon::start(&dir.0, &[]);
    let (_, r) = get(&c, &d.url(&format!("/v1/recordings/{crashed}"))).await;
    assert_eq!(
        (r["status"].as_str(), r["stop_reason"].as_str()),
        (Some("failed"), Some("interrupted")),
        "{r}"
    );
    assert!(
        r["error"]
            .as_str()
            .is_some_and(|e| e.contains("stopped while recording"))
    );
    // The part written before the crash is kept and can be fetched.
    let (_, _, body) = download(&c, &d, crashed).await;
    assert_eq!(r["bytes"].as_u64(), Some(body.len() as u64));
    assert!(!body.is_empty(), "the log flushes at least every 0.5 s");
}
