//! A daemon on a replayed candump log: the routes that only succeed
//! without the simulated arm (`PUT /v1/hand/pose`, `POST
//! /v1/jobs/{id}/truth`), what is refused there, and a gapless log
//! reaching the pipeline whole. Driven through the router in process.

mod common;

use std::sync::OnceLock;
use std::time::Duration;

use common::TempDir;
use common::api::{Api, replay_log, trace_job, vec3};
use serde_json::{Value, json};

/// A daemon replaying `seconds` of the simulated hand, and the log's
/// directory (removed on drop, after the daemon).
async fn replay(name: &str, seconds: u32) -> (Api, TempDir) {
    let dir = TempDir::new(&format!("replay-log-{name}"));
    let log = dir.0.join("session.log");
    std::fs::write(&log, replay_log_of(seconds)).expect("the log is written");
    (Api::replaying(name, log).await, dir)
}

/// `seconds` of the simulated hand as a candump log, made once a length.
fn replay_log_of(seconds: u32) -> &'static str {
    static LOGS: [OnceLock<String>; 2] = [OnceLock::new(), OnceLock::new()];
    let slot = match seconds {
        12 => &LOGS[0],
        4 => &LOGS[1],
        _ => panic!("no {seconds} s log"),
    };
    slot.get_or_init(|| replay_log(seconds))
}

/// The daemon's clock, from the newest estimate (waiting up to 5 s for the
/// replay's first one: the daemon may be asked before it has decoded a
/// frame).
async fn daemon_now(d: &Api) -> f64 {
    for _ in 0..100 {
        let v = d.get("/v1/estimates/latest").await.json();
        let e = &v["estimates"][0];
        if let (Some(t), Some(age)) = (e["t"].as_f64(), e["age_s"].as_f64()) {
            return t + age;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("no estimate in 5 s of replay");
}

/// Finger 0's estimate quality.
async fn quality(d: &Api) -> Value {
    let v = d.get("/v1/estimates/latest").await.json();
    v["estimates"][0]["quality"].clone()
}

/// The identity quaternion.
fn id_q() -> Value {
    json!({"x": 0, "y": 0, "z": 0, "w": 1})
}

/// Two poses 10 ms apart, the newest at the daemon's clock; that time.
async fn two_timed_poses(d: &Api) -> f64 {
    let t1 = daemon_now(d).await;
    for (t, x) in [(t1 - 0.01, 0.2), (t1, 0.21)] {
        let a = d
            .put_json(
                "/v1/hand/pose",
                &json!({"position": [x, 0, 0.1], "orientation": id_q(), "t": t}),
            )
            .await;
        assert_eq!(a.status, 200, "a timed pose: {}", a.body);
    }
    t1
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_names_the_replay_as_the_source() {
    let (d, _log) = replay("health", 12).await;
    let h = d.get("/v1/health").await.json();
    assert_eq!(h["source"], "replay", "{h}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn enable_is_refused_with_409_read_only_on_a_replay() {
    let (d, _log) = replay("enable", 12).await;
    let a = d.post("/v1/hand/enable").await;
    assert!(
        a.error_problem(409, "read_only").is_none(),
        "enable a replay: {} {}",
        a.status,
        a.body
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pose_put_on_a_replay_is_taken_normalised_and_shown_by_the_hand() {
    let (d, _log) = replay("pose", 12).await;
    let q = (0.1f64, 0.2f64, 0.3f64);
    let w = (1.0 - q.0 * q.0 - q.1 * q.1 - q.2 * q.2).sqrt() * 1.0004;
    let pose = json!({"position": [0.25, -0.1, 0.15], "orientation": {"x": q.0, "y": q.1, "z": q.2, "w": w}});
    let a = d.put_json("/v1/hand/pose", &pose).await;
    assert_eq!(a.status, 200, "PUT pose on a replay: {}", a.body);
    let v = a.json();
    let o = &v["hand_pose"]["orientation"];
    let n: f64 = ["x", "y", "z", "w"]
        .iter()
        .map(|k| o[k].as_f64().unwrap_or(0.0).powi(2))
        .sum();
    assert!(
        (n - 1.0).abs() < 1e-9,
        "the answer's quaternion is unit: {v}"
    );
    assert!((o["x"].as_f64().unwrap_or(0.0) - 0.1).abs() < 1e-3, "{v}");
    let p = vec3(&v["hand_pose"]["position"]).expect("a position");
    assert!(
        p.iter()
            .zip([0.25, -0.1, 0.15])
            .all(|(a, b)| (a - b).abs() < 1e-12),
        "{v}"
    );
    let h = d.get("/v1/hand").await.json();
    let hp = vec3(&h["hand_pose"]["position"]).expect("hand pose");
    assert!(
        hp.iter()
            .zip([0.25, -0.1, 0.15])
            .all(|(a, b)| (a - b).abs() < 1e-9),
        "{h}"
    );
    let age = h["hand_pose_age_s"]
        .as_f64()
        .expect("an age once a pose was put");
    assert!((0.0..5.0).contains(&age), "pose age {age}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pose_with_a_quaternion_that_is_not_unit_is_refused_with_400_on_a_replay() {
    let (d, _log) = replay("pose-not-unit", 12).await;
    let a = d
        .put_json(
            "/v1/hand/pose",
            &json!({"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1.1}}),
        )
        .await;
    assert!(
        a.error_problem(400, "invalid_request").is_none(),
        "non-unit: {} {}",
        a.status,
        a.body
    );
}

/// `t` is when the arm was there, on the daemon's clock: not a number, or
/// far from that clock, is refused naming `t`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pose_time_not_a_number_or_far_from_the_daemon_clock_is_refused_naming_t() {
    let (d, _log) = replay("pose-bad-t", 12).await;
    for bad in [json!("soon"), json!(1000.0), json!(true)] {
        let a = d
            .put_json(
                "/v1/hand/pose",
                &json!({"position": [0, 0, 0], "orientation": id_q(), "t": bad}),
            )
            .await;
        assert!(
            a.error_problem(400, "invalid_request").is_none() && a.body.contains("t:"),
            "t = {bad}: {} {}",
            a.status,
            a.body
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn samples_after_the_newest_timed_pose_are_extrapolated() {
    let (d, _log) = replay("pose-extrapolated", 12).await;
    two_timed_poses(&d).await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let q = quality(&d).await;
    assert_eq!(q["pose_extrapolated"], true, "{q}");
    assert!(q["pose_age_s"].as_f64().expect("an age") > 0.05, "{q}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn samples_between_two_timed_poses_are_not_extrapolated() {
    let (d, _log) = replay("pose-between", 12).await;
    let t1 = two_timed_poses(&d).await;
    // A pose 30 s ahead: the samples from now on lie between two poses.
    let a = d
        .put_json(
            "/v1/hand/pose",
            &json!({"position": [0.5, 0, 0.1], "orientation": id_q(), "t": t1 + 30.0}),
        )
        .await;
    assert_eq!(a.status, 200, "{}", a.body);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let q = quality(&d).await;
    assert_eq!(
        (&q["pose_extrapolated"], &q["pose_age_s"]),
        (&json!(false), &json!(0.0)),
        "{q}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_that_drives_the_arm_is_refused_with_409_needs_arm_on_a_replay() {
    let (d, _log) = replay("needs-arm", 12).await;
    let a = d.post_json("/v1/jobs", &trace_job(30.0)).await;
    assert!(
        a.error_problem(409, "needs_arm").is_none(),
        "trace on a replay: {} {}",
        a.status,
        a.body
    );
}

/// A hardware calibration job of finger 0 joint 0, running; its id.
async fn running_calibration_job(d: &Api) -> i64 {
    let id = d
        .submit(json!({"kind": "calibration", "finger": 0, "joint": 0, "duration_s": 3}))
        .await;
    d.job_status(id, "running", Duration::from_secs(2)).await;
    id
}

/// Three seconds of truth for a calibration job.
fn truth() -> Value {
    let truth: Vec<Value> = (0..300)
        .map(|k| {
            let t = k as f64 * 0.01;
            json!({"t": t, "angles": [0.05 * (1.3 * t).sin(), -0.1 * (0.7 * t).sin(), 0.01 * t]})
        })
        .collect();
    json!({ "truth": truth })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hardware_calibration_job_takes_posted_truth_and_fits_with_it() {
    let (d, _log) = replay("calibration-job", 12).await;
    let id = running_calibration_job(&d).await;
    let a = d.post_json(&format!("/v1/jobs/{id}/truth"), &truth()).await;
    assert_eq!(
        a.status, 200,
        "truth for a hardware calibration job: {}",
        a.body
    );
    let v = a.json();
    assert_eq!(v["id"], id, "the answer is the job: {v}");
    let j = d.job_final(id, Duration::from_secs(15)).await;
    assert!(
        j["status"] == "succeeded" || j["status"] == "failed",
        "the job fitted (or said why not) with the posted truth: {j}"
    );
    if j["status"] == "failed" {
        assert!(
            j["error"]["code"].as_str().is_some_and(|c| !c.is_empty()),
            "{j}"
        );
    } else {
        assert!(j["result"]["calibration_id"].as_i64().is_some(), "{j}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_truth_upload_for_a_calibration_job_is_refused_with_409() {
    let (d, _log) = replay("calibration-job-twice", 12).await;
    let id = running_calibration_job(&d).await;
    let path = format!("/v1/jobs/{id}/truth");
    let a = d.post_json(&path, &truth()).await;
    assert_eq!(a.status, 200, "the first truth upload: {}", a.body);
    let a = d.post_json(&path, &truth()).await;
    assert!(
        a.error_problem(409, "conflict").is_none()
            || a.error_problem(409, "job_finished").is_none(),
        "a second truth upload: {} {}",
        a.status,
        a.body
    );
}

/// A replayed log (recorded speed) reaches the pipeline whole: the log has
/// a SYNC and four sensor frames every millisecond, no gaps.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_gapless_replayed_log_reaches_the_pipeline_without_gaps() {
    let (r, _log) = replay("gapless", 4).await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let h = r.get("/v1/hand").await.json();
    assert!(
        h["bus"]["frames"].as_u64().is_some_and(|f| f > 5000),
        "replayed frames after 1.5 s: {}",
        h["bus"]
    );
    assert_eq!(
        h["bus"]["sync_gaps"], 0,
        "a gapless log replays without SYNC gaps: {}",
        h["bus"]
    );
    for f in 0..4 {
        assert_eq!(
            h["fingers"][f]["gaps"], 0,
            "finger {f}: no missed samples: {}",
            h["fingers"][f]
        );
    }
}
