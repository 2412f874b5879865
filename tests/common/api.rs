//! The HTTP API for the `api_*` tests: a daemon on the simulated hand (or a
//! replayed log) in this process, driven either through
//! `handd::api::router` directly (`tower::ServiceExt::oneshot`, no socket)
//! or, for what is about the HTTP server itself, over a loopback socket
//! with `reqwest`; the answers, a collector of checks, and the request
//! bodies the tests share.

use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::http::HeaderMap;
use handd::config::Overrides;
use handd::state::State;
use serde_json::{Value, json};
use tower::ServiceExt;

use super::TempDir;

// ---------------------------------------------------------------------------
// The daemon under test
// ---------------------------------------------------------------------------

/// A daemon in this process, killed (its shutdown cancelled) on drop.
pub struct Api {
    pub state: Arc<State>,
    app: axum::Router,
    wire: Option<Wire>,
    _dir: TempDir,
}

/// The loopback socket of a served [`Api`].
struct Wire {
    addr: SocketAddr,
    http: reqwest::Client,
    server: tokio::task::JoinHandle<()>,
}

impl Api {
    /// On the simulated hand, driven in process (no socket).
    pub async fn start(name: &str) -> Api {
        Api::open(name, None, None, false).await
    }

    /// On a replay of the candump `log`, driven in process (no socket).
    pub async fn replaying(name: &str, log: PathBuf) -> Api {
        Api::open(name, None, Some(log), false).await
    }

    /// On the simulated hand, served on a loopback port as `handd` serves
    /// it, with `token` configured if given.
    pub async fn served(name: &str, token: Option<&str>) -> Api {
        Api::open(name, token, None, true).await
    }

    async fn open(name: &str, token: Option<&str>, replay: Option<PathBuf>, wire: bool) -> Api {
        let dir = TempDir::new(&format!("api-{name}"));
        let cli = Overrides {
            data_dir: Some(dir.0.clone()),
            token: token.map(str::to_string),
            replay,
            ..Default::default()
        };
        let (state, wire) = if wire {
            let super::InProcess {
                state,
                addr,
                server,
            } = super::in_process(cli).await;
            let http = reqwest::Client::builder()
                .redirect(reqwest::redirect::Policy::none())
                .timeout(Duration::from_secs(60))
                .build()
                .expect("a client");
            (state, Some(Wire { addr, http, server }))
        } else {
            (super::started(cli).await, None)
        };
        Api {
            app: handd::api::router(state.clone()),
            state,
            wire,
            _dir: dir,
        }
    }

    /// The daemon's data directory (its SQLite file is `handd.sqlite`).
    pub fn data_dir(&self) -> &std::path::Path {
        &self._dir.0
    }

    /// Stops the daemon (and its server), waiting at most 5 s for the server.
    pub async fn stop(mut self) {
        self.state.shutdown.cancel();
        if let Some(w) = self.wire.take() {
            let _ = tokio::time::timeout(Duration::from_secs(5), w.server).await;
        }
    }

    /// Any request: `content_type` and `body` as given, `token` as a bearer.
    pub async fn request(
        &self,
        method: &str,
        path: &str,
        content_type: Option<&str>,
        body: Option<Vec<u8>>,
        token: Option<&str>,
    ) -> Answer {
        match &self.wire {
            Some(w) => w.request(method, path, content_type, body, token).await,
            None => self.oneshot(method, path, content_type, body, token).await,
        }
    }

    /// The request handed to the router, as the server would hand it over
    /// (a `Content-Length` with every body).
    async fn oneshot(
        &self,
        method: &str,
        path: &str,
        content_type: Option<&str>,
        body: Option<Vec<u8>>,
        token: Option<&str>,
    ) -> Answer {
        use axum::http::header;
        let mut r = axum::http::Request::builder().method(method).uri(path);
        if let Some(ct) = content_type {
            r = r.header(header::CONTENT_TYPE, ct);
        }
        if let Some(b) = &body {
            r = r.header(header::CONTENT_LENGTH, b.len());
        }
        if let Some(t) = token {
            r = r.header(header::AUTHORIZATION, format!("Bearer {t}"));
        }
        let req = r
            .body(axum::body::Body::from(body.unwrap_or_default()))
            .unwrap_or_else(|e| panic!("{method} {path}: not a request: {e}"));
        let started = Instant::now();
        let resp = self
            .app
            .clone()
            .oneshot(req)
            .await
            .unwrap_or_else(|e| match e {});
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        let bytes = if is_event_stream(&headers) {
            Default::default()
        } else {
            axum::body::to_bytes(resp.into_body(), usize::MAX)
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
    /// Only on a [`Api::served`] daemon.
    pub async fn raw_tcp(
        &self,
        method: &str,
        path: &str,
        content_type: &str,
        body: Vec<u8>,
    ) -> Answer {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        let addr = self.wire.as_ref().expect("a served daemon").addr;
        let what = format!("{method} {path} ({} B)", body.len());
        let stream = tokio::net::TcpStream::connect(addr)
            .await
            .unwrap_or_else(|e| panic!("{what}: connect: {e}"));
        let (mut rd, mut wr) = stream.into_split();
        let head = format!(
            "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: {content_type}\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n",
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
        let mut headers = HeaderMap::new();
        let mut length = None;
        for l in lines {
            if let Some((k, v)) = l.split_once(':') {
                let (k, v) = (k.trim().to_ascii_lowercase(), v.trim());
                if k == "content-length" {
                    length = v.parse::<usize>().ok();
                }
                if let (Ok(k), Ok(v)) = (
                    axum::http::HeaderName::from_bytes(k.as_bytes()),
                    axum::http::HeaderValue::from_str(v),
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

    pub async fn get(&self, path: &str) -> Answer {
        self.request("GET", path, None, None, None).await
    }

    pub async fn post(&self, path: &str) -> Answer {
        self.request("POST", path, None, None, None).await
    }

    pub async fn send_json(&self, method: &str, path: &str, v: &Value) -> Answer {
        self.request(
            method,
            path,
            Some("application/json"),
            Some(serde_json::to_vec(v).expect("serialisable")),
            None,
        )
        .await
    }

    pub async fn post_json(&self, path: &str, v: &Value) -> Answer {
        self.send_json("POST", path, v).await
    }

    pub async fn put_json(&self, path: &str, v: &Value) -> Answer {
        self.send_json("PUT", path, v).await
    }

    pub async fn raw(&self, method: &str, path: &str, ct: Option<&str>, body: &[u8]) -> Answer {
        self.request(method, path, ct, Some(body.to_vec()), None)
            .await
    }

    /// `GET /v1/hand` until `pred` holds, at most `within`.
    pub async fn hand_until(
        &self,
        within: Duration,
        pred: impl Fn(&Value) -> bool,
    ) -> Option<Value> {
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

    /// `POST /v1/hand/enable`, expecting 200, then `GET /v1/hand` until it
    /// shows "enabled" (at most 1 s).
    pub async fn enable(&self) {
        let a = self.post("/v1/hand/enable").await;
        assert_eq!(a.status, 200, "enable: {}", a.body);
        let h = self
            .hand_until(Duration::from_secs(1), state_is("enabled"))
            .await;
        let h = h.expect("GET /v1/hand shows \"enabled\" within 1 s");
        assert_eq!(h["enabled"], true, "{h}");
    }

    /// Polls `GET /v1/jobs/{id}` (renewing its lease) until it is final.
    pub async fn job_final(&self, id: i64, within: Duration) -> Value {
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
    pub async fn job_status(&self, id: i64, want: &str, within: Duration) -> Value {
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
    pub async fn submit(&self, body: Value) -> i64 {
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

impl Drop for Api {
    fn drop(&mut self) {
        self.state.shutdown.cancel();
    }
}

impl Wire {
    async fn request(
        &self,
        method: &str,
        path: &str,
        content_type: Option<&str>,
        body: Option<Vec<u8>>,
        token: Option<&str>,
    ) -> Answer {
        let m = reqwest::Method::from_bytes(method.as_bytes()).expect("a method");
        let mut r = self.http.request(m, format!("http://{}{path}", self.addr));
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
        let bytes = if is_event_stream(&headers) {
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
}

/// An event stream does not end: its headers are the answer.
fn is_event_stream(headers: &HeaderMap) -> bool {
    headers
        .get("content-type")
        .is_some_and(|c| c.as_bytes().starts_with(b"text/event-stream"))
}

pub fn state_is(want: &'static str) -> impl Fn(&Value) -> bool {
    move |h: &Value| h["state"] == want
}

// ---------------------------------------------------------------------------
// Answers and checks
// ---------------------------------------------------------------------------

pub struct Answer {
    pub what: String,
    pub status: u16,
    pub headers: HeaderMap,
    pub body: String,
    pub elapsed: Duration,
}

impl Answer {
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.body)
            .unwrap_or_else(|e| panic!("{}: answer is not JSON ({e}): {}", self.what, self.body))
    }

    pub fn header(&self, name: &str) -> Option<String> {
        self.headers
            .get(name)
            .and_then(|v| v.to_str().ok())
            .map(str::to_string)
    }

    /// Whether this is the error `status`/`code` in the documented shape.
    pub fn error_problem(&self, status: u16, code: &str) -> Option<String> {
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
pub struct Checks {
    failures: Vec<String>,
    count: usize,
}

impl Default for Checks {
    fn default() -> Checks {
        Checks::new()
    }
}

impl Checks {
    pub fn new() -> Checks {
        Checks {
            failures: Vec::new(),
            count: 0,
        }
    }

    pub fn that(&mut self, ok: bool, what: impl std::fmt::Display) {
        self.count += 1;
        if !ok {
            self.failures.push(what.to_string());
        }
    }

    /// `a` is the error `status`/`code`.
    pub fn err(&mut self, label: &str, a: &Answer, status: u16, code: &str) {
        self.count += 1;
        if let Some(p) = a.error_problem(status, code) {
            self.failures.push(format!("{label} [{}]: {p}", a.what));
        }
    }

    pub fn status(&mut self, label: &str, a: &Answer, status: u16) -> bool {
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

    /// After bad input: the daemon still answers `GET /v1/health` and has
    /// answered no 5xx.
    pub async fn still_fine(&mut self, d: &Api) {
        let a = d.get("/v1/health").await;
        self.status("health after the bad input", &a, 200);
        let m = d.get("/metrics").await;
        self.that(
            metric_value(&m.body, "handd_http_responses_total{class=\"5xx\"}") == Some(0.0),
            format!(
                "no 5xx answers: {:?}",
                metric_value(&m.body, "handd_http_responses_total{class=\"5xx\"}")
            ),
        );
    }

    pub fn finish(self, name: &str) {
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
// Request bodies
// ---------------------------------------------------------------------------

/// The generating matrix of the synthetic recordings (θ = A φ, paper
/// features `[V0, V0², V0³, V1, V1², V1³, V0·V1]`).
pub const A: [[f64; 7]; 3] = [
    [0.5, 0.1, -0.2, 0.3, 0.0, 0.05, 0.02],
    [-0.4, 0.2, 0.1, 0.6, -0.1, 0.0, 0.03],
    [0.05, 0.0, 0.0, -0.02, 0.01, 0.0, 0.0],
];

pub const PAPER_FEATURES: [&str; 7] = ["V0", "V0^2", "V0^3", "V1", "V1^2", "V1^3", "V0*V1"];

/// Two hall voltages around `rest` and the 3-axis truth they encode
/// through [`A`]: `n` samples `dt` apart, clocks aligned.
pub fn recording(rest: [f64; 2], n: usize, dt: f64) -> (Vec<Value>, Vec<Value>) {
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

pub fn calibration_body(rest: [f64; 2]) -> Value {
    let (samples, truth) = recording(rest, 400, 0.01);
    json!({"samples": samples, "truth": truth, "rest": rest, "features": "paper", "sync": "none"})
}

pub fn upload_body(finger: usize, joint: usize, rest: [f64; 2]) -> Value {
    let mut b = calibration_body(rest);
    b["finger"] = json!(finger);
    b["joint"] = json!(joint);
    b
}

/// Whether `m` (3 rows of 7) is [`A`] within `tol`.
pub fn matrix_is_a(m: &Value, tol: f64) -> bool {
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

pub fn identity_pose() -> Value {
    json!({"position": [0.0, 0.0, 0.0], "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}})
}

/// openapi.yaml's trace job example: the default scene's 127 mm cylinder.
pub fn trace_job(lease_s: f64) -> Value {
    json!({"kind": "trace", "finger": 0,
           "target": {"kind": "cylinder", "center": [0.3, 0.0, 0.1], "axis": [0.0, 0.0, 1.0],
                      "radius": 0.0635},
           "passes": 1, "lease_s": lease_s})
}

pub fn ten_truth_samples() -> Value {
    let truth: Vec<Value> = (0..10)
        .map(|k| json!({"t": k as f64 * 0.01, "angles": [0.0, -0.01 * k as f64, 0.0]}))
        .collect();
    json!({ "truth": truth })
}

pub fn force_body(scale: f64) -> Value {
    json!({"finger": 0,
           "joints": [[0.0, -0.16 * scale, 0.0], [0.0, -0.02 * scale, 0.0]],
           "hand_pose": {"position": [0.25, 0.0, 0.15],
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
           "contact": {"link": "distal", "point": [0.045, 0.0, -0.007]}})
}

pub fn localize_body() -> Value {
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
pub fn trace_body() -> Value {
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

pub fn vec3(v: &Value) -> Option<[f64; 3]> {
    let a = v.as_array()?;
    if a.len() != 3 {
        return None;
    }
    Some([a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?])
}

pub fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

pub fn deeply_nested(depth: usize) -> Vec<u8> {
    let mut s = Vec::with_capacity(2 * depth);
    s.resize(depth, b'[');
    s.resize(2 * depth, b']');
    s
}

/// A syntactically valid JSON object of at least `bytes` bytes.
pub fn padded_object(bytes: usize) -> Vec<u8> {
    let mut s = b"{\"pad\": \"".to_vec();
    s.resize(bytes, b'a');
    s.extend_from_slice(b"\"}");
    s
}

pub fn metric_value(text: &str, name: &str) -> Option<f64> {
    text.lines().filter(|l| !l.starts_with('#')).find_map(|l| {
        let (k, v) = l.rsplit_once(' ')?;
        (k == name).then(|| v.parse().ok())?
    })
}

pub const MIB: usize = 1024 * 1024;

/// The `/v1/calibrations` uploads that are refused, each with its status
/// and error code; every one but the missing or out-of-range finger and
/// joint is a refused `/v1/compute/calibration` body too, without them.
pub fn refused_uploads() -> Vec<(&'static str, Value, u16, &'static str)> {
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
    upload_cases
}

/// The token the `api_auth` daemons are configured with.
pub const TOKEN: &str = "0123456789abcdef0123";

/// `seconds` of the simulated hand's frames as a candump log, finger 0
/// excited as for a calibration.
pub fn replay_log(seconds: u32) -> String {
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
    log
}

/// Finger 0 joint 0's rest voltages, from the `tare` job (a request body)
/// run to its end.
pub async fn rest_of_f0j0(d: &Api, tare: Value) -> [f64; 2] {
    let id = d.submit(tare).await;
    let j = d.job_final(id, Duration::from_secs(10)).await;
    assert_eq!(j["status"], "succeeded", "tare: {j}");
    let rest = j["result"]["rest"].as_array().cloned().unwrap_or_default();
    let f0j0 = rest
        .iter()
        .find(|r| r["finger"] == 0 && r["joint"] == 0)
        .expect("finger 0 joint 0");
    [
        f0j0["volts"][0].as_f64().expect("V0"),
        f0j0["volts"][1].as_f64().expect("V1"),
    ]
}

/// `POST /v1/calibrations` of finger 0 joint 0 at `rest`, expecting 201;
/// the record's id.
pub async fn upload_f0j0(d: &Api, rest: [f64; 2]) -> i64 {
    let a = d
        .post_json("/v1/calibrations", &upload_body(0, 0, rest))
        .await;
    assert_eq!(a.status, 201, "{}", a.body);
    a.json()["id"].as_i64().expect("an id")
}

/// Finger 0 joint 0 calibrated at its rest (a short tare), as a motion
/// job needs; the calibration's id.
pub async fn calibrate_f0j0(d: &Api) -> i64 {
    let rest = rest_of_f0j0(d, json!({"kind": "tare", "finger": 0, "duration_s": 0.1})).await;
    let id = upload_f0j0(d, rest).await;
    let a = d.post(&format!("/v1/calibrations/{id}/activate")).await;
    assert_eq!(a.status, 200, "activate: {}", a.body);
    id
}
