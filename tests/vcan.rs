//! The kernel lane: the simulated hand and the host on a real `vcan0`
//! (SocketCAN), run inside a small VM with a real Linux kernel by
//! `.ci/vcan-lane`, which also fetches can-utils' `candump`, copies the
//! binaries in and names candump in `VCAN_CANDUMP`.
//!
//! The host must receive every sample of the hand's 1 kHz clock without a
//! sequence gap, and the frames it received, written as a candump log, must
//! replay to the same samples; end to end, `handd` on `vcan0` with
//! `handd-sim` as the hand must serve calibrated estimates that candump's
//! capture replays to exactly. The tests share `vcan0` and see each other's
//! frames: run them one at a time.
//!
//! What the lane asserts is what handd guarantees, judged on the hand's own
//! clock (the SYNC counter): every frame counted, no gap, no SYNC gap, no
//! finger stale, the golden replay. The VM's CPUs are emulated, and how fast
//! they run depends on the machine that runs them (2–4× between machines of
//! one kind): when they cannot keep up with 1 kHz, the simulated hand's
//! clock runs slow with them (its ticks are late, none is skipped) and the
//! run takes longer. The wall-clock rates are printed, never asserted. Each
//! test also runs a negative control: the same checks on its capture with
//! one frame dropped must fail.
#![cfg(all(feature = "vcan_tests", feature = "daemon"))]

mod common;

use std::time::Duration;

use handd::bus::candump::{format_line, parse_log};
use handd::bus::{Bus, KernelCan, Replay, ReplaySpeed};
use handd::estimation::model::HandModel;
use handd::hand::device::{DeviceView, Sample};
use handd::pipeline::sensor_indices;
use handd::sim::firmware::Firmware;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::node;
use handd::sim::scene::Scene;

/// How long a receiver waits for the next frame before it decides the
/// hand has stopped. Generous: an emulated CPU on a busy host stalls for
/// whole seconds, and a stall is late, not lost.
const FRAME_WAIT: Duration = Duration::from_secs(10);

/// Replays a capture through a fresh host state: the samples' (finger,
/// SYNC, counts) and the state's sequence gaps.
async fn replay_samples(
    entries: Vec<handd::bus::candump::LogEntry>,
) -> (Vec<(u8, u16, [u16; 4])>, u64) {
    let mut replay = Replay::new(entries, ReplaySpeed::AsFastAsPossible);
    let mut dev = DeviceView::new(4);
    let mut out = Vec::new();
    while let Ok(rx) = replay.recv().await {
        out.extend(
            dev.on_frame(&rx.frame, rx.t)
                .map(|s| (s.finger, s.sync, s.counts)),
        );
    }
    (out, dev.gaps())
}

/// `entries` without the first SENSORS frame of finger 1 after the
/// `skip`-th entry: one frame lost, for the negative controls.
fn drop_one_frame(
    entries: &[handd::bus::candump::LogEntry],
    skip: usize,
) -> Vec<handd::bus::candump::LogEntry> {
    use handd::hand::protocol::{Message, decode};
    let victim = entries
        .iter()
        .enumerate()
        .skip(skip)
        .find(|(_, e)| matches!(decode(&e.frame), Ok(Message::Sensors { finger: 1, .. })))
        .map(|(i, _)| i)
        .expect("a SENSORS frame of finger 1 to drop");
    let mut out = entries.to_vec();
    out.remove(victim);
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "kernel lane: needs vcan0 (run with --ignored inside vcan-vm-run.sh)"]
async fn simulated_hand_on_vcan0_at_1khz() {
    let scene = Scene {
        objects: Vec::new(),
        ..Scene::default_scene()
    };
    let fw = Firmware::new(
        SimHand::new(HandModel::default_sdm(), scene, SimConfig::default()),
        1,
    );
    let hand_side = KernelCan::open("vcan0").expect("vcan0 in the VM");
    let mut host = KernelCan::open("vcan0").expect("vcan0 in the VM");
    let ticks = 2000;
    let task = tokio::spawn(node::run(fw, hand_side, Some(ticks)));
    let mut dev = DeviceView::new(4);
    let mut samples: Vec<Sample> = Vec::new();
    let mut log = String::new();
    let origin = Duration::new(1_765_600_000, 0);
    while let Ok(Ok(rx)) = tokio::time::timeout(FRAME_WAIT, host.recv()).await {
        let stamp = origin + Duration::from_secs_f64(rx.t);
        log.push_str(&format_line(stamp, "vcan0", &rx.frame));
        log.push('\n');
        samples.extend(dev.on_frame(&rx.frame, rx.t));
        if samples.len() == 4 * ticks as usize {
            break;
        }
    }
    task.await.unwrap().unwrap();
    assert_eq!(samples.len(), 4 * ticks as usize, "{:?}", dev.bus);
    assert_eq!(dev.gaps(), 0, "{:?}", dev.bus);
    let f0: Vec<f64> = samples
        .iter()
        .filter(|s| s.finger == 0)
        .map(|s| s.t)
        .collect();
    let rate = (f0.len() - 1) as f64 / (f0.last().unwrap() - f0.first().unwrap());
    // The wall-clock rate inside the emulated VM: reported, not asserted
    // (the counts above are what is guaranteed).
    eprintln!(
        "vcan0: {} samples per finger, {rate:.1} per second of wall clock, bus {:?}",
        f0.len(),
        dev.bus
    );
    assert!(
        dev.nodes.iter().all(|n| n.stale_events == 0),
        "{:?}",
        dev.nodes
    );

    // The capture replays to the same samples.
    let entries = parse_log(&log).unwrap();
    let (replayed, gaps) = replay_samples(entries.clone()).await;
    let live: Vec<_> = samples
        .iter()
        .map(|s| (s.finger, s.sync, s.counts))
        .collect();
    assert_eq!(gaps, 0);
    assert_eq!(replayed, live);

    // Negative control: the same checks on the capture with one frame
    // dropped fail (one sample short, one gap, not the live samples).
    let (short, gaps) = replay_samples(drop_one_frame(&entries, entries.len() / 2)).await;
    assert_eq!(short.len(), 4 * ticks as usize - 1);
    assert_eq!(gaps, 1);
    assert_ne!(short, live);
}

/// `handd-sim serve --can vcan0` as a separate process: the host sees the
/// hand's protocol at 1 kHz per finger. (.ci/run copies the binary into the
/// VM with `VCANVM_EXTRA`.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "kernel lane: needs vcan0 (run with --ignored inside vcan-vm-run.sh)"]
async fn handd_sim_serves_vcan0() {
    let mut host = KernelCan::open("vcan0").expect("vcan0 in the VM");
    let mut child =
        std::process::Command::new(common::bin("handd-sim", env!("CARGO_BIN_EXE_handd-sim")))
            .args(["serve", "--can", "vcan0", "--seconds", "1.5"])
            .spawn()
            .expect("handd-sim runs");
    let mut dev = DeviceView::new(4);
    let mut n0 = 0usize;
    while n0 < 1500 {
        let Ok(Ok(rx)) = tokio::time::timeout(FRAME_WAIT, host.recv()).await else {
            break;
        };
        if dev.on_frame(&rx.frame, rx.t).is_some_and(|s| s.finger == 0) {
            n0 += 1;
        }
    }
    assert!(child.wait().unwrap().success());
    assert!(
        (1490..=1500).contains(&n0),
        "{n0} samples of finger 0 in 1.5 s of the hand's clock"
    );
    assert_eq!(dev.gaps(), 0, "{:?}", dev.bus);
}

/// Seconds of the end-to-end run of the two processes, 10 (10 000 samples
/// per finger at 1 kHz) unless `VCAN_RUN_SECONDS` says otherwise.
fn run_seconds() -> u64 {
    std::env::var("VCAN_RUN_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10)
}
/// The golden comparison's tolerance (rad, N, V).
const GOLDEN_TOL: f64 = 1e-9;

/// A calibration recording of every joint of every finger, as the body of
/// `POST /v1/calibrations`: `seconds` of the calibration rig's string
/// excitation on all four fingertips at once (free air, seeds 11–14), the
/// sensor voltages at 1 kHz, and the simulator's true deflections at
/// 100 Hz as the tracker truth (same clock, so no sync).
fn calibration_bodies(seconds: f64) -> Vec<serde_json::Value> {
    use handd::sim::excitation::Excitation;
    use nalgebra::Vector3;
    let model = HandModel::default_sdm();
    let config = SimConfig::default();
    let scene = Scene {
        objects: Vec::new(),
        ..Scene::default_scene()
    };
    let mut sim = SimHand::new(model.clone(), scene, config.clone());
    for f in 0..model.fingers.len() {
        let e = Excitation::calibration(
            11 + f as u64,
            Vector3::new(0.0, 0.0, -0.2),
            [0.03, 0.05, 0.03],
            seconds,
        )
        .with_bias_swing(Vector3::new(0.0, 0.0, -0.4), 2.0, 0.0);
        sim.set_excitation(f, Some(e));
    }
    let index: Vec<Vec<Vec<usize>>> = model.fingers.iter().map(sensor_indices).collect();
    let n_joints: Vec<usize> = model.fingers.iter().map(|f| f.links.len()).collect();
    let mut samples = vec![Vec::new(); n_joints.iter().sum()];
    let mut truth = vec![Vec::new(); samples.len()];
    let steps = (seconds * config.rate_hz).round() as u64;
    for _ in 0..steps {
        let s = sim.step().expect("the calibration capture steps");
        let mut k = 0;
        for (f, counts) in s.counts.iter().enumerate() {
            for j in 0..n_joints[f] {
                if let Some(c) = counts {
                    let v: Vec<f64> = index[f][j]
                        .iter()
                        .map(|&i| config.hall.to_volts(c[i]))
                        .collect();
                    samples[k].push(serde_json::json!({"t": s.t, "v": v}));
                }
                if s.index % 10 == 0 {
                    let th = s.sim_truth.fingers[f].joints[j];
                    truth[k].push(serde_json::json!({"t": s.t, "angles": th}));
                }
                k += 1;
            }
        }
    }
    let mut bodies = Vec::new();
    let mut k = 0;
    for (f, &n) in n_joints.iter().enumerate() {
        for j in 0..n {
            bodies.push(serde_json::json!({
                "finger": f, "joint": j, "features": "paper", "sync": "none",
                "samples": std::mem::take(&mut samples[k]),
                "truth": std::mem::take(&mut truth[k]),
            }));
            k += 1;
        }
    }
    bodies
}

/// One estimate as the daemon served it.
#[derive(Debug, Clone, PartialEq)]
struct Served {
    finger: usize,
    seq: u64,
    sync: u16,
    joints: Vec<[f64; 3]>,
    force: Option<[f64; 3]>,
    volts: Vec<f64>,
    contact: String,
    calibration_missing: bool,
}

fn served(e: &serde_json::Value) -> Served {
    let triple = |v: &serde_json::Value| -> [f64; 3] {
        let a = v.as_array().expect("a 3-vector");
        assert_eq!(a.len(), 3, "{v}");
        [0, 1, 2].map(|i| a[i].as_f64().expect("a number"))
    };
    Served {
        finger: e["finger"].as_u64().expect("finger") as usize,
        seq: e["seq"].as_u64().expect("seq"),
        sync: u16::try_from(e["sync"].as_u64().expect("sync")).expect("a u16 SYNC"),
        joints: e["joints"]
            .as_array()
            .expect("joints")
            .iter()
            .map(triple)
            .collect(),
        force: (!e["force"].is_null()).then(|| triple(&e["force"])),
        volts: e["volts"]
            .as_array()
            .expect("volts")
            .iter()
            .map(|v| v.as_f64().expect("a voltage"))
            .collect(),
        contact: e["contact"].as_str().expect("contact").to_string(),
        calibration_missing: e["quality"]["calibration_missing"]
            .as_bool()
            .expect("quality.calibration_missing"),
    }
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= GOLDEN_TOL)
}

/// Whether a replayed estimate is the served one (`t` aside: it is
/// anchored to each host's clock at its first sample).
fn same(live: &Served, e: &handd::pipeline::Estimate) -> bool {
    let force_ok = match (&live.force, &e.force) {
        (None, None) => true,
        (Some(a), Some(b)) => close(a, b),
        _ => false,
    };
    live.sync == e.sync
        && live.joints.len() == e.joints.len()
        && live.joints.iter().zip(&e.joints).all(|(a, b)| close(a, b))
        && force_ok
        && close(&live.volts, &e.volts)
        && live.contact == serde_json::to_value(e.contact).unwrap()
        && live.calibration_missing == e.quality.calibration_missing
}

/// User + system CPU time of a process so far, s (Linux `/proc`, at the
/// usual 100 ticks per second).
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the parenthesised command name; utime, stime are 14, 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split(' ').collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Sends SIGINT (candump then flushes its log and exits) and waits.
fn interrupt(child: &mut std::process::Child) -> std::process::ExitStatus {
    let ok = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(ok.success());
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(s) = child.try_wait().expect("wait") {
            return s;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("candump did not stop on SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The whole stack as separate processes on `vcan0`: `handd-sim serve`
/// plays the hand, `handd --can vcan0` is the host, can-utils' `candump -l`
/// records the bus. The daemon gets a calibration of every joint through
/// the public API first; during the 10 s run it must count every sample of
/// the hand's 1 kHz clock per finger, with link health 1.0 and no sequence
/// gaps and no stale finger (however slowly the emulated CPUs let the hand's
/// clock run), and serve calibrated
/// estimates of the simulator's samples. Afterwards candump's log, replayed
/// through [`Replay`] and the daemon's pipeline with the daemon's stored
/// calibrations, must give the same estimates the daemon served (golden
/// comparison, matched on finger and SYNC counter). `.ci/vcan-lane` sets
/// `VCAN_CANDUMP` to the candump it fetched and copies it in.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "kernel lane: needs vcan0 (run with --ignored inside vcan-vm-run.sh)"]
async fn daemon_and_simulator_processes_on_vcan0_replay_to_the_same_estimates() {
    use std::collections::HashMap;
    use std::process::{Command, Stdio};
    use std::time::Instant;

    use common::{Daemon, TempDir, get, post};
    use handd::estimation::calibration::{Calibration, FeatureSet};
    use handd::pipeline::Pipeline;

    let run_seconds = run_seconds();
    let run_samples = run_seconds * 1000;
    let candump = std::env::var("VCAN_CANDUMP")
        .expect("VCAN_CANDUMP: the path of can-utils' candump (.ci/run fetches it)");
    let lane = Instant::now();
    let dir = TempDir::new("vcan");
    let c = reqwest::Client::builder()
        .timeout(Duration::from_secs(120))
        .build()
        .unwrap();

    // The calibration recordings, made before anything is on the bus.
    let t0 = Instant::now();
    let bodies = calibration_bodies(4.0);
    let capture_s = t0.elapsed().as_secs_f64();

    // candump first, then the daemon: both see the hand's first frame.
    let logs = dir.0.join("candump");
    std::fs::create_dir_all(&logs).unwrap();
    let mut dump = Command::new(&candump)
        .args(["-l", "vcan0"])
        .current_dir(&logs)
        .stdin(Stdio::null())
        .spawn()
        .expect("candump runs");
    let d = Daemon::start(&dir.0.join("data"), &["--can", "vcan0"]);

    let t0 = Instant::now();
    let mut ids = Vec::new();
    for b in &bodies {
        let (s, rec) = post(&c, &d.url("/v1/calibrations"), Some(b.clone())).await;
        assert_eq!(s, 201, "finger {} joint {}: {rec}", b["finger"], b["joint"]);
        let id = rec["id"].as_i64().expect("calibration id");
        let (s, act) = post(&c, &d.url(&format!("/v1/calibrations/{id}/activate")), None).await;
        assert_eq!(s, 200, "{act}");
        ids.push(id);
    }
    let fit_s = t0.elapsed().as_secs_f64();
    drop(bodies);
    let (_, hand) = get(&c, &d.url("/v1/hand")).await;
    for (f, finger) in hand["fingers"].as_array().unwrap().iter().enumerate() {
        let cals: Vec<i64> = finger["calibrations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_i64().expect("an active calibration"))
            .collect();
        assert_eq!(cals, ids[2 * f..2 * f + 2], "finger {f}: {hand}");
    }

    // The hand, for `run_seconds`.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut sim = Command::new(common::bin("handd-sim", env!("CARGO_BIN_EXE_handd-sim")))
        .args([
            "serve",
            "--can",
            "vcan0",
            "--seconds",
            &run_seconds.to_string(),
        ])
        .stdin(Stdio::null())
        .spawn()
        .expect("handd-sim runs");
    let started = Instant::now();
    let mut live: HashMap<(usize, u16), Served> = HashMap::new();
    let mut polls = 0u32;
    // (seconds since start, frames per finger, link health per finger)
    let mut hands: Vec<(f64, Vec<u64>, Vec<f64>)> = Vec::new();
    let mut next_hand = 1.0;
    // CPU seconds of each process (handd-sim, handd, candump), last seen.
    let pids = [sim.id(), d.child.id(), dump.id()];
    let mut cpu = [0.0f64; 3];
    // The run may take as long as the emulated CPUs need, as long as the
    // daemon keeps counting frames.
    let mut progress = (0u64, Instant::now());
    let sim_status = loop {
        for (i, pid) in pids.iter().enumerate() {
            cpu[i] = cpu_seconds(*pid).unwrap_or(cpu[i]);
        }
        if let Some(s) = sim.try_wait().unwrap() {
            break s;
        }
        let elapsed = started.elapsed().as_secs_f64();
        if let Some((_, n, _)) = hands.last() {
            let total: u64 = n.iter().sum();
            if total > progress.0 {
                progress = (total, Instant::now());
            }
        }
        assert!(
            progress.1.elapsed() < Duration::from_secs(60),
            "no frame counted for 60 s ({elapsed:.0} s into the run): {hands:?}"
        );
        let (s, latest) = get(&c, &d.url("/v1/estimates/latest")).await;
        assert_eq!(s, 200);
        polls += 1;
        for e in latest["estimates"].as_array().unwrap() {
            // A stale estimate repeats the last sample's values (the bus
            // fell silent for 50 ms of host time: the slow VM); only the
            // estimates of samples are compared.
            if !e.is_null() && e["quality"]["stale"] != true {
                let e = served(e);
                live.insert((e.finger, e.sync), e);
            }
        }
        if elapsed >= next_hand {
            let (_, h) = get(&c, &d.url("/v1/hand")).await;
            let fingers = h["fingers"].as_array().unwrap();
            hands.push((
                started.elapsed().as_secs_f64(),
                fingers
                    .iter()
                    .map(|f| f["frames"].as_u64().unwrap())
                    .collect(),
                fingers
                    .iter()
                    .map(|f| f["link_health"].as_f64().unwrap())
                    .collect(),
            ));
            next_hand += 1.0;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let run_s = started.elapsed().as_secs_f64();
    assert!(sim_status.success(), "handd-sim: {sim_status}");
    // The daemon may still be reading what the kernel buffered for it:
    // wait until its frame count stands still.
    let mut hand = serde_json::Value::Null;
    let drain = Instant::now();
    loop {
        tokio::time::sleep(Duration::from_millis(300)).await;
        let (_, h) = get(&c, &d.url("/v1/hand")).await;
        let settled = h["bus"]["frames"] == hand["bus"]["frames"];
        hand = h;
        if settled || drain.elapsed() > Duration::from_secs(30) {
            break;
        }
    }
    let dump_status = interrupt(&mut dump);
    assert!(
        dump_status.success() || dump_status.code().is_none(),
        "candump: {dump_status}"
    );
    let (_, records) = get(&c, &d.url("/v1/calibrations")).await;
    drop(d);

    // Every sample arrived, none was lost, and the link was healthy
    // throughout (after the first second, whose window is not yet full).
    let bus = &hand["bus"];
    let fingers = hand["fingers"].as_array().unwrap();
    let field = |k: &str| -> Vec<u64> { fingers.iter().map(|f| f[k].as_u64().unwrap()).collect() };
    // Link health once its one-second window is full; the rate while the
    // hand streams.
    let healthy: Vec<&(f64, Vec<u64>, Vec<f64>)> = hands
        .iter()
        .filter(|(_, n, _)| n.iter().all(|&n| n >= 1500))
        .collect();
    let streaming: Vec<&(f64, Vec<u64>, Vec<f64>)> = hands
        .iter()
        .filter(|(_, n, _)| n.iter().all(|&n| n > 0 && n < run_samples))
        .collect();
    assert!(!healthy.is_empty() && streaming.len() >= 2, "{hands:?}");
    let (first, last) = (streaming[0], streaming[streaming.len() - 1]);
    let rates: Vec<f64> = (0..4)
        .map(|f| (last.1[f] - first.1[f]) as f64 / (last.0 - first.0))
        .collect();
    let min_health = healthy
        .iter()
        .flat_map(|(_, _, h)| h.iter().copied())
        .fold(f64::INFINITY, f64::min);
    // Wall-clock figures: reported, not asserted (the emulated CPUs set
    // them; the hand's clock runs slow with them).
    eprintln!(
        "vcan lane: calibration capture {capture_s:.1} s, 8 fits + activations {fit_s:.1} s; \
         the {run_seconds} s run took {run_s:.2} s (hand clock / wall clock {:.2}); \
         daemon frames/s per finger of wall clock {rates:.1?} \
         ({:.1} s to {:.1} s), min link health {min_health}; frames {:?}, gaps {:?}, \
         SYNC gaps {}, stale events {:?}, bus silent events {}; CPU s: handd-sim {:.1}, \
         handd {:.1}, candump {:.1}",
        run_seconds as f64 / run_s,
        first.0,
        last.0,
        field("frames"),
        field("gaps"),
        bus["sync_gaps"],
        field("stale_events"),
        bus["silent_events"],
        cpu[0],
        cpu[1],
        cpu[2],
    );
    assert_eq!(bus["sync_gaps"], 0, "{hand}");
    assert_eq!(bus["undecodable"], 0, "{hand}");
    assert_eq!(bus["unknown_id"], 0, "{hand}");
    assert_eq!(bus["error_frames"], 0, "{hand}");
    assert_eq!(field("frames"), [run_samples; 4], "{hand}");
    assert_eq!(field("gaps"), [0; 4], "{hand}");
    // Stale on the hand's clock: a finger missing from SYNCs. None was.
    assert_eq!(field("stale_events"), [0; 4], "{hand}");
    for (t, _, health) in &healthy {
        for (f, h) in health.iter().enumerate() {
            assert!(*h >= 0.999, "finger {f} link health {h} at {t:.1} s");
        }
    }
    for (f, r) in rates.iter().enumerate() {
        assert!(*r > 0.0 && *r < 1050.0, "finger {f}: {r:.1} frames/s");
    }

    // The estimates were calibrated and plausible: the fingers hang in free
    // air, so the true deflection is zero and the calibrated one is noise.
    let per_finger: Vec<usize> = (0..4)
        .map(|f| live.keys().filter(|(g, _)| *g == f).count())
        .collect();
    assert!(
        per_finger.iter().all(|&n| n >= 20),
        "{per_finger:?} in {polls} polls"
    );
    let mut worst = 0.0f64;
    for e in live.values() {
        assert!(!e.calibration_missing, "{e:?}");
        assert_eq!(e.joints.len(), 2);
        for th in &e.joints {
            for x in th {
                worst = worst.max(x.abs());
            }
        }
    }
    assert!(
        worst < 1f64.to_radians(),
        "largest deflection {:.3}°",
        worst.to_degrees()
    );
    assert!(worst > 0.0, "all deflections exactly zero: uncalibrated?");

    // The served samples are the simulator's, bit for bit: the same hand
    // (seed, scene) stepped here gives the same counts at each SYNC.
    let check_steps = 3000u16;
    let mut twin = SimHand::new(
        HandModel::default_sdm(),
        Scene::default_scene(),
        SimConfig::default(),
    );
    let hall = SimConfig::default().hall;
    let mut checked = 0;
    for k in 0..check_steps {
        let s = twin.step().unwrap();
        for f in 0..4 {
            if let Some(e) = live.get(&(f, k)) {
                let want: Vec<f64> = s.counts[f]
                    .as_ref()
                    .unwrap()
                    .iter()
                    .map(|&c| hall.to_volts(c))
                    .collect();
                assert!(
                    close(&e.volts, &want),
                    "finger {f} SYNC {k}: {:?} vs {want:?}",
                    e.volts
                );
                checked += 1;
            }
        }
    }
    assert!(
        checked >= 20,
        "{checked} estimates in the first {check_steps} samples"
    );

    // The golden comparison. candump's log through the replay backend and
    // the daemon's pipeline, with the daemon's stored calibrations. `seq`
    // counts from the first sample the daemon saw, which need not be the
    // log's first: each finger starts at the SYNC the served `seq` implies.
    let name = std::fs::read_dir(&logs)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "log"))
        .expect("candump wrote a log");
    let text = std::fs::read_to_string(&name).unwrap();
    let entries = parse_log(&text).expect("candump's log parses");
    // Each finger's first sample: from its earliest served estimate (seq
    // counts the stale repeats too, so later ones may be ahead of SYNC by
    // the repeats before them, never behind: no sample lost).
    let mut earliest: [Option<&Served>; 4] = [None; 4];
    for e in live.values() {
        let slot = &mut earliest[e.finger];
        if slot.is_none_or(|x| e.seq < x.seq) {
            *slot = Some(e);
        }
    }
    let first_sync: [Option<u16>; 4] =
        earliest.map(|e| e.map(|e| e.sync.wrapping_sub((e.seq - 1) as u16)));
    let mut repeats = [0u64; 4];
    for e in live.values() {
        let f0 = first_sync[e.finger].expect("a first sample");
        let samples_before = u64::from(e.sync.wrapping_sub(f0));
        assert!(
            e.seq > samples_before,
            "finger {}: seq {} at SYNC {} (first {f0}): a sample lost",
            e.finger,
            e.seq,
            e.sync
        );
        repeats[e.finger] = repeats[e.finger].max(e.seq - 1 - samples_before);
    }
    eprintln!("vcan lane: stale repeats before the last served estimate per finger {repeats:?}");
    let make_pipeline = || {
        let model = HandModel::default_sdm();
        let mut pipeline = Pipeline::new(model, handd::pipeline::PipelineConfig::live()).unwrap();
        for r in records["calibrations"].as_array().unwrap() {
            if r["active"] != true {
                continue;
            }
            let names: Vec<String> = serde_json::from_value(r["features"].clone()).unwrap();
            let matrix: Vec<Vec<f64>> = serde_json::from_value(r["matrix"].clone()).unwrap();
            let rest: Vec<f64> = serde_json::from_value(r["rest"].clone()).unwrap();
            let cal =
                Calibration::new(FeatureSet::from_names(&names).unwrap(), &matrix, rest).unwrap();
            let (f, j) = (r["finger"].as_u64().unwrap(), r["joint"].as_u64().unwrap());
            pipeline
                .set_calibration(f as usize, j as usize, Some(cal))
                .unwrap();
        }
        pipeline
    };
    // Negative control first: with one frame of finger 1 dropped from the
    // middle of the log, the same checks fail (a sample short, a gap, and
    // the served estimates after it no longer match).
    let (samples, gaps, replayed) = replay_estimates(
        drop_one_frame(&entries, entries.len() / 2),
        make_pipeline(),
        first_sync,
    )
    .await;
    let mut want = [run_samples; 4];
    want[1] -= 1;
    assert_eq!(samples, want);
    assert_eq!(gaps, 1);
    let by_sync =
        |replayed: &std::collections::HashMap<(usize, u64), handd::pipeline::Estimate>| {
            replayed
                .values()
                .map(|e| ((e.finger, e.sync), e.clone()))
                .collect::<HashMap<(usize, u16), handd::pipeline::Estimate>>()
        };
    // A replayed estimate's seq counts the samples before it: one less
    // than its SYNC's distance from the first sample once one was lost.
    let in_step = |r: &handd::pipeline::Estimate| {
        first_sync[r.finger].is_some_and(|f0| r.seq - 1 == u64::from(r.sync.wrapping_sub(f0)))
    };
    let replayed = by_sync(&replayed);
    let mismatched = live
        .values()
        .filter(|e| {
            replayed
                .get(&(e.finger, e.sync))
                .is_none_or(|r| !same(e, r) || !in_step(r))
        })
        .count();
    assert!(mismatched > 0, "a dropped frame went unnoticed");

    let (samples, gaps, replayed) = replay_estimates(entries, make_pipeline(), first_sync).await;
    assert_eq!(samples, [run_samples; 4], "the log holds every sample");
    assert_eq!(gaps, 0);
    let replayed = by_sync(&replayed);
    let mut equal = 0usize;
    let mut shifted_equal = 0usize;
    for e in live.values() {
        let r = replayed
            .get(&(e.finger, e.sync))
            .unwrap_or_else(|| panic!("finger {} SYNC {} not in the replay", e.finger, e.sync));
        assert!(same(e, r), "served {e:?}\nreplayed {r:?}");
        assert!(in_step(r), "replayed {r:?}: a sample lost before it");
        equal += 1;
        if replayed
            .get(&(e.finger, e.sync.wrapping_add(1)))
            .is_some_and(|r| {
                let mut shifted = e.clone();
                shifted.sync = shifted.sync.wrapping_add(1);
                same(&shifted, r)
            })
        {
            shifted_equal += 1;
        }
    }
    // The comparison can tell neighbouring samples apart (sensor noise):
    // one sample off would not pass.
    assert_eq!(
        shifted_equal, 0,
        "{shifted_equal} estimates equal to their successor"
    );
    eprintln!(
        "vcan lane: golden comparison of {equal} served estimates ({per_finger:?} per finger, \
         {polls} polls) with the replay of {} candump lines: all equal within {GOLDEN_TOL:e} \
         ({mismatched} unequal with one frame dropped); test took {:.1} s",
        text.lines().count(),
        lane.elapsed().as_secs_f64()
    );
}

/// candump's log through the replay backend and a pipeline: samples per
/// finger, sequence gaps, and the estimates by (finger, seq). `seq` counts
/// from the first sample the daemon saw, which need not be the log's first:
/// each finger starts at the SYNC in `first_sync`.
async fn replay_estimates(
    entries: Vec<handd::bus::candump::LogEntry>,
    mut pipeline: handd::pipeline::Pipeline,
    first_sync: [Option<u16>; 4],
) -> (
    [u64; 4],
    u64,
    std::collections::HashMap<(usize, u64), handd::pipeline::Estimate>,
) {
    let mut replay = Replay::new(entries, ReplaySpeed::AsFastAsPossible);
    let mut dev = DeviceView::new(4);
    let mut started = [false; 4];
    let mut replayed = std::collections::HashMap::new();
    let mut samples = [0u64; 4];
    let hand_pose = nalgebra::Isometry3::identity();
    while let Ok(rx) = replay.recv().await {
        let status = dev.actuator;
        let sample = dev.on_frame(&rx.frame, rx.t);
        if let Some(a) = dev.actuator.filter(|a| Some(*a) != status) {
            pipeline.actuator_status(&a);
        }
        let Some(s) = sample else {
            continue;
        };
        let f = usize::from(s.finger);
        samples[f] += 1;
        if !started[f] {
            if Some(s.sync) != first_sync[f] {
                continue;
            }
            started[f] = true;
        }
        let e = pipeline.process(&s, &hand_pose, false).unwrap();
        replayed.insert((f, e.seq), e);
    }
    (samples, dev.gaps(), replayed)
}
