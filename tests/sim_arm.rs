//! The simulated arm driven by a client (`POST /v1/sim/arm`,
//! `GET /v1/sim/arm`) and the simulator's truth on the stream
//! (`sim_truth`), against the real daemon binary.
#![cfg(feature = "daemon")]

mod common;

use std::time::{Duration, Instant};

use common::{Daemon, TempDir, get, post};
use serde_json::{Value, json};

fn position(v: &Value) -> [f64; 3] {
    let p = v["pose"]["position"].as_array().expect("a position");
    [0, 1, 2].map(|i| p[i].as_f64().expect("a number"))
}

fn with_position(pose: &Value, p: [f64; 3]) -> Value {
    let mut out = pose.clone();
    out["position"] = json!(p);
    out
}

/// Polls `GET /v1/sim/arm` until `moving` is false (10 s at most).
async fn until_still(c: &reqwest::Client, d: &Daemon) -> Value {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let (s, arm) = get(c, &d.url("/v1/sim/arm")).await;
        assert_eq!(s, 200, "{arm}");
        if arm["moving"] == false {
            return arm;
        }
        assert!(Instant::now() < deadline, "still moving: {arm}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test]
async fn the_arm_goes_through_the_waypoints_needs_the_hand_enabled_and_stops_on_estop() {
    let dir = TempDir::new("sim-arm");
    let d = Daemon::start(&dir.0, &[]);
    let c = reqwest::Client::new();
    let url = d.url("/v1/sim/arm");

    let (s, arm0) = get(&c, &url).await;
    assert_eq!(s, 200, "{arm0}");
    assert_eq!(arm0["moving"], false);
    let p0 = position(&arm0);
    let pose0 = arm0["pose"].clone();
    let up = [p0[0], p0[1], p0[2] + 0.01];
    let motion = json!({"waypoints": [{"pose": with_position(&pose0, up), "duration_s": 0.3}]});

    // Motion needs the hand enabled.
    let (s, e) = post(&c, &url, Some(motion.clone())).await;
    assert_eq!(
        (s, e["error"]["code"].as_str()),
        (409, Some("not_enabled")),
        "{e}"
    );
    let (s, _) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 200);

    // Bad requests are refused with the reason.
    for bad in [
        json!({"waypoints": []}),
        json!({"waypoints": [{"pose": pose0, "duration_s": 0.0}]}),
        json!({"waypoints": [{"pose": with_position(&pose0, [20.0, 0.0, 0.0]), "duration_s": 1.0}]}),
        json!({"waypoints": [{"pose": {"position": p0, "orientation": {"x": 0, "y": 0, "z": 0, "w": 0}}, "duration_s": 1.0}]}),
        json!({"waypoints": [{"pose": pose0, "duration_s": 1.0, "speed": 2}]}),
    ] {
        let (s, e) = post(&c, &url, Some(bad.clone())).await;
        assert_eq!(s, 400, "{bad} → {e}");
        assert!(
            e["error"]["message"]
                .as_str()
                .is_some_and(|m| !m.is_empty())
        );
    }

    // One waypoint: 202 at once, then the arm ends exactly at the waypoint.
    let (s, started) = post(&c, &url, Some(motion)).await;
    assert_eq!(s, 202, "{started}");
    assert_eq!(started["moving"], true);
    let (_, during) = get(&c, &url).await;
    assert_eq!(during["moving"], true, "{during}");
    let arm = until_still(&c, &d).await;
    let p = position(&arm);
    for i in 0..3 {
        assert!((p[i] - up[i]).abs() < 1e-9, "{p:?} vs the waypoint {up:?}");
    }

    // A long motion, stopped by e-stop: the arm holds where it was.
    let far = [up[0], up[1], up[2] + 0.1];
    let (s, _) = post(
        &c,
        &url,
        Some(json!({"waypoints": [{"pose": with_position(&pose0, far), "duration_s": 10.0}]})),
    )
    .await;
    assert_eq!(s, 202);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (s, _) = post(&c, &d.url("/v1/hand/estop"), None).await;
    assert_eq!(s, 200);
    let (_, stopped) = get(&c, &url).await;
    assert_eq!(stopped["moving"], false, "{stopped}");
    tokio::time::sleep(Duration::from_millis(300)).await;
    let (_, later) = get(&c, &url).await;
    assert_eq!(position(&stopped), position(&later), "the arm kept moving");
    let z = position(&later)[2];
    assert!(z > up[2] && z < far[2] - 0.05, "stopped at z = {z}");

    // While e-stopped, no motion.
    let (s, e) = post(
        &c,
        &url,
        Some(json!({"waypoints": [{"pose": pose0, "duration_s": 0.2}]})),
    )
    .await;
    assert_eq!(
        (s, e["error"]["code"].as_str()),
        (409, Some("estopped")),
        "{e}"
    );
}

/// Reads Server-Sent Events until `n` data messages arrived.
async fn sse_messages(c: &reqwest::Client, url: &str, n: usize) -> Vec<Value> {
    let mut r = c.get(url).send().await.expect("GET the SSE stream");
    assert_eq!(r.status(), 200);
    let mut buf = String::new();
    let mut out = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while out.len() < n {
        assert!(Instant::now() < deadline, "{} of {n} events", out.len());
        let chunk = tokio::time::timeout(Duration::from_secs(5), r.chunk())
            .await
            .expect("an event within 5 s")
            .expect("the stream reads")
            .expect("the stream goes on");
        buf.push_str(&String::from_utf8_lossy(&chunk));
        while let Some(end) = buf.find("\n\n") {
            let event: String = buf.drain(..end + 2).collect();
            for line in event.lines() {
                if let Some(data) = line.strip_prefix("data:") {
                    out.push(serde_json::from_str(data.trim()).expect("JSON data"));
                }
            }
        }
    }
    out
}

#[tokio::test]
async fn sim_truth_comes_with_its_estimates_time_and_the_true_state() {
    let dir = TempDir::new("sim-truth");
    let d = Daemon::start(&dir.0, &[]);
    let c = reqwest::Client::new();
    let msgs = sse_messages(
        &c,
        &d.url("/v1/estimates/stream?topics=estimate,sim_truth&fingers=1"),
        400,
    )
    .await;
    let (_, arm) = get(&c, &d.url("/v1/sim/arm")).await;
    let mut estimates = std::collections::HashMap::new();
    let mut truths = Vec::new();
    for m in &msgs {
        assert_eq!(m["finger"], 1, "{m}");
        match m["topic"].as_str() {
            Some("estimate") => {
                estimates.insert(m["seq"].as_u64().unwrap(), m.clone());
            }
            Some("sim_truth") => truths.push(m.clone()),
            other => panic!("topic {other:?}: {m}"),
        }
    }
    assert!(truths.len() >= 150, "{} sim_truth messages", truths.len());
    let mut paired = 0;
    for t in &truths {
        let data = &t["data"];
        assert_eq!(data["finger"], 1);
        assert_eq!(data["t"], t["t"]);
        assert_eq!(data["joints"].as_array().map(Vec::len), Some(2), "{t}");
        // The arm is at rest: the truth's hand pose is the arm's.
        assert_eq!(data["hand_pose"], arm["pose"], "{t}");
        // The default scene leaves the fingers in free air.
        assert_eq!(data["contacts"], json!([]), "{t}");
        if let Some(e) = estimates.get(&t["seq"].as_u64().unwrap()) {
            assert_eq!(e["t"], t["t"], "estimate {e}\ntruth {t}");
            assert_eq!(e["data"]["sync"], data["sync"]);
            paired += 1;
        }
    }
    assert!(
        paired >= truths.len() * 9 / 10,
        "{paired} of {}",
        truths.len()
    );
}

#[tokio::test]
async fn arm_and_sim_truth_are_for_the_simulated_hand_only() {
    let dir = TempDir::new("sim-only");
    // A replayed candump log: one SYNC.
    let log = dir.0.join("one.log");
    std::fs::write(&log, "(1765600000.000000) vcan0 080#0000\n").unwrap();
    let data = dir.0.join("data");
    let d = Daemon::start(&data, &["--replay", log.to_str().unwrap()]);
    let c = reqwest::Client::new();
    let (s, e) = get(&c, &d.url("/v1/sim/arm")).await;
    assert_eq!(
        (s, e["error"]["code"].as_str()),
        (409, Some("sim_only")),
        "{e}"
    );
    let (s, e) = post(
        &c,
        &d.url("/v1/sim/arm"),
        Some(json!({"waypoints": [{"pose": {"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "duration_s": 1.0}]})),
    )
    .await;
    assert_eq!(
        (s, e["error"]["code"].as_str()),
        (409, Some("sim_only")),
        "{e}"
    );
    let r = c
        .get(d.url("/v1/estimates/stream?topics=sim_truth"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
}
