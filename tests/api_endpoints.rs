//! The HTTP API end to end, in process: a daemon on the simulated hand (or a
//! replayed log), served by `handd::api::router` on a loopback port, driven
//! with `reqwest`.
//!
//! - [`every_endpoint_answers_and_refuses_bad_input`]: a success case and
//!   bad input (malformed JSON, wrong content type, wrong types, unknown and
//!   missing keys, empty and oversized bodies, deep nesting, bad ids,
//!   unknown routes, wrong methods) for every route of `handd::api::ROUTES`;
//!   every error is a 4xx `{"error": {"code", "message"}}`, and the daemon
//!   still answers afterwards.
//! - [`hand_jobs_and_calibrations_behave`]: enable / estop / recover, tare,
//!   uploaded calibrations and their activation, cancelling, job filters,
//!   the lease of motion jobs, metrics.
//! - [`a_token_guards_every_route_but_health`]: with a token configured.
//! - [`replayed_source_takes_poses_and_truth`]: the routes that only
//!   succeed without the simulated arm (`PUT /v1/hand/pose`,
//!   `POST /v1/jobs/{id}/truth`).
//! - [`server_matches_openapi_where_it_did_not`]: the places where the
//!   server departed from `openapi.yaml` when these tests were written.

mod common;

use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use handd::config::Overrides;
use handd::state::State;
use serde_json::{Value, json};

// ---------------------------------------------------------------------------
// The daemon under test
// ---------------------------------------------------------------------------

struct Daemon {
    state: Arc<State>,
    base: String,
    addr: SocketAddr,
    http: reqwest::Client,
    server: Option<tokio::task::JoinHandle<()>>,
    dir: PathBuf,
}

fn unique_dir(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    std::env::temp_dir().join(format!("handd-api-{name}-{}-{nanos}", std::process::id()))
}

impl Daemon {
    async fn start(name: &str) -> Daemon {
        Daemon::start_with(name, None, None).await
    }

    async fn start_with(name: &str, token: Option<&str>, replay: Option<PathBuf>) -> Daemon {
        let dir = unique_dir(name);
        let common::InProcess {
            state,
            addr,
            server,
        } = common::in_process(Overrides {
            data_dir: Some(dir.clone()),
            token: token.map(str::to_string),
            replay,
            ..Default::default()
        })
        .await;
        let http = reqwest::Client::builder()
            .redirect(reqwest::redirect::Policy::none())
            .timeout(Duration::from_secs(60))
            .build()
            .expect("a client");
        Daemon {
            state,
            base: format!("http://{addr}"),
            addr,
            http,
            server: Some(server),
            dir,
        }
    }

    async fn stop(mut self) {
        self.state.shutdown.cancel();
        if let Some(s) = self.server.take() {
            let _ = tokio::time::timeout(Duration::from_secs(5), s).await;
        }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// Any request: `content_type` and `body` as given, `token` as a bearer.
    async fn request(
        &self,
        method: &str,
        path: &str,
        content_type: Option<&str>,
        body: Option<Vec<u8>>,
        token: Option<&str>,
    ) -> Answer {
        let m = reqwest::Method::from_bytes(method.as_bytes()).expect("a method");
        let mut r = self.http.request(m, self.url(path));
        if let Some(ct) = content_type {
            r = r.header(reqwest::header::CONTENT_TYPE, ct);
        }
        if let Some(b) = body {
            r = r.body(b);
        }
        if let Some(t) = token {
            r = r.header(reqwest::header::AUTHORIZATION, format!("Bearer {t}"));
        }
        let started = Instant::now();
        let resp = r
            .send()
            .await
            .unwrap_or_else(|e| panic!("{method} {path}: no answer: {e}"));
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        // An event stream does not end: its headers are the answer.
        let streaming = headers
            .get("content-type")
            .is_some_and(|c| c.as_bytes().starts_with(b"text/event-stream"));
        let bytes = if streaming {
            Default::default()
        } else {
            resp.bytes()
                .await
                .unwrap_or_else(|e| panic!("{method} {path}: body unreadable: {e}"))
        };
        Answer {
            what: format!("{method} {path}"),
            status,
            headers,
            body: String::from_utf8_lossy(&bytes).into_owned(),
            elapsed: started.elapsed(),
        }
    }

    /// A request over a bare socket, for bodies the server may refuse
    /// before reading them: the body is written while the answer is read,
    /// and a write cut short by the server closing is not an error (a
    /// client library reports the broken write and loses the answer).
    async fn raw_tcp(&self, method: &str, path: &str, content_type: &str, body: Vec<u8>) -> Answer {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        let what = format!("{method} {path} ({} B)", body.len());
        let stream = tokio::net::TcpStream::connect(self.addr)
            .await
            .unwrap_or_else(|e| panic!("{what}: connect: {e}"));
        let (mut rd, mut wr) = stream.into_split();
        let head = format!(
            "{method} {path} HTTP/1.1\r\nHost: {}\r\nContent-Type: {content_type}\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n",
            self.addr,
            body.len()
        );
        let started = Instant::now();
        // The write half stays open until the answer is read: a half-closed
        // connection is dropped by the server before it answers.
        let writer = tokio::spawn(async move {
            if wr.write_all(head.as_bytes()).await.is_ok() {
                for chunk in body.chunks(64 * 1024) {
                    if wr.write_all(chunk).await.is_err() {
                        break;
                    }
                }
                let _ = wr.flush().await;
            }
            std::future::pending::<()>().await;
            drop(wr);
        });
        let mut buf = Vec::new();
        let read = tokio::time::timeout(Duration::from_secs(30), rd.read_to_end(&mut buf)).await;
        assert!(read.is_ok(), "{what}: no answer within 30 s");
        writer.abort();
        let text = String::from_utf8_lossy(&buf).into_owned();
        let (head, rest) = text
            .split_once("\r\n\r\n")
            .unwrap_or_else(|| panic!("{what}: no complete answer ({read:?}): {text:?}"));
        let mut lines = head.lines();
        let status: u16 = lines
            .next()
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{what}: no status line: {head:?}"));
        let mut headers = reqwest::header::HeaderMap::new();
        let mut length = None;
        for l in lines {
            if let Some((k, v)) = l.split_once(':') {
                let (k, v) = (k.trim().to_ascii_lowercase(), v.trim());
                if k == "content-length" {
                    length = v.parse::<usize>().ok();
                }
                if let (Ok(k), Ok(v)) = (
                    reqwest::header::HeaderName::from_bytes(k.as_bytes()),
                    reqwest::header::HeaderValue::from_str(v),
                ) {
                    headers.append(k, v);
                }
            }
        }
        let body = match length {
            Some(n) => rest.get(..n).unwrap_or(rest).to_string(),
            None => rest.to_string(),
        };
        Answer {
            what,
            status,
            headers,
            body,
            elapsed: started.elapsed(),
        }
    }

    async fn get(&self, path: &str) -> Answer {
        self.request("GET", path, None, None, None).await
    }

    async fn post(&self, path: &str) -> Answer {
        self.request("POST", path, None, None, None).await
    }

    async fn send_json(&self, method: &str, path: &str, v: &Value) -> Answer {
        self.request(
            method,
            path,
            Some("application/json"),
            Some(serde_json::to_vec(v).expect("serialisable")),
            None,
        )
        .await
    }

    async fn post_json(&self, path: &str, v: &Value) -> Answer {
        self.send_json("POST", path, v).await
    }

    async fn put_json(&self, path: &str, v: &Value) -> Answer {
        self.send_json("PUT", path, v).await
    }

    async fn raw(&self, method: &str, path: &str, ct: Option<&str>, body: &[u8]) -> Answer {
        self.request(method, path, ct, Some(body.to_vec()), None)
            .await
    }

    /// `GET /v1/hand` until `pred` holds, at most `within`.
    async fn hand_until(&self, within: Duration, pred: impl Fn(&Value) -> bool) -> Option<Value> {
        let until = Instant::now() + within;
        loop {
            let h = self.get("/v1/hand").await;
            assert_eq!(h.status, 200, "GET /v1/hand: {}", h.body);
            let v = h.json();
            if pred(&v) {
                return Some(v);
            }
            if Instant::now() >= until {
                return None;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Polls `GET /v1/jobs/{id}` (renewing its lease) until it is final.
    async fn job_final(&self, id: i64, within: Duration) -> Value {
        let until = Instant::now() + within;
        loop {
            let a = self.get(&format!("/v1/jobs/{id}")).await;
            assert_eq!(a.status, 200, "GET /v1/jobs/{id}: {}", a.body);
            let j = a.json();
            let st = j["status"].as_str().unwrap_or("").to_string();
            if ["succeeded", "failed", "cancelled"].contains(&st.as_str()) {
                return j;
            }
            assert!(
                Instant::now() < until,
                "job {id} still {st} after {within:?}: {j}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Polls `GET /v1/jobs/{id}` until its status is `want`.
    async fn job_status(&self, id: i64, want: &str, within: Duration) -> Value {
        let until = Instant::now() + within;
        loop {
            let j = self.get(&format!("/v1/jobs/{id}")).await.json();
            if j["status"] == want {
                return j;
            }
            assert!(
                Instant::now() < until,
                "job {id} is not {want} after {within:?}: {j}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// `POST /v1/jobs`, expecting 202; the job's id.
    async fn submit(&self, body: Value) -> i64 {
        let a = self.post_json("/v1/jobs", &body).await;
        assert_eq!(a.status, 202, "POST /v1/jobs {body}: {}", a.body);
        let v = a.json();
        assert_eq!(v["status"], "queued", "{v}");
        let id = v["id"].as_i64().unwrap_or_else(|| panic!("no id in {v}"));
        assert!(id >= 1, "{v}");
        assert_eq!(
            a.header("location").as_deref(),
            Some(format!("/v1/jobs/{id}").as_str()),
            "Location of job {id}"
        );
        id
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.state.shutdown.cancel();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

struct Answer {
    what: String,
    status: u16,
    headers: reqwest::header::HeaderMap,
    body: String,
    elapsed: Duration,
}

impl Answer {
    fn json(&self) -> Value {
        serde_json::from_str(&self.body)
            .unwrap_or_else(|e| panic!("{}: answer is not JSON ({e}): {}", self.what, self.body))
    }

    fn header(&self, name: &str) -> Option<String> {
        self.headers
            .get(name)
            .and_then(|v| v.to_str().ok())
            .map(str::to_string)
    }

    /// Whether this is the error `status`/`code` in the documented shape.
    fn error_problem(&self, status: u16, code: &str) -> Option<String> {
        let short: String = self.body.chars().take(300).collect();
        if self.status != status {
            return Some(format!(
                "status {} (want {status} {code}); body {short}",
                self.status
            ));
        }
        let ct = self.header("content-type").unwrap_or_default();
        if !ct.starts_with("application/json") {
            return Some(format!("content-type {ct:?}, not JSON; body {short}"));
        }
        let Ok(v) = serde_json::from_str::<Value>(&self.body) else {
            return Some(format!("body is not JSON: {short}"));
        };
        let Some(top) = v.as_object() else {
            return Some(format!("body is not an object: {short}"));
        };
        if top.keys().collect::<Vec<_>>() != ["error"] {
            return Some(format!("keys other than \"error\": {short}"));
        }
        let Some(e) = top["error"].as_object() else {
            return Some(format!("\"error\" is not an object: {short}"));
        };
        let keys: BTreeSet<&str> = e.keys().map(String::as_str).collect();
        if keys != BTreeSet::from(["code", "message"]) {
            return Some(format!("error keys are {keys:?}: {short}"));
        }
        if e["code"] != code {
            return Some(format!("code {} (want {code}): {short}", e["code"]));
        }
        match e["message"].as_str() {
            Some(m) if !m.trim().is_empty() => None,
            _ => Some(format!("empty or non-string message: {short}")),
        }
    }
}

/// Collects failures so that one run reports every one of them.
struct Checks {
    failures: Vec<String>,
    count: usize,
}

impl Checks {
    fn new() -> Checks {
        Checks {
            failures: Vec::new(),
            count: 0,
        }
    }

    fn that(&mut self, ok: bool, what: impl std::fmt::Display) {
        self.count += 1;
        if !ok {
            self.failures.push(what.to_string());
        }
    }

    /// `a` is the error `status`/`code`.
    fn err(&mut self, label: &str, a: &Answer, status: u16, code: &str) {
        self.count += 1;
        if let Some(p) = a.error_problem(status, code) {
            self.failures.push(format!("{label} [{}]: {p}", a.what));
        }
    }

    fn status(&mut self, label: &str, a: &Answer, status: u16) -> bool {
        self.count += 1;
        if a.status == status {
            true
        } else {
            let short: String = a.body.chars().take(300).collect();
            self.failures.push(format!(
                "{label} [{}]: status {} (want {status}); body {short}",
                a.what, a.status
            ));
            false
        }
    }

    fn finish(self, name: &str) {
        assert!(
            self.failures.is_empty(),
            "{name}: {} of {} checks failed:\n  - {}",
            self.failures.len(),
            self.count,
            self.failures.join("\n  - ")
        );
    }
}

// ---------------------------------------------------------------------------
// Data
// ---------------------------------------------------------------------------

/// The generating matrix of the synthetic recordings (θ = A φ, paper
/// features `[V0, V0², V0³, V1, V1², V1³, V0·V1]`).
const A: [[f64; 7]; 3] = [
    [0.5, 0.1, -0.2, 0.3, 0.0, 0.05, 0.02],
    [-0.4, 0.2, 0.1, 0.6, -0.1, 0.0, 0.03],
    [0.05, 0.0, 0.0, -0.02, 0.01, 0.0, 0.0],
];

const PAPER_FEATURES: [&str; 7] = ["V0", "V0^2", "V0^3", "V1", "V1^2", "V1^3", "V0*V1"];

/// Two hall voltages around `rest` and the 3-axis truth they encode
/// through [`A`]: `n` samples `dt` apart, clocks aligned.
fn recording(rest: [f64; 2], n: usize, dt: f64) -> (Vec<Value>, Vec<Value>) {
    let mut samples = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * dt;
        let (v0, v1) = (0.3 * (1.3 * t).sin(), 0.25 * (0.7 * t + 1.0).cos());
        let f = [
            v0,
            v0 * v0,
            v0 * v0 * v0,
            v1,
            v1 * v1,
            v1 * v1 * v1,
            v0 * v1,
        ];
        let th: Vec<f64> = A
            .iter()
            .map(|row| row.iter().zip(&f).map(|(a, x)| a * x).sum())
            .collect();
        samples.push(json!({"t": t, "v": [rest[0] + v0, rest[1] + v1]}));
        truth.push(json!({"t": t, "angles": th}));
    }
    (samples, truth)
}

fn calibration_body(rest: [f64; 2]) -> Value {
    let (samples, truth) = recording(rest, 400, 0.01);
    json!({"samples": samples, "truth": truth, "rest": rest, "features": "paper", "sync": "none"})
}

fn upload_body(finger: usize, joint: usize, rest: [f64; 2]) -> Value {
    let mut b = calibration_body(rest);
    b["finger"] = json!(finger);
    b["joint"] = json!(joint);
    b
}

/// Whether `m` (3 rows of 7) is [`A`] within `tol`.
fn matrix_is_a(m: &Value, tol: f64) -> bool {
    let Some(rows) = m.as_array() else {
        return false;
    };
    rows.len() == 3
        && rows.iter().zip(&A).all(|(row, want)| {
            row.as_array().is_some_and(|r| {
                r.len() == 7
                    && r.iter()
                        .zip(want)
                        .all(|(x, y)| x.as_f64().is_some_and(|x| (x - y).abs() < tol))
            })
        })
}

fn identity_pose() -> Value {
    json!({"position": [0.0, 0.0, 0.0], "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}})
}

/// openapi.yaml's trace job example: the default scene's 127 mm cylinder.
fn trace_job(lease_s: f64) -> Value {
    json!({"kind": "trace", "finger": 0,
           "target": {"kind": "cylinder", "center": [0.3, 0.0, 0.1], "axis": [0.0, 0.0, 1.0],
                      "radius": 0.0635},
           "passes": 1, "lease_s": lease_s})
}

fn ten_truth_samples() -> Value {
    let truth: Vec<Value> = (0..10)
        .map(|k| json!({"t": k as f64 * 0.01, "angles": [0.0, -0.01 * k as f64, 0.0]}))
        .collect();
    json!({ "truth": truth })
}

fn force_body(scale: f64) -> Value {
    json!({"finger": 0,
           "joints": [[0.0, -0.16 * scale, 0.0], [0.0, -0.02 * scale, 0.0]],
           "hand_pose": {"position": [0.25, 0.0, 0.15],
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
           "contact": {"link": "distal", "point": [0.045, 0.0, -0.007]}})
}

fn localize_body() -> Value {
    json!({"finger": 0,
           "faces": ["proximal:-z", "proximal:+z", "distal:-z"],
           "readings": [
               {"hand_pose": identity_pose(), "joints": [[0.0, -0.1, 0.0], [0.0, 0.0, 0.0]]},
               {"hand_pose": {"position": [0.0, 0.0, 0.0],
                              "orientation": {"x": 0.0, "y": 0.05, "z": 0.0, "w": 0.99875}},
                "joints": [[0.0, -0.14, 0.0], [0.0, 0.0, 0.0]]}]})
}

/// Ten samples of finger 0, the base joint flexed by 0.16 rad (beyond the
/// default 0.1257 rad y threshold) from sample 2 on.
fn trace_body() -> Value {
    let samples: Vec<Value> = (0..10)
        .map(|k| {
            let th = if k >= 2 { -0.16 } else { 0.0 };
            json!({"t": k as f64 * 0.001,
                   "hand_pose": {"position": [0.13, -0.04 + 0.004 * k as f64, 0.11],
                                 "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
                   "joints": [[0.0, th, 0.0], [0.0, 0.0, 0.0]]})
        })
        .collect();
    json!({"finger": 0, "window": 3, "samples": samples})
}

fn vec3(v: &Value) -> Option<[f64; 3]> {
    let a = v.as_array()?;
    if a.len() != 3 {
        return None;
    }
    Some([a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?])
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn deeply_nested(depth: usize) -> Vec<u8> {
    let mut s = Vec::with_capacity(2 * depth);
    s.resize(depth, b'[');
    s.resize(2 * depth, b']');
    s
}

/// A syntactically valid JSON object of at least `bytes` bytes.
fn padded_object(bytes: usize) -> Vec<u8> {
    let mut s = b"{\"pad\": \"".to_vec();
    s.resize(bytes, b'a');
    s.extend_from_slice(b"\"}");
    s
}

fn metric_value(text: &str, name: &str) -> Option<f64> {
    text.lines().filter(|l| !l.starts_with('#')).find_map(|l| {
        let (k, v) = l.rsplit_once(' ')?;
        (k == name).then(|| v.parse().ok())?
    })
}

const MIB: usize = 1024 * 1024;

// ---------------------------------------------------------------------------
// Every endpoint: a success case and bad input
// ---------------------------------------------------------------------------

/// The JSON-body routes, with the limit of each (openapi.yaml: 16 MiB for
/// `/v1/compute/*` and `POST /v1/calibrations`, 1 MiB elsewhere).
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
async fn every_endpoint_answers_and_refuses_bad_input() {
    let d = Daemon::start("bad-input").await;
    let mut c = Checks::new();

    // --- Generic body problems, on every JSON-body route. ---
    for (method, path, limit) in BODY_ROUTES {
        let l = format!("{method} {path}");
        let a = d
            .raw(method, path, Some("application/json"), b"{\"a\": ")
            .await;
        c.err(&format!("{l} malformed JSON"), &a, 400, "invalid_request");
        let a = d
            .raw(method, path, Some("application/json"), b"{\"a\": 1,}")
            .await;
        c.err(&format!("{l} trailing comma"), &a, 400, "invalid_request");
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
        let a = d.raw(method, path, Some("application/json"), b"").await;
        c.err(&format!("{l} empty body"), &a, 400, "invalid_request");
        let a = d.raw(method, path, Some("application/json"), b"   ").await;
        c.err(&format!("{l} blank body"), &a, 400, "invalid_request");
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
        let a = d
            .raw_tcp(
                method,
                path,
                "application/json",
                padded_object(limit + 1024),
            )
            .await;
        c.err(
            &format!("{l} body over {limit} B"),
            &a,
            413,
            "payload_too_large",
        );
    }
    // Just under 1 MiB is not refused for size on a small route.
    let a = d
        .raw(
            "POST",
            "/v1/jobs",
            Some("application/json"),
            &padded_object(MIB - 4096),
        )
        .await;
    c.err(
        "POST /v1/jobs 1 MiB − 4 KiB of padding",
        &a,
        400,
        "invalid_request",
    );

    // --- Unknown routes and wrong methods. ---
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

    // --- Bad ids on every {id} route. ---
    for (method, tmpl) in [
        ("GET", "/v1/calibrations/{id}"),
        ("POST", "/v1/calibrations/{id}/activate"),
        ("GET", "/v1/jobs/{id}"),
        ("POST", "/v1/jobs/{id}/cancel"),
        ("POST", "/v1/jobs/{id}/renew"),
        ("POST", "/v1/jobs/{id}/truth"),
    ] {
        let body = tmpl
            .ends_with("truth")
            .then(|| serde_json::to_vec(&ten_truth_samples()).expect("JSON"));
        let ct = body.as_ref().map(|_| "application/json");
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
        let path = tmpl.replace("{id}", "987654");
        let a = d.request(method, &path, ct, body.clone(), None).await;
        c.err("unknown id", &a, 404, "not_found");
    }

    // --- GET /v1/health ---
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

    // --- GET /v1/hand ---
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

    // --- GET /v1/estimates/latest: one per finger within 1 s. ---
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

    // --- PUT /v1/hand/pose: well-formed is 409 in simulation. ---
    let p = "/v1/hand/pose";
    let a = d.put_json(p, &identity_pose()).await;
    c.err("pose in simulation", &a, 409, "conflict");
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
        // Checked before the simulation refuses the pose.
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

    // --- GET/PUT /v1/model ---
    let a = d.get("/v1/model").await;
    let model = if c.status("GET model", &a, 200) {
        a.json()
    } else {
        Value::Null
    };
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
    if !fingers.is_empty() {
        let mut renamed = model.clone();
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
        let a = d.put_json("/v1/model", &model).await;
        if c.status("PUT the original model back", &a, 200) {
            let got = d.get("/v1/model").await.json();
            c.that(got == model, "the model round-trips through PUT and GET");
        }
    }

    // --- GET /v1/calibrations (empty) and POST /v1/calibrations bad input. ---
    let a = d.get("/v1/calibrations").await;
    if c.status("list calibrations", &a, 200) {
        c.that(
            a.json() == json!({"calibrations": []}),
            format!("no calibrations yet: {}", a.body),
        );
    }
    let good = upload_body(0, 0, [2.5, 2.5]);
    let with = |k: &str, v: Value| {
        let mut b = good.clone();
        b[k] = v;
        b
    };
    let without = |k: &str| {
        let mut b = good.clone();
        b.as_object_mut().map(|o| o.remove(k));
        b
    };
    let constant: Vec<Value> = (0..100)
        .map(|k| json!({"t": k as f64 * 0.01, "v": [2.5, 2.5]}))
        .collect();
    let varying_truth: Vec<Value> = (0..100)
        .map(|k| json!({"t": k as f64 * 0.01, "angles": [0.0, -0.001 * k as f64, 0.0]}))
        .collect();
    let mut all_constant = good.clone();
    all_constant["samples"] = json!(constant);
    all_constant["truth"] = json!(varying_truth);
    all_constant.as_object_mut().map(|o| o.remove("rest"));
    let mut non_monotonic = good.clone();
    non_monotonic["samples"][5]["t"] = json!(0.0);
    let mut ragged = good.clone();
    ragged["samples"][3]["v"] = json!([2.5]);
    let mut angles_2 = good.clone();
    angles_2["truth"][3]["angles"] = json!([0.0, 0.0]);
    let upload_cases = vec![
        ("missing finger", without("finger"), 400, "invalid_request"),
        ("missing joint", without("joint"), 400, "invalid_request"),
        (
            "missing samples",
            without("samples"),
            400,
            "invalid_request",
        ),
        ("missing truth", without("truth"), 400, "invalid_request"),
        (
            "finger -1",
            with("finger", json!(-1)),
            400,
            "invalid_request",
        ),
        (
            "finger \"0\"",
            with("finger", json!("0")),
            400,
            "invalid_request",
        ),
        (
            "finger 0.5",
            with("finger", json!(0.5)),
            400,
            "invalid_request",
        ),
        (
            "finger 99",
            with("finger", json!(99)),
            400,
            "invalid_request",
        ),
        (
            "finger 1e30",
            with("finger", json!(1e30)),
            400,
            "invalid_request",
        ),
        (
            "joint 2 (fingers have 2 joints)",
            with("joint", json!(2)),
            400,
            "invalid_request",
        ),
        ("joint -3", with("joint", json!(-3)), 400, "invalid_request"),
        (
            "samples a string",
            with("samples", json!("x")),
            400,
            "invalid_request",
        ),
        (
            "truth an object",
            with("truth", json!({"t": 0})),
            400,
            "invalid_request",
        ),
        (
            "features unknown",
            with("features", json!("quartic")),
            400,
            "invalid_request",
        ),
        (
            "features bad monomial",
            with("features", json!(["V0", "W1"])),
            400,
            "invalid_request",
        ),
        (
            "sync unknown",
            with("sync", json!("sometimes")),
            400,
            "invalid_request",
        ),
        (
            "rest a number",
            with("rest", json!(2.5)),
            400,
            "invalid_request",
        ),
        (
            "empty data",
            with("samples", json!([])),
            400,
            "invalid_request",
        ),
        (
            "non-monotonic sample times",
            non_monotonic,
            400,
            "invalid_request",
        ),
        ("ragged voltages", ragged, 400, "invalid_request"),
        ("2-axis truth", angles_2, 400, "invalid_request"),
        (
            "all-constant voltages",
            all_constant.clone(),
            422,
            "unsolvable",
        ),
    ];
    let mut empty = good.clone();
    empty["samples"] = json!([]);
    empty["truth"] = json!([]);
    let mut upload_cases = upload_cases;
    upload_cases.push(("empty samples and truth", empty, 400, "invalid_request"));
    for (label, body, status, code) in &upload_cases {
        let a = d.post_json("/v1/calibrations", body).await;
        c.err(&format!("upload {label}"), &a, *status, code);
    }
    let a = d.get("/v1/calibrations").await.json();
    c.that(
        a["calibrations"].as_array().is_some_and(Vec::is_empty),
        format!("no refused upload was stored: {a}"),
    );

    // --- POST /v1/compute/calibration ---
    let p = "/v1/compute/calibration";
    let a = d.post_json(p, &calibration_body([2.5, 2.5])).await;
    if c.status("compute calibration", &a, 200) {
        let v = a.json();
        c.that(
            matrix_is_a(&v["matrix"], 1e-6),
            format!("recovers A: {}", v["matrix"]),
        );
        c.that(
            v["features"] == json!(PAPER_FEATURES),
            format!("paper features: {}", v["features"]),
        );
        c.that(
            v["n_samples"] == 400,
            format!("n_samples: {}", v["n_samples"]),
        );
        c.that(
            v["time_offset_s"] == 0.0,
            format!("no sync, no offset: {}", v["time_offset_s"]),
        );
        c.that(
            v["rest"] == json!([2.5, 2.5]),
            format!("rest as given: {}", v["rest"]),
        );
        c.that(
            v["per_axis"].as_array().is_some_and(|p| {
                p.len() == 3
                    && p.iter()
                        .all(|x| x["max_abs_error"].as_f64().is_some_and(|e| e < 1e-6))
            }),
            format!("exact data fit exactly: {}", v["per_axis"]),
        );
        c.that(
            matrix_is_a(&v["calibration"]["matrix"], 1e-6),
            "calibration.matrix is A",
        );
    }
    // A model is accepted and ignored; an unknown key is refused.
    let mut b = calibration_body([2.5, 2.5]);
    b["model"] = model.clone();
    let a = d.post_json(p, &b).await;
    c.status("compute calibration with a model", &a, 200);
    b["comment"] = json!("unknown");
    let a = d.post_json(p, &b).await;
    c.err(
        "compute calibration with an unknown key",
        &a,
        400,
        "invalid_request",
    );
    for (label, body, status, code) in &upload_cases {
        if label.starts_with("missing finger")
            || label.starts_with("missing joint")
            || label.starts_with("finger")
            || label.starts_with("joint")
        {
            continue;
        }
        let mut body = body.clone();
        if let Some(o) = body.as_object_mut() {
            o.remove("finger");
            o.remove("joint");
        }
        let a = d.post_json(p, &body).await;
        c.err(&format!("compute calibration {label}"), &a, *status, code);
    }
    // One sensor constant: the V1 columns vanish. Either refused as
    // unsolvable or answered with the rank it has (V0, V0², V0³).
    let mut one_dead = calibration_body([2.5, 2.5]);
    for s in one_dead["samples"].as_array_mut().into_iter().flatten() {
        s["v"][1] = json!(2.5);
    }
    let a = d.post_json(p, &one_dead).await;
    if a.status == 200 {
        let v = a.json();
        c.that(
            v["rank"] == 3,
            format!("one dead sensor: rank 3, got {}", v["rank"]),
        );
        c.that(
            v["condition_number"].is_null()
                || v["condition_number"].as_f64().is_some_and(|x| x > 1e6),
            format!(
                "one dead sensor: singular, condition {}",
                v["condition_number"]
            ),
        );
    } else {
        c.err("one dead sensor", &a, 422, "unsolvable");
    }

    // --- POST /v1/compute/force ---
    let p = "/v1/compute/force";
    let a0 = d.post_json(p, &force_body(0.0)).await;
    let a1 = d.post_json(p, &force_body(1.0)).await;
    // Small deflections: the geometry barely moves, F is linear in θ.
    let a_small = d.post_json(p, &force_body(1e-4)).await;
    let a2 = d.post_json(p, &force_body(2e-4)).await;
    if c.status("force at rest", &a0, 200)
        && c.status("force", &a1, 200)
        && c.status("small force", &a_small, 200)
        && c.status("small force doubled", &a2, 200)
    {
        let (f0, f1, fs, f2) = (
            vec3(&a0.json()["force"]),
            vec3(&a1.json()["force"]),
            vec3(&a_small.json()["force"]),
            vec3(&a2.json()["force"]),
        );
        c.that(
            f0.is_some_and(|f| norm(f) < 1e-9),
            format!("no deflection, no force: {f0:?}"),
        );
        c.that(
            f1.is_some_and(|f| norm(f) > 1e-3),
            format!("a deflection, a force: {f1:?}"),
        );
        c.that(
            matches!((fs, f2), (Some(a), Some(b))
                if norm(a) > 0.0 && (0..3).all(|k| (b[k] - 2.0 * a[k]).abs() < 0.01 * norm(a))),
            format!("force is linear in small θ: {fs:?} then {f2:?}"),
        );
        let v = a1.json();
        // K θ per joint, in the joint's rest frame: diag(0.3, 0.05, 0.4) ·
        // (0, −0.16, 0) and diag(1.5, 0.5, 2.0) · (0, −0.02, 0).
        let want = [[0.0, -0.008, 0.0], [0.0, -0.01, 0.0]];
        c.that(
            v["torques"].as_array().is_some_and(|t| {
                t.len() == 2
                    && t.iter().zip(want).all(|(x, w)| {
                        vec3(x).is_some_and(|x| (0..3).all(|k| (x[k] - w[k]).abs() < 1e-12))
                    })
            }),
            format!("torques are K θ: {}", v["torques"]),
        );
        c.that(
            v["force_magnitude"]
                .as_f64()
                .zip(f1)
                .is_some_and(|(m, f)| (m - norm(f)).abs() < 1e-9),
            format!("force_magnitude = |force|: {}", v["force_magnitude"]),
        );
    }
    let mut link_index = force_body(1.0);
    link_index["contact"]["link"] = json!(1);
    let a = d.post_json(p, &link_index).await;
    if c.status("force, link by index", &a, 200) {
        c.that(
            a.json()["force"] == a1.json()["force"],
            "link 1 is the distal link",
        );
    }
    let fb = force_body(1.0);
    let fcases = [
        ("finger 99", json!({"finger": 99}), None),
        ("finger -1", json!({"finger": -1}), None),
        ("finger \"0\"", json!({"finger": "0"}), None),
        (
            "finger 18446744073709551616",
            json!({"finger": 18446744073709551616.0}),
            None,
        ),
        ("one joint", json!({"joints": [[0.0, -0.16, 0.0]]}), None),
        (
            "joint of 2",
            json!({"joints": [[0.0, -0.16], [0.0, 0.0, 0.0]]}),
            None,
        ),
        ("joints a string", json!({"joints": "none"}), None),
        (
            "unknown link",
            json!({"contact": {"link": "middle", "point": [0.0, 0.0, 0.0]}}),
            None,
        ),
        (
            "link index 7",
            json!({"contact": {"link": 7, "point": [0.0, 0.0, 0.0]}}),
            None,
        ),
        (
            "contact point a string",
            json!({"contact": {"link": "distal", "point": "tip"}}),
            None,
        ),
        (
            "contact unknown key",
            json!({"contact": {"link": "distal", "point": [0.0, 0.0, 0.0], "face": "-z"}}),
            None,
        ),
        (
            "non-unit hand pose",
            json!({"hand_pose": {"position": [0, 0, 0], "orientation": {"x": 1, "y": 1, "z": 1, "w": 1}}}),
            None,
        ),
        ("unknown key", json!({"friction": 0.3}), None),
        ("missing contact", Value::Null, Some("contact")),
        ("missing joints", Value::Null, Some("joints")),
        ("missing finger", Value::Null, Some("finger")),
    ];
    for (label, patch, remove) in fcases {
        let mut b = fb.clone();
        if let Some(k) = remove {
            b.as_object_mut().map(|o| o.remove(k));
        }
        if let Some(o) = patch.as_object() {
            for (k, v) in o {
                b[k] = v.clone();
            }
        }
        let a = d.post_json(p, &b).await;
        c.err(&format!("force {label}"), &a, 400, "invalid_request");
    }

    // A finite but absurd deflection: refused, whether as bad input or as
    // admitting no answer.
    let mut b = fb.clone();
    b["joints"] = json!([[0.0, -1e300, 0.0], [0.0, 0.0, 0.0]]);
    let a = d.post_json(p, &b).await;
    if a.status == 422 {
        c.err("force θ = 1e300 rad", &a, 422, "unsolvable");
    } else {
        c.err("force θ = 1e300 rad", &a, 400, "invalid_request");
    }

    // --- POST /v1/compute/localize ---
    let p = "/v1/compute/localize";
    let a = d.post_json(p, &localize_body()).await;
    if c.status("localize", &a, 200) {
        let v = a.json();
        let cands = v["candidates"].as_array().cloned().unwrap_or_default();
        c.that(!cands.is_empty(), format!("candidates: {v}"));
        match v["best"].as_u64() {
            Some(b) => {
                let best = &cands[b as usize];
                c.that(
                    best["faces"]
                        .as_array()
                        .is_some_and(|f| f.iter().all(|x| x == "proximal:-z")),
                    format!("the pressed proximal pad is the best: {}", best["faces"]),
                );
                c.that(
                    best["consistent"] == true,
                    format!("best is consistent: {best}"),
                );
                c.that(
                    vec3(&best["point"]).is_some(),
                    format!("best point: {}", best["point"]),
                );
            }
            None => c.that(false, format!("no best candidate: {v}")),
        }
    }
    let lb = localize_body();
    let mut one_reading = lb.clone();
    if let Some(r) = one_reading["readings"].as_array_mut() {
        r.truncate(1);
    }
    let mut reading_unknown = lb.clone();
    reading_unknown["readings"][0]["force"] = json!([0, 0, 1]);
    let mut reading_joints = lb.clone();
    reading_joints["readings"][1]["joints"] = json!([[0.0, -0.14, 0.0]]);
    let mut no_readings = lb.clone();
    no_readings.as_object_mut().map(|o| o.remove("readings"));
    let lcases = [
        ("one reading", one_reading),
        ("unknown key in a reading", reading_unknown),
        ("one joint in a reading", reading_joints),
        ("missing readings", no_readings),
        ("face of an unknown link", {
            let mut b = lb.clone();
            b["faces"] = json!(["middle:-z"]);
            b
        }),
        ("face +q", {
            let mut b = lb.clone();
            b["faces"] = json!(["proximal:+q"]);
            b
        }),
        ("faces empty", {
            let mut b = lb.clone();
            b["faces"] = json!([]);
            b
        }),
        ("faces a string", {
            let mut b = lb.clone();
            b["faces"] = json!("proximal:-z");
            b
        }),
        ("finger 4", {
            let mut b = lb.clone();
            b["finger"] = json!(4);
            b
        }),
        ("min_angle 2", {
            let mut b = lb.clone();
            b["min_angle"] = json!(2.0);
            b
        }),
        ("max_candidates -1", {
            let mut b = lb.clone();
            b["max_candidates"] = json!(-1);
            b
        }),
        ("unknown key", {
            let mut b = lb.clone();
            b["guess"] = json!([0, 0, 0]);
            b
        }),
        ("method fancy", {
            let mut b = lb.clone();
            b["method"] = json!("fancy");
            b
        }),
        ("angle_noise 0", {
            let mut b = lb.clone();
            b["angle_noise"] = json!(0.0);
            b
        }),
        ("17 readings, exhaustive", {
            let mut b = lb.clone();
            let r = b["readings"][0].clone();
            b["readings"] = json!(vec![r; 17]);
            b["method"] = json!("exhaustive");
            b
        }),
        ("5001 readings", {
            let mut b = lb.clone();
            let r = b["readings"][0].clone();
            b["readings"] = json!(vec![r; 5001]);
            b
        }),
    ];
    for (label, b) in lcases {
        let a = d.post_json(p, &b).await;
        c.err(&format!("localize {label}"), &a, 400, "invalid_request");
    }

    // --- POST /v1/compute/trace ---
    let p = "/v1/compute/trace";
    let a = d.post_json(p, &trace_body()).await;
    if c.status("trace", &a, 200) {
        let v = a.json();
        // A 3-sample trailing average passes 0.1257 rad once three flexed
        // samples are in it: samples 4..9.
        let want: Vec<bool> = (0..10).map(|k| k >= 4).collect();
        c.that(
            v["contact"] == json!(want),
            format!("contact flags: {}", v["contact"]),
        );
        c.that(
            v["points"]
                .as_array()
                .is_some_and(|p| p.len() == 6 && p.iter().all(|x| vec3(x).is_some())),
            format!("a point per contact sample: {}", v["points"]),
        );
        c.that(
            v["fit"].is_null(),
            format!("no fit asked, none given: {}", v["fit"]),
        );
    }
    let tb = trace_body();
    let mut sample_unknown = tb.clone();
    sample_unknown["samples"][0]["force"] = json!(1);
    let mut sample_no_t = tb.clone();
    sample_no_t["samples"][0]
        .as_object_mut()
        .map(|o| o.remove("t"));
    let mut sample_t_string = tb.clone();
    sample_t_string["samples"][0]["t"] = json!("0");
    let tcases = [
        ("unknown key in a sample", sample_unknown),
        ("sample without t", sample_no_t),
        ("t a string", sample_t_string),
        ("missing samples", {
            let mut b = tb.clone();
            b.as_object_mut().map(|o| o.remove("samples"));
            b
        }),
        ("finger \"0\"", {
            let mut b = tb.clone();
            b["finger"] = json!("0");
            b
        }),
        ("finger 9", {
            let mut b = tb.clone();
            b["finger"] = json!(9);
            b
        }),
        ("window 0", {
            let mut b = tb.clone();
            b["window"] = json!(0);
            b
        }),
        ("window -1", {
            let mut b = tb.clone();
            b["window"] = json!(-1);
            b
        }),
        ("negative thresholds", {
            let mut b = tb.clone();
            b["thresholds"] = json!([-0.1, 0.1, 0.1]);
            b
        }),
        ("thresholds of 2", {
            let mut b = tb.clone();
            b["thresholds"] = json!([0.1, 0.1]);
            b
        }),
        ("fit square", {
            let mut b = tb.clone();
            b["fit"] = json!("square");
            b
        }),
        ("joint 5", {
            let mut b = tb.clone();
            b["joint"] = json!(5);
            b
        }),
        ("hand_timing later", {
            let mut b = tb.clone();
            b["hand_timing"] = json!("later");
            b
        }),
        ("unknown key", {
            let mut b = tb.clone();
            b["speed"] = json!(1);
            b
        }),
    ];
    for (label, b) in tcases {
        let a = d.post_json(p, &b).await;
        c.err(&format!("trace {label}"), &a, 400, "invalid_request");
    }

    // --- POST /v1/jobs bad input; a valid motion job while disabled. ---
    let jcases = [
        ("missing kind", json!({"finger": 0})),
        ("unknown kind", json!({"kind": "dance"})),
        ("kind a number", json!({"kind": 5})),
        ("kind null", json!({"kind": null})),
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
            "calibration activate \"yes\"",
            json!({"kind": "calibration", "finger": 0, "joint": 0, "activate": "yes"}),
        ),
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
    ];
    for (label, b) in jcases {
        let a = d.post_json("/v1/jobs", &b).await;
        c.err(&format!("job {label}"), &a, 400, "invalid_request");
    }
    let a = d.post_json("/v1/jobs", &trace_job(30.0)).await;
    c.err("trace job while disabled", &a, 409, "not_enabled");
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

    // --- GET /v1/jobs bad filters. ---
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

    // --- A tare job: POST /v1/jobs, GET /v1/jobs/{id}; renew/cancel/truth
    // on a finished job. ---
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
    let a = d.post(&format!("/v1/jobs/{id}/renew")).await;
    c.err("renew a finished job", &a, 409, "job_finished");
    let a = d.post(&format!("/v1/jobs/{id}/cancel")).await;
    c.err("cancel a finished job", &a, 409, "job_finished");
    let truth_path = format!("/v1/jobs/{id}/truth");
    let a = d.post_json(&truth_path, &ten_truth_samples()).await;
    c.err("truth for a finished job", &a, 409, "job_finished");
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

    // --- Meta: /metrics, /openapi.yaml, /docs ---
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

    // --- After all that, the daemon is fine and answered no 5xx. ---
    let a = d.get("/v1/health").await;
    c.status("health after the bad input", &a, 200);
    let m = d.get("/metrics").await;
    c.that(
        metric_value(&m.body, "handd_http_responses_total{class=\"5xx\"}") == Some(0.0),
        format!(
            "no 5xx answers: {:?}",
            metric_value(&m.body, "handd_http_responses_total{class=\"5xx\"}")
        ),
    );
    d.stop().await;
    c.finish("every_endpoint_answers_and_refuses_bad_input");
}

// ---------------------------------------------------------------------------
// Behaviour
// ---------------------------------------------------------------------------

fn state_is(want: &'static str) -> impl Fn(&Value) -> bool {
    move |h: &Value| h["state"] == want
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hand_jobs_and_calibrations_behave() {
    let d = Daemon::start("behaviour").await;

    // A tare: the rest voltages of every joint.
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
    let f0j0 = rest
        .iter()
        .find(|r| r["finger"] == 0 && r["joint"] == 0)
        .expect("finger 0 joint 0");
    let rest00 = [
        f0j0["volts"][0].as_f64().expect("V0"),
        f0j0["volts"][1].as_f64().expect("V1"),
    ];

    // Uploaded calibrations: stored inactive, then activated.
    let empty = d.get("/v1/calibrations").await.json();
    assert_eq!(empty, json!({"calibrations": []}));
    let body = serde_json::to_vec(&upload_body(0, 0, rest00)).expect("JSON");
    let a = d
        .request(
            "POST",
            "/v1/calibrations",
            Some("application/json; charset=utf-8"),
            Some(body),
            None,
        )
        .await;
    assert_eq!(a.status, 201, "upload: {}", a.body);
    let rec = a.json();
    let cal = rec["id"].as_i64().expect("an id");
    assert_eq!(
        a.header("location"),
        Some(format!("/v1/calibrations/{cal}"))
    );
    assert_eq!(rec["active"], false, "{rec}");
    assert_eq!(rec["source"], "upload", "{rec}");
    assert_eq!(rec["job_id"], Value::Null, "{rec}");
    assert_eq!(
        (rec["finger"].clone(), rec["joint"].clone()),
        (json!(0), json!(0))
    );
    assert_eq!(rec["features"], json!(PAPER_FEATURES));
    assert!(
        matrix_is_a(&rec["matrix"], 1e-6),
        "the stored matrix is A: {}",
        rec["matrix"]
    );
    assert_eq!(rec["rest"], json!(rest00));
    assert!(
        matrix_is_a(&rec["report"]["matrix"], 1e-6),
        "report: {}",
        rec["report"]
    );
    let got = d.get(&format!("/v1/calibrations/{cal}")).await;
    assert_eq!(got.status, 200);
    assert_eq!(got.json(), rec, "GET answers the stored record");
    let list = d.get("/v1/calibrations").await.json();
    assert_eq!(
        list["calibrations"].as_array().map(Vec::len),
        Some(1),
        "{list}"
    );
    assert_eq!(list["calibrations"][0]["id"], cal);
    let h = d.get("/v1/hand").await.json();
    assert_eq!(
        h["fingers"][0]["calibrations"],
        json!([null, null]),
        "not active yet"
    );

    let a = d.post(&format!("/v1/calibrations/{cal}/activate")).await;
    assert_eq!(a.status, 200, "activate: {}", a.body);
    assert_eq!(a.json()["active"], true);
    assert_eq!(a.json()["id"], cal);
    let h = d.get("/v1/hand").await.json();
    assert_eq!(
        h["fingers"][0]["calibrations"],
        json!([cal, null]),
        "{}",
        h["fingers"]
    );
    for f in 1..4 {
        assert_eq!(
            h["fingers"][f]["calibrations"],
            json!([null, null]),
            "finger {f}"
        );
    }
    // A second upload for the same joint, activated, replaces the first.
    let a = d
        .post_json("/v1/calibrations", &upload_body(0, 0, rest00))
        .await;
    assert_eq!(a.status, 201, "{}", a.body);
    let cal2 = a.json()["id"].as_i64().expect("an id");
    assert_ne!(cal2, cal);
    assert_eq!(
        d.post(&format!("/v1/calibrations/{cal2}/activate"))
            .await
            .status,
        200
    );
    assert_eq!(
        d.get(&format!("/v1/calibrations/{cal}")).await.json()["active"],
        false
    );
    assert_eq!(
        d.get(&format!("/v1/calibrations/{cal2}")).await.json()["active"],
        true
    );
    let h = d.get("/v1/hand").await.json();
    assert_eq!(h["fingers"][0]["calibrations"], json!([cal2, null]));
    // And back.
    assert_eq!(
        d.post(&format!("/v1/calibrations/{cal}/activate"))
            .await
            .status,
        200
    );
    let h = d.get("/v1/hand").await.json();
    assert_eq!(h["fingers"][0]["calibrations"], json!([cal, null]));

    // Cancelling: a running and a queued job; renew; busy; truth in sim.
    let long_a = d.submit(json!({"kind": "tare", "duration_s": 60})).await;
    let long_b = d.submit(json!({"kind": "tare", "duration_s": 60})).await;
    let ja = d
        .job_status(long_a, "running", Duration::from_secs(2))
        .await;
    assert!(ja["started_at"].as_f64().is_some(), "{ja}");
    let jb = d.get(&format!("/v1/jobs/{long_b}")).await.json();
    assert_eq!(jb["status"], "queued", "one job at a time: {jb}");
    assert_eq!(jb["started_at"], Value::Null, "{jb}");
    let a = d.post(&format!("/v1/jobs/{long_a}/renew")).await;
    assert_eq!(a.status, 200, "renew a running job: {}", a.body);
    assert_eq!(a.json()["status"], "running");
    let model = d.get("/v1/model").await.json();
    let a = d.put_json("/v1/model", &model).await;
    assert!(
        a.error_problem(409, "busy").is_none(),
        "PUT /v1/model while a job runs: {}",
        a.body
    );
    let a = d
        .post_json(&format!("/v1/jobs/{long_a}/truth"), &ten_truth_samples())
        .await;
    assert!(
        a.error_problem(409, "conflict").is_none(),
        "truth for a simulated tare job: {} {}",
        a.status,
        a.body
    );
    let a = d.post(&format!("/v1/jobs/{long_b}/cancel")).await;
    assert_eq!(a.status, 200, "cancel queued: {}", a.body);
    assert_eq!(a.json()["status"], "cancelled", "{}", a.body);
    let t0 = Instant::now();
    let a = d.post(&format!("/v1/jobs/{long_a}/cancel")).await;
    assert_eq!(a.status, 200, "cancel running: {}", a.body);
    assert_eq!(a.json()["status"], "cancelled", "{}", a.body);
    assert!(
        t0.elapsed() < Duration::from_secs(2),
        "cancel took {:?}",
        t0.elapsed()
    );
    let ja = d.get(&format!("/v1/jobs/{long_a}")).await.json();
    assert_eq!(ja["status"], "cancelled");
    assert!(ja["finished_at"].as_f64().is_some(), "{ja}");
    assert_eq!(ja["result"], Value::Null, "{ja}");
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
    // The runner moved on: a new job runs at once.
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

    // Filters: ids so far tare, long_a, long_b, quick.
    let ids = |v: &Value| -> Vec<i64> {
        v["jobs"]
            .as_array()
            .map(|j| j.iter().filter_map(|x| x["id"].as_i64()).collect())
            .unwrap_or_default()
    };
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
    let v = d.get("/v1/jobs?status=failed").await.json();
    assert_eq!(ids(&v), Vec::<i64>::new());

    // Motion needs the hand enabled.
    let a = d.post_json("/v1/jobs", &trace_job(1.0)).await;
    assert!(
        a.error_problem(409, "not_enabled").is_none(),
        "{} {}",
        a.status,
        a.body
    );
    let a = d.post("/v1/hand/enable").await;
    assert_eq!(a.status, 200, "enable: {}", a.body);
    let h = d
        .hand_until(Duration::from_secs(1), state_is("enabled"))
        .await;
    let h = h.expect("GET /v1/hand shows \"enabled\" within 1 s");
    assert_eq!(h["enabled"], true, "{h}");

    // The lease: never renewed (only the list is read), cancelled in ~1 s.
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

    // Renewed (GET /v1/jobs/{id} and POST renew), the same job keeps going.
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

    // The emergency stop: cancels the motion job, refuses enable.
    let a = d.post("/v1/hand/estop").await;
    assert_eq!(a.status, 200, "estop: {}", a.body);
    let h = d
        .hand_until(Duration::from_secs(1), state_is("estopped"))
        .await;
    let h = h.expect("GET /v1/hand shows \"estopped\" within 1 s");
    assert_eq!(h["enabled"], false, "{h}");
    let j = d.job_final(renewed, Duration::from_secs(2)).await;
    assert_eq!(
        j["status"], "cancelled",
        "estop cancels the motion job: {j}"
    );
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
    let a = d.post("/v1/hand/estop").await;
    assert_eq!(a.status, 200, "estop is always accepted: {}", a.body);
    let a = d.post("/v1/hand/recover").await;
    assert_eq!(a.status, 200, "recover: {}", a.body);
    let h = d
        .hand_until(Duration::from_secs(1), state_is("disabled"))
        .await;
    let h = h.expect("GET /v1/hand shows \"disabled\" within 1 s of recover");
    assert_eq!(h["enabled"], false, "{h}");
    // Enable, then disable again.
    assert_eq!(d.post("/v1/hand/enable").await.status, 200);
    assert!(
        d.hand_until(Duration::from_secs(1), state_is("enabled"))
            .await
            .is_some()
    );
    let a = d.post("/v1/hand/disable").await;
    assert_eq!(a.status, 200, "disable: {}", a.body);
    let h = d
        .hand_until(Duration::from_secs(1), state_is("disabled"))
        .await;
    assert!(
        h.is_some_and(|h| h["enabled"] == false),
        "disabled within 1 s"
    );

    // Metrics agree with what happened.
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
        "frames after seconds at 1 kHz: {frames:?}"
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
    d.stop().await;
}

// ---------------------------------------------------------------------------
// The token
// ---------------------------------------------------------------------------

const TOKEN: &str = "0123456789abcdef0123";

/// A request for every route that gets past authentication (the status it
/// then gets does not matter here).
fn route_request(method: &str, path: &str) -> (String, Option<Vec<u8>>) {
    let path = path.replace("{id}", "1");
    let body = match method {
        "post" | "put" => Some(b"{}".to_vec()),
        _ => None,
    };
    (path, body)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_guards_every_route_but_health() {
    let d = Daemon::start_with("token", Some(TOKEN), None).await;
    let mut c = Checks::new();
    let a = d.get("/v1/health").await;
    c.status("health without a token", &a, 200);
    // The dashboard's page and assets carry no data: open too.
    for p in ["/", "/dashboard/app.js", "/dashboard/style.css"] {
        let a = d.get(p).await;
        c.status(&format!("GET {p} without a token"), &a, 200);
    }
    for &(method, path) in handd::api::ROUTES {
        if (method, path) == ("get", "/v1/health") || handd::dashboard::is_public(path) {
            continue;
        }
        let m = method.to_uppercase();
        let (p, body) = route_request(method, path);
        let ct = body.as_ref().map(|_| "application/json");
        for (label, token) in [
            ("no token", None),
            ("wrong token", Some("0123456789abcdef0124")),
            ("short token", Some("0123456789abcdef012")),
            ("long token", Some("0123456789abcdef01234")),
            ("empty token", Some("")),
        ] {
            let a = d.request(&m, &p, ct, body.clone(), token).await;
            c.err(label, &a, 401, "unauthorized");
        }
        let a = d
            .request(
                &m,
                &format!("{p}?token=wrong0123456789abcd"),
                ct,
                body.clone(),
                None,
            )
            .await;
        c.err("wrong query token", &a, 401, "unauthorized");
        let a = d.raw(&m, &p, ct, body.as_deref().unwrap_or_default()).await;
        c.that(
            a.header("www-authenticate")
                .is_some_and(|h| h.starts_with("Bearer")),
            format!("{m} {p}: 401 names the Bearer scheme"),
        );
        let a = d.request(&m, &p, ct, body.clone(), Some(TOKEN)).await;
        c.that(
            a.status != 401 && a.status < 500,
            format!("{m} {p} with the token: {} {}", a.status, a.body),
        );
    }
    // With the token the GET routes answer 200 (/docs may redirect).
    for &(method, path) in handd::api::ROUTES {
        if method != "get" || path.contains('{') {
            continue;
        }
        let a = d.request("GET", path, None, None, Some(TOKEN)).await;
        let ok = a.status == 200
            || (path == "/docs" && (300..400).contains(&a.status))
            || ((path == "/v1/stream" || path == "/foxglove") && a.status == 426);
        c.that(
            ok,
            format!("GET {path} with the token: {} {}", a.status, a.body),
        );
    }
    // The token as a query parameter: the browser streams (WebSocket
    // upgrades and SSE) answer as they do with the header; every other
    // route refuses it, naming the header, even with the right token.
    let browser_streams = ["/v1/stream", "/foxglove", "/v1/estimates/stream"];
    for &(method, path) in handd::api::ROUTES {
        if (method, path) == ("get", "/v1/health") || handd::dashboard::is_public(path) {
            continue;
        }
        let m = method.to_uppercase();
        let (p, body) = route_request(method, path);
        let ct = body.as_ref().map(|_| "application/json");
        let sep = if p.contains('?') { '&' } else { '?' };
        let with_header = d.request(&m, &p, ct, body.clone(), Some(TOKEN)).await;
        let with_query = d
            .request(
                &m,
                &format!("{p}{sep}token={TOKEN}"),
                ct,
                body.clone(),
                None,
            )
            .await;
        if method == "get" && browser_streams.contains(&path) {
            c.that(
                with_query.status != 401 && with_query.status == with_header.status,
                format!(
                    "{m} {p}?token=: {} {} (with the header: {})",
                    with_query.status, with_query.body, with_header.status
                ),
            );
        } else {
            c.err(&format!("{m} {p}?token="), &with_query, 401, "unauthorized");
            let message = with_query.json()["error"]["message"]
                .as_str()
                .unwrap_or_default()
                .to_string();
            c.that(
                message.contains("Authorization: Bearer"),
                format!("{m} {p}?token=: the 401 names the header: {message:?}"),
            );
        }
    }
    let a = d
        .request(
            "POST",
            &format!("/v1/jobs?token={TOKEN}"),
            Some("application/json"),
            Some(br#"{"kind":"tare","duration_s":0.2}"#.to_vec()),
            None,
        )
        .await;
    c.err("POST /v1/jobs?token=", &a, 401, "unauthorized");
    // The header and a query token together: still refused off the streams.
    let a = d
        .request(
            "GET",
            &format!("/v1/hand?token={TOKEN}"),
            None,
            None,
            Some(TOKEN),
        )
        .await;
    c.err(
        "GET /v1/hand?token= with the header",
        &a,
        401,
        "unauthorized",
    );
    // Health stays open, even with a wrong token.
    let a = d
        .request("GET", "/v1/health", None, None, Some("wrong"))
        .await;
    c.status("health with a wrong token", &a, 200);
    d.stop().await;
    c.finish("a_token_guards_every_route_but_health");
}

// ---------------------------------------------------------------------------
// A replayed log: the external-arm routes
// ---------------------------------------------------------------------------

/// `seconds` of the simulated hand's frames as a candump log, finger 0
/// excited as for a calibration.
fn write_replay_log(path: &std::path::Path, seconds: u32) {
    use handd::bus::candump::format_line;
    use handd::estimation::model::HandModel;
    use handd::sim::excitation::Excitation;
    use handd::sim::firmware::Firmware;
    use handd::sim::hand::{SimConfig, SimHand};
    use handd::sim::scene::Scene;
    let mut hand = SimHand::new(
        HandModel::default_sdm(),
        Scene::default_scene(),
        SimConfig::default(),
    );
    hand.set_excitation(
        0,
        Some(Excitation::calibration(
            3,
            nalgebra::Vector3::new(0.0, 0.0, -0.3),
            [0.1; 3],
            f64::from(seconds),
        )),
    );
    let mut fw = Firmware::new(hand, 3);
    let mut log = String::new();
    let t0 = Duration::new(1_765_600_000, 0);
    for k in 0..seconds * 1000 {
        let t = t0 + Duration::from_micros(u64::from(k) * 1000);
        for f in fw.tick().expect("the firmware ticks") {
            log.push_str(&format_line(t, "vcan0", &f));
            log.push('\n');
        }
    }
    std::fs::write(path, log).expect("the log is written");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replayed_source_takes_poses_and_truth() {
    let log_dir = unique_dir("replay-log");
    std::fs::create_dir_all(&log_dir).expect("a directory");
    let log = log_dir.join("session.log");
    write_replay_log(&log, 12);
    let d = Daemon::start_with("replay", None, Some(log.clone())).await;

    let h = d.get("/v1/health").await.json();
    assert_eq!(h["source"], "replay", "{h}");
    let a = d.post("/v1/hand/enable").await;
    assert!(
        a.error_problem(409, "read_only").is_none(),
        "enable a replay: {} {}",
        a.status,
        a.body
    );

    // PUT /v1/hand/pose: taken, normalised, shown by GET /v1/hand.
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

    // Timed poses: `t` is when the arm was there, on the daemon's clock;
    // not a number, or far from that clock, is refused naming `t`.
    let id_q = json!({"x": 0, "y": 0, "z": 0, "w": 1});
    for bad in [json!("soon"), json!(1000.0), json!(true)] {
        let a = d
            .put_json(
                "/v1/hand/pose",
                &json!({"position": [0, 0, 0], "orientation": id_q, "t": bad}),
            )
            .await;
        assert!(
            a.error_problem(400, "invalid_request").is_none() && a.body.contains("t:"),
            "t = {bad}: {} {}",
            a.status,
            a.body
        );
    }
    // The daemon's clock, from the newest estimate.
    let dr = &d;
    let now = move || async move {
        let v = dr.get("/v1/estimates/latest").await.json();
        let e = &v["estimates"][0];
        e["t"].as_f64().expect("an estimate's t") + e["age_s"].as_f64().expect("its age")
    };
    let quality = move || async move {
        let v = dr.get("/v1/estimates/latest").await.json();
        v["estimates"][0]["quality"].clone()
    };
    // Two poses 10 ms apart, the newest now: samples after it extrapolate.
    let t1 = now().await;
    for (t, x) in [(t1 - 0.01, 0.2), (t1, 0.21)] {
        let a = d
            .put_json(
                "/v1/hand/pose",
                &json!({"position": [x, 0, 0.1], "orientation": id_q, "t": t}),
            )
            .await;
        assert_eq!(a.status, 200, "a timed pose: {}", a.body);
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    let q = quality().await;
    assert_eq!(q["pose_extrapolated"], true, "{q}");
    assert!(q["pose_age_s"].as_f64().expect("an age") > 0.05, "{q}");
    // A pose 30 s ahead: the samples between lie between two poses.
    let a = d
        .put_json(
            "/v1/hand/pose",
            &json!({"position": [0.5, 0, 0.1], "orientation": id_q, "t": t1 + 30.0}),
        )
        .await;
    assert_eq!(a.status, 200, "{}", a.body);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let q = quality().await;
    assert_eq!(
        (&q["pose_extrapolated"], &q["pose_age_s"]),
        (&json!(false), &json!(0.0)),
        "{q}"
    );

    // Jobs that drive the arm are refused without one.
    let a = d.post_json("/v1/jobs", &trace_job(30.0)).await;
    assert!(
        a.error_problem(409, "needs_arm").is_none(),
        "trace on a replay: {} {}",
        a.status,
        a.body
    );

    // A hardware calibration job records, then takes posted truth.
    let id = d
        .submit(json!({"kind": "calibration", "finger": 0, "joint": 0, "duration_s": 3}))
        .await;
    d.job_status(id, "running", Duration::from_secs(2)).await;
    let truth: Vec<Value> = (0..300)
        .map(|k| {
            let t = k as f64 * 0.01;
            json!({"t": t, "angles": [0.05 * (1.3 * t).sin(), -0.1 * (0.7 * t).sin(), 0.01 * t]})
        })
        .collect();
    let a = d
        .post_json(&format!("/v1/jobs/{id}/truth"), &json!({"truth": truth}))
        .await;
    assert_eq!(
        a.status, 200,
        "truth for a hardware calibration job: {}",
        a.body
    );
    let v = a.json();
    assert_eq!(v["id"], id, "the answer is the job: {v}");
    let a = d
        .post_json(&format!("/v1/jobs/{id}/truth"), &json!({"truth": truth}))
        .await;
    assert!(
        a.error_problem(409, "conflict").is_none()
            || a.error_problem(409, "job_finished").is_none(),
        "a second truth upload: {} {}",
        a.status,
        a.body
    );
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
    d.stop().await;
    let _ = std::fs::remove_dir_all(&log_dir);
}

// ---------------------------------------------------------------------------
// Where the server once departed from openapi.yaml (regressions)
// ---------------------------------------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_matches_openapi_where_it_did_not() {
    let d = Daemon::start("spec-gaps").await;
    let mut c = Checks::new();

    // POST /v1/calibrations takes bodies up to 16 MiB (openapi.yaml, 413).
    let (samples, truth) = recording([2.5, 2.5], 30_000, 0.001);
    let big = json!({"finger": 0, "joint": 0, "samples": samples, "truth": truth,
                     "rest": [2.5, 2.5], "features": "paper"});
    let bytes = serde_json::to_vec(&big).expect("JSON");
    let size = bytes.len();
    assert!(size > 2 * MIB && size < 16 * MIB, "test body of {size} B");
    let a = d
        .raw_tcp("POST", "/v1/calibrations", "application/json", bytes)
        .await;
    c.status(
        &format!("a {size} B calibration upload (limit 16 MiB)"),
        &a,
        201,
    );

    // CalibrationUpload has additionalProperties: false.
    let mut b = upload_body(0, 0, [2.5, 2.5]);
    b["comment"] = json!("unknown");
    let a = d.post_json("/v1/calibrations", &b).await;
    c.err(
        "calibration upload with an unknown key",
        &a,
        400,
        "invalid_request",
    );

    // "every sample has as many voltages as the joint has sensors" (2).
    let mut b = upload_body(0, 0, [2.5, 2.5]);
    for s in b["samples"].as_array_mut().into_iter().flatten() {
        let v0 = s["v"][0].clone();
        if let Some(v) = s["v"].as_array_mut() {
            v.push(v0);
        }
    }
    b["rest"] = json!([2.5, 2.5, 2.5]);
    let a = d.post_json("/v1/calibrations", &b).await;
    c.err(
        "calibration upload with 3 voltages for a 2-sensor joint",
        &a,
        400,
        "invalid_request",
    );
    // Stored anyway, it must not activate as if it applied: 409 "it does
    // not fit its sensors (`conflict`)".
    if a.status == 201 {
        let id = a.json()["id"].as_i64().unwrap_or(0);
        let a = d.post(&format!("/v1/calibrations/{id}/activate")).await;
        c.err(
            "activating a 3-sensor calibration of a 2-sensor joint",
            &a,
            409,
            "conflict",
        );
        let h = d.get("/v1/hand").await.json();
        c.that(
            h["fingers"][0]["calibrations"][0] != id,
            format!(
                "GET /v1/hand lists the unusable calibration {id} as active: {}",
                h["fingers"][0]["calibrations"]
            ),
        );
    }

    // GraspJobRequest: {kind, speed, current_max, position_max, hold_s, lease_s}.
    assert_eq!(d.post("/v1/hand/enable").await.status, 200);
    d.hand_until(Duration::from_secs(1), state_is("enabled"))
        .await;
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

    // The Hand an estop answers is the state after the request.
    let a = d.post("/v1/hand/estop").await;
    c.that(
        a.status == 200 && a.json()["state"] == "estopped",
        format!(
            "POST /v1/hand/estop answers state \"estopped\": {} {}",
            a.status, a.body
        ),
    );
    let _ = d.post("/v1/hand/recover").await;
    d.stop().await;

    // A query token is refused where a header can be sent, whatever
    // else the query holds.
    let t = Daemon::start_with("spec-gaps-token", Some(TOKEN), None).await;
    let a = t.get(&format!("/v1/jobs?token={TOKEN}")).await;
    c.status("GET /v1/jobs?token=", &a, 401);
    let a = t.get(&format!("/v1/jobs?limit=5&token={TOKEN}")).await;
    c.status("GET /v1/jobs?limit=5&token=", &a, 401);
    t.stop().await;

    // A replayed log (recorded speed) reaches the pipeline whole: the log
    // has a SYNC and four sensor frames every millisecond, no gaps.
    let log_dir = unique_dir("spec-gaps-log");
    std::fs::create_dir_all(&log_dir).expect("a directory");
    let log = log_dir.join("session.log");
    write_replay_log(&log, 4);
    let r = Daemon::start_with("spec-gaps-replay", None, Some(log)).await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let h = r.get("/v1/hand").await.json();
    c.that(
        h["bus"]["frames"].as_u64().is_some_and(|f| f > 5000),
        format!("replayed frames after 1.5 s: {}", h["bus"]),
    );
    c.that(
        h["bus"]["sync_gaps"] == 0,
        format!("a gapless log replays without SYNC gaps: {}", h["bus"]),
    );
    for f in 0..4 {
        c.that(
            h["fingers"][f]["gaps"] == 0,
            format!("finger {f}: no missed samples: {}", h["fingers"][f]),
        );
    }
    r.stop().await;
    let _ = std::fs::remove_dir_all(&log_dir);
    c.finish("server_matches_openapi_where_it_did_not");
}
