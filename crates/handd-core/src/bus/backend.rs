//! The bus as the rest of handd sees it: a small trait over frames, with
//! an in-process backend (simulator and tests), a candump-log replay
//! backend, and kernel SocketCAN ([`super::kernel`]), which converts the
//! kernel's frames to [`CanFrame`] at its edge.
//!
//! Time: every received frame carries its receive time in seconds on the
//! tokio clock (or, for replay, the log's own timeline), so tests can pause
//! and advance time.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::broadcast;
use tokio::time::Instant;

use super::candump::LogEntry;
use super::frame::CanFrame;

/// A frame as received, with its receive time, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    pub frame: CanFrame,
    pub t: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BusError {
    /// The bus is gone (every other endpoint dropped, log finished).
    #[error("bus closed")]
    Closed,
    /// This endpoint fell behind and `missed` frames were overwritten.
    #[error("receiver lagged: {missed} frames lost")]
    Lagged { missed: u64 },
    /// The backend cannot send (a replayed log is read-only).
    #[error("this bus is read-only")]
    ReadOnly,
    /// The interface failed (kernel CAN: the socket's error).
    #[error("bus I/O: {0}")]
    Io(String),
}

/// A CAN bus endpoint.
pub trait Bus: Send {
    /// Puts a frame on the bus.
    fn send(&mut self, frame: CanFrame) -> impl Future<Output = Result<(), BusError>> + Send;
    /// The next frame from another endpoint.
    fn recv(&mut self) -> impl Future<Output = Result<Received, BusError>> + Send;
}

/// Frames queued per endpoint before the slowest receiver starts losing
/// them (counted as [`BusError::Lagged`]): 1 s of a saturated bus.
pub const IN_PROCESS_QUEUE: usize = 8192;

/// An in-process bus: every endpoint sees every frame the *other*
/// endpoints send, in order, as on a real bus.
#[derive(Debug, Clone)]
pub struct InProcessBus {
    tx: broadcast::Sender<(u64, CanFrame, f64)>,
    epoch: Instant,
    next_id: Arc<std::sync::atomic::AtomicU64>,
}

impl InProcessBus {
    pub fn new() -> InProcessBus {
        InProcessBus {
            tx: broadcast::channel(IN_PROCESS_QUEUE).0,
            epoch: Instant::now(),
            next_id: Arc::new(std::sync::atomic::AtomicU64::new(0)),
        }
    }

    /// A new endpoint on this bus.
    pub fn endpoint(&self) -> Endpoint {
        Endpoint {
            id: self
                .next_id
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            tx: self.tx.clone(),
            rx: self.tx.subscribe(),
            epoch: self.epoch,
        }
    }
}

impl Default for InProcessBus {
    fn default() -> Self {
        Self::new()
    }
}

/// One node on an [`InProcessBus`].
#[derive(Debug)]
pub struct Endpoint {
    id: u64,
    tx: broadcast::Sender<(u64, CanFrame, f64)>,
    rx: broadcast::Receiver<(u64, CanFrame, f64)>,
    epoch: Instant,
}

impl Bus for Endpoint {
    async fn send(&mut self, frame: CanFrame) -> Result<(), BusError> {
        let t = self.epoch.elapsed().as_secs_f64();
        // With no other receivers the frame goes nowhere, as on an empty bus.
        let _ = self.tx.send((self.id, frame, t));
        Ok(())
    }

    async fn recv(&mut self) -> Result<Received, BusError> {
        loop {
            match self.rx.recv().await {
                Ok((from, frame, t)) if from != self.id => return Ok(Received { frame, t }),
                Ok(_) => continue,
                Err(broadcast::error::RecvError::Lagged(missed)) => {
                    return Err(BusError::Lagged { missed });
                }
                Err(broadcast::error::RecvError::Closed) => return Err(BusError::Closed),
            }
        }
    }
}

/// How fast a log replays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplaySpeed {
    /// At the recorded timing (relative to the first frame).
    Recorded,
    /// As fast as the reader takes frames.
    AsFastAsPossible,
}

/// A candump log played back as a read-only bus. Receive times are the
/// log's own, relative to its first frame, so a replay gives the same
/// times at any speed.
#[derive(Debug)]
pub struct Replay {
    entries: std::iter::Peekable<std::vec::IntoIter<LogEntry>>,
    origin: Option<Duration>,
    start: Instant,
    speed: ReplaySpeed,
}

impl Replay {
    pub fn new(entries: Vec<LogEntry>, speed: ReplaySpeed) -> Replay {
        Replay {
            entries: entries.into_iter().peekable(),
            origin: None,
            start: Instant::now(),
            speed,
        }
    }
}

impl Bus for Replay {
    async fn send(&mut self, _frame: CanFrame) -> Result<(), BusError> {
        Err(BusError::ReadOnly)
    }

    /// Cancel-safe: the entry leaves the log only once it is due, so a
    /// `select!` that drops this future loses nothing.
    async fn recv(&mut self) -> Result<Received, BusError> {
        let ts = self.entries.peek().ok_or(BusError::Closed)?.timestamp;
        let origin = *self.origin.get_or_insert(ts);
        let offset = ts.saturating_sub(origin);
        if self.speed == ReplaySpeed::Recorded {
            tokio::time::sleep_until(self.start + offset).await;
        }
        let e = self.entries.next().ok_or(BusError::Closed)?;
        Ok(Received {
            frame: e.frame,
            t: offset.as_secs_f64(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::candump::parse_log;

    #[tokio::test]
    async fn endpoints_see_each_other_not_themselves() {
        let bus = InProcessBus::new();
        let (mut a, mut b, mut c) = (bus.endpoint(), bus.endpoint(), bus.endpoint());
        let f = CanFrame::new(0x123, &[1, 2]).unwrap();
        a.send(f).await.unwrap();
        assert_eq!(b.recv().await.unwrap().frame, f);
        assert_eq!(c.recv().await.unwrap().frame, f);
        let g = CanFrame::new(0x124, &[]).unwrap();
        b.send(g).await.unwrap();
        // a never receives its own frame: the next one it gets is b's.
        assert_eq!(a.recv().await.unwrap().frame, g);
    }

    #[tokio::test]
    async fn a_lagging_endpoint_is_told_how_many_it_lost() {
        let bus = InProcessBus::new();
        let (mut a, mut slow) = (bus.endpoint(), bus.endpoint());
        let f = CanFrame::new(0x1, &[]).unwrap();
        for _ in 0..IN_PROCESS_QUEUE + 10 {
            a.send(f).await.unwrap();
        }
        assert_eq!(slow.recv().await, Err(BusError::Lagged { missed: 10 }));
        assert!(slow.recv().await.is_ok());
    }

    #[tokio::test(start_paused = true)]
    async fn replay_keeps_the_recorded_timing() {
        let log = "(100.000000) vcan0 080#0000\n(100.250000) vcan0 080#0100\n(101.000000) vcan0 080#0200\n";
        let mut r = Replay::new(parse_log(log).unwrap(), ReplaySpeed::Recorded);
        let start = Instant::now();
        let mut got = Vec::new();
        for _ in 0..3 {
            let x = r.recv().await.unwrap();
            got.push((x.t, start.elapsed().as_secs_f64()));
        }
        assert_eq!(r.recv().await, Err(BusError::Closed));
        for ((t, wall), want) in got.iter().zip([0.0, 0.25, 1.0]) {
            assert!((t - want).abs() < 1e-9);
            assert!((wall - want).abs() < 1e-3, "{wall} vs {want}");
        }
        assert_eq!(
            r.send(CanFrame::new(1, &[]).unwrap()).await,
            Err(BusError::ReadOnly)
        );
    }

    #[tokio::test(start_paused = true)]
    async fn replay_as_fast_as_possible_keeps_log_times() {
        let log = "(5.000000) vcan0 080#0000\n(7.500000) vcan0 080#0100\n";
        let mut r = Replay::new(parse_log(log).unwrap(), ReplaySpeed::AsFastAsPossible);
        let start = Instant::now();
        assert_eq!(r.recv().await.unwrap().t, 0.0);
        assert_eq!(r.recv().await.unwrap().t, 2.5);
        assert!(start.elapsed() < Duration::from_millis(1));
    }
}
