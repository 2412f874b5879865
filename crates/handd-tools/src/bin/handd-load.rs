//! `handd-load`: load on the daemon's live stream (`GET /v1/stream`).
//!
//! It connects N reading WebSocket clients (and optionally M clients that
//! subscribe and then never read), all on the same topic set, for a bounded
//! time, and reports per client and in aggregate: the message rate per topic
//! and finger, sequence gaps, `dropped` notices, and the latency from a
//! message's sample time `t` (Unix seconds) to its receipt (p50/p99/max from a
//! log-linear histogram, so memory does not grow with the run). With
//! `--spawn` it starts the daemon itself on a free loopback port with a
//! temporary data directory, samples the daemon's RSS from
//! `/proc/<pid>/status` every second, and stops it by PID at the end.
//!
//! Frames from the daemon are one JSON object or a JSON array of them
//! (batching). Only the envelope fields are parsed; `data` is skipped.
//!
//! Exit status: 0 when every reading client got every message and every
//! target given on the command line is met; 1 when a reading client lost a
//! message (a seq gap or a `dropped` notice), failed, or a target is missed;
//! 2 when the run could not be made (bad arguments, no daemon, no connection).
//!
//! It must not: store anything per message, or wait on the stalled clients.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Command, ExitCode};
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Parser, ValueEnum};
use futures_util::{SinkExt, StreamExt};
use handd_tools::spawn::{DaemonLog, SpawnedDaemon, default_handd};
use serde::{Deserialize, Serialize};
use tokio::sync::{mpsc, watch};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;

#[derive(Debug, Parser)]
#[command(
    name = "handd-load",
    version,
    about = "Load on handd's live stream: N WebSocket clients on /v1/stream, their message \
             rates, sequence gaps, drops and latency from sample time to receipt."
)]
struct Cli {
    /// The stream's WebSocket URL; an http:// URL or one without a path gets
    /// /v1/stream. Ignored with --spawn.
    #[arg(long, default_value = "ws://127.0.0.1:7400/v1/stream")]
    url: String,
    /// Bearer token of the daemon (with --spawn, the spawned daemon gets it).
    #[arg(long, env = "HANDD_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Reading clients.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    clients: u32,
    /// Extra clients that subscribe and then never read.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1000))]
    stalled: u32,
    /// Topics every client subscribes to (comma separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "joints")]
    topics: Vec<Topic>,
    /// Fingers (comma separated indices); all by default.
    #[arg(long, value_delimiter = ',')]
    fingers: Option<Vec<u32>>,
    /// Rate per finger for sample topics; the full sensor rate by default.
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Length of the measured window, after every client has subscribed.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=600))]
    seconds: u64,
    /// Start the daemon (on 127.0.0.1, a free port, a temporary data
    /// directory), sample its RSS every second, and stop it at the end.
    #[arg(long)]
    spawn: bool,
    /// The daemon binary for --spawn [default: `handd` beside this program,
    /// else target/release/handd].
    #[arg(long, requires = "spawn", value_name = "PATH")]
    handd: Option<PathBuf>,
    /// Sample the RSS of this already running daemon.
    #[arg(long, conflicts_with = "spawn")]
    pid: Option<u32>,
    /// Print the report as JSON instead of the summary.
    #[arg(long)]
    json: bool,
    /// Target: p99 latency over all reading clients at most this (ms).
    #[arg(long, value_name = "MS")]
    max_p99_ms: Option<f64>,
    /// Target: every per-finger stream of every reading client at least this
    /// rate (Hz) over the window.
    #[arg(long, value_name = "HZ")]
    min_rate_hz: Option<f64>,
    /// Target: the daemon's RSS grows at most this much (MiB) over the window.
    #[arg(long, value_name = "MIB")]
    max_rss_growth_mib: Option<f64>,
    /// Time allowed for all clients to connect and subscribe (s).
    #[arg(long, default_value_t = 15, value_parser = clap::value_parser!(u64).range(1..=120))]
    connect_timeout_s: u64,
}

/// The topics of `/v1/stream`, in the protocol's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
enum Topic {
    Estimate,
    Joints,
    Raw,
    Status,
    Job,
}

impl Topic {
    const ALL: [Topic; 5] = [
        Topic::Estimate,
        Topic::Joints,
        Topic::Raw,
        Topic::Status,
        Topic::Job,
    ];

    fn name(self) -> &'static str {
        match self {
            Topic::Estimate => "estimate",
            Topic::Joints => "joints",
            Topic::Raw => "raw",
            Topic::Status => "status",
            Topic::Job => "job",
        }
    }

    fn parse(s: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == s)
    }

    /// Sample topics come once per finger.
    fn per_finger(self) -> bool {
        matches!(self, Topic::Estimate | Topic::Joints | Topic::Raw)
    }
}

// ---------------------------------------------------------------------------
// Latency histogram
// ---------------------------------------------------------------------------

/// Values below this (µs) have a bucket each.
const EXACT_US: u64 = 128;
/// Buckets per power of two above `EXACT_US`: relative resolution 1/64.
const SUB_BUCKETS: u64 = 64;
/// The largest power of two with buckets (2^40 µs ≈ 12 days); larger values
/// land in the last bucket (the exact maximum is kept aside).
const MAX_MAGNITUDE: u32 = 40;

/// A log-linear histogram of latencies in microseconds: fixed size, exact
/// below 128 µs, within 1/64 relative above.
#[derive(Debug, Clone)]
struct Histogram {
    counts: Vec<u64>,
    n: u64,
    min: u64,
    max: u64,
    sum: u128,
}

impl Histogram {
    fn new() -> Histogram {
        let len = EXACT_US + (u64::from(MAX_MAGNITUDE) - 6) * SUB_BUCKETS;
        Histogram {
            counts: vec![0; len as usize],
            n: 0,
            min: u64::MAX,
            max: 0,
            sum: 0,
        }
    }

    fn index(v: u64) -> usize {
        if v < EXACT_US {
            return v as usize;
        }
        let m = (63 - v.leading_zeros()).min(MAX_MAGNITUDE);
        let shift = m - 6;
        let top = (v >> shift).min(2 * SUB_BUCKETS - 1);
        (EXACT_US + u64::from(m - 7) * SUB_BUCKETS + (top - SUB_BUCKETS)) as usize
    }

    /// The values bucket `i` holds: `lo..lo + width`.
    fn bucket(i: usize) -> (u64, u64) {
        let i = i as u64;
        if i < EXACT_US {
            return (i, 1);
        }
        let k = i - EXACT_US;
        let m = 7 + k / SUB_BUCKETS;
        let shift = m - 6;
        ((SUB_BUCKETS + k % SUB_BUCKETS) << shift, 1 << shift)
    }

    fn record(&mut self, us: u64) {
        self.counts[Self::index(us)] += 1;
        self.n += 1;
        self.min = self.min.min(us);
        self.max = self.max.max(us);
        self.sum += u128::from(us);
    }

    fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.n += other.n;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
        self.sum += other.sum;
    }

    /// The nearest-rank percentile `p` (0 < p ≤ 100): the value at rank
    /// ⌈p·n/100⌉, as the middle of its bucket clamped to [min, max]; the
    /// top rank is the exact maximum.
    fn percentile(&self, p: f64) -> Option<u64> {
        if self.n == 0 {
            return None;
        }
        let rank = ((p / 100.0 * self.n as f64).ceil() as u64).clamp(1, self.n);
        if rank == self.n {
            return Some(self.max);
        }
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let (lo, width) = Self::bucket(i);
                return Some((lo + (width - 1) / 2).clamp(self.min, self.max));
            }
        }
        Some(self.max)
    }

    fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.sum as f64 / self.n as f64)
    }
}

/// Latency summary in milliseconds.
#[derive(Debug, Clone, Serialize)]
struct LatencyReport {
    n: u64,
    p50_ms: Option<f64>,
    p90_ms: Option<f64>,
    p99_ms: Option<f64>,
    p999_ms: Option<f64>,
    max_ms: Option<f64>,
    min_ms: Option<f64>,
    mean_ms: Option<f64>,
    /// Messages whose sample time was after their receipt (counted as 0).
    negative: u64,
}

impl LatencyReport {
    fn of(h: &Histogram, negative: u64) -> LatencyReport {
        let ms = |us: Option<u64>| us.map(|v| v as f64 / 1000.0);
        LatencyReport {
            n: h.n,
            p50_ms: ms(h.percentile(50.0)),
            p90_ms: ms(h.percentile(90.0)),
            p99_ms: ms(h.percentile(99.0)),
            p999_ms: ms(h.percentile(99.9)),
            max_ms: ms((h.n > 0).then_some(h.max)),
            min_ms: ms((h.n > 0).then_some(h.min)),
            mean_ms: h.mean().map(|v| v / 1000.0),
            negative,
        }
    }
}

// ---------------------------------------------------------------------------
// Frames to statistics
// ---------------------------------------------------------------------------

/// The envelope fields of any server message; everything else (`data`) is
/// skipped without being built.
#[derive(Debug, Deserialize)]
struct Wire<'a> {
    #[serde(borrow, default)]
    op: Option<Cow<'a, str>>,
    #[serde(borrow, default)]
    topic: Option<Cow<'a, str>>,
    #[serde(default)]
    finger: Option<u32>,
    #[serde(default)]
    seq: Option<u64>,
    #[serde(default)]
    t: Option<f64>,
    #[serde(default)]
    count: Option<u64>,
    #[serde(default)]
    topics: Option<Vec<Cow<'a, str>>>,
    /// A number in `hello`, a list in `subscribed`.
    #[serde(default)]
    fingers: Option<serde_json::Value>,
    #[serde(default)]
    rate_hz: Option<f64>,
    #[serde(borrow, default)]
    code: Option<Cow<'a, str>>,
    #[serde(borrow, default)]
    message: Option<Cow<'a, str>>,
}

type StreamKey = (Topic, Option<u32>);

/// Sequence and drop accounting of one (topic, finger).
#[derive(Debug, Clone, Default)]
struct StreamStats {
    last_seq: Option<u64>,
    /// Messages received inside the measured window.
    in_window: u64,
    /// Messages received since subscribing.
    total: u64,
    /// Places where seq jumped forward.
    gaps: u64,
    /// Sequence numbers skipped by those jumps.
    missing: u64,
    /// Of `missing`, those no `dropped` notice announced (lost before the
    /// hub, e.g. on the bus).
    unannounced: u64,
    dropped_notices: u64,
    dropped_count: u64,
    /// Dropped count announced and not yet seen as a gap.
    pending_dropped: u64,
    /// Messages whose seq was not above the previous one.
    backwards: u64,
}

impl StreamStats {
    fn on_seq(&mut self, seq: u64, counting: bool) {
        self.total += 1;
        if counting {
            self.in_window += 1;
        }
        match self.last_seq {
            Some(last) if seq <= last => self.backwards += 1,
            Some(last) if seq > last + 1 => {
                let skipped = seq - last - 1;
                self.gaps += 1;
                self.missing += skipped;
                let announced = skipped.min(self.pending_dropped);
                self.unannounced += skipped - announced;
                self.pending_dropped = 0;
            }
            _ => self.pending_dropped = 0,
        }
        if self.last_seq.is_none_or(|last| seq > last) {
            self.last_seq = Some(seq);
        }
    }

    fn on_dropped(&mut self, count: u64) {
        self.dropped_notices += 1;
        self.dropped_count += count;
        self.pending_dropped += count;
    }
}

/// Everything one reading client learns from its frames.
#[derive(Debug, Clone)]
struct Tracker {
    streams: BTreeMap<StreamKey, StreamStats>,
    latency: Histogram,
    negative_latency: u64,
    frames: u64,
    messages: u64,
    bytes: u64,
    bad_frames: u64,
    first_bad: Option<String>,
    server_errors: Vec<String>,
    hello: bool,
    subscribed: bool,
    /// The rate the server granted.
    granted_rate_hz: Option<f64>,
}

/// At most this many server error texts are kept per client.
const KEEP_ERRORS: usize = 5;

impl Tracker {
    fn new() -> Tracker {
        Tracker {
            streams: BTreeMap::new(),
            latency: Histogram::new(),
            negative_latency: 0,
            frames: 0,
            messages: 0,
            bytes: 0,
            bad_frames: 0,
            first_bad: None,
            server_errors: Vec::new(),
            hello: false,
            subscribed: false,
            granted_rate_hz: None,
        }
    }

    /// One text frame received at `now_unix` (s); `counting` is true inside
    /// the measured window (rates and latency count only there; sequences
    /// are followed from the first message on).
    fn on_frame(&mut self, text: &str, now_unix: f64, counting: bool) {
        self.frames += 1;
        self.bytes += text.len() as u64;
        let parsed = if text.trim_start().starts_with('[') {
            serde_json::from_str::<Vec<Wire<'_>>>(text)
        } else {
            serde_json::from_str::<Wire<'_>>(text).map(|w| vec![w])
        };
        match parsed {
            Ok(messages) => {
                for m in messages {
                    self.on_message(m, now_unix, counting);
                }
            }
            Err(e) => self.bad(format!("unparsable frame ({e}): {}", clip(text))),
        }
    }

    fn on_message(&mut self, m: Wire<'_>, now_unix: f64, counting: bool) {
        self.messages += 1;
        if let Some(op) = m.op.as_deref() {
            return self.on_op(op, &m);
        }
        let topic = m.topic.as_deref().and_then(Topic::parse);
        let (Some(topic), Some(seq), Some(t)) = (topic, m.seq, m.t) else {
            return self.bad(format!(
                "data message without a known topic, seq or t: topic {:?}",
                m.topic
            ));
        };
        self.streams
            .entry((topic, m.finger))
            .or_default()
            .on_seq(seq, counting);
        if counting {
            let us = ((now_unix - t) * 1e6).round();
            if us < 0.0 {
                self.negative_latency += 1;
            }
            self.latency.record(us.max(0.0) as u64);
        }
    }

    fn on_op(&mut self, op: &str, m: &Wire<'_>) {
        match op {
            "hello" => self.hello = true,
            "subscribed" => self.on_subscribed(m),
            "dropped" => match (m.topic.as_deref().and_then(Topic::parse), m.count) {
                (Some(topic), Some(count)) => self
                    .streams
                    .entry((topic, m.finger))
                    .or_default()
                    .on_dropped(count),
                _ => self.bad(format!(
                    "dropped notice without topic or count: {:?}",
                    m.topic
                )),
            },
            "error" => {
                if self.server_errors.len() < KEEP_ERRORS {
                    self.server_errors.push(format!(
                        "{}: {}",
                        m.code.as_deref().unwrap_or("?"),
                        m.message.as_deref().unwrap_or("")
                    ));
                }
            }
            "unsubscribed" | "ok" => {}
            other => self.bad(format!("unknown op {other:?}")),
        }
    }

    /// Every stream the subscription covers gets an entry, so one that never
    /// delivers shows up with rate 0.
    fn on_subscribed(&mut self, m: &Wire<'_>) {
        self.subscribed = true;
        self.granted_rate_hz = m.rate_hz;
        let fingers: Vec<u32> = match &m.fingers {
            Some(serde_json::Value::Array(a)) => a
                .iter()
                .filter_map(|v| v.as_u64().and_then(|f| u32::try_from(f).ok()))
                .collect(),
            _ => Vec::new(),
        };
        for topic in m.topics.iter().flatten().filter_map(|t| Topic::parse(t)) {
            if topic.per_finger() {
                for &f in &fingers {
                    self.streams.entry((topic, Some(f))).or_default();
                }
            } else {
                self.streams.entry((topic, None)).or_default();
            }
        }
    }

    fn bad(&mut self, what: String) {
        self.bad_frames += 1;
        if self.first_bad.is_none() {
            self.first_bad = Some(what);
        }
    }

    /// Messages this client lost: skipped seqs plus announced drops not
    /// already seen as a gap.
    fn lost(&self) -> u64 {
        self.streams
            .values()
            .map(|s| s.missing.max(s.dropped_count))
            .sum()
    }
}

fn clip(s: &str) -> String {
    let mut end = s.len().min(200);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    s[..end].to_string()
}

// ---------------------------------------------------------------------------
// /proc sampling
// ---------------------------------------------------------------------------

/// `VmRSS` in KiB from the text of `/proc/<pid>/status`.
fn parse_rss_kib(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// utime + stime in clock ticks from the text of `/proc/<pid>/stat` (the
/// command name may hold spaces and parentheses; fields follow the last `)`).
fn parse_cpu_ticks(stat: &str) -> Option<u64> {
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

fn clock_ticks_per_s() -> f64 {
    Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(100.0)
}

/// One reading of a process: RSS (KiB) and CPU time (ticks).
#[derive(Debug, Clone, Copy)]
struct ProcSample {
    rss_kib: u64,
    cpu_ticks: u64,
}

fn sample_proc(pid: &str) -> Result<ProcSample> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .with_context(|| format!("reading /proc/{pid}/status (has the process exited?)"))?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .with_context(|| format!("reading /proc/{pid}/stat"))?;
    match (parse_rss_kib(&status), parse_cpu_ticks(&stat)) {
        (Some(rss_kib), Some(cpu_ticks)) => Ok(ProcSample { rss_kib, cpu_ticks }),
        _ => bail!("/proc/{pid}: no VmRSS or CPU times (a zombie?)"),
    }
}

#[derive(Debug, Clone, Serialize)]
struct RssReport {
    pid: u32,
    /// Before any client connected.
    idle_kib: u64,
    /// When the window opened (every client subscribed).
    start_kib: u64,
    end_kib: u64,
    peak_kib: u64,
    /// end − start.
    growth_kib: i64,
    /// peak − start.
    peak_growth_kib: i64,
    /// (seconds into the window, KiB), one a second.
    samples: Vec<(f64, u64)>,
}

#[derive(Debug, Clone, Serialize)]
struct CpuReport {
    /// The daemon's CPU over the window, in cores.
    daemon_cores: Option<f64>,
    /// This program's CPU over the window, in cores.
    load_tool_cores: Option<f64>,
}

// ---------------------------------------------------------------------------
// Clients
// ---------------------------------------------------------------------------

/// What every client connects to and subscribes to.
#[derive(Debug, Clone)]
struct Plan {
    url: String,
    token: Option<String>,
    subscribe: String,
    clients: u32,
    stalled: u32,
    seconds: u64,
    connect_timeout: Duration,
}

const PHASE_WARMUP: u8 = 0;
const PHASE_WINDOW: u8 = 1;
const PHASE_DONE: u8 = 2;

/// Pings keep the connection alive from the client's side too.
const CLIENT_PING: Duration = Duration::from_secs(10);

/// A client's state, shared with the coordinator.
#[derive(Debug, Clone)]
struct Shared {
    phase: Arc<AtomicU8>,
    ready: mpsc::Sender<Result<(), String>>,
    stop: watch::Receiver<bool>,
}

fn subscribe_message(topics: &[Topic], fingers: Option<&[u32]>, rate_hz: Option<f64>) -> String {
    let mut m = serde_json::json!({
        "op": "subscribe",
        "id": "handd-load",
        "topics": topics.iter().map(|t| t.name()).collect::<Vec<_>>(),
    });
    if let Some(f) = fingers {
        m["fingers"] = serde_json::json!(f);
    }
    if let Some(r) = rate_hz {
        m["rate_hz"] = serde_json::json!(r);
    }
    m.to_string()
}

/// The WebSocket URL of the stream from what the user gave.
fn stream_url(given: &str) -> Result<String> {
    let (scheme, rest) = given
        .split_once("://")
        .ok_or_else(|| anyhow!("{given}: not a URL (ws://HOST:PORT/v1/stream)"))?;
    let scheme = match scheme {
        "ws" | "http" => "ws",
        "wss" | "https" => bail!("{given}: TLS is not supported; use ws:// on loopback"),
        other => bail!("{given}: unknown scheme {other:?}"),
    };
    let (host, path) = match rest.find('/') {
        Some(i) => rest.split_at(i),
        None => (rest, ""),
    };
    if host.is_empty() {
        bail!("{given}: no host");
    }
    let path = if path.is_empty() || path == "/" {
        "/v1/stream"
    } else {
        path
    };
    Ok(format!("{scheme}://{host}{path}"))
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(plan: &Plan) -> Result<Ws, String> {
    let mut req = plan
        .url
        .as_str()
        .into_client_request()
        .map_err(|e| format!("{}: {e}", plan.url))?;
    if let Some(token) = &plan.token {
        let v = HeaderValue::from_str(&format!("Bearer {token}"))
            .map_err(|_| "the token is not a valid header value".to_string())?;
        req.headers_mut().insert("authorization", v);
    }
    match tokio::time::timeout(plan.connect_timeout, tokio_tungstenite::connect_async(req)).await {
        Ok(Ok((ws, _))) => Ok(ws),
        Ok(Err(e)) => Err(format!("connecting to {}: {e}", plan.url)),
        Err(_) => Err(format!("connecting to {}: timed out", plan.url)),
    }
}

/// A reading client's result.
#[derive(Debug)]
struct ClientOutcome {
    tracker: Tracker,
    /// Why the connection ended before the run did.
    closed: Option<String>,
    connect_error: Option<String>,
}

async fn reader(plan: Arc<Plan>, shared: Shared) -> ClientOutcome {
    let mut out = ClientOutcome {
        tracker: Tracker::new(),
        closed: None,
        connect_error: None,
    };
    let ws = match connect(&plan).await {
        Ok(ws) => ws,
        Err(e) => {
            let _ = shared.ready.send(Err(e.clone())).await;
            out.connect_error = Some(e);
            return out;
        }
    };
    let (mut tx, mut rx) = ws.split();
    if let Err(e) = tx.send(Message::text(plan.subscribe.clone())).await {
        let e = format!("sending subscribe: {e}");
        let _ = shared.ready.send(Err(e.clone())).await;
        out.connect_error = Some(e);
        return out;
    }
    let mut stop = shared.stop.clone();
    let mut ping = tokio::time::interval_at(tokio::time::Instant::now() + CLIENT_PING, CLIENT_PING);
    let mut announced = false;
    loop {
        tokio::select! {
            biased;
            _ = stop.changed() => break,
            _ = ping.tick() => {
                if let Err(e) = tx.send(Message::Ping(Vec::new().into())).await {
                    out.closed = Some(format!("sending ping: {e}"));
                    break;
                }
            }
            msg = rx.next() => match msg {
                Some(Ok(Message::Text(text))) => {
                    let counting = shared.phase.load(Ordering::Relaxed) == PHASE_WINDOW;
                    out.tracker.on_frame(text.as_str(), unix_now(), counting);
                    if !announced {
                        announced = announce(&out.tracker, &shared).await;
                    }
                }
                Some(Ok(Message::Binary(_))) => out.tracker.bad("binary frame".to_string()),
                Some(Ok(Message::Close(frame))) => {
                    out.closed = Some(match frame {
                        Some(f) => format!("closed by the server: {} {}", f.code, f.reason),
                        None => "closed by the server".to_string(),
                    });
                    break;
                }
                Some(Ok(_)) => {}
                Some(Err(e)) => { out.closed = Some(format!("connection error: {e}")); break; }
                None => { out.closed = Some("connection ended".to_string()); break; }
            },
        }
    }
    if shared.phase.load(Ordering::Relaxed) == PHASE_DONE {
        let _ = tokio::time::timeout(Duration::from_secs(1), tx.send(Message::Close(None))).await;
    }
    out
}

/// Tells the coordinator once the subscription is confirmed or refused;
/// true once told.
async fn announce(tracker: &Tracker, shared: &Shared) -> bool {
    if tracker.subscribed {
        let _ = shared.ready.send(Ok(())).await;
        true
    } else if let Some(e) = tracker.server_errors.first() {
        let _ = shared
            .ready
            .send(Err(format!("subscribe refused: {e}")))
            .await;
        true
    } else {
        false
    }
}

/// A client that subscribes and then never reads: the daemon's sends to it
/// fill its socket buffers.
async fn stalled(plan: Arc<Plan>, shared: Shared) -> Option<String> {
    let mut ws = match connect(&plan).await {
        Ok(ws) => ws,
        Err(e) => {
            let _ = shared.ready.send(Err(e.clone())).await;
            return Some(e);
        }
    };
    if let Err(e) = ws.send(Message::text(plan.subscribe.clone())).await {
        let e = format!("sending subscribe: {e}");
        let _ = shared.ready.send(Err(e.clone())).await;
        return Some(e);
    }
    let _ = shared.ready.send(Ok(())).await;
    let mut stop = shared.stop.clone();
    let _ = stop.changed().await;
    drop(ws);
    None
}

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

// ---------------------------------------------------------------------------
// The run
// ---------------------------------------------------------------------------

#[derive(Debug, Clone, Serialize)]
struct StreamReport {
    topic: Topic,
    finger: Option<u32>,
    messages: u64,
    rate_hz: f64,
    gaps: u64,
    missing: u64,
    missing_unannounced: u64,
    dropped_notices: u64,
    dropped_count: u64,
    backwards: u64,
}

#[derive(Debug, Clone, Serialize)]
struct ClientReport {
    client: u32,
    error: Option<String>,
    closed_early: Option<String>,
    frames: u64,
    messages: u64,
    bytes: u64,
    messages_per_frame: Option<f64>,
    bad_frames: u64,
    first_bad: Option<String>,
    server_errors: Vec<String>,
    granted_rate_hz: Option<f64>,
    lost: u64,
    streams: Vec<StreamReport>,
    latency: LatencyReport,
}

#[derive(Debug, Clone, Serialize)]
struct StreamAggregate {
    topic: Topic,
    finger: Option<u32>,
    clients: usize,
    min_hz: f64,
    mean_hz: f64,
    max_hz: f64,
}

#[derive(Debug, Clone, Serialize)]
struct Aggregate {
    reading_clients: u32,
    stalled_clients: u32,
    failed_clients: usize,
    clients_losing: usize,
    messages: u64,
    gaps: u64,
    missing: u64,
    missing_unannounced: u64,
    dropped_notices: u64,
    dropped_count: u64,
    lost: u64,
    bad_frames: u64,
    streams: Vec<StreamAggregate>,
    latency: LatencyReport,
    /// The largest of the clients' own p99.
    worst_client_p99_ms: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
struct TargetCheck {
    target: String,
    measured: Option<f64>,
    met: bool,
}

#[derive(Debug, Clone, Serialize)]
struct Report {
    url: String,
    topics: Vec<Topic>,
    fingers: Option<Vec<u32>>,
    rate_hz: Option<f64>,
    subscribe: String,
    seconds: u64,
    window_s: f64,
    spawned: bool,
    aggregate: Aggregate,
    rss: Option<RssReport>,
    cpu: CpuReport,
    targets: Vec<TargetCheck>,
    /// A reading client lost a message.
    lost: bool,
    pass: bool,
    clients: Vec<ClientReport>,
}

fn stream_report(key: &StreamKey, s: &StreamStats, window_s: f64) -> StreamReport {
    StreamReport {
        topic: key.0,
        finger: key.1,
        messages: s.in_window,
        rate_hz: s.in_window as f64 / window_s,
        gaps: s.gaps,
        missing: s.missing,
        missing_unannounced: s.unannounced,
        dropped_notices: s.dropped_notices,
        dropped_count: s.dropped_count,
        backwards: s.backwards,
    }
}

fn client_report(client: u32, o: &ClientOutcome, window_s: f64) -> ClientReport {
    let t = &o.tracker;
    ClientReport {
        client,
        error: o.connect_error.clone(),
        closed_early: o.closed.clone(),
        frames: t.frames,
        messages: t.messages,
        bytes: t.bytes,
        messages_per_frame: (t.frames > 0).then(|| t.messages as f64 / t.frames as f64),
        bad_frames: t.bad_frames,
        first_bad: t.first_bad.clone(),
        server_errors: t.server_errors.clone(),
        granted_rate_hz: t.granted_rate_hz,
        lost: t.lost(),
        streams: t
            .streams
            .iter()
            .map(|(k, s)| stream_report(k, s, window_s))
            .collect(),
        latency: LatencyReport::of(&t.latency, t.negative_latency),
    }
}

fn aggregate(plan: &Plan, outcomes: &[ClientOutcome], clients: &[ClientReport]) -> Aggregate {
    let mut all = Histogram::new();
    let mut negative = 0;
    for o in outcomes {
        all.merge(&o.tracker.latency);
        negative += o.tracker.negative_latency;
    }
    let mut rates: BTreeMap<StreamKey, Vec<f64>> = BTreeMap::new();
    for s in clients.iter().flat_map(|c| &c.streams) {
        rates
            .entry((s.topic, s.finger))
            .or_default()
            .push(s.rate_hz);
    }
    let streams = rates
        .into_iter()
        .map(|((topic, finger), r)| StreamAggregate {
            topic,
            finger,
            clients: r.len(),
            min_hz: r.iter().copied().fold(f64::INFINITY, f64::min),
            mean_hz: r.iter().sum::<f64>() / r.len() as f64,
            max_hz: r.iter().copied().fold(0.0, f64::max),
        })
        .collect();
    let sum = |f: fn(&StreamReport) -> u64| -> u64 {
        clients.iter().flat_map(|c| &c.streams).map(f).sum()
    };
    Aggregate {
        reading_clients: plan.clients,
        stalled_clients: plan.stalled,
        failed_clients: clients
            .iter()
            .filter(|c| c.error.is_some() || c.closed_early.is_some())
            .count(),
        clients_losing: clients.iter().filter(|c| c.lost > 0).count(),
        messages: clients.iter().map(|c| c.messages).sum(),
        gaps: sum(|s| s.gaps),
        missing: sum(|s| s.missing),
        missing_unannounced: sum(|s| s.missing_unannounced),
        dropped_notices: sum(|s| s.dropped_notices),
        dropped_count: sum(|s| s.dropped_count),
        lost: clients.iter().map(|c| c.lost).sum(),
        bad_frames: clients.iter().map(|c| c.bad_frames).sum(),
        streams,
        latency: LatencyReport::of(&all, negative),
        worst_client_p99_ms: clients
            .iter()
            .filter_map(|c| c.latency.p99_ms)
            .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v)))),
    }
}

/// Samples of the daemon's process during the run.
#[derive(Debug)]
struct ProcTrack {
    pid: u32,
    pid_text: String,
    idle: ProcSample,
    start: Option<ProcSample>,
    samples: Vec<(f64, ProcSample)>,
    self_start: Option<u64>,
    self_end: Option<u64>,
}

impl ProcTrack {
    fn new(pid: u32) -> Result<ProcTrack> {
        let pid_text = pid.to_string();
        Ok(ProcTrack {
            pid,
            idle: sample_proc(&pid_text)?,
            pid_text,
            start: None,
            samples: Vec::new(),
            self_start: None,
            self_end: None,
        })
    }

    fn sample(&mut self, at_s: f64) -> Result<()> {
        let s = sample_proc(&self.pid_text)?;
        if self.start.is_none() {
            self.start = Some(s);
            self.self_start = sample_proc("self").ok().map(|s| s.cpu_ticks);
        }
        self.samples.push((at_s, s));
        Ok(())
    }

    fn rss(&self) -> Option<RssReport> {
        let start = self.start?;
        let end = self.samples.last()?.1;
        let peak = self.samples.iter().map(|s| s.1.rss_kib).max()?;
        Some(RssReport {
            pid: self.pid,
            idle_kib: self.idle.rss_kib,
            start_kib: start.rss_kib,
            end_kib: end.rss_kib,
            peak_kib: peak,
            growth_kib: end.rss_kib as i64 - start.rss_kib as i64,
            peak_growth_kib: peak as i64 - start.rss_kib as i64,
            samples: self.samples.iter().map(|(t, s)| (*t, s.rss_kib)).collect(),
        })
    }

    fn cpu(&self, window_s: f64, tck: f64) -> CpuReport {
        let cores = |a: u64, b: u64| (b.saturating_sub(a)) as f64 / tck / window_s;
        CpuReport {
            daemon_cores: self
                .start
                .zip(self.samples.last())
                .map(|(a, b)| cores(a.cpu_ticks, b.1.cpu_ticks)),
            load_tool_cores: self.self_start.zip(self.self_end).map(|(a, b)| cores(a, b)),
        }
    }
}

/// Connects every client, waits until all have subscribed, measures for
/// `plan.seconds`, stops them and gathers what they saw.
async fn drive(
    plan: Plan,
    pid: Option<u32>,
) -> Result<(Vec<ClientOutcome>, f64, Option<ProcTrack>)> {
    let plan = Arc::new(plan);
    let mut track = pid.map(ProcTrack::new).transpose()?;
    let phase = Arc::new(AtomicU8::new(PHASE_WARMUP));
    let (stop_tx, stop_rx) = watch::channel(false);
    let (ready_tx, mut ready_rx) = mpsc::channel(64);
    let shared = Shared {
        phase: phase.clone(),
        ready: ready_tx,
        stop: stop_rx,
    };
    let readers: Vec<_> = (0..plan.clients)
        .map(|_| tokio::spawn(reader(plan.clone(), shared.clone())))
        .collect();
    let deadline = tokio::time::Instant::now() + plan.connect_timeout;
    wait_ready(&mut ready_rx, plan.clients, deadline, "reading").await?;
    let stalled_tasks: Vec<_> = (0..plan.stalled)
        .map(|_| tokio::spawn(stalled(plan.clone(), shared.clone())))
        .collect();
    wait_ready(&mut ready_rx, plan.stalled, deadline, "stalled").await?;

    phase.store(PHASE_WINDOW, Ordering::Relaxed);
    let t0 = Instant::now();
    if let Some(t) = track.as_mut() {
        t.sample(0.0)?;
    }
    let window = Duration::from_secs(plan.seconds);
    let mut tick = tokio::time::interval_at(
        tokio::time::Instant::from_std(t0) + Duration::from_secs(1),
        Duration::from_secs(1),
    );
    while t0.elapsed() < window {
        let next = tokio::time::Instant::from_std(t0 + window);
        tokio::select! {
            _ = tick.tick() => {}
            _ = tokio::time::sleep_until(next) => {}
        }
        if let Some(t) = track.as_mut() {
            t.sample(t0.elapsed().as_secs_f64())?;
        }
    }
    phase.store(PHASE_DONE, Ordering::Relaxed);
    let window_s = t0.elapsed().as_secs_f64();
    if let Some(t) = track.as_mut() {
        t.self_end = sample_proc("self").ok().map(|s| s.cpu_ticks);
    }
    let _ = stop_tx.send(true);
    let mut outcomes = Vec::with_capacity(readers.len());
    for h in readers {
        outcomes.push(h.await.context("a client task failed")?);
    }
    for h in stalled_tasks {
        let _ = h.await;
    }
    Ok((outcomes, window_s, track))
}

async fn wait_ready(
    rx: &mut mpsc::Receiver<Result<(), String>>,
    n: u32,
    deadline: tokio::time::Instant,
    what: &str,
) -> Result<()> {
    for got in 0..n {
        match tokio::time::timeout_at(deadline, rx.recv()).await {
            Ok(Some(Ok(()))) => {}
            Ok(Some(Err(e))) => bail!("a {what} client failed: {e}"),
            Ok(None) => bail!("the {what} clients ended before subscribing"),
            Err(_) => bail!("{got} of {n} {what} clients subscribed within the connect timeout"),
        }
    }
    Ok(())
}

fn check_targets(cli: &Cli, r: &Report) -> Vec<TargetCheck> {
    let mut out = Vec::new();
    if let Some(max) = cli.max_p99_ms {
        let p99 = r.aggregate.latency.p99_ms;
        out.push(TargetCheck {
            target: format!("p99 latency <= {max} ms"),
            measured: p99,
            met: p99.is_some_and(|v| v <= max),
        });
    }
    if let Some(min) = cli.min_rate_hz {
        let worst = r
            .clients
            .iter()
            .flat_map(|c| &c.streams)
            .filter(|s| s.topic.per_finger())
            .map(|s| s.rate_hz)
            .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.min(v))));
        out.push(TargetCheck {
            target: format!("every per-finger stream >= {min} Hz"),
            measured: worst,
            met: worst.is_some_and(|v| v >= min),
        });
    }
    if let Some(max) = cli.max_rss_growth_mib {
        let growth = r.rss.as_ref().map(|s| s.growth_kib as f64 / 1024.0);
        out.push(TargetCheck {
            target: format!("RSS growth <= {max} MiB"),
            measured: growth,
            met: growth.is_some_and(|v| v <= max),
        });
    }
    out
}

fn build_report(
    cli: &Cli,
    plan: &Plan,
    outcomes: &[ClientOutcome],
    window_s: f64,
    track: Option<&ProcTrack>,
) -> Report {
    let clients: Vec<ClientReport> = outcomes
        .iter()
        .zip(0..)
        .map(|(o, i)| client_report(i, o, window_s))
        .collect();
    let aggregate = aggregate(plan, outcomes, &clients);
    let mut report = Report {
        url: plan.url.clone(),
        topics: cli.topics.clone(),
        fingers: cli.fingers.clone(),
        rate_hz: cli.rate_hz,
        subscribe: plan.subscribe.clone(),
        seconds: plan.seconds,
        window_s,
        spawned: cli.spawn,
        rss: track.and_then(ProcTrack::rss),
        cpu: track.map_or(
            CpuReport {
                daemon_cores: None,
                load_tool_cores: None,
            },
            |t| t.cpu(window_s, clock_ticks_per_s()),
        ),
        lost: aggregate.lost > 0,
        aggregate,
        targets: Vec::new(),
        pass: false,
        clients,
    };
    report.targets = check_targets(cli, &report);
    report.pass = !report.lost
        && report.aggregate.failed_clients == 0
        && report.aggregate.bad_frames == 0
        && report.clients.iter().all(|c| c.server_errors.is_empty())
        && report.targets.iter().all(|t| t.met);
    report
}

// ---------------------------------------------------------------------------
// Output
// ---------------------------------------------------------------------------

fn ms(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.3}"))
}

fn stream_name(topic: Topic, finger: Option<u32>) -> String {
    match finger {
        Some(f) => format!("{}/{f}", topic.name()),
        None => topic.name().to_string(),
    }
}

fn print_summary(r: &Report) {
    let a = &r.aggregate;
    println!(
        "handd-load: {} reading + {} stalled clients on {}, {:.1} s window",
        a.reading_clients, a.stalled_clients, r.url, r.window_s
    );
    println!("subscribe: {}", r.subscribe);
    println!(
        "client   msgs  msg/frame  min Hz/stream  gaps  missing  dropped  p50 ms  p99 ms  max ms  note"
    );
    for c in &r.clients {
        let min_hz = c
            .streams
            .iter()
            .filter(|s| s.topic.per_finger())
            .map(|s| s.rate_hz)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.min(v))));
        let note = c
            .error
            .clone()
            .or_else(|| c.closed_early.clone())
            .or_else(|| c.server_errors.first().cloned())
            .or_else(|| c.first_bad.clone())
            .unwrap_or_default();
        println!(
            "{:>6} {:>6} {:>10} {:>14} {:>5} {:>8} {:>8} {:>7} {:>7} {:>7}  {}",
            c.client,
            c.messages,
            c.messages_per_frame
                .map_or("-".into(), |v| format!("{v:.2}")),
            min_hz.map_or("-".into(), |v| format!("{v:.1}")),
            c.streams.iter().map(|s| s.gaps).sum::<u64>(),
            c.streams.iter().map(|s| s.missing).sum::<u64>(),
            c.streams.iter().map(|s| s.dropped_count).sum::<u64>(),
            ms(c.latency.p50_ms),
            ms(c.latency.p99_ms),
            ms(c.latency.max_ms),
            note
        );
    }
    println!(
        "rate per stream over {} clients (Hz): min / mean / max",
        a.reading_clients
    );
    for s in &a.streams {
        println!(
            "  {:<12} {:>8.1} {:>8.1} {:>8.1}",
            stream_name(s.topic, s.finger),
            s.min_hz,
            s.mean_hz,
            s.max_hz
        );
    }
    let l = &a.latency;
    println!(
        "latency, {} messages: p50 {} ms, p90 {} ms, p99 {} ms, p99.9 {} ms, max {} ms (worst client p99 {} ms; {} negative)",
        l.n,
        ms(l.p50_ms),
        ms(l.p90_ms),
        ms(l.p99_ms),
        ms(l.p999_ms),
        ms(l.max_ms),
        ms(a.worst_client_p99_ms),
        l.negative
    );
    println!(
        "lost: {} messages in {} clients ({} gaps, {} missing of which {} unannounced, {} dropped in {} notices)",
        a.lost,
        a.clients_losing,
        a.gaps,
        a.missing,
        a.missing_unannounced,
        a.dropped_count,
        a.dropped_notices
    );
    print_proc(r);
    for t in &r.targets {
        println!(
            "target {}: {} {}",
            t.target,
            t.measured.map_or("-".into(), |v| format!("{v:.3}")),
            if t.met { "met" } else { "MISSED" }
        );
    }
    println!("{}", if r.pass { "PASS" } else { "FAIL" });
}

fn print_proc(r: &Report) {
    let mib = |k: u64| k as f64 / 1024.0;
    if let Some(s) = &r.rss {
        println!(
            "daemon RSS (pid {}): idle {:.1} MiB, window start {:.1} MiB, end {:.1} MiB, peak {:.1} MiB; growth {:+.1} MiB (peak {:+.1} MiB)",
            s.pid,
            mib(s.idle_kib),
            mib(s.start_kib),
            mib(s.end_kib),
            mib(s.peak_kib),
            s.growth_kib as f64 / 1024.0,
            s.peak_growth_kib as f64 / 1024.0
        );
        let every = (s.samples.len() / 12).max(1);
        let series: Vec<String> = s
            .samples
            .iter()
            .step_by(every)
            .map(|(t, k)| format!("{t:.0}s {:.1}", mib(*k)))
            .collect();
        println!("RSS over time (MiB): {}", series.join(", "));
    }
    if let (Some(d), Some(l)) = (r.cpu.daemon_cores, r.cpu.load_tool_cores) {
        println!("CPU over the window: daemon {d:.2} cores, handd-load {l:.2} cores");
    }
}

// ---------------------------------------------------------------------------
// main
// ---------------------------------------------------------------------------

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(report) => {
            if cli.json {
                match serde_json::to_string_pretty(&report) {
                    Ok(s) => println!("{s}"),
                    Err(e) => {
                        eprintln!("handd-load: {e}");
                        return ExitCode::from(2);
                    }
                }
            } else {
                print_summary(&report);
            }
            if report.pass {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("handd-load: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn plan(cli: &Cli, url: String) -> Result<Plan> {
    if let Some(r) = cli.rate_hz
        && !(r.is_finite() && r > 0.0)
    {
        bail!("--rate-hz must be a positive number, got {r}");
    }
    if cli.topics.is_empty() {
        bail!("--topics needs at least one topic");
    }
    Ok(Plan {
        url,
        token: cli.token.clone(),
        subscribe: subscribe_message(&cli.topics, cli.fingers.as_deref(), cli.rate_hz),
        clients: cli.clients,
        stalled: cli.stalled,
        seconds: cli.seconds,
        connect_timeout: Duration::from_secs(cli.connect_timeout_s),
    })
}

fn run(cli: &Cli) -> Result<Report> {
    let mut daemon = match cli.spawn {
        true => {
            let path = cli.handd.clone().unwrap_or_else(default_handd);
            // Room for the run's stream sessions from this one address
            // (beyond the daemon's default caps, which a load test may
            // exceed on purpose), and the HTTP connections around them.
            let cap = (cli.clients + cli.stalled) as usize + 16;
            let cap = cap.max(256);
            let (sessions, connections) = (cap.to_string(), (cap + 256).to_string());
            let mut extra = vec![
                "--max-sessions",
                &sessions,
                "--max-sessions-per-address",
                &sessions,
                "--max-connections",
                &connections,
                "--max-connections-per-address",
                &connections,
            ];
            if let Some(t) = cli.token.as_deref() {
                extra.extend(["--token", t]);
            }
            Some(SpawnedDaemon::start(&path, &extra, DaemonLog::File)?)
        }
        false => None,
    };
    let url = stream_url(
        daemon
            .as_ref()
            .map_or(cli.url.as_str(), |d| d.base.as_str()),
    )?;
    let plan = plan(cli, url)?;
    let pid = daemon.as_ref().map(SpawnedDaemon::pid).or(cli.pid);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    let result = rt.block_on(async {
        tokio::select! {
            r = drive(plan.clone(), pid) => r,
            _ = tokio::signal::ctrl_c() => Err(anyhow!("interrupted")),
        }
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    let died = daemon.as_mut().is_some_and(|d| !d.alive());
    if died && let Some(d) = &daemon {
        bail!(
            "the daemon exited during the run; its log:\n{}",
            d.log_tail()
        );
    }
    if let Some(d) = daemon.as_mut() {
        d.stop();
    }
    let (outcomes, window_s, track) = result?;
    Ok(build_report(
        cli,
        &plan,
        &outcomes,
        window_s,
        track.as_ref(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hist(values: impl IntoIterator<Item = u64>) -> Histogram {
        let mut h = Histogram::new();
        for v in values {
            h.record(v);
        }
        h
    }

    #[test]
    fn percentiles_of_1_to_100_us_are_exact() {
        let h = hist(1..=100);
        // Nearest rank: the p-th percentile of 1..=100 is p itself.
        assert_eq!(h.percentile(50.0), Some(50));
        assert_eq!(h.percentile(90.0), Some(90));
        assert_eq!(h.percentile(99.0), Some(99));
        assert_eq!(h.percentile(100.0), Some(100));
        assert_eq!(h.percentile(0.5), Some(1));
        assert_eq!(h.mean(), Some(50.5));
        let r = LatencyReport::of(&h, 0);
        assert_eq!(r.p99_ms, Some(0.099));
        assert_eq!(r.max_ms, Some(0.1));
        assert_eq!(r.min_ms, Some(0.001));
    }

    #[test]
    fn percentile_rank_boundary_between_two_values() {
        // 1000 messages at 5 ms and 10 at 100 ms: ranks 1..=1000 are 5 ms,
        // so p99 (rank ⌈0.99·1010⌉ = 1000) is 5 ms and p99.1 (rank 1001) is
        // 100 ms. Above 128 µs a bucket is at most 1/64 of its value wide.
        let h = hist(std::iter::repeat_n(5000, 1000).chain(std::iter::repeat_n(100_000, 10)));
        let near = |got: Option<u64>, want: f64| {
            let got = got.expect("a value") as f64;
            assert!((got - want).abs() <= want / 64.0, "{got} vs {want}");
        };
        near(h.percentile(50.0), 5000.0);
        near(h.percentile(99.0), 5000.0);
        near(h.percentile(99.1), 100_000.0);
        assert_eq!(h.percentile(100.0), Some(100_000));
        assert_eq!(h.n, 1010);
        assert_eq!(h.mean(), Some((5_000_000.0 + 1_000_000.0) / 1010.0));
    }

    #[test]
    fn every_value_lands_in_a_bucket_that_holds_it() {
        let mut values = vec![0, 1, 127, 128, 129, 255, 256, 1000, 4095, 4096, 123_456_789];
        for e in 7..41 {
            values.extend([(1u64 << e) - 1, 1 << e, (1 << e) + 1]);
        }
        for v in values {
            let (lo, width) = Histogram::bucket(Histogram::index(v));
            assert!(lo <= v && v < lo + width, "{v} outside {lo}+{width}");
            assert!(
                width == 1 || width as f64 <= v as f64 / 64.0,
                "{v}: width {width}"
            );
        }
        // Beyond 2^41 µs everything shares the last bucket; max stays exact.
        let h = hist([1 << 50]);
        assert_eq!(h.percentile(100.0), Some(1 << 50));
        assert_eq!(Histogram::index(1 << 50), h.counts.len() - 1);
    }

    #[test]
    fn merged_histograms_equal_one_histogram_of_everything() {
        let mut a = hist([3, 300, 30_000]);
        let b = hist([7, 700, 70_000, 7_000_000]);
        a.merge(&b);
        let all = hist([3, 300, 30_000, 7, 700, 70_000, 7_000_000]);
        assert_eq!(a.counts, all.counts);
        assert_eq!((a.n, a.min, a.max, a.sum), (7, 3, 7_000_000, 7_101_010));
        assert_eq!(Histogram::new().percentile(50.0), None);
    }

    fn joints(finger: u32, seq: u64, t: f64) -> String {
        format!(
            r#"{{"topic":"joints","finger":{finger},"seq":{seq},"t":{t},"data":{{"finger":{finger},"sync":7,"joints":[[0.1,-0.2,3e-4],[0,0,0]]}}}}"#
        )
    }

    fn batch(messages: &[String]) -> String {
        format!("[{}]", messages.join(","))
    }

    #[test]
    fn batches_and_single_messages_follow_seq_per_finger() {
        let mut tr = Tracker::new();
        tr.on_frame(
            &batch(&[joints(0, 10, 1.0), joints(1, 10, 1.0)]),
            1.001,
            true,
        );
        tr.on_frame(
            &batch(&[joints(0, 11, 1.0), joints(1, 11, 1.0)]),
            1.001,
            true,
        );
        // Finger 0 skips 12 and 13.
        tr.on_frame(&joints(0, 14, 1.0), 1.001, true);
        tr.on_frame(&joints(1, 12, 1.0), 1.001, true);
        let f0 = &tr.streams[&(Topic::Joints, Some(0))];
        let f1 = &tr.streams[&(Topic::Joints, Some(1))];
        assert_eq!(
            (f0.in_window, f0.gaps, f0.missing, f0.unannounced),
            (3, 1, 2, 2)
        );
        assert_eq!((f1.in_window, f1.gaps, f1.missing), (3, 0, 0));
        assert_eq!((tr.frames, tr.messages, tr.bad_frames), (4, 6, 0));
        assert_eq!(tr.lost(), 2);
        assert_eq!(tr.latency.n, 6);
    }

    #[test]
    fn a_dropped_notice_announces_the_gap_after_it() {
        let mut tr = Tracker::new();
        tr.on_frame(&joints(2, 1, 5.0), 5.0, true);
        tr.on_frame(
            &format!(
                r#"[{{"op":"dropped","topic":"joints","finger":2,"count":3}},{}]"#,
                joints(2, 5, 5.0)
            ),
            5.0,
            true,
        );
        tr.on_frame(&joints(2, 6, 5.0), 5.0, true);
        let s = &tr.streams[&(Topic::Joints, Some(2))];
        assert_eq!((s.gaps, s.missing, s.unannounced), (1, 3, 0));
        assert_eq!((s.dropped_notices, s.dropped_count), (1, 3));
        assert_eq!(tr.lost(), 3);
        // Status has no finger.
        tr.on_frame(r#"{"op":"dropped","topic":"status","count":2}"#, 5.0, true);
        assert_eq!(tr.streams[&(Topic::Status, None)].dropped_count, 2);
        assert_eq!(tr.lost(), 5);
    }

    #[test]
    fn latency_is_receipt_minus_sample_time() {
        let mut tr = Tracker::new();
        tr.on_frame(&joints(0, 1, 1000.0), 1000.0025, true);
        tr.on_frame(&joints(0, 2, 1000.0), 1000.0001, true);
        // A sample time after the receipt counts as 0 and is reported.
        tr.on_frame(&joints(0, 3, 1000.5), 1000.0, true);
        assert_eq!(tr.latency.max, 2500);
        assert_eq!(tr.latency.min, 0);
        assert_eq!(tr.latency.percentile(50.0), Some(100));
        assert_eq!(tr.negative_latency, 1);
    }

    #[test]
    fn outside_the_window_only_seq_is_followed() {
        let mut tr = Tracker::new();
        tr.on_frame(&joints(0, 5, 1.0), 2.0, false);
        tr.on_frame(&joints(0, 7, 1.0), 2.0, true);
        let s = &tr.streams[&(Topic::Joints, Some(0))];
        assert_eq!((s.total, s.in_window, s.missing), (2, 1, 1));
        assert_eq!(tr.latency.n, 1);
        // A repeated or older seq is counted, not a gap.
        tr.on_frame(&joints(0, 6, 1.0), 2.0, true);
        let s = &tr.streams[&(Topic::Joints, Some(0))];
        assert_eq!((s.backwards, s.gaps, s.last_seq), (1, 1, Some(7)));
    }

    #[test]
    fn subscribed_lists_the_streams_to_expect() {
        let mut tr = Tracker::new();
        tr.on_frame(
            r#"{"op":"hello","version":"0.1.0","topics":["estimate","joints","raw","status","job"],"fingers":4,"rate_hz":1000}"#,
            0.0,
            false,
        );
        tr.on_frame(
            r#"{"op":"subscribed","id":"handd-load","topics":["joints","status"],"fingers":[0,2],"rate_hz":100.0}"#,
            0.0,
            false,
        );
        assert!(tr.hello && tr.subscribed);
        assert_eq!(tr.granted_rate_hz, Some(100.0));
        let keys: Vec<_> = tr.streams.keys().copied().collect();
        assert_eq!(
            keys,
            [
                (Topic::Joints, Some(0)),
                (Topic::Joints, Some(2)),
                (Topic::Status, None)
            ]
        );
        assert_eq!(tr.bad_frames, 0);
    }

    #[test]
    fn bad_frames_and_server_errors_are_kept() {
        let mut tr = Tracker::new();
        tr.on_frame("not json", 0.0, true);
        tr.on_frame(r#"{"topic":"weather","seq":1,"t":1}"#, 0.0, true);
        tr.on_frame(r#"{"topic":"joints","finger":0,"t":1}"#, 0.0, true);
        tr.on_frame(r#"{"op":"mystery"}"#, 0.0, true);
        tr.on_frame(
            r#"{"op":"error","request":"subscribe","code":"invalid_request","message":"finger 9 does not exist"}"#,
            0.0,
            true,
        );
        assert_eq!(tr.bad_frames, 4);
        assert!(
            tr.first_bad
                .as_deref()
                .is_some_and(|s| s.contains("unparsable"))
        );
        assert_eq!(
            tr.server_errors,
            ["invalid_request: finger 9 does not exist"]
        );
        assert!(tr.streams.is_empty());
    }

    #[test]
    fn proc_status_and_stat_parse() {
        let status =
            "Name:\thandd\nVmPeak:\t  200000 kB\nVmRSS:\t   12345 kB\nRssAnon:\t 8000 kB\n";
        assert_eq!(parse_rss_kib(status), Some(12345));
        assert_eq!(parse_rss_kib("Name:\tx\n"), None);
        // Fields 14 and 15 (utime, stime); the name holds spaces and ')'.
        let stat = "4242 (my (odd) name) S 1 4242 4242 0 -1 4194560 100 0 0 0 250 75 0 0 20 0 9 0";
        assert_eq!(parse_cpu_ticks(stat), Some(325));
        assert_eq!(parse_cpu_ticks("4242 (x) S 1"), None);
    }

    #[test]
    fn urls_become_stream_urls() {
        let ok = |given: &str, want: &str| assert_eq!(stream_url(given).expect(given), want);
        ok("http://127.0.0.1:7400", "ws://127.0.0.1:7400/v1/stream");
        ok("ws://127.0.0.1:7400/", "ws://127.0.0.1:7400/v1/stream");
        ok(
            "ws://[::1]:9/v1/stream?token=x",
            "ws://[::1]:9/v1/stream?token=x",
        );
        for bad in ["127.0.0.1:7400", "https://h/v1/stream", "ftp://h", "ws://"] {
            assert!(stream_url(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_subscribe_message_carries_only_what_was_asked() {
        let m: serde_json::Value =
            serde_json::from_str(&subscribe_message(&[Topic::Joints], None, None)).expect("json");
        assert_eq!(
            m,
            serde_json::json!({"op":"subscribe","id":"handd-load","topics":["joints"]})
        );
        let m: serde_json::Value = serde_json::from_str(&subscribe_message(
            &[Topic::Estimate, Topic::Status],
            Some(&[1, 3]),
            Some(250.0),
        ))
        .expect("json");
        assert_eq!(m["topics"], serde_json::json!(["estimate", "status"]));
        assert_eq!(m["fingers"], serde_json::json!([1, 3]));
        assert_eq!(m["rate_hz"], serde_json::json!(250.0));
    }

    /// A stand-in for the daemon's `/v1/stream`: hello, subscribed, then
    /// 4-finger batches at 1 kHz with finger 1 losing seq 300 silently and
    /// finger 2 losing 400–401 behind a `dropped` notice.
    async fn fake_stream(listener: tokio::net::TcpListener) {
        loop {
            let Ok((tcp, _)) = listener.accept().await else {
                return;
            };
            tokio::spawn(async move {
                let Ok(mut ws) = tokio_tungstenite::accept_async(tcp).await else {
                    return;
                };
                let hello = r#"{"op":"hello","version":"0.1.0","topics":["estimate","joints","raw","status","job"],"fingers":4,"rate_hz":1000}"#;
                if ws.send(Message::text(hello)).await.is_err() {
                    return;
                }
                let Some(Ok(Message::Text(sub))) = ws.next().await else {
                    return;
                };
                let sub: serde_json::Value = serde_json::from_str(sub.as_str()).unwrap_or_default();
                assert_eq!(sub["topics"], serde_json::json!(["joints"]));
                let ack = r#"{"op":"subscribed","id":"handd-load","topics":["joints"],"fingers":[0,1,2,3],"rate_hz":1000.0}"#;
                if ws.send(Message::text(ack)).await.is_err() {
                    return;
                }
                let mut tick = tokio::time::interval(Duration::from_millis(1));
                for seq in 0..30_000u64 {
                    tick.tick().await;
                    let mut msgs = Vec::new();
                    for f in 0..4 {
                        if (f == 1 && seq == 300) || (f == 2 && (seq == 400 || seq == 401)) {
                            continue;
                        }
                        if f == 2 && seq == 402 {
                            msgs.push(
                                r#"{"op":"dropped","topic":"joints","finger":2,"count":2}"#
                                    .to_string(),
                            );
                        }
                        msgs.push(joints(f, seq, unix_now()));
                    }
                    if ws.send(Message::text(batch(&msgs))).await.is_err() {
                        return;
                    }
                }
            });
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn clients_against_a_stand_in_stream() {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let addr = listener.local_addr().expect("addr");
        let server = tokio::spawn(fake_stream(listener));
        let plan = Plan {
            url: stream_url(&format!("http://{addr}")).expect("url"),
            token: Some("a-token-of-sixteen-chars".into()),
            subscribe: subscribe_message(&[Topic::Joints], None, None),
            clients: 3,
            stalled: 2,
            seconds: 1,
            connect_timeout: Duration::from_secs(5),
        };
        let run = tokio::time::timeout(Duration::from_secs(20), drive(plan.clone(), None));
        let (outcomes, window_s, track) = run.await.expect("bounded").expect("run");
        server.abort();
        assert!(track.is_none());
        assert!((1.0..1.5).contains(&window_s), "{window_s}");
        assert_eq!(outcomes.len(), 3);
        for o in &outcomes {
            assert!(o.connect_error.is_none() && o.closed.is_none(), "{o:?}");
            let t = &o.tracker;
            assert!(t.hello && t.subscribed && t.bad_frames == 0, "{t:?}");
            assert_eq!(t.streams.len(), 4);
            // The window opens once every client has subscribed, so the
            // losses (0.3–0.4 s after subscribing) may fall before it; seq
            // is followed from the first message anyway.
            let f1 = &t.streams[&(Topic::Joints, Some(1))];
            let f2 = &t.streams[&(Topic::Joints, Some(2))];
            assert_eq!((f1.missing, f1.unannounced, f1.dropped_count), (1, 1, 0));
            assert_eq!((f2.missing, f2.unannounced, f2.dropped_count), (2, 0, 2));
            assert_eq!(t.lost(), 3);
            for s in t.streams.values() {
                // 1 kHz nominally; a loaded test machine ticks slower.
                assert!(s.in_window > 200, "{s:?}");
            }
            assert!(t.latency.n > 800);
        }
        let clients: Vec<_> = outcomes
            .iter()
            .zip(0..)
            .map(|(o, i)| client_report(i, o, window_s))
            .collect();
        let agg = aggregate(&plan, &outcomes, &clients);
        assert_eq!(
            (agg.lost, agg.clients_losing, agg.failed_clients),
            (9, 3, 0)
        );
        assert_eq!((agg.missing_unannounced, agg.dropped_notices), (3, 3));
        assert_eq!(agg.streams.len(), 4);
        assert_eq!(
            agg.latency.n,
            clients.iter().map(|c| c.latency.n).sum::<u64>()
        );
    }

    #[tokio::test]
    async fn a_refused_connection_is_an_error_not_a_hang() {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let addr = listener.local_addr().expect("addr");
        drop(listener);
        let plan = Plan {
            url: format!("ws://{addr}/v1/stream"),
            token: None,
            subscribe: subscribe_message(&[Topic::Joints], None, None),
            clients: 2,
            stalled: 0,
            seconds: 1,
            connect_timeout: Duration::from_secs(3),
        };
        let r = tokio::time::timeout(Duration::from_secs(10), drive(plan, None))
            .await
            .expect("bounded");
        let e = r.expect_err("an error").to_string();
        assert!(e.contains("connecting to"), "{e}");
    }
}
