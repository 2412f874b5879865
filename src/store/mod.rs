//! The daemon's persistence: calibrations, jobs and their
//! results, tares, small settings and the recordings' records, in one
//! SQLite file under the data directory.
//!
//! Every write is one transaction; the journal is WAL with
//! `synchronous=FULL`, so a committed write survives a crash or `kill -9`.
//! The schema is versioned by `PRAGMA user_version` and migrated on open
//! (see `schema.rs`); a database written by a newer handd is refused with
//! [`StoreError::TooNew`], never altered.
//!
//! Times are Unix seconds (f64) passed in by the caller: the store never
//! reads the clock. Numbers are stored as REAL (full f64 precision); vectors,
//! matrices and free-form JSON as TEXT. Non-finite numbers are refused, not
//! stored as null. The API is synchronous and short; async callers use
//! [`on_blocking_thread`] (the HTTP handlers through `api::error::on_store`,
//! the job runner and its jobs, the recorder; only start-up, before the
//! server answers, calls it directly). It must not panic: every failure is a
//! [`StoreError`].

mod recordings;
mod schema;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use rusqlite::{Connection, OptionalExtension, params};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::estimation::calibration::{Calibration, CalibrationError, FeatureSet, FittedRange};
use crate::pipeline::JointCalibration;

pub use recordings::{RecordingEnd, RecordingKind, RecordingRecord, RecordingStatus};
use schema::{CALIBRATION_COLUMNS, JOB_COLUMNS, TARE_COLUMNS};

/// The schema version this code writes: the number of migrations.
pub const SCHEMA_VERSION: i64 = schema::MIGRATIONS.len() as i64;

/// The warning of a calibration stored without its fitted range.
pub const UNKNOWN_RANGE_WARNING: &str = "the range this calibration was fitted on is unknown (it \
     was stored by an older handd): estimates never flag its joint out_of_range; calibrate again \
     to get the check";

/// [`JobFilter::limit`] when none is given, and its maximum.
pub const DEFAULT_JOB_LIMIT: usize = 100;
pub const MAX_JOB_LIMIT: usize = 1000;

/// Everything that can go wrong in the store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("cannot create the data directory {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot open the database {}: {source}", path.display())]
    Open {
        path: PathBuf,
        source: rusqlite::Error,
    },
    #[error(
        "the database has schema version {found}, newer than version {known} that this handd \
         knows; run a newer handd or use another data directory"
    )]
    TooNew { found: i64, known: i64 },
    #[error("the database has schema version {found}, which handd never writes")]
    InvalidVersion { found: i64 },
    #[error("migrating the database to schema version {version} failed: {source}")]
    Migration {
        version: i64,
        source: rusqlite::Error,
    },
    #[error("no {what} with id {id}")]
    NotFound { what: &'static str, id: i64 },
    #[error("job {id} is already {status}; a finished job cannot be changed")]
    InvalidTransition { id: i64, status: JobStatus },
    #[error("invalid {what}: {reason}")]
    Invalid { what: &'static str, reason: String },
    #[error("database error: {0}")]
    Sqlite(#[from] rusqlite::Error),
    #[error("JSON error: {0}")]
    Json(#[from] serde_json::Error),
    /// A call run by [`on_blocking_thread`] did not return (a bug).
    #[error("a storage task failed: {0}")]
    Task(String),
}

/// Runs `f` on `store` on a blocking thread, for async callers: SQLite
/// blocks, and the async workers serve the streams and every other request
/// meanwhile.
pub async fn on_blocking_thread<T, F>(store: &Arc<Store>, f: F) -> Result<T, StoreError>
where
    T: Send + 'static,
    F: FnOnce(&Store) -> Result<T, StoreError> + Send + 'static,
{
    let store = store.clone();
    tokio::task::spawn_blocking(move || f(&store))
        .await
        .map_err(|e| StoreError::Task(e.to_string()))?
}

/// A calibration to store (see `estimation::calibration::Calibration` for
/// the meaning of `features`, `matrix` (3 rows of one coefficient per
/// feature) and `rest` (volts)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewCalibration {
    pub finger: usize,
    pub joint: usize,
    pub created_at: f64,
    pub source: CalibrationSource,
    pub job_id: Option<i64>,
    pub features: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
    pub rest: Vec<f64>,
    pub report: Value,
    /// What the fit saw (`None`: unknown).
    pub fitted_range: Option<FittedRange>,
}

/// Where a calibration came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationSource {
    Job,
    Upload,
}

/// A stored calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationRecord {
    pub id: i64,
    pub finger: usize,
    pub joint: usize,
    pub created_at: f64,
    pub source: CalibrationSource,
    pub job_id: Option<i64>,
    pub active: bool,
    pub features: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
    pub rest: Vec<f64>,
    pub report: Value,
    /// The sensor voltages (relative to `rest`) and angles the fit saw;
    /// `None` for a calibration stored before handd kept them.
    pub fitted_range: Option<FittedRange>,
    /// What a user should know about the calibration (an unknown fitted
    /// range, for one).
    pub warnings: Vec<String>,
}

impl CalibrationRecord {
    /// The calibration the pipeline applies (with its fitted range, when
    /// known).
    /// The map of the stored calibration.
    pub fn calibration(&self) -> Result<Calibration, CalibrationError> {
        let f = FeatureSet::from_names(&self.features)?;
        let c = Calibration::new(f, &self.matrix, self.rest.clone())?;
        match &self.fitted_range {
            Some(r) => c.with_range(r.clone()),
            None => Ok(c),
        }
    }
}

/// A stored calibration as the pipeline uses it: its map and the error its
/// report measured. The one way from a stored record to the live one.
impl TryFrom<&CalibrationRecord> for JointCalibration {
    type Error = CalibrationError;

    fn try_from(c: &CalibrationRecord) -> Result<JointCalibration, CalibrationError> {
        Ok(JointCalibration::with_report(c.calibration()?, &c.report))
    }
}

/// A job's life: queued → running → one of the final three.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl JobStatus {
    /// Succeeded, failed and cancelled jobs never change again.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            JobStatus::Succeeded | JobStatus::Failed | JobStatus::Cancelled
        )
    }

    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }
}

impl std::fmt::Display for JobStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A string that is not a [`JobStatus`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown job status {0:?} (expected queued, running, succeeded, failed or cancelled)")]
pub struct UnknownJobStatus(pub String);

impl std::str::FromStr for JobStatus {
    type Err = UnknownJobStatus;

    fn from_str(s: &str) -> Result<JobStatus, UnknownJobStatus> {
        [
            JobStatus::Queued,
            JobStatus::Running,
            JobStatus::Succeeded,
            JobStatus::Failed,
            JobStatus::Cancelled,
        ]
        .into_iter()
        .find(|status| status.as_str() == s)
        .ok_or_else(|| UnknownJobStatus(s.to_string()))
    }
}

/// Why a job failed: a stable machine-readable code and a message.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JobError {
    pub code: String,
    pub message: String,
}

/// A stored job.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JobRecord {
    pub id: i64,
    pub kind: String,
    pub status: JobStatus,
    pub params: Value,
    pub progress: f64,
    pub message: Option<String>,
    pub result: Option<Value>,
    pub error: Option<JobError>,
    pub created_at: f64,
    pub started_at: Option<f64>,
    pub finished_at: Option<f64>,
}

/// Changes to a job; `None` leaves a field unchanged (`message: Some(None)`
/// clears the message). `progress` is a fraction in [0, 1].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JobUpdate {
    pub status: Option<JobStatus>,
    pub progress: Option<f64>,
    pub message: Option<Option<String>>,
    pub result: Option<Value>,
    pub error: Option<JobError>,
    pub started_at: Option<f64>,
    pub finished_at: Option<f64>,
}

/// Which jobs [`Store::jobs`] lists; `limit` defaults to
/// [`DEFAULT_JOB_LIMIT`] and is capped at [`MAX_JOB_LIMIT`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JobFilter {
    pub status: Option<JobStatus>,
    pub kind: Option<String>,
    pub limit: Option<usize>,
}

/// Rest voltages of one joint's sensors to store (volts, and their standard
/// deviation over the tare window).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewTare {
    pub finger: usize,
    pub joint: usize,
    pub created_at: f64,
    pub job_id: Option<i64>,
    pub volts: Vec<f64>,
    pub volts_std: Vec<f64>,
}

/// A stored tare.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TareRecord {
    pub id: i64,
    pub finger: usize,
    pub joint: usize,
    pub created_at: f64,
    pub job_id: Option<i64>,
    pub volts: Vec<f64>,
    pub volts_std: Vec<f64>,
}

/// The database. `Send + Sync`: calls are serialised by a mutex.
pub struct Store {
    conn: Mutex<Connection>,
    path: Option<PathBuf>,
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Store")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Store {
    /// Opens (or creates) the database at `path`, creating its directory if
    /// missing, and migrates it to [`SCHEMA_VERSION`].
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| StoreError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let conn = Connection::open(path)
            .and_then(|conn| schema::configure(&conn).map(|()| conn))
            .map_err(|source| StoreError::Open {
                path: path.to_path_buf(),
                source,
            })?;
        Store::with_connection(conn, Some(path.to_path_buf()))
    }

    /// A fresh database that lives as long as the store (for tests).
    pub fn open_in_memory() -> Result<Store, StoreError> {
        let conn = Connection::open_in_memory()?;
        schema::configure(&conn)?;
        Store::with_connection(conn, None)
    }

    fn with_connection(mut conn: Connection, path: Option<PathBuf>) -> Result<Store, StoreError> {
        schema::migrate(&mut conn, schema::MIGRATIONS)?;
        Ok(Store {
            conn: Mutex::new(conn),
            path,
        })
    }

    /// The connection; a panic in another caller does not lock the store
    /// out (its transaction was rolled back when it unwound).
    fn conn(&self) -> MutexGuard<'_, Connection> {
        self.conn.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Runs `f` in one transaction, committed only if it succeeds.
    fn write<T>(
        &self,
        f: impl FnOnce(&Connection) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        let mut conn = self.conn();
        let tx = conn.transaction()?;
        let out = f(&tx)?;
        tx.commit()?;
        Ok(out)
    }

    pub fn schema_version(&self) -> Result<i64, StoreError> {
        Ok(schema::user_version(&self.conn())?)
    }

    /// Whether SQLite's `PRAGMA integrity_check` answers "ok".
    pub fn integrity_check(&self) -> Result<bool, StoreError> {
        let answer: String = self
            .conn()
            .query_row("PRAGMA integrity_check", [], |r| r.get(0))?;
        Ok(answer == "ok")
    }

    // --- calibrations -------------------------------------------------

    /// Stores a calibration, inactive.
    pub fn insert_calibration(&self, c: &NewCalibration) -> Result<CalibrationRecord, StoreError> {
        check_calibration(c)?;
        self.write(|conn| insert_calibration(conn, c, c.job_id))
    }

    pub fn calibration(&self, id: i64) -> Result<Option<CalibrationRecord>, StoreError> {
        get_calibration(&self.conn(), id)
    }

    /// All calibrations, oldest first.
    pub fn calibrations(&self) -> Result<Vec<CalibrationRecord>, StoreError> {
        let sql = format!("SELECT {CALIBRATION_COLUMNS} FROM calibrations ORDER BY id");
        collect(&self.conn(), &sql, [], schema::calibration_row)
    }

    /// Makes `id` the active calibration of its (finger, joint), deactivating
    /// the previous one, in one transaction.
    pub fn activate_calibration(&self, id: i64) -> Result<CalibrationRecord, StoreError> {
        self.write(|conn| activate(conn, id))
    }

    /// The active calibrations, at most one per (finger, joint), by finger
    /// then joint.
    pub fn active_calibrations(&self) -> Result<Vec<CalibrationRecord>, StoreError> {
        let sql = format!(
            "SELECT {CALIBRATION_COLUMNS} FROM calibrations WHERE active = 1 ORDER BY finger, joint"
        );
        collect(&self.conn(), &sql, [], schema::calibration_row)
    }

    // --- jobs ---------------------------------------------------------

    /// Stores a new job, queued with progress 0.
    pub fn insert_job(
        &self,
        kind: &str,
        params: &Value,
        created_at: f64,
    ) -> Result<JobRecord, StoreError> {
        finite("job created_at", [created_at])?;
        let params = serde_json::to_string(params)?;
        self.write(|conn| {
            conn.execute(
                "INSERT INTO jobs (kind, status, params, progress, created_at) \
                 VALUES (?1, 'queued', ?2, 0, ?3)",
                params![kind, params, created_at],
            )?;
            let id = conn.last_insert_rowid();
            require(get_job(conn, id)?, "job", id)
        })
    }

    /// Applies `u` to job `id`. A job in a final status cannot be changed
    /// at all ([`StoreError::InvalidTransition`]), so a late writer cannot
    /// resurrect a cancelled job; an empty update of one is a no-op.
    pub fn update_job(&self, id: i64, u: &JobUpdate) -> Result<JobRecord, StoreError> {
        self.write(|conn| update_job(conn, id, u))
    }

    pub fn job(&self, id: i64) -> Result<Option<JobRecord>, StoreError> {
        get_job(&self.conn(), id)
    }

    /// The jobs that match `filter`, newest (last created) first.
    pub fn jobs(&self, filter: &JobFilter) -> Result<Vec<JobRecord>, StoreError> {
        let limit = filter.limit.unwrap_or(DEFAULT_JOB_LIMIT).min(MAX_JOB_LIMIT);
        let sql = format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE (?1 IS NULL OR status = ?1) \
             AND (?2 IS NULL OR kind = ?2) ORDER BY id DESC LIMIT ?3"
        );
        let args = params![filter.status, filter.kind.as_deref(), limit as i64];
        collect(&self.conn(), &sql, args, schema::job_row)
    }

    /// How many jobs there are of each status (statuses without a job are
    /// left out), in one pass over the table.
    pub fn job_counts(&self) -> Result<Vec<(JobStatus, u64)>, StoreError> {
        let conn = self.conn();
        let mut stmt = conn.prepare_cached("SELECT status, COUNT(*) FROM jobs GROUP BY status")?;
        let rows = stmt.query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?;
        let mut out = Vec::new();
        for row in rows {
            let (status, n) = row?;
            // The table's CHECK admits only the five statuses.
            if let Ok(st) = status.parse::<JobStatus>() {
                out.push((st, u64::try_from(n).unwrap_or(0)));
            }
        }
        Ok(out)
    }

    /// At start-up: every job still queued or running is marked failed with
    /// error code "interrupted" and finished at `now`. Returns how many.
    pub fn fail_interrupted_jobs(&self, now: f64) -> Result<usize, StoreError> {
        finite("time", [now])?;
        self.write(|conn| {
            Ok(conn.execute(
                "UPDATE jobs SET status = 'failed', error_code = 'interrupted', \
                 error_message = 'the daemon stopped while the job was ' || status, \
                 finished_at = ?1 WHERE status IN ('queued', 'running')",
                [now],
            )?)
        })
    }

    /// A calibration job's end in one transaction: stores the calibration
    /// (with `job_id` set), activates it if asked, and marks the job
    /// succeeded (progress 1) with the JSON that `result` builds from the
    /// stored calibration. Nothing is stored if the job is already final.
    pub fn finish_calibration_job(
        &self,
        job_id: i64,
        c: &NewCalibration,
        activate: bool,
        finished_at: f64,
        result: impl FnOnce(&CalibrationRecord) -> Value,
    ) -> Result<(CalibrationRecord, JobRecord), StoreError> {
        check_calibration(c)?;
        self.write(|conn| {
            let mut calibration = insert_calibration(conn, c, Some(job_id))?;
            if activate {
                calibration = self::activate(conn, calibration.id)?;
            }
            let update = JobUpdate {
                status: Some(JobStatus::Succeeded),
                progress: Some(1.0),
                result: Some(result(&calibration)),
                finished_at: Some(finished_at),
                ..JobUpdate::default()
            };
            let job = update_job(conn, job_id, &update)?;
            Ok((calibration, job))
        })
    }

    // --- tares --------------------------------------------------------

    pub fn insert_tare(&self, t: &NewTare) -> Result<TareRecord, StoreError> {
        finite("tare created_at", [t.created_at])?;
        finite("tare volts", t.volts.iter().copied())?;
        finite("tare volts_std", t.volts_std.iter().copied())?;
        if t.volts.len() != t.volts_std.len() {
            return Err(invalid(
                "tare",
                format!(
                    "{} volts but {} volts_std",
                    t.volts.len(),
                    t.volts_std.len()
                ),
            ));
        }
        let (volts, volts_std) = (
            serde_json::to_string(&t.volts)?,
            serde_json::to_string(&t.volts_std)?,
        );
        self.write(|conn| {
            check_job_exists(conn, t.job_id)?;
            conn.execute(
                "INSERT INTO tares (finger, joint, created_at, job_id, volts, volts_std) \
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                params![
                    index("finger", t.finger)?,
                    index("joint", t.joint)?,
                    t.created_at,
                    t.job_id,
                    volts,
                    volts_std
                ],
            )?;
            let id = conn.last_insert_rowid();
            let sql = format!("SELECT {TARE_COLUMNS} FROM tares WHERE id = ?1");
            Ok(conn.query_row(&sql, [id], schema::tare_row)?)
        })
    }

    /// The newest (last stored) tare of each (finger, joint), by finger then
    /// joint.
    pub fn latest_tares(&self) -> Result<Vec<TareRecord>, StoreError> {
        let sql = format!(
            "SELECT {TARE_COLUMNS} FROM tares WHERE id IN \
             (SELECT MAX(id) FROM tares GROUP BY finger, joint) ORDER BY finger, joint"
        );
        collect(&self.conn(), &sql, [], schema::tare_row)
    }

    // --- settings -----------------------------------------------------

    pub fn set_setting(&self, key: &str, value: &Value) -> Result<(), StoreError> {
        let value = serde_json::to_string(value)?;
        self.write(|conn| {
            conn.execute(
                "INSERT INTO settings (key, value) VALUES (?1, ?2) \
                 ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                params![key, value],
            )?;
            Ok(())
        })
    }

    pub fn setting(&self, key: &str) -> Result<Option<Value>, StoreError> {
        let text: Option<String> = self
            .conn()
            .query_row("SELECT value FROM settings WHERE key = ?1", [key], |r| {
                r.get(0)
            })
            .optional()?;
        Ok(text.map(|t| serde_json::from_str(&t)).transpose()?)
    }
}

fn invalid(what: &'static str, reason: String) -> StoreError {
    StoreError::Invalid { what, reason }
}

fn require<T>(found: Option<T>, what: &'static str, id: i64) -> Result<T, StoreError> {
    found.ok_or(StoreError::NotFound { what, id })
}

/// A finger or joint index as stored (SQLite has no unsigned 64-bit type).
fn index(what: &'static str, n: usize) -> Result<u32, StoreError> {
    u32::try_from(n).map_err(|_| invalid(what, format!("index {n} is out of range")))
}

/// Refuses the first non-finite value, saying which.
fn finite(what: &'static str, values: impl IntoIterator<Item = f64>) -> Result<(), StoreError> {
    match values.into_iter().enumerate().find(|(_, x)| !x.is_finite()) {
        Some((i, x)) => Err(invalid(
            what,
            format!("entry {i} is {x}, not a finite number"),
        )),
        None => Ok(()),
    }
}

fn check_calibration(c: &NewCalibration) -> Result<(), StoreError> {
    finite("calibration created_at", [c.created_at])?;
    let m = c.features.len();
    let widths: Vec<usize> = c.matrix.iter().map(Vec::len).collect();
    if m == 0 || widths != [m, m, m] {
        return Err(invalid(
            "calibration matrix",
            format!("need 3 rows of {m} (one per feature, at least one), got rows of {widths:?}"),
        ));
    }
    finite(
        "calibration matrix (row-major)",
        c.matrix.iter().flatten().copied(),
    )?;
    finite("calibration rest", c.rest.iter().copied())?;
    if let Some(r) = &c.fitted_range {
        r.validate(c.rest.len())
            .map_err(|e| invalid("calibration fitted_range", e.to_string()))?;
    }
    Ok(())
}

fn collect<T>(
    conn: &Connection,
    sql: &str,
    args: impl rusqlite::Params,
    row: fn(&rusqlite::Row<'_>) -> rusqlite::Result<T>,
) -> Result<Vec<T>, StoreError> {
    let mut stmt = conn.prepare(sql)?;
    let rows = stmt.query_map(args, row)?;
    Ok(rows.collect::<rusqlite::Result<Vec<T>>>()?)
}

fn check_job_exists(conn: &Connection, job_id: Option<i64>) -> Result<(), StoreError> {
    match job_id {
        Some(id) => require(get_job(conn, id)?, "job", id).map(|_| ()),
        None => Ok(()),
    }
}

fn get_calibration(conn: &Connection, id: i64) -> Result<Option<CalibrationRecord>, StoreError> {
    let sql = format!("SELECT {CALIBRATION_COLUMNS} FROM calibrations WHERE id = ?1");
    Ok(conn
        .query_row(&sql, [id], schema::calibration_row)
        .optional()?)
}

fn insert_calibration(
    conn: &Connection,
    c: &NewCalibration,
    job_id: Option<i64>,
) -> Result<CalibrationRecord, StoreError> {
    check_job_exists(conn, job_id)?;
    conn.execute(
        "INSERT INTO calibrations (finger, joint, created_at, source, job_id, features, matrix, rest, report, \
         fitted_range) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
        params![
            index("finger", c.finger)?,
            index("joint", c.joint)?,
            c.created_at,
            c.source,
            job_id,
            serde_json::to_string(&c.features)?,
            serde_json::to_string(&c.matrix)?,
            serde_json::to_string(&c.rest)?,
            serde_json::to_string(&c.report)?,
            c.fitted_range.as_ref().map(serde_json::to_string).transpose()?,
        ],
    )?;
    let id = conn.last_insert_rowid();
    require(get_calibration(conn, id)?, "calibration", id)
}

fn activate(conn: &Connection, id: i64) -> Result<CalibrationRecord, StoreError> {
    let c = require(get_calibration(conn, id)?, "calibration", id)?;
    conn.execute(
        "UPDATE calibrations SET active = 0 WHERE finger = ?1 AND joint = ?2 AND active = 1",
        params![index("finger", c.finger)?, index("joint", c.joint)?],
    )?;
    conn.execute("UPDATE calibrations SET active = 1 WHERE id = ?1", [id])?;
    Ok(CalibrationRecord { active: true, ..c })
}

fn get_job(conn: &Connection, id: i64) -> Result<Option<JobRecord>, StoreError> {
    let sql = format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?1");
    Ok(conn.query_row(&sql, [id], schema::job_row).optional()?)
}

fn update_job(conn: &Connection, id: i64, u: &JobUpdate) -> Result<JobRecord, StoreError> {
    let mut job = require(get_job(conn, id)?, "job", id)?;
    if *u == JobUpdate::default() {
        return Ok(job);
    }
    if job.status.is_final() {
        return Err(StoreError::InvalidTransition {
            id,
            status: job.status,
        });
    }
    if let Some(p) = u.progress {
        if !(0.0..=1.0).contains(&p) {
            return Err(invalid(
                "job progress",
                format!("{p} is not a fraction in [0, 1]"),
            ));
        }
    }
    finite("job times", u.started_at.into_iter().chain(u.finished_at))?;
    job.status = u.status.unwrap_or(job.status);
    job.progress = u.progress.unwrap_or(job.progress);
    job.message = u.message.clone().unwrap_or(job.message);
    job.result = u.result.clone().or(job.result);
    job.error = u.error.clone().or(job.error);
    job.started_at = u.started_at.or(job.started_at);
    job.finished_at = u.finished_at.or(job.finished_at);
    let result = job.result.as_ref().map(serde_json::to_string).transpose()?;
    conn.execute(
        "UPDATE jobs SET status = ?2, progress = ?3, message = ?4, result = ?5, error_code = ?6, \
         error_message = ?7, started_at = ?8, finished_at = ?9 WHERE id = ?1",
        params![
            id,
            job.status,
            job.progress,
            job.message,
            result,
            job.error.as_ref().map(|e| &e.code),
            job.error.as_ref().map(|e| &e.message),
            job.started_at,
            job.finished_at,
        ],
    )?;
    Ok(job)
}
