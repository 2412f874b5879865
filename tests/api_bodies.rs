//! Bodies the JSON routes refuse whatever their route: malformed JSON, a
//! content type that is not JSON, empty bodies, bodies that are not
//! objects, deep nesting, and bodies over the route's limit (openapi.yaml:
//! 16 MiB for `/v1/compute/*` and `POST /v1/calibrations`, 1 MiB
//! elsewhere). Driven through the router in process; the last test sends
//! oversize bodies over a socket, where the server may refuse them before
//! reading them.

mod common;

use std::time::Duration;

use common::api::{Api, Checks, MIB, deeply_nested, padded_object, recording};
use serde_json::json;

/// The JSON-body routes, with the limit of each.
const BODY_ROUTES: [(&str, &str, usize); 9] = [
    ("PUT", "/v1/hand/pose", MIB),
    ("PUT", "/v1/model", MIB),
    ("POST", "/v1/calibrations", 16 * MIB),
    ("POST", "/v1/jobs", MIB),
    ("POST", "/v1/jobs/1/truth", MIB),
    ("POST", "/v1/compute/calibration", 16 * MIB),
    ("POST", "/v1/compute/force", 16 * MIB),
    ("POST", "/v1/compute/localize", 16 * MIB),
    ("POST", "/v1/compute/trace", 16 * MIB),
];

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_json_is_refused_with_400_on_every_body_route() {
    let d = Api::start("malformed-json").await;
    let mut c = Checks::new();
    for (method, path, _) in BODY_ROUTES {
        let l = format!("{method} {path}");
        let a = d
            .raw(method, path, Some("application/json"), b"{\"a\": ")
            .await;
        c.err(&format!("{l} malformed JSON"), &a, 400, "invalid_request");
        let a = d
            .raw(method, path, Some("application/json"), b"{\"a\": 1,}")
            .await;
        c.err(&format!("{l} trailing comma"), &a, 400, "invalid_request");
    }
    c.still_fine(&d).await;
    c.finish("malformed_json_is_refused_with_400_on_every_body_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_not_declared_as_json_is_refused_with_415_on_every_body_route() {
    let d = Api::start("not-json").await;
    let mut c = Checks::new();
    for (method, path, _) in BODY_ROUTES {
        let l = format!("{method} {path}");
        let a = d.raw(method, path, Some("text/plain"), b"{}").await;
        c.err(
            &format!("{l} text/plain"),
            &a,
            415,
            "unsupported_media_type",
        );
        let a = d
            .raw(
                method,
                path,
                Some("application/x-www-form-urlencoded"),
                b"a=1",
            )
            .await;
        c.err(&format!("{l} form body"), &a, 415, "unsupported_media_type");
        let a = d.raw(method, path, None, b"{}").await;
        c.err(
            &format!("{l} no content type"),
            &a,
            415,
            "unsupported_media_type",
        );
    }
    c.still_fine(&d).await;
    c.finish("a_body_not_declared_as_json_is_refused_with_415_on_every_body_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_empty_or_blank_body_is_refused_with_400_on_every_body_route() {
    let d = Api::start("empty-body").await;
    let mut c = Checks::new();
    for (method, path, _) in BODY_ROUTES {
        let l = format!("{method} {path}");
        let a = d.raw(method, path, Some("application/json"), b"").await;
        c.err(&format!("{l} empty body"), &a, 400, "invalid_request");
        let a = d.raw(method, path, Some("application/json"), b"   ").await;
        c.err(&format!("{l} blank body"), &a, 400, "invalid_request");
    }
    c.still_fine(&d).await;
    c.finish("an_empty_or_blank_body_is_refused_with_400_on_every_body_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_json_body_that_is_not_an_object_is_refused_with_400_on_every_body_route() {
    let d = Api::start("not-object").await;
    let mut c = Checks::new();
    for (method, path, _) in BODY_ROUTES {
        let l = format!("{method} {path}");
        for not_object in ["[]", "null", "42", "\"x\"", "true"] {
            let a = d
                .raw(
                    method,
                    path,
                    Some("application/json"),
                    not_object.as_bytes(),
                )
                .await;
            c.err(
                &format!("{l} body {not_object}"),
                &a,
                400,
                "invalid_request",
            );
        }
    }
    c.still_fine(&d).await;
    c.finish("a_json_body_that_is_not_an_object_is_refused_with_400_on_every_body_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ten_thousand_nested_arrays_are_refused_with_400_within_2_s_on_every_body_route() {
    let d = Api::start("nesting").await;
    let mut c = Checks::new();
    for (method, path, _) in BODY_ROUTES {
        let l = format!("{method} {path}");
        let a = d
            .raw(
                method,
                path,
                Some("application/json"),
                &deeply_nested(10_000),
            )
            .await;
        c.err(
            &format!("{l} 10000 nested arrays"),
            &a,
            400,
            "invalid_request",
        );
        c.that(
            a.elapsed < Duration::from_secs(2),
            format!("{l}: 10000 nested arrays took {:?}", a.elapsed),
        );
    }
    c.still_fine(&d).await;
    c.finish("ten_thousand_nested_arrays_are_refused_with_400_within_2_s_on_every_body_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_over_the_route_limit_is_refused_with_413_on_every_body_route() {
    let d = Api::start("over-limit").await;
    let mut c = Checks::new();
    for (method, path, limit) in BODY_ROUTES {
        let l = format!("{method} {path}");
        let a = d
            .raw(
                method,
                path,
                Some("application/json"),
                &padded_object(limit + 1024),
            )
            .await;
        c.err(
            &format!("{l} body over {limit} B"),
            &a,
            413,
            "payload_too_large",
        );
    }
    c.still_fine(&d).await;
    c.finish("a_body_over_the_route_limit_is_refused_with_413_on_every_body_route");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_just_under_1_mib_is_not_refused_for_its_size_on_a_small_route() {
    let d = Api::start("under-limit").await;
    let mut c = Checks::new();
    let a = d
        .raw(
            "POST",
            "/v1/jobs",
            Some("application/json"),
            &padded_object(MIB - 4096),
        )
        .await;
    // Refused, but as a job request without a kind, not for its size.
    c.err(
        "POST /v1/jobs 1 MiB − 4 KiB of padding",
        &a,
        400,
        "invalid_request",
    );
    c.finish("a_body_just_under_1_mib_is_not_refused_for_its_size_on_a_small_route");
}

/// openapi.yaml gives `POST /v1/calibrations` the 16 MiB limit (413); the
/// server once held it to 1 MiB.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibration_upload_of_several_mib_is_stored_under_the_16_mib_limit() {
    let d = Api::start("big-upload").await;
    let (samples, truth) = recording([2.5, 2.5], 30_000, 0.001);
    let big = json!({"finger": 0, "joint": 0, "samples": samples, "truth": truth,
                     "rest": [2.5, 2.5], "features": "paper"});
    let bytes = serde_json::to_vec(&big).expect("JSON");
    let size = bytes.len();
    assert!(size > 2 * MIB && size < 16 * MIB, "test body of {size} B");
    let a = d
        .raw("POST", "/v1/calibrations", Some("application/json"), &bytes)
        .await;
    assert_eq!(
        a.status, 201,
        "a {size} B calibration upload (limit 16 MiB): {}",
        a.body
    );
}

/// Over a socket the server may refuse a body before reading it: the
/// answer still arrives, a 413 in the documented shape.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_oversize_body_sent_over_a_socket_is_answered_413() {
    let d = Api::served("over-limit-wire", None).await;
    let mut c = Checks::new();
    for (method, path, limit) in [
        ("POST", "/v1/jobs", MIB),
        ("POST", "/v1/compute/force", 16 * MIB),
    ] {
        let a = d
            .raw_tcp(
                method,
                path,
                "application/json",
                padded_object(limit + 1024),
            )
            .await;
        c.err(
            &format!("{method} {path} body over {limit} B"),
            &a,
            413,
            "payload_too_large",
        );
    }
    d.stop().await;
    c.finish("an_oversize_body_sent_over_a_socket_is_answered_413");
}
