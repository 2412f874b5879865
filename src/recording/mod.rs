//! Recordings: the bus as a `candump -l` log (replayable
//! with `handd --replay FILE`), or a whole session as MCAP (Foxglove, the
//! `mcap` Python package; recomputed exactly by `handd replay`): the
//! estimates, joint deflections and job events, and every event the
//! estimates were computed from, written to files in
//! `<data_dir>/recordings/` and recorded in the store.
//!
//! Each recording is a tap task and a writer thread. The tap subscribes to
//! the link's broadcasts (frames, or the session's items: each event with
//! the estimate it made, after the state the session began in) and the
//! jobs' events and hands every item to the writer through a bounded
//! queue; it never waits: an item that finds the queue full, or that the
//! broadcast overwrote before the tap read it, is counted in `lost`. The
//! writer thread does all the formatting and file I/O, off the async
//! runtime. A recording ends on
//! request ([`Recordings::stop`]), when its `duration_s` has elapsed, when
//! its file reaches [`MAX_FILE_BYTES`], on a write error (`failed`), or at
//! daemon shutdown ([`Recordings::close`]); in every case but a crash the
//! file is complete (an MCAP gets its summary and footer). A recording a
//! crash interrupted is marked `failed` (`interrupted`) at the next start;
//! its file is kept.
//!
//! | module | what |
//! |---|---|
//! | [`writer`] | the candump and MCAP file writers (plain `std::io`) |

pub mod writer;

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

use crate::config::Source;
use crate::jobs::{JobEvent, Jobs};
use crate::link::{BusFrame, LinkHandle, SessionItem, unix_now};
use crate::pipeline::Estimate;
use crate::session::Event;
use crate::store::{
    JobRecord, RecordingEnd, RecordingKind, RecordingRecord, RecordingStatus, Store, StoreError,
};
use writer::{CandumpWriter, McapWriter};

/// The folder of the files, in the data directory.
pub const RECORDINGS_DIR: &str = "recordings";
/// Recordings that may run at once.
pub const MAX_ACTIVE: usize = 4;
/// The longest `duration_s` accepted, s (one day).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// A recording stops (`size_limit`) once its file reaches this size.
pub const MAX_FILE_BYTES: u64 = 4 << 30;
/// Items queued between a tap and its writer (≈ 1.5 s of the bus).
const QUEUE: usize = 8192;
/// How long stopping waits for the writer to finish the file.
const STOP_WAIT: Duration = Duration::from_secs(15);
/// The writer flushes its buffer to the file this often.
const FLUSH_PERIOD: Duration = Duration::from_millis(500);

/// What recording can refuse or fail with.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("at most {max} recordings can run at once; stop one first")]
    TooMany { max: usize },
    #[error("recording {id} has already {status}")]
    Finished { id: i64, status: &'static str },
    #[error("recording {id} is still recording; stop it first")]
    Active { id: i64 },
    #[error("no recording with id {id}")]
    NotFound { id: i64 },
    #[error("the daemon is stopping")]
    ShuttingDown,
    #[error("recording file {}: {message}", path.display())]
    File { path: PathBuf, message: String },
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Counters a running recording updates and a reader sees.
#[derive(Debug, Default)]
struct Counters {
    messages: AtomicU64,
    bytes: AtomicU64,
    lost: AtomicU64,
}

#[derive(Debug)]
struct Active {
    stop: CancellationToken,
    counters: Arc<Counters>,
    done: watch::Receiver<Option<RecordingRecord>>,
}

/// What the recordings listen to.
#[derive(Debug, Clone)]
pub struct Sources {
    pub link: LinkHandle,
    pub jobs: Jobs,
    /// The interface name written in candump lines (`can0`, `sim0`).
    pub interface: String,
}

impl Sources {
    /// The daemon's link and jobs; candump lines name the CAN interface, or
    /// `sim0` / `replay0`.
    pub fn new(link: &LinkHandle, jobs: &Jobs, source: &Source) -> Sources {
        let interface = match source {
            Source::Sim => "sim0".to_string(),
            Source::Can(iface) => iface.clone(),
            Source::Replay { .. } => "replay0".to_string(),
        };
        Sources {
            link: link.clone(),
            jobs: jobs.clone(),
            interface,
        }
    }
}

#[derive(Debug)]
struct Inner {
    store: Arc<Store>,
    dir: PathBuf,
    sources: Sources,
    active: Mutex<HashMap<i64, Active>>,
    shutdown: CancellationToken,
    tracker: TaskTracker,
}

/// The recording manager; cheap to clone.
#[derive(Debug, Clone)]
pub struct Recordings {
    inner: Arc<Inner>,
}

impl Recordings {
    /// Creates `<data_dir>/recordings/` and marks the recordings a stopped
    /// daemon left `recording` as failed (`interrupted`), with their files'
    /// sizes. Recordings end when `shutdown` is cancelled.
    pub fn open(
        data_dir: &Path,
        store: Arc<Store>,
        sources: Sources,
        shutdown: CancellationToken,
    ) -> Result<Recordings, RecordingError> {
        let dir = data_dir.join(RECORDINGS_DIR);
        std::fs::create_dir_all(&dir).map_err(|e| RecordingError::File {
            path: dir.clone(),
            message: e.to_string(),
        })?;
        let now = unix_now();
        for r in store.unfinished_recordings()? {
            let bytes = std::fs::metadata(dir.join(&r.file)).map_or(0, |m| m.len());
            store.finish_recording(
                r.id,
                &RecordingEnd {
                    status: RecordingStatus::Failed,
                    stopped_at: now,
                    messages: r.messages,
                    bytes,
                    lost: r.lost,
                    stop_reason: "interrupted".into(),
                    error: Some("the daemon stopped while recording; the file is kept".into()),
                },
            )?;
            tracing::warn!(
                recording = r.id,
                "a recording interrupted by the last stop was marked failed"
            );
        }
        Ok(Recordings {
            inner: Arc::new(Inner {
                store,
                dir,
                sources,
                active: Mutex::new(HashMap::new()),
                shutdown,
                tracker: TaskTracker::new(),
            }),
        })
    }

    /// The folder of the files.
    pub fn dir(&self) -> &Path {
        &self.inner.dir
    }

    fn active(&self) -> std::sync::MutexGuard<'_, HashMap<i64, Active>> {
        self.inner
            .active
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// Starts a recording of `kind`, for `duration_s` seconds or until
    /// stopped. `duration_s` must be in (0, [`MAX_DURATION_S`]] (checked by
    /// the caller; the store refuses non-positive ones).
    pub async fn start(
        &self,
        kind: RecordingKind,
        duration_s: Option<f64>,
    ) -> Result<RecordingRecord, RecordingError> {
        let inner = &self.inner;
        if inner.shutdown.is_cancelled() {
            return Err(RecordingError::ShuttingDown);
        }
        if self.active().len() >= MAX_ACTIVE {
            return Err(RecordingError::TooMany { max: MAX_ACTIVE });
        }
        let started_at = unix_now();
        let rec = self
            .on_store(move |st| st.insert_recording(kind, started_at, duration_s))
            .await?;
        let path = inner.dir.join(&rec.file);
        let failed = |message: String| RecordingEnd {
            status: RecordingStatus::Failed,
            stopped_at: unix_now(),
            messages: 0,
            bytes: 0,
            lost: 0,
            stop_reason: "error".into(),
            error: Some(message),
        };
        // The slot is taken here, after the store's row: two starts that
        // both passed the check above cannot both run past the cap.
        let counters = Arc::new(Counters::default());
        let stop = inner.shutdown.child_token();
        let (done_tx, done_rx) = watch::channel(None);
        let full = {
            let mut active = self.active();
            let full = active.len() >= MAX_ACTIVE;
            if !full {
                active.insert(
                    rec.id,
                    Active {
                        stop: stop.clone(),
                        counters: counters.clone(),
                        done: done_rx,
                    },
                );
            }
            full
        };
        if full {
            let end = failed(format!("more than {MAX_ACTIVE} recordings at once"));
            self.on_store(move |st| st.finish_recording(rec.id, &end))
                .await?;
            return Err(RecordingError::TooMany { max: MAX_ACTIVE });
        }
        let (items_tx, items_rx) = mpsc::channel(QUEUE);
        let (result_tx, result_rx) = oneshot::channel();
        let spawned = open_sink(&path, kind, &inner.sources, started_at).and_then(|sink| {
            let thread_counters = counters.clone();
            std::thread::Builder::new()
                .name(format!("recording-{}", rec.id))
                .spawn(move || {
                    let outcome = write_all(sink, items_rx, &thread_counters);
                    let _ = result_tx.send(outcome);
                })
                .map_err(|e| format!("cannot start the writer thread: {e}"))
        });
        if let Err(message) = spawned {
            self.active().remove(&rec.id);
            let end = failed(message.clone());
            self.on_store(move |st| st.finish_recording(rec.id, &end))
                .await?;
            return Err(RecordingError::File { path, message });
        }
        let run = Run {
            id: rec.id,
            // A duration too long to represent never elapses.
            deadline: duration_s
                .and_then(|d| Duration::try_from_secs_f64(d).ok())
                .and_then(|d| tokio::time::Instant::now().checked_add(d)),
            stop,
            shutdown: inner.shutdown.clone(),
            counters,
            items: items_tx,
        };
        let me = self.clone();
        inner.tracker.spawn(async move {
            let id = run.id;
            let reason = match Taps::subscribe(kind, &me.inner.sources).await {
                Some(taps) => run.tap(taps).await,
                None => Reason::SourceClosed,
            };
            let end = finish(run, reason, result_rx).await;
            let rec = match me.on_store(move |st| st.finish_recording(id, &end)).await {
                Ok(r) => Some(r),
                Err(e) => {
                    tracing::error!(recording = id, error = %e, "recording end not stored");
                    None
                }
            };
            me.active().remove(&id);
            let _ = done_tx.send(rec);
        });
        Ok(rec)
    }

    /// `f` on the store, on a blocking thread (SQLite blocks).
    async fn on_store<T, F>(&self, f: F) -> Result<T, StoreError>
    where
        T: Send + 'static,
        F: FnOnce(&Store) -> Result<T, StoreError> + Send + 'static,
    {
        crate::store::on_blocking_thread(&self.inner.store, f).await
    }

    /// Stops a running recording and answers its final record once the file
    /// is complete.
    pub async fn stop(&self, id: i64) -> Result<RecordingRecord, RecordingError> {
        let done = {
            let active = self.active();
            active.get(&id).map(|a| {
                a.stop.cancel();
                a.done.clone()
            })
        };
        let Some(mut done) = done else {
            return match self.on_store(move |st| st.recording(id)).await? {
                Some(r) => Err(RecordingError::Finished {
                    id,
                    status: r.status.as_str(),
                }),
                None => Err(RecordingError::NotFound { id }),
            };
        };
        let _ = tokio::time::timeout(STOP_WAIT, done.wait_for(Option::is_some)).await;
        self.get(id).await
    }

    /// One recording; a running one with its live counts.
    pub async fn get(&self, id: i64) -> Result<RecordingRecord, RecordingError> {
        let r = self
            .on_store(move |st| st.recording(id))
            .await?
            .ok_or(RecordingError::NotFound { id })?;
        Ok(self.with_live_counts(r))
    }

    /// Every recording, newest first.
    pub async fn list(&self) -> Result<Vec<RecordingRecord>, RecordingError> {
        let all = self.on_store(|st| st.recordings()).await?;
        Ok(all.into_iter().map(|r| self.with_live_counts(r)).collect())
    }

    fn with_live_counts(&self, mut r: RecordingRecord) -> RecordingRecord {
        if r.status == RecordingStatus::Recording {
            if let Some(a) = self.active().get(&r.id) {
                r.messages = a.counters.messages.load(Ordering::Relaxed);
                r.bytes = a.counters.bytes.load(Ordering::Relaxed);
                r.lost = a.counters.lost.load(Ordering::Relaxed);
            }
        }
        r
    }

    /// The path of a finished recording's file; refused while it records or
    /// when the file is gone.
    pub async fn file(&self, id: i64) -> Result<(RecordingRecord, PathBuf), RecordingError> {
        let r = self.get(id).await?;
        if r.status == RecordingStatus::Recording {
            return Err(RecordingError::Active { id });
        }
        let path = self.inner.dir.join(&r.file);
        Ok((r, path))
    }

    /// Recordings running now.
    pub fn running(&self) -> usize {
        self.active().len()
    }

    /// Ends every recording and waits until their files are complete (at
    /// daemon shutdown).
    pub async fn close(&self) {
        self.inner.shutdown.cancel();
        for a in self.active().values() {
            a.stop.cancel();
        }
        self.inner.tracker.close();
        if tokio::time::timeout(STOP_WAIT, self.inner.tracker.wait())
            .await
            .is_err()
        {
            tracing::error!("recordings did not finish their files in time");
        }
    }
}

/// One item for a writer.
#[derive(Debug)]
enum Item {
    Frame(BusFrame),
    /// A session event (the first is the state the session began in) and
    /// the estimate it made.
    Event(Arc<Event>, Option<Arc<Estimate>>),
    /// A job record and when it was seen (Unix s).
    Job(f64, Box<JobRecord>),
}

impl Item {
    /// Messages it becomes in the file.
    fn messages(&self) -> u64 {
        match self {
            Item::Event(_, Some(_)) => 3,
            Item::Frame(_) | Item::Event(_, None) | Item::Job(..) => 1,
        }
    }
}

/// The broadcasts a recording listens to.
enum Taps {
    Frames(broadcast::Receiver<BusFrame>),
    Session {
        /// The state the session began in, until it is queued.
        start: Option<Arc<Event>>,
        items: broadcast::Receiver<SessionItem>,
        jobs: Option<broadcast::Receiver<JobEvent>>,
    },
}

/// What a tap read.
enum Next {
    Item(Item),
    /// This many items (in messages) were overwritten before they were read.
    Lost(u64),
    Closed,
}

fn lagged<T>(
    r: Result<T, broadcast::error::RecvError>,
    weight: u64,
    f: impl FnOnce(T) -> Item,
) -> Next {
    match r {
        Ok(x) => Next::Item(f(x)),
        Err(broadcast::error::RecvError::Lagged(n)) => Next::Lost(n * weight),
        Err(broadcast::error::RecvError::Closed) => Next::Closed,
    }
}

impl Taps {
    /// The broadcasts of `kind`; for a session, the link's state and its
    /// events and estimates from one instant on. `None`: the link is gone.
    async fn subscribe(kind: RecordingKind, s: &Sources) -> Option<Taps> {
        Some(match kind {
            RecordingKind::Candump => Taps::Frames(s.link.frames.subscribe()),
            RecordingKind::Mcap => {
                let jobs = Some(s.jobs.events());
                let tap = s.link.session().await.ok()?;
                Taps::Session {
                    start: Some(Arc::new(Event::Start { core: tap.start })),
                    items: tap.items,
                    jobs,
                }
            }
        })
    }

    /// The next item; cancel-safe (broadcast receives are).
    async fn next(&mut self) -> Next {
        match self {
            Taps::Frames(rx) => lagged(rx.recv().await, 1, Item::Frame),
            Taps::Session { start, items, jobs } => {
                if let Some(s) = start.take() {
                    return Next::Item(Item::Event(s, None));
                }
                let job = async {
                    match jobs {
                        Some(rx) => rx.recv().await,
                        None => std::future::pending().await,
                    }
                };
                tokio::select! {
                    // A lost item counts as an event and an estimate.
                    r = items.recv() => lagged(r, 3, |i| Item::Event(i.event, i.estimate)),
                    r = job => match r {
                        // The job runner is gone; the estimates go on.
                        Err(broadcast::error::RecvError::Closed) => {
                            *jobs = None;
                            Next::Lost(0)
                        }
                        r => lagged(r, 1, |e| Item::Job(unix_now(), Box::new(e.job))),
                    },
                }
            }
        }
    }
}

/// Why a tap ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reason {
    Request,
    Shutdown,
    Duration,
    /// The writer stopped taking items (an error or the size limit).
    Writer,
    /// The source broadcast closed (the link is gone).
    SourceClosed,
}

/// A running recording's tap side.
struct Run {
    id: i64,
    deadline: Option<tokio::time::Instant>,
    stop: CancellationToken,
    shutdown: CancellationToken,
    counters: Arc<Counters>,
    items: mpsc::Sender<Item>,
}

impl Run {
    async fn tap(&self, mut taps: Taps) -> Reason {
        let deadline = async {
            match self.deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending().await,
            }
        };
        tokio::pin!(deadline);
        loop {
            tokio::select! {
                biased;
                () = self.stop.cancelled() => {
                    return if self.stop_was_shutdown() { Reason::Shutdown } else { Reason::Request };
                }
                () = &mut deadline => return Reason::Duration,
                next = taps.next() => match next {
                    Next::Item(item) => {
                        let weight = item.messages();
                        match self.items.try_send(item) {
                            Ok(()) => {}
                            Err(mpsc::error::TrySendError::Full(_)) => {
                                self.counters.lost.fetch_add(weight, Ordering::Relaxed);
                            }
                            Err(mpsc::error::TrySendError::Closed(_)) => return Reason::Writer,
                        }
                    }
                    Next::Lost(n) => {
                        self.counters.lost.fetch_add(n, Ordering::Relaxed);
                    }
                    Next::Closed => return Reason::SourceClosed,
                },
            }
        }
    }

    /// `stop` is a child of the manager's shutdown token: a cancelled
    /// parent means the daemon is stopping.
    fn stop_was_shutdown(&self) -> bool {
        self.shutdown.is_cancelled()
    }
}

/// Closes the queue, waits for the writer and says how the recording ended.
async fn finish(run: Run, reason: Reason, result: oneshot::Receiver<Outcome>) -> RecordingEnd {
    // Dropping the only sender lets the writer drain the queue and finish.
    drop(run.items);
    let outcome = result.await.unwrap_or(Outcome {
        error: Some("the writer thread ended without an answer".into()),
        size_limit: false,
    });
    let lost = run.counters.lost.load(Ordering::Relaxed);
    let (status, error) = match &outcome.error {
        Some(e) => (RecordingStatus::Failed, Some(e.clone())),
        None => (RecordingStatus::Finished, None),
    };
    let stop_reason = if outcome.error.is_some() {
        "error"
    } else if outcome.size_limit {
        "size_limit"
    } else {
        match reason {
            Reason::Request => "request",
            Reason::Shutdown => "shutdown",
            Reason::Duration => "duration",
            Reason::Writer => "error",
            Reason::SourceClosed => "source_closed",
        }
    };
    RecordingEnd {
        status,
        stopped_at: unix_now(),
        messages: run.counters.messages.load(Ordering::Relaxed),
        bytes: run.counters.bytes.load(Ordering::Relaxed),
        lost,
        stop_reason: stop_reason.into(),
        error,
    }
}

/// A file being written.
enum Output {
    Candump(CandumpWriter<BufWriter<File>>),
    Mcap(Box<McapWriter<BufWriter<File>>>),
}

fn open_sink(
    path: &Path,
    kind: RecordingKind,
    sources: &Sources,
    started_at: f64,
) -> Result<Output, String> {
    let file = File::create_new(path).map_err(|e| e.to_string())?;
    let out = BufWriter::with_capacity(1 << 16, file);
    Ok(match kind {
        RecordingKind::Candump => Output::Candump(CandumpWriter::new(out, &sources.interface)),
        RecordingKind::Mcap => {
            let fingers = sources.link.latest().len();
            let metadata = BTreeMap::from([
                (
                    "handd_version".to_string(),
                    env!("CARGO_PKG_VERSION").to_string(),
                ),
                ("started_at".to_string(), format!("{started_at:.6}")),
                ("fingers".to_string(), fingers.to_string()),
                ("interface".to_string(), sources.interface.clone()),
            ]);
            let w = McapWriter::new(out, fingers, metadata).map_err(|e| e.to_string())?;
            Output::Mcap(Box::new(w))
        }
    })
}

impl Output {
    fn write(&mut self, item: &Item) -> Result<u64, String> {
        match (self, item) {
            (Output::Candump(w), Item::Frame(f)) => {
                w.frame(f).map(|()| 1).map_err(|e| e.to_string())
            }
            (Output::Mcap(w), Item::Job(t, j)) => {
                w.job(*t, j).map(|()| 1).map_err(|e| e.to_string())
            }
            (Output::Mcap(w), Item::Event(event, estimate)) => {
                w.event(event).map_err(|e| e.to_string())?;
                match estimate {
                    Some(e) => w.estimate(e).map(|()| 3).map_err(|e| e.to_string()),
                    None => Ok(1),
                }
            }
            _ => Ok(0),
        }
    }

    fn bytes(&self) -> u64 {
        match self {
            Output::Candump(w) => w.bytes(),
            Output::Mcap(w) => w.bytes(),
        }
    }

    fn flush(&mut self) -> Result<(), String> {
        match self {
            Output::Candump(w) => w.flush().map_err(|e| e.to_string()),
            // MCAP chunks reach the file as they fill.
            Output::Mcap(_) => Ok(()),
        }
    }

    /// Completes the file, syncs it to disk and answers its length.
    fn finish(self) -> Result<u64, String> {
        let (out, n) = match self {
            Output::Candump(w) => w.finish().map_err(|e| e.to_string())?,
            Output::Mcap(w) => w.finish().map_err(|e| e.to_string())?,
        };
        let file = out.into_inner().map_err(|e| e.error().to_string())?;
        file.sync_all().map_err(|e| e.to_string())?;
        Ok(n)
    }
}

/// How a writer ended.
#[derive(Debug)]
struct Outcome {
    error: Option<String>,
    size_limit: bool,
}

/// The writer thread: items from the queue into the file until the queue
/// closes, then the file is completed.
fn write_all(mut sink: Output, mut items: mpsc::Receiver<Item>, counters: &Counters) -> Outcome {
    let mut last_flush = std::time::Instant::now();
    let mut size_limit = false;
    let mut error = None;
    while let Some(item) = items.blocking_recv() {
        match sink.write(&item) {
            Ok(n) => {
                counters.messages.fetch_add(n, Ordering::Relaxed);
            }
            Err(e) => {
                error = Some(e);
                break;
            }
        }
        counters.bytes.store(sink.bytes(), Ordering::Relaxed);
        if sink.bytes() >= MAX_FILE_BYTES {
            size_limit = true;
            break;
        }
        if last_flush.elapsed() >= FLUSH_PERIOD {
            last_flush = std::time::Instant::now();
            if let Err(e) = sink.flush() {
                error = Some(e);
                break;
            }
        }
    }
    // Whatever is still queued is not written: the tap sees the queue closed.
    items.close();
    let lost: u64 = std::iter::from_fn(|| items.try_recv().ok())
        .map(|i| i.messages())
        .sum();
    counters.lost.fetch_add(lost, Ordering::Relaxed);
    match sink.finish() {
        Ok(n) => counters.bytes.store(n, Ordering::Relaxed),
        Err(e) => error = error.or(Some(e)),
    }
    Outcome { error, size_limit }
}
