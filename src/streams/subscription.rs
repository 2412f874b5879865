//! One client's view of the hub: which topics, which fingers, at what rate,
//! and what it missed.
//!
//! Decimation is by sample count, so it is exact and the same for every
//! client: at `rate_hz` the factor is `k = round(sample_rate / rate_hz)`; a
//! sample message goes out when its sequence number is a multiple of `k`
//! and carries `seq / k`, so a decimated stream is consecutive too.
//!
//! A client that falls behind the hub's ring loses the oldest batches. The
//! ring says so; the next message of each topic and finger then shows how
//! many of *this client's* messages were skipped (its sequence gap), and a
//! `{"op":"dropped","topic","finger","count"}` notice goes out just before
//! it. Gaps without a lag (samples lost on the bus) are left to the client
//! to see in `seq`; the hand's own counters report those.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::Ordering;

use serde_json::json;
use tokio::sync::broadcast;

use super::{Batch, Hub, Interest, Published, Topic};

/// Why a subscription was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SubscribeError {
    #[error("unknown topic {0:?}; topics are estimate, joints, raw, status, job")]
    UnknownTopic(String),
    #[error("no topics given")]
    NoTopics,
    #[error("finger {finger} does not exist (the hand has {fingers})")]
    NoSuchFinger { finger: usize, fingers: usize },
    #[error("rate_hz must be a positive number up to {max} (got {got})")]
    BadRate { got: f64, max: f64 },
}

/// Where a session collects what it will send.
pub trait Outbox {
    fn push(&mut self, message: &str);
    /// Bytes collected so far.
    fn bytes(&self) -> usize;
}

/// Messages collected into one WebSocket text frame: one message alone, or
/// several as a JSON array.
#[derive(Debug, Default)]
pub struct Frame {
    buf: String,
    count: usize,
}

impl Frame {
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// The frame's text; empties the frame.
    pub fn take(&mut self) -> String {
        let count = std::mem::take(&mut self.count);
        let mut buf = std::mem::take(&mut self.buf);
        match count {
            0 => String::new(),
            1 => buf.split_off(1),
            _ => {
                buf.push(']');
                buf
            }
        }
    }
}

impl Outbox for Frame {
    fn push(&mut self, message: &str) {
        self.buf.push(if self.count == 0 { '[' } else { ',' });
        self.buf.push_str(message);
        self.count += 1;
    }

    fn bytes(&self) -> usize {
        self.buf.len()
    }
}

/// Messages kept one by one (Server-Sent Events send each as an event).
impl Outbox for Vec<String> {
    fn push(&mut self, message: &str) {
        self.push(message.to_string());
    }

    fn bytes(&self) -> usize {
        self.iter().map(String::len).sum()
    }
}

#[derive(Debug)]
struct TopicSub {
    /// Sorted; `None` is every finger.
    fingers: Option<Vec<usize>>,
    k: u64,
    /// Per finger (or `None` for hand-wide topics): the last delivered
    /// sequence number, and whether the ring lagged since.
    last: HashMap<Option<usize>, (u64, bool)>,
    _interest: Interest,
}

/// The actual subscription after a `subscribe`.
#[derive(Debug, Clone, PartialEq)]
pub struct Subscribed {
    pub topics: Vec<Topic>,
    pub fingers: Vec<usize>,
    /// The rate sample topics will arrive at, Hz.
    pub rate_hz: f64,
}

/// A client's subscription.
#[derive(Debug)]
pub struct Subscription {
    hub: Hub,
    rx: Option<broadcast::Receiver<Batch>>,
    topics: BTreeMap<Topic, TopicSub>,
}

impl Subscription {
    pub fn new(hub: Hub) -> Subscription {
        Subscription {
            hub,
            rx: None,
            topics: BTreeMap::new(),
        }
    }

    /// Subscribes to `topics` (replacing their earlier settings) for
    /// `fingers` (`None`: all) at `rate_hz` (`None`: the sensor rate).
    pub fn subscribe(
        &mut self,
        topics: &[Topic],
        fingers: Option<&[usize]>,
        rate_hz: Option<f64>,
    ) -> Result<Subscribed, SubscribeError> {
        if topics.is_empty() {
            return Err(SubscribeError::NoTopics);
        }
        let n = self.hub.fingers();
        let fingers = match fingers {
            None => None,
            Some(f) => {
                if let Some(&bad) = f.iter().find(|&&f| f >= n) {
                    return Err(SubscribeError::NoSuchFinger {
                        finger: bad,
                        fingers: n,
                    });
                }
                let mut f = f.to_vec();
                f.sort_unstable();
                f.dedup();
                Some(f)
            }
        };
        let full = self.hub.sample_rate_hz();
        let k = decimation(rate_hz, full)?;
        for &topic in topics {
            let interest = self.hub.interest(topic);
            self.topics.insert(
                topic,
                TopicSub {
                    fingers: fingers.clone(),
                    k: if topic.per_finger() { k } else { 1 },
                    last: HashMap::new(),
                    _interest: interest,
                },
            );
        }
        if self.rx.is_none() {
            self.rx = Some(self.hub.subscribe());
        }
        Ok(Subscribed {
            topics: topics.to_vec(),
            fingers: fingers.unwrap_or_else(|| (0..n).collect()),
            rate_hz: full / k as f64,
        })
    }

    /// Drops `topics` (all if empty).
    pub fn unsubscribe(&mut self, topics: &[Topic]) -> Vec<Topic> {
        let gone: Vec<Topic> = if topics.is_empty() {
            self.topics.keys().copied().collect()
        } else {
            topics
                .iter()
                .copied()
                .filter(|t| self.topics.contains_key(t))
                .collect()
        };
        for t in &gone {
            self.topics.remove(t);
        }
        if self.topics.is_empty() {
            self.rx = None;
        }
        gone
    }

    pub fn is_empty(&self) -> bool {
        self.topics.is_empty()
    }

    /// Waits for the next messages for this client and collects them (and
    /// any `dropped` notices) into `outbox`, together with whatever else is
    /// already on the ring, up to about `max_bytes`. Returns `false` when
    /// the hub has stopped. Cancel-safe: the only wait is the ring's.
    /// Without topics it waits forever.
    pub async fn next(&mut self, outbox: &mut impl Outbox, max_bytes: usize) -> bool {
        loop {
            let Some(rx) = self.rx.as_mut() else {
                std::future::pending::<()>().await;
                continue;
            };
            let first = rx.recv().await;
            if !self.handle(first, outbox) {
                return false;
            }
            while outbox.bytes() < max_bytes {
                let Some(rx) = self.rx.as_mut() else { break };
                let r = match rx.try_recv() {
                    Ok(b) => Ok(b),
                    Err(broadcast::error::TryRecvError::Lagged(n)) => {
                        Err(broadcast::error::RecvError::Lagged(n))
                    }
                    Err(broadcast::error::TryRecvError::Closed) => {
                        Err(broadcast::error::RecvError::Closed)
                    }
                    Err(broadcast::error::TryRecvError::Empty) => break,
                };
                if !self.handle(r, outbox) {
                    return false;
                }
            }
            if outbox.bytes() > 0 {
                return true;
            }
        }
    }

    fn handle(
        &mut self,
        r: Result<Batch, broadcast::error::RecvError>,
        outbox: &mut impl Outbox,
    ) -> bool {
        match r {
            Ok(batch) => {
                for p in batch.iter() {
                    self.deliver(p, outbox);
                }
                true
            }
            Err(broadcast::error::RecvError::Lagged(_)) => {
                for sub in self.topics.values_mut() {
                    for last in sub.last.values_mut() {
                        last.1 = true;
                    }
                }
                true
            }
            Err(broadcast::error::RecvError::Closed) => false,
        }
    }

    fn deliver(&mut self, p: &Published, outbox: &mut impl Outbox) {
        let Some(sub) = self.topics.get_mut(&p.topic) else {
            return;
        };
        if let (Some(want), Some(f)) = (&sub.fingers, p.finger)
            && want.binary_search(&f).is_err()
        {
            return;
        }
        if p.seq % sub.k != 0 {
            return;
        }
        let seq = p.seq / sub.k;
        if let Some(&(last, lagged)) = sub.last.get(&p.finger)
            && lagged
            && seq > last + 1
        {
            let count = seq - last - 1;
            self.hub
                .counters()
                .dropped
                .fetch_add(count, Ordering::Relaxed);
            let mut notice = json!({"op": "dropped", "topic": p.topic.name(), "count": count});
            if let Some(f) = p.finger {
                notice["finger"] = json!(f);
            }
            outbox.push(&notice.to_string());
        }
        sub.last.insert(p.finger, (seq, false));
        if sub.k == 1 {
            outbox.push(p.envelope());
        } else {
            outbox.push(&p.renumbered(seq));
        }
    }
}

/// The decimation factor for `rate_hz` at the sensor rate `full`.
pub fn decimation(rate_hz: Option<f64>, full: f64) -> Result<u64, SubscribeError> {
    let Some(r) = rate_hz else { return Ok(1) };
    if !(r.is_finite() && r > 0.0 && r <= full) {
        return Err(SubscribeError::BadRate { got: r, max: full });
    }
    Ok(((full / r).round() as u64).clamp(1, full.max(1.0) as u64))
}
