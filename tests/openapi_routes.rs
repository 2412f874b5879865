//! Route drift: the `(method, path)` pairs of `openapi.yaml` are exactly
//! `handd::api::ROUTES`, and the router serves every one of them (no 405,
//! no 404 `unknown_route`).

mod common;

use std::collections::BTreeSet;
use std::time::Duration;

use handd::config::Overrides;
use serde_json::Value;

const METHODS: [&str; 8] = [
    "get", "put", "post", "delete", "options", "head", "patch", "trace",
];

fn spec() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml");
    let text = std::fs::read_to_string(path).expect("openapi.yaml is readable");
    serde_norway::from_str(&text).expect("openapi.yaml is valid YAML")
}

/// Every `(method, path)` operation of the document.
fn documented() -> BTreeSet<(String, String)> {
    let spec = spec();
    let paths = spec["paths"]
        .as_object()
        .expect("openapi.yaml has a paths object");
    let mut out = BTreeSet::new();
    for (path, item) in paths {
        let item = item
            .as_object()
            .unwrap_or_else(|| panic!("path item {path} is not an object"));
        for key in item.keys() {
            let k = key.to_ascii_lowercase();
            if METHODS.contains(&k.as_str()) {
                out.insert((k, path.clone()));
            } else {
                // Only these keys may sit beside the operations.
                assert!(
                    ["parameters", "summary", "description", "servers"].contains(&key.as_str()),
                    "{path}: unexpected key {key:?} in a path item"
                );
            }
        }
    }
    out
}

fn served() -> BTreeSet<(String, String)> {
    let mut out = BTreeSet::new();
    for &(m, p) in handd::api::ROUTES {
        assert!(
            METHODS.contains(&m),
            "ROUTES has {m:?} {p}: methods are lower-case HTTP methods"
        );
        assert!(
            out.insert((m.to_string(), p.to_string())),
            "ROUTES lists {m} {p} twice"
        );
    }
    out
}

fn listing(set: &BTreeSet<&(String, String)>) -> String {
    set.iter()
        .map(|(m, p)| format!("    {} {p}", m.to_uppercase()))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn openapi_paths_are_exactly_the_routes() {
    let doc = documented();
    let code = served();
    assert!(
        doc.len() >= 27,
        "openapi.yaml lists {} operations",
        doc.len()
    );
    let undocumented: BTreeSet<_> = code.difference(&doc).collect();
    let unserved: BTreeSet<_> = doc.difference(&code).collect();
    assert!(
        undocumented.is_empty() && unserved.is_empty(),
        "openapi.yaml and handd::api::ROUTES differ.\n  In ROUTES, not in openapi.yaml:\n{}\n  \
         In openapi.yaml, not in ROUTES:\n{}",
        listing(&undocumented),
        listing(&unserved)
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_router_serves_every_route() {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("handd-routes-{}-{nanos}", std::process::id()));
    let common::InProcess {
        state,
        addr,
        server,
    } = common::in_process(Overrides {
        data_dir: Some(dir.clone()),
        ..Default::default()
    })
    .await;
    let http = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .timeout(Duration::from_secs(30))
        .build()
        .expect("a client");

    let mut failures = Vec::new();
    for &(method, path) in handd::api::ROUTES {
        let p = path.replace("{id}", "1");
        let m = reqwest::Method::from_bytes(method.to_uppercase().as_bytes()).expect("a method");
        let mut req = http.request(m, format!("http://{addr}{p}"));
        if method == "post" || method == "put" {
            req = req
                .header(reqwest::header::CONTENT_TYPE, "application/json")
                .body("{}");
        }
        let resp = match req.send().await {
            Ok(r) => r,
            Err(e) => {
                failures.push(format!("{} {p}: no answer: {e}", method.to_uppercase()));
                continue;
            }
        };
        let status = resp.status().as_u16();
        // An event stream does not end: its headers are the answer.
        let streaming = resp
            .headers()
            .get("content-type")
            .is_some_and(|c| c.as_bytes().starts_with(b"text/event-stream"));
        let body = if streaming {
            String::new()
        } else {
            resp.text().await.unwrap_or_default()
        };
        let code = serde_json::from_str::<Value>(&body)
            .ok()
            .and_then(|v| v["error"]["code"].as_str().map(str::to_string));
        if status == 405 || (status == 404 && code.as_deref() == Some("unknown_route")) {
            failures.push(format!(
                "{} {p}: {status} {}",
                method.to_uppercase(),
                body.chars().take(200).collect::<String>()
            ));
        }
        if status >= 500 {
            failures.push(format!(
                "{} {p}: a server error, {status} {}",
                method.to_uppercase(),
                body.chars().take(200).collect::<String>()
            ));
        }
    }
    // The check can fail: a route that is not served is an unknown route.
    let resp = http
        .get(format!("http://{addr}/v1/not-a-route"))
        .send()
        .await
        .expect("an answer");
    assert_eq!(resp.status().as_u16(), 404);
    let v: Value = resp.json().await.expect("a JSON error");
    assert_eq!(v["error"]["code"], "unknown_route", "{v}");

    state.shutdown.cancel();
    let _ = tokio::time::timeout(Duration::from_secs(5), server).await;
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        failures.is_empty(),
        "routes in handd::api::ROUTES the router does not serve:\n  {}",
        failures.join("\n  ")
    );
}
