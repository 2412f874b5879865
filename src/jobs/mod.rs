//! Jobs: calibration, tare, trace, localize and grasp as persisted state
//! machines — queued → running → succeeded | failed | cancelled — behind
//! `/v1/jobs`.
//!
//! One job runs at a time (the hand has one arm and one tendon); the rest
//! wait in order. Every transition is written to the store before it is
//! reported. A job is cancelled at once by `cancel`, by an emergency stop or
//! disable, or when the client that started a motion job stops renewing its
//! lease; a cancelled job halts the arm, releases the tendon and leaves the
//! hand safe.
//!
//! | module | job |
//! |---|---|
//! | [`calibration`] | perturb a joint, record sensors and tracker, fit eq. 1–2 |
//! | [`tare`] | rest voltages of the joints in free air |
//! | [`trace`] | drag the fingertip across a guessed shape, fit it |
//! | [`localize`] | approach, perturb twice, algorithm 4.1.1 |
//! | [`grasp`] | close the tendon until contact or a force limit, hold |

pub mod calibration;
pub mod grasp;
pub mod localize;
pub mod tare;
pub mod trace;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Deserialize;
use serde_json::Value;
use tokio::sync::{broadcast, mpsc};
use tokio_util::sync::CancellationToken;

use crate::estimation::calibration::TruthSample;
use crate::estimation::model::HandModel;
use crate::link::{LinkHandle, unix_now};
use crate::pipeline::Estimate;
use crate::rig::{Arm, CalibrationRig, Rig};
use crate::store::{JobError, JobRecord, JobStatus, JobUpdate, Store, StoreError};

/// A job request (`POST /v1/jobs`).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum JobRequest {
    Calibration(calibration::Params),
    Tare(tare::Params),
    Trace(trace::Params),
    Localize(localize::Params),
    Grasp(grasp::Params),
}

impl JobRequest {
    pub fn kind(&self) -> &'static str {
        match self {
            JobRequest::Calibration(_) => "calibration",
            JobRequest::Tare(_) => "tare",
            JobRequest::Trace(_) => "trace",
            JobRequest::Localize(_) => "localize",
            JobRequest::Grasp(_) => "grasp",
        }
    }

    /// Whether the job moves something (and so needs the hand enabled and
    /// a renewed lease).
    pub fn moves(&self, rig: &Rig) -> bool {
        match self {
            JobRequest::Calibration(_) => rig.calibration.is_some(),
            JobRequest::Tare(_) => false,
            _ => true,
        }
    }

    fn lease_s(&self) -> Option<f64> {
        match self {
            JobRequest::Calibration(p) => p.lease_s,
            JobRequest::Trace(p) => p.lease_s,
            JobRequest::Localize(p) => p.lease_s,
            JobRequest::Grasp(p) => p.lease_s,
            JobRequest::Tare(_) => None,
        }
    }

    /// Checks the parameters against the model and the rig.
    pub fn validate(&self, model: &HandModel, rig: &Rig) -> Result<(), Refusal> {
        if let Some(l) = self.lease_s() {
            if !(l.is_finite() && (1.0..=3600.0).contains(&l)) {
                return Err(Refusal::invalid("lease_s must be between 1 and 3600 s"));
            }
        }
        match self {
            JobRequest::Calibration(p) => p.validate(model),
            JobRequest::Tare(p) => p.validate(model),
            JobRequest::Trace(p) => p.validate(model, rig),
            JobRequest::Localize(p) => p.validate(model, rig),
            JobRequest::Grasp(p) => p.validate(model, rig),
        }
    }
}

/// Why a job request is refused before it is queued.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// 400 (`invalid_request`) or 409 (a state code).
    pub conflict: bool,
    pub code: &'static str,
    pub message: String,
}

impl Refusal {
    pub fn invalid(message: impl Into<String>) -> Refusal {
        Refusal {
            conflict: false,
            code: "invalid_request",
            message: message.into(),
        }
    }

    pub fn conflict(code: &'static str, message: impl Into<String>) -> Refusal {
        Refusal {
            conflict: true,
            code,
            message: message.into(),
        }
    }
}

/// How a running job ends early.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    Cancelled,
    Failed {
        code: String,
        message: String,
        /// What the job found before it failed, kept as its `result`.
        result: Option<Value>,
    },
}

impl Stop {
    pub fn failed(code: &str, message: impl Into<String>) -> Stop {
        Stop::Failed {
            code: code.to_string(),
            message: message.into(),
            result: None,
        }
    }

    /// A failure that keeps what the job found as its `result`.
    pub fn failed_with(code: &str, message: impl Into<String>, result: Value) -> Stop {
        Stop::Failed {
            code: code.to_string(),
            message: message.into(),
            result: Some(result),
        }
    }
}

impl From<crate::rig::MotionError> for Stop {
    fn from(_: crate::rig::MotionError) -> Stop {
        Stop::Cancelled
    }
}

impl From<StoreError> for Stop {
    fn from(e: StoreError) -> Stop {
        match e {
            StoreError::Task(_) => Stop::failed("internal", e.to_string()),
            e => Stop::failed("storage", e.to_string()),
        }
    }
}

/// An event of a job, for streams.
#[derive(Debug, Clone)]
pub struct JobEvent {
    pub job: JobRecord,
}

#[derive(Debug)]
struct Running {
    id: i64,
    cancel: CancellationToken,
    moves: bool,
    /// Why it was cancelled, for the record.
    reason: Mutex<Option<String>>,
    /// When set, the cancellation is a failure with this code and message
    /// (the hand's actuator faulted under a motion job).
    failure: Mutex<Option<(String, String)>>,
    lease: Option<Duration>,
    lease_deadline: Mutex<Instant>,
    /// Tracker data posted to a hardware calibration job.
    truth: Option<mpsc::Sender<Vec<TruthSample>>>,
}

/// What jobs need of the daemon.
#[derive(Debug, Clone)]
pub struct Services {
    pub store: Arc<Store>,
    pub link: LinkHandle,
    pub rig: Rig,
    pub model: Arc<std::sync::RwLock<HandModel>>,
    pub seed: u64,
    /// Unix time the daemon started (offsets found in this run are valid
    /// for this run's clocks only).
    pub started_at: f64,
}

/// The job manager.
#[derive(Debug, Clone)]
pub struct Jobs {
    services: Services,
    queue: mpsc::UnboundedSender<i64>,
    running: Arc<Mutex<Option<Arc<Running>>>>,
    events: broadcast::Sender<JobEvent>,
    default_lease: Duration,
}

impl Jobs {
    /// Starts the runner.
    pub fn start(services: Services, default_lease_s: f64, shutdown: CancellationToken) -> Jobs {
        let (queue, rx) = mpsc::unbounded_channel();
        let (events, _) = broadcast::channel(256);
        let jobs = Jobs {
            services,
            queue,
            running: Arc::new(Mutex::new(None)),
            events,
            default_lease: Duration::from_secs_f64(default_lease_s),
        };
        tokio::spawn(jobs.clone().runner(rx, shutdown));
        jobs
    }

    pub fn events(&self) -> broadcast::Receiver<JobEvent> {
        self.events.subscribe()
    }

    fn running(&self) -> Option<Arc<Running>> {
        self.running
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    fn set_running(&self, r: Option<Arc<Running>>) {
        *self
            .running
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = r;
    }

    /// Whether any job is queued or running.
    pub async fn busy(&self) -> Result<bool, StoreError> {
        if self.running().is_some() {
            return Ok(true);
        }
        let queued = self
            .on_store(|st| {
                st.jobs(&crate::store::JobFilter {
                    status: Some(JobStatus::Queued),
                    kind: None,
                    limit: Some(1),
                })
            })
            .await?;
        Ok(!queued.is_empty())
    }

    /// Runs `f` on the store on a blocking thread (SQLite blocks; the async
    /// workers serve the streams and the API meanwhile).
    async fn on_store<T, F>(&self, f: F) -> Result<T, StoreError>
    where
        T: Send + 'static,
        F: FnOnce(&Store) -> Result<T, StoreError> + Send + 'static,
    {
        crate::store::on_blocking_thread(&self.services.store, f).await
    }

    /// Validates, stores and queues a job.
    pub async fn submit(&self, body: Value) -> Result<JobRecord, SubmitError> {
        let req: JobRequest = crate::json::parse_value(body.clone())
            .map_err(|m| SubmitError::Refused(Refusal::invalid(m)))?;
        let model = self
            .services
            .model
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone();
        req.validate(&model, &self.services.rig)
            .map_err(SubmitError::Refused)?;
        if req.moves(&self.services.rig) {
            let s = self.services.link.snapshot();
            if s.host.estopped {
                return Err(SubmitError::Refused(Refusal::conflict(
                    "estopped",
                    "the hand is emergency-stopped: POST /v1/hand/recover, then enable",
                )));
            }
            if let Some(f) = &s.device.actuator_fault {
                return Err(SubmitError::Refused(Refusal::conflict(
                    "actuator_fault",
                    format!(
                        "the hand's actuator stopped on a fault ({f}): POST /v1/hand/recover, \
                         then enable"
                    ),
                )));
            }
            if !s.host.enabled {
                return Err(SubmitError::Refused(Refusal::conflict(
                    "not_enabled",
                    "this job moves the hand: POST /v1/hand/enable first",
                )));
            }
        }
        let kind = req.kind();
        let rec = self
            .on_store(move |st| st.insert_job(kind, &body, unix_now()))
            .await
            .map_err(SubmitError::Store)?;
        let _ = self.events.send(JobEvent { job: rec.clone() });
        self.queue.send(rec.id).map_err(|_| {
            SubmitError::Refused(Refusal::conflict("busy", "the job runner stopped"))
        })?;
        Ok(rec)
    }

    /// Cancels a queued or running job.
    pub async fn cancel(&self, id: i64, reason: &str) -> Result<Option<JobRecord>, StoreError> {
        if let Some(r) = self.running().filter(|r| r.id == id) {
            r.reason
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .get_or_insert_with(|| reason.to_string());
            r.cancel.cancel();
            return self.on_store(move |st| st.job(id)).await;
        }
        let Some(job) = self.on_store(move |st| st.job(id)).await? else {
            return Ok(None);
        };
        if job.status == JobStatus::Queued {
            let u = JobUpdate {
                status: Some(JobStatus::Cancelled),
                message: Some(Some(reason.to_string())),
                finished_at: Some(unix_now()),
                ..JobUpdate::default()
            };
            let rec = self.on_store(move |st| st.update_job(id, &u)).await?;
            let _ = self.events.send(JobEvent { job: rec.clone() });
            return Ok(Some(rec));
        }
        Ok(Some(job))
    }

    /// Whether a job that moves the hand is running.
    pub fn motion_running(&self) -> bool {
        self.running().is_some_and(|r| r.moves)
    }

    /// Stops any motion job at once (e-stop, disable).
    pub fn stop_motion(&self, reason: &str) {
        if let Some(r) = self.running().filter(|r| r.moves) {
            r.reason
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .get_or_insert_with(|| reason.to_string());
            r.cancel.cancel();
        }
    }

    /// Renews the lease of a running job; true if it is running.
    pub fn renew(&self, id: i64) -> bool {
        match self.running().filter(|r| r.id == id) {
            Some(r) => {
                if let Some(l) = r.lease {
                    *r.lease_deadline
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner) = Instant::now() + l;
                }
                true
            }
            None => false,
        }
    }

    /// Tracker data for a running hardware calibration job.
    pub fn post_truth(&self, id: i64, truth: Vec<TruthSample>) -> Result<(), Refusal> {
        let r = self
            .running()
            .filter(|r| r.id == id)
            .ok_or_else(|| Refusal::conflict("conflict", "the job is not running"))?;
        let tx = r.truth.as_ref().ok_or_else(|| {
            Refusal::conflict(
                "conflict",
                "only a calibration job with real hardware takes tracker data",
            )
        })?;
        tx.try_send(truth)
            .map_err(|_| Refusal::conflict("conflict", "the job has its tracker data already"))
    }

    async fn runner(self, mut rx: mpsc::UnboundedReceiver<i64>, shutdown: CancellationToken) {
        loop {
            let id = tokio::select! {
                () = shutdown.cancelled() => break,
                id = rx.recv() => match id { Some(id) => id, None => break },
            };
            if let Err(e) = self.run_one(id, &shutdown).await {
                tracing::error!(job = id, error = %e, "job bookkeeping failed");
            }
        }
        if let Some(r) = self.running() {
            r.cancel.cancel();
        }
    }

    async fn run_one(&self, id: i64, shutdown: &CancellationToken) -> Result<(), StoreError> {
        let Some(job) = self.on_store(move |st| st.job(id)).await? else {
            return Ok(());
        };
        if job.status != JobStatus::Queued {
            return Ok(());
        }
        let req: JobRequest = match crate::json::parse_value(job.params.clone()) {
            Ok(r) => r,
            Err(m) => {
                self.finish(id, Err(Stop::failed("invalid_request", m)), None)
                    .await?;
                return Ok(());
            }
        };
        let moves = req.moves(&self.services.rig);
        let lease = moves.then(|| {
            req.lease_s()
                .map_or(self.default_lease, Duration::from_secs_f64)
        });
        let (truth_tx, truth_rx) = match (&req, &self.services.rig.calibration) {
            (JobRequest::Calibration(_), None) => {
                let (tx, rx) = mpsc::channel(1);
                (Some(tx), Some(rx))
            }
            _ => (None, None),
        };
        let running = Arc::new(Running {
            id,
            cancel: shutdown.child_token(),
            moves,
            reason: Mutex::new(None),
            failure: Mutex::new(None),
            lease,
            lease_deadline: Mutex::new(Instant::now() + lease.unwrap_or(Duration::ZERO)),
            truth: truth_tx,
        });
        self.set_running(Some(running.clone()));
        let started = JobUpdate {
            status: Some(JobStatus::Running),
            started_at: Some(unix_now()),
            ..JobUpdate::default()
        };
        let rec = match self.on_store(move |st| st.update_job(id, &started)).await {
            Ok(rec) => rec,
            Err(e) => {
                // Not started: free the slot, which would otherwise go on
                // saying that this job runs (a motion job: the arm refused),
                // and mark it failed, or it stays queued and the daemon busy
                // (a model change refused) until a restart.
                self.set_running(None);
                let stop = Stop::failed("storage", format!("could not start: {e}"));
                if let Err(e2) = self.finish(id, Err(stop), None).await {
                    tracing::error!(job = id, error = %e2, "could not mark the job failed");
                }
                return Err(e);
            }
        };
        let _ = self.events.send(JobEvent { job: rec });
        let watchdog = lease.map(|_| tokio::spawn(lease_watchdog(running.clone())));
        let actuator_watch = moves.then(|| {
            tokio::spawn(actuator_watchdog(
                running.clone(),
                self.services.link.clone(),
            ))
        });
        let model = self
            .services
            .model
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone();
        let mut ctx = Ctx {
            id,
            services: self.services.clone(),
            model,
            cancel: running.cancel.clone(),
            truth: truth_rx,
            last_progress: None,
            events: self.events.clone(),
        };
        let outcome = match req {
            JobRequest::Calibration(p) => calibration::run(&mut ctx, p).await,
            JobRequest::Tare(p) => tare::run(&mut ctx, p).await,
            JobRequest::Trace(p) => trace::run(&mut ctx, p).await,
            JobRequest::Localize(p) => localize::run(&mut ctx, p).await,
            JobRequest::Grasp(p) => grasp::run(&mut ctx, p).await,
        };
        ctx.make_safe(moves).await;
        for w in [watchdog, actuator_watch].into_iter().flatten() {
            w.abort();
        }
        let reason = running
            .reason
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone();
        let failure = running
            .failure
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        let outcome = match (outcome, failure) {
            (Err(Stop::Cancelled), Some((code, message))) => Err(Stop::failed(&code, message)),
            (outcome, _) => outcome,
        };
        // A calibration job stores its calibration and result together.
        let r = match outcome {
            Ok(Done::Stored) => Ok(()),
            Ok(Done::Result(v)) => self.finish(id, Ok(v), None).await,
            Err(stop) => self.finish(id, Err(stop), reason).await,
        };
        self.set_running(None);
        r
    }

    async fn finish(
        &self,
        id: i64,
        outcome: Result<Value, Stop>,
        reason: Option<String>,
    ) -> Result<(), StoreError> {
        let now = unix_now();
        let u = match outcome {
            Ok(v) => JobUpdate {
                status: Some(JobStatus::Succeeded),
                progress: Some(1.0),
                message: Some(Some("done".into())),
                result: Some(v),
                finished_at: Some(now),
                ..JobUpdate::default()
            },
            Err(Stop::Cancelled) => JobUpdate {
                status: Some(JobStatus::Cancelled),
                message: Some(Some(reason.unwrap_or_else(|| "cancelled".into()))),
                finished_at: Some(now),
                ..JobUpdate::default()
            },
            Err(Stop::Failed {
                code,
                message,
                result,
            }) => JobUpdate {
                status: Some(JobStatus::Failed),
                error: Some(JobError { code, message }),
                result,
                finished_at: Some(now),
                ..JobUpdate::default()
            },
        };
        let rec = self.on_store(move |st| st.update_job(id, &u)).await?;
        tracing::info!(job = id, kind = %rec.kind, status = rec.status.as_str(), "job finished");
        let _ = self.events.send(JobEvent { job: rec });
        Ok(())
    }
}

/// How often a motion job's watchdog looks at the hand's actuator.
const ACTUATOR_WATCH_PERIOD: Duration = Duration::from_millis(10);

/// Fails a motion job (`actuator_fault`) as soon as the hand's actuator
/// stops on a fault of its own.
async fn actuator_watchdog(r: Arc<Running>, link: crate::link::LinkHandle) {
    let mut tick = tokio::time::interval(ACTUATOR_WATCH_PERIOD);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            () = r.cancel.cancelled() => return,
        }
        if let Some(f) = link.snapshot().device.actuator_fault {
            *r.failure
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner) = Some((
                "actuator_fault".to_string(),
                format!(
                    "the hand's actuator stopped on a fault ({f}) while this job moved the hand: \
                     POST /v1/hand/recover, then enable"
                ),
            ));
            r.cancel.cancel();
            return;
        }
    }
}

async fn lease_watchdog(r: Arc<Running>) {
    loop {
        let deadline = *r
            .lease_deadline
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if Instant::now() >= deadline {
            r.reason
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .get_or_insert_with(|| {
                    "lease expired: the client stopped renewing the job (GET /v1/jobs/{id} or POST \
                     /v1/jobs/{id}/renew)"
                        .to_string()
                });
            r.cancel.cancel();
            return;
        }
        tokio::select! {
            () = tokio::time::sleep_until(deadline.into()) => {}
            () = r.cancel.cancelled() => return,
        }
    }
}

#[derive(Debug)]
pub enum SubmitError {
    Refused(Refusal),
    Store(StoreError),
}

/// A job's successful end.
#[derive(Debug)]
pub enum Done {
    /// Store this result.
    Result(Value),
    /// The job stored its result itself (with its calibration, atomically).
    Stored,
}

/// What a running job works with.
#[derive(Debug)]
pub struct Ctx {
    pub id: i64,
    pub services: Services,
    /// The model when the job started.
    pub model: HandModel,
    pub cancel: CancellationToken,
    truth: Option<mpsc::Receiver<Vec<TruthSample>>>,
    last_progress: Option<Instant>,
    events: broadcast::Sender<JobEvent>,
}

impl Ctx {
    /// Runs `f` on the store on a blocking thread (SQLite blocks; the async
    /// workers serve the streams meanwhile).
    pub async fn on_store<T, F>(&self, f: F) -> Result<T, Stop>
    where
        T: Send + 'static,
        F: FnOnce(&Store) -> Result<T, StoreError> + Send + 'static,
    {
        crate::store::on_blocking_thread(&self.services.store, f)
            .await
            .map_err(Stop::from)
    }

    /// The arm the daemon drives, or a failure naming what it lacks.
    pub fn arm(&self) -> Result<Arc<dyn Arm>, Stop> {
        self.services.rig.arm.clone().ok_or_else(|| {
            Stop::failed(
                "needs_arm",
                "this job drives the arm, which only the simulated hand has here",
            )
        })
    }

    /// The calibration string and tracker, if the daemon drives them.
    pub fn calibration_rig(&self) -> Option<Arc<dyn CalibrationRig>> {
        self.services.rig.calibration.clone()
    }

    /// Reports progress (0..1), at most 5 times a second.
    pub async fn progress(&mut self, p: f64, message: &str) {
        let now = Instant::now();
        if self
            .last_progress
            .is_some_and(|t| now - t < Duration::from_millis(200))
        {
            return;
        }
        self.last_progress = Some(now);
        let (id, u) = (
            self.id,
            JobUpdate {
                progress: Some(p.clamp(0.0, 1.0)),
                message: Some(Some(message.to_string())),
                ..JobUpdate::default()
            },
        );
        match crate::store::on_blocking_thread(&self.services.store, move |st| {
            st.update_job(id, &u)
        })
        .await
        {
            Ok(rec) => {
                let _ = self.events.send(JobEvent { job: rec });
            }
            Err(e) => tracing::warn!(job = self.id, error = %e, "progress not stored"),
        }
    }

    /// Sets the job's message now (not throttled).
    pub async fn note(&mut self, message: &str) {
        self.last_progress = None;
        let id = self.id;
        let p = crate::store::on_blocking_thread(&self.services.store, move |st| st.job(id))
            .await
            .ok()
            .flatten()
            .map_or(0.0, |j| j.progress);
        self.progress(p, message).await;
    }

    /// Waits `d`, or stops on cancellation.
    pub async fn sleep(&self, d: Duration) -> Result<(), Stop> {
        tokio::select! {
            () = tokio::time::sleep(d) => Ok(()),
            () = self.cancel.cancelled() => Err(Stop::Cancelled),
        }
    }

    pub fn estimates(&self) -> broadcast::Receiver<Arc<Estimate>> {
        self.services.link.estimates.subscribe()
    }

    /// The next estimate of `finger`, or stops on cancellation; fails if
    /// none arrives for 1 s (the hand is silent).
    pub async fn next_estimate(
        &self,
        rx: &mut broadcast::Receiver<Arc<Estimate>>,
        finger: usize,
    ) -> Result<Arc<Estimate>, Stop> {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(1);
        loop {
            tokio::select! {
                r = rx.recv() => match r {
                    // A re-sent stale estimate is not a new sample.
                    Ok(e) if e.finger == finger && !e.repeat => return Ok(e),
                    Ok(_) => {}
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        tracing::warn!(job = self.id, missed = n, "job fell behind the estimates");
                    }
                    Err(broadcast::error::RecvError::Closed) => {
                        return Err(Stop::failed("hand_silent", "the link stopped"));
                    }
                },
                () = tokio::time::sleep_until(deadline) => {
                    return Err(Stop::failed(
                        "hand_silent",
                        format!("no sensor sample from finger {finger} for 1 s"),
                    ));
                }
                () = self.cancel.cancelled() => return Err(Stop::Cancelled),
            }
        }
    }

    /// Tracker data posted to the job (hardware calibration), waiting at
    /// most `timeout`.
    pub async fn posted_truth(&mut self, timeout: Duration) -> Result<Vec<TruthSample>, Stop> {
        let Some(rx) = self.truth.as_mut() else {
            return Err(Stop::failed("internal", "no tracker channel"));
        };
        tokio::select! {
            t = rx.recv() => t.ok_or(Stop::Cancelled),
            () = tokio::time::sleep(timeout) => Err(Stop::failed(
                "no_truth",
                format!("no tracker data was posted to /v1/jobs/{}/truth within {} s", self.id, timeout.as_secs()),
            )),
            () = self.cancel.cancelled() => Err(Stop::Cancelled),
        }
    }

    /// Leaves the hand safe after a job: the arm halted, the string gone,
    /// the tendon released (motion jobs).
    async fn make_safe(&self, moved: bool) {
        self.services.rig.halt();
        if moved {
            let snap = self.services.link.snapshot();
            if snap.host.enabled {
                let _ = self
                    .services
                    .link
                    .setpoint(crate::hand::protocol::Setpoint::PositionUm(0))
                    .await;
            }
        }
    }
}

/// A finger index the model has.
pub fn check_finger(model: &HandModel, finger: usize) -> Result<(), Refusal> {
    if finger < model.fingers.len() {
        Ok(())
    } else {
        Err(Refusal::invalid(format!(
            "finger {finger} does not exist (the model has {} fingers)",
            model.fingers.len()
        )))
    }
}

/// A vector that is finite and, if `unit`, not zero.
pub fn check_vec(name: &str, v: &[f64; 3], nonzero: bool) -> Result<(), Refusal> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Refusal::invalid(format!("{name} must be finite")));
    }
    if nonzero && v.iter().map(|x| x * x).sum::<f64>() < 1e-18 {
        return Err(Refusal::invalid(format!("{name} must not be zero")));
    }
    Ok(())
}
