//! Running the `handd` binary for end-to-end tests: a fresh port, a data
//! directory, waiting for "listening", and a small JSON client.
#![allow(dead_code)]

pub mod api;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use handd::estimation::model::HandModel;
use handd::sim::experiments::calibration::run_with_offset;
use handd::sim::hand::SimConfig;
use handd::store::{CalibrationSource, NewCalibration, Store};
use serde_json::Value;

/// A temporary directory removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!(
            "handd-{tag}-{}-{}",
            std::process::id(),
            Instant::now().elapsed().as_nanos() ^ rand_u64()
        ));
        std::fs::create_dir_all(&p).expect("temp dir");
        TempDir(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn rand_u64() -> u128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos())
}

/// The binary `name` to spawn: cargo's build of it (`built`, from
/// `env!("CARGO_BIN_EXE_…")`), or the one in `HANDD_TEST_BIN_DIR` when that
/// is set (the kernel lane runs the release builds in its VM).
pub fn bin(name: &str, built: &str) -> PathBuf {
    match std::env::var_os("HANDD_TEST_BIN_DIR") {
        Some(dir) => Path::new(&dir).join(name),
        None => PathBuf::from(built),
    }
}

/// A running daemon, killed on drop.
pub struct Daemon {
    pub child: Child,
    pub base: String,
}

impl Daemon {
    /// Starts `handd` with `args` plus `--listen 127.0.0.1:0 --data-dir dir`
    /// and waits until it listens.
    pub fn start(data_dir: &Path, args: &[&str]) -> Daemon {
        let mut child = Command::new(bin("handd", env!("CARGO_BIN_EXE_handd")))
            .args(["--listen", "127.0.0.1:0", "--data-dir"])
            .arg(data_dir)
            .args(args)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn handd");
        let stdout = child.stdout.take().expect("stdout");
        let mut lines = BufReader::new(stdout).lines();
        let deadline = Instant::now() + Duration::from_secs(30);
        let base = loop {
            assert!(Instant::now() < deadline, "handd did not start");
            match lines.next() {
                Some(Ok(l)) => {
                    if let Some(url) = l.strip_prefix("handd listening on ") {
                        break url.trim().to_string();
                    }
                }
                _ => panic!("handd exited before listening"),
            }
        };
        // Keep draining stdout so the daemon never blocks on it.
        std::thread::spawn(move || for _ in lines {});
        Daemon { child, base }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// SIGKILL, no clean-up.
    pub fn kill9(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub async fn get(c: &reqwest::Client, url: &str) -> (u16, Value) {
    let r = c.get(url).send().await.expect("GET");
    let s = r.status().as_u16();
    (s, r.json().await.unwrap_or(Value::Null))
}

pub async fn post(c: &reqwest::Client, url: &str, body: Option<Value>) -> (u16, Value) {
    let mut req = c.post(url);
    if let Some(b) = body {
        req = req.json(&b);
    }
    let r = req.send().await.expect("POST");
    let s = r.status().as_u16();
    (s, r.json().await.unwrap_or(Value::Null))
}

/// Starts a job and polls it (renewing its lease) until it ends.
pub async fn run_job(c: &reqwest::Client, d: &Daemon, body: Value, timeout_s: u64) -> Value {
    let (s, v) = post(c, &d.url("/v1/jobs"), Some(body.clone())).await;
    assert_eq!(s, 202, "{body} → {v}");
    let id = v["id"].as_i64().expect("job id");
    wait_job(c, d, id, timeout_s).await
}

pub async fn wait_job(c: &reqwest::Client, d: &Daemon, id: i64, timeout_s: u64) -> Value {
    let deadline = Instant::now() + Duration::from_secs(timeout_s);
    loop {
        let (s, j) = get(c, &d.url(&format!("/v1/jobs/{id}"))).await;
        assert_eq!(s, 200, "{j}");
        if matches!(
            j["status"].as_str(),
            Some("succeeded" | "failed" | "cancelled")
        ) {
            return j;
        }
        assert!(
            Instant::now() < deadline,
            "job {id} still {} after {timeout_s} s",
            j["status"]
        );
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
}

/// A daemon in this process, served on a loopback port exactly as `handd`
/// serves it (`handd::daemon::serve_api`); stops with `state.shutdown`.
pub struct InProcess {
    pub state: std::sync::Arc<handd::state::State>,
    pub addr: std::net::SocketAddr,
    pub server: tokio::task::JoinHandle<()>,
}

/// Starts [`InProcess`] with `cli` (give it `data_dir`; the listen address
/// is a free loopback port).
pub async fn in_process(cli: handd::config::Overrides) -> InProcess {
    let state = started(cli).await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("a loopback port");
    let addr = listener.local_addr().expect("the bound address");
    let stop = state.shutdown.clone();
    let served = state.clone();
    let server = tokio::spawn(async move {
        handd::daemon::serve_api(listener, served, async move { stop.cancelled().await })
            .await
            .expect("the server runs");
    });
    InProcess {
        state,
        addr,
        server,
    }
}

/// A daemon started in this process with `cli` (give it `data_dir`) and
/// not served: drive it through `handd::api::router`.
pub async fn started(mut cli: handd::config::Overrides) -> std::sync::Arc<handd::state::State> {
    use handd::config::{Config, FileConfig};
    cli.listen = Some("127.0.0.1:0".parse().expect("a socket address"));
    let config = Config::settle(cli, FileConfig::default()).expect("the config settles");
    handd::daemon::start(config)
        .await
        .expect("the daemon starts")
}

/// Stores and activates calibrations of both joints of finger 0, fitted in
/// the simulator (the daemon's simulated hand has the same sensors), so
/// that a test does not spend 20 s calibrating in real time.
pub fn calibrate_finger_0(data_dir: &Path) {
    let store = Store::open(&data_dir.join(handd::daemon::DATABASE_FILE)).expect("the store opens");
    let offset = SimConfig::default().tracker.clock_offset;
    for joint in 0..2 {
        let r = run_with_offset(
            &SimConfig::default(),
            &HandModel::default_sdm(),
            joint,
            8.0,
            Some(offset),
        )
        .expect("a simulated calibration");
        let c = &r.calibration;
        let rec = store
            .insert_calibration(&NewCalibration {
                finger: 0,
                joint,
                created_at: 1_767_225_600.0,
                source: CalibrationSource::Upload,
                job_id: None,
                features: c.features().names(),
                matrix: c.matrix_rows(),
                rest: c.rest().to_vec(),
                report: serde_json::json!({}),
                fitted_range: c.fitted_range().cloned(),
            })
            .expect("stored");
        store.activate_calibration(rec.id).expect("activated");
    }
}
