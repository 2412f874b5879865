//! The stream hub: every live message a client can watch,
//! rendered once and shared by all subscribers.
//!
//! One task takes the link's estimates (and the jobs' events) and renders,
//! for each topic somebody is interested in, the message envelope
//! `{"topic","finger","seq","t","data"}` as JSON text, once. The rendered
//! messages go out in batches (one per wake-up, typically one SYNC of every
//! finger) on a broadcast ring of [`BATCH_CAPACITY`] batches. Sessions
//! (`/v1/stream`, the SSE endpoint, `/foxglove`, recordings) read the ring
//! at their own pace; the hub never waits for any of them. A session that
//! falls more than the ring behind loses the oldest batches, learns it from
//! the ring, and tells its client how many messages it missed
//! ([`subscription`]). Memory is therefore bounded by the ring, whatever the
//! number of clients or their speed.
//!
//! A topic nobody holds an [`Interest`] in is not rendered at all.
//!
//! | module | what |
//! |---|---|
//! | [`subscription`] | one client's topic filter, decimation and drop accounting |
//! | [`transforms`] | the `foxglove.FrameTransforms` payload of an estimate |
//! | [`foxglove`] | the Foxglove WebSocket protocol (`GET /foxglove`) |
//! | [`schemas`] | the payloads' JSON Schemas, one document each, from `api/schemas/` |

pub mod foxglove;
pub mod schemas;
pub mod subscription;
pub mod transforms;

use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, RwLock};

use serde::Serialize;
use tokio::sync::broadcast;
use tokio_util::sync::CancellationToken;

use crate::estimation::model::HandModel;
use crate::pipeline::Estimate;

/// Batches kept on the ring: about 2 s of 1 kHz SYNCs.
pub const BATCH_CAPACITY: usize = 2048;

/// Most estimates taken into one batch.
const MAX_BATCH: usize = 64;
/// How long the hub waits for the rest of a SYNC's fingers when nothing
/// more comes (the hand stopped or went silent).
const GROUP_WAIT: std::time::Duration = std::time::Duration::from_millis(2);

/// Whether `pending` holds a whole sample period: every finger of its last
/// SYNC, or estimates of more than one SYNC (a finger missed the earlier).
fn sync_group_done(pending: &[Arc<Estimate>], fingers: usize) -> bool {
    let Some(last) = pending.last() else {
        return false;
    };
    if pending.iter().any(|e| e.sync != last.sync) {
        return true;
    }
    let mut seen = 0u64;
    for e in pending {
        seen |= 1u64 << (e.finger % 64);
    }
    seen.count_ones() as usize >= fingers
}

/// What a client can watch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// The whole estimate of a finger, per sample.
    Estimate,
    /// Calibrated joint deflections of a finger, per sample.
    Joints,
    /// Raw counts and volts of a finger, per sample.
    Raw,
    /// The hand's state (the body of `GET /v1/hand`), 10 Hz.
    Status,
    /// A job record, on every change.
    Job,
    /// The frames of a finger (`foxglove.FrameTransforms`), per sample; for
    /// Foxglove's 3D panel, not offered on `/v1/stream`.
    Transforms,
    /// Contact state, point (world) and force of a finger, per sample; for
    /// Foxglove's plots, not offered on `/v1/stream`.
    Contact,
    /// The simulator's truth of a finger's sample (simulated hand only),
    /// with the same `t` as that sample's estimate. Attached here, after
    /// the estimate was made: no estimate reads it.
    SimTruth,
}

impl Topic {
    pub const ALL: [Topic; 8] = [
        Topic::Estimate,
        Topic::Joints,
        Topic::Raw,
        Topic::Status,
        Topic::Job,
        Topic::Transforms,
        Topic::Contact,
        Topic::SimTruth,
    ];
    /// The topics of `/v1/stream` and the SSE endpoint.
    pub const STREAMED: [Topic; 6] = [
        Topic::Estimate,
        Topic::Joints,
        Topic::Raw,
        Topic::Status,
        Topic::Job,
        Topic::SimTruth,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Topic::Estimate => "estimate",
            Topic::Joints => "joints",
            Topic::Raw => "raw",
            Topic::Status => "status",
            Topic::Job => "job",
            Topic::Transforms => "transforms",
            Topic::Contact => "contact",
            Topic::SimTruth => "sim_truth",
        }
    }

    pub fn parse(s: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == s)
    }

    /// One message per finger and sample (decimation applies).
    pub fn per_finger(self) -> bool {
        matches!(
            self,
            Topic::Estimate
                | Topic::Joints
                | Topic::Raw
                | Topic::Transforms
                | Topic::Contact
                | Topic::SimTruth
        )
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// One rendered message.
#[derive(Debug)]
pub struct Published {
    pub topic: Topic,
    /// The finger, for per-finger topics.
    pub finger: Option<usize>,
    /// Per topic and finger: the estimate's sequence number for sample
    /// topics (a jump is a sample lost on the bus), the hub's count for the
    /// others.
    pub seq: u64,
    /// Unix time, s: the sample's time for sample topics, else when it was
    /// rendered.
    pub t: f64,
    envelope: String,
    data: std::ops::Range<usize>,
}

impl Published {
    /// Renders `data` into the envelope.
    pub fn render(
        topic: Topic,
        finger: Option<usize>,
        seq: u64,
        t: f64,
        data: &impl Serialize,
    ) -> Result<Published, serde_json::Error> {
        let data = serde_json::to_string(data)?;
        Ok(Published::from_data(topic, finger, seq, t, &data))
    }

    fn from_data(topic: Topic, finger: Option<usize>, seq: u64, t: f64, data: &str) -> Published {
        let mut envelope = String::with_capacity(data.len() + 96);
        envelope.push_str("{\"topic\":\"");
        envelope.push_str(topic.name());
        envelope.push('"');
        if let Some(f) = finger {
            let _ = write!(envelope, ",\"finger\":{f}");
        }
        let _ = write!(
            envelope,
            ",\"seq\":{seq},\"t\":{},\"data\":",
            json_number(t)
        );
        let start = envelope.len();
        envelope.push_str(data);
        let end = envelope.len();
        envelope.push('}');
        Published {
            topic,
            finger,
            seq,
            t,
            envelope,
            data: start..end,
        }
    }

    /// The whole message as sent on `/v1/stream`.
    pub fn envelope(&self) -> &str {
        &self.envelope
    }

    /// The payload alone (what Foxglove and recordings carry).
    pub fn data(&self) -> &str {
        &self.envelope[self.data.clone()]
    }

    /// The same message with another sequence number (a decimated
    /// subscription numbers its own messages).
    pub fn renumbered(&self, seq: u64) -> String {
        Published::from_data(self.topic, self.finger, seq, self.t, self.data()).envelope
    }
}

/// A JSON number for `x` (`null` if it is not finite).
fn json_number(x: f64) -> String {
    serde_json::to_string(&x).unwrap_or_else(|_| "null".into())
}

/// What one wake-up of the hub published.
pub type Batch = Arc<Vec<Published>>;

/// While alive, the hub renders its topic.
#[derive(Debug)]
pub struct Interest {
    inner: Arc<Inner>,
    topic: Topic,
}

impl Drop for Interest {
    fn drop(&mut self) {
        self.inner.interest[self.topic.index()].fetch_sub(1, Ordering::Relaxed);
    }
}

/// Counters for `/metrics`.
#[derive(Debug, Default)]
pub struct HubCounters {
    /// Messages rendered, all topics.
    pub messages: AtomicU64,
    /// Estimates the hub itself missed (its receiver on the link lagged).
    pub missed_estimates: AtomicU64,
    /// Messages sessions did not deliver because their client fell behind.
    pub dropped: AtomicU64,
}

#[derive(Debug)]
struct Inner {
    tx: broadcast::Sender<Batch>,
    interest: [AtomicUsize; Topic::ALL.len()],
    fingers: usize,
    sample_rate_hz: f64,
    model: Arc<RwLock<HandModel>>,
    status_seq: AtomicU64,
    job_seq: AtomicU64,
    counters: HubCounters,
    /// Whether a simulator's truth feeds the `sim_truth` topic.
    sim_truth: bool,
}

/// The simulator's truth of recent ticks, by SYNC counter, for
/// `sim_truth` messages (the truth of a tick is sent before its frames, so
/// it is here before its estimates).
#[derive(Debug)]
struct TruthRing {
    rx: broadcast::Receiver<Arc<crate::sim::firmware::TickTruth>>,
    recent: std::collections::VecDeque<Arc<crate::sim::firmware::TickTruth>>,
}

/// Ticks of truth kept: more than a batch of estimates spans.
const TRUTH_KEPT: usize = 256;

impl TruthRing {
    /// Takes what the simulator sent since the last call.
    fn drain(&mut self) {
        loop {
            match self.rx.try_recv() {
                Ok(t) => {
                    if self.recent.len() == TRUTH_KEPT {
                        self.recent.pop_front();
                    }
                    self.recent.push_back(t);
                }
                Err(broadcast::error::TryRecvError::Lagged(_)) => continue,
                Err(_) => return,
            }
        }
    }

    fn at(&self, sync: u16) -> Option<&crate::sim::firmware::TickTruth> {
        self.recent
            .iter()
            .rev()
            .find(|t| t.sync == sync)
            .map(|t| &**t)
    }
}

/// The stream hub.
#[derive(Debug, Clone)]
pub struct Hub {
    inner: Arc<Inner>,
}

impl Hub {
    /// Starts the hub on the link's estimates and the jobs' events (and,
    /// with the simulated hand, the simulator's truth).
    pub fn spawn(
        estimates: broadcast::Receiver<Arc<Estimate>>,
        jobs: broadcast::Receiver<crate::jobs::JobEvent>,
        truth: Option<broadcast::Receiver<Arc<crate::sim::firmware::TickTruth>>>,
        model: Arc<RwLock<HandModel>>,
        sample_rate_hz: f64,
        shutdown: CancellationToken,
    ) -> Hub {
        let fingers = model
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .fingers
            .len();
        let (tx, _) = broadcast::channel(BATCH_CAPACITY);
        let hub = Hub {
            inner: Arc::new(Inner {
                tx,
                interest: Default::default(),
                fingers,
                sample_rate_hz,
                model,
                status_seq: AtomicU64::new(0),
                job_seq: AtomicU64::new(0),
                counters: HubCounters::default(),
                sim_truth: truth.is_some(),
            }),
        };
        let truth = truth.map(|rx| TruthRing {
            rx,
            recent: std::collections::VecDeque::with_capacity(TRUTH_KEPT),
        });
        tokio::spawn(
            hub.clone()
                .run_estimates(estimates, truth, shutdown.clone()),
        );
        tokio::spawn(hub.clone().run_jobs(jobs, shutdown));
        hub
    }

    /// A receiver on the ring, from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Batch> {
        self.inner.tx.subscribe()
    }

    /// Asks the hub to render `topic` while the guard lives.
    pub fn interest(&self, topic: Topic) -> Interest {
        self.inner.interest[topic.index()].fetch_add(1, Ordering::Relaxed);
        Interest {
            inner: self.inner.clone(),
            topic,
        }
    }

    /// Whether anyone is interested in `topic`.
    pub fn wanted(&self, topic: Topic) -> bool {
        self.inner.interest[topic.index()].load(Ordering::Relaxed) > 0
    }

    pub fn fingers(&self) -> usize {
        self.inner.fingers
    }

    /// Whether the `sim_truth` topic has a source (the simulated hand).
    pub fn has_sim_truth(&self) -> bool {
        self.inner.sim_truth
    }

    /// The sensor rate per finger, Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz
    }

    pub fn model(&self) -> HandModel {
        self.inner
            .model
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    pub fn counters(&self) -> &HubCounters {
        &self.inner.counters
    }

    /// Connected receivers (sessions) on the ring.
    pub fn sessions(&self) -> usize {
        self.inner.tx.receiver_count()
    }

    /// Publishes the hand's state (the status task calls this at 10 Hz,
    /// only while someone is interested).
    pub fn publish_status(&self, t: f64, status: &serde_json::Value) {
        let seq = self.inner.status_seq.fetch_add(1, Ordering::Relaxed);
        self.publish_one(Topic::Status, seq, t, status);
    }

    fn publish_one(&self, topic: Topic, seq: u64, t: f64, data: &impl Serialize) {
        match Published::render(topic, None, seq, t, data) {
            Ok(p) => {
                self.inner.counters.messages.fetch_add(1, Ordering::Relaxed);
                // No receiver is fine.
                let _ = self.inner.tx.send(Arc::new(vec![p]));
            }
            Err(e) => tracing::error!(error = %e, topic = topic.name(), "not rendered"),
        }
    }

    async fn run_jobs(
        self,
        mut rx: broadcast::Receiver<crate::jobs::JobEvent>,
        shutdown: CancellationToken,
    ) {
        loop {
            let ev = tokio::select! {
                () = shutdown.cancelled() => return,
                ev = rx.recv() => ev,
            };
            match ev {
                Ok(ev) => {
                    // The count advances even unwatched, so that a
                    // subscriber's gaps mean lost events.
                    let seq = self.inner.job_seq.fetch_add(1, Ordering::Relaxed);
                    if self.wanted(Topic::Job) {
                        let t = crate::link::unix_now();
                        self.publish_one(Topic::Job, seq, t, &ev.job);
                    }
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    self.inner.job_seq.fetch_add(n, Ordering::Relaxed);
                }
                Err(broadcast::error::RecvError::Closed) => return,
            }
        }
    }

    async fn run_estimates(
        self,
        mut rx: broadcast::Receiver<Arc<Estimate>>,
        mut truth: Option<TruthRing>,
        shutdown: CancellationToken,
    ) {
        let mut pending: Vec<Arc<Estimate>> = Vec::with_capacity(MAX_BATCH);
        loop {
            let first = tokio::select! {
                () = shutdown.cancelled() => return,
                e = rx.recv() => e,
            };
            match first {
                Ok(e) => pending.push(e),
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    self.fell_behind(n);
                    continue;
                }
                Err(broadcast::error::RecvError::Closed) => return,
            }
            // The rest of this SYNC's fingers go in the same batch: one
            // wake-up and one write per client per sample period, not one
            // per finger. A finger that stays silent costs at most one
            // sample period (the next SYNC's first estimate ends the wait),
            // and a hand that stops at most GROUP_WAIT.
            let mut closed = false;
            while pending.len() < MAX_BATCH && !sync_group_done(&pending, self.inner.fingers) {
                match tokio::time::timeout(GROUP_WAIT, rx.recv()).await {
                    Ok(Ok(e)) => pending.push(e),
                    Ok(Err(broadcast::error::RecvError::Lagged(n))) => {
                        self.fell_behind(n);
                        break;
                    }
                    Ok(Err(broadcast::error::RecvError::Closed)) => {
                        closed = true;
                        break;
                    }
                    Err(_) => break,
                }
            }
            // Whatever else is already there goes in the same batch.
            while pending.len() < MAX_BATCH {
                match rx.try_recv() {
                    Ok(e) => pending.push(e),
                    Err(_) => break,
                }
            }
            if let Some(t) = &mut truth {
                t.drain();
            }
            self.publish_estimates(&pending, truth.as_ref());
            pending.clear();
            if closed {
                return;
            }
        }
    }

    /// The pipeline's estimate channel overran the hub by `n`.
    fn fell_behind(&self, n: u64) {
        self.inner
            .counters
            .missed_estimates
            .fetch_add(n, Ordering::Relaxed);
        tracing::warn!(missed = n, "the stream hub fell behind the pipeline");
    }

    fn publish_estimates(&self, estimates: &[Arc<Estimate>], truth: Option<&TruthRing>) {
        let wanted: Vec<Topic> = Topic::ALL
            .into_iter()
            .filter(|t| t.per_finger() && self.wanted(*t))
            .collect();
        if wanted.is_empty() || self.inner.tx.receiver_count() == 0 {
            return;
        }
        let model = wanted.contains(&Topic::Transforms).then(|| self.model());
        let mut batch = Vec::with_capacity(estimates.len() * wanted.len());
        for e in estimates {
            for &topic in &wanted {
                let r = match topic {
                    Topic::Estimate => render_sample(topic, e, &**e),
                    Topic::Joints => render_sample(
                        topic,
                        e,
                        &JointsData {
                            finger: e.finger,
                            sync: e.sync,
                            joints: &e.joints,
                        },
                    ),
                    Topic::Raw => render_sample(
                        topic,
                        e,
                        &RawData {
                            finger: e.finger,
                            sync: e.sync,
                            counts: &e.counts,
                            volts: &e.volts,
                        },
                    ),
                    Topic::Contact => render_sample(topic, e, &ContactData::of(e)),
                    Topic::SimTruth => match truth.and_then(|r| r.at(e.sync)) {
                        Some(tick) => render_sample(topic, e, &SimTruthData::of(e, tick)),
                        None => continue,
                    },
                    Topic::Transforms => match &model {
                        Some(m) => render_sample(topic, e, &transforms::frame_transforms(m, e)),
                        None => continue,
                    },
                    Topic::Status | Topic::Job => continue,
                };
                match r {
                    Ok(p) => batch.push(p),
                    Err(err) => tracing::error!(error = %err, topic = topic.name(), "not rendered"),
                }
            }
        }
        if batch.is_empty() {
            return;
        }
        self.inner
            .counters
            .messages
            .fetch_add(batch.len() as u64, Ordering::Relaxed);
        let _ = self.inner.tx.send(Arc::new(batch));
    }
}

fn render_sample(
    topic: Topic,
    e: &Estimate,
    data: &impl Serialize,
) -> Result<Published, serde_json::Error> {
    Published::render(topic, Some(e.finger), e.seq, e.t, data)
}

/// The `joints` payload.
#[derive(Debug, Serialize)]
struct JointsData<'a> {
    finger: usize,
    sync: u16,
    joints: &'a [[f64; 3]],
}

/// The `raw` payload.
#[derive(Debug, Serialize)]
struct RawData<'a> {
    finger: usize,
    sync: u16,
    counts: &'a [u16; 4],
    volts: &'a [f64],
}

/// The `contact` payload: the contact part of an estimate.
#[derive(Debug, Serialize)]
struct ContactData<'a> {
    finger: usize,
    sync: u16,
    contact: crate::pipeline::ContactState,
    link: Option<&'a str>,
    face: Option<&'a str>,
    point_world: Option<[f64; 3]>,
    force: Option<[f64; 3]>,
    force_magnitude: Option<f64>,
}

impl<'a> ContactData<'a> {
    fn of(e: &'a Estimate) -> ContactData<'a> {
        let point = e.contact_point.as_ref();
        ContactData {
            finger: e.finger,
            sync: e.sync,
            contact: e.contact,
            link: point.map(|p| p.link.as_str()),
            face: point.and_then(|p| p.face.as_deref()),
            point_world: point.map(|p| p.point_world),
            force: e.force,
            force_magnitude: e.force_magnitude,
        }
    }
}

/// The `sim_truth` payload: what the simulator knew of one finger's
/// sample.
#[derive(Debug, Serialize)]
struct SimTruthData<'a> {
    /// The sample's estimate's `t` (Unix s).
    t: f64,
    sync: u16,
    finger: usize,
    hand_pose: crate::estimation::geometry::Pose,
    joints: &'a [[f64; 3]],
    contacts: Vec<SimContactData<'a>>,
}

#[derive(Debug, Serialize)]
struct SimContactData<'a> {
    link: &'a str,
    /// The face nearest the contact point (`"-z"`).
    face: &'a str,
    /// World, m.
    point: [f64; 3],
    /// The object's force on the finger, world, N.
    force: [f64; 3],
}

impl<'a> SimTruthData<'a> {
    fn of(e: &Estimate, tick: &'a crate::sim::firmware::TickTruth) -> SimTruthData<'a> {
        let finger = tick.truth.fingers.get(e.finger);
        SimTruthData {
            t: e.t,
            sync: e.sync,
            finger: e.finger,
            hand_pose: tick.truth.hand_pose,
            joints: finger.map_or(&[], |f| f.joints.as_slice()),
            contacts: finger
                .and_then(|f| f.contact.as_ref())
                .map(|c| SimContactData {
                    link: &c.link,
                    face: c.face.rsplit(':').next().unwrap_or(&c.face),
                    point: c.point,
                    force: c.force,
                })
                .into_iter()
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests;
