//! Faults injected into the simulated hand through `POST /v1/sim/faults`,
//! seen the way a user sees them: in `GET /v1/hand` and on `/v1/stream`.

mod common;

use std::time::{Duration, Instant};

use common::{Daemon, TempDir, get, post};
use serde_json::{Value, json};

async fn hand(c: &reqwest::Client, d: &Daemon) -> Value {
    let (s, h) = get(c, &d.url("/v1/hand")).await;
    assert_eq!(s, 200);
    h
}

/// Polls `/v1/hand` until `pred` holds; the time it took.
async fn until(
    c: &reqwest::Client,
    d: &Daemon,
    limit: Duration,
    pred: impl Fn(&Value) -> bool,
) -> Option<Duration> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if pred(&hand(c, d).await) {
            return Some(start.elapsed());
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    None
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn injected_faults_are_reported_and_recovered() {
    let dir = TempDir::new("faults");
    let d = Daemon::start(&dir.0, &[]);
    let c = reqwest::Client::new();
    tokio::time::sleep(Duration::from_millis(300)).await;

    // A silent node: stale within 50 ms (plus a poll's worth), then back.
    let (s, v) = post(
        &c,
        &d.url("/v1/sim/faults"),
        Some(json!({"kind": "silent", "finger": 2, "duration_s": 0.4})),
    )
    .await;
    assert_eq!(s, 202, "{v}");
    assert!(v["to"].as_f64().unwrap() - v["from"].as_f64().unwrap() > 0.39);
    let stale = until(&c, &d, Duration::from_secs(1), |h| {
        h["fingers"][2]["stale"] == true
    })
    .await;
    let stale = stale.expect("finger 2 reported stale");
    assert!(stale < Duration::from_millis(100), "stale after {stale:?}");
    assert_eq!(
        hand(&c, &d).await["fingers"][1]["stale"],
        false,
        "only finger 2"
    );
    until(&c, &d, Duration::from_secs(2), |h| {
        h["fingers"][2]["stale"] == false
    })
    .await
    .expect("finger 2 recovered");
    let h = hand(&c, &d).await;
    assert_eq!(h["fingers"][2]["stale_events"], 1);
    assert!(
        h["fingers"][2]["gaps"].as_u64().unwrap() >= 300,
        "{}",
        h["fingers"][2]
    );
    assert_eq!(h["fingers"][0]["gaps"], 0);

    // Bus off: the bus goes silent, then recovers. (A loaded machine can
    // stall the daemon past the 50 ms silence limit too: count from here.)
    let recoveries = hand(&c, &d).await["bus"]["recoveries"]
        .as_u64()
        .expect("recoveries");
    let (s, _) = post(
        &c,
        &d.url("/v1/sim/faults"),
        Some(json!({"kind": "bus_off", "duration_s": 0.3})),
    )
    .await;
    assert_eq!(s, 202);
    until(&c, &d, Duration::from_secs(1), |h| {
        h["bus"]["silent"] == true
    })
    .await
    .expect("the bus reported silent");
    until(&c, &d, Duration::from_secs(2), |h| {
        h["bus"]["silent"] == false
            && h["bus"]["recoveries"]
                .as_u64()
                .is_some_and(|r| r > recoveries)
    })
    .await
    .expect("the bus recovered");

    // Corrupted frames are counted, never fatal.
    let before = hand(&c, &d).await["bus"]["undecodable"].as_u64().unwrap();
    let (s, _) = post(
        &c,
        &d.url("/v1/sim/faults"),
        Some(json!({"kind": "corrupt", "probability": 0.2, "duration_s": 0.5})),
    )
    .await;
    assert_eq!(s, 202);
    tokio::time::sleep(Duration::from_millis(800)).await;
    let h = hand(&c, &d).await;
    let counted = h["bus"]["undecodable"].as_u64().unwrap() - before;
    assert!(counted > 5, "{counted} undecodable frames counted");
    let (s, _) = get(&c, &d.url("/v1/health")).await;
    assert_eq!(s, 200, "still up");

    // Bad requests are refused.
    for bad in [
        json!({"kind": "silent", "finger": 9, "duration_s": 0.1}),
        json!({"kind": "silent", "finger": 0, "duration_s": 11}),
        json!({"kind": "bus_off", "duration_s": 0}),
        json!({"kind": "corrupt", "probability": 2, "duration_s": 1}),
        json!({"kind": "melt", "duration_s": 1}),
    ] {
        let (s, v) = post(&c, &d.url("/v1/sim/faults"), Some(bad.clone())).await;
        assert_eq!(s, 400, "{bad} → {v}");
        assert_eq!(v["error"]["code"], "invalid_request");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn faults_need_the_simulated_hand() {
    // A replayed log: no simulator to inject into.
    let dir = TempDir::new("faults-replay");
    let log = dir.0.join("one.log");
    std::fs::write(&log, "(1700000000.000000) can0 080#\n").unwrap();
    let d = Daemon::start(&dir.0, &["--replay", log.to_str().unwrap()]);
    let c = reqwest::Client::new();
    let (s, v) = post(
        &c,
        &d.url("/v1/sim/faults"),
        Some(json!({"kind": "bus_off", "duration_s": 0.1})),
    )
    .await;
    assert_eq!(s, 409, "{v}");
    assert_eq!(v["error"]["code"], "sim_only");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stuck_sensor_is_flagged_while_its_joint_moves_and_cleared_after() {
    let dir = TempDir::new("stuck");
    let d = Daemon::start(&dir.0, &[]);
    let c = reqwest::Client::new();
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(hand(&c, &d).await["fingers"][1]["stuck_sensors"], json!([]));
    // Sensor 0 of finger 1 (its base joint's first) repeats its count; the
    // joint's other sensor moves with its noise (1 mV, 13 counts RMS).
    let (s, v) = post(
        &c,
        &d.url("/v1/sim/faults"),
        Some(json!({"kind": "stuck", "finger": 1, "sensor": 0, "duration_s": 0.6})),
    )
    .await;
    assert_eq!(s, 202, "{v}");
    assert_eq!(v["sensor"], 0, "{v}");
    let flagged = until(&c, &d, Duration::from_secs(1), |h| {
        h["fingers"][1]["stuck_sensors"] == json!([0])
    })
    .await
    .expect("the stuck sensor is flagged");
    // 50 ms to decide, plus a poll's and a loaded machine's worth.
    assert!(flagged < Duration::from_millis(300), "after {flagged:?}");
    let h = hand(&c, &d).await;
    for f in [0, 2, 3] {
        assert_eq!(
            h["fingers"][f]["stuck_sensors"],
            json!([]),
            "finger {f}: {h}"
        );
    }
    let (s, latest) = get(&c, &d.url("/v1/estimates/latest")).await;
    assert_eq!(s, 200);
    assert_eq!(
        latest["estimates"][1]["quality"]["stuck_sensors"],
        json!([0]),
        "{}",
        latest["estimates"][1]
    );
    let metrics = c
        .get(d.url("/metrics"))
        .send()
        .await
        .expect("metrics")
        .text()
        .await
        .expect("text");
    assert!(
        metrics
            .lines()
            .any(|l| l.starts_with("handd_sensor_stuck{finger=\"1\"} 1")),
        "{}",
        metrics
            .lines()
            .filter(|l| l.contains("stuck"))
            .collect::<Vec<_>>()
            .join("\n")
    );
    // The fault ends: the sensor moves again and is cleared.
    until(&c, &d, Duration::from_secs(2), |h| {
        h["fingers"][1]["stuck_sensors"] == json!([])
    })
    .await
    .expect("cleared once the sensor moves");
    for bad in [
        json!({"kind": "stuck", "finger": 1, "sensor": 4, "duration_s": 0.1}),
        json!({"kind": "stuck", "finger": 7, "sensor": 0, "duration_s": 0.1}),
        json!({"kind": "stuck", "finger": 1, "duration_s": 0.1}),
    ] {
        let (s, v) = post(&c, &d.url("/v1/sim/faults"), Some(bad.clone())).await;
        assert_eq!(s, 400, "{bad} → {v}");
    }
}
