//! The whole simulated hand: determinism, faults, tracker, and ground truth.

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

use handd::estimation::model::HandModel;
use handd::sim::excitation::Excitation;
use handd::sim::hand::{SimConfig, SimHand, Window};
use handd::sim::scene::Scene;
use nalgebra::Vector3;

fn run_hash(seed: u64, steps: usize) -> u64 {
    let config = SimConfig {
        seed,
        ..SimConfig::default()
    };
    let mut sim = SimHand::new(HandModel::default_sdm(), Scene::default_scene(), config);
    sim.set_excitation(
        0,
        Some(Excitation::calibration(
            seed,
            Vector3::new(0.0, 0.0, -0.3),
            [0.1; 3],
            2.0,
        )),
    );
    let mut h = DefaultHasher::new();
    for _ in 0..steps {
        let s = sim.step().unwrap();
        s.counts.hash(&mut h);
    }
    h.finish()
}

#[test]
fn same_seed_same_stream_bit_for_bit() {
    let a = run_hash(7, 1500);
    assert_eq!(a, run_hash(7, 1500));
    assert_ne!(a, run_hash(8, 1500));
}

#[test]
fn silent_node_and_stuck_sensor_faults() {
    let mut sim = SimHand::new(
        HandModel::default_sdm(),
        Scene::default_scene(),
        SimConfig::default(),
    );
    sim.faults_mut().silent.push((
        2,
        Window {
            from: 0.010,
            to: 0.020,
        },
    ));
    sim.faults_mut().stuck.push((
        0,
        1,
        Window {
            from: 0.005,
            to: 1.0,
        },
    ));
    let mut stuck_value = None;
    for k in 0..40 {
        let s = sim.step().unwrap();
        let t = k as f64 * 0.001;
        assert_eq!(
            s.counts[2].is_none(),
            (0.010..0.020).contains(&t),
            "step {k}"
        );
        let c = s.counts[0].as_ref().unwrap()[1];
        if k >= 5 {
            assert_eq!(*stuck_value.get_or_insert(c), c, "step {k}");
        }
    }
}

#[test]
fn tracker_reports_at_100_hz_with_its_offset() {
    let mut sim = SimHand::new(
        HandModel::default_sdm(),
        Scene::default_scene(),
        SimConfig::default(),
    );
    let reports: Vec<_> = (0..1000)
        .filter_map(|_| sim.step().unwrap().tracker)
        .collect();
    assert_eq!(reports.len(), 100);
    // Default tracker clock lags by 0.137 s.
    assert!((reports[10].t - (0.1 - 0.137)).abs() < 1e-9);
}

#[test]
fn sensors_at_rest_read_the_dipole_rest_voltage() {
    let mut sim = SimHand::new(
        HandModel::default_sdm(),
        Scene::default_scene(),
        SimConfig::default(),
    );
    let ideal = sim.ideal_volts(0, &[Vector3::zeros(), Vector3::zeros()]);
    let n = 500;
    let mut sum = [0.0; 4];
    for _ in 0..n {
        let s = sim.step().unwrap();
        for (acc, c) in sum.iter_mut().zip(s.counts[0].as_ref().unwrap()) {
            *acc += f64::from(*c) * 5.0 / 65535.0;
        }
    }
    for (acc, v) in sum.iter().zip(&ideal) {
        // Mean of 500 samples with 1 mV noise: standard error 45 µV.
        assert!(
            (acc / n as f64 - v).abs() < 2e-4,
            "{} vs {v}",
            acc / n as f64
        );
    }
    let truth = &sim.step().unwrap().sim_truth;
    assert!(truth.fingers.iter().all(|f| f.contact.is_none()));
}

/// The simulator gives each joint the sensors its model names and puts
/// them on the bus in the model's order: here finger 0 lists one sensor on
/// its distal joint before two on its base joint.
#[test]
fn each_joint_reads_the_sensors_its_model_gives_it_in_model_order() {
    use handd::estimation::model::SensorGroup;
    use handd::sim::hall::{HallElectrical, JointSensors};
    let mut model = HandModel::default_sdm();
    model.fingers[0].sensors = vec![
        SensorGroup { joint: 1, count: 1 },
        SensorGroup { joint: 0, count: 2 },
    ];
    let sim = SimHand::new(model, Scene::default_scene(), SimConfig::default());
    let theta = [
        Vector3::new(0.01, 0.2, -0.03),
        Vector3::new(-0.02, 0.1, 0.04),
    ];
    let e = HallElectrical::default();
    let distal = JointSensors::layout(1).volts(&theta[1], &e);
    let base = JointSensors::layout(2).volts(&theta[0], &e);
    let want: Vec<f64> = distal.into_iter().chain(base).collect();
    assert_eq!(sim.ideal_volts(0, &theta), want);
    // The other fingers keep two sensors per joint, joint by joint.
    let two = |t| JointSensors::default_layout().volts(t, &e);
    let want: Vec<f64> = two(&theta[0]).into_iter().chain(two(&theta[1])).collect();
    assert_eq!(sim.ideal_volts(1, &theta), want);
}
