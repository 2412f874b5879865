//! Crash safety of the store: SIGKILL at random moments during writes.
//!
//! **Store path.** The test re-executes its own binary as a writer process
//! (the `writer_child` test, which does nothing unless `HANDD_CRASH_DB` is
//! set) that opens `handd::store::Store` on a temporary data directory and
//! writes in a loop: calibrations of realistic size, activations, jobs
//! through their whole life (queued → running → progress → a final status,
//! calibration jobs ending with `finish_calibration_job`), tares, and
//! attempts to change finished jobs. Before each write it prints the write's
//! intended effect (`INTENT`), computed here from the write's inputs, and
//! after the call returned Ok it prints `ACK`. The parent kills it with
//! SIGKILL after a random (seeded, reported) delay, then opens the database
//! and requires: it opens and is at the current schema version,
//! `PRAGMA integrity_check` and `PRAGMA foreign_key_check` are clean, at
//! most one calibration per finger/joint is active, and its whole content
//! (every calibration, every job, the latest tare of each joint, the row
//! counts) equals the acknowledged writes, with the write in flight at the
//! kill either wholly applied or wholly absent. Iterations continue on the
//! same database, which grows; every [`FRESH_EVERY`]th starts a fresh one,
//! so some kills land during creation and migration.
//!
//! **Daemon path.** The real `handd` binary is killed a few times during a
//! calibration job and job updates; after each restart every acknowledged
//! (2xx) calibration is there with its content, the last acknowledged
//! activation holds, finished jobs are unchanged and interrupted ones are
//! failed with code `interrupted`.
//!
//! `HANDD_CRASH_ITERATIONS` (default 220) and `HANDD_CRASH_SEED` (default
//! from the clock, printed) repeat a run.

mod common;

use std::collections::BTreeMap;
use std::io::{BufReader, Read};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use handd::estimation::calibration::FittedRange;
use handd::store::{
    CalibrationRecord, CalibrationSource, JobError, JobRecord, JobStatus, JobUpdate,
    NewCalibration, NewTare, SCHEMA_VERSION, Store, StoreError, TareRecord, UNKNOWN_RANGE_WARNING,
};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use common::{Daemon, TempDir, get, post, wait_job};

const CHILD_DB: &str = "HANDD_CRASH_DB";
const CHILD_SEED: &str = "HANDD_CRASH_CHILD_SEED";
/// Kill points of the store path.
const ITERATIONS: usize = 220;
/// Every this many iterations the store path starts a fresh database.
const FRESH_EVERY: usize = 25;
/// The kill comes this long after the writer is started, uniformly, ms.
const DELAY_MS: (u64, u64) = (3, 90);
/// The writer stops on its own after this long (it is always killed first).
const WRITER_LIFETIME: Duration = Duration::from_secs(20);

// --- a small deterministic generator (SplitMix64) ----------------------

#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.below(hi - lo + 1)
    }
    /// Uniform in [lo, hi).
    fn f64(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (self.next() >> 11) as f64 / (1u64 << 53) as f64 * (hi - lo)
    }
}

// --- the protocol between the writer and the test ----------------------

/// What one write does to the database, as the writer intends it. Records
/// are the JSON of the store's record types; an insert's `id` is assigned
/// by the database (the acknowledgement says which).
#[derive(Debug, Clone, Serialize, Deserialize)]
enum Effect {
    InsertCalibration(Value),
    Activate(i64),
    InsertJob(Value),
    UpdateJob(Value),
    /// A calibration job's end: the calibration (with `job_id`), activated
    /// or not, and the job's final record.
    Finish {
        calibration: Value,
        activate: bool,
        job: Value,
    },
    InsertTare(Value),
    /// At start-up: every queued or running job becomes failed/interrupted.
    Interrupt(f64),
    /// An update of a finished job, which the store must refuse.
    RefusedUpdate(i64),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Ack {
    /// The id of the inserted row (the calibration of a `Finish`).
    id: Option<i64>,
    /// `RefusedUpdate` was refused as it must be.
    refused: bool,
}

// --- the writer (child process) ----------------------------------------

/// The writer process; a no-op unless the store-path test started it.
#[test]
fn writer_child() {
    let Some(db) = std::env::var_os(CHILD_DB) else {
        return;
    };
    let seed: u64 = std::env::var(CHILD_SEED)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    Writer::new(Path::new(&db), seed).run();
}

/// A job the writer drives, and its record as the writer expects it.
#[derive(Debug)]
struct LiveJob {
    record: JobRecord,
    steps_left: u32,
}

struct Writer {
    store: Store,
    rng: Rng,
    clock: f64,
    live: Vec<LiveJob>,
    finished: Vec<i64>,
    /// (id, finger, joint) of the calibrations stored by this writer.
    calibrations: Vec<(i64, usize, usize)>,
}

fn announce(effect: &Effect) {
    println!(
        "INTENT {}",
        serde_json::to_string(effect).expect("effect JSON")
    );
}

fn acknowledge(id: Option<i64>, refused: bool) {
    let ack = Ack { id, refused };
    println!("ACK {}", serde_json::to_string(&ack).expect("ack JSON"));
}

impl Writer {
    fn new(db: &Path, seed: u64) -> Writer {
        let store = Store::open(db).expect("the writer opens the store");
        println!("OPENED");
        Writer {
            store,
            rng: Rng(seed),
            clock: 1.7e9 + (seed % 1_000_000) as f64,
            live: Vec::new(),
            finished: Vec::new(),
            calibrations: Vec::new(),
        }
    }

    fn now(&mut self) -> f64 {
        self.clock += 0.001 * self.rng.range(1, 50) as f64;
        self.clock
    }

    fn run(mut self) {
        let now = self.now();
        announce(&Effect::Interrupt(now));
        self.store
            .fail_interrupted_jobs(now)
            .expect("fail_interrupted_jobs");
        acknowledge(None, false);
        let until = Instant::now() + WRITER_LIFETIME;
        while Instant::now() < until {
            match self.rng.below(100) {
                0..=19 => self.upload_calibration(),
                20..=29 => self.activate(),
                30..=44 => self.new_job(),
                45..=84 => self.advance_job(),
                85..=94 => self.tare(),
                _ => self.touch_finished_job(),
            }
        }
    }

    /// A calibration as a job or an upload stores it: 3 rows of 7 (paper)
    /// or 9 (cubic) coefficients, two rest voltages, and a report with the
    /// per-axis errors and the residuals of the fit (1–20 kB of JSON).
    fn calibration(&mut self, source: CalibrationSource, job_id: Option<i64>) -> NewCalibration {
        let finger = self.rng.below(4) as usize;
        let joint = self.rng.below(2) as usize;
        let features: Vec<String> = if self.rng.below(2) == 0 {
            ["V0", "V0^2", "V0^3", "V1", "V1^2", "V1^3", "V0*V1"]
                .map(String::from)
                .to_vec()
        } else {
            [
                "V0", "V1", "V0^2", "V0*V1", "V1^2", "V0^3", "V0^2*V1", "V0*V1^2", "V1^3",
            ]
            .map(String::from)
            .to_vec()
        };
        let m = features.len();
        let matrix: Vec<Vec<f64>> = (0..3)
            .map(|_| (0..m).map(|_| self.rng.f64(-2.0, 2.0)).collect())
            .collect();
        let rest = vec![self.rng.f64(2.3, 2.7), self.rng.f64(2.3, 2.7)];
        let n = self.rng.range(60, 1500) as usize;
        let residuals: Vec<f64> = (0..n).map(|_| self.rng.f64(-0.01, 0.01)).collect();
        let per_axis: Vec<Value> = (0..3)
            .map(|_| {
                json!({"mean_abs_error": self.rng.f64(0.0, 0.01),
                       "max_abs_error": self.rng.f64(0.01, 0.05),
                       "rms_error": self.rng.f64(0.0, 0.02)})
            })
            .collect();
        // Half with the domain the fit saw, half without (as an older
        // handd stored them).
        let fitted_range = (self.rng.below(2) == 0).then(|| FittedRange {
            sensor_v: vec![[-0.3, 0.2], [-0.1, self.rng.f64(0.0, 0.4)]],
            angles: [[-0.1, 0.1], [0.0, self.rng.f64(0.0, 0.7)], [-0.05, 0.05]],
        });
        NewCalibration {
            finger,
            joint,
            created_at: self.now(),
            source,
            job_id,
            features: features.clone(),
            matrix: matrix.clone(),
            rest: rest.clone(),
            report: json!({
                "matrix": matrix, "features": features, "time_offset_s": self.rng.f64(-0.1, 0.1),
                "condition_number": self.rng.f64(1.0, 300.0), "per_axis": per_axis,
                "n_samples": n, "rest": rest, "residuals": residuals,
                "note": "calibration \u{b0} \"quoted\" \n line"
            }),
            fitted_range,
        }
    }

    fn upload_calibration(&mut self) {
        let c = self.calibration(CalibrationSource::Upload, None);
        announce(&Effect::InsertCalibration(expected_calibration(&c, false)));
        let rec = self
            .store
            .insert_calibration(&c)
            .expect("insert_calibration");
        self.calibrations.push((rec.id, c.finger, c.joint));
        acknowledge(Some(rec.id), false);
    }

    fn activate(&mut self) {
        if self.calibrations.is_empty() {
            return;
        }
        let (id, ..) = self.calibrations[self.rng.below(self.calibrations.len() as u64) as usize];
        announce(&Effect::Activate(id));
        self.store
            .activate_calibration(id)
            .expect("activate_calibration");
        acknowledge(None, false);
    }

    fn new_job(&mut self) {
        if self.live.len() >= 6 {
            return;
        }
        let kind = ["calibration", "tare", "trace", "localize", "grasp"]
            [self.rng.below(5) as usize]
            .to_string();
        let params = json!({"kind": kind, "finger": self.rng.below(4), "joint": self.rng.below(2),
                            "duration_s": self.rng.range(3, 120) as f64, "lease_s": 30.0});
        let created_at = self.now();
        let record = JobRecord {
            id: 0,
            kind: kind.clone(),
            status: JobStatus::Queued,
            params: params.clone(),
            progress: 0.0,
            message: None,
            result: None,
            error: None,
            created_at,
            started_at: None,
            finished_at: None,
        };
        announce(&Effect::InsertJob(to_json(&record)));
        let rec = self
            .store
            .insert_job(&kind, &params, created_at)
            .expect("insert_job");
        acknowledge(Some(rec.id), false);
        let steps_left = self.rng.range(1, 8) as u32;
        self.live.push(LiveJob {
            record: JobRecord {
                id: rec.id,
                ..record
            },
            steps_left,
        });
    }

    /// The next step of a live job's life.
    fn advance_job(&mut self) {
        if self.live.is_empty() {
            return;
        }
        let i = self.rng.below(self.live.len() as u64) as usize;
        let (status, steps_left, kind) = {
            let j = &self.live[i];
            (j.record.status, j.steps_left, j.record.kind.clone())
        };
        let now = self.now();
        let update = match status {
            JobStatus::Queued => JobUpdate {
                status: Some(JobStatus::Running),
                started_at: Some(now),
                message: Some(Some("started".into())),
                ..JobUpdate::default()
            },
            _ if steps_left > 0 => {
                let p = self.live[i].record.progress;
                JobUpdate {
                    progress: Some((p + self.rng.f64(0.0, 1.0 - p) * 0.5).min(1.0)),
                    message: Some(Some(format!("step {steps_left}"))),
                    ..JobUpdate::default()
                }
            }
            _ if kind == "calibration" && self.rng.below(3) > 0 => {
                return self.finish_calibration_job(i, now);
            }
            _ => self.final_update(now),
        };
        let j = &mut self.live[i];
        if status != JobStatus::Queued {
            j.steps_left = j.steps_left.saturating_sub(1);
        }
        apply_update(&mut j.record, &update);
        announce(&Effect::UpdateJob(to_json(&j.record)));
        self.store
            .update_job(j.record.id, &update)
            .expect("update_job");
        acknowledge(None, false);
        if j.record.status.is_final() {
            let id = j.record.id;
            self.live.remove(i);
            self.finished.push(id);
        }
    }

    fn final_update(&mut self, now: f64) -> JobUpdate {
        match self.rng.below(3) {
            0 => {
                let n = self.rng.range(1, 400) as usize;
                let points: Vec<[f64; 3]> = (0..n)
                    .map(|_| [self.rng.f64(0.0, 0.3), self.rng.f64(-0.1, 0.1), 0.1])
                    .collect();
                JobUpdate {
                    status: Some(JobStatus::Succeeded),
                    progress: Some(1.0),
                    result: Some(json!({"points": points, "n_points": n})),
                    finished_at: Some(now),
                    ..JobUpdate::default()
                }
            }
            1 => JobUpdate {
                status: Some(JobStatus::Failed),
                error: Some(JobError {
                    code: "lease_expired".into(),
                    message: "the lease lapsed; the hand was stopped".into(),
                }),
                finished_at: Some(now),
                ..JobUpdate::default()
            },
            _ => JobUpdate {
                status: Some(JobStatus::Cancelled),
                message: Some(None),
                error: Some(JobError {
                    code: "cancelled".into(),
                    message: "cancelled by a client".into(),
                }),
                finished_at: Some(now),
                ..JobUpdate::default()
            },
        }
    }

    fn finish_calibration_job(&mut self, i: usize, now: f64) {
        let job_id = self.live[i].record.id;
        let c = self.calibration(CalibrationSource::Job, Some(job_id));
        let activate = self.rng.below(4) > 0;
        let result = json!({"report": c.report["per_axis"].clone(), "activated": activate});
        let mut job = self.live[i].record.clone();
        apply_update(
            &mut job,
            &JobUpdate {
                status: Some(JobStatus::Succeeded),
                progress: Some(1.0),
                result: Some(result.clone()),
                finished_at: Some(now),
                ..JobUpdate::default()
            },
        );
        announce(&Effect::Finish {
            calibration: expected_calibration(&c, false),
            activate,
            job: to_json(&job),
        });
        let (rec, _) = self
            .store
            .finish_calibration_job(job_id, &c, activate, now, |_| result)
            .expect("finish_calibration_job");
        acknowledge(Some(rec.id), false);
        self.calibrations.push((rec.id, c.finger, c.joint));
        self.live.remove(i);
        self.finished.push(job_id);
    }

    fn tare(&mut self) {
        let job_id = self
            .live
            .iter()
            .find(|j| j.record.kind == "tare" && j.record.status == JobStatus::Running)
            .map(|j| j.record.id);
        let t = NewTare {
            finger: self.rng.below(4) as usize,
            joint: self.rng.below(2) as usize,
            created_at: self.now(),
            job_id,
            volts: vec![self.rng.f64(2.3, 2.7), self.rng.f64(2.3, 2.7)],
            volts_std: vec![self.rng.f64(0.0, 0.002), self.rng.f64(0.0, 0.002)],
        };
        let expected = TareRecord {
            id: 0,
            finger: t.finger,
            joint: t.joint,
            created_at: t.created_at,
            job_id: t.job_id,
            volts: t.volts.clone(),
            volts_std: t.volts_std.clone(),
        };
        announce(&Effect::InsertTare(to_json(&expected)));
        let rec = self.store.insert_tare(&t).expect("insert_tare");
        acknowledge(Some(rec.id), false);
    }

    /// A late writer tries to change a finished job: refused, unchanged.
    fn touch_finished_job(&mut self) {
        if self.finished.is_empty() {
            return;
        }
        let id = self.finished[self.rng.below(self.finished.len() as u64) as usize];
        announce(&Effect::RefusedUpdate(id));
        let late = JobUpdate {
            status: Some(JobStatus::Running),
            progress: Some(0.5),
            message: Some(Some("resurrected".into())),
            ..JobUpdate::default()
        };
        let refused = matches!(
            self.store.update_job(id, &late),
            Err(StoreError::InvalidTransition { .. })
        );
        acknowledge(None, refused);
    }
}

fn to_json<T: Serialize>(t: &T) -> Value {
    serde_json::to_value(t).expect("record JSON")
}

/// The record a stored `c` must read back as (`id` 0, assigned later).
fn expected_calibration(c: &NewCalibration, active: bool) -> Value {
    to_json(&CalibrationRecord {
        id: 0,
        finger: c.finger,
        joint: c.joint,
        created_at: c.created_at,
        source: c.source,
        job_id: c.job_id,
        active,
        features: c.features.clone(),
        matrix: c.matrix.clone(),
        rest: c.rest.clone(),
        report: c.report.clone(),
        fitted_range: c.fitted_range.clone(),
        warnings: if c.fitted_range.is_some() {
            Vec::new()
        } else {
            vec![UNKNOWN_RANGE_WARNING.to_string()]
        },
    })
}

/// `JobUpdate`'s documented meaning: every `Some` replaces the field.
fn apply_update(j: &mut JobRecord, u: &JobUpdate) {
    if let Some(s) = u.status {
        j.status = s;
    }
    if let Some(p) = u.progress {
        j.progress = p;
    }
    if let Some(m) = &u.message {
        j.message = m.clone();
    }
    if let Some(r) = &u.result {
        j.result = Some(r.clone());
    }
    if let Some(e) = &u.error {
        j.error = Some(e.clone());
    }
    if let Some(t) = u.started_at {
        j.started_at = Some(t);
    }
    if let Some(t) = u.finished_at {
        j.finished_at = Some(t);
    }
}

// --- the expected content of the database ------------------------------

/// Everything the test checks, as JSON records keyed by id.
#[derive(Debug, Clone, Default, PartialEq)]
struct Content {
    calibrations: BTreeMap<i64, Value>,
    jobs: BTreeMap<i64, Value>,
    /// The latest tare of each (finger, joint).
    latest_tares: BTreeMap<(u64, u64), Value>,
    tare_count: i64,
}

fn with_id(mut v: Value, id: i64) -> Value {
    v["id"] = json!(id);
    v
}

fn pair(v: &Value) -> (u64, u64) {
    (
        v["finger"].as_u64().expect("finger"),
        v["joint"].as_u64().expect("joint"),
    )
}

impl Content {
    fn next_calibration_id(&self) -> i64 {
        self.calibrations.keys().max().map_or(1, |m| m + 1)
    }

    fn activate(&mut self, id: i64) {
        let p = pair(&self.calibrations[&id]);
        for (cid, c) in self.calibrations.iter_mut() {
            if pair(c) == p {
                c["active"] = json!(*cid == id);
            }
        }
    }

    /// The content after `e`. `ack` is its acknowledgement; without one
    /// (the write in flight at the kill) a new row gets the next id, as
    /// SQLite assigns it for a table without deletions.
    fn apply(&mut self, e: &Effect, ack: Option<&Ack>) {
        let id = |next: i64| ack.and_then(|a| a.id).unwrap_or(next);
        match e {
            Effect::InsertCalibration(c) => {
                let id = id(self.next_calibration_id());
                self.calibrations.insert(id, with_id(c.clone(), id));
            }
            Effect::Activate(id) => self.activate(*id),
            Effect::InsertJob(j) => {
                let id = id(self.jobs.keys().max().map_or(1, |m| m + 1));
                self.jobs.insert(id, with_id(j.clone(), id));
            }
            Effect::UpdateJob(j) => {
                let id = j["id"].as_i64().expect("job id");
                self.jobs.insert(id, j.clone());
            }
            Effect::Finish {
                calibration,
                activate,
                job,
            } => {
                let cid = id(self.next_calibration_id());
                self.calibrations
                    .insert(cid, with_id(calibration.clone(), cid));
                if *activate {
                    self.activate(cid);
                }
                let jid = job["id"].as_i64().expect("job id");
                self.jobs.insert(jid, job.clone());
            }
            Effect::InsertTare(t) => {
                let id = id(self.tare_count + 1);
                self.tare_count += 1;
                self.latest_tares.insert(pair(t), with_id(t.clone(), id));
            }
            Effect::Interrupt(now) => {
                for j in self.jobs.values_mut() {
                    let status = j["status"].as_str().expect("status").to_string();
                    if status == "queued" || status == "running" {
                        j["status"] = json!("failed");
                        j["error"] = json!({"code": "interrupted",
                            "message": format!("the daemon stopped while the job was {status}")});
                        j["finished_at"] = json!(now);
                    }
                }
            }
            Effect::RefusedUpdate(_) => {}
        }
    }

    /// What the database holds, read through the store, plus the raw
    /// checks SQLite itself makes.
    fn read(db: &Path) -> Result<Content, String> {
        let store = Store::open(db).map_err(|e| format!("the database does not open: {e}"))?;
        let version = store.schema_version().map_err(|e| e.to_string())?;
        if version != SCHEMA_VERSION {
            return Err(format!("schema version {version}, not {SCHEMA_VERSION}"));
        }
        if !store.integrity_check().map_err(|e| e.to_string())? {
            return Err("PRAGMA integrity_check is not ok".into());
        }
        let raw = rusqlite::Connection::open(db).map_err(|e| e.to_string())?;
        let q = |sql: &str| -> Result<i64, String> {
            raw.query_row(sql, [], |r| r.get(0))
                .map_err(|e| format!("{sql}: {e}"))
        };
        if q("SELECT COUNT(*) FROM pragma_foreign_key_check")? != 0 {
            return Err("PRAGMA foreign_key_check lists violations".into());
        }
        let doubled = q(
            "SELECT COUNT(*) FROM (SELECT finger, joint FROM calibrations \
                         WHERE active = 1 GROUP BY finger, joint HAVING COUNT(*) > 1)",
        )?;
        if doubled != 0 {
            return Err(format!(
                "{doubled} finger/joints have two active calibrations"
            ));
        }
        let (n_cal, n_jobs) = (
            q("SELECT COUNT(*) FROM calibrations")?,
            q("SELECT COUNT(*) FROM jobs")?,
        );
        let mut c = Content {
            tare_count: q("SELECT COUNT(*) FROM tares")?,
            ..Content::default()
        };
        for r in store.calibrations().map_err(|e| e.to_string())? {
            c.calibrations.insert(r.id, to_json(&r));
        }
        for id in 1..=n_jobs {
            let j = store.job(id).map_err(|e| e.to_string())?;
            let j = j.ok_or_else(|| format!("job {id} of {n_jobs} is missing"))?;
            c.jobs.insert(id, to_json(&j));
        }
        if c.calibrations.len() as i64 != n_cal {
            return Err(format!(
                "{n_cal} calibration rows but {} read",
                c.calibrations.len()
            ));
        }
        for t in store.latest_tares().map_err(|e| e.to_string())? {
            let v = to_json(&t);
            c.latest_tares.insert(pair(&v), v);
        }
        Ok(c)
    }
}

/// The first difference between two contents, for the failure message.
fn first_difference(found: &Content, want: &Content) -> String {
    let maps = [
        ("calibration", &found.calibrations, &want.calibrations),
        ("job", &found.jobs, &want.jobs),
    ];
    for (what, f, w) in maps {
        for id in f.keys().chain(w.keys()) {
            if f.get(id) != w.get(id) {
                return format!(
                    "{what} {id}: found {}, want {}",
                    f.get(id).map_or("nothing".into(), short),
                    w.get(id).map_or("nothing".into(), short)
                );
            }
        }
    }
    let (f, w) = (&found.latest_tares, &want.latest_tares);
    for p in f.keys().chain(w.keys()) {
        if f.get(p) != w.get(p) {
            return format!(
                "latest tare of finger/joint {p:?}: found {}, want {}",
                f.get(p).map_or("nothing".into(), short),
                w.get(p).map_or("nothing".into(), short)
            );
        }
    }
    format!(
        "tare rows: found {}, want {}",
        found.tare_count, want.tare_count
    )
}

fn short(v: &Value) -> String {
    let mut s = v.to_string();
    if s.len() > 400 {
        s.truncate(400);
        s.push('…');
    }
    s
}

// --- the store path -----------------------------------------------------

fn seed_from_env_or_clock(name: &str) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(7, |d| d.as_nanos() as u64 % 1_000_000_007)
        })
}

/// One kill point: starts the writer, kills it after `delay`, returns the
/// lines it printed.
fn kill_writer_after(db: &Path, seed: u64, delay: Duration) -> Vec<String> {
    let exe = std::env::current_exe().expect("the test binary");
    let mut child = Command::new(exe)
        .args(["--exact", "writer_child", "--nocapture", "--test-threads=1"])
        .env(CHILD_DB, db)
        .env(CHILD_SEED, seed.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the writer");
    let stdout = child.stdout.take().expect("writer stdout");
    let reader = std::thread::spawn(move || {
        let mut out = Vec::new();
        let _ = BufReader::new(stdout).read_to_end(&mut out);
        // A line cut by the kill was never complete: an INTENT whose write
        // had not begun, or an ACK not yet given.
        let complete = out.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        String::from_utf8_lossy(&out[..complete])
            .lines()
            .map(String::from)
            .collect::<Vec<String>>()
    });
    std::thread::sleep(delay);
    // Child::kill sends SIGKILL on Unix.
    child.kill().expect("SIGKILL the writer");
    let status = child.wait().expect("reap the writer");
    assert_eq!(
        status.signal(),
        Some(9),
        "the writer ended before the kill ({status}); seed {seed}"
    );
    reader.join().expect("reader thread")
}

/// Applies the acknowledged writes of one writer's output to `acked`;
/// returns the write in flight at the kill, if any, and how many writes
/// were acknowledged.
fn replay_output(lines: &[String], acked: &mut Content) -> (Option<Effect>, usize) {
    let mut pending: Option<Effect> = None;
    let mut n = 0;
    for line in lines {
        if let Some(e) = line.strip_prefix("INTENT ") {
            assert!(pending.is_none(), "two intents without an ack");
            pending = Some(serde_json::from_str(e).expect("intent JSON"));
        } else if let Some(a) = line.strip_prefix("ACK ") {
            let ack: Ack = serde_json::from_str(a).expect("ack JSON");
            let e = pending.take().expect("an ack without an intent");
            if let Effect::RefusedUpdate(id) = e {
                assert!(ack.refused, "the store let finished job {id} change");
            }
            acked.apply(&e, Some(&ack));
            n += 1;
        }
    }
    (pending, n)
}

#[test]
fn sigkill_during_store_writes_loses_no_acknowledged_write() {
    let iterations: usize = std::env::var("HANDD_CRASH_ITERATIONS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(ITERATIONS);
    let seed = seed_from_env_or_clock("HANDD_CRASH_SEED");
    eprintln!("crash safety (store): {iterations} kill points, HANDD_CRASH_SEED={seed}");
    let mut rng = Rng(seed);
    let started = Instant::now();
    let mut dirs: Vec<TempDir> = Vec::new();
    let mut acked = Content::default();
    let (mut writes, mut in_flight_applied, mut in_flight_absent) = (0usize, 0usize, 0usize);
    let mut db = PathBuf::new();
    for it in 0..iterations {
        if it % FRESH_EVERY == 0 {
            dirs.push(TempDir::new("crash"));
            db = dirs
                .last()
                .expect("dir")
                .0
                .join("data")
                .join("handd.sqlite");
            acked = Content::default();
        }
        let delay = Duration::from_millis(rng.range(DELAY_MS.0, DELAY_MS.1));
        let child_seed = rng.next();
        let lines = kill_writer_after(&db, child_seed, delay);
        let (pending, n) = replay_output(&lines, &mut acked);
        writes += n;
        let where_ = format!(
            "iteration {it} (seed {seed}, writer seed {child_seed}, kill after {delay:?}, \
             {n} writes acknowledged, in flight: {})",
            pending
                .as_ref()
                .map_or("nothing".into(), |e| short(&to_json(e)))
        );
        if !db.exists() {
            assert!(n == 0, "{where_}: no database after acknowledged writes");
            continue;
        }
        let found = Content::read(&db).unwrap_or_else(|e| panic!("{where_}: {e}"));
        if found == acked {
            in_flight_absent += usize::from(pending.is_some());
            continue;
        }
        let Some(e) = pending else {
            panic!("{where_}: {}", first_difference(&found, &acked));
        };
        let mut with_pending = acked.clone();
        with_pending.apply(&e, None);
        assert!(
            found == with_pending,
            "{where_}: neither the acknowledged state nor it plus the write in flight: {}",
            first_difference(&found, &with_pending)
        );
        acked = with_pending;
        in_flight_applied += 1;
    }
    let took = started.elapsed();
    eprintln!(
        "crash safety (store): {iterations} SIGKILLs in {:.1} s, {} databases, {writes} \
         acknowledged writes, none lost; the write in flight was whole {in_flight_applied} \
         times and absent {in_flight_absent} times",
        took.as_secs_f64(),
        dirs.len()
    );
    assert!(
        took < Duration::from_secs(110),
        "{took:?}: the kill loop must stay well under 2 minutes"
    );
}

// --- the daemon path ----------------------------------------------------

/// The CalibrationUpload example of openapi.yaml: two sensors, 16 samples.
fn upload_body(finger: u64, joint: u64, scale: f64) -> Value {
    let v: [[f64; 2]; 16] = [
        [2.5, 2.6351],
        [2.5958, 2.5964],
        [2.6816, 2.5548],
        [2.7483, 2.5114],
        [2.7891, 2.4678],
        [2.7996, 2.4251],
        [2.7787, 2.3847],
        [2.7286, 2.3479],
        [2.6547, 2.3157],
        [2.5645, 2.2891],
        [2.4675, 2.2689],
        [2.374, 2.2558],
        [2.2937, 2.2502],
        [2.2349, 2.2522],
        [2.2039, 2.2618],
        [2.204, 2.2786],
    ];
    let th: [[f64; 3]; 16] = [
        [0.040653, 0.079235, -0.002519],
        [0.077791, 0.020791, 0.002955],
        [0.109547, -0.032567, 0.008014],
        [0.13073, -0.078547, 0.012188],
        [0.138228, -0.116211, 0.015109],
        [0.130458, -0.145373, 0.016534],
        [0.107479, -0.165254, 0.016374],
        [0.070635, -0.17441, 0.014703],
        [0.02283, -0.171555, 0.011761],
        [-0.031399, -0.156337, 0.007888],
        [-0.085934, -0.130568, 0.003531],
        [-0.134385, -0.098185, -0.00082],
        [-0.171827, -0.06442, -0.004695],
        [-0.195583, -0.034617, -0.007685],
        [-0.204815, -0.013099, -0.009474],
        [-0.199703, -0.002446, -0.009882],
    ];
    let samples: Vec<Value> = v
        .iter()
        .enumerate()
        .map(|(k, v)| json!({"t": k as f64 * 0.01, "v": v}))
        .collect();
    let truth: Vec<Value> = th
        .iter()
        .enumerate()
        .map(|(k, a)| json!({"t": k as f64 * 0.01, "angles": a.map(|x| x * scale)}))
        .collect();
    json!({"finger": finger, "joint": joint, "rest": [2.5, 2.5], "features": "paper",
           "sync": "none", "samples": samples, "truth": truth})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_of_the_daemon_mid_job_keeps_acknowledged_writes() {
    const KILLS: usize = 4;
    let seed = seed_from_env_or_clock("HANDD_CRASH_SEED");
    let mut rng = Rng(seed ^ 0x5EED);
    let started = Instant::now();
    let dir = TempDir::new("crash-daemon");
    let c = reqwest::Client::new();
    // Acknowledged: calibration id → its record as answered; the last
    // acknowledged activation per finger/joint; jobs seen finished.
    let mut calibrations: BTreeMap<i64, Value> = BTreeMap::new();
    let mut active: BTreeMap<(u64, u64), i64> = BTreeMap::new();
    let mut finished: BTreeMap<i64, Value> = BTreeMap::new();
    let mut interrupted: Vec<i64> = Vec::new();
    for k in 0..KILLS {
        let d = Daemon::start(&dir.0, &[]);
        check_daemon(&c, &d, &calibrations, &active, &finished, &interrupted).await;
        for id in interrupted.drain(..) {
            let (_, j) = get(&c, &d.url(&format!("/v1/jobs/{id}"))).await;
            finished.insert(id, j);
        }
        let (s, v) = post(&c, &d.url("/v1/hand/enable"), None).await;
        assert!((200..300).contains(&s), "enable: {s} {v}");
        // A calibration job on finger 0 (activating its result) and, while
        // it runs, uploads and activations on finger 2 and a tare job.
        let joint = k as u64 % 2;
        let (s, job) = post(
            &c,
            &d.url("/v1/jobs"),
            Some(json!({"kind": "calibration", "finger": 0, "joint": joint,
                        "duration_s": 3, "activate": true})),
        )
        .await;
        assert_eq!(s, 202, "{job}");
        let job_id = job["id"].as_i64().expect("job id");
        let kill_at = Instant::now() + Duration::from_millis(rng.range(300, 2500));
        let mut n = 0;
        while Instant::now() < kill_at {
            let (s, rec) = post(
                &c,
                &d.url("/v1/calibrations"),
                Some(upload_body(2, n % 2, 1.0 + 0.01 * n as f64)),
            )
            .await;
            assert_eq!(s, 201, "{rec}");
            let id = rec["id"].as_i64().expect("calibration id");
            calibrations.insert(id, rec);
            if n % 2 == 0 {
                let (s, rec) =
                    post(&c, &d.url(&format!("/v1/calibrations/{id}/activate")), None).await;
                assert_eq!(s, 200, "{rec}");
                active.insert((2, n % 2), id);
            }
            let (s, _) = post(&c, &d.url(&format!("/v1/jobs/{job_id}/renew")), None).await;
            assert!(s == 200 || s == 409, "renew: {s}");
            n += 1;
        }
        let (_, j) = get(&c, &d.url(&format!("/v1/jobs/{job_id}"))).await;
        if matches!(
            j["status"].as_str(),
            Some("succeeded" | "failed" | "cancelled")
        ) {
            finished.insert(job_id, j.clone());
        } else {
            interrupted.push(job_id);
        }
        d.kill9();
        eprintln!(
            "crash safety (daemon): kill {k} after {n} uploads, job {job_id} {}",
            j["status"]
        );
    }
    let d = Daemon::start(&dir.0, &[]);
    check_daemon(&c, &d, &calibrations, &active, &finished, &interrupted).await;
    d.kill9();
    let store = Store::open(&dir.0.join("handd.sqlite")).expect("the database opens");
    assert!(store.integrity_check().expect("integrity_check"));
    eprintln!(
        "crash safety (daemon): {KILLS} SIGKILLs of handd in {:.1} s, {} acknowledged \
         calibrations, none lost",
        started.elapsed().as_secs_f64(),
        calibrations.len()
    );
}

async fn check_daemon(
    c: &reqwest::Client,
    d: &Daemon,
    calibrations: &BTreeMap<i64, Value>,
    active: &BTreeMap<(u64, u64), i64>,
    finished: &BTreeMap<i64, Value>,
    interrupted: &[i64],
) {
    for (id, want) in calibrations {
        let (s, found) = get(c, &d.url(&format!("/v1/calibrations/{id}"))).await;
        assert_eq!(s, 200, "calibration {id}: {found}");
        for key in [
            "finger",
            "joint",
            "created_at",
            "features",
            "matrix",
            "rest",
            "report",
        ] {
            assert_eq!(found[key], want[key], "calibration {id}: {key}");
        }
        let p = (
            want["finger"].as_u64().unwrap(),
            want["joint"].as_u64().unwrap(),
        );
        if let Some(a) = active.get(&p) {
            assert_eq!(found["active"], json!(a == id), "calibration {id}: active");
        }
    }
    for (id, want) in finished {
        let (_, found) = get(c, &d.url(&format!("/v1/jobs/{id}"))).await;
        assert_eq!(&found, want, "finished job {id} changed");
    }
    for id in interrupted {
        let j = wait_job(c, d, *id, 5).await;
        // It may have finished in the instant before the kill.
        if j["status"] != "succeeded" {
            assert_eq!(j["status"], "failed", "{j}");
            assert_eq!(j["error"]["code"], "interrupted", "{j}");
        }
    }
}
