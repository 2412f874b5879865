//! A recorded session replays to the same samples: the simulated firmware's
//! frames are written as a `candump -l` log, read back, and decoded by the
//! host's device state, which must see exactly the samples it saw live.

use std::time::Duration;

use handd::bus::candump::{format_line, parse_log};
use handd::estimation::model::HandModel;
use handd::hand::device::{DeviceView, Sample};
use handd::sim::excitation::Excitation;
use handd::sim::firmware::Firmware;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::scene::Scene;
use nalgebra::Vector3;

#[test]
fn candump_log_replays_to_the_same_samples() {
    let mut hand = SimHand::new(
        HandModel::default_sdm(),
        Scene::default_scene(),
        SimConfig::default(),
    );
    hand.set_excitation(
        0,
        Some(Excitation::calibration(
            3,
            Vector3::new(0.0, 0.0, -0.3),
            [0.1; 3],
            2.0,
        )),
    );
    let mut fw = Firmware::new(hand, 3);
    let mut live = DeviceView::new(4);
    let mut live_samples: Vec<Sample> = Vec::new();
    let mut log = String::new();
    let t0 = Duration::new(1_765_600_000, 0);
    for k in 0..1000u32 {
        let t = t0 + Duration::from_micros(u64::from(k) * 1000);
        for f in fw.tick().unwrap() {
            live_samples.extend(live.on_frame(&f, t.as_secs_f64()));
            log.push_str(&format_line(t, "vcan0", &f));
            log.push('\n');
        }
    }
    let entries = parse_log(&log).unwrap();
    let mut replay = DeviceView::new(4);
    let replay_samples: Vec<Sample> = entries
        .iter()
        .filter_map(|e| replay.on_frame(&e.frame, e.timestamp.as_secs_f64()))
        .collect();
    assert_eq!(live_samples.len(), 4000);
    assert_eq!(replay_samples, live_samples);
    assert_eq!(replay.gaps(), 0);
    // The excited finger's counts moved: the log is not trivially constant.
    let c0: Vec<u16> = live_samples
        .iter()
        .filter(|s| s.finger == 0)
        .map(|s| s.counts[0])
        .collect();
    let (lo, hi) = (c0.iter().min().unwrap(), c0.iter().max().unwrap());
    assert!(hi - lo > 1000, "{lo}..{hi}");
}
