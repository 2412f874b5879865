//! Hostile and broken clients against the real daemon (a child process):
//! half-open requests, connections and stream sessions beyond the caps (per
//! daemon and per client address), stalled bodies, idle keep-alives and
//! WebSockets that never subscribe. Each test configures short timeouts or
//! small caps on the command line and watches the daemon from outside: its
//! answers on plain sockets, its `/metrics`, and its descriptors and memory
//! in `/proc`.
//!
//! Clients use distinct loopback source addresses (127.0.0.1, .2, .3: all
//! of 127/8 is loopback on Linux) to stand for distinct hosts.

mod common;

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use common::{Daemon, TempDir};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpSocket, TcpStream};
use tokio::time::Instant;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

const HOST_A: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 1);
const HOST_B: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 2);
const HOST_C: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 3);

/// A request line and one header, and then nothing.
const HALF_OPEN: &[u8] = b"GET /v1/hand HTTP/1.1\r\nHost: 127.0.0.1\r\n";

type Ws = tokio_tungstenite::WebSocketStream<TcpStream>;

fn start(tag: &str, args: &[&str]) -> (TempDir, Daemon, SocketAddr) {
    let dir = TempDir::new(tag);
    let d = Daemon::start(&dir.0, args);
    let addr = d
        .base
        .trim_start_matches("http://")
        .parse()
        .expect("the daemon's address");
    (dir, d, addr)
}

/// A connection to `to` from the loopback address `from`.
async fn connect_from(from: Ipv4Addr, to: SocketAddr) -> TcpStream {
    let s = TcpSocket::new_v4().expect("a socket");
    s.bind(SocketAddr::from((from, 0))).expect("bind");
    s.connect(to).await.expect("connect")
}

/// An answer read off a plain socket.
#[derive(Debug)]
struct Answer {
    status: u16,
    head: String,
    body: String,
}

impl Answer {
    fn header(&self, name: &str) -> Option<&str> {
        self.head.lines().find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.trim().eq_ignore_ascii_case(name).then(|| v.trim())
        })
    }

    fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or(Value::Null)
    }
}

fn parse_answer(raw: &[u8]) -> Option<Answer> {
    let text = String::from_utf8_lossy(raw);
    let (head, body) = text.split_once("\r\n\r\n")?;
    let status = head.split(' ').nth(1)?.parse().ok()?;
    Some(Answer {
        status,
        head: head.to_string(),
        body: body.to_string(),
    })
}

/// Sends `request` and reads until the daemon closes (within 5 s): the
/// answer, or `None` if it closed without one.
async fn exchange(s: &mut TcpStream, request: &[u8]) -> Option<Answer> {
    if s.write_all(request).await.is_err() {
        return None;
    }
    let mut raw = Vec::new();
    let read = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut raw)).await;
    assert!(
        read.is_ok(),
        "the daemon neither answered nor closed in 5 s"
    );
    parse_answer(&raw)
}

fn get(path: &str) -> Vec<u8> {
    format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").into_bytes()
}

/// `GET path` on a fresh connection from `from`.
async fn get_from(from: Ipv4Addr, to: SocketAddr, path: &str) -> Answer {
    let mut s = connect_from(from, to).await;
    exchange(&mut s, &get(path))
        .await
        .unwrap_or_else(|| panic!("GET {path}: closed without an answer"))
}

/// `/metrics`, parsed into (sample with labels, value).
async fn metrics(to: SocketAddr) -> Vec<(String, f64)> {
    let a = get_from(HOST_A, to, "/metrics").await;
    assert_eq!(a.status, 200, "{a:?}");
    a.body
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let (k, v) = l.rsplit_once(' ')?;
            Some((k.to_string(), v.parse().ok()?))
        })
        .collect()
}

/// Waits (10 s at most) until the daemon holds `held` connections besides
/// the one asking (from `HOST_C`, which no test holds connections from).
async fn settle(to: SocketAddr, held: usize) {
    let until = tokio::time::Instant::now() + Duration::from_secs(10);
    loop {
        let a = get_from(HOST_C, to, "/metrics").await;
        let open = a
            .body
            .lines()
            .find_map(|l| l.strip_prefix("handd_http_connections "))
            .and_then(|v| v.trim().parse::<f64>().ok());
        if open.is_some_and(|n| n <= (held + 1) as f64) {
            return;
        }
        assert!(
            tokio::time::Instant::now() < until,
            "the daemon still holds {open:?} connections, not {held} and the asking one"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn metric(all: &[(String, f64)], name: &str) -> f64 {
    all.iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| panic!("no metric {name}"))
}

/// Open descriptors of process `pid`.
fn fds(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .expect("/proc/PID/fd")
        .count()
}

/// Resident memory of process `pid`, KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("/proc/PID/status");
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS")
}

/// Raises this process's soft open-file limit to at least `n`.
fn ensure_open_files(n: u64) {
    use nix::sys::resource::{Resource, getrlimit, setrlimit};
    let (soft, hard) = getrlimit(Resource::RLIMIT_NOFILE).expect("getrlimit");
    if soft < n {
        assert!(
            hard >= n,
            "the hard open-file limit {hard} is below the {n} this test needs"
        );
        setrlimit(Resource::RLIMIT_NOFILE, n, hard).expect("setrlimit");
    }
}

/// How a held connection ended, seen by the client.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Held {
    /// Closed by the daemon without an answer, this long after it began.
    Closed(Duration),
    /// The daemon sent something.
    Answered,
    /// Still open at the end of the wait.
    Open,
}

/// Waits until `until` for the daemon to close `s`, which began at `began`.
async fn watch_close(s: &mut TcpStream, began: Instant, until: Instant) -> Held {
    let mut buf = [0u8; 256];
    match tokio::time::timeout_at(until, s.read(&mut buf)).await {
        Ok(Ok(0) | Err(_)) => Held::Closed(began.elapsed()),
        Ok(Ok(_)) => Held::Answered,
        Err(_) => Held::Open,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn half_open_requests_are_closed_by_the_header_timeout() {
    const N: usize = 900;
    let header = Duration::from_secs(2);
    ensure_open_files(N as u64 + 1024);
    let (_dir, d, to) = start(
        "limits-half-open",
        &[
            "--header-timeout-s",
            "2",
            "--max-connections",
            "2000",
            "--max-connections-per-address",
            "2000",
        ],
    );
    let pid = d.child.id();
    let fds_before = fds(pid);
    let stop = Arc::new(AtomicBool::new(false));
    // A health probe on a fresh connection every 50 ms, throughout.
    let probe = {
        let stop = stop.clone();
        tokio::spawn(async move {
            let (mut worst, mut n) = (Duration::ZERO, 0);
            while !stop.load(Ordering::Relaxed) {
                let t = Instant::now();
                let a = get_from(HOST_A, to, "/v1/health").await;
                assert_eq!(a.status, 200, "{a:?}");
                worst = worst.max(t.elapsed());
                n += 1;
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            (worst, n)
        })
    };
    // A normal client with a kept-alive connection, throughout.
    let normal = {
        let stop = stop.clone();
        let url = d.url("/v1/hand");
        tokio::spawn(async move {
            let c = reqwest::Client::new();
            let mut ok = 0;
            while !stop.load(Ordering::Relaxed) {
                let r = c.get(&url).send().await.expect("GET /v1/hand");
                assert_eq!(r.status(), 200);
                ok += 1;
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            ok
        })
    };
    let mut held = tokio::task::JoinSet::new();
    for _ in 0..N {
        held.spawn(async move {
            // The daemon cannot have accepted it before `began`; it can
            // have it from `connected` on.
            let began = Instant::now();
            let mut s = connect_from(HOST_A, to).await;
            let connected = Instant::now();
            s.write_all(HALF_OPEN).await.expect("the half request");
            let h = watch_close(&mut s, began, connected + header + Duration::from_secs(1)).await;
            (h, connected - began)
        });
    }
    let (outcomes, connecting): (Vec<Held>, Vec<Duration>) =
        held.join_all().await.into_iter().unzip();
    stop.store(true, Ordering::Relaxed);
    eprintln!(
        "slowest connect {:?}; closes {:?}",
        connecting.iter().max(),
        {
            let mut c: Vec<_> = outcomes
                .iter()
                .filter_map(|o| match o {
                    Held::Closed(e) => Some(e.as_millis()),
                    _ => None,
                })
                .collect();
            c.sort();
            (
                c.first().copied(),
                c.get(c.len() / 2).copied(),
                c.last().copied(),
            )
        }
    );
    let (worst, probes) = probe.await.expect("the probe");
    let normal_ok = normal.await.expect("the normal client");

    let in_time = outcomes
        .iter()
        .filter(|o| matches!(o, Held::Closed(_)))
        .count();
    let early: Vec<_> = outcomes
        .iter()
        .filter(|o| matches!(o, Held::Closed(e) if *e < header))
        .collect();
    assert!(
        in_time * 100 >= N * 99,
        "{in_time} of {N} closed within the header timeout + 1 s ({} answered, {} open)",
        outcomes.iter().filter(|o| **o == Held::Answered).count(),
        outcomes.iter().filter(|o| **o == Held::Open).count(),
    );
    assert!(
        early.is_empty(),
        "closed before the header timeout: {early:?}"
    );
    assert!(probes >= 20, "only {probes} health probes ran");
    assert!(
        worst < Duration::from_millis(100),
        "GET /v1/health took {worst:?} at worst"
    );
    assert!(
        normal_ok >= 10,
        "the normal client made {normal_ok} requests"
    );
    // After: the normal client works, and the descriptors are given back.
    let a = get_from(HOST_A, to, "/v1/hand").await;
    assert_eq!(a.status, 200, "{a:?}");
    let m = metrics(to).await;
    let closed = metric(&m, "handd_http_timeouts_total{phase=\"header\"}");
    assert!(
        closed >= in_time as f64,
        "header timeouts counted: {closed}"
    );
    let deadline = Instant::now() + Duration::from_secs(2);
    while fds(pid) > fds_before + 4 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(
        fds(pid) <= fds_before + 4,
        "descriptors: {} before, {} after",
        fds_before,
        fds(pid)
    );
}

/// Holds `n` half-open connections from `from`, once the daemon has had
/// them (it answers a probe after them).
async fn hold(n: usize, from: Ipv4Addr, to: SocketAddr) -> Vec<TcpStream> {
    let mut held = Vec::with_capacity(n);
    for _ in 0..n {
        let mut s = connect_from(from, to).await;
        s.write_all(HALF_OPEN).await.expect("the half request");
        held.push(s);
    }
    // Accepts are in order: once a later connection is answered, the
    // daemon holds all of these.
    tokio::time::sleep(Duration::from_millis(200)).await;
    held
}

fn assert_refused(a: &Answer, code: &str, says: &str) {
    assert_eq!(a.status, 503, "{a:?}");
    assert_eq!(a.header("retry-after"), Some("5"), "{a:?}");
    let v = a.json();
    assert_eq!(v["error"]["code"], code, "{a:?}");
    let message = v["error"]["message"].as_str().unwrap_or_default();
    assert!(message.contains(says), "{message:?} should say {says:?}");
}

/// What a flood connection got.
#[derive(Debug, PartialEq)]
enum Flood {
    Refused,
    ClosedUnanswered,
    Other(u16),
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_beyond_the_cap_get_503_and_service_returns() {
    const CAP: usize = 50;
    const BEYOND: usize = 10;
    const FLOOD: usize = 600;
    ensure_open_files((CAP + FLOOD) as u64 + 1024);
    let (_dir, d, to) = start(
        "limits-cap",
        &[
            "--max-connections",
            "50",
            "--max-connections-per-address",
            "50",
            "--header-timeout-s",
            "60",
        ],
    );
    let pid = d.child.id();
    // Settled: the first scrape and request done.
    let _ = metrics(to).await;
    let (fds_before, rss_before) = (fds(pid), rss_kib(pid));
    let held = hold(CAP, HOST_A, to).await;
    for _ in 0..BEYOND {
        let a = get_from(HOST_A, to, "/v1/health").await;
        assert_refused(&a, "too_many_connections", "50 connections");
    }
    // A flood beyond the cap and the refusals under way at once.
    let stop = Arc::new(AtomicBool::new(false));
    let sampler = {
        let stop = stop.clone();
        tokio::spawn(async move {
            let (mut most_fds, mut most_rss) = (0, 0);
            while !stop.load(Ordering::Relaxed) {
                most_fds = most_fds.max(fds(pid));
                most_rss = most_rss.max(rss_kib(pid));
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            (most_fds, most_rss)
        })
    };
    let mut flood = tokio::task::JoinSet::new();
    for _ in 0..FLOOD {
        flood.spawn(async move {
            let mut s = connect_from(HOST_A, to).await;
            match exchange(&mut s, &get("/v1/health")).await {
                None => Flood::ClosedUnanswered,
                Some(a) if a.status == 503 => Flood::Refused,
                Some(a) => Flood::Other(a.status),
            }
        });
    }
    let got = flood.join_all().await;
    stop.store(true, Ordering::Relaxed);
    let (most_fds, most_rss) = sampler.await.expect("the sampler");
    let refused = got.iter().filter(|g| **g == Flood::Refused).count();
    let other: Vec<_> = got
        .iter()
        .filter(|g| matches!(g, Flood::Other(_)))
        .collect();
    assert!(other.is_empty(), "answered beyond the cap: {other:?}");
    assert!(refused > 0, "no flood connection got its 503");
    // The cap, the refusals under way and a few of the daemon's own.
    let bound = fds_before + CAP + 64 + 8;
    assert!(
        most_fds <= bound,
        "descriptors rose to {most_fds} (from {fds_before}; bound {bound})"
    );
    assert!(
        most_rss < rss_before + 16 * 1024,
        "RSS rose from {rss_before} KiB to {most_rss} KiB"
    );
    // The held connections go: service returns.
    drop(held);
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        let a = get_from(HOST_A, to, "/v1/health").await;
        if a.status == 200 {
            break;
        }
        assert!(Instant::now() < deadline, "still refused: {a:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let m = metrics(to).await;
    let counted = metric(&m, "handd_http_connections_refused_total{reason=\"limit\"}")
        + metric(
            &m,
            "handd_http_connections_refused_total{reason=\"overload\"}",
        );
    assert!(
        counted >= (BEYOND + FLOOD) as f64,
        "refusals counted: {counted} (made at least {})",
        BEYOND + FLOOD
    );
    assert!(metric(&m, "handd_http_connections_refused_total{reason=\"limit\"}") >= BEYOND as f64);
    assert!(metric(&m, "handd_http_connections") <= 2.0, "{m:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_address_cannot_take_every_connection() {
    let (_dir, _d, to) = start(
        "limits-per-address",
        &[
            "--max-connections",
            "40",
            "--max-connections-per-address",
            "10",
            "--header-timeout-s",
            "60",
        ],
    );
    settle(to, 0).await;
    let held_a = hold(10, HOST_A, to).await;
    let a = get_from(HOST_A, to, "/v1/health").await;
    assert_refused(&a, "too_many_connections", "this address");
    // Another host is served.
    assert_eq!(get_from(HOST_B, to, "/v1/health").await.status, 200);
    // That connection's slot is given back when the daemon has closed it,
    // which a loaded machine may do after the next connections arrive.
    settle(to, 10).await;
    let _held_b = hold(10, HOST_B, to).await;
    assert_refused(
        &get_from(HOST_B, to, "/v1/health").await,
        "too_many_connections",
        "this address",
    );
    assert_eq!(get_from(HOST_C, to, "/v1/health").await.status, 200);
    // The first host's connections go: it is served again.
    drop(held_a);
    settle(to, 10).await;
    assert_eq!(get_from(HOST_A, to, "/v1/health").await.status, 200);
    let m = metrics(to).await;
    assert_eq!(
        metric(
            &m,
            "handd_http_connections_refused_total{reason=\"address_limit\"}"
        ),
        2.0
    );
}

/// A WebSocket to `path` from `from`, with the Foxglove subprotocol when
/// `foxglove`.
async fn ws_from(
    from: Ipv4Addr,
    to: SocketAddr,
    path: &str,
    foxglove: bool,
) -> Result<Ws, tokio_tungstenite::tungstenite::Error> {
    let tcp = connect_from(from, to).await;
    let mut req = format!("ws://{to}{path}")
        .into_client_request()
        .expect("a request");
    if foxglove {
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            "foxglove.websocket.v1".parse().expect("a header value"),
        );
    }
    tokio_tungstenite::client_async(req, tcp)
        .await
        .map(|(ws, _)| ws)
}

/// An SSE session from `from`: the socket, once its 200 head has come.
async fn sse_from(from: Ipv4Addr, to: SocketAddr) -> Result<TcpStream, Answer> {
    let mut s = connect_from(from, to).await;
    s.write_all(
        b"GET /v1/estimates/stream?rate_hz=10 HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n",
    )
        .await
        .expect("the request");
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    while !raw.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = tokio::time::timeout(Duration::from_secs(5), s.read(&mut buf))
            .await
            .expect("a head within 5 s")
            .expect("read");
        assert!(n > 0, "closed before the head");
        raw.extend_from_slice(&buf[..n]);
    }
    if raw.starts_with(b"HTTP/1.1 200") {
        return Ok(s);
    }
    // A refusal: the rest of its body.
    let _ = tokio::time::timeout(Duration::from_secs(2), s.read_to_end(&mut raw)).await;
    Err(parse_answer(&raw).expect("an answer"))
}

/// The 503 a refused WebSocket got.
fn ws_refusal(r: Result<Ws, tokio_tungstenite::tungstenite::Error>) -> Answer {
    match r {
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => Answer {
            status: resp.status().as_u16(),
            head: resp
                .headers()
                .iter()
                .map(|(k, v)| format!("{k}: {}\r\n", v.to_str().unwrap_or("")))
                .collect(),
            body: String::from_utf8_lossy(resp.body().as_deref().unwrap_or_default()).into(),
        },
        Err(e) => panic!("refused otherwise: {e}"),
        Ok(_) => panic!("a WebSocket beyond the cap was accepted"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stream_sessions_are_capped_per_daemon_and_per_address() {
    let (_dir, _d, to) = start(
        "limits-sessions",
        &["--max-sessions", "3", "--max-sessions-per-address", "2"],
    );
    let stream_a = ws_from(HOST_A, to, "/v1/stream", false)
        .await
        .expect("the first session");
    let _sse_a = sse_from(HOST_A, to).await.expect("the second session");
    // A third from the same address: refused, whichever endpoint.
    let a = ws_refusal(ws_from(HOST_A, to, "/foxglove", true).await);
    assert_refused(&a, "too_many_sessions", "this address");
    let a = sse_from(HOST_A, to).await.expect_err("refused");
    assert_refused(&a, "too_many_sessions", "this address");
    // Another address takes the last slot; then the daemon is full.
    let _fox_b = ws_from(HOST_B, to, "/foxglove", true)
        .await
        .expect("the third session");
    let a = ws_refusal(ws_from(HOST_C, to, "/v1/stream", false).await);
    assert_refused(&a, "too_many_sessions", "3 stream sessions");
    // Plain requests are still served.
    assert_eq!(get_from(HOST_C, to, "/v1/hand").await.status, 200);
    let m = metrics(to).await;
    for e in ["stream", "sse", "foxglove"] {
        assert_eq!(
            metric(&m, &format!("handd_api_sessions{{endpoint=\"{e}\"}}")),
            1.0,
            "{e}"
        );
    }
    assert_eq!(
        metric(
            &m,
            "handd_api_sessions_refused_total{reason=\"address_limit\"}"
        ),
        2.0
    );
    assert_eq!(
        metric(&m, "handd_api_sessions_refused_total{reason=\"limit\"}"),
        1.0
    );
    // A session ends: its slot is free again.
    drop(stream_a);
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        match ws_from(HOST_C, to, "/v1/stream", false).await {
            Ok(_) => break,
            Err(e) => assert!(Instant::now() < deadline, "still refused: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Reads until the server closes the WebSocket, at most until
/// `since + within`: the close code and how long after `since`.
async fn close_of(ws: &mut Ws, since: Instant, within: Duration) -> Option<(u16, Duration)> {
    let t0 = since;
    loop {
        let m = tokio::time::timeout_at(t0 + within, ws.next()).await.ok()?;
        match m {
            Some(Ok(Message::Close(Some(f)))) => return Some((u16::from(f.code), t0.elapsed())),
            Some(Ok(Message::Close(None))) | None | Some(Err(_)) => return Some((0, t0.elapsed())),
            Some(Ok(_)) => {}
        }
    }
}

async fn text(ws: &mut Ws) -> Value {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(5), ws.next())
            .await
            .expect("a frame within 5 s")
            .expect("open")
            .expect("no error");
        if let Message::Text(t) = m {
            return serde_json::from_str(t.as_str()).expect("JSON");
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn websockets_that_never_subscribe_or_never_finish_their_handshake_are_closed() {
    let (_dir, _d, to) = start(
        "limits-unsubscribed",
        &["--subscribe-timeout-s", "1", "--header-timeout-s", "1"],
    );
    let opened = Instant::now();
    let mut idle = ws_from(HOST_A, to, "/v1/stream", false)
        .await
        .expect("a session");
    let opened_fox = Instant::now();
    let mut idle_fox = ws_from(HOST_A, to, "/foxglove", true)
        .await
        .expect("a Foxglove session");
    let mut busy = ws_from(HOST_A, to, "/v1/stream", false)
        .await
        .expect("a session");
    assert_eq!(text(&mut busy).await["op"], "hello");
    busy.send(Message::Text(
        json!({"op": "subscribe", "topics": ["status"]})
            .to_string()
            .into(),
    ))
    .await
    .expect("subscribe");
    let mut busy_fox = ws_from(HOST_A, to, "/foxglove", true)
        .await
        .expect("a Foxglove session");
    assert_eq!(text(&mut busy_fox).await["op"], "serverInfo");
    let advertise = text(&mut busy_fox).await;
    let channel = advertise["channels"][0]["id"].clone();
    busy_fox
        .send(Message::Text(
            json!({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channel}]})
                .to_string()
                .into(),
        ))
        .await
        .expect("subscribe");
    // A WebSocket upgrade whose head never ends.
    let connected = Instant::now();
    let mut handshake = connect_from(HOST_A, to).await;
    handshake
        .write_all(b"GET /v1/stream HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n")
        .await
        .expect("half a handshake");

    for (what, ws, since) in [
        ("stream", &mut idle, opened),
        ("foxglove", &mut idle_fox, opened_fox),
    ] {
        let (code, after) = close_of(ws, since, Duration::from_secs(3))
            .await
            .unwrap_or_else(|| panic!("{what}: still open after 3 s"));
        assert_eq!(code, 1008, "{what}");
        assert!(
            after >= Duration::from_millis(800) && after < Duration::from_millis(2500),
            "{what}: closed after {after:?}"
        );
    }
    let h = watch_close(
        &mut handshake,
        connected,
        connected + Duration::from_secs(2),
    )
    .await;
    assert!(
        matches!(h, Held::Closed(e) if e >= Duration::from_millis(900)),
        "the unfinished handshake: {h:?}"
    );
    // The subscribed sessions stay (2.5 s, well past the timeout).
    for (what, ws) in [("stream", &mut busy), ("foxglove", &mut busy_fox)] {
        assert_eq!(
            close_of(ws, Instant::now(), Duration::from_millis(2500)).await,
            None,
            "{what} with a subscription was closed"
        );
    }
    let m = metrics(to).await;
    assert_eq!(
        metric(&m, "handd_api_sessions_unsubscribed_closed_total"),
        2.0
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_body_is_answered_408() {
    let (_dir, _d, to) = start("limits-body", &["--body-timeout-s", "1"]);
    let mut s = connect_from(HOST_A, to).await;
    s.write_all(
        b"POST /v1/compute/force HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n\
          Content-Length: 100\r\nConnection: close\r\n\r\n{\"finger\":",
    )
    .await
    .expect("the head and part of the body");
    let t0 = Instant::now();
    let mut raw = Vec::new();
    tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut raw))
        .await
        .expect("an answer within 5 s")
        .expect("read");
    let after = t0.elapsed();
    let a = parse_answer(&raw).expect("an answer");
    assert_eq!(a.status, 408, "{a:?}");
    assert_eq!(a.json()["error"]["code"], "body_timeout", "{a:?}");
    assert!(
        after >= Duration::from_millis(900) && after < Duration::from_secs(3),
        "answered after {after:?}"
    );
    let m = metrics(to).await;
    assert_eq!(metric(&m, "handd_http_timeouts_total{phase=\"body\"}"), 1.0);
}

/// Reads one answer with a `Content-Length` off a kept-alive connection.
async fn read_one(s: &mut TcpStream) -> Answer {
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        if let Some(a) = parse_answer(&raw) {
            let len: usize = a
                .header("content-length")
                .and_then(|l| l.parse().ok())
                .expect("a content length");
            if a.body.len() >= len {
                return a;
            }
        }
        let n = tokio::time::timeout(Duration::from_secs(5), s.read(&mut buf))
            .await
            .expect("an answer within 5 s")
            .expect("read");
        assert!(n > 0, "closed before the answer");
        raw.extend_from_slice(&buf[..n]);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kept_alive_connections_close_when_idle_and_later_heads_are_timed_too() {
    let (_dir, _d, to) = start(
        "limits-keep-alive",
        &["--idle-timeout-s", "1", "--header-timeout-s", "2"],
    );
    let request = b"GET /v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
    // Idle after an answer: closed after the idle timeout.
    let mut s = connect_from(HOST_A, to).await;
    s.write_all(request).await.expect("a request");
    assert_eq!(read_one(&mut s).await.status, 200);
    let answered = Instant::now();
    let h = watch_close(&mut s, answered, answered + Duration::from_secs(3)).await;
    assert!(
        matches!(h, Held::Closed(e) if e >= Duration::from_millis(900) && e < Duration::from_millis(1800)),
        "idle: {h:?}"
    );
    // Used within the idle timeout: served.
    let mut s = connect_from(HOST_A, to).await;
    for _ in 0..3 {
        s.write_all(request).await.expect("a request");
        assert_eq!(read_one(&mut s).await.status, 200);
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    // A second request's head that never ends: the header timeout from
    // its first byte, not the idle timeout.
    s.write_all(HALF_OPEN).await.expect("half a request");
    let began = Instant::now();
    let h = watch_close(&mut s, began, began + Duration::from_secs(4)).await;
    assert!(
        matches!(h, Held::Closed(e) if e >= Duration::from_millis(1900) && e < Duration::from_millis(3000)),
        "a slow second head: {h:?}"
    );
    let m = metrics(to).await;
    assert_eq!(metric(&m, "handd_http_timeouts_total{phase=\"idle\"}"), 1.0);
    assert_eq!(
        metric(&m, "handd_http_timeouts_total{phase=\"header\"}"),
        1.0
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn upgrades_and_redirects_are_counted_in_their_status_class() {
    let (_dir, _d, to) = start("limits-classes", &[]);
    let before = metrics(to).await;
    let class = |m: &[(String, f64)], c: &str| {
        metric(m, &format!("handd_http_responses_total{{class=\"{c}\"}}"))
    };
    // One WebSocket upgrade (101), one redirect (303), one 404.
    let ws = ws_from(HOST_A, to, "/v1/stream", false)
        .await
        .expect("a session");
    let docs = get_from(HOST_A, to, "/docs").await;
    assert_eq!(docs.status, 303, "{docs:?}");
    assert_eq!(get_from(HOST_A, to, "/nowhere").await.status, 404);
    drop(ws);
    let after = metrics(to).await;
    // The first scrape itself is a 2xx the second one counts.
    let want = [
        ("1xx", 1.0),
        ("2xx", 1.0),
        ("3xx", 1.0),
        ("4xx", 1.0),
        ("5xx", 0.0),
    ];
    for (c, n) in want {
        assert_eq!(class(&after, c) - class(&before, c), n, "{c}");
    }
}
