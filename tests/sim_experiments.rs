//! The paper's experiments in the simulator, with the bounds they must meet.

use handd::sim::experiments;
use handd::sim::hand::SimConfig;

#[test]
fn calibration_experiment_recovers_the_clock_and_fits() {
    let r = experiments::calibration::run(&SimConfig::default(), 0, 8.0).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!((r.found_time_offset_s - r.true_time_offset_s).abs() < 0.002);
    // Mean errors vs truth below half a degree on every axis.
    for a in &r.vs_truth {
        assert!(a.mean_abs_error_deg < 0.5, "{a:?}");
    }
}

#[test]
fn trace_experiment_finds_the_cylinder() {
    let plan = experiments::trace::TracePlan::default();
    let r = experiments::trace::run(&SimConfig::default(), &plan).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!(
        (r.circle.diameter - 0.127).abs() < 0.005,
        "{}",
        r.circle.diameter
    );
}

#[test]
fn localize_experiment_finds_the_edge() {
    let r = experiments::localize::run(&SimConfig::default()).unwrap();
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
