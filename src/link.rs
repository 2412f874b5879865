//! The one task that owns the bus: frames in → device state
//! → pipeline → estimates out; commands in → limits → frames out; the host
//! heartbeat. Everything else talks to it through [`LinkHandle`].
//!
//! Faults never end the task: undecodable and unknown frames are counted by
//! the device state; a failing interface (bus-off, a vanished device) is
//! reported and the read retried with back-off; a replayed log that ends
//! leaves the daemon serving what it saw.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::time::Duration;

use nalgebra::Isometry3;
use serde::Serialize;
use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio_util::sync::CancellationToken;

use crate::bus::{Bus, BusError, CanFrame};
use crate::estimation::model::{ActuatorLimits, HandModel};
use crate::hand::device::DeviceView;
use crate::hand::protocol::{
    ActuatorCommand, ActuatorStatus, DeviceState as HandState, EstopSource, Message, Setpoint,
    encode,
};
use crate::pipeline::{Estimate, HeldContact, JointCalibration, PipelineConfig};
use crate::session::{ApplyError, Core, Event};

/// Host heartbeat period, s (the hand stops the motor after 60 ms without).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(20);
/// The actuator command is repeated this often while enabled.
const COMMAND_REPEAT: Duration = Duration::from_millis(100);
/// Stale-sensor and silent-bus checks.
const POLL_PERIOD: Duration = Duration::from_millis(5);
/// Most stale estimates of one finger made at one poll (after a stall of
/// the link itself, the rest are skipped).
const MAX_STALE_PER_POLL: usize = 50;
/// Estimates buffered for slow subscribers before they lag.
pub const ESTIMATE_QUEUE: usize = 16384;
/// Frames buffered for slow frame taps before they lag (≈ 3 s of the bus).
pub const FRAME_QUEUE: usize = 16384;
/// Session events buffered for a slow session recording before it lags
/// (a frame and a sample per finger per millisecond: ≈ 4 s of 4 fingers).
pub const SESSION_QUEUE: usize = 32768;
/// Client poses waiting for the next sample; beyond, the oldest go.
const POSE_INBOX: usize = 1024;

/// A frame on the bus as the link saw it, for taps (recordings).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusFrame {
    /// Unix time, s, on the link's clock: receipt, or sending for `sent`.
    pub t: f64,
    pub frame: CanFrame,
    /// Put on the bus by the link (heartbeat, commands), not received.
    pub sent: bool,
}

/// What can be asked of the link.
#[derive(Debug)]
pub enum Command {
    Enable(oneshot::Sender<Result<(), LinkError>>),
    Disable,
    Estop(EstopSource),
    Recover,
    /// A tendon setpoint; clamped to the model's limits before it leaves.
    Setpoint(Setpoint, oneshot::Sender<Result<Setpoint, LinkError>>),
    /// A joint's calibration and its measured error, or none.
    Calibration {
        finger: usize,
        joint: usize,
        calibration: Option<JointCalibration>,
    },
    Rest {
        finger: usize,
        joint: usize,
        rest: Option<Vec<f64>>,
    },
    HoldContact {
        finger: usize,
        held: Option<HeldContact>,
    },
    Model(HandModel),
    /// A session begins: the state now, and every event and estimate from
    /// now on.
    Session(oneshot::Sender<SessionTap>),
}

/// What a session recording gets from the link, as of one instant: the
/// state then, and every event from then on.
#[derive(Debug)]
pub struct SessionTap {
    pub start: Box<Core>,
    pub items: broadcast::Receiver<SessionItem>,
}

/// One event as the link applied it, with the estimate it made: one item,
/// so that a recording that stops between two items has every estimate of
/// the events it holds.
#[derive(Debug, Clone)]
pub struct SessionItem {
    pub event: Arc<Event>,
    pub estimate: Option<Arc<Estimate>>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    #[error("the bus is a replayed log: nothing can be sent to the hand")]
    ReadOnly,
    #[error("the hand is emergency-stopped: recover first")]
    Estopped,
    #[error("the hand is not enabled")]
    NotEnabled,
    #[error("the hand's actuator stopped on a fault ({0}): POST /v1/hand/recover, then enable")]
    ActuatorFault(String),
    #[error("the link task has stopped")]
    Gone,
}

/// The host side of the actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HostActuator {
    /// The host asks for the motor to be enabled.
    pub enabled: bool,
    /// An emergency stop was sent and not yet recovered from.
    pub estopped: bool,
    #[serde(skip)]
    pub setpoint: Setpoint,
}

/// What the rest of the daemon reads about the link, refreshed by the task.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub device: DeviceView,
    pub host: HostActuator,
    pub actuator: Option<ActuatorStatus>,
    /// The bus interface failed and has not recovered.
    pub bus_error: Option<String>,
    pub bus_off_events: u64,
    /// A replayed log has ended.
    pub ended: bool,
}

/// Counters for `/metrics`.
#[derive(Debug, Default)]
pub struct LinkCounters {
    pub frames: AtomicU64,
    pub estimates: AtomicU64,
    pub frames_sent: AtomicU64,
    pub send_errors: AtomicU64,
}

/// Shared with the task.
#[derive(Debug)]
pub struct Live {
    pub snapshot: RwLock<Snapshot>,
    pub latest: RwLock<Vec<Option<Arc<Estimate>>>>,
    pub counters: LinkCounters,
    pub read_only: bool,
    /// The hand pose, with the time it was set (s, monotonic since start).
    pub pose: watch::Sender<(f64, Isometry3<f64>)>,
    /// Whether the hand pose comes from clients (`PUT /v1/hand/pose`, the
    /// stream's `publish pose`) into [`Live::poses`], rather than from the
    /// simulator with each tick.
    pub client_poses: bool,
    /// The clients' timed poses not yet taken by the link (each sample
    /// takes the pose at its time from the history the link keeps).
    pub poses: std::sync::Mutex<std::collections::VecDeque<(f64, Isometry3<f64>)>>,
    running: AtomicBool,
    /// The task's clock: Unix time at `epoch`, then monotonic.
    epoch: tokio::time::Instant,
    unix0: f64,
}

impl Live {
    /// Unix time now, s, on the link's clock (the one estimates' times and
    /// ages are on).
    pub fn now(&self) -> f64 {
        self.unix0 + self.epoch.elapsed().as_secs_f64()
    }
}

/// A handle on the link.
#[derive(Debug, Clone)]
pub struct LinkHandle {
    tx: mpsc::Sender<Command>,
    pub live: Arc<Live>,
    pub estimates: broadcast::Sender<Arc<Estimate>>,
    /// Every frame received or sent; fed only while someone subscribes.
    pub frames: broadcast::Sender<BusFrame>,
}

impl LinkHandle {
    pub async fn send(&self, c: Command) -> Result<(), LinkError> {
        self.tx.send(c).await.map_err(|_| LinkError::Gone)
    }

    pub async fn enable(&self) -> Result<(), LinkError> {
        let (tx, rx) = oneshot::channel();
        self.send(Command::Enable(tx)).await?;
        rx.await.map_err(|_| LinkError::Gone)?
    }

    pub async fn setpoint(&self, sp: Setpoint) -> Result<Setpoint, LinkError> {
        let (tx, rx) = oneshot::channel();
        self.send(Command::Setpoint(sp, tx)).await?;
        rx.await.map_err(|_| LinkError::Gone)?
    }

    pub fn snapshot(&self) -> Snapshot {
        self.live
            .snapshot
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    /// Hands a client's hand pose at time `t` to the link; the next sample
    /// takes it into account.
    pub fn push_pose(&self, t: f64, pose: Isometry3<f64>) {
        let mut inbox = self
            .live
            .poses
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if inbox.len() >= POSE_INBOX {
            inbox.pop_front();
        }
        inbox.push_back((t, pose));
    }

    /// Begins a session: the link's state now and its events from now on.
    pub async fn session(&self) -> Result<SessionTap, LinkError> {
        let (tx, rx) = oneshot::channel();
        self.send(Command::Session(tx)).await?;
        rx.await.map_err(|_| LinkError::Gone)
    }

    pub fn latest(&self) -> Vec<Option<Arc<Estimate>>> {
        self.live
            .latest
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    pub fn is_running(&self) -> bool {
        self.live.running.load(Ordering::Relaxed)
    }
}

/// Starts the link task on `bus`.
pub fn spawn<B: Bus + 'static>(
    bus: B,
    model: HandModel,
    config: PipelineConfig,
    read_only: bool,
    pose: watch::Sender<(f64, Isometry3<f64>)>,
    client_poses: bool,
    shutdown: CancellationToken,
) -> Result<(LinkHandle, tokio::task::JoinHandle<()>), crate::pipeline::PipelineError> {
    spawn_inner(
        bus,
        model,
        config,
        read_only,
        pose,
        client_poses,
        shutdown,
        None,
    )
}

#[allow(clippy::too_many_arguments)]
fn spawn_inner<B: Bus + 'static>(
    bus: B,
    model: HandModel,
    config: PipelineConfig,
    read_only: bool,
    pose: watch::Sender<(f64, Isometry3<f64>)>,
    client_poses: bool,
    shutdown: CancellationToken,
    session: Option<(Core, SessionFeed)>,
) -> Result<(LinkHandle, tokio::task::JoinHandle<()>), crate::pipeline::PipelineError> {
    let arm_pose = pose.borrow().1;
    let (core, feed) = match session {
        Some((core, feed)) => (core, Some(feed)),
        None => (
            Core::new(model.clone(), config, client_poses, arm_pose)?,
            None,
        ),
    };
    let n = model.fingers.len();
    let (tx, rx) = mpsc::channel(1024);
    let (estimates, _) = broadcast::channel(ESTIMATE_QUEUE);
    let (frames, _) = broadcast::channel(FRAME_QUEUE);
    let (epoch, unix0) = (tokio::time::Instant::now(), unix_now());
    let live = Arc::new(Live {
        snapshot: RwLock::new(Snapshot {
            device: DeviceView::new(n),
            host: HostActuator {
                enabled: false,
                estopped: false,
                setpoint: Setpoint::Disabled,
            },
            actuator: None,
            bus_error: None,
            bus_off_events: 0,
            ended: false,
        }),
        latest: RwLock::new(vec![None; n]),
        counters: LinkCounters::default(),
        read_only,
        pose,
        client_poses,
        poses: std::sync::Mutex::new(std::collections::VecDeque::new()),
        running: AtomicBool::new(true),
        epoch,
        unix0,
    });
    let handle = LinkHandle {
        tx,
        live: live.clone(),
        estimates: estimates.clone(),
        frames: frames.clone(),
    };
    let task = Task {
        bus,
        rx,
        live,
        estimates,
        frames,
        sessions: broadcast::channel(SESSION_QUEUE).0,
        core,
        feed,
        device: DeviceView::new(n),
        limits: model.actuator,
        host: HostActuator {
            enabled: false,
            estopped: false,
            setpoint: Setpoint::Disabled,
        },
        seq: 0,
        heartbeat: 0,
        bus_error: None,
        bus_off_events: 0,
        ended: false,
        epoch,
        unix0,
        stale_due: vec![None; n],
    };
    let join = spawn_dedicated("handd-bus", task.run(shutdown));
    Ok((handle, join))
}

/// A recorded session played back into the link: its events in order, at
/// their recorded pace (relative to the first timed one) or as fast as the
/// link takes them.
#[derive(Debug)]
pub struct SessionFeed {
    events: std::iter::Peekable<std::vec::IntoIter<Event>>,
    speed: crate::bus::ReplaySpeed,
    /// The first timed event's time and when it was played.
    origin: Option<(f64, tokio::time::Instant)>,
}

impl SessionFeed {
    /// `events` after the start state (which seeds the link's core).
    pub fn new(events: Vec<Event>, speed: crate::bus::ReplaySpeed) -> SessionFeed {
        SessionFeed {
            events: events.into_iter().peekable(),
            speed,
            origin: None,
        }
    }

    /// The next event once it is due; `None` at the end. Cancel-safe: an
    /// event leaves the feed only once it is due.
    async fn next(&mut self) -> Option<Event> {
        let t = self.events.peek()?.time();
        if let (Some(t), crate::bus::ReplaySpeed::Recorded) = (t, self.speed) {
            let (t0, at0) = *self.origin.get_or_insert((t, tokio::time::Instant::now()));
            let wait = Duration::try_from_secs_f64(t - t0).unwrap_or(Duration::ZERO);
            tokio::time::sleep_until(at0 + wait).await;
        }
        self.events.next()
    }
}

/// A bus with nothing on it: the link of a replayed session reads its
/// feed instead.
#[derive(Debug)]
pub struct NoBus;

impl Bus for NoBus {
    async fn send(&mut self, _frame: CanFrame) -> Result<(), BusError> {
        Err(BusError::ReadOnly)
    }

    async fn recv(&mut self) -> Result<crate::bus::Received, BusError> {
        std::future::pending().await
    }
}

/// Starts the link of a replayed session: read-only, its core the
/// session's start state, its events from `feed`.
pub fn spawn_session(
    start: Core,
    feed: SessionFeed,
    pose: watch::Sender<(f64, Isometry3<f64>)>,
    shutdown: CancellationToken,
) -> Result<(LinkHandle, tokio::task::JoinHandle<()>), crate::pipeline::PipelineError> {
    let model = start.pipeline().model().clone();
    let config = *start.pipeline().config();
    spawn_inner(
        NoBus,
        model,
        config,
        true,
        pose,
        true,
        shutdown,
        Some((start, feed)),
    )
}

/// Runs `fut` on its own OS thread with its own single-threaded runtime:
/// the bus, the pipeline and the simulated hand keep their 1 kHz whatever
/// load the HTTP API and the streams put on the shared runtime. The handle
/// ends when the thread does.
pub fn spawn_dedicated<F>(name: &str, fut: F) -> tokio::task::JoinHandle<()>
where
    F: std::future::Future<Output = ()> + Send + 'static,
{
    let (done, ended) = oneshot::channel::<()>();
    let spawned = std::thread::Builder::new()
        .name(name.to_string())
        .spawn(move || {
            match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt.block_on(fut),
                Err(e) => tracing::error!(error = %e, "no runtime for a dedicated task"),
            }
            let _ = done.send(());
        });
    if let Err(e) = spawned {
        tracing::error!(error = %e, name, "could not start a thread");
    }
    tokio::spawn(async move {
        let _ = ended.await;
    })
}

struct Task<B> {
    bus: B,
    rx: mpsc::Receiver<Command>,
    live: Arc<Live>,
    estimates: broadcast::Sender<Arc<Estimate>>,
    frames: broadcast::Sender<BusFrame>,
    /// Every event applied to the core; fed only while a session records.
    sessions: broadcast::Sender<SessionItem>,
    core: Core,
    /// A replayed session's events (the bus is then empty).
    feed: Option<SessionFeed>,
    device: DeviceView,
    limits: ActuatorLimits,
    host: HostActuator,
    seq: u8,
    heartbeat: u8,
    bus_error: Option<String>,
    bus_off_events: u64,
    ended: bool,
    epoch: tokio::time::Instant,
    /// Unix time at `epoch`.
    unix0: f64,
    /// While a finger's node is silent: when its next stale estimate is
    /// due, s.
    stale_due: Vec<Option<f64>>,
}

impl<B: Bus> Task<B> {
    async fn run(mut self, shutdown: CancellationToken) {
        let mut heartbeat = tokio::time::interval(HEARTBEAT_PERIOD);
        heartbeat.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut repeat = tokio::time::interval(COMMAND_REPEAT);
        repeat.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut poll = tokio::time::interval(POLL_PERIOD);
        poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut retry_at: Option<tokio::time::Instant> = None;
        let unix0 = self.unix0;
        loop {
            let reading = !self.ended && retry_at.is_none();
            tokio::select! {
                biased;
                () = shutdown.cancelled() => break,
                c = self.rx.recv() => match c {
                    Some(c) => self.command(c).await,
                    None => break,
                },
                r = self.bus.recv(), if reading => match r {
                    // Stamped on receipt with the task's clock, so that the
                    // stale checks below compare like with like.
                    Ok(rx) => self.frame(&rx.frame, self.now(unix0)),
                    Err(BusError::Lagged { missed }) => {
                        tracing::warn!(missed, "bus receiver lagged");
                    }
                    Err(BusError::Closed) => {
                        tracing::info!("the bus closed (end of the replayed log)");
                        self.ended = true;
                        self.publish_snapshot();
                    }
                    Err(e) => {
                        self.bus_off_events += 1;
                        tracing::error!(error = %e, "bus failed; retrying in 100 ms");
                        self.bus_error = Some(e.to_string());
                        retry_at = Some(tokio::time::Instant::now() + Duration::from_millis(100));
                        self.publish_snapshot();
                    }
                },
                ev = next_event(&mut self.feed), if !self.ended => match ev {
                    Some(ev) => self.session_event(ev, self.now(unix0)),
                    None => {
                        tracing::info!("the replayed session ended");
                        self.ended = true;
                        self.publish_snapshot();
                    }
                },
                () = sleep_until(retry_at) => {
                    retry_at = None;
                }
                _ = heartbeat.tick() => {
                    if !self.live.read_only {
                        self.heartbeat = self.heartbeat.wrapping_add(1);
                        let hb = encode(&Message::HostHeartbeat { counter: self.heartbeat });
                        self.transmit(hb).await;
                    }
                }
                _ = repeat.tick() => {
                    if self.host.enabled && !self.live.read_only {
                        self.send_setpoint().await;
                    }
                }
                _ = poll.tick() => {
                    if !self.ended {
                        let now = self.now(unix0);
                        self.device.poll(now);
                        // A replayed session has its stale repeats.
                        if self.feed.is_none() {
                            self.resend_stale(now);
                        }
                    }
                    self.publish_snapshot();
                }
            }
        }
        // Leave the hand safe on the way out.
        if !self.live.read_only {
            let _ = self
                .bus
                .send(encode(&Message::ActuatorCommand(
                    ActuatorCommand::disabled(self.seq),
                )))
                .await;
        }
        self.live.running.store(false, Ordering::Relaxed);
    }

    /// Unix time now, s, on a monotonic clock anchored at start.
    fn now(&self, unix0: f64) -> f64 {
        unix0 + self.epoch.elapsed().as_secs_f64()
    }

    /// The hand's state follows its actuator at once: when the actuator
    /// stops on a fault of its own, the host no longer counts the hand as
    /// enabled (and stops repeating setpoints). Nothing is sent: the
    /// disabling command that clears the fault is the user's `recover`.
    fn follow_actuator_fault(&mut self) {
        if let Some(f) = &self.device.actuator_fault
            && self.host.enabled
        {
            tracing::warn!(fault = %f, "the hand's actuator stopped on a fault");
            self.host.enabled = false;
            self.host.setpoint = Setpoint::Disabled;
            self.publish_snapshot();
        }
    }

    /// While a finger's node is silent, its estimates go on at the sensor
    /// rate from the poll: each the last sample's values again, marked
    /// stale, with its age and the next `seq`, so that the latest estimate
    /// and every stream say so at any decimation.
    fn resend_stale(&mut self, now: f64) {
        let period = 1.0 / self.core.pipeline().config().rate_hz;
        for fi in 0..self.device.nodes.len() {
            if !self.device.nodes[fi].stale {
                self.stale_due[fi] = None;
                continue;
            }
            let due = self.stale_due[fi].get_or_insert(now);
            if *due < now - period * MAX_STALE_PER_POLL as f64 {
                *due = now;
            }
            let mut due_at = *due;
            let mut made = Vec::new();
            while due_at <= now {
                let Some(e) = self.apply(Event::Stale { finger: fi, t: now }) else {
                    break;
                };
                made.push(e);
                due_at += period;
            }
            self.stale_due[fi] = Some(due_at);
            self.publish(&made);
        }
    }

    fn frame(&mut self, frame: &CanFrame, t: f64) {
        self.live.counters.frames.fetch_add(1, Ordering::Relaxed);
        self.tap(frame, t, false);
        if self.bus_error.take().is_some() {
            tracing::info!("bus recovered");
        }
        let status = self.device.actuator;
        let sample = self.device.on_frame(frame, t);
        self.follow_actuator_fault();
        // A new actuator report (each has its own counter): the tendon's
        // tension, for the expected tendon-driven deflection.
        if let Some(a) = self.device.actuator.filter(|a| Some(*a) != status) {
            self.apply(Event::Actuator {
                current_a: a.current_a(),
            });
        }
        let Some(sample) = sample else {
            return;
        };
        let fi = usize::from(sample.finger);
        let stale = self.device.nodes.get(fi).is_some_and(|n| n.stale);
        self.take_poses();
        if let Some(e) = self.apply(Event::sample(&sample, stale)) {
            self.publish(std::slice::from_ref(&e));
        }
    }

    /// One event of a replayed session: its frames reach the device state
    /// (stamped `now`, so that its health is judged as live), the rest the
    /// core, as recorded.
    fn session_event(&mut self, ev: Event, now: f64) {
        match &ev {
            Event::Frame {
                id,
                extended,
                error,
                data,
                sent: false,
                ..
            } => {
                let frame = if *error {
                    CanFrame::error(*id, data)
                } else if *extended {
                    CanFrame::new_extended(*id, data)
                } else {
                    CanFrame::new(*id, data)
                };
                if let Ok(frame) = frame {
                    self.live.counters.frames.fetch_add(1, Ordering::Relaxed);
                    self.tap(&frame, now, false);
                    let _ = self.device.on_frame(&frame, now);
                }
            }
            Event::Frame { .. } | Event::Start { .. } => {}
            _ => {
                if let Some(e) = self.apply(ev) {
                    self.publish(std::slice::from_ref(&e));
                }
            }
        }
    }

    /// Brings the hand pose up to date before a sample: the clients' new
    /// timed poses into the history, or the arm's newest pose.
    fn take_poses(&mut self) {
        if self.live.client_poses {
            let new: Vec<_> = self
                .live
                .poses
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .drain(..)
                .collect();
            for (t, pose) in new {
                self.apply(Event::Pose { t, pose });
            }
        } else {
            let pose = self.live.pose.borrow().1;
            if pose != *self.core.arm_pose() {
                self.apply(Event::ArmPose { pose });
            }
        }
    }

    /// Applies an event to the core, first handing it to a recording
    /// session if one listens; answers the estimate it made.
    fn apply(&mut self, event: Event) -> Option<Arc<Estimate>> {
        self.try_apply(event).unwrap_or_else(|e| {
            tracing::warn!(error = %e, "not applied to the pipeline");
            None
        })
    }

    fn try_apply(&mut self, event: Event) -> Result<Option<Arc<Estimate>>, ApplyError> {
        let result = self.core.apply(&event);
        if self.sessions.receiver_count() > 0 {
            let _ = self.sessions.send(SessionItem {
                event: Arc::new(event),
                estimate: result.as_ref().ok().cloned().flatten(),
            });
        }
        result
    }

    /// New estimates: the latest of their fingers, counted, and to every
    /// subscriber (none is fine).
    fn publish(&self, made: &[Arc<Estimate>]) {
        if made.is_empty() {
            return;
        }
        {
            let mut latest = self
                .live
                .latest
                .write()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            for e in made {
                if let Some(slot) = latest.get_mut(e.finger) {
                    *slot = Some(e.clone());
                }
            }
        }
        for e in made {
            self.live.counters.estimates.fetch_add(1, Ordering::Relaxed);
            let _ = self.estimates.send(e.clone());
        }
    }
}

impl<B: Bus> Task<B> {
    async fn command(&mut self, c: Command) {
        match c {
            Command::Enable(reply) => {
                let r = if self.live.read_only {
                    Err(LinkError::ReadOnly)
                } else if self.host.estopped {
                    Err(LinkError::Estopped)
                } else if let Some(f) = &self.device.actuator_fault {
                    Err(LinkError::ActuatorFault(f.clone()))
                } else {
                    self.host.enabled = true;
                    // Hold the tendon where it is.
                    let position = self
                        .device
                        .actuator
                        .map_or(0, |a| i32::from(a.position_um).max(0));
                    self.host.setpoint = clamp(Setpoint::PositionUm(position), &self.limits);
                    self.send_setpoint().await;
                    Ok(())
                };
                let _ = reply.send(r);
            }
            Command::Disable => {
                self.host.enabled = false;
                self.host.setpoint = Setpoint::Disabled;
                self.send_disabled().await;
            }
            Command::Recover => {
                self.host.enabled = false;
                self.host.estopped = false;
                self.host.setpoint = Setpoint::Disabled;
                self.send_disabled().await;
                // The disabling command clears the hand's fault; its next
                // status says so, or says that the fault persists.
                self.device.actuator_fault = None;
            }
            Command::Estop(source) => {
                self.host.enabled = false;
                self.host.estopped = true;
                self.host.setpoint = Setpoint::Disabled;
                if !self.live.read_only {
                    // Twice: a lost frame must not lose the stop.
                    for _ in 0..2 {
                        self.transmit(encode(&Message::Estop { source })).await;
                    }
                }
                tracing::warn!(?source, "emergency stop");
            }
            Command::Setpoint(sp, reply) => {
                let r = if self.live.read_only {
                    Err(LinkError::ReadOnly)
                } else if self.host.estopped {
                    Err(LinkError::Estopped)
                } else if let Some(f) = &self.device.actuator_fault {
                    Err(LinkError::ActuatorFault(f.clone()))
                } else if !self.host.enabled {
                    Err(LinkError::NotEnabled)
                } else {
                    self.host.setpoint = clamp(sp, &self.limits);
                    self.send_setpoint().await;
                    Ok(self.host.setpoint)
                };
                let _ = reply.send(r);
            }
            Command::Calibration {
                finger,
                joint,
                calibration,
            } => {
                self.apply(Event::Calibration {
                    finger,
                    joint,
                    calibration,
                });
            }
            Command::Rest {
                finger,
                joint,
                rest,
            } => {
                self.apply(Event::Rest {
                    finger,
                    joint,
                    rest,
                });
            }
            Command::HoldContact { finger, held } => {
                self.apply(Event::Hold { finger, held });
            }
            Command::Model(model) => {
                let n = model.fingers.len();
                let limits = model.actuator;
                let event = Event::Model {
                    model: Box::new(model),
                };
                match self.try_apply(event) {
                    Ok(_) => {
                        self.limits = limits;
                        self.device = DeviceView::new(n);
                        *self
                            .live
                            .latest
                            .write()
                            .unwrap_or_else(std::sync::PoisonError::into_inner) = vec![None; n];
                    }
                    Err(e) => tracing::error!(error = %e, "model not applied"),
                }
            }
            Command::Session(reply) => {
                let tap = SessionTap {
                    start: Box::new(self.core.clone()),
                    items: self.sessions.subscribe(),
                };
                let _ = reply.send(tap);
            }
        }
        self.publish_snapshot();
    }

    async fn send_setpoint(&mut self) {
        if self.host.setpoint == Setpoint::Disabled {
            return self.send_disabled().await;
        }
        self.seq = self.seq.wrapping_add(1);
        let c = ActuatorCommand {
            setpoint: clamp(self.host.setpoint, &self.limits),
            enable: true,
            seq: self.seq,
        };
        self.transmit(encode(&Message::ActuatorCommand(c))).await;
    }

    async fn send_disabled(&mut self) {
        if self.live.read_only {
            return;
        }
        self.seq = self.seq.wrapping_add(1);
        let c = ActuatorCommand::disabled(self.seq);
        self.transmit(encode(&Message::ActuatorCommand(c))).await;
    }

    async fn transmit(&mut self, frame: CanFrame) {
        match self.bus.send(frame).await {
            Ok(()) => {
                self.live
                    .counters
                    .frames_sent
                    .fetch_add(1, Ordering::Relaxed);
                self.tap(&frame, self.now(self.unix0), true);
            }
            Err(e) => {
                self.live
                    .counters
                    .send_errors
                    .fetch_add(1, Ordering::Relaxed);
                tracing::debug!(error = %e, "send failed");
            }
        }
    }

    /// Hands a frame to the frame taps and a recording session; costs
    /// nothing without one.
    fn tap(&self, frame: &CanFrame, t: f64, sent: bool) {
        if self.sessions.receiver_count() > 0 {
            let _ = self.sessions.send(SessionItem {
                event: Arc::new(Event::frame(frame, t, sent)),
                estimate: None,
            });
        }
        if self.frames.receiver_count() > 0 {
            let _ = self.frames.send(BusFrame {
                t,
                frame: *frame,
                sent,
            });
        }
    }

    fn publish_snapshot(&self) {
        let mut s = self
            .live
            .snapshot
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        s.device = self.device.clone();
        s.host = self.host;
        s.actuator = self.device.actuator;
        s.bus_error = self.bus_error.clone();
        s.bus_off_events = self.bus_off_events;
        s.ended = self.ended;
    }
}

/// A setpoint inside the model's actuator limits.
pub fn clamp(sp: Setpoint, limits: &ActuatorLimits) -> Setpoint {
    match sp {
        Setpoint::Disabled => Setpoint::Disabled,
        Setpoint::PositionUm(um) => {
            let lo = (limits.position_min * 1e6).ceil();
            let hi = (limits.position_max * 1e6).floor();
            Setpoint::PositionUm(f64::from(um).clamp(lo, hi.max(lo)) as i32)
        }
        Setpoint::CurrentMa(ma) => {
            let hi = (limits.current_max * 1e3).floor();
            Setpoint::CurrentMa(f64::from(ma).clamp(0.0, hi.max(0.0)) as i32)
        }
    }
}

async fn next_event(feed: &mut Option<SessionFeed>) -> Option<Event> {
    match feed {
        Some(f) => f.next().await,
        None => std::future::pending().await,
    }
}

async fn sleep_until(at: Option<tokio::time::Instant>) {
    match at {
        Some(t) => tokio::time::sleep_until(t).await,
        None => std::future::pending().await,
    }
}

/// Seconds since the Unix epoch.
pub fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Whether the hand reports a state that allows motion.
pub fn hand_allows_motion(s: &Snapshot) -> bool {
    s.host.enabled && !s.host.estopped && s.actuator.is_some_and(|a| a.state == HandState::Enabled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setpoints_are_clamped_to_the_model_limits() {
        let l = ActuatorLimits::default();
        assert_eq!(
            clamp(Setpoint::PositionUm(1_000_000), &l),
            Setpoint::PositionUm((l.position_max * 1e6) as i32)
        );
        assert_eq!(clamp(Setpoint::PositionUm(-5), &l), Setpoint::PositionUm(0));
        assert_eq!(
            clamp(Setpoint::CurrentMa(99_999), &l),
            Setpoint::CurrentMa((l.current_max * 1e3) as i32)
        );
        assert_eq!(clamp(Setpoint::CurrentMa(-3), &l), Setpoint::CurrentMa(0));
        assert_eq!(clamp(Setpoint::Disabled, &l), Setpoint::Disabled);
    }
}
