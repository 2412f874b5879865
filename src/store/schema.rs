//! The SQL schema as numbered migrations, the connection settings, and the
//! row mappers. `PRAGMA user_version` is the number of migrations applied.

use std::time::Duration;

use rusqlite::types::{FromSql, FromSqlError, FromSqlResult, ToSqlOutput, Type, ValueRef};
use rusqlite::{Connection, Row, ToSql, TransactionBehavior};

use super::{
    CalibrationRecord, CalibrationSource, JobError, JobRecord, JobStatus, StoreError, TareRecord,
};

/// Migration `i` takes the schema from version `i` to `i + 1`. Append only:
/// a released step is never edited.
pub(super) const MIGRATIONS: &[&str] = &[
    // 1: calibrations, jobs, tares, settings. JSON columns are TEXT.
    "CREATE TABLE jobs (
        id INTEGER PRIMARY KEY,
        kind TEXT NOT NULL,
        status TEXT NOT NULL
            CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
        params TEXT NOT NULL,
        progress REAL NOT NULL CHECK (progress BETWEEN 0 AND 1),
        message TEXT,
        result TEXT,
        error_code TEXT,
        error_message TEXT,
        created_at REAL NOT NULL,
        started_at REAL,
        finished_at REAL,
        CHECK ((error_code IS NULL) = (error_message IS NULL))
    );
    CREATE INDEX jobs_by_status ON jobs (status);
    CREATE TABLE calibrations (
        id INTEGER PRIMARY KEY,
        finger INTEGER NOT NULL CHECK (finger >= 0),
        joint INTEGER NOT NULL CHECK (joint >= 0),
        created_at REAL NOT NULL,
        source TEXT NOT NULL CHECK (source IN ('job', 'upload')),
        job_id INTEGER REFERENCES jobs (id),
        active INTEGER NOT NULL DEFAULT 0 CHECK (active IN (0, 1)),
        features TEXT NOT NULL,
        matrix TEXT NOT NULL,
        rest TEXT NOT NULL,
        report TEXT NOT NULL
    );
    CREATE UNIQUE INDEX calibrations_one_active ON calibrations (finger, joint) WHERE active = 1;
    CREATE TABLE tares (
        id INTEGER PRIMARY KEY,
        finger INTEGER NOT NULL CHECK (finger >= 0),
        joint INTEGER NOT NULL CHECK (joint >= 0),
        created_at REAL NOT NULL,
        job_id INTEGER REFERENCES jobs (id),
        volts TEXT NOT NULL,
        volts_std TEXT NOT NULL
    );
    CREATE INDEX tares_by_joint ON tares (finger, joint, id);
    CREATE TABLE settings (key TEXT PRIMARY KEY, value TEXT NOT NULL);",
    // 2: recordings of the bus (candump) and of the estimates (MCAP).
    "CREATE TABLE recordings (
        id INTEGER PRIMARY KEY,
        kind TEXT NOT NULL CHECK (kind IN ('candump', 'mcap')),
        file TEXT NOT NULL,
        status TEXT NOT NULL CHECK (status IN ('recording', 'finished', 'failed')),
        started_at REAL NOT NULL,
        stopped_at REAL,
        duration_s REAL CHECK (duration_s > 0),
        messages INTEGER NOT NULL DEFAULT 0 CHECK (messages >= 0),
        bytes INTEGER NOT NULL DEFAULT 0 CHECK (bytes >= 0),
        lost INTEGER NOT NULL DEFAULT 0 CHECK (lost >= 0),
        stop_reason TEXT,
        error TEXT,
        CHECK ((status = 'recording') = (stopped_at IS NULL))
    );
    CREATE INDEX recordings_by_status ON recordings (status);",
    // 3: the domain each calibration was fitted on (JSON, see
    // `estimation::calibration::FittedRange`); NULL for older rows, whose
    // domain is unknown.
    "ALTER TABLE calibrations ADD COLUMN fitted_range TEXT;",
];

/// Crash safety and concurrency settings, applied on every open.
pub(super) fn configure(conn: &Connection) -> rusqlite::Result<()> {
    conn.busy_timeout(Duration::from_secs(5))?;
    // Answers the mode in force ("memory" for an in-memory database).
    conn.pragma_update_and_check(None, "journal_mode", "WAL", |r| r.get::<_, String>(0))?;
    conn.pragma_update(None, "synchronous", "FULL")?;
    conn.pragma_update(None, "foreign_keys", "ON")
}

pub(super) fn user_version(conn: &Connection) -> rusqlite::Result<i64> {
    conn.pragma_query_value(None, "user_version", |r| r.get(0))
}

/// Applies the missing `steps`, each in its own immediate transaction that
/// re-reads the version, so two processes opening at once do not collide.
pub(super) fn migrate(conn: &mut Connection, steps: &[&str]) -> Result<(), StoreError> {
    let known = steps.len() as i64;
    loop {
        let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
        let found = user_version(&tx)?;
        if found > known {
            return Err(StoreError::TooNew { found, known });
        }
        if found < 0 {
            return Err(StoreError::InvalidVersion { found });
        }
        if found == known {
            return Ok(());
        }
        let version = found + 1;
        let failed = |source| StoreError::Migration { version, source };
        tx.execute_batch(steps[found as usize]).map_err(failed)?;
        tx.pragma_update(None, "user_version", version)
            .map_err(failed)?;
        tx.commit().map_err(failed)?;
    }
}

/// A finger or joint index (stored as u32, see `super::index`).
fn index(row: &Row<'_>, idx: usize) -> rusqlite::Result<usize> {
    Ok(row.get::<_, u32>(idx)? as usize)
}

/// A JSON TEXT column, decoded into `T`.
fn json<T: serde::de::DeserializeOwned>(row: &Row<'_>, idx: usize) -> rusqlite::Result<T> {
    let text: String = row.get(idx)?;
    serde_json::from_str(&text)
        .map_err(|e| rusqlite::Error::FromSqlConversionFailure(idx, Type::Text, Box::new(e)))
}

pub(super) const CALIBRATION_COLUMNS: &str = "id, finger, joint, created_at, source, job_id, \
     active, features, matrix, rest, report, fitted_range";

pub(super) fn calibration_row(row: &Row<'_>) -> rusqlite::Result<CalibrationRecord> {
    let range: Option<String> = row.get(11)?;
    let fitted_range = match range {
        Some(_) => Some(json(row, 11)?),
        None => None,
    };
    let warnings = match fitted_range {
        Some(_) => Vec::new(),
        None => vec![super::UNKNOWN_RANGE_WARNING.to_string()],
    };
    Ok(CalibrationRecord {
        id: row.get(0)?,
        finger: index(row, 1)?,
        joint: index(row, 2)?,
        created_at: row.get(3)?,
        source: row.get(4)?,
        job_id: row.get(5)?,
        active: row.get(6)?,
        features: json(row, 7)?,
        matrix: json(row, 8)?,
        rest: json(row, 9)?,
        report: json(row, 10)?,
        fitted_range,
        warnings,
    })
}

pub(super) const JOB_COLUMNS: &str = "id, kind, status, params, progress, message, result, \
     error_code, error_message, created_at, started_at, finished_at";

pub(super) fn job_row(row: &Row<'_>) -> rusqlite::Result<JobRecord> {
    let result: Option<String> = row.get(6)?;
    let error = match (row.get(7)?, row.get(8)?) {
        (Some(code), Some(message)) => Some(JobError { code, message }),
        _ => None,
    };
    Ok(JobRecord {
        id: row.get(0)?,
        kind: row.get(1)?,
        status: row.get(2)?,
        params: json(row, 3)?,
        progress: row.get(4)?,
        message: row.get(5)?,
        result: match result {
            Some(_) => Some(json(row, 6)?),
            None => None,
        },
        error,
        created_at: row.get(9)?,
        started_at: row.get(10)?,
        finished_at: row.get(11)?,
    })
}

pub(super) const TARE_COLUMNS: &str = "id, finger, joint, created_at, job_id, volts, volts_std";

pub(super) fn tare_row(row: &Row<'_>) -> rusqlite::Result<TareRecord> {
    Ok(TareRecord {
        id: row.get(0)?,
        finger: index(row, 1)?,
        joint: index(row, 2)?,
        created_at: row.get(3)?,
        job_id: row.get(4)?,
        volts: json(row, 5)?,
        volts_std: json(row, 6)?,
    })
}

impl ToSql for JobStatus {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(self.as_str().into())
    }
}

impl FromSql for JobStatus {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        value
            .as_str()?
            .parse()
            .map_err(|e| FromSqlError::Other(Box::new(e)))
    }
}

impl CalibrationSource {
    fn as_str(self) -> &'static str {
        match self {
            CalibrationSource::Job => "job",
            CalibrationSource::Upload => "upload",
        }
    }
}

impl ToSql for CalibrationSource {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(self.as_str().into())
    }
}

impl FromSql for CalibrationSource {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        match value.as_str()? {
            "job" => Ok(CalibrationSource::Job),
            "upload" => Ok(CalibrationSource::Upload),
            other => Err(FromSqlError::Other(
                format!("unknown calibration source {other:?}").into(),
            )),
        }
    }
}
