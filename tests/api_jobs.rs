//! `/v1/jobs*` on the simulated hand: the requests and filters refused,
//! tare jobs, one job at a time, cancel and renew, the job list's order
//! and filters, the lease of motion jobs, truth on a finished job, and
//! the grasp requests openapi.yaml documents. Driven through the router in
//! process.

mod common;

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use common::api::{Api, Checks, calibrate_f0j0, ten_truth_samples, trace_job};
use serde_json::{Value, json};

/// Posts each job request, expecting 400 `invalid_request`, then that no
/// job was stored and that the daemon is fine.
async fn refuse_jobs(name: &str, cases: Vec<(&str, Value)>) {
    let d = Api::start(name).await;
    let mut c = Checks::new();
    for (label, b) in cases {
        let a = d.post_json("/v1/jobs", &b).await;
        c.err(&format!("job {label}"), &a, 400, "invalid_request");
    }
    let a = d.get("/v1/jobs").await;
    if c.status("list jobs", &a, 200) {
        c.that(
            a.json() == json!({"jobs": []}),
            format!("no refused job was stored: {}", a.body),
        );
    }
    c.still_fine(&d).await;
    c.finish(name);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_request_without_a_known_kind_is_refused_with_400() {
    refuse_jobs(
        "a_job_request_without_a_known_kind_is_refused_with_400",
        vec![
            ("missing kind", json!({"finger": 0})),
            ("unknown kind", json!({"kind": "dance"})),
            ("kind a number", json!({"kind": 5})),
            ("kind null", json!({"kind": null})),
        ],
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_malformed_tare_job_is_refused_with_400() {
    refuse_jobs(
        "a_malformed_tare_job_is_refused_with_400",
        vec![
            ("tare unknown key", json!({"kind": "tare", "bogus": 1})),
            ("tare finger -1", json!({"kind": "tare", "finger": -1})),
            ("tare finger 4", json!({"kind": "tare", "finger": 4})),
            ("tare finger 1e30", json!({"kind": "tare", "finger": 1e30})),
            (
                "tare duration a string",
                json!({"kind": "tare", "duration_s": "1"}),
            ),
            (
                "tare duration 1e308",
                json!({"kind": "tare", "duration_s": 1e308}),
            ),
            ("tare duration 0", json!({"kind": "tare", "duration_s": 0})),
        ],
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_malformed_calibration_job_is_refused_with_400() {
    refuse_jobs(
        "a_malformed_calibration_job_is_refused_with_400",
        vec![
            (
                "calibration missing joint",
                json!({"kind": "calibration", "finger": 0}),
            ),
            (
                "calibration joint 2",
                json!({"kind": "calibration", "finger": 0, "joint": 2}),
            ),
            (
                "calibration duration 1",
                json!({"kind": "calibration", "finger": 0, "joint": 0, "duration_s": 1}),
            ),
            (
                "calibration features bad",
                json!({"kind": "calibration", "finger": 0, "joint": 0, "features": "quartic"}),
            ),
            (
                "calibration features of a third sensor",
                json!({"kind": "calibration", "finger": 0, "joint": 0, "features": ["V0", "V2"]}),
            ),
            (
                "calibration activate \"yes\"",
                json!({"kind": "calibration", "finger": 0, "joint": 0, "activate": "yes"}),
            ),
        ],
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_malformed_trace_job_is_refused_with_400() {
    refuse_jobs(
        "a_malformed_trace_job_is_refused_with_400",
        vec![
            (
                "trace missing target",
                json!({"kind": "trace", "finger": 0}),
            ),
            ("trace target sphere", {
                let mut b = trace_job(30.0);
                b["target"]["kind"] = json!("sphere");
                b
            }),
            ("trace zero axis", {
                let mut b = trace_job(30.0);
                b["target"]["axis"] = json!([0, 0, 0]);
                b
            }),
            ("trace radius 5 m", {
                let mut b = trace_job(30.0);
                b["target"]["radius"] = json!(5.0);
                b
            }),
            ("trace passes 0", {
                let mut b = trace_job(30.0);
                b["passes"] = json!(0);
                b
            }),
            ("trace passes -2", {
                let mut b = trace_job(30.0);
                b["passes"] = json!(-2);
                b
            }),
            ("trace lease 0.5 s", trace_job(0.5)),
            ("trace lease 1e9 s", trace_job(1e9)),
            ("trace lease a string", {
                let mut b = trace_job(30.0);
                b["lease_s"] = json!("30");
                b
            }),
            ("trace unknown key in target", {
                let mut b = trace_job(30.0);
                b["target"]["height"] = json!(0.1);
                b
            }),
        ],
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_malformed_localize_or_grasp_job_is_refused_with_400() {
    refuse_jobs(
        "a_malformed_localize_or_grasp_job_is_refused_with_400",
        vec![
            (
                "localize missing approach",
                json!({"kind": "localize", "finger": 0}),
            ),
            (
                "localize zero direction",
                json!({"kind": "localize", "finger": 0, "approach": {"point": [0.3, 0, 0.1], "direction": [0, 0, 0]}}),
            ),
            (
                "localize perturbations 1",
                json!({"kind": "localize", "finger": 0, "approach": {"point": [0.3, 0, 0.1], "direction": [0, 1, 0]}, "perturbations": 1}),
            ),
            (
                "grasp speed 10 m/s",
                json!({"kind": "grasp", "speed": 10.0}),
            ),
            ("grasp hold -1", json!({"kind": "grasp", "hold_s": -1.0})),
        ],
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_motion_job_is_refused_with_409_while_the_hand_is_not_enabled() {
    let d = Api::start("not-enabled").await;
    let mut c = Checks::new();
    let a = d.post_json("/v1/jobs", &trace_job(30.0)).await;
    c.err("trace job while disabled", &a, 409, "not_enabled");
    let a = d.post_json("/v1/jobs", &trace_job(1.0)).await;
    c.err(
        "trace job with a 1 s lease while disabled",
        &a,
        409,
        "not_enabled",
    );
    let a = d.post_json("/v1/jobs", &json!({"kind": "grasp"})).await;
    c.err("grasp job while disabled", &a, 409, "not_enabled");
    let a = d
        .post_json(
            "/v1/jobs",
            &json!({"kind": "calibration", "finger": 0, "joint": 0, "duration_s": 3}),
        )
        .await;
    c.err(
        "simulated calibration job while disabled",
        &a,
        409,
        "not_enabled",
    );
    let a = d.get("/v1/jobs").await;
    if c.status("list jobs", &a, 200) {
        c.that(
            a.json() == json!({"jobs": []}),
            format!("no refused job was stored: {}", a.body),
        );
    }
    c.finish("a_motion_job_is_refused_with_409_while_the_hand_is_not_enabled");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_list_filter_that_is_not_one_is_refused_with_400() {
    let d = Api::start("bad-filters").await;
    let mut c = Checks::new();
    for q in [
        "status=bogus",
        "status=",
        "status=1",
        "kind=dance",
        "kind=",
        "limit=0",
        "limit=-1",
        "limit=abc",
        "limit=1.5",
        "limit=1001",
        "limit=99999999999999999999999",
    ] {
        let a = d.get(&format!("/v1/jobs?{q}")).await;
        c.err(&format!("jobs filter {q}"), &a, 400, "invalid_request");
    }
    c.still_fine(&d).await;
    c.finish("a_job_list_filter_that_is_not_one_is_refused_with_400");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_short_tare_job_succeeds_with_progress_1() {
    let d = Api::start("tare-short").await;
    let mut c = Checks::new();
    let id = d.submit(json!({"kind": "tare", "duration_s": 0.5})).await;
    let j = d.job_final(id, Duration::from_secs(10)).await;
    c.that(j["status"] == "succeeded", format!("tare succeeds: {j}"));
    c.that(
        j["kind"] == "tare" && j["id"] == id,
        format!("job record: {j}"),
    );
    c.that(
        j["progress"] == 1.0,
        format!("finished job progress 1: {}", j["progress"]),
    );
    c.finish("a_short_tare_job_succeeds_with_progress_1");
}

/// A 0.1 s tare, run to its end; its id.
async fn finished_job(d: &Api) -> i64 {
    let id = d.submit(json!({"kind": "tare", "duration_s": 0.1})).await;
    let j = d.job_final(id, Duration::from_secs(10)).await;
    assert_eq!(j["status"], "succeeded", "tare: {j}");
    id
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_finished_job_refuses_renew_cancel_and_truth_with_409_job_finished() {
    let d = Api::start("finished-job").await;
    let mut c = Checks::new();
    let id = finished_job(&d).await;
    let a = d.post(&format!("/v1/jobs/{id}/renew")).await;
    c.err("renew a finished job", &a, 409, "job_finished");
    let a = d.post(&format!("/v1/jobs/{id}/cancel")).await;
    c.err("cancel a finished job", &a, 409, "job_finished");
    let a = d
        .post_json(&format!("/v1/jobs/{id}/truth"), &ten_truth_samples())
        .await;
    c.err("truth for a finished job", &a, 409, "job_finished");
    c.finish("a_finished_job_refuses_renew_cancel_and_truth_with_409_job_finished");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_truth_is_refused_with_400_before_the_job_is_looked_at() {
    let d = Api::start("bad-truth").await;
    let mut c = Checks::new();
    let id = finished_job(&d).await;
    let truth_path = format!("/v1/jobs/{id}/truth");
    let mut nine = ten_truth_samples();
    if let Some(t) = nine["truth"].as_array_mut() {
        t.truncate(9);
    }
    for (label, b) in [
        ("9 samples", nine),
        ("unknown key", {
            let mut b = ten_truth_samples();
            b["offset"] = json!(0.1);
            b
        }),
        ("missing truth", json!({})),
        ("truth a string", json!({"truth": "none"})),
        ("2-axis angles", {
            let mut b = ten_truth_samples();
            b["truth"][0]["angles"] = json!([0, 0]);
            b
        }),
        ("t a string", {
            let mut b = ten_truth_samples();
            b["truth"][0]["t"] = json!("0");
            b
        }),
    ] {
        let a = d.post_json(&truth_path, &b).await;
        c.err(&format!("truth {label}"), &a, 400, "invalid_request");
    }
    c.still_fine(&d).await;
    c.finish("malformed_truth_is_refused_with_400_before_the_job_is_looked_at");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tare_measures_the_rest_voltages_of_every_joint_within_10_mv_of_noise() {
    let d = Api::start("tare-rest").await;
    let tare = d.submit(json!({"kind": "tare"})).await;
    let j = d.job_final(tare, Duration::from_secs(10)).await;
    assert_eq!(j["status"], "succeeded", "tare: {j}");
    assert!(
        j["started_at"].as_f64().is_some() && j["finished_at"].as_f64().is_some(),
        "{j}"
    );
    let rest = j["result"]["rest"].as_array().cloned().unwrap_or_default();
    let pairs: BTreeSet<(u64, u64)> = rest
        .iter()
        .filter_map(|r| Some((r["finger"].as_u64()?, r["joint"].as_u64()?)))
        .collect();
    let want: BTreeSet<(u64, u64)> = (0..4).flat_map(|f| (0..2).map(move |j| (f, j))).collect();
    assert_eq!(rest.len(), 8, "one rest entry per joint: {}", j["result"]);
    assert_eq!(pairs, want, "every finger and joint once: {}", j["result"]);
    for r in &rest {
        let v = r["volts"].as_array().expect("volts");
        assert_eq!(v.len(), 2, "two sensors per joint: {r}");
        for x in v {
            let x = x.as_f64().expect("a number");
            assert!(x > 0.0 && x < 3.3, "rest voltage in 0..3.3 V: {r}");
        }
        let s = r["volts_std"].as_array().expect("volts_std");
        assert!(
            s.len() == 2
                && s.iter()
                    .all(|x| x.as_f64().is_some_and(|x| (0.0..=0.010).contains(&x))),
            "at rest, at most 10 mV of noise: {r}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_one_finger_tare_covers_that_fingers_two_joints() {
    let d = Api::start("tare-one-finger").await;
    let quick = d
        .submit(json!({"kind": "tare", "finger": 1, "duration_s": 0.2}))
        .await;
    let jq = d.job_final(quick, Duration::from_secs(5)).await;
    assert_eq!(jq["status"], "succeeded", "{jq}");
    assert_eq!(
        jq["result"]["rest"]
            .as_array()
            .map(|r| r.iter().all(|x| x["finger"] == 1) && r.len() == 2),
        Some(true),
        "a one-finger tare covers that finger's 2 joints: {}",
        jq["result"]
    );
}

/// Two 60 s tares: the first running, the second queued behind it.
async fn running_and_queued(d: &Api) -> (i64, i64) {
    let long_a = d.submit(json!({"kind": "tare", "duration_s": 60})).await;
    let long_b = d.submit(json!({"kind": "tare", "duration_s": 60})).await;
    let ja = d
        .job_status(long_a, "running", Duration::from_secs(2))
        .await;
    assert!(ja["started_at"].as_f64().is_some(), "{ja}");
    (long_a, long_b)
}

/// `POST /v1/jobs/{id}/cancel`, expecting 200 and "cancelled".
async fn cancel(d: &Api, id: i64) {
    let a = d.post(&format!("/v1/jobs/{id}/cancel")).await;
    assert_eq!(a.status, 200, "cancel {id}: {}", a.body);
    assert_eq!(a.json()["status"], "cancelled", "{}", a.body);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_job_runs_at_a_time_and_the_next_waits_queued() {
    let d = Api::start("one-at-a-time").await;
    let (_, long_b) = running_and_queued(&d).await;
    let jb = d.get(&format!("/v1/jobs/{long_b}")).await.json();
    assert_eq!(jb["status"], "queued", "one job at a time: {jb}");
    assert_eq!(jb["started_at"], Value::Null, "{jb}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_running_job_is_renewed_and_keeps_running() {
    let d = Api::start("renew-running").await;
    let (long_a, _) = running_and_queued(&d).await;
    let a = d.post(&format!("/v1/jobs/{long_a}/renew")).await;
    assert_eq!(a.status, 200, "renew a running job: {}", a.body);
    assert_eq!(a.json()["status"], "running");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_put_is_refused_with_409_busy_while_a_job_runs() {
    let d = Api::start("busy-model").await;
    running_and_queued(&d).await;
    let model = d.get("/v1/model").await.json();
    let a = d.put_json("/v1/model", &model).await;
    assert!(
        a.error_problem(409, "busy").is_none(),
        "PUT /v1/model while a job runs: {}",
        a.body
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn truth_for_a_simulated_tare_job_is_refused_with_409_conflict() {
    let d = Api::start("sim-truth").await;
    let (long_a, _) = running_and_queued(&d).await;
    let a = d
        .post_json(&format!("/v1/jobs/{long_a}/truth"), &ten_truth_samples())
        .await;
    assert!(
        a.error_problem(409, "conflict").is_none(),
        "truth for a simulated tare job: {} {}",
        a.status,
        a.body
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_queued_job_is_cancelled() {
    let d = Api::start("cancel-queued").await;
    let (_, long_b) = running_and_queued(&d).await;
    cancel(&d, long_b).await;
    let jb = d.get(&format!("/v1/jobs/{long_b}")).await.json();
    assert_eq!(jb["status"], "cancelled", "{jb}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_running_job_is_cancelled_within_2_s_without_a_result() {
    let d = Api::start("cancel-running").await;
    let (long_a, long_b) = running_and_queued(&d).await;
    cancel(&d, long_b).await;
    let t0 = Instant::now();
    cancel(&d, long_a).await;
    assert!(
        t0.elapsed() < Duration::from_secs(2),
        "cancel took {:?}",
        t0.elapsed()
    );
    let ja = d.get(&format!("/v1/jobs/{long_a}")).await.json();
    assert_eq!(ja["status"], "cancelled");
    assert!(ja["finished_at"].as_f64().is_some(), "{ja}");
    assert_eq!(ja["result"], Value::Null, "{ja}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_job_refuses_cancel_and_renew_with_409_job_finished() {
    let d = Api::start("cancelled-job").await;
    let (long_a, long_b) = running_and_queued(&d).await;
    cancel(&d, long_b).await;
    cancel(&d, long_a).await;
    let a = d.post(&format!("/v1/jobs/{long_a}/cancel")).await;
    assert!(
        a.error_problem(409, "job_finished").is_none(),
        "{} {}",
        a.status,
        a.body
    );
    let a = d.post(&format!("/v1/jobs/{long_b}/renew")).await;
    assert!(
        a.error_problem(409, "job_finished").is_none(),
        "{} {}",
        a.status,
        a.body
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_a_cancel_the_next_job_runs_at_once() {
    let d = Api::start("runner-moves-on").await;
    let (long_a, long_b) = running_and_queued(&d).await;
    cancel(&d, long_b).await;
    cancel(&d, long_a).await;
    let quick = d
        .submit(json!({"kind": "tare", "finger": 1, "duration_s": 0.2}))
        .await;
    let jq = d.job_final(quick, Duration::from_secs(5)).await;
    assert_eq!(jq["status"], "succeeded", "{jq}");
}

/// Four jobs, oldest first: a tare that succeeded, two 60 s tares
/// cancelled (the queued one, then the running one), a one-finger tare
/// that succeeded.
async fn four_jobs(d: &Api) -> [i64; 4] {
    let tare = d.submit(json!({"kind": "tare", "duration_s": 0.2})).await;
    let j = d.job_final(tare, Duration::from_secs(10)).await;
    assert_eq!(j["status"], "succeeded", "tare: {j}");
    let (long_a, long_b) = running_and_queued(d).await;
    cancel(d, long_b).await;
    cancel(d, long_a).await;
    let quick = d
        .submit(json!({"kind": "tare", "finger": 1, "duration_s": 0.2}))
        .await;
    let jq = d.job_final(quick, Duration::from_secs(5)).await;
    assert_eq!(jq["status"], "succeeded", "{jq}");
    [tare, long_a, long_b, quick]
}

fn ids(v: &Value) -> Vec<i64> {
    v["jobs"]
        .as_array()
        .map(|j| j.iter().filter_map(|x| x["id"].as_i64()).collect())
        .unwrap_or_default()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_job_list_is_newest_first_and_filters_by_status_kind_and_limit() {
    let d = Api::start("job-filters").await;
    let [tare, long_a, long_b, quick] = four_jobs(&d).await;
    let all = d.get("/v1/jobs").await.json();
    assert_eq!(
        ids(&all),
        vec![quick, long_b, long_a, tare],
        "newest first: {all}"
    );
    let v = d.get("/v1/jobs?status=succeeded").await.json();
    assert_eq!(ids(&v), vec![quick, tare]);
    let v = d.get("/v1/jobs?status=cancelled").await.json();
    assert_eq!(ids(&v), vec![long_b, long_a]);
    let v = d.get("/v1/jobs?status=running").await.json();
    assert_eq!(ids(&v), Vec::<i64>::new());
    let v = d.get("/v1/jobs?status=failed").await.json();
    assert_eq!(ids(&v), Vec::<i64>::new());
    let v = d.get("/v1/jobs?kind=tare").await.json();
    assert_eq!(ids(&v).len(), 4);
    let v = d.get("/v1/jobs?kind=trace").await.json();
    assert_eq!(ids(&v), Vec::<i64>::new());
    let v = d.get("/v1/jobs?limit=1").await.json();
    assert_eq!(ids(&v), vec![quick]);
    let v = d.get("/v1/jobs?limit=3").await.json();
    assert_eq!(ids(&v), vec![quick, long_b, long_a]);
    let v = d
        .get("/v1/jobs?status=cancelled&kind=tare&limit=1")
        .await
        .json();
    assert_eq!(ids(&v), vec![long_b]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_motion_job_whose_lease_is_never_renewed_is_cancelled_when_it_runs_out() {
    let d = Api::start("lease-runs-out").await;
    calibrate_f0j0(&d).await;
    d.enable().await;
    // Never renewed: only the list is read.
    let submitted = Instant::now();
    let lease = d.submit(trace_job(1.0)).await;
    let ended = loop {
        let v = d.get("/v1/jobs?kind=trace&limit=1").await.json();
        let j = v["jobs"][0].clone();
        assert_eq!(j["id"], lease, "{v}");
        let st = j["status"].as_str().unwrap_or("");
        if ["succeeded", "failed", "cancelled"].contains(&st) {
            break j;
        }
        assert!(
            submitted.elapsed() < Duration::from_secs(3),
            "a 1 s lease never renewed still {st} after 3 s: {j}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_eq!(ended["status"], "cancelled", "{ended}");
    assert!(
        ended["message"]
            .as_str()
            .is_some_and(|m| m.contains("lease")),
        "the message names the lease: {ended}"
    );
    assert!(
        submitted.elapsed() >= Duration::from_millis(900),
        "cancelled before the lease ran out: {:?}",
        submitted.elapsed()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_motion_job_renewed_by_reads_and_renews_keeps_running_past_its_lease() {
    let d = Api::start("lease-renewed").await;
    calibrate_f0j0(&d).await;
    d.enable().await;
    // Renewed by GET /v1/jobs/{id} and POST renew, in turn.
    let renewed = d.submit(trace_job(1.0)).await;
    d.job_status(renewed, "running", Duration::from_secs(2))
        .await;
    let t0 = Instant::now();
    let mut flip = false;
    while t0.elapsed() < Duration::from_millis(2500) {
        let a = if flip {
            d.post(&format!("/v1/jobs/{renewed}/renew")).await
        } else {
            d.get(&format!("/v1/jobs/{renewed}")).await
        };
        flip = !flip;
        assert_eq!(a.status, 200, "{}", a.body);
        assert_eq!(
            a.json()["status"],
            "running",
            "a renewed job keeps running: {}",
            a.body
        );
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
}

/// openapi.yaml: GraspJobRequest is {kind, speed, current_max,
/// position_max, hold_s, lease_s}; the server once refused its example.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_documented_grasp_requests_are_accepted_as_jobs() {
    let d = Api::start("grasp-example").await;
    let mut c = Checks::new();
    d.enable().await;
    for (label, body) in [
        (
            "openapi.yaml's grasp example",
            json!({"kind": "grasp", "speed": 0.005, "current_max": 1.0, "hold_s": 2.0, "lease_s": 30}),
        ),
        ("grasp with defaults", json!({"kind": "grasp"})),
    ] {
        let a = d.post_json("/v1/jobs", &body).await;
        if c.status(label, &a, 202) {
            let id = a.json()["id"].as_i64().unwrap_or(0);
            let _ = d.post(&format!("/v1/jobs/{id}/cancel")).await;
        }
    }
    let _ = d.post("/v1/hand/disable").await;
    c.finish("the_documented_grasp_requests_are_accepted_as_jobs");
}

/// The store refuses the write that marks a job running (a trigger stands
/// in for a failing disk): that job ends failed with `storage` instead of
/// staying queued, so the daemon is not left busy (a model change is taken
/// at once), and the next job runs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_whose_start_cannot_be_stored_fails_and_frees_the_runner() {
    let d = Api::start("start-store-error").await;
    let db = rusqlite::Connection::open(d.data_dir().join("handd.sqlite")).unwrap();
    db.execute_batch(
        "CREATE TRIGGER refuse_start BEFORE UPDATE OF status ON jobs
         WHEN NEW.status = 'running'
         BEGIN SELECT RAISE(ABORT, 'disk I/O error (simulated)'); END;",
    )
    .unwrap();
    let id = d.submit(json!({"kind": "tare", "duration_s": 0.1})).await;
    let j = d.job_final(id, Duration::from_secs(10)).await;
    assert_eq!(j["status"], "failed", "{j}");
    assert_eq!(j["error"]["code"], "storage", "{j}");
    let message = j["error"]["message"].as_str().unwrap_or("");
    assert!(message.contains("disk I/O error (simulated)"), "{j}");

    db.execute_batch("DROP TRIGGER refuse_start").unwrap();
    let model = d.get("/v1/model").await.json();
    let a = d.put_json("/v1/model", &model).await;
    assert_eq!(
        a.status, 200,
        "a model change after the failed job: {}",
        a.body
    );
    let next = d.submit(json!({"kind": "tare", "duration_s": 0.1})).await;
    let j = d.job_final(next, Duration::from_secs(10)).await;
    assert_eq!(j["status"], "succeeded", "the next job: {j}");
}
