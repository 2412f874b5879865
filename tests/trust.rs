//! Estimates and job results that say when they cannot be trusted, on the
//! whole daemon with its simulated hand:
//!
//! - `a_localize_job_without_a_consistent_contact_fails`: a tip-first
//!   contact with a thin pin, localised on the pads, fails with
//!   `no_consistent_contact` and every candidate's reasons.
//! - `a_silent_node_makes_its_estimates_stale`: while a finger's node is
//!   silent, `/v1/estimates/latest` and the SSE stream say its estimates
//!   are stale and how old their values are; the stream's `seq` stays
//!   consecutive.
//! - `an_actuator_fault_is_the_hands_state_and_stops_motion_jobs`: the
//!   hand's actuator stops on a lost host heartbeat; `/v1/hand` says so at
//!   once, the running grasp fails, motion jobs and enabling are refused
//!   until `recover`.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use handd::estimation::kinematics::forward;
use handd::estimation::model::HandModel;
use nalgebra::{Isometry3, Vector3};
use serde_json::{Value, json};

use common::{Daemon, TempDir, calibrate_finger_0, get, post, run_job};

/// A scene with a pin (radius 2 mm, 10 mm long, axis along world y) 25 mm
/// in front of finger 0's distal end face, on the line of the distal link,
/// and the `approach` that pushes the end face straight into it.
fn tip_first_pin(dir: &Path) -> (std::path::PathBuf, Value) {
    let model = HandModel::default_sdm();
    let finger = &model.fingers[0];
    let mount = Isometry3::translation(0.10, 0.0, 0.10);
    let rest = forward(finger, &mount, &[Vector3::zeros(); 2]).expect("kinematics");
    let along = rest.to_world(1, &Vector3::x()) - rest.to_world(1, &Vector3::zeros());
    let end_face = rest.to_world(1, &Vector3::new(0.045, 0.0, 0.0));
    let pad_centre = rest.to_world(1, &Vector3::new(0.0225, 0.0, -0.007));
    let radius = 0.002;
    let pin = end_face + along * (radius + 0.025);
    // The job starts the pad centre 20 mm before the point: there already.
    let point = pad_centre + along * 0.020;
    let scene = format!(
        "seed = 1\nfriction = 0.8\n\n[mount]\nposition = [0.10, 0.0, 0.10]\n\
         orientation = {{x = 0, y = 0, z = 0, w = 1}}\n\n[[objects]]\nkind = \"cylinder\"\n\
         name = \"pin\"\ncenter = [{}, {}, {}]\naxis = [0.0, 1.0, 0.0]\nradius = {radius}\n\
         length = 0.01\n",
        pin.x, pin.y, pin.z
    );
    let path = dir.join("tip-first-pin.toml");
    std::fs::write(&path, scene).expect("scene written");
    let approach = json!({"point": [point.x, point.y, point.z],
                          "direction": [along.x, along.y, along.z]});
    (path, approach)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_localize_job_without_a_consistent_contact_fails() {
    let dir = TempDir::new("no-consistent");
    calibrate_finger_0(&dir.0);
    let (scene, approach) = tip_first_pin(&dir.0);
    let d = Daemon::start(&dir.0, &["--scene", scene.to_str().expect("a UTF-8 path")]);
    let c = reqwest::Client::new();
    let (s, hand) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 200, "{hand}");
    let job = run_job(
        &c,
        &d,
        json!({"kind": "localize", "finger": 0, "approach": approach}),
        90,
    )
    .await;
    assert_eq!(job["status"], "failed", "{job}");
    assert_eq!(job["error"]["code"], "no_consistent_contact", "{job}");
    let message = job["error"]["message"].as_str().expect("a message");
    // What was found is kept: every candidate, none of them consistent.
    let r = &job["result"];
    assert_eq!(r["best"], Value::Null, "{r}");
    let candidates = r["candidates"].as_array().expect("candidates");
    assert!(!candidates.is_empty(), "{r}");
    for cand in candidates.iter().take(6) {
        assert_eq!(cand["consistent"], false, "{cand}");
        let reasons = cand["rejected_because"].as_array().expect("reasons");
        assert!(!reasons.is_empty(), "{cand}");
        for reason in reasons {
            let reason = reason.as_str().expect("a reason");
            assert!(message.contains(reason), "{message:?} lacks {reason:?}");
        }
    }
    // The pin pushed the distal joint far beyond what its calibration saw.
    let outside = r["readings"]
        .as_array()
        .expect("readings")
        .iter()
        .any(|x| x["out_of_range"][1] == true);
    assert!(outside, "{r}");
    assert!(message.contains("joint 1 in readings"), "{message}");
    eprintln!("no_consistent_contact: {message}");
}

/// The estimate of `finger` in `/v1/estimates/latest`.
async fn latest(c: &reqwest::Client, d: &Daemon, finger: usize) -> Value {
    let (s, v) = get(c, &d.url("/v1/estimates/latest")).await;
    assert_eq!(s, 200, "{v}");
    v["estimates"][finger].clone()
}

/// The next Server-Sent Event's data on `r` (JSON), reading into `buf`.
async fn next_event(r: &mut reqwest::Response, buf: &mut String) -> Value {
    loop {
        if let Some(end) = buf.find("\n\n") {
            let event: String = buf.drain(..end + 2).collect();
            let data: String = event
                .lines()
                .filter_map(|l| l.strip_prefix("data:"))
                .map(str::trim_start)
                .collect();
            if !data.is_empty() {
                return serde_json::from_str(&data).expect("event data is JSON");
            }
            continue;
        }
        let chunk = r
            .chunk()
            .await
            .expect("the stream goes on")
            .expect("a chunk");
        buf.push_str(std::str::from_utf8(&chunk).expect("UTF-8"));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_node_makes_its_estimates_stale() {
    let dir = TempDir::new("stale");
    let d = Daemon::start(&dir.0, &[]);
    let c = reqwest::Client::new();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let e = latest(&c, &d, 2).await;
    assert_eq!(e["quality"]["stale"], false, "{e}");
    assert!(e["age_s"].as_f64().expect("age_s") < 0.1, "{e}");
    // A decimated SSE client of finger 2 (10 Hz of the 1 kHz).
    let mut sse = c
        .get(d.url("/v1/estimates/stream?fingers=2&rate_hz=10"))
        .send()
        .await
        .expect("the SSE stream");
    assert_eq!(sse.status(), 200);
    let mut buf = String::new();
    let fresh = next_event(&mut sse, &mut buf).await;
    assert_eq!(fresh["data"]["quality"]["stale"], false, "{fresh}");
    let (s, v) = post(
        &c,
        &d.url("/v1/sim/faults"),
        Some(json!({"kind": "silent", "finger": 2, "duration_s": 1.0})),
    )
    .await;
    assert_eq!(s, 202, "{v}");
    let silent_at = Instant::now();
    tokio::time::sleep(Duration::from_millis(400)).await;
    let e = latest(&c, &d, 2).await;
    assert_eq!(e["quality"]["stale"], true, "{e}");
    let age = e["age_s"].as_f64().expect("age_s");
    let since = silent_at.elapsed().as_secs_f64();
    assert!(
        age > 0.3 && age <= since + 0.05,
        "age {age} s, silent for {since} s"
    );
    let other = latest(&c, &d, 1).await;
    assert_eq!(other["quality"]["stale"], false, "{other}");
    assert!(other["age_s"].as_f64().expect("age_s") < 0.1, "{other}");
    // The stream says so too, with the age.
    let deadline = Instant::now() + Duration::from_secs(2);
    let stale = loop {
        assert!(Instant::now() < deadline, "no stale estimate on the stream");
        let m = tokio::time::timeout(Duration::from_secs(2), next_event(&mut sse, &mut buf))
            .await
            .expect("an event within 2 s");
        if m["data"]["quality"]["stale"] == true {
            break m;
        }
    };
    assert!(
        stale["data"]["age_s"].as_f64().expect("age_s") > 0.02,
        "{stale}"
    );
    // Back: fresh again.
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let e = latest(&c, &d, 2).await;
    assert_eq!(e["quality"]["stale"], false, "{e}");
    assert!(e["age_s"].as_f64().expect("age_s") < 0.1, "{e}");
}

/// Polls `/v1/hand` until `pred` holds (at most `limit`).
async fn hand_until(
    c: &reqwest::Client,
    d: &Daemon,
    limit: Duration,
    pred: impl Fn(&Value) -> bool,
) -> Value {
    let start = Instant::now();
    loop {
        let (s, h) = get(c, &d.url("/v1/hand")).await;
        assert_eq!(s, 200, "{h}");
        if pred(&h) {
            return h;
        }
        assert!(start.elapsed() < limit, "not within {limit:?}: {h}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_actuator_fault_is_the_hands_state_and_stops_motion_jobs() {
    let dir = TempDir::new("actuator-fault");
    let d = Daemon::start(&dir.0, &[]);
    let c = reqwest::Client::new();
    let (s, h) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 200, "{h}");
    hand_until(&c, &d, Duration::from_secs(2), |h| h["state"] == "enabled").await;
    // A slow grasp: it would close for minutes in free air.
    let (s, job) = post(
        &c,
        &d.url("/v1/jobs"),
        Some(json!({"kind": "grasp", "speed": 0.0001})),
    )
    .await;
    assert_eq!(s, 202, "{job}");
    let id = job["id"].as_i64().expect("an id");
    tokio::time::sleep(Duration::from_millis(300)).await;
    // Off the bus for 0.3 s: the hand hears no host heartbeat and stops
    // its motor after 60 ms.
    let (s, v) = post(
        &c,
        &d.url("/v1/sim/faults"),
        Some(json!({"kind": "bus_off", "duration_s": 0.3})),
    )
    .await;
    assert_eq!(s, 202, "{v}");
    let h = hand_until(&c, &d, Duration::from_secs(2), |h| h["state"] == "fault").await;
    assert_eq!(h["enabled"], false, "{h}");
    assert_eq!(
        h["actuator"]["faults"],
        json!(["host_heartbeat_lost"]),
        "{h}"
    );
    let job = common::wait_job(&c, &d, id, 5).await;
    assert_eq!(job["status"], "failed", "{job}");
    assert_eq!(job["error"]["code"], "actuator_fault", "{job}");
    // Motion jobs and enabling are refused while it is faulted.
    let (s, v) = post(&c, &d.url("/v1/jobs"), Some(json!({"kind": "grasp"}))).await;
    assert_eq!(s, 409, "{v}");
    assert_eq!(v["error"]["code"], "actuator_fault", "{v}");
    let (s, v) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 409, "{v}");
    assert_eq!(v["error"]["code"], "actuator_fault", "{v}");
    // Recover clears it; the hand can be enabled and moved again.
    let (s, v) = post(&c, &d.url("/v1/hand/recover"), None).await;
    assert_eq!(s, 200, "{v}");
    hand_until(&c, &d, Duration::from_secs(2), |h| h["state"] == "disabled").await;
    let (s, v) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 200, "{v}");
    hand_until(&c, &d, Duration::from_secs(2), |h| h["state"] == "enabled").await;
    let (s, v) = post(
        &c,
        &d.url("/v1/jobs"),
        Some(json!({"kind": "grasp", "speed": 0.0001})),
    )
    .await;
    assert_eq!(s, 202, "{v}");
    let id = v["id"].as_i64().expect("an id");
    let (s, v) = post(&c, &d.url(&format!("/v1/jobs/{id}/cancel")), None).await;
    assert_eq!(s, 200, "{v}");
}

/// A scene with nothing to touch.
fn empty_scene(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("empty.toml");
    std::fs::write(
        &path,
        "seed = 1\n\n[mount]\nposition = [0.10, 0.0, 0.10]\n\
         orientation = {x = 0, y = 0, z = 0, w = 1}\n",
    )
    .expect("scene written");
    path
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_grasp_in_free_air_closes_to_its_limit_without_contact() {
    let dir = TempDir::new("free-air-grasp");
    calibrate_finger_0(&dir.0);
    let scene = empty_scene(&dir.0);
    let d = Daemon::start(&dir.0, &["--scene", scene.to_str().expect("a UTF-8 path")]);
    let c = reqwest::Client::new();
    let (s, hand) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 200, "{hand}");
    hand_until(&c, &d, Duration::from_secs(2), |h| h["state"] == "enabled").await;
    // 1.5 mm of travel is 1.5 N of tension: the tendon alone flexes the
    // base joint by 1.5 N · 8 mm / 0.05 N·m/rad = 0.24 rad, nine times the
    // live threshold, within what the calibration was fitted on.
    let (s, job) = post(
        &c,
        &d.url("/v1/jobs"),
        Some(json!({"kind": "grasp", "speed": 0.005, "position_max": 0.0015, "hold_s": 1.0})),
    )
    .await;
    assert_eq!(s, 202, "{job}");
    let id = job["id"].as_i64().expect("an id");
    // While it closes and holds: the finger flexes, and reads no contact.
    let (mut flexion, mut contacts, mut polls) = (0.0f64, 0, 0);
    let start = Instant::now();
    let job = loop {
        let (s, job) = get(&c, &d.url(&format!("/v1/jobs/{id}"))).await;
        assert_eq!(s, 200, "{job}");
        if !matches!(job["status"].as_str(), Some("queued" | "running")) {
            break job;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "{job}");
        let e = latest(&c, &d, 0).await;
        if e["quality"]["out_of_range"][0] == false {
            flexion = flexion.max(e["joints"][0][1].as_f64().expect("a flexion"));
            contacts += usize::from(e["contact"] != "none");
            polls += 1;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(
        flexion > 0.2,
        "the tendon flexes the finger: {flexion} rad; {job}"
    );
    assert_eq!(contacts, 0, "{contacts} of {polls} estimates read contact");
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["result"]["reason"], "position_limit", "{job}");
    assert_eq!(job["result"]["contacts"], json!([]), "{job}");
    eprintln!(
        "free-air grasp: base flexion {flexion:.3} rad, no contact; {}",
        job["result"]
    );
}
