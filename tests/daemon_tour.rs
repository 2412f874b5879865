//! The five-minute tour (docs/src/tour.md) against the real binary with the
//! simulated hand, in real time: calibrate both joints of finger 0 to the
//! paper's accuracy, trace the 127 mm cylinder from a radius guess 10 % off,
//! then (restarted on the pin scene, same data directory) localise a contact
//! on a thin pin.
//! Also: the daemon is killed with SIGKILL during a calibration job and
//! restarts with its database intact.

mod common;

use std::time::Duration;

use common::{Daemon, TempDir, get, post, run_job, wait_job};
use serde_json::{Value, json};

/// The paper's calibration accuracy (§2.2), degrees: mean and max error per
/// axis (twist, flexion, abduction), and the ranges it was measured over.
const PAPER_MEAN_DEG: [f64; 3] = [0.29, 0.45, 0.13];
const PAPER_MAX_DEG: [f64; 3] = [1.75, 4.2, 0.8];
const PAPER_RANGE_DEG: [f64; 3] = [20.0, 40.0, 7.0];

/// The tour and the paper finger's calibration run one at a time: both
/// move the simulated hand in real time, and a trace shares the machine's
/// two cores badly with a second daemon's calibration.
static REAL_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// The largest error of one 10 s recording rests on a handful of samples
/// at the fastest motion, and moves with the clock offset the sync finds
/// from the daemon's real-time streams (0.134–0.141 s in four runs against
/// the tracker's true 0.137 s): at the string's fastest abduction, about
/// 60°/s on the built-in finger, 4 ms of offset is a quarter of a degree.
/// So the means are held to the paper's, the maxima to the paper's with a
/// half more. The deterministic experiments hold the calibration itself.
const MAX_ALLOWANCE: f64 = 1.5;

/// Per axis of a calibration job's report: its range, mean and max error,
/// degrees.
fn per_axis(job: &Value) -> Vec<[f64; 3]> {
    assert_eq!(job["status"], "succeeded", "{job}");
    let axes = job["result"]["report"]["per_axis"]
        .as_array()
        .expect("per_axis");
    axes.iter()
        .map(|e| {
            [
                e["range"].as_f64().unwrap().to_degrees(),
                e["mean_abs_error"].as_f64().unwrap().to_degrees(),
                e["max_abs_error"].as_f64().unwrap().to_degrees(),
            ]
        })
        .collect()
}

/// The paper's accuracy, per degree of range where the job swept an axis
/// further than the paper did (a fit's error grows with the span it
/// covers: the built-in finger's base abducts about as far as it twists,
/// so the string's 9° of twist come with 10° of abduction, against the
/// paper's 7°).
fn check_accuracy(job: &Value, joint: usize) {
    for (a, [range, mean, max]) in per_axis(job).into_iter().enumerate() {
        eprintln!(
            "tour: calibration joint {joint} axis {a}: range {range:.1}° mean {mean:.3}° max {max:.3}° (offset {} s, {})",
            job["result"]["report"]["time_offset_s"], job["result"]["report"]["sync_method"]
        );
        // No further than the string's own ceiling, 1.5 × the target.
        assert!(
            range <= 1.55 * PAPER_RANGE_DEG[a],
            "axis {a}: range {range:.1}°"
        );
        let wider = (range / PAPER_RANGE_DEG[a]).clamp(1.0, 1.5);
        assert!(
            mean <= wider * PAPER_MEAN_DEG[a] && max <= wider * MAX_ALLOWANCE * PAPER_MAX_DEG[a],
            "joint {joint} axis {a}: mean {mean:.3}° max {max:.3}° over {range:.1}° (paper {}° / {}° over {}°)",
            PAPER_MEAN_DEG[a],
            PAPER_MAX_DEG[a],
            PAPER_RANGE_DEG[a]
        );
    }
    assert_eq!(job["result"]["activated"], true);
}

/// The paper's finger (`models/paper-finger.toml`: its base flexure twists
/// more easily than it abducts): the daemon's calibration job sweeps the
/// paper's ranges and meets the paper's accuracy over them.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_calibration_job_covers_the_papers_ranges_on_the_papers_finger() {
    let _one_at_a_time = REAL_TIME.lock().await;
    let dir = TempDir::new("tour-paper");
    let c = reqwest::Client::new();
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/paper-finger.toml");
    let d = Daemon::start(&dir.0, &["--hand-model", model]);
    post(&c, &d.url("/v1/hand/enable"), None).await;
    let job = run_job(
        &c,
        &d,
        json!({"kind": "calibration", "finger": 0, "joint": 0, "duration_s": 10, "activate": true}),
        60,
    )
    .await;
    for (a, [range, mean, max]) in per_axis(&job).into_iter().enumerate() {
        eprintln!("tour (paper finger): axis {a}: range {range:.1}° mean {mean:.3}° max {max:.3}°");
        assert!(range >= PAPER_RANGE_DEG[a], "axis {a}: range {range:.1}°");
        assert!(
            mean <= PAPER_MEAN_DEG[a] && max <= MAX_ALLOWANCE * PAPER_MAX_DEG[a],
            "axis {a}: mean {mean:.3}° max {max:.3}°"
        );
    }
    let excitation = &job["result"]["report"]["excitation"];
    assert_eq!(excitation["covered"], true, "{excitation}");
    assert_eq!(excitation["string"]["limit"], Value::Null, "{excitation}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tour_calibrate_trace_localize() {
    let _one_at_a_time = REAL_TIME.lock().await;
    let dir = TempDir::new("tour");
    let c = reqwest::Client::new();
    let d = Daemon::start(&dir.0, &[]);
    let (s, hand) = post(&c, &d.url("/v1/hand/enable"), None).await;
    assert_eq!(s, 200, "{hand}");
    assert_eq!(hand["state"], "enabled");
    for joint in 0..2 {
        let job = run_job(
            &c,
            &d,
            json!({"kind": "calibration", "finger": 0, "joint": joint, "duration_s": 10, "activate": true}),
            60,
        )
        .await;
        check_accuracy(&job, joint);
        if joint == 1 {
            // The stiff distal joint: the string stops where the soft base
            // joint would be swept too far, and the report says so.
            let string = &job["result"]["report"]["excitation"]["string"];
            assert_eq!(string["limit"]["kind"], "sweep", "{string}");
            assert_eq!(string["limit"]["joint"], 0, "{string}");
        }
    }
    let (_, hand) = get(&c, &d.url("/v1/hand")).await;
    let cals = hand["fingers"][0]["calibrations"].as_array().unwrap();
    assert!(cals.iter().all(Value::is_i64), "{hand}");
    // Live estimates are calibrated now.
    let (_, latest) = get(&c, &d.url("/v1/estimates/latest")).await;
    assert_eq!(
        latest["estimates"][0]["quality"]["calibration_missing"],
        false
    );

    // The paper's cylinder: 127 mm, guessed 10 % too large.
    let guess = 0.0635 * 1.1;
    let job = run_job(
        &c,
        &d,
        json!({"kind": "trace", "finger": 0, "passes": 3,
               "target": {"kind": "cylinder", "center": [0.30, 0.0, 0.10], "axis": [0, 0, 1], "radius": guess}}),
        120,
    )
    .await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let diameter = job["result"]["fit"]["radius"].as_f64().unwrap() * 2.0;
    eprintln!("tour: traced diameter {:.2} mm", diameter * 1e3);
    assert!(
        (diameter - 0.127).abs() < 0.001,
        "traced diameter {:.2} mm",
        diameter * 1e3
    );
    assert!(job["result"]["points"].as_array().unwrap().len() > 100);
    drop(d);

    // The pin: restart on its scene with the same data directory (the
    // calibrations survive), approach it with the distal pad.
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/pin.toml");
    let d = Daemon::start(&dir.0, &["--scene", scene]);
    let (_, hand) = get(&c, &d.url("/v1/hand")).await;
    assert!(hand["fingers"][0]["calibrations"][1].is_i64(), "{hand}");
    post(&c, &d.url("/v1/hand/enable"), None).await;
    let job = run_job(
        &c,
        &d,
        json!({"kind": "localize", "finger": 0,
               "approach": {"point": [0.181, 0.105, 0.074], "direction": [-0.5, 0.0, -0.866]}}),
        60,
    )
    .await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let r = &job["result"];
    let best = r["best"].as_u64().expect("a best candidate") as usize;
    let p: Vec<f64> = r["candidates"][best]["point"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // The pin: axis along y through (0.180, ·, 0.0723), radius 2 mm, from
    // y = 0.085 to 0.125.
    let to_surface = ((p[0] - 0.180).hypot(p[2] - 0.0723) - 0.002).abs();
    eprintln!(
        "tour: localised {p:?}, {:.2} mm from the pin's surface",
        to_surface * 1e3
    );
    assert!(
        to_surface < 0.003,
        "{:.2} mm from the pin's surface",
        to_surface * 1e3
    );
    assert!((0.085..=0.125).contains(&p[1]), "y {}", p[1]);
    // The live estimate now uses the localised point while the contact lasts.
    let (_, latest) = get(&c, &d.url("/v1/estimates/latest")).await;
    let e = &latest["estimates"][0];
    if e["contact"] == "contact" {
        assert_eq!(e["contact_point"]["source"], "job", "{e}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_during_a_calibration_job_keeps_the_database() {
    let dir = TempDir::new("kill");
    let c = reqwest::Client::new();
    let d = Daemon::start(&dir.0, &[]);
    post(&c, &d.url("/v1/hand/enable"), None).await;
    let first = run_job(
        &c,
        &d,
        json!({"kind": "calibration", "finger": 0, "joint": 0, "duration_s": 4, "activate": true}),
        60,
    )
    .await;
    assert_eq!(first["status"], "succeeded", "{first}");
    let cal_id = first["result"]["calibration_id"].as_i64().unwrap();
    // An uploaded calibration too (acknowledged by its 201).
    let (s, second) = post(
        &c,
        &d.url("/v1/jobs"),
        Some(json!({"kind": "calibration", "finger": 1, "joint": 0, "duration_s": 10})),
    )
    .await;
    assert_eq!(s, 202);
    let job_id = second["id"].as_i64().unwrap();
    tokio::time::sleep(Duration::from_secs(2)).await;
    let (_, running) = get(&c, &d.url(&format!("/v1/jobs/{job_id}"))).await;
    assert_eq!(running["status"], "running");
    d.kill9();

    let d = Daemon::start(&dir.0, &[]);
    let job = wait_job(&c, &d, job_id, 5).await;
    assert_eq!(job["status"], "failed", "{job}");
    assert_eq!(job["error"]["code"], "interrupted");
    let (s, cal) = get(&c, &d.url(&format!("/v1/calibrations/{cal_id}"))).await;
    assert_eq!(s, 200);
    assert_eq!(cal["active"], true);
    assert_eq!(cal["matrix"], first["result"]["report"]["matrix"]);
    let (_, hand) = get(&c, &d.url("/v1/hand")).await;
    assert_eq!(hand["fingers"][0]["calibrations"][0], cal_id, "{hand}");
    let (_, all) = get(&c, &d.url("/v1/calibrations")).await;
    assert_eq!(all["calibrations"].as_array().unwrap().len(), 1, "{all}");
}
