//! `/v1/health`, `/v1/hand*`, `/v1/model` and `/v1/estimates/latest` on
//! the simulated hand: what they answer at start, the pose and model
//! bodies they refuse, and enable / estop / recover / disable. Driven
//! through the router in process.

mod common;

use std::time::{Duration, Instant};

use common::api::{Api, Checks, calibrate_f0j0, identity_pose, state_is, trace_job};
use serde_json::{Value, json};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_reports_ok_the_version_the_simulated_source_and_the_uptime() {
    let d = Api::start("health").await;
    let mut c = Checks::new();
    let a = d.get("/v1/health").await;
    if c.status("health", &a, 200) {
        let v = a.json();
        c.that(v["status"] == "ok", format!("health status: {v}"));
        c.that(
            v["version"] == env!("CARGO_PKG_VERSION"),
            format!("health version: {v}"),
        );
        c.that(v["source"] == "sim", format!("health source: {v}"));
        c.that(
            v["uptime_s"]
                .as_f64()
                .is_some_and(|u| (0.0..600.0).contains(&u)),
            format!("health uptime: {v}"),
        );
    }
    c.finish("health_reports_ok_the_version_the_simulated_source_and_the_uptime");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_hand_starts_disabled_with_four_uncalibrated_fingers_at_1_khz() {
    let d = Api::start("hand-at-start").await;
    let mut c = Checks::new();
    let a = d.get("/v1/hand").await;
    if c.status("hand", &a, 200) {
        let v = a.json();
        c.that(v["source"] == "sim", format!("hand source: {v}"));
        c.that(
            v["enabled"] == false,
            format!("hand starts not enabled: {}", v["enabled"]),
        );
        c.that(
            ["disabled", "unknown"].contains(&v["state"].as_str().unwrap_or("")),
            format!("hand starts disabled: {}", v["state"]),
        );
        let fingers = v["fingers"].as_array().cloned().unwrap_or_default();
        c.that(
            fingers.len() == 4,
            format!("4 fingers in the default model: {}", v["fingers"]),
        );
        for (i, f) in fingers.iter().enumerate() {
            c.that(f["index"] == i, format!("finger {i} index: {f}"));
            c.that(
                f["name"] == format!("f{i}"),
                format!("finger {i} name: {f}"),
            );
            c.that(
                f["calibrations"] == json!([null, null]),
                format!("finger {i} starts uncalibrated: {f}"),
            );
        }
        c.that(
            v["sample_rate_hz"] == 1000.0,
            format!("sample rate: {}", v["sample_rate_hz"]),
        );
        c.that(
            v["bus"]["frames"].as_u64().is_some(),
            format!("bus frames: {}", v["bus"]),
        );
    }
    c.finish("the_hand_starts_disabled_with_four_uncalibrated_fingers_at_1_khz");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_latest_estimates_hold_one_per_finger_within_1_s() {
    let d = Api::start("estimates").await;
    let mut c = Checks::new();
    let until = Instant::now() + Duration::from_secs(1);
    let latest = loop {
        let v = d.get("/v1/estimates/latest").await.json();
        let all = v["estimates"]
            .as_array()
            .is_some_and(|e| e.len() == 4 && e.iter().all(|x| !x.is_null()));
        if all || Instant::now() >= until {
            break v;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    let est = latest["estimates"].as_array().cloned().unwrap_or_default();
    c.that(
        est.len() == 4 && est.iter().all(|e| !e.is_null()),
        format!("an estimate per finger within 1 s: {latest}"),
    );
    for (i, e) in est.iter().enumerate().filter(|(_, e)| !e.is_null()) {
        c.that(
            e["finger"] == i,
            format!("estimate {i} finger: {}", e["finger"]),
        );
        let volts = e["volts"].as_array().cloned().unwrap_or_default();
        c.that(
            volts.len() == 4
                && volts
                    .iter()
                    .all(|v| v.as_f64().is_some_and(|v| v > 0.0 && v < 3.3)),
            format!("estimate {i}: 4 voltages in 0..3.3 V: {}", e["volts"]),
        );
        c.that(
            e["joints"].as_array().is_some_and(|j| j.len() == 2),
            format!("estimate {i}: 2 joints: {}", e["joints"]),
        );
        c.that(
            e["quality"]["calibration_missing"] == true,
            format!("estimate {i}: calibration missing: {}", e["quality"]),
        );
    }
    c.finish("the_latest_estimates_hold_one_per_finger_within_1_s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_well_formed_pose_is_refused_with_409_in_simulation() {
    let d = Api::start("pose-in-sim").await;
    let a = d.put_json("/v1/hand/pose", &identity_pose()).await;
    let problem = a.error_problem(409, "conflict");
    assert!(problem.is_none(), "pose in simulation: {problem:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_malformed_pose_is_refused_with_400_before_the_simulation_refuses_it() {
    let d = Api::start("bad-pose").await;
    let mut c = Checks::new();
    let p = "/v1/hand/pose";
    for (label, body) in [
        ("missing orientation", json!({"position": [0, 0, 0]})),
        (
            "missing position",
            json!({"orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}),
        ),
        (
            "position a string",
            json!({"position": "0,0,0", "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}),
        ),
        (
            "2-vector",
            json!({"position": [0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}),
        ),
        (
            "4-vector",
            json!({"position": [0, 0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}),
        ),
        (
            "quaternion missing w",
            json!({"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0}}),
        ),
        (
            "quaternion w string",
            json!({"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": "1"}}),
        ),
        (
            "non-unit quaternion",
            json!({"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 2}}),
        ),
        (
            "zero quaternion",
            json!({"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 0}}),
        ),
        (
            "unknown key",
            json!({"position": [0, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}, "frame": "world"}),
        ),
        ("empty object", json!({})),
    ] {
        let a = d.put_json(p, &body).await;
        c.err(&format!("pose {label}"), &a, 400, "invalid_request");
    }
    let a = d
        .raw(
            "PUT",
            p,
            Some("application/json"),
            br#"{"position": [1e400, 0, 0], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}"#,
        )
        .await;
    c.err(
        "pose 1e400 (not a finite number)",
        &a,
        400,
        "invalid_request",
    );
    c.still_fine(&d).await;
    c.finish("a_malformed_pose_is_refused_with_400_before_the_simulation_refuses_it");
}

/// `GET /v1/model`, expecting 200.
async fn model(d: &Api) -> Value {
    let a = d.get("/v1/model").await;
    assert_eq!(a.status, 200, "GET model: {}", a.body);
    a.json()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_default_model_has_four_fingers_of_a_proximal_and_a_distal_link() {
    let d = Api::start("default-model").await;
    let mut c = Checks::new();
    let model = model(&d).await;
    let fingers = model["fingers"].as_array().cloned().unwrap_or_default();
    c.that(fingers.len() == 4, format!("model has 4 fingers: {model}"));
    c.that(
        fingers.iter().all(|f| {
            f["links"].as_array().is_some_and(|l| {
                l.len() == 2 && l[0]["name"] == "proximal" && l[1]["name"] == "distal"
            })
        }),
        "every finger has proximal and distal links",
    );
    c.that(
        model["fingers"][0]["links"][0]["joint"]["stiffness"]
            == json!([[0.3, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.4]]),
        format!(
            "f0 proximal stiffness: {}",
            model["fingers"][0]["links"][0]["joint"]["stiffness"]
        ),
    );
    c.finish("the_default_model_has_four_fingers_of_a_proximal_and_a_distal_link");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_put_with_a_renamed_finger_is_answered_and_shown_by_model_and_hand() {
    let d = Api::start("renamed-model").await;
    let mut c = Checks::new();
    let mut renamed = model(&d).await;
    renamed["fingers"][0]["name"] = json!("index");
    let a = d.put_json("/v1/model", &renamed).await;
    if c.status("PUT renamed model", &a, 200) {
        c.that(
            a.json()["fingers"][0]["name"] == "index",
            "PUT answers the new model",
        );
        let got = d.get("/v1/model").await.json();
        c.that(
            got["fingers"][0]["name"] == "index",
            format!("GET after PUT: {}", got["fingers"][0]["name"]),
        );
        let hand = d.get("/v1/hand").await.json();
        c.that(
            hand["fingers"][0]["name"] == "index",
            format!("hand after PUT: {}", hand["fingers"][0]),
        );
    }
    c.finish("a_model_put_with_a_renamed_finger_is_answered_and_shown_by_model_and_hand");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_invalid_model_is_refused_with_400() {
    let d = Api::start("bad-model").await;
    let mut c = Checks::new();
    let model = model(&d).await;
    let bad_models = {
        let mut v = Vec::new();
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["joint"]["stiffness"] =
            json!([[-1.0, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.4]]);
        v.push(("stiffness not positive definite", m));
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["joint"]["stiffness"] =
            json!([[0.3, 0.1, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.4]]);
        v.push(("stiffness not symmetric", m));
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["box"] =
            json!({"min": [0.07, -0.01, -0.008], "max": [0.0, 0.01, 0.008]});
        v.push(("box max below min", m));
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["joint"]["orientation"] =
            json!({"x": 0, "y": 0, "z": 0, "w": 3});
        v.push(("joint quaternion not unit", m));
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["pad"] = json!("-q");
        v.push(("pad face -q", m));
        let mut m = model.clone();
        m["fingers"][1]["name"] = m["fingers"][0]["name"].clone();
        v.push(("duplicate finger names", m));
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["name"] = json!("prox:imal");
        v.push(("link name with a colon", m));
        let mut m = model.clone();
        m["colour"] = json!("red");
        v.push(("unknown top-level key", m));
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["joint"]["damping"] = json!(1.0);
        v.push(("unknown nested key", m));
        let mut m = model.clone();
        m["fingers"][0]["links"][0]["joint"]["position"] = json!(["0", "0", "0"]);
        v.push(("position of strings", m));
        v.push(("no fingers", json!({"fingers": []})));
        v.push(("fingers a string", json!({"fingers": "f0"})));
        v.push(("missing fingers", json!({})));
        v
    };
    for (label, m) in bad_models {
        let a = d.put_json("/v1/model", &m).await;
        c.err(&format!("model {label}"), &a, 400, "invalid_request");
    }
    let got = d.get("/v1/model").await.json();
    c.that(got == model, "no refused model was taken");
    c.still_fine(&d).await;
    c.finish("an_invalid_model_is_refused_with_400");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_model_round_trips_through_put_and_get() {
    let d = Api::start("model-round-trip").await;
    let mut c = Checks::new();
    let model = model(&d).await;
    let mut renamed = model.clone();
    renamed["fingers"][0]["name"] = json!("index");
    let a = d.put_json("/v1/model", &renamed).await;
    c.status("PUT renamed model", &a, 200);
    let a = d.put_json("/v1/model", &model).await;
    if c.status("PUT the original model back", &a, 200) {
        let got = d.get("/v1/model").await.json();
        c.that(got == model, "the model round-trips through PUT and GET");
    }
    c.finish("the_model_round_trips_through_put_and_get");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn enable_then_disable_shows_each_state_within_1_s() {
    let d = Api::start("enable-disable").await;
    d.enable().await;
    let a = d.post("/v1/hand/disable").await;
    assert_eq!(a.status, 200, "disable: {}", a.body);
    let h = d
        .hand_until(Duration::from_secs(1), state_is("disabled"))
        .await;
    assert!(
        h.is_some_and(|h| h["enabled"] == false),
        "disabled within 1 s"
    );
}

/// Calibrates finger 0 joint 0, enables the hand, starts a trace and waits until it runs; its id.
async fn running_motion_job(d: &Api) -> i64 {
    calibrate_f0j0(d).await;
    d.enable().await;
    let id = d.submit(trace_job(30.0)).await;
    d.job_status(id, "running", Duration::from_secs(2)).await;
    id
}

/// `POST /v1/hand/estop`, expecting 200, then `GET /v1/hand` until it
/// shows "estopped" (at most 1 s), not enabled.
async fn estop(d: &Api) {
    let a = d.post("/v1/hand/estop").await;
    assert_eq!(a.status, 200, "estop: {}", a.body);
    let h = d
        .hand_until(Duration::from_secs(1), state_is("estopped"))
        .await;
    let h = h.expect("GET /v1/hand shows \"estopped\" within 1 s");
    assert_eq!(h["enabled"], false, "{h}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_estop_cancels_the_running_motion_job() {
    let d = Api::start("estop-cancels").await;
    let id = running_motion_job(&d).await;
    estop(&d).await;
    // The lease (30 s) is renewed by the polling: only the estop ends it.
    let j = d.job_final(id, Duration::from_secs(2)).await;
    assert_eq!(
        j["status"], "cancelled",
        "estop cancels the motion job: {j}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn while_estopped_enable_and_motion_jobs_are_refused_with_409() {
    let d = Api::start("estopped-refuses").await;
    d.enable().await;
    estop(&d).await;
    let a = d.post("/v1/hand/enable").await;
    assert!(
        a.error_problem(409, "estopped").is_none(),
        "enable while estopped: {} {}",
        a.status,
        a.body
    );
    let a = d.post_json("/v1/jobs", &trace_job(30.0)).await;
    assert!(
        a.error_problem(409, "estopped").is_none(),
        "motion job while estopped: {} {}",
        a.status,
        a.body
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_estop_is_accepted_again_while_estopped() {
    let d = Api::start("estop-twice").await;
    d.enable().await;
    estop(&d).await;
    let a = d.post("/v1/hand/estop").await;
    assert_eq!(a.status, 200, "estop is always accepted: {}", a.body);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn recover_after_an_estop_leaves_the_hand_disabled_and_enable_works_again() {
    let d = Api::start("recover").await;
    d.enable().await;
    estop(&d).await;
    let a = d.post("/v1/hand/recover").await;
    assert_eq!(a.status, 200, "recover: {}", a.body);
    let h = d
        .hand_until(Duration::from_secs(1), state_is("disabled"))
        .await;
    let h = h.expect("GET /v1/hand shows \"disabled\" within 1 s of recover");
    assert_eq!(h["enabled"], false, "{h}");
    assert_eq!(d.post("/v1/hand/enable").await.status, 200);
    assert!(
        d.hand_until(Duration::from_secs(1), state_is("enabled"))
            .await
            .is_some()
    );
}

/// openapi.yaml: the Hand an estop answers is the state after the
/// request (the server once answered the state before it).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_estop_answers_the_hand_in_the_estopped_state() {
    let d = Api::start("estop-answer").await;
    d.enable().await;
    let _ = d.post("/v1/hand/disable").await;
    let a = d.post("/v1/hand/estop").await;
    assert!(
        a.status == 200 && a.json()["state"] == "estopped",
        "POST /v1/hand/estop answers state \"estopped\": {} {}",
        a.status,
        a.body
    );
    let _ = d.post("/v1/hand/recover").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_simulated_hand_whose_simulation_stopped_is_restarted_by_recover() {
    use handd::sim::node::lock;
    use nalgebra::{Isometry3, Translation3};

    let d = Api::start("sim-restart").await;
    d.enable().await;
    // The physics made strict (failures not released), and the arm jumped
    // in 1 ms so that the fingers lie deep inside the scene's cylinder
    // (axis at x = 0.30 m, radius 63.5 mm): the solve fails and the
    // simulated hand stops, as a hand whose firmware crashed.
    let fw = d.state.sim.clone().expect("the simulated hand");
    let start = {
        let mut fw = lock(&fw);
        let hand = fw.hand_mut();
        hand.set_lenient(false);
        let start = hand.hand_pose();
        let inside = Isometry3::from_parts(Translation3::new(0.26, 0.0, 0.10), start.rotation);
        hand.set_trajectory(handd::motion::Trajectory::hold(start).then(inside, 0.001));
        start
    };
    let silent = d
        .hand_until(Duration::from_secs(2), |h| h["bus"]["silent"] == true)
        .await;
    assert!(
        silent.is_some(),
        "the bus goes silent when the simulation stops"
    );
    let stopped_at = lock(&fw).hand().time();
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(lock(&fw).hand().time(), stopped_at, "it stays stopped");
    assert_eq!(lock(&fw).power_cycles, 0);

    // The arm back out, then recover: the hand is power-cycled and talks
    // again, disabled (not enabled as before the crash), its bus not silent.
    {
        let mut fw = lock(&fw);
        let hand = fw.hand_mut();
        hand.set_trajectory(handd::motion::Trajectory::hold(start));
        hand.set_lenient(true);
    }
    let a = d.post("/v1/hand/recover").await;
    assert_eq!(a.status, 200, "recover: {}", a.body);
    let back = d
        .hand_until(Duration::from_secs(2), |h| {
            h["bus"]["silent"] == false && h["state"] == "disabled"
        })
        .await;
    let back = back.expect("the hand is back, disabled, within 2 s");
    assert_eq!(back["enabled"], false, "{back}");
    assert!(lock(&fw).hand().time() > stopped_at);
    assert_eq!(lock(&fw).power_cycles, 1);
    let m = d.get("/metrics").await;
    assert!(
        m.body.contains("handd_sim_power_cycles_total 1"),
        "the restart is counted: {}",
        m.body
    );
    // It moves again once enabled.
    d.enable().await;
}
