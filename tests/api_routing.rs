//! Requests that match no route, a route with another method, or an
//! `{id}` that names no record: 404 `unknown_route`, 405
//! `method_not_allowed` and 404 `not_found`. Driven through the router in
//! process.

mod common;

use common::api::{Api, Checks, ten_truth_samples};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_path_that_is_no_route_is_answered_404_unknown_route() {
    let d = Api::start("unknown-route").await;
    let mut c = Checks::new();
    for (method, path) in [
        ("GET", "/v1/nope"),
        ("GET", "/v2/health"),
        ("GET", "/index.html"),
        ("POST", "/v1/compute/nothing"),
        ("GET", "/v1/jobs/1/bogus"),
        ("GET", "/v1/calibrations/1/activate/now"),
        ("DELETE", "/v1/hands"),
    ] {
        let a = d.request(method, path, None, None, None).await;
        c.err("unknown route", &a, 404, "unknown_route");
    }
    c.still_fine(&d).await;
    c.finish("a_path_that_is_no_route_is_answered_404_unknown_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_route_asked_with_a_method_it_does_not_take_is_answered_405() {
    let d = Api::start("wrong-method").await;
    let mut c = Checks::new();
    for (method, path) in [
        ("POST", "/v1/health"),
        ("DELETE", "/v1/hand"),
        ("GET", "/v1/hand/enable"),
        ("GET", "/v1/hand/disable"),
        ("PUT", "/v1/hand/estop"),
        ("DELETE", "/v1/hand/recover"),
        ("GET", "/v1/hand/pose"),
        ("POST", "/v1/model"),
        ("PUT", "/v1/calibrations"),
        ("DELETE", "/v1/calibrations/1"),
        ("GET", "/v1/calibrations/1/activate"),
        ("DELETE", "/v1/jobs"),
        ("DELETE", "/v1/jobs/1"),
        ("GET", "/v1/jobs/1/cancel"),
        ("GET", "/v1/jobs/1/renew"),
        ("GET", "/v1/jobs/1/truth"),
        ("POST", "/v1/estimates/latest"),
        ("GET", "/v1/compute/calibration"),
        ("GET", "/v1/compute/force"),
        ("PUT", "/v1/compute/localize"),
        ("DELETE", "/v1/compute/trace"),
        ("POST", "/metrics"),
        ("POST", "/openapi.yaml"),
        ("POST", "/docs"),
    ] {
        let a = d.request(method, path, None, None, None).await;
        c.err("wrong method", &a, 405, "method_not_allowed");
    }
    c.still_fine(&d).await;
    c.finish("a_route_asked_with_a_method_it_does_not_take_is_answered_405");
}

/// Every `{id}` route, with the body `POST /v1/jobs/{id}/truth` takes.
const ID_ROUTES: [(&str, &str); 6] = [
    ("GET", "/v1/calibrations/{id}"),
    ("POST", "/v1/calibrations/{id}/activate"),
    ("GET", "/v1/jobs/{id}"),
    ("POST", "/v1/jobs/{id}/cancel"),
    ("POST", "/v1/jobs/{id}/renew"),
    ("POST", "/v1/jobs/{id}/truth"),
];

fn id_route_body(tmpl: &str) -> (Option<&'static str>, Option<Vec<u8>>) {
    let body = tmpl
        .ends_with("truth")
        .then(|| serde_json::to_vec(&ten_truth_samples()).expect("JSON"));
    (body.as_ref().map(|_| "application/json"), body)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_id_that_is_not_a_positive_integer_is_answered_404_on_every_id_route() {
    let d = Api::start("bad-id").await;
    let mut c = Checks::new();
    for (method, tmpl) in ID_ROUTES {
        let (ct, body) = id_route_body(tmpl);
        for bad in [
            "abc",
            "0",
            "-1",
            "1.5",
            "1e3",
            "99999999999999999999",
            "%20",
        ] {
            // No record has such an id: 404, as for an unknown one.
            let path = tmpl.replace("{id}", bad);
            let a = d.request(method, &path, ct, body.clone(), None).await;
            c.err(&format!("id {bad:?}"), &a, 404, "not_found");
        }
    }
    c.still_fine(&d).await;
    c.finish("an_id_that_is_not_a_positive_integer_is_answered_404_on_every_id_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_id_of_no_record_is_answered_404_on_every_id_route() {
    let d = Api::start("unknown-id").await;
    let mut c = Checks::new();
    for (method, tmpl) in ID_ROUTES {
        let (ct, body) = id_route_body(tmpl);
        let path = tmpl.replace("{id}", "987654");
        let a = d.request(method, &path, ct, body, None).await;
        c.err("unknown id", &a, 404, "not_found");
    }
    c.still_fine(&d).await;
    c.finish("an_id_of_no_record_is_answered_404_on_every_id_route");
}
