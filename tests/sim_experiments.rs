//! The paper's experiments in the simulator, with the bounds they must meet.

use handd::sim::experiments;
use handd::sim::hand::SimConfig;

#[test]
fn calibration_experiment_recovers_the_clock_and_fits() {
    let r = experiments::calibration::run(&SimConfig::default(), 0, 8.0).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!((r.found_time_offset_s - r.true_time_offset_s).abs() < 0.002);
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
