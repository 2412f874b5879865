//! The paper's experiments in the simulator, with the bounds they must meet.

use handd::estimation::model::HandModel;
use handd::sim::experiments;
use handd::sim::hand::SimConfig;

#[test]
fn calibration_experiment_recovers_the_clock_and_fits() {
    let r = experiments::calibration::run(&SimConfig::default(), &HandModel::default_sdm(), 0, 8.0)
        .unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!((r.found_time_offset_s - r.true_time_offset_s).abs() < 0.002);
    // Mean errors vs truth below half a degree on every axis.
    for a in &r.vs_truth {
        assert!(a.mean_abs_error_deg < 0.5, "{a:?}");
    }
}

/// The shipped model of the paper's finger (`models/paper-finger.toml`): its
/// base joint, calibrated with the experiment's 10 s capture, sweeps the
/// paper's ranges (20° twist, 40° flexion, 7° abduction, each within 30 %)
/// and the fit's own error (against the simulator's truth) is within the
/// paper's mean and largest errors on every axis (0.29°/0.45°/0.13° and
/// 1.75°/4.2°/0.8°, which include its tracker's error). The built-in model,
/// whose twist flexure is stiffer, sweeps under half the paper's twist
/// under the same excitation.
#[test]
fn the_paper_finger_calibrates_over_the_papers_ranges_to_its_accuracy() {
    use experiments::calibration::{PAPER_MAX_DEG, PAPER_MEAN_DEG, PAPER_RANGE_DEG, run};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/paper-finger.toml");
    let model = handd::daemon::load_model_file(&path).unwrap();
    let r = run(&SimConfig::default(), &model, 0, 10.0).unwrap();
    for (k, a) in r.vs_truth.iter().enumerate() {
        let ratio = a.range_deg / PAPER_RANGE_DEG[k];
        assert!(
            (0.7..=1.3).contains(&ratio),
            "axis {k}: range {:.1}°",
            a.range_deg
        );
        assert!(a.mean_abs_error_deg <= PAPER_MEAN_DEG[k], "axis {k}: {a:?}");
        assert!(a.max_abs_error_deg <= PAPER_MAX_DEG[k], "axis {k}: {a:?}");
    }
    let built_in = run(&SimConfig::default(), &HandModel::default_sdm(), 0, 10.0).unwrap();
    let twist = built_in.vs_tracker[0].range_deg;
    assert!(
        twist < 0.5 * PAPER_RANGE_DEG[0],
        "built-in twist range {twist:.1}°"
    );
}

#[test]
fn trace_experiment_finds_the_cylinder() {
    let plan = experiments::trace::TracePlan::default();
    let r =
        experiments::trace::run(&SimConfig::default(), &HandModel::default_sdm(), &plan).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!(
        (r.circle.diameter - 0.127).abs() < 0.005,
        "{}",
        r.circle.diameter
    );
}

#[test]
fn localize_experiment_finds_the_edge() {
    let r = experiments::localize::run(&SimConfig::default(), &HandModel::default_sdm()).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    // The method on true deflections, and the whole chain through the
    // calibrated hall sensors: within a few millimetres of the true point.
    assert!(
        r.error_true_joints_m.unwrap() < 0.002,
        "{:?}",
        r.error_true_joints_m
    );
    assert!(r.error_m.unwrap() < 0.003, "{:?}", r.error_m);
    assert_eq!(r.best_faces, vec!["distal:-z"; 3]);
}

/// Seed 12's second proximal press: the calibration's error made the force
/// fitted at the true point lean 2.6 : 1 against the friction cone's 1 : 1,
/// and the pad lost to the link's end face 56 mm away (a radius of 0.7 mm,
/// 84 % of the pad's errors within 2σ). The friction test now allows for
/// the force's own error: the case's points are on the pad, and where the
/// end face still explains the readings the radius reaches it.
#[test]
fn a_calibration_error_that_tilts_the_force_does_not_move_the_point_off_the_pad() {
    let r =
        experiments::localize_live::run(&SimConfig::default(), &HandModel::default_sdm(), 10, 12)
            .unwrap();
    let s = r.summary.iter().find(|s| s.pad == "proximal").unwrap();
    eprintln!("{}", serde_json::to_string_pretty(s).unwrap());
    let within = s.within_2_sigma.unwrap_or(0.0);
    assert!(within >= 0.9, "proximal pad: {within} within 2σ");
    for c in r.cases.iter().filter(|c| c.pad == "proximal") {
        if let Some(e) = c.live_median_error_m {
            assert!(e < 0.003, "{c:?}");
        }
    }
}

/// Presses on random knobs at random hand orientations (no scene file),
/// rocked ±5°: the stream's live point is within 3 mm of the
/// simulator's true contact (median over the second half of the rocking)
/// on both pads. Before the pad of the loaded joint was preferred where
/// two pads explain the readings, presses on the proximal pad were put on
/// the distal pad, 7 mm away.
#[test]
fn live_points_of_rocked_presses_lie_within_3_mm_of_the_truth_on_both_pads() {
    let r =
        experiments::localize_live::run(&SimConfig::default(), &HandModel::default_sdm(), 10, 1)
            .unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r.summary).unwrap());
    for s in &r.summary {
        assert_eq!(s.cases, 5, "{s:?}");
        let median = s.median_m.unwrap_or(f64::INFINITY);
        assert!(
            median < 0.003,
            "{} pad: median {:.2} mm",
            s.pad,
            median * 1e3
        );
        let within = s.within_2_sigma.unwrap_or(0.0);
        assert!(within >= 0.9, "{} pad: {within} within 2σ", s.pad);
        assert!(
            s.live_share >= 0.5,
            "{} pad: live share {}",
            s.pad,
            s.live_share
        );
    }
    // Most live points of every case lie on the pad that was pressed (a
    // distal press near the distal pivot, whose mean load stays within the
    // calibration's error, was taken for the proximal pad before loads
    // that vary with the motion counted: see the pad choice in
    // estimation::localize::live), and the radius covers their errors.
    for pad in ["proximal", "distal"] {
        let wrong: Vec<_> = r
            .cases
            .iter()
            .filter(|c| c.pad == pad && c.live_samples > 0)
            .filter(|c| {
                let on_pad = c.live_faces.get(&format!("{pad}:-z")).copied().unwrap_or(0);
                on_pad * 2 <= c.live_samples
            })
            .map(|c| (&c.live_faces, c.live_median_error_m))
            .collect();
        assert!(wrong.is_empty(), "{pad} pad: {wrong:?}");
    }
}

/// An 8 s recording of finger 0's base joint in the simulator whose motion
/// starts at once (no rest before the pull): the random perturbation from
/// t = 0, the sharp pull at 0.3 s, the tracker 0.137 s late.
fn recording_without_rest(
    seed: u64,
) -> (
    Vec<handd::estimation::calibration::VoltageSample>,
    Vec<handd::estimation::calibration::TruthSample>,
    f64,
) {
    use handd::estimation::calibration::{TruthSample, VoltageSample};
    use handd::estimation::model::HandModel;
    use handd::sim::excitation::Excitation;
    use handd::sim::hand::SimHand;
    use handd::sim::scene::Scene;
    use nalgebra::Vector3;

    let config = SimConfig {
        seed,
        ..SimConfig::default()
    };
    let scene = Scene {
        objects: Vec::new(),
        ..Scene::default_scene()
    };
    let mut sim = SimHand::new(HandModel::default_sdm(), scene, config.clone());
    // Random pulls of 0.08/0.15/0.08 N RMS about a 0.1 N bias toward the
    // pad, in full from the first sample (their 0.5 s fade-in is over by
    // then), and a 0.3 N pull at 0.3 s.
    let mut e =
        Excitation::calibration(seed, Vector3::new(0.0, 0.0, -0.3), [0.08, 0.15, 0.08], 8.5)
            .with_bias(Vector3::new(0.0, 0.0, -0.1));
    e.pulse_at = 0.3;
    e.random_from = -0.5;
    sim.set_excitation(0, Some(e));
    let (mut samples, mut truth) = (Vec::new(), Vec::new());
    for _ in 0..8000 {
        let s = sim.step().unwrap();
        if let Some(counts) = &s.counts[0] {
            let v = counts[..2]
                .iter()
                .map(|&c| config.hall.to_volts(c))
                .collect();
            samples.push(VoltageSample { t: s.t, v });
        }
        if let Some(r) = s.tracker {
            truth.push(TruthSample {
                t: r.t,
                angles: r.angles,
            });
        }
    }
    (samples, truth, config.tracker.clock_offset)
}

/// Without a rest period the envelopes of the other motion swamp the
/// pull's: for seed 1 their best alignment correlates 0.69 (a 422 before),
/// for seed 2 it is 3.8 ms off. The fit residual finds the offset in both.
#[test]
fn auto_sync_without_a_rest_period_finds_the_offset_within_2_ms() {
    use handd::estimation::calibration::{CalibrationInput, SyncMode, calibrate};
    for seed in [1, 2, 3] {
        let (samples, truth, true_offset) = recording_without_rest(seed);
        assert!((true_offset - 0.137).abs() < 1e-12);
        let input = CalibrationInput {
            sync: SyncMode::Auto,
            ..CalibrationInput::new(samples, truth)
        };
        let out = calibrate(&input).expect("the offset is found");
        let r = &out.report;
        eprintln!(
            "seed {seed}: offset {:.5} s (true {true_offset}), correlation {:?}, method {:?}",
            r.time_offset_s, r.sync_correlation, r.sync_method
        );
        assert!(
            (r.time_offset_s - true_offset).abs() <= 0.002,
            "seed {seed}: found {} s, true {true_offset} s",
            r.time_offset_s
        );
    }
}
