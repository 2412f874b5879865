use std::path::PathBuf;

use serde_json::json;

use crate::estimation::calibration::FittedRange;

use super::*;

/// A directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir =
            std::env::temp_dir().join(format!("handd-store-{name}-{}-{nanos}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Values that lose their last bits if stored with less than f64 precision.
fn new_calibration(finger: usize, joint: usize) -> NewCalibration {
    NewCalibration {
        finger,
        joint,
        created_at: 1_700_000_000.123_456_7,
        source: CalibrationSource::Upload,
        job_id: None,
        features: vec!["V0".into(), "V1".into()],
        matrix: vec![
            vec![0.1 + 0.2, -2.5e-7],
            vec![1.0 / 3.0, 0.0],
            vec![5e-324, 12_345.678_901_234_567],
        ],
        rest: vec![1.65, 1.650_000_000_000_000_1],
        report: json!({"rms_deg": [0.5, 0.25, 1.0], "method": "cholesky"}),
        fitted_range: Some(FittedRange {
            sensor_v: vec![[-0.1 - 0.2, 0.3], [-1e-300, 0.4]],
            angles: [[-0.1, 1.0 / 3.0], [0.0, 0.7], [-0.05, 0.05]],
        }),
    }
}

fn store() -> Store {
    Store::open_in_memory().expect("in-memory store")
}

fn to(status: JobStatus) -> JobUpdate {
    JobUpdate {
        status: Some(status),
        ..JobUpdate::default()
    }
}

/// The message of the error that `r` must be.
fn fail<T: std::fmt::Debug>(r: Result<T, StoreError>) -> String {
    r.expect_err("an error").to_string()
}

fn keys(value: impl serde::Serialize) -> String {
    match serde_json::to_value(value) {
        Ok(Value::Object(map)) => map.keys().cloned().collect::<Vec<_>>().join(","),
        other => panic!("not an object: {other:?}"),
    }
}

#[test]
fn store_is_send_sync_and_debug() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Store>();
    assert_eq!(format!("{:?}", store()), "Store { path: None, .. }");
}

#[test]
fn calibration_round_trip() {
    let s = store();
    let record = s.insert_calibration(&new_calibration(1, 2)).unwrap();
    let c = new_calibration(1, 2);
    let expected = CalibrationRecord {
        id: 1,
        finger: 1,
        joint: 2,
        created_at: c.created_at,
        source: CalibrationSource::Upload,
        job_id: None,
        active: false,
        features: c.features,
        matrix: c.matrix,
        rest: c.rest,
        report: c.report,
        fitted_range: c.fitted_range,
        warnings: Vec::new(),
    };
    assert_eq!(record, expected);
    assert_eq!(s.calibration(1).unwrap(), Some(expected.clone()));
    assert_eq!(s.calibrations().unwrap(), vec![expected.clone()]);
    assert_eq!(s.calibration(2).unwrap(), None);
    let want = "id,finger,joint,created_at,source,job_id,active,features,matrix,rest,report,\
                fitted_range,warnings";
    assert_eq!(keys(&expected), want);
    assert_eq!(serde_json::to_value(&expected).unwrap()["source"], "upload");
}

#[test]
fn activation_keeps_one_per_joint() {
    let s = store();
    let a = s.insert_calibration(&new_calibration(0, 1)).unwrap().id;
    let b = s.insert_calibration(&new_calibration(0, 1)).unwrap().id;
    let c = s.insert_calibration(&new_calibration(1, 1)).unwrap().id;
    assert!(s.activate_calibration(a).unwrap().active);
    s.activate_calibration(c).unwrap();
    s.activate_calibration(b).unwrap();
    let active = |s: &Store| -> Vec<i64> {
        s.active_calibrations()
            .unwrap()
            .iter()
            .map(|r| r.id)
            .collect()
    };
    assert_eq!(active(&s), vec![b, c]);
    assert!(!s.calibration(a).unwrap().unwrap().active);
    s.activate_calibration(b).unwrap();
    assert_eq!(active(&s), vec![b, c]);
    assert_eq!(
        fail(s.activate_calibration(99)),
        "no calibration with id 99"
    );
    assert_eq!(active(&s), vec![b, c]);
    // The partial unique index refuses a second active one per joint.
    let raw = s.conn().execute("UPDATE calibrations SET active = 1", []);
    assert!(raw.is_err(), "{raw:?}");
    assert_eq!(active(&s), vec![b, c]);
}

#[test]
fn non_finite_and_misshapen_calibrations_are_refused() {
    let s = store();
    let mut c = new_calibration(0, 0);
    c.matrix[1][1] = f64::NAN;
    let want = "invalid calibration matrix (row-major): entry 3 is NaN, not a finite number";
    assert_eq!(fail(s.insert_calibration(&c)), want);
    let mut c = new_calibration(0, 0);
    c.rest[0] = f64::INFINITY;
    let want = "invalid calibration rest: entry 0 is inf, not a finite number";
    assert_eq!(fail(s.insert_calibration(&c)), want);
    let mut c = new_calibration(0, 0);
    c.matrix.pop();
    let want = "invalid calibration matrix: need 3 rows of 2 (one per feature, at least one), got rows of [2, 2]";
    assert_eq!(fail(s.insert_calibration(&c)), want);
    assert_eq!(s.calibrations().unwrap(), vec![]);
}

#[test]
fn job_round_trip_and_listing() {
    let s = store();
    let params = json!({"finger": 0, "duration_s": 12.5});
    let mut expected = JobRecord {
        id: 1,
        kind: "calibration".into(),
        status: JobStatus::Queued,
        params: params.clone(),
        progress: 0.0,
        message: None,
        result: None,
        error: None,
        created_at: 100.25,
        started_at: None,
        finished_at: None,
    };
    assert_eq!(
        s.insert_job("calibration", &params, 100.25).unwrap(),
        expected
    );
    let message = Some(Some("recording".into()));
    let running = JobUpdate {
        progress: Some(0.3),
        message,
        started_at: Some(101.5),
        ..to(JobStatus::Running)
    };
    s.update_job(1, &running).unwrap();
    let result = Some(json!({"rms": [0.1, 0.2]}));
    let done = JobUpdate {
        message: Some(None),
        result,
        finished_at: Some(110.0),
        ..to(JobStatus::Succeeded)
    };
    let job = s.update_job(1, &done).unwrap();
    expected.status = JobStatus::Succeeded;
    expected.progress = 0.3;
    expected.result = Some(json!({"rms": [0.1, 0.2]}));
    (expected.started_at, expected.finished_at) = (Some(101.5), Some(110.0));
    assert_eq!(job, expected);
    assert_eq!(s.job(1).unwrap(), Some(expected.clone()));
    let want =
        "id,kind,status,params,progress,message,result,error,created_at,started_at,finished_at";
    assert_eq!(keys(&expected), want);

    s.insert_job("tare", &json!({}), 200.0).unwrap();
    s.insert_job("calibration", &json!({}), 300.0).unwrap();
    let ids = |status, kind: Option<&str>, limit| -> Vec<i64> {
        let filter = JobFilter {
            status,
            kind: kind.map(String::from),
            limit,
        };
        s.jobs(&filter).unwrap().iter().map(|j| j.id).collect()
    };
    assert_eq!(ids(None, None, None), vec![3, 2, 1]);
    assert_eq!(ids(None, Some("calibration"), None), vec![3, 1]);
    assert_eq!(ids(Some(JobStatus::Queued), None, None), vec![3, 2]);
    assert_eq!(ids(None, None, Some(1)), vec![3]);
    assert_eq!(s.job(4).unwrap(), None);
    assert_eq!(fail(s.update_job(4, &running)), "no job with id 4");
}

#[test]
fn job_counts_are_exact_past_any_listing_limit() {
    let s = store();
    assert_eq!(s.job_counts().unwrap(), vec![]);
    // More queued jobs than one listing returns, then 3 of them cancelled
    // and 2 run to success.
    let n = MAX_JOB_LIMIT + 7;
    for i in 0..n {
        s.insert_job("tare", &json!({}), i as f64).unwrap();
    }
    for id in 1..=3 {
        s.update_job(id, &to(JobStatus::Cancelled)).unwrap();
    }
    for id in 4..=5 {
        s.update_job(id, &to(JobStatus::Running)).unwrap();
        s.update_job(id, &to(JobStatus::Succeeded)).unwrap();
    }
    let mut counts = s.job_counts().unwrap();
    counts.sort_by_key(|(st, _)| st.as_str());
    assert_eq!(
        counts,
        vec![
            (JobStatus::Cancelled, 3),
            (JobStatus::Queued, (n - 5) as u64),
            (JobStatus::Succeeded, 2),
        ]
    );
}

#[test]
fn job_status_strings() {
    let names = ["queued", "running", "succeeded", "failed", "cancelled"];
    for name in names {
        let status: JobStatus = name.parse().unwrap();
        assert_eq!(
            (status.as_str(), serde_json::to_value(status).unwrap()),
            (name, json!(name))
        );
    }
    let finals: Vec<bool> = names
        .iter()
        .map(|s| s.parse::<JobStatus>().unwrap().is_final())
        .collect();
    assert_eq!(finals, vec![false, false, true, true, true]);
    assert_eq!(
        "done".parse::<JobStatus>(),
        Err(UnknownJobStatus("done".into()))
    );
}

#[test]
fn final_jobs_cannot_change() {
    let s = store();
    let id = s.insert_job("calibration", &json!({}), 1.0).unwrap().id;
    let bad = JobUpdate {
        progress: Some(1.5),
        ..JobUpdate::default()
    };
    assert_eq!(
        fail(s.update_job(id, &bad)),
        "invalid job progress: 1.5 is not a fraction in [0, 1]"
    );
    let cancel = JobUpdate {
        finished_at: Some(2.0),
        ..to(JobStatus::Cancelled)
    };
    let cancelled = s.update_job(id, &cancel).unwrap();
    let want = "job 1 is already cancelled; a finished job cannot be changed";
    assert_eq!(fail(s.update_job(id, &to(JobStatus::Succeeded))), want);
    assert_eq!(fail(s.update_job(id, &to(JobStatus::Running))), want);
    let progress = JobUpdate {
        progress: Some(0.9),
        ..JobUpdate::default()
    };
    let late = s.update_job(id, &progress);
    assert!(matches!(
        late,
        Err(StoreError::InvalidTransition {
            id: 1,
            status: JobStatus::Cancelled
        })
    ));
    assert_eq!(s.update_job(id, &JobUpdate::default()).unwrap(), cancelled);
    assert_eq!(s.job(id).unwrap(), Some(cancelled));
}

#[test]
fn interrupted_jobs_fail_at_start_up() {
    let s = store();
    let queued = s.insert_job("tare", &json!({}), 1.0).unwrap().id;
    let running = s.insert_job("calibration", &json!({}), 2.0).unwrap().id;
    let done = s.insert_job("tare", &json!({}), 3.0).unwrap().id;
    s.update_job(running, &to(JobStatus::Running)).unwrap();
    let done_before = s.update_job(done, &to(JobStatus::Succeeded)).unwrap();
    assert_eq!(s.fail_interrupted_jobs(50.0).unwrap(), 2);
    for (id, was) in [(queued, "queued"), (running, "running")] {
        let job = s.job(id).unwrap().unwrap();
        let message = format!("the daemon stopped while the job was {was}");
        let error = Some(JobError {
            code: "interrupted".into(),
            message,
        });
        assert_eq!(
            (job.status, job.finished_at, job.error),
            (JobStatus::Failed, Some(50.0), error)
        );
    }
    assert_eq!(s.job(done).unwrap(), Some(done_before));
    assert_eq!(s.fail_interrupted_jobs(60.0).unwrap(), 0);
}

#[test]
fn finishing_a_calibration_job_is_one_transaction() {
    let s = store();
    let previous = s.insert_calibration(&new_calibration(0, 1)).unwrap().id;
    s.activate_calibration(previous).unwrap();
    let job = s.insert_job("calibration", &json!({}), 1.0).unwrap().id;
    let c = new_calibration(0, 1);
    let (cal, rec) = s
        .finish_calibration_job(job, &c, true, 9.0, |c| json!({"calibration_id": c.id}))
        .unwrap();
    assert_eq!((cal.id, cal.job_id, cal.active), (2, Some(job), true));
    assert_eq!(s.calibration(2).unwrap(), Some(cal));
    assert_eq!(
        (rec.status, rec.progress, rec.finished_at),
        (JobStatus::Succeeded, 1.0, Some(9.0))
    );
    assert_eq!(rec.result, Some(json!({"calibration_id": 2})));
    assert!(!s.calibration(previous).unwrap().unwrap().active);

    // A cancelled job: the calibration's insert and activation roll back.
    let job = s.insert_job("calibration", &json!({}), 10.0).unwrap().id;
    s.update_job(job, &to(JobStatus::Cancelled)).unwrap();
    let late = s.finish_calibration_job(job, &c, true, 11.0, |_| json!(null));
    assert_eq!(
        fail(late),
        "job 2 is already cancelled; a finished job cannot be changed"
    );
    let ids: Vec<(i64, bool)> = s
        .calibrations()
        .unwrap()
        .iter()
        .map(|c| (c.id, c.active))
        .collect();
    assert_eq!(ids, vec![(1, false), (2, true)]);
    let missing = s.finish_calibration_job(99, &c, false, 11.0, |_| json!(null));
    assert_eq!(fail(missing), "no job with id 99");
}

#[test]
fn latest_tares_per_joint() {
    let s = store();
    let tare = |finger, joint, created_at, v: f64| NewTare {
        finger,
        joint,
        created_at,
        job_id: None,
        volts: vec![v, v + 0.1],
        volts_std: vec![1e-4, 2e-4],
    };
    s.insert_tare(&tare(0, 1, 1.0, 1.5)).unwrap();
    let newer = s.insert_tare(&tare(0, 1, 2.0, 1.6)).unwrap();
    let other = s.insert_tare(&tare(1, 0, 3.0, 1.7)).unwrap();
    let (volts, volts_std) = (vec![1.6, 1.6 + 0.1], vec![1e-4, 2e-4]);
    let expected = TareRecord {
        id: 2,
        finger: 0,
        joint: 1,
        created_at: 2.0,
        job_id: None,
        volts,
        volts_std,
    };
    assert_eq!(newer, expected);
    assert_eq!(s.latest_tares().unwrap(), vec![expected, other]);
    let want = "invalid tare volts: entry 0 is NaN, not a finite number";
    assert_eq!(fail(s.insert_tare(&tare(0, 0, 4.0, f64::NAN))), want);
    let mut bad = tare(0, 0, 4.0, 1.0);
    bad.volts_std.pop();
    assert_eq!(
        fail(s.insert_tare(&bad)),
        "invalid tare: 2 volts but 1 volts_std"
    );
    bad = NewTare {
        job_id: Some(7),
        ..tare(0, 0, 4.0, 1.0)
    };
    assert_eq!(fail(s.insert_tare(&bad)), "no job with id 7");
    assert_eq!(s.latest_tares().unwrap().len(), 2);
}

#[test]
fn settings_round_trip() {
    let s = store();
    assert_eq!(s.setting("model").unwrap(), None);
    s.set_setting("model", &json!({"fingers": []})).unwrap();
    s.set_setting("model", &json!({"fingers": [{"name": "f0"}]}))
        .unwrap();
    assert_eq!(
        s.setting("model").unwrap(),
        Some(json!({"fingers": [{"name": "f0"}]}))
    );
}

#[test]
fn reopening_after_a_crash_keeps_everything() {
    let dir = TempDir::new("reopen");
    let path = dir.0.join("data").join("handd.db");
    let first = Store::open(&path).unwrap();
    let cal = first.insert_calibration(&new_calibration(0, 1)).unwrap();
    let cal = first.activate_calibration(cal.id).unwrap();
    let job = first
        .insert_job("calibration", &json!({"x": 1}), 5.0)
        .unwrap();
    let tare = NewTare {
        finger: 0,
        joint: 1,
        created_at: 6.0,
        job_id: Some(job.id),
        volts: vec![1.2],
        volts_std: vec![0.0],
    };
    let tare = first.insert_tare(&tare).unwrap();
    first.set_setting("model", &json!("hand")).unwrap();
    // As after `kill -9`: never closed, the WAL never checkpointed.
    std::mem::forget(first);

    let s = Store::open(&path).unwrap();
    assert_eq!(s.active_calibrations().unwrap(), vec![cal]);
    assert_eq!(s.jobs(&JobFilter::default()).unwrap(), vec![job]);
    assert_eq!(s.latest_tares().unwrap(), vec![tare]);
    assert_eq!(s.setting("model").unwrap(), Some(json!("hand")));
    assert_eq!(
        (s.schema_version().unwrap(), s.integrity_check().unwrap()),
        (SCHEMA_VERSION, true)
    );
    let pragma = |name: &str| -> String {
        let sql = format!("PRAGMA {name}");
        s.conn()
            .query_row(&sql, [], |r| r.get::<_, rusqlite::types::Value>(0))
            .map(|v| format!("{v:?}"))
            .unwrap()
    };
    let got = ["journal_mode", "synchronous", "foreign_keys"].map(pragma);
    assert_eq!(got, [r#"Text("wal")"#, "Integer(2)", "Integer(1)"]);
}

#[test]
fn an_empty_file_is_migrated() {
    let dir = TempDir::new("empty");
    let path = dir.0.join("handd.db");
    std::fs::write(&path, b"").unwrap();
    let s = Store::open(&path).unwrap();
    assert_eq!(s.schema_version().unwrap(), SCHEMA_VERSION);
    let sql = "SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name";
    let tables = collect(&s.conn(), sql, [], |r| r.get::<_, String>(0)).unwrap();
    assert_eq!(
        tables,
        vec!["calibrations", "jobs", "recordings", "settings", "tares"]
    );
}

#[test]
fn a_failed_migration_step_keeps_the_earlier_ones() {
    let mut conn = Connection::open_in_memory().unwrap();
    let err = schema::migrate(&mut conn, &["CREATE TABLE a (x)", "CREATE TABLE b ("]).unwrap_err();
    assert!(
        matches!(err, StoreError::Migration { version: 2, .. }),
        "{err:?}"
    );
    assert_eq!(schema::user_version(&conn).unwrap(), 1);
    schema::migrate(&mut conn, &["CREATE TABLE a (x)", "CREATE TABLE b (y)"]).unwrap();
    assert_eq!(schema::user_version(&conn).unwrap(), 2);
    conn.execute("INSERT INTO b (y) VALUES (1)", []).unwrap();
}

#[test]
fn a_newer_database_is_refused() {
    let dir = TempDir::new("newer");
    let path = dir.0.join("handd.db");
    let set_version = |v: i64| {
        Connection::open(&path)
            .unwrap()
            .pragma_update(None, "user_version", v)
            .unwrap()
    };
    let newer = SCHEMA_VERSION + 1;
    set_version(newer);
    let err = Store::open(&path).unwrap_err();
    assert!(
        matches!(err, StoreError::TooNew { found, known } if (found, known) == (newer, SCHEMA_VERSION))
    );
    let want =
        format!("the database has schema version {newer}, newer than version {SCHEMA_VERSION}");
    assert!(err.to_string().starts_with(&want), "{err}");
    set_version(-3);
    assert_eq!(
        fail(Store::open(&path)),
        "the database has schema version -3, which handd never writes"
    );
}

#[test]
fn a_file_that_is_not_a_database_is_a_clear_error() {
    let dir = TempDir::new("garbage");
    let path = dir.0.join("handd.db");
    // Deterministic pseudo-random bytes (a 64-bit LCG).
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        x = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (x >> 56) as u8
    };
    let bytes: Vec<u8> = (0..4096).map(|_| next()).collect();
    for contents in [bytes.as_slice(), b"hello, I am a text file\n".as_slice()] {
        std::fs::write(&path, contents).unwrap();
        let err = Store::open(&path).unwrap_err();
        assert!(matches!(err, StoreError::Open { .. }), "{err:?}");
        let want = format!(
            "cannot open the database {}: file is not a database",
            path.display()
        );
        assert_eq!(err.to_string(), want);
    }
}

#[test]
fn a_calibration_stored_before_fitted_ranges_loads_with_an_unknown_range() {
    // A database as the previous schema version left it, with one active
    // calibration row written by that version's INSERT.
    let dir = TempDir::new("before-ranges");
    let path = dir.0.join("handd.db");
    {
        let mut conn = Connection::open(&path).unwrap();
        schema::migrate(&mut conn, &schema::MIGRATIONS[..2]).unwrap();
        conn.execute(
            "INSERT INTO calibrations (finger, joint, created_at, source, job_id, active, \
             features, matrix, rest, report) VALUES (0, 1, 1700000000.5, 'upload', NULL, 1, \
             '[\"V0\",\"V1\"]', '[[0.5,0.0],[0.0,0.25],[0.0,0.0]]', '[2.5,2.4]', '{}')",
            [],
        )
        .unwrap();
    }
    let s = Store::open(&path).unwrap();
    assert_eq!(s.schema_version().unwrap(), SCHEMA_VERSION);
    let all = s.active_calibrations().unwrap();
    assert_eq!(all.len(), 1);
    let rec = &all[0];
    assert_eq!(rec.fitted_range, None);
    assert_eq!(rec.warnings, vec![UNKNOWN_RANGE_WARNING.to_string()]);
    let json = serde_json::to_value(rec).unwrap();
    assert_eq!(json["fitted_range"], Value::Null);
    assert!(json["warnings"][0].as_str().unwrap().contains("unknown"));
    // It still calibrates, and never says a reading is out of its range.
    let cal = rec.calibration().unwrap();
    assert_eq!(cal.apply(&[2.75, 2.4]).unwrap(), [0.125, 0.0, 0.0]);
    assert_eq!(cal.in_range(&[4.9, 0.1]), None);
}

#[test]
fn a_stored_fitted_range_comes_back_and_applies() {
    let s = store();
    let mut c = new_calibration(0, 0);
    c.fitted_range = Some(FittedRange {
        sensor_v: vec![[-0.1, 0.1], [0.0, 0.2]],
        angles: [[-0.2, 0.2], [0.0, 0.6], [-0.05, 0.05]],
    });
    let rec = s.insert_calibration(&c).unwrap();
    assert_eq!(rec.fitted_range, c.fitted_range);
    assert!(rec.warnings.is_empty());
    let cal = rec.calibration().unwrap();
    // rest = [1.65, 1.65…]: 1.7 is 0.05 V above rest on sensor 0 (inside),
    // 1.9 is 0.25 V above (beyond 0.1 + 10 % of 0.2).
    assert_eq!(cal.in_range(&[1.7, 1.75]), Some(true));
    assert_eq!(cal.in_range(&[1.9, 1.75]), Some(false));
    // A range that does not fit the rest voltages is refused.
    c.fitted_range = Some(FittedRange {
        sensor_v: vec![[-0.1, 0.1]],
        angles: [[0.0, 0.0]; 3],
    });
    assert!(fail(s.insert_calibration(&c)).contains("fitted_range"));
}

/// A stored record becomes the pipeline's calibration in one step: the map
/// and the per-axis error of its report travel together.
#[test]
fn a_stored_calibration_brings_its_measured_error_to_the_pipeline() {
    let s = store();
    let mut c = new_calibration(0, 0);
    c.report =
        json!({"per_axis": [{"rms_error": 0.004}, {"rms_error": 0.0125}, {"rms_error": 0.25}]});
    let rec = s.insert_calibration(&c).unwrap();
    let live = JointCalibration::try_from(&rec).unwrap();
    assert_eq!(live.rms, Some([0.004, 0.0125, 0.25]));
    // rest + 0.05 V on sensor 0, 0 on sensor 1: the first matrix column × 0.05.
    assert_eq!(
        live.map.apply(&[1.7, 1.650_000_000_000_000_1]).unwrap(),
        rec.calibration()
            .unwrap()
            .apply(&[1.7, 1.650_000_000_000_000_1])
            .unwrap()
    );
    // A report without per-axis errors (an upload's, an older job's): no
    // error known, the map still applies.
    let rec = s.insert_calibration(&new_calibration(0, 1)).unwrap();
    assert_eq!(JointCalibration::try_from(&rec).unwrap().rms, None);
    // Two axes only: not a per-axis error.
    let mut c = new_calibration(1, 0);
    c.report = json!({"per_axis": [{"rms_error": 0.004}, {"rms_error": 0.01}]});
    let rec = s.insert_calibration(&c).unwrap();
    assert_eq!(JointCalibration::try_from(&rec).unwrap().rms, None);
}
