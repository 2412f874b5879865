//! The paper's contact localisation (§4) in the simulator: approach a small
//! knob along the distal pad's normal, stop on contact, perturb the hand
//! twice, and localise the contact from the three readings.
//!
//! Both joints of finger 0 are calibrated first (two calibration captures,
//! the tracker on each link; the distal capture reuses the clock offset the
//! base capture found, as its own sync pulse is too small to find it). The arm then moves the hand along the distal
//! pad normal at 5 mm/s until the contact detector (base joint, 1.5°
//! thresholds on the 10-sample average) fires, presses 3 mm further, holds,
//! and tilts the hand by +4° and then −4° about the hand's y axis through
//! the distal joint. Each reading is the mean of the last 100 ms of
//! calibrated deflections at a hold, with the arm's hand pose. Algorithm
//! 4.1.1 runs on the pad faces (the paper's advice to skip the faces that
//! cannot touch given the approach). The estimate is compared with the true
//! contact point, and — to separate calibration error from the method —
//! the same localisation is repeated on the true deflections.

use nalgebra::{Isometry3, Translation3, Vector3};
use serde::Serialize;

use super::ExperimentError;
use crate::estimation::calibration::Calibration;
use crate::estimation::geometry::to_array;
use crate::estimation::kinematics::forward;
use crate::estimation::localize::{self, LocalizeOptions, Reading};
use crate::estimation::model::{Face, FaceRef, HandModel};
use crate::estimation::surface::{ContactDetector, TraceOptions};
use crate::motion::Trajectory;
use crate::sim::hand::{SimConfig, SimHand, SimStep};
use crate::sim::objects::{Object, Sphere};
use crate::sim::scene::Scene;

#[derive(Debug, Clone, Serialize)]
pub struct LocalizeExperiment {
    /// True contact point (world) at each reading.
    pub true_points: Vec<[f64; 3]>,
    /// Best estimate from calibrated deflections, or null.
    pub estimate: Option<[f64; 3]>,
    /// |estimate − true point of the last reading|, m.
    pub error_m: Option<f64>,
    /// The same with the true deflections (the method's own error).
    pub estimate_true_joints: Option<[f64; 3]>,
    pub error_true_joints_m: Option<f64>,
    /// The faces of the best candidate.
    pub best_faces: Vec<String>,
    /// How far the true contact moved on the object between readings, m.
    pub contact_drift_m: f64,
    /// Calibration mean error per axis vs truth, base and distal joint, rad.
    pub calibration_mean_error: [[f64; 3]; 2],
}

struct Calibrated {
    joints: [Calibration; 2],
}

impl Calibrated {
    fn joints(&self, config: &SimConfig, s: &SimStep) -> Option<Vec<Vector3<f64>>> {
        let c = s.counts[0].as_ref()?;
        let v: Vec<f64> = c.iter().map(|&x| config.hall.to_volts(x)).collect();
        let a = self.joints[0].apply(&v[0..2]).ok()?;
        let b = self.joints[1].apply(&v[2..4]).ok()?;
        Some(vec![Vector3::from(a), Vector3::from(b)])
    }
}

/// Runs the experiment.
pub fn run(config: &SimConfig, model: &HandModel) -> Result<LocalizeExperiment, ExperimentError> {
    let c0 = super::calibration::run(config, model, 0, 8.0)?;
    let c1 =
        super::calibration::run_with_offset(config, model, 1, 8.0, Some(c0.found_time_offset_s))?;
    let cal = Calibrated {
        joints: [c0.calibration.clone(), c1.calibration.clone()],
    };
    let model = model.clone();
    let finger = model.fingers[0].clone();
    let mount = Isometry3::translation(0.0, 0.0, 0.2);
    let rest = forward(&finger, &mount, &[Vector3::zeros(); 2])
        .map_err(|e| ExperimentError::Estimation(e.to_string()))?;
    let pad = FaceRef {
        link: 1,
        face: Face::NegZ,
    };
    let plane = rest.face_plane(&finger, pad);
    // The edge 10 mm in front of the distal pad, 25 mm along it.
    let along = rest.to_world(1, &Vector3::new(0.025, 0.0, -0.007));
    let edge = along + plane.normal * 0.010;
    let scene = Scene {
        objects: vec![knob(&edge, &plane.normal)],
        mount: crate::estimation::geometry::Pose::from_isometry(&mount),
        ..Scene::default_scene()
    };
    let mut sim = SimHand::new(model, scene, config.clone());
    let mut driver = Driver {
        sim: &mut sim,
        config,
        cal: &cal,
    };
    let readings = driver.probe(&mount, &plane.normal, &rest.pivot(1))?;
    let opts = LocalizeOptions::default();
    let faces = [
        FaceRef {
            link: 0,
            face: Face::NegZ,
        },
        pad,
    ];
    let (est, est_faces) = best(&finger, &readings.measured, &faces, &opts)?;
    let (est_true, _) = best(&finger, &readings.truth, &faces, &opts)?;
    let last = readings
        .true_points
        .last()
        .copied()
        .unwrap_or_else(Vector3::zeros);
    let drift = readings
        .true_points
        .iter()
        .map(|p| (p - readings.true_points[0]).norm())
        .fold(0.0, f64::max);
    Ok(LocalizeExperiment {
        true_points: readings.true_points.iter().map(to_array).collect(),
        error_m: est.map(|p| (p - last).norm()),
        estimate: est.as_ref().map(to_array),
        error_true_joints_m: est_true.map(|p| (p - last).norm()),
        estimate_true_joints: est_true.as_ref().map(to_array),
        best_faces: est_faces,
        contact_drift_m: drift,
        calibration_mean_error: [
            c0.vs_truth.map(|a| a.mean_abs_error),
            c1.vs_truth.map(|a| a.mean_abs_error),
        ],
    })
}

fn best(
    finger: &crate::estimation::model::Finger,
    readings: &[Reading],
    faces: &[FaceRef],
    opts: &LocalizeOptions,
) -> Result<(Option<Vector3<f64>>, Vec<String>), ExperimentError> {
    let l = localize::localize(finger, readings, Some(faces), opts)
        .map_err(|e| ExperimentError::Estimation(e.to_string()))?;
    Ok(match l.best.and_then(|i| l.candidates.get(i)) {
        Some(c) => (Some(Vector3::from(c.point)), c.faces.clone()),
        None => (None, Vec::new()),
    })
}

/// A 4 mm-radius knob whose surface is at `edge`, centred along the pad
/// normal: a near-point feature, as the paper's method assumes (the contact
/// stays at one place on the object while the finger pivots on it).
fn knob(edge: &Vector3<f64>, pad_normal: &Vector3<f64>) -> Object {
    let r = 0.004;
    Object::Sphere(Sphere {
        center: to_array(&(edge + pad_normal * r)),
        radius: r,
        name: Some("knob".into()),
        friction: Some(1.0),
    })
}

struct Readings {
    measured: Vec<Reading>,
    truth: Vec<Reading>,
    true_points: Vec<Vector3<f64>>,
}

struct Driver<'a> {
    sim: &'a mut SimHand,
    config: &'a SimConfig,
    cal: &'a Calibrated,
}

impl Driver<'_> {
    /// Approach, detect, press, then hold at three poses.
    fn probe(
        &mut self,
        mount: &Isometry3<f64>,
        normal: &Vector3<f64>,
        pivot: &Vector3<f64>,
    ) -> Result<Readings, ExperimentError> {
        let opts = TraceOptions {
            thresholds: [1.5f64.to_radians(); 3],
            ..TraceOptions::default()
        };
        let mut detector = ContactDetector::new(2, &opts)
            .map_err(|e| ExperimentError::Estimation(e.to_string()))?;
        self.sim
            .set_trajectory(Trajectory::hold(*mount).then_translate(normal * 0.03, 0.005));
        let mut detected = None;
        for _ in 0..6000 {
            let s = self.sim.step()?;
            if let Some(j) = self.cal.joints(self.config, &s) {
                let out = detector
                    .push(&j)
                    .map_err(|e| ExperimentError::Estimation(e.to_string()))?;
                if out.contact {
                    detected = Some(self.sim.hand_pose());
                    break;
                }
            }
        }
        let at =
            detected.ok_or_else(|| ExperimentError::Estimation("no contact on approach".into()))?;
        let pressed = Isometry3::from_parts(
            Translation3::from(at.translation.vector + normal * 0.003),
            at.rotation,
        );
        let axis = at.rotation * Vector3::y();
        let mut out = Readings {
            measured: Vec::new(),
            truth: Vec::new(),
            true_points: Vec::new(),
        };
        let mut pose = at;
        let targets = [
            Trajectory::hold(pose).then(pressed, 0.6),
            Trajectory::hold(pressed).then_rotate_about(
                *pivot + (pressed.translation.vector - mount.translation.vector),
                axis * 4f64.to_radians(),
                0.6,
            ),
            Trajectory::hold(pressed).then_rotate_about(
                *pivot + (pressed.translation.vector - mount.translation.vector),
                -axis * 4f64.to_radians(),
                1.2,
            ),
        ];
        for t in targets {
            pose = t.end();
            self.sim.set_trajectory(t.then(pose, 0.4));
            self.hold_and_read(1.2, &mut out)?;
        }
        Ok(out)
    }

    /// Steps `seconds`, averaging the last 100 ms of deflections.
    fn hold_and_read(&mut self, seconds: f64, out: &mut Readings) -> Result<(), ExperimentError> {
        let steps = (seconds * self.config.rate_hz) as usize;
        let window = (0.1 * self.config.rate_hz) as usize;
        let mut sum = [Vector3::zeros(); 2];
        let mut sum_true = [Vector3::zeros(); 2];
        let mut n = 0usize;
        let mut last = None;
        for k in 0..steps {
            let s = self.sim.step()?;
            if k + window < steps {
                continue;
            }
            if let Some(j) = self.cal.joints(self.config, &s) {
                sum[0] += j[0];
                sum[1] += j[1];
                let t = &s.sim_truth.fingers[0].joints;
                sum_true[0] += Vector3::from(t[0]);
                sum_true[1] += Vector3::from(t[1]);
                n += 1;
            }
            last = Some(s);
        }
        let s = last.ok_or_else(|| ExperimentError::Estimation("empty hold".into()))?;
        let contact = s.sim_truth.fingers[0]
            .contact
            .as_ref()
            .ok_or_else(|| ExperimentError::Estimation("lost contact while holding".into()))?;
        let hand = s.sim_truth.hand_pose.to_isometry();
        let n = n.max(1) as f64;
        out.measured.push(Reading {
            hand,
            joints: sum.iter().map(|v| v / n).collect(),
            tendon: Vec::new(),
        });
        out.truth.push(Reading {
            hand,
            joints: sum_true.iter().map(|v| v / n).collect(),
            tendon: Vec::new(),
        });
        out.true_points.push(Vector3::from(contact.point));
        Ok(())
    }
}
