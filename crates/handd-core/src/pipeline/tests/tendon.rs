//! The tendon's share of the deflection, against the simulated hand: its
//! firmware winds the tendon, its finger flexes under the tension (with the
//! flexures' lag), and the pipeline is fed the simulator's true deflections
//! and the actuator's reports exactly as the link feeds them (a tick's
//! samples, then its ACTUATOR_STATUS), so that what is tested is the
//! expected-position model, not a calibration.

use nalgebra::Vector3;

use crate::estimation::geometry::{Pose, Quat};
use crate::estimation::kinematics::forward;
use crate::estimation::model::HandModel;
use crate::hand::protocol::{ActuatorCommand, Message, decode, encode};
use crate::pipeline::*;
use crate::sim::firmware::Firmware;
use crate::sim::hand::{SimConfig, SimHand, SimTruth};
use crate::sim::objects::{Object, Sphere};
use crate::sim::scene::Scene;

/// The live estimates' thresholds (1.5° on every axis of the base joint).
fn live_config() -> PipelineConfig {
    crate::pipeline::PipelineConfig::live()
}

fn firmware(model: &HandModel, objects: Vec<Object>) -> Firmware {
    let scene = Scene {
        mount: Pose {
            position: [0.1, 0.0, 0.1],
            orientation: Quat::IDENTITY,
        },
        objects,
        ..Scene::default_scene()
    };
    Firmware::new(SimHand::new(model.clone(), scene, SimConfig::default()), 1)
}

/// What one run gave, per tick of finger 0.
struct Run {
    estimates: Vec<Estimate>,
    truths: Vec<SimTruth>,
}

/// Runs the hand for `ticks` ticks with the tendon commanded to
/// `travel(k)` metres at tick k (the firmware ramps at its 50 mm/s), and
/// feeds `pipe` finger 0's true deflections and every actuator report.
/// `hold` gives finger 0 a held contact point from the truth from that
/// tick on (as a localise job would).
fn run(
    fw: &mut Firmware,
    pipe: &mut Pipeline,
    ticks: usize,
    travel: impl Fn(usize) -> f64,
    hold: Option<usize>,
) -> Run {
    let mut out = Run {
        estimates: Vec::new(),
        truths: Vec::new(),
    };
    for k in 0..ticks {
        fw.receive(&encode(&Message::HostHeartbeat { counter: k as u8 }));
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::position_from_m(travel(k), true, k as u8),
        )));
        let frames = fw.tick().expect("a tick");
        let tick = fw.take_truth().expect("the tick's truth");
        let truth = tick.truth;
        let f0 = &truth.fingers[0];
        if hold.is_some_and(|h| k >= h) {
            if let Some(c) = &f0.contact {
                let link = pipe.model().fingers[0]
                    .links
                    .iter()
                    .position(|l| l.name == c.link)
                    .expect("the contact's link");
                pipe.hold_contact(
                    0,
                    Some(HeldContact {
                        link,
                        point_link: Vector3::from(c.point_link),
                        face: None,
                        uncertainty: None,
                    }),
                );
            }
        }
        let joints: Vec<Vector3<f64>> = f0.joints.iter().map(|j| Vector3::from(*j)).collect();
        let hand = truth.hand_pose.to_isometry();
        let e = pipe
            .process_deflections(0, tick.sync, &joints, &hand)
            .expect("an estimate");
        for f in &frames {
            if let Ok(Message::ActuatorStatus(s)) = decode(f) {
                pipe.actuator_status(&s);
            }
        }
        out.estimates.push(e);
        out.truths.push(truth);
    }
    out
}

/// Tendon travel: wound at full speed to `to` metres from tick 100, held,
/// let out from tick `release`.
fn grasp(to: f64, release: usize) -> impl Fn(usize) -> f64 {
    move |k| if (100..release).contains(&k) { to } else { 0.0 }
}

/// The largest measured deflection of the base joint, rad.
fn largest_flexion(run: &Run) -> f64 {
    run.estimates
        .iter()
        .map(|e| Vector3::from(e.joints[0]).amax())
        .fold(0.0, f64::max)
}

#[test]
fn a_grasp_in_free_air_reads_as_no_contact() {
    let model = HandModel::default_sdm();
    let mut fw = firmware(&model, Vec::new());
    let mut p = Pipeline::new(model.clone(), live_config()).unwrap();
    // 3 mm of travel, 3 N at 1000 N/m: the tendon alone flexes the base
    // joint by 3 N · 8 mm / 0.05 N·m/rad = 0.48 rad, 18 times the 1.5°
    // threshold, at the motor's full 50 mm/s (8 rad/s of flexion).
    let r = run(&mut fw, &mut p, 900, grasp(0.003, 500), None);
    let flexed = largest_flexion(&r);
    assert!(
        flexed > 0.45,
        "the tendon flexed the base joint {flexed} rad"
    );
    assert!(
        r.truths.iter().all(|t| t.fingers[0].contact.is_none()),
        "free air: the simulator has no contact"
    );
    let contacts: Vec<usize> = (0..r.estimates.len())
        .filter(|&k| r.estimates[k].contact == ContactState::Contact)
        .collect();
    assert!(
        contacts.is_empty(),
        "{} samples read as contact, first at tick {:?}",
        contacts.len(),
        contacts.first()
    );
}

#[test]
fn without_the_flexures_lag_the_same_grasp_reads_as_contact() {
    // The negative control: the static expected position (the paper's)
    // lags the finger's own lag behind at full speed, by 8 rad/s · 20 ms.
    let mut model = HandModel::default_sdm();
    let sim_model = model.clone();
    for f in &mut model.fingers {
        if let Some(t) = &mut f.tendon {
            t.lag_s = 0.0;
        }
    }
    let mut fw = firmware(&sim_model, Vec::new());
    let mut p = Pipeline::new(model, live_config()).unwrap();
    let r = run(&mut fw, &mut p, 900, grasp(0.003, 500), None);
    assert!(
        r.estimates
            .iter()
            .any(|e| e.contact == ContactState::Contact),
        "a static expected position misses the lag"
    );
}

#[test]
fn without_the_tendon_model_a_grasp_in_free_air_reads_as_contact() {
    // What the pipeline did before it knew the tension: no reports.
    let model = HandModel::default_sdm();
    let mut fw = firmware(&model, Vec::new());
    let mut p = Pipeline::new(model, live_config()).unwrap();
    let mut contact = false;
    for k in 0..600 {
        fw.receive(&encode(&Message::HostHeartbeat { counter: k as u8 }));
        fw.receive(&encode(&Message::ActuatorCommand(
            ActuatorCommand::position_from_m(if k >= 100 { 0.003 } else { 0.0 }, true, k as u8),
        )));
        fw.tick().unwrap();
        let tick = fw.take_truth().unwrap();
        let joints: Vec<Vector3<f64>> = tick.truth.fingers[0]
            .joints
            .iter()
            .map(|j| Vector3::from(*j))
            .collect();
        let hand = tick.truth.hand_pose.to_isometry();
        let e = p.process_deflections(0, tick.sync, &joints, &hand).unwrap();
        contact |= e.contact == ContactState::Contact;
    }
    assert!(contact);
}

/// A ball of 20 mm radius 5 mm off the middle of finger 0's distal pad at
/// rest, on the pad's side (where the tendon flexes it).
fn ball_under_finger_0(model: &HandModel) -> Object {
    let f = &model.fingers[0];
    let mount = Pose {
        position: [0.1, 0.0, 0.1],
        orientation: Quat::IDENTITY,
    }
    .to_isometry();
    let rest = vec![Vector3::zeros(); f.links.len()];
    let pose = forward(f, &mount, &rest).unwrap();
    let (lo, hi) = (f.links[1].geometry.min, f.links[1].geometry.max);
    let pad_centre = Vector3::new(0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]);
    let centre = pose.to_world(1, &(pad_centre - Vector3::z() * 0.025));
    Object::Sphere(Sphere {
        name: None,
        friction: None,
        center: centre.into(),
        radius: 0.02,
    })
}

#[test]
fn a_grasp_on_a_ball_reads_the_contact_and_its_force_without_the_tendons_share() {
    let model = HandModel::default_sdm();
    let mut fw = firmware(&model, vec![ball_under_finger_0(&model)]);
    let mut p = Pipeline::new(model.clone(), live_config()).unwrap();
    // Wound at 5 mm/s (the grasp job's speed) to 4 N; the finger meets the
    // ball on the way and presses.
    let travel = |k: usize| (k.saturating_sub(100) as f64 * 5e-6).min(0.004);
    let r = run(&mut fw, &mut p, 1900, travel, Some(1000));
    let touched = r
        .truths
        .iter()
        .position(|t| t.fingers[0].contact.is_some())
        .expect("the finger reaches the ball");
    let last = r.estimates.len() - 1;
    let (e, t) = (&r.estimates[last], &r.truths[last]);
    assert_eq!(e.contact, ContactState::Contact, "pressing on the ball");
    let truth = t.fingers[0].contact.as_ref().expect("still pressing");
    let f_true = Vector3::from(truth.force);
    let f_est = Vector3::from(e.force.expect("a force"));
    // Held still for 1 s (50 lag constants): the flexures' viscous share
    // has died away and the static balance holds exactly.
    assert!(
        (f_est - f_true).norm() < 1e-6 * f_true.norm().max(1.0),
        "force {f_est:?} against the truth {f_true:?} (touched at tick {touched})"
    );
    assert!(f_true.norm() > 0.2, "a real press: {f_true:?}");
    // Read from the whole measured deflection, the tendon's own torque
    // would pass for part of the force.
    let tension = t.tension;
    assert!(tension > 3.9, "{tension}");
    let finger = &model.fingers[0];
    let joints: Vec<Vector3<f64>> = e.joints.iter().map(|j| Vector3::from(*j)).collect();
    let pose = forward(finger, &e.hand_pose, &joints).unwrap();
    let cp = e.contact_point.as_ref().expect("a contact point");
    let link = finger.links.iter().position(|l| l.name == cp.link).unwrap();
    let naive = crate::estimation::force::estimate_force(
        finger,
        &pose,
        &joints,
        link,
        &Vector3::from(cp.point_world),
    )
    .unwrap()
    .force;
    assert!(
        (naive - f_true).norm() > 0.5 * f_true.norm(),
        "the tendon's share matters here: {naive:?} against {f_true:?}"
    );
    eprintln!(
        "ball: tension {tension:.3} N, force {:.4} N (truth {:.4} N), whole-deflection reading {:.4} N",
        f_est.norm(),
        f_true.norm(),
        naive.norm()
    );
}

#[test]
fn an_uncalibrated_finger_under_tension_reads_no_contact() {
    // Its joints read zero because nothing is known of them, not because
    // the finger is straight: the tendon's share is not taken out of them.
    let mut p = Pipeline::new(HandModel::default_sdm(), live_config()).unwrap();
    for k in 0..50u16 {
        p.set_tension(2.0);
        let s = Sample {
            finger: 0,
            sync: k,
            t: f64::from(k) * 1e-3,
            counts: [30000; 4],
        };
        let e = p
            .process(&s, &nalgebra::Isometry3::identity(), false)
            .unwrap();
        assert!(e.quality.calibration_missing);
        assert_eq!(e.contact, ContactState::None, "sample {k}");
    }
}
