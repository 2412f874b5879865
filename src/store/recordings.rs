//! The `recordings` table: one row per recording of the bus (candump log)
//! or of the estimates (MCAP), whose file lives in the data directory's
//! `recordings/` folder.
//!
//! A row is inserted `recording` when the recording starts and written once
//! more when it ends (`finished` or `failed`), with its counts; a final row
//! never changes again. Rows left `recording` by a daemon that died are
//! marked `failed` at the next start (their files are kept). Times are Unix
//! seconds passed in by the caller.

use rusqlite::types::{FromSql, FromSqlError, FromSqlResult, ToSqlOutput, ValueRef};
use rusqlite::{Connection, OptionalExtension, Row, ToSql, params};
use serde::{Deserialize, Serialize};

use super::{Store, StoreError, collect, finite, invalid, require};

/// What a recording holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingKind {
    /// Every frame on the bus, in `candump -l` format.
    Candump,
    /// The estimates, joint deflections and job events, in MCAP.
    Mcap,
}

impl RecordingKind {
    pub fn as_str(self) -> &'static str {
        match self {
            RecordingKind::Candump => "candump",
            RecordingKind::Mcap => "mcap",
        }
    }

    /// The file name extension (without the dot).
    pub fn extension(self) -> &'static str {
        match self {
            RecordingKind::Candump => "log",
            RecordingKind::Mcap => "mcap",
        }
    }
}

/// A recording's life: recording → finished | failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingStatus {
    Recording,
    Finished,
    Failed,
}

impl RecordingStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            RecordingStatus::Recording => "recording",
            RecordingStatus::Finished => "finished",
            RecordingStatus::Failed => "failed",
        }
    }
}

/// A stored recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingRecord {
    pub id: i64,
    pub kind: RecordingKind,
    /// The file's name in the recordings folder.
    pub file: String,
    pub status: RecordingStatus,
    pub started_at: f64,
    pub stopped_at: Option<f64>,
    /// The requested length, s (`None`: until stopped).
    pub duration_s: Option<f64>,
    /// Frames (candump) or messages (MCAP) written.
    pub messages: u64,
    /// The file's size, bytes.
    pub bytes: u64,
    /// Frames or messages that never reached the file (the recorder fell
    /// behind).
    pub lost: u64,
    /// `request`, `duration`, `shutdown`, `size_limit`, `error` or
    /// `interrupted`.
    pub stop_reason: Option<String>,
    pub error: Option<String>,
}

/// How a recording ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingEnd {
    pub status: RecordingStatus,
    pub stopped_at: f64,
    pub messages: u64,
    pub bytes: u64,
    pub lost: u64,
    pub stop_reason: String,
    pub error: Option<String>,
}

const COLUMNS: &str = "id, kind, file, status, started_at, stopped_at, duration_s, messages, \
     bytes, lost, stop_reason, error";

fn row(row: &Row<'_>) -> rusqlite::Result<RecordingRecord> {
    Ok(RecordingRecord {
        id: row.get(0)?,
        kind: row.get(1)?,
        file: row.get(2)?,
        status: row.get(3)?,
        started_at: row.get(4)?,
        stopped_at: row.get(5)?,
        duration_s: row.get(6)?,
        messages: row.get::<_, i64>(7)?.max(0) as u64,
        bytes: row.get::<_, i64>(8)?.max(0) as u64,
        lost: row.get::<_, i64>(9)?.max(0) as u64,
        stop_reason: row.get(10)?,
        error: row.get(11)?,
    })
}

fn get(conn: &Connection, id: i64) -> Result<Option<RecordingRecord>, StoreError> {
    let sql = format!("SELECT {COLUMNS} FROM recordings WHERE id = ?1");
    Ok(conn.query_row(&sql, [id], row).optional()?)
}

/// A count as SQLite stores it (i64).
fn count(n: u64) -> i64 {
    i64::try_from(n).unwrap_or(i64::MAX)
}

impl Store {
    /// Stores a new recording, `recording`, named `recording-<id>.<ext>`.
    pub fn insert_recording(
        &self,
        kind: RecordingKind,
        started_at: f64,
        duration_s: Option<f64>,
    ) -> Result<RecordingRecord, StoreError> {
        finite(
            "recording times",
            [started_at].into_iter().chain(duration_s),
        )?;
        if duration_s.is_some_and(|d| d <= 0.0) {
            return Err(invalid("recording duration_s", "must be positive".into()));
        }
        self.write(|conn| {
            conn.execute(
                "INSERT INTO recordings (kind, file, status, started_at, duration_s) \
                 VALUES (?1, '', 'recording', ?2, ?3)",
                params![kind, started_at, duration_s],
            )?;
            let id = conn.last_insert_rowid();
            let file = format!("recording-{id}.{}", kind.extension());
            conn.execute(
                "UPDATE recordings SET file = ?2 WHERE id = ?1",
                params![id, file],
            )?;
            require(get(conn, id)?, "recording", id)
        })
    }

    /// Writes a recording's end. Only a `recording` row can end, once.
    pub fn finish_recording(
        &self,
        id: i64,
        end: &RecordingEnd,
    ) -> Result<RecordingRecord, StoreError> {
        finite("recording stopped_at", [end.stopped_at])?;
        if end.status == RecordingStatus::Recording {
            return Err(invalid("recording end", "the status must be final".into()));
        }
        self.write(|conn| {
            let r = require(get(conn, id)?, "recording", id)?;
            if r.status != RecordingStatus::Recording {
                return Err(invalid(
                    "recording end",
                    format!("recording {id} has already {}", r.status.as_str()),
                ));
            }
            conn.execute(
                "UPDATE recordings SET status = ?2, stopped_at = ?3, messages = ?4, bytes = ?5, \
                 lost = ?6, stop_reason = ?7, error = ?8 WHERE id = ?1",
                params![
                    id,
                    end.status,
                    end.stopped_at,
                    count(end.messages),
                    count(end.bytes),
                    count(end.lost),
                    end.stop_reason,
                    end.error,
                ],
            )?;
            require(get(conn, id)?, "recording", id)
        })
    }

    pub fn recording(&self, id: i64) -> Result<Option<RecordingRecord>, StoreError> {
        get(&self.conn(), id)
    }

    /// Every recording, newest first.
    pub fn recordings(&self) -> Result<Vec<RecordingRecord>, StoreError> {
        let sql = format!("SELECT {COLUMNS} FROM recordings ORDER BY id DESC");
        collect(&self.conn(), &sql, [], row)
    }

    /// The recordings still `recording` (at start-up: those a stopped daemon
    /// left behind).
    pub fn unfinished_recordings(&self) -> Result<Vec<RecordingRecord>, StoreError> {
        let sql =
            format!("SELECT {COLUMNS} FROM recordings WHERE status = 'recording' ORDER BY id");
        collect(&self.conn(), &sql, [], row)
    }
}

impl ToSql for RecordingKind {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(self.as_str().into())
    }
}

impl FromSql for RecordingKind {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        match value.as_str()? {
            "candump" => Ok(RecordingKind::Candump),
            "mcap" => Ok(RecordingKind::Mcap),
            other => Err(FromSqlError::Other(
                format!("unknown recording kind {other:?}").into(),
            )),
        }
    }
}

impl ToSql for RecordingStatus {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(self.as_str().into())
    }
}

impl FromSql for RecordingStatus {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        match value.as_str()? {
            "recording" => Ok(RecordingStatus::Recording),
            "finished" => Ok(RecordingStatus::Finished),
            "failed" => Ok(RecordingStatus::Failed),
            other => Err(FromSqlError::Other(
                format!("unknown recording status {other:?}").into(),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn end(status: RecordingStatus, reason: &str) -> RecordingEnd {
        RecordingEnd {
            status,
            stopped_at: 1_800_000_010.25,
            messages: 8123,
            bytes: 1 << 33,
            lost: 3,
            stop_reason: reason.into(),
            error: None,
        }
    }

    #[test]
    fn a_recording_is_named_by_its_id_and_ends_once() {
        let s = Store::open_in_memory().unwrap();
        let a = s
            .insert_recording(RecordingKind::Candump, 1_800_000_000.5, Some(2.0))
            .unwrap();
        let b = s
            .insert_recording(RecordingKind::Mcap, 1_800_000_001.0, None)
            .unwrap();
        assert_eq!(a.file, format!("recording-{}.log", a.id));
        assert_eq!(b.file, format!("recording-{}.mcap", b.id));
        assert_eq!(a.status, RecordingStatus::Recording);
        assert_eq!(
            (a.stopped_at, a.messages, a.duration_s),
            (None, 0, Some(2.0))
        );
        assert_eq!(
            s.unfinished_recordings().unwrap(),
            vec![a.clone(), b.clone()]
        );

        let done = s
            .finish_recording(a.id, &end(RecordingStatus::Finished, "duration"))
            .unwrap();
        assert_eq!(done.status, RecordingStatus::Finished);
        assert_eq!(
            (done.stopped_at, done.messages, done.bytes, done.lost),
            (Some(1_800_000_010.25), 8123, 1 << 33, 3)
        );
        assert_eq!(done.stop_reason.as_deref(), Some("duration"));
        assert_eq!(s.recording(a.id).unwrap(), Some(done.clone()));
        // Newest first.
        assert_eq!(
            s.recordings()
                .unwrap()
                .iter()
                .map(|r| r.id)
                .collect::<Vec<_>>(),
            vec![b.id, a.id]
        );
        assert_eq!(s.unfinished_recordings().unwrap(), vec![b]);
        let again = s.finish_recording(a.id, &end(RecordingStatus::Failed, "error"));
        assert!(
            matches!(again, Err(StoreError::Invalid { .. })),
            "{again:?}"
        );
        assert_eq!(s.recording(a.id).unwrap(), Some(done));
        assert!(matches!(
            s.finish_recording(999, &end(RecordingStatus::Failed, "error")),
            Err(StoreError::NotFound { id: 999, .. })
        ));
    }

    #[test]
    fn bad_values_are_refused() {
        let s = Store::open_in_memory().unwrap();
        for d in [Some(0.0), Some(-1.0), Some(f64::NAN)] {
            assert!(s.insert_recording(RecordingKind::Mcap, 1.0, d).is_err());
        }
        assert!(
            s.insert_recording(RecordingKind::Mcap, f64::INFINITY, None)
                .is_err()
        );
        let r = s.insert_recording(RecordingKind::Mcap, 1.0, None).unwrap();
        let still = end(RecordingStatus::Recording, "request");
        assert!(s.finish_recording(r.id, &still).is_err());
        assert_eq!(s.recordings().unwrap().len(), 1);
    }

    #[test]
    fn a_version_1_database_gains_the_table_and_keeps_its_rows() {
        let mut conn = Connection::open_in_memory().unwrap();
        super::super::schema::migrate(&mut conn, &super::super::schema::MIGRATIONS[..1]).unwrap();
        conn.execute(
            "INSERT INTO settings (key, value) VALUES ('model', '\"hand\"')",
            [],
        )
        .unwrap();
        super::super::schema::migrate(&mut conn, super::super::schema::MIGRATIONS).unwrap();
        let v: String = conn
            .query_row("SELECT value FROM settings WHERE key = 'model'", [], |r| {
                r.get(0)
            })
            .unwrap();
        assert_eq!(v, "\"hand\"");
        let n: i64 = conn
            .query_row("SELECT COUNT(*) FROM recordings", [], |r| r.get(0))
            .unwrap();
        assert_eq!(n, 0);
    }
}
