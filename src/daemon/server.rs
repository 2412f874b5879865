//! The HTTP server: the accept loop and each connection's life, with the
//! timeouts and caps that keep clients which never finish (or never stop)
//! from holding the daemon's file descriptors.
//!
//! | what | limit | then |
//! |---|---|---|
//! | a request head, from the accept or the request's first byte | `header_timeout` | the connection is closed |
//! | a kept-alive connection between requests | `idle_timeout` | the connection is closed |
//! | a pause in a request body being read | `body_timeout` | 408 `body_timeout` |
//! | open connections, per daemon and per address | `max_connections*` | 503 with `Retry-After`, connection closed |
//! | refusals under way at once | [`REFUSALS_AT_ONCE`] | closed at once, unanswered |
//!
//! A refused connection does not reach hyper: a small task reads at most
//! [`REFUSAL_HEAD_BYTES`] of its request for at most [`REFUSAL_TIME`],
//! answers the 503 and closes, so the descriptors held never exceed
//! `max_connections + REFUSALS_AT_ONCE` plus the daemon's own. Every
//! connection has `TCP_NODELAY` (streams write many small frames, which
//! Nagle's algorithm held back for the client's delayed ACK, up to 40 ms).
//!
//! On stop the listener closes, idle connections close at once, and busy
//! ones get [`SHUTDOWN_GRACE`] to finish their request.

use std::convert::Infallible;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex, PoisonError};
use std::task::{Context, Poll, ready};
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::extract::ConnectInfo;
use hyper::body::{Bytes, Frame, Incoming, SizeHint};
use hyper_util::rt::TokioIo;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Notify, OwnedSemaphorePermit, Semaphore};
use tokio::time::{Instant, Sleep};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tower::ServiceExt;

use crate::api::error::BodyTimedOut;
use crate::config::NetLimits;
use crate::state::limits::{ConnectionSlot, Limits, Peer, RETRY_AFTER_S};
use crate::state::metrics::{Refused, Timeout};

/// Refused connections answered at once; beyond, they are closed unanswered.
pub const REFUSALS_AT_ONCE: usize = 64;
/// Most of a refused request read before the 503, bytes.
pub const REFUSAL_HEAD_BYTES: usize = 16 * 1024;
/// Longest a refused connection is kept: reading its head, then writing.
pub const REFUSAL_TIME: Duration = Duration::from_secs(1);
/// Longest a busy connection may take to finish once the daemon stops.
pub const SHUTDOWN_GRACE: Duration = Duration::from_secs(10);
/// Descriptors the daemon needs beside its connections (store, recordings,
/// bus, runtime).
const OWN_DESCRIPTORS: u64 = 256;

/// Serves `app` on `listener` under `limits` until `until` resolves.
pub async fn run(
    listener: TcpListener,
    app: Router,
    limits: Arc<Limits>,
    until: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    raise_open_file_limit(&limits.net);
    let connections = TaskTracker::new();
    let stop = CancellationToken::new();
    let refusals = Arc::new(Semaphore::new(REFUSALS_AT_ONCE));
    tokio::pin!(until);
    loop {
        let (tcp, peer) = tokio::select! {
            () = &mut until => break,
            r = listener.accept() => match r {
                Ok(c) => c,
                Err(e) => {
                    accept_failed(&e).await;
                    continue;
                }
            },
        };
        if let Err(e) = tcp.set_nodelay(true) {
            tracing::debug!(error = %e, "TCP_NODELAY not set");
        }
        match limits.connection(peer.ip()) {
            Ok(slot) => {
                let c = Connection {
                    app: app.clone(),
                    limits: limits.clone(),
                    peer,
                    slot,
                };
                connections.spawn(c.serve(tcp, stop.clone()));
            }
            Err(why) => match refusals.clone().try_acquire_owned() {
                Ok(permit) => {
                    connections.spawn(refuse(tcp, why, limits.net, permit));
                }
                Err(_) => {
                    limits.metrics().connection_refused(Refused::Overload);
                    drop(tcp);
                }
            },
        }
    }
    drop(listener);
    stop.cancel();
    connections.close();
    if tokio::time::timeout(SHUTDOWN_GRACE, connections.wait())
        .await
        .is_err()
    {
        tracing::warn!(
            open = connections.len(),
            "connections still busy after the stop's grace period; closed"
        );
    }
    Ok(())
}

/// After a failed accept: descriptors or memory run out (wait a little for
/// some to close), or the client went away before its accept (go on).
async fn accept_failed(e: &std::io::Error) {
    use std::io::ErrorKind;
    match e.kind() {
        ErrorKind::ConnectionAborted | ErrorKind::ConnectionReset | ErrorKind::Interrupted => {}
        _ => {
            tracing::warn!(error = %e, "accepting a connection failed; pausing 100 ms");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
}

/// Raises the soft open-file limit to what the caps need, if the hard
/// limit allows; says so if it does not.
fn raise_open_file_limit(net: &NetLimits) {
    use nix::sys::resource::{Resource, getrlimit, setrlimit};
    let needed = (net.max_connections + REFUSALS_AT_ONCE) as u64 + OWN_DESCRIPTORS;
    let Ok((soft, hard)) = getrlimit(Resource::RLIMIT_NOFILE) else {
        return;
    };
    if soft >= needed {
        return;
    }
    let want = needed.min(hard);
    if want > soft
        && let Err(e) = setrlimit(Resource::RLIMIT_NOFILE, want, hard)
    {
        tracing::warn!(error = %e, "the open-file limit could not be raised");
    }
    if hard < needed {
        tracing::warn!(
            limit = hard,
            needed,
            "the open-file limit is below what max-connections needs; connections may fail \
             before the cap"
        );
    }
}

/// One accepted connection within the caps.
struct Connection {
    app: Router,
    limits: Arc<Limits>,
    peer: SocketAddr,
    slot: ConnectionSlot,
}

impl Connection {
    async fn serve(self, tcp: TcpStream, stop: CancellationToken) {
        let net = self.limits.net;
        let watch = Arc::new(Watch::new(Instant::now()));
        let io = TokioIo::new(Watched {
            tcp,
            watch: watch.clone(),
        });
        let peer = Peer {
            addr: self.peer,
            connection: Arc::new(self.slot),
        };
        let (app, limits, w) = (self.app, self.limits.clone(), watch.clone());
        let service = hyper::service::service_fn(move |req: hyper::Request<Incoming>| {
            let busy = Busy::start(&w);
            let limits = limits.clone();
            let mut req = req.map(|b| Body::new(TimedBody::new(b, net.body_timeout, limits)));
            req.extensions_mut().insert(ConnectInfo(peer.addr));
            req.extensions_mut().insert(peer.clone());
            let app = app.clone();
            async move {
                let r = app.oneshot(req).await.unwrap_or_else(|e| match e {});
                Ok::<_, Infallible>(r.map(|body| Body::new(Tracked { body, _busy: busy })))
            }
        });
        let conn = hyper::server::conn::http1::Builder::new()
            .serve_connection(io, service)
            .with_upgrades();
        tokio::pin!(conn);
        let mut stopping = false;
        loop {
            let deadline = watch.deadline(&net);
            let far = Instant::now() + Duration::from_secs(3600);
            tokio::select! {
                r = conn.as_mut() => {
                    if let Err(e) = r {
                        tracing::debug!(error = %e, peer = %self.peer, "connection ended");
                    }
                    return;
                }
                () = watch.changed.notified() => {}
                () = tokio::time::sleep_until(deadline.unwrap_or(far)), if deadline.is_some() => {
                    if let Some(what) = watch.expired(Instant::now(), &net) {
                        self.limits.metrics().timed_out(what);
                        return;
                    }
                }
                () = stop.cancelled(), if !stopping => {
                    stopping = true;
                    conn.as_mut().graceful_shutdown();
                }
            }
        }
    }
}

/// Where a connection is between requests.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// A request head is arriving (or, first, may arrive) since then.
    Head(Instant),
    /// Kept alive, nothing of the next request yet, since then.
    Idle(Instant),
    /// This many requests being answered.
    Busy(usize),
}

/// A connection's [`Phase`], moved by its reads and its requests.
#[derive(Debug)]
struct Watch {
    phase: Mutex<Phase>,
    /// Told when a deadline appears or moves earlier.
    changed: Notify,
}

impl Watch {
    fn new(accepted: Instant) -> Watch {
        Watch {
            phase: Mutex::new(Phase::Head(accepted)),
            changed: Notify::new(),
        }
    }

    fn with<T>(&self, f: impl FnOnce(&mut Phase) -> T) -> T {
        f(&mut self.phase.lock().unwrap_or_else(PoisonError::into_inner))
    }

    /// Bytes arrived: the next request's head has begun.
    fn read(&self) {
        let began = self.with(|p| match *p {
            Phase::Idle(_) => {
                *p = Phase::Head(Instant::now());
                true
            }
            _ => false,
        });
        if began {
            self.changed.notify_one();
        }
    }

    fn deadline(&self, net: &NetLimits) -> Option<Instant> {
        match self.with(|p| *p) {
            Phase::Head(t) => Some(t + net.header_timeout),
            Phase::Idle(t) => Some(t + net.idle_timeout),
            Phase::Busy(_) => None,
        }
    }

    /// The timeout that has run out at `now`, if any.
    fn expired(&self, now: Instant, net: &NetLimits) -> Option<Timeout> {
        match self.with(|p| *p) {
            Phase::Head(t) if now >= t + net.header_timeout => Some(Timeout::Header),
            Phase::Idle(t) if now >= t + net.idle_timeout => Some(Timeout::Idle),
            _ => None,
        }
    }
}

/// A request being answered, from its complete head to the end of its
/// response body.
#[derive(Debug)]
struct Busy(Arc<Watch>);

impl Busy {
    fn start(w: &Arc<Watch>) -> Busy {
        w.with(|p| {
            *p = match *p {
                Phase::Busy(n) => Phase::Busy(n + 1),
                _ => Phase::Busy(1),
            }
        });
        Busy(w.clone())
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.0.with(|p| {
            *p = match *p {
                Phase::Busy(n) if n > 1 => Phase::Busy(n - 1),
                _ => Phase::Idle(Instant::now()),
            }
        });
        self.0.changed.notify_one();
    }
}

/// The socket, telling its [`Watch`] when bytes arrive.
#[derive(Debug)]
struct Watched {
    tcp: TcpStream,
    watch: Arc<Watch>,
}

impl AsyncRead for Watched {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        ready!(Pin::new(&mut self.tcp).poll_read(cx, buf))?;
        if buf.filled().len() > before {
            self.watch.read();
        }
        Poll::Ready(Ok(()))
    }
}

impl AsyncWrite for Watched {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.tcp).poll_write(cx, buf)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.tcp).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.tcp.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.tcp).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.tcp).poll_shutdown(cx)
    }
}

/// A request body that fails with [`BodyTimedOut`] when, while it is
/// read, no data comes for its timeout.
struct TimedBody {
    inner: Incoming,
    timeout: Duration,
    sleep: Option<Pin<Box<Sleep>>>,
    armed: bool,
    limits: Arc<Limits>,
}

impl TimedBody {
    fn new(inner: Incoming, timeout: Duration, limits: Arc<Limits>) -> TimedBody {
        TimedBody {
            inner,
            timeout,
            sleep: None,
            armed: false,
            limits,
        }
    }
}

impl hyper::body::Body for TimedBody {
    type Data = Bytes;
    type Error = axum::BoxError;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, Self::Error>>> {
        let this = self.get_mut();
        if let Poll::Ready(r) = Pin::new(&mut this.inner).poll_frame(cx) {
            this.armed = false;
            return Poll::Ready(r.map(|f| f.map_err(Into::into)));
        }
        let deadline = Instant::now() + this.timeout;
        let sleep = this
            .sleep
            .get_or_insert_with(|| Box::pin(tokio::time::sleep_until(deadline)));
        if !this.armed {
            sleep.as_mut().reset(deadline);
            this.armed = true;
        }
        if sleep.as_mut().poll(cx).is_ready() {
            this.limits.metrics().timed_out(Timeout::Body);
            return Poll::Ready(Some(Err(Box::new(BodyTimedOut(this.timeout)))));
        }
        Poll::Pending
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// A response body that keeps its request [`Busy`] until it is sent.
struct Tracked {
    body: Body,
    _busy: Busy,
}

impl hyper::body::Body for Tracked {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, Self::Error>>> {
        Pin::new(&mut self.get_mut().body).poll_frame(cx)
    }

    fn is_end_stream(&self) -> bool {
        self.body.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.body.size_hint()
    }
}

/// Answers a connection over a cap with 503 and closes it, within
/// [`REFUSAL_TIME`] for the head and as long again for the answer.
async fn refuse(mut tcp: TcpStream, why: Refused, net: NetLimits, _permit: OwnedSemaphorePermit) {
    let head = async {
        let mut buf = [0u8; 1024];
        let (mut state, mut total) = (0u8, 0usize);
        loop {
            let n = tcp.read(&mut buf).await?;
            if n == 0 {
                return Ok::<bool, std::io::Error>(false);
            }
            total += n;
            if head_ends(&mut state, &buf[..n]) || total >= REFUSAL_HEAD_BYTES {
                return Ok(true);
            }
        }
    };
    // A client that never finishes its head still gets the answer.
    if let Ok(Ok(false) | Err(_)) = tokio::time::timeout(REFUSAL_TIME, head).await {
        return;
    }
    let answer = refusal_response(why, &net);
    let _ = tokio::time::timeout(REFUSAL_TIME, async {
        tcp.write_all(answer.as_bytes()).await?;
        tcp.shutdown().await?;
        // Wait for the client's close, so that nothing unread makes the
        // kernel reset the connection before the answer is read.
        let mut sink = [0u8; 256];
        while tcp.read(&mut sink).await? > 0 {}
        Ok::<(), std::io::Error>(())
    })
    .await;
}

/// Feeds `bytes` to a search for the blank line that ends a request head
/// (`state` is how much of `\r\n\r\n` was matched); true once found.
fn head_ends(state: &mut u8, bytes: &[u8]) -> bool {
    for &b in bytes {
        *state = match (*state, b) {
            (0 | 2, b'\r') => *state + 1,
            (1 | 3, b'\n') => *state + 1,
            (_, b'\r') => 1,
            _ => 0,
        };
        if *state == 4 {
            return true;
        }
    }
    false
}

/// The whole HTTP/1.1 answer to a refused connection.
fn refusal_response(why: Refused, net: &NetLimits) -> String {
    let message = match why {
        Refused::AddressLimit => format!(
            "this address already has {} connections open, the most one address may; close \
             some or retry later",
            net.max_connections_per_address
        ),
        _ => format!(
            "the daemon already serves {} connections, the most it takes; retry later",
            net.max_connections
        ),
    };
    let body = serde_json::json!({"error": {"code": "too_many_connections", "message": message}})
        .to_string();
    format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\n\
         content-length: {}\r\nretry-after: {RETRY_AFTER_S}\r\nconnection: close\r\n\r\n{body}",
        body.len()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_head_ends_at_the_first_blank_line_across_reads() {
        let mut s = 0;
        assert!(!head_ends(&mut s, b"GET / HTTP/1.1\r\nHost: x\r"));
        assert!(!head_ends(&mut s, b"\n\r"));
        assert!(head_ends(&mut s, b"\n"));
        let mut s = 0;
        assert!(!head_ends(&mut s, b"GET / HTTP/1.1\r\n\r\r\n"));
        let mut s = 0;
        assert!(head_ends(&mut s, b"\r\r\n\r\nbody"));
        let mut s = 0;
        assert!(!head_ends(&mut s, b"\n\n\r\n"));
    }

    #[test]
    fn the_refusal_is_a_complete_503() {
        let net = NetLimits::default();
        let r = refusal_response(Refused::AddressLimit, &net);
        let (head, body) = r.split_once("\r\n\r\n").expect("a head and a body");
        assert!(head.starts_with("HTTP/1.1 503 "), "{head}");
        assert!(head.contains("\r\nretry-after: 5\r\n"), "{head}");
        assert!(head.contains(&format!("\r\ncontent-length: {}\r\n", body.len())));
        let v: serde_json::Value = serde_json::from_str(body).expect("JSON");
        assert_eq!(v["error"]["code"], "too_many_connections");
        assert!(
            v["error"]["message"]
                .as_str()
                .is_some_and(|m| m.contains("256 connections")),
            "{v}"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn a_connection_waits_for_its_head_then_idles_between_requests() {
        let net = NetLimits {
            header_timeout: Duration::from_secs(2),
            idle_timeout: Duration::from_secs(7),
            ..NetLimits::default()
        };
        let t0 = Instant::now();
        let w = Arc::new(Watch::new(t0));
        // From the accept, the head has the header timeout.
        assert_eq!(w.deadline(&net), Some(t0 + Duration::from_secs(2)));
        assert_eq!(w.expired(t0 + Duration::from_millis(1999), &net), None);
        assert_eq!(
            w.expired(t0 + Duration::from_secs(2), &net),
            Some(Timeout::Header)
        );
        // Answering: no deadline, whatever the time.
        let busy = Busy::start(&w);
        assert_eq!(w.deadline(&net), None);
        tokio::time::advance(Duration::from_secs(100)).await;
        assert_eq!(w.expired(Instant::now(), &net), None);
        // Answered: idle, with the idle timeout from then.
        drop(busy);
        let t1 = Instant::now();
        assert_eq!(w.deadline(&net), Some(t1 + Duration::from_secs(7)));
        // The next request's first bytes: the header timeout from then.
        tokio::time::advance(Duration::from_secs(3)).await;
        w.read();
        let t2 = Instant::now();
        assert_eq!(w.deadline(&net), Some(t2 + Duration::from_secs(2)));
        // More bytes of the same head do not move it.
        tokio::time::advance(Duration::from_secs(1)).await;
        w.read();
        assert_eq!(w.deadline(&net), Some(t2 + Duration::from_secs(2)));
    }
}
