//! How much faster than real time the simulator runs for one finger at
//! 1 kHz: (a) free air at rest, (b) free air with the calibration
//! excitation on the tip (a Newton solve every step), (c) the fingertip
//! pressed against the default scene's 127 mm cylinder and dragged along it
//! (stick/slide contact solves every step).
//!
//! Every measurement runs batches of 1000 steps (1 s of simulated time) and
//! reports the time of one step, so the real-time factor is
//! `1 ms / (reported time)`: 20 µs is 50× real time, 10 µs is 100×.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use handd::estimation::model::{HandModel, default_finger};
use handd::motion::Trajectory;
use handd::sim::excitation::Excitation;
use handd::sim::hand::{SimConfig, SimHand};
use handd::sim::scene::Scene;
use nalgebra::{Isometry3, Translation3, Vector3};

/// Steps per batch: 1 s at 1 kHz.
const BATCH: usize = 1000;

/// Group name: the reported time is per step; ×real time = 1 ms ÷ it.
const GROUP: &str = "sim_1finger_1kHz_time_per_step__x_realtime_is_1ms_over_time";

fn one_finger() -> HandModel {
    HandModel {
        fingers: vec![default_finger("f0")],
        actuator: Default::default(),
    }
}

fn free_air() -> Scene {
    Scene {
        objects: Vec::new(),
        ..Scene::default_scene()
    }
}

fn config() -> SimConfig {
    let c = SimConfig::default();
    assert_eq!(c.rate_hz, 1000.0, "the bench assumes a 1 kHz sample rate");
    c
}

/// Runs `iters` batches of [`BATCH`] steps, calling `before_batch` (not
/// timed) ahead of each, and returns the mean time of one step.
fn time_per_step(
    sim: &mut SimHand,
    iters: u64,
    mut before_batch: impl FnMut(&mut SimHand),
) -> Duration {
    let mut total = Duration::ZERO;
    for _ in 0..iters {
        before_batch(sim);
        let start = Instant::now();
        for _ in 0..BATCH {
            black_box(sim.step().expect("simulation step"));
        }
        total += start.elapsed();
    }
    total / BATCH as u32
}

/// The mount pose of the default scene (hand along +x toward the cylinder).
fn mount() -> Isometry3<f64> {
    Scene::default_scene().mount.to_isometry()
}

/// How far the hand advances (+x) from the mount to press the tip on the
/// cylinder's side (rest tip ≈ 18.5 mm short of it), m.
const PRESS: f64 = 0.026;
/// Drag amplitude along the cylinder's axis (world z), m: well past the
/// ≈ 10 mm the tip can follow while sticking, so each cycle sticks near the
/// turning points and slides in between.
const DRAG: f64 = 0.040;
/// Drag speed, m/s.
const DRAG_SPEED: f64 = 0.16;

fn pressed() -> Isometry3<f64> {
    let m = mount();
    Isometry3::from_parts(
        Translation3::from(m.translation.vector + Vector3::new(PRESS, 0.0, 0.0)),
        m.rotation,
    )
}

/// The approach: from the mount to the pressed pose at 0.1 m/s, then a
/// short settle.
fn approach() -> Trajectory {
    Trajectory::hold(mount())
        .then_translate(Vector3::new(PRESS, 0.0, 0.0), 0.1)
        .then(pressed(), 0.1)
}

/// One second of dragging the pressed tip along the cylinder: up by
/// `DRAG`, down by `2 DRAG`, back up by `DRAG` (to the pressed pose again,
/// so cycles chain without a jump).
fn drag_cycle() -> Trajectory {
    let z = Vector3::new(0.0, 0.0, DRAG);
    let t = Trajectory::hold(pressed())
        .then_translate(z, DRAG_SPEED)
        .then_translate(-2.0 * z, DRAG_SPEED)
        .then_translate(z, DRAG_SPEED);
    assert!(
        (t.duration() - 1.0).abs() < 1e-9,
        "a drag cycle must last one batch"
    );
    t
}

/// A sim in the sliding-contact situation, checked: it runs the approach
/// and one drag cycle, then counts over two more cycles how many steps are
/// in contact with the cylinder and how many slide.
fn sliding_sim() -> SimHand {
    let scene = Scene::default_scene();
    assert_eq!(scene.objects.len(), 1, "the default scene has one cylinder");
    let mut sim = SimHand::new(one_finger(), scene, config());
    sim.set_trajectory(approach());
    let settle = (approach().duration() * 1000.0).round() as usize;
    for _ in 0..settle {
        sim.step().expect("approach step");
    }
    let cycle = drag_cycle();
    sim.set_trajectory(cycle.clone());
    for _ in 0..BATCH {
        sim.step().expect("drag step");
    }
    let (mut contact, mut sliding, mut max_pen) = (0usize, 0usize, 0.0f64);
    let n = 2 * BATCH;
    for k in 0..n {
        if k % BATCH == 0 {
            sim.set_trajectory(cycle.clone());
        }
        let s = sim.step().expect("drag step");
        let f = &s.sim_truth.fingers[0];
        max_pen = max_pen.max(f.penetration);
        if let Some(c) = &f.contact {
            assert_eq!(c.object, 0, "contact with an unexpected object");
            contact += 1;
            sliding += usize::from(c.sliding);
        }
    }
    eprintln!(
        "cylinder drag check: {contact}/{n} steps in contact, {sliding} sliding, \
         max penetration {:.2e} m",
        max_pen
    );
    assert!(
        contact * 10 >= n * 9,
        "cylinder drag: only {contact} of {n} steps in contact — the bench would \
         measure the free finger; adjust PRESS/DRAG"
    );
    assert!(
        sliding * 10 >= n,
        "cylinder drag: only {sliding} of {n} steps sliding — the bench would \
         measure sticking only; adjust PRESS/DRAG/DRAG_SPEED"
    );
    sim
}

fn bench_sim(c: &mut Criterion) {
    let mut g = c.benchmark_group(GROUP);
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));

    let mut sim = SimHand::new(one_finger(), free_air(), config());
    g.bench_function("a_free_air_at_rest", |b| {
        b.iter_custom(|iters| time_per_step(&mut sim, iters, |_| {}))
    });

    let mut sim = SimHand::new(one_finger(), free_air(), config());
    // Tip forces as in the calibration experiment, random from 1 s on and
    // (with a far end) for as long as the bench runs.
    let e = Excitation::calibration(1, Vector3::new(0.0, 0.0, -0.3), [0.08, 0.15, 0.08], 1.0e7)
        .with_bias(Vector3::new(0.0, 0.0, -0.1));
    sim.set_excitation(0, Some(e));
    for _ in 0..1500 {
        sim.step().expect("excitation lead-in");
    }
    g.bench_function("b_free_air_calibration_excitation", |b| {
        b.iter_custom(|iters| time_per_step(&mut sim, iters, |_| {}))
    });

    let mut sim = sliding_sim();
    let cycle = drag_cycle();
    g.bench_function("c_cylinder_pressed_and_dragged", |b| {
        b.iter_custom(|iters| time_per_step(&mut sim, iters, |s| s.set_trajectory(cycle.clone())))
    });
    g.finish();
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
