//! The paper's tracing experiment (§3.3) in the simulator: three passes of
//! finger 0 across the 127 mm cylinder along a jagged hand path.
//!
//! The finger is first calibrated (the calibration experiment, base joint
//! only, as in the paper). Then the arm drags it along arcs concentric with
//! the cylinder at three heights, the finger trailing at 40° to the radius
//! with its pad toward the surface, the path placing the undeflected tip
//! 20 mm inside the surface so that the compliant finger stays in contact,
//! plus ~1 mm of jitter. Each sample's base-joint deflection comes from the
//! calibrated hall voltages (the distal joint is taken as undeflected, as in
//! the paper, which read only the base sensors), the hand pose from the
//! arm; `surface::trace` with the paper's window and thresholds picks the
//! contacts and puts them at the tip; a circle about the known axis and a
//! free cylinder are fitted. Only then are the points compared with the
//! true surface.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::ExperimentError;
use crate::estimation::kinematics::forward;
use crate::estimation::model::HandModel;
use crate::estimation::surface::{
    self, ShapeFit, TraceOptions, TraceSample, fit_circle, fit_cylinder,
};
use crate::motion::Trajectory;
use crate::sim::arm::jitter;
use crate::sim::hand::{SimConfig, SimHand};
use crate::sim::objects::Object;
use crate::sim::scene::Scene;

/// The geometry of the passes.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TracePlan {
    /// Heights of the passes along the cylinder axis, relative to its centre, m.
    pub heights: [f64; 3],
    /// Sweep from/to angle about the axis, rad.
    pub sweep: (f64, f64),
    /// Undeflected tip this far inside the surface, m.
    pub depth: f64,
    /// Finger inclination from the inward radius, trailing, rad.
    pub incline: f64,
    /// Tip speed along the arc, m/s.
    pub speed: f64,
    /// Jitter of the hand, RMS m per axis.
    pub jitter: f64,
}

impl Default for TracePlan {
    fn default() -> Self {
        TracePlan {
            heights: [-0.04, 0.0, 0.04],
            sweep: (-0.6, 0.6),
            depth: 0.015,
            incline: 60f64.to_radians(),
            speed: 0.04,
            jitter: 0.001,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct TraceExperiment {
    pub plan: TracePlan,
    pub true_diameter_m: f64,
    pub n_samples: usize,
    pub n_points: usize,
    /// Fraction of detected contact samples where the finger truly touched.
    pub detected_truly_touching: f64,
    /// Fraction of truly touching samples that were detected.
    pub touching_detected: f64,
    /// Circle about the known axis.
    pub circle: ShapeFit,
    /// Free cylinder.
    pub cylinder: ShapeFit,
    /// RMS and max distance of the traced points from the true surface, m.
    pub rms_surface_distance_m: f64,
    pub max_surface_distance_m: f64,
    /// Angle between the free cylinder's axis and the true one, rad.
    pub cylinder_axis_error_rad: f64,
    /// Deepest penetration of the finger into the cylinder over the run, m.
    pub max_penetration_m: f64,
    /// The base-joint calibration used: mean error per axis vs truth, rad.
    pub calibration_mean_error: [f64; 3],
}

/// Runs the experiment.
pub fn run(
    config: &SimConfig,
    model: &HandModel,
    plan: &TracePlan,
) -> Result<TraceExperiment, ExperimentError> {
    let cal = super::calibration::run(config, model, 0, 8.0)?;
    let scene = Scene::default_scene();
    let Some(Object::Cylinder(cyl)) = scene.objects.first().cloned() else {
        return Err(ExperimentError::Estimation(
            "the default scene lost its cylinder".into(),
        ));
    };
    let model = model.clone();
    let finger = model.fingers[0].clone();
    let mut sim = SimHand::new(model, scene, config.clone());
    let centre = Vector3::from(cyl.center);
    let tip_hand = forward(&finger, &Isometry3::identity(), &[Vector3::zeros(); 2])
        .ok()
        .and_then(|p| p.tip(&finger))
        .ok_or_else(|| ExperimentError::Estimation("finger 0 has no tip".into()))?;
    let traj = passes(plan, &centre, cyl.radius, &tip_hand, config.seed);
    let steps = (traj.duration() * config.rate_hz).ceil() as usize;
    sim.set_trajectory(traj);
    let mut samples = Vec::with_capacity(steps);
    let mut touching = Vec::with_capacity(steps);
    let mut max_penetration: f64 = 0.0;
    for _ in 0..steps {
        let s = sim.step()?;
        max_penetration = max_penetration.max(s.sim_truth.fingers[0].penetration);
        let Some(counts) = &s.counts[0] else { continue };
        let volts = [
            config.hall.to_volts(counts[0]),
            config.hall.to_volts(counts[1]),
        ];
        let th0 = cal.calibration.apply(&volts)?;
        samples.push(TraceSample {
            t: s.t,
            hand: s.sim_truth.hand_pose.to_isometry(),
            joints: vec![Vector3::from(th0), Vector3::zeros()],
        });
        touching.push(s.sim_truth.fingers[0].contact.is_some());
    }
    let traced = surface::trace(&finger, &samples, &TraceOptions::default())
        .map_err(|e| ExperimentError::Estimation(e.to_string()))?;
    let points: Vec<Vector3<f64>> = traced.points.iter().map(|p| Vector3::from(*p)).collect();
    let axis = Vector3::from(cyl.axis);
    let fit_err = |e: surface::FitError| ExperimentError::Estimation(format!("fit: {e}"));
    let circle = fit_circle(&points, &axis).map_err(fit_err)?;
    let cylinder = fit_cylinder(&points, Some(&axis)).map_err(fit_err)?;
    let dists: Vec<f64> = points
        .iter()
        .map(|p| {
            let d = p - centre;
            (d - axis * d.dot(&axis)).norm() - cyl.radius
        })
        .collect();
    let rms = (dists.iter().map(|d| d * d).sum::<f64>() / dists.len().max(1) as f64).sqrt();
    let max = dists.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let detected = traced.contact.iter().filter(|&&c| c).count().max(1);
    let both = traced
        .contact
        .iter()
        .zip(&touching)
        .filter(|(c, t)| **c && **t)
        .count();
    let touch_n = touching.iter().filter(|&&t| t).count().max(1);
    Ok(TraceExperiment {
        plan: *plan,
        true_diameter_m: 2.0 * cyl.radius,
        n_samples: samples.len(),
        n_points: points.len(),
        detected_truly_touching: both as f64 / detected as f64,
        touching_detected: both as f64 / touch_n as f64,
        cylinder_axis_error_rad: Vector3::from(cylinder.axis)
            .angle(&axis)
            .min(Vector3::from(cylinder.axis).angle(&-axis)),
        circle,
        cylinder,
        rms_surface_distance_m: rms,
        max_surface_distance_m: max,
        max_penetration_m: max_penetration,
        calibration_mean_error: cal.vs_truth.map(|a| a.mean_abs_error),
    })
}

/// The hand pose that puts the undeflected tip `depth` inside the surface
/// at angle `phi`, height `z`, the finger trailing at `incline`.
fn pose_at(
    phi: f64,
    z: f64,
    reach: f64,
    centre: &Vector3<f64>,
    plan: &TracePlan,
    tip: &Vector3<f64>,
) -> Isometry3<f64> {
    let er = Vector3::new(phi.cos(), phi.sin(), 0.0);
    let et = Vector3::new(-phi.sin(), phi.cos(), 0.0);
    let (s, c) = plan.incline.sin_cos();
    let x = -er * c - et * s;
    let zh = er * s - et * c;
    let y = zh.cross(&x);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[x, y, zh]),
    ));
    let target = centre + er * reach + Vector3::z() * z;
    Isometry3::from_parts(Translation3::from(target - rot * tip), rot)
}

/// Three passes: approach radially, sweep the arc, retract, move on.
fn passes(
    plan: &TracePlan,
    centre: &Vector3<f64>,
    radius: f64,
    tip: &Vector3<f64>,
    seed: u64,
) -> Trajectory {
    let inside = radius - plan.depth;
    let outside = radius + 0.05;
    let (a0, a1) = plan.sweep;
    let step = 1f64.to_radians();
    let legs = ((a1 - a0) / step).ceil() as usize;
    let leg_time = (a1 - a0) / legs as f64 * radius / plan.speed;
    let first = pose_at(a0, plan.heights[0], outside, centre, plan, tip);
    let mut t = Trajectory::hold(first).then(first, 0.3);
    for &z in &plan.heights {
        t = t
            .then(pose_at(a0, z, outside, centre, plan, tip), 0.5)
            .then(pose_at(a0, z, inside, centre, plan, tip), 0.4);
        for k in 1..=legs {
            let a = a0 + (a1 - a0) * k as f64 / legs as f64;
            t = t.then(pose_at(a, z, inside, centre, plan, tip), leg_time);
        }
        t = t.then(pose_at(a1, z, outside, centre, plan, tip), 0.4);
    }
    t.with_jitter(jitter(seed, 8, 1.0, 8.0, plan.jitter, 0.3f64.to_radians()))
}
