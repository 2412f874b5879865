//! The kernel lane: the simulated hand and the host on a real `vcan0`
//! (SocketCAN), run inside the VM of `../shared/tools/vcan-vm-run.sh`:
//!
//! ```sh
//! CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_RUNNER=$PWD/../shared/tools/vcan-vm-run.sh \
//!     cargo test --all-features --test vcan -- --ignored --test-threads=1
//! ```
//!
//! The host must see 1 kHz per finger without sequence gaps, and the frames
//! it received, written as a candump log, must replay to the same samples.
//! The tests share `vcan0` and see each other's frames: run them one at a
//! time.
#![cfg(feature = "vcan_tests")]

use std::time::Duration;

use handd::bus::candump::{format_line, parse_log};
use handd::bus::{Bus, KernelCan, Replay, ReplaySpeed};
use handd::estimation::model::HandModel;
use handd::hand::device::{DeviceState, Sample};
use handd::sim::firmware::Firmware;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::node;
use handd::sim::scene::Scene;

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
    let mut dev = DeviceState::new(4);
    let mut samples: Vec<Sample> = Vec::new();
    let mut log = String::new();
    let origin = Duration::new(1_765_600_000, 0);
    while let Ok(Ok(rx)) = tokio::time::timeout(Duration::from_millis(500), host.recv()).await {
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
    eprintln!(
        "vcan0: {} samples per finger at {rate:.1} Hz, bus {:?}",
        f0.len(),
        dev.bus
    );
    // Wall-clock rate inside an emulated (TCG) VM: 1 kHz within 5 %. No
    // sample is lost either way (counts and SYNC gaps above).
    assert!(rate > 950.0 && rate < 1050.0, "{rate} Hz");

    // The capture replays to the same samples.
    let mut replay = Replay::new(parse_log(&log).unwrap(), ReplaySpeed::AsFastAsPossible);
    let mut again = DeviceState::new(4);
    let mut replayed = Vec::new();
    while let Ok(rx) = replay.recv().await {
        replayed.extend(
            again
                .on_frame(&rx.frame, rx.t)
                .map(|s| (s.finger, s.sync, s.counts)),
        );
    }
    let live: Vec<_> = samples
        .iter()
        .map(|s| (s.finger, s.sync, s.counts))
        .collect();
    assert_eq!(replayed, live);
}

/// `handd-sim serve --can vcan0` as a separate process: the host sees the
/// hand's protocol at 1 kHz per finger. (.ci/run copies the binary into the
/// VM with `VCANVM_EXTRA`.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "kernel lane: needs vcan0 (run with --ignored inside vcan-vm-run.sh)"]
async fn handd_sim_serves_vcan0() {
    let mut host = KernelCan::open("vcan0").expect("vcan0 in the VM");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_handd-sim"))
        .args(["serve", "--can", "vcan0", "--seconds", "1.5"])
        .spawn()
        .expect("handd-sim runs");
    let mut dev = DeviceState::new(4);
    let mut n0 = 0usize;
    while let Ok(Ok(rx)) = tokio::time::timeout(Duration::from_millis(800), host.recv()).await {
        if dev.on_frame(&rx.frame, rx.t).is_some_and(|s| s.finger == 0) {
            n0 += 1;
        }
    }
    assert!(child.wait().unwrap().success());
    assert!(
        (1490..=1500).contains(&n0),
        "{n0} samples of finger 0 in 1.5 s"
    );
    assert_eq!(dev.gaps(), 0, "{:?}", dev.bus);
}
