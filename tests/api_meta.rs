//! `/metrics`, `/openapi.yaml` and `/docs`. Driven through the router in
//! process.

mod common;

use std::time::Duration;

use common::api::{Api, Checks, metric_value};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_are_prometheus_text_counting_bus_frames_and_a_succeeded_tare() {
    let d = Api::start("metrics-tare").await;
    let mut c = Checks::new();
    let id = d.submit(json!({"kind": "tare", "duration_s": 0.5})).await;
    let j = d.job_final(id, Duration::from_secs(10)).await;
    assert_eq!(j["status"], "succeeded", "tare: {j}");
    let a = d.get("/metrics").await;
    if c.status("metrics", &a, 200) {
        let ct = a.header("content-type").unwrap_or_default();
        c.that(
            ct.starts_with("text/plain"),
            format!("metrics content type {ct:?}"),
        );
        let frames = metric_value(&a.body, "handd_bus_frames_total");
        c.that(
            frames.is_some_and(|f| f > 0.0),
            format!("handd_bus_frames_total {frames:?}"),
        );
        c.that(
            metric_value(&a.body, "handd_jobs{status=\"succeeded\"}") == Some(1.0),
            "handd_jobs{status=\"succeeded\"} is 1 (the tare)",
        );
    }
    c.finish("metrics_are_prometheus_text_counting_bus_frames_and_a_succeeded_tare");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_count_jobs_by_how_they_ended_and_frames_at_1_khz() {
    let d = Api::start("metrics-jobs").await;
    // Two tares that succeed, four that are cancelled: one running and
    // three queued behind it.
    for _ in 0..2 {
        let id = d.submit(json!({"kind": "tare", "duration_s": 0.2})).await;
        let j = d.job_final(id, Duration::from_secs(10)).await;
        assert_eq!(j["status"], "succeeded", "tare: {j}");
    }
    let mut long = Vec::new();
    for _ in 0..4 {
        long.push(d.submit(json!({"kind": "tare", "duration_s": 60})).await);
    }
    d.job_status(long[0], "running", Duration::from_secs(2))
        .await;
    for id in long.iter().rev() {
        let a = d.post(&format!("/v1/jobs/{id}/cancel")).await;
        assert_eq!(a.status, 200, "cancel {id}: {}", a.body);
    }
    let a = d.get("/metrics").await;
    assert_eq!(a.status, 200);
    assert!(
        a.header("content-type")
            .unwrap_or_default()
            .starts_with("text/plain")
    );
    let frames = metric_value(&a.body, "handd_bus_frames_total");
    assert!(
        frames.is_some_and(|f| f > 1000.0),
        "frames after a second at 1 kHz: {frames:?}"
    );
    assert_eq!(
        metric_value(&a.body, "handd_jobs{status=\"succeeded\"}"),
        Some(2.0),
        "{}",
        a.body
    );
    assert_eq!(
        metric_value(&a.body, "handd_jobs{status=\"cancelled\"}"),
        Some(4.0),
        "{}",
        a.body
    );
    assert_eq!(
        metric_value(&a.body, "handd_http_responses_total{class=\"5xx\"}"),
        Some(0.0)
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_served_openapi_yaml_is_the_file_in_the_repository() {
    let d = Api::start("openapi").await;
    let mut c = Checks::new();
    let a = d.get("/openapi.yaml").await;
    if c.status("openapi.yaml", &a, 200) {
        let file = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml"))
            .expect("openapi.yaml is readable");
        c.that(
            a.body == file,
            "served /openapi.yaml equals the file in the repository",
        );
        let ct = a.header("content-type").unwrap_or_default();
        c.that(
            ct.starts_with("application/yaml"),
            format!("openapi content type {ct:?}"),
        );
    }
    c.finish("the_served_openapi_yaml_is_the_file_in_the_repository");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn docs_serve_the_swagger_ui_page() {
    let d = Api::start("docs").await;
    let mut c = Checks::new();
    let a = d.get("/docs").await;
    let page = if (300..400).contains(&a.status) {
        let loc = a.header("location").unwrap_or_default();
        c.that(!loc.is_empty(), "the /docs redirect has a Location");
        let target = if loc.starts_with('/') {
            loc
        } else {
            format!("/docs/{loc}")
        };
        d.get(&target).await
    } else {
        a
    };
    if c.status("docs page", &page, 200) {
        let ct = page.header("content-type").unwrap_or_default();
        c.that(
            ct.starts_with("text/html"),
            format!("docs content type {ct:?}"),
        );
        c.that(
            page.body.to_lowercase().contains("swagger"),
            "the docs page is swagger-ui",
        );
    }
    c.finish("docs_serve_the_swagger_ui_page");
}
