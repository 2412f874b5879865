//! The trace job (paper §3): drag the fingertip across a roughly known
//! shape, collect the contact points of the live estimates, fit the shape.
//!
//! The target is a guess — a cylinder with an approximate centre, axis and
//! radius. The plan sweeps `passes` arcs about the guessed axis at heights
//! spread ±40 mm along it, the finger trailing at 60° to the inward radius
//! with its pad toward the surface, the undeflected tip `depth` inside the
//! guessed surface: the compliant finger bends and stays in contact as long
//! as the guess is off by less than `depth` (default 20 mm, which covers a
//! 10 % radius error on the paper's 127 mm cylinder with 14 mm to spare). The arcs are on the
//! far side of the target from the hand; the hand gets there around the
//! target at 150 mm outside the guessed surface, never through it. Each
//! pass approaches radially from 50 mm outside, sweeps, and retracts.
//!
//! The points are the paper's: the tip, through the chain of calibrated
//! deflections, for every sample whose 10-sample-averaged base deflection
//! exceeds the thresholds (`surface::trace`). The circle is fitted about the
//! guessed axis, and a free cylinder beside it.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use serde_json::json;

use super::{Ctx, Done, Refusal, Stop, check_finger, check_vec};
use crate::daemon::rig::Rig;
use crate::estimation::kinematics::forward;
use crate::estimation::model::HandModel;
use crate::estimation::surface::{self, TraceOptions, TraceSample, fit_circle, fit_cylinder};
use crate::sim::arm::Trajectory;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub kind: TargetKind,
    pub center: [f64; 3],
    pub axis: [f64; 3],
    pub radius: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetKind {
    Cylinder,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub finger: usize,
    pub target: Target,
    #[serde(default = "default_passes")]
    pub passes: usize,
    /// Undeflected tip this far inside the guessed surface, m.
    #[serde(default = "default_depth")]
    pub depth: f64,
    /// Tip speed along the arcs, m/s.
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Half the swept angle about the axis, rad.
    #[serde(default = "default_sweep")]
    pub sweep: f64,
    /// Contact thresholds on the 10-sample average of the base joint's
    /// deflection, x, y, z, rad.
    #[serde(default = "default_thresholds")]
    pub thresholds: [f64; 3],
    pub lease_s: Option<f64>,
}

fn default_passes() -> usize {
    3
}
fn default_depth() -> f64 {
    0.02
}
fn default_speed() -> f64 {
    0.04
}
fn default_sweep() -> f64 {
    0.6
}
/// 3° on every axis: ten times the calibration's typical error, and below
/// the flexion a 10 % radius error leaves (the paper's 7.5°/7.2°/2.6° suit
/// its softer finger).
fn default_thresholds() -> [f64; 3] {
    [3f64.to_radians(); 3]
}

impl Params {
    pub fn validate(&self, model: &HandModel, rig: &Rig) -> Result<(), Refusal> {
        check_finger(model, self.finger)?;
        check_vec("target.center", &self.target.center, false)?;
        check_vec("target.axis", &self.target.axis, true)?;
        let r = self.target.radius;
        if !(r.is_finite() && (0.002..=1.0).contains(&r)) {
            return Err(Refusal::invalid(
                "target.radius must be between 0.002 and 1 m",
            ));
        }
        if !(1..=10).contains(&self.passes) {
            return Err(Refusal::invalid("passes must be between 1 and 10"));
        }
        if !(self.depth.is_finite() && self.depth > 0.0 && self.depth < r.min(0.05)) {
            return Err(Refusal::invalid(
                "depth must be positive, below 50 mm and below the radius",
            ));
        }
        if !(self.speed.is_finite() && (0.001..=0.2).contains(&self.speed)) {
            return Err(Refusal::invalid("speed must be between 0.001 and 0.2 m/s"));
        }
        if self.thresholds.iter().any(|t| !(t.is_finite() && *t > 0.0 && *t < 1.0)) {
            return Err(Refusal::invalid("thresholds must be between 0 and 1 rad"));
        }
        if !(self.sweep.is_finite() && (0.05..=1.5).contains(&self.sweep)) {
            return Err(Refusal::invalid("sweep must be between 0.05 and 1.5 rad"));
        }
        if matches!(rig, Rig::External) {
            return Err(Refusal::conflict(
                "needs_arm",
                "trace jobs drive the arm, which only the simulated hand has in this daemon; with a \
                 real arm, record the pass and POST it to /v1/compute/trace",
            ));
        }
        if model.fingers[self.finger]
            .links
            .last()
            .and_then(|l| l.tip)
            .is_none()
        {
            return Err(Refusal::invalid(format!(
                "finger {} has no tip",
                self.finger
            )));
        }
        Ok(())
    }
}

/// The passes as a hand trajectory, and the time spent in contact arcs.
pub fn plan(p: &Params, tip_hand: &Vector3<f64>, hand_now: &Isometry3<f64>) -> Trajectory {
    let c = Vector3::from(p.target.center);
    let a = Vector3::from(p.target.axis).normalize();
    let r = p.target.radius;
    // Sweep about the side of the target away from the hand (the finger
    // reaches around it with the pad toward the surface).
    let away = c - hand_now.translation.vector;
    let mut u = away - a * a.dot(&away);
    if u.norm() < 1e-6 {
        u = a.cross(&Vector3::x());
        if u.norm() < 1e-6 {
            u = a.cross(&Vector3::y());
        }
    }
    let u = u.normalize();
    let v = a.cross(&u);
    let frame = Frame { c, a, u, v };
    let inside = r - p.depth;
    let outside = r + 0.05;
    let legs = ((2.0 * p.sweep) / 1f64.to_radians()).ceil().max(1.0) as usize;
    let leg_time = 2.0 * p.sweep / legs as f64 * r / p.speed;
    let heights: Vec<f64> = if p.passes == 1 {
        vec![0.0]
    } else {
        (0..p.passes)
            .map(|k| -0.04 + 0.08 * k as f64 / (p.passes - 1) as f64)
            .collect()
    };
    let incline = 60f64.to_radians();
    let at = |phi: f64, h: f64, reach: f64| frame.pose(phi, h, reach, incline, tip_hand);
    // Around the target, never through it: out to a safe reach on the
    // hand's side (φ = π), then along an arc at that reach to the start.
    let safe = r + 0.15;
    let side = at(std::f64::consts::PI, heights[0], safe);
    let lead = ((side.translation.vector - hand_now.translation.vector).norm() / 0.1).max(1.0);
    let mut t = Trajectory::hold(*hand_now).then(side, lead);
    let start = std::f64::consts::TAU - p.sweep;
    let steps = ((start - std::f64::consts::PI) / 10f64.to_radians()).ceil() as usize;
    for k in 1..=steps {
        let phi = std::f64::consts::PI + (start - std::f64::consts::PI) * k as f64 / steps as f64;
        t = t.then(at(phi, heights[0], safe), 10f64.to_radians() * safe / 0.1);
    }
    for &h in &heights {
        t = t
            .then(at(-p.sweep, h, outside), 0.5)
            .then(at(-p.sweep, h, inside), 0.4);
        for k in 1..=legs {
            let phi = -p.sweep + 2.0 * p.sweep * k as f64 / legs as f64;
            t = t.then(at(phi, h, inside), leg_time);
        }
        t = t.then(at(p.sweep, h, outside), 0.4);
    }
    t
}

struct Frame {
    c: Vector3<f64>,
    a: Vector3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
}

impl Frame {
    /// The hand pose putting the undeflected tip at `reach` from the axis,
    /// angle `phi` from `u`, height `h` along the axis, trailing at `incline`.
    fn pose(
        &self,
        phi: f64,
        h: f64,
        reach: f64,
        incline: f64,
        tip: &Vector3<f64>,
    ) -> Isometry3<f64> {
        let er = self.u * phi.cos() + self.v * phi.sin();
        let et = self.a.cross(&er);
        let (s, c) = incline.sin_cos();
        let x = -er * c - et * s;
        let zh = er * s - et * c;
        let y = zh.cross(&x);
        let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[x, y, zh]),
        ));
        let target = self.c + er * reach + self.a * h;
        Isometry3::from_parts(Translation3::from(target - rot * tip), rot)
    }
}

pub async fn run(ctx: &mut Ctx, p: Params) -> Result<Done, Stop> {
    let rig = ctx.sim()?;
    let finger = ctx.model.fingers[p.finger].clone();
    let active = ctx.services.store.active_calibrations()?;
    if !active.iter().any(|c| c.finger == p.finger && c.joint == 0) {
        return Err(Stop::failed(
            "not_calibrated",
            format!(
                "finger {} joint 0 has no active calibration: run a calibration job with \
                 \"activate\": true first",
                p.finger
            ),
        ));
    }
    let zero = vec![Vector3::zeros(); finger.links.len()];
    let tip = forward(&finger, &Isometry3::identity(), &zero)
        .ok()
        .and_then(|pose| pose.tip(&finger))
        .ok_or_else(|| Stop::failed("invalid_request", "the finger has no tip"))?;
    let trajectory = plan(&p, &tip, &rig.hand_pose());
    let total = trajectory.duration();
    let mut rx = ctx.estimates();
    let mut samples: Vec<TraceSample> = Vec::with_capacity((total * 1000.0) as usize + 16);
    let started = tokio::time::Instant::now();
    ctx.progress(0.0, "tracing");
    let cancel = ctx.cancel.clone();
    let follow = rig.follow(trajectory, &cancel);
    tokio::pin!(follow);
    loop {
        tokio::select! {
            r = &mut follow => { r?; break; }
            e = ctx.next_estimate(&mut rx, p.finger) => {
                let e = e?;
                samples.push(TraceSample {
                    t: e.t,
                    hand: e.hand_pose,
                    joints: e.joints.iter().map(|j| Vector3::from(*j)).collect(),
                });
            }
        }
        ctx.progress(
            0.95 * started.elapsed().as_secs_f64() / total.max(1e-3),
            "tracing",
        );
    }
    ctx.progress(0.95, "fitting");
    let opts = TraceOptions {
        thresholds: p.thresholds,
        ..TraceOptions::default()
    };
    let traced = surface::trace(&finger, &samples, &opts)
        .map_err(|e| Stop::failed("unsolvable", e.to_string()))?;
    let points: Vec<Vector3<f64>> = traced.points.iter().map(|q| Vector3::from(*q)).collect();
    let axis = Vector3::from(p.target.axis).normalize();
    let fit = fit_circle(&points, &axis).map_err(|e| {
        Stop::failed(
            "unsolvable",
            format!(
                "{e}: the finger found too little surface ({} contact points); check the target \
                 guess and the calibration",
                points.len()
            ),
        )
    })?;
    let cylinder = fit_cylinder(&points, Some(&axis)).ok();
    Ok(Done::Result(json!({
        "points": traced.points,
        "fit": fit,
        "cylinder_fit": cylinder,
        "diameter": fit.diameter,
        "diameter_mm": fit.diameter_mm,
        "n_samples": samples.len(),
        "n_contacts": points.len(),
    })))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(radius: f64) -> Params {
        Params {
            finger: 0,
            target: Target {
                kind: TargetKind::Cylinder,
                center: [0.3, 0.0, 0.1],
                axis: [0.0, 0.0, 1.0],
                radius,
            },
            passes: 3,
            depth: 0.015,
            speed: 0.04,
            sweep: 0.6,
            thresholds: default_thresholds(),
            lease_s: None,
        }
    }

    /// On the arcs the undeflected tip runs `radius − depth` from the axis,
    /// on the side facing the hand, at the three heights.
    #[test]
    fn arcs_put_the_undeflected_tip_depth_inside_the_guess() {
        let p = params(0.07);
        let tip = Vector3::new(0.11, 0.0, -0.01);
        let hand = Isometry3::translation(0.1, 0.0, 0.1);
        let t = plan(&p, &tip, &hand);
        let c = Vector3::new(0.3, 0.0, 0.1);
        let mut inside = 0;
        let mut heights = std::collections::BTreeSet::new();
        for s in &t.segments {
            let tip_w = s.to * nalgebra::Point3::from(tip);
            let d = tip_w.coords - c;
            let radial = Vector3::new(d.x, d.y, 0.0);
            if (radial.norm() - 0.055).abs() < 1e-9 {
                inside += 1;
                // The far side from the hand: +x from the centre, within
                // the sweep.
                assert!(radial.x > 0.0);
                assert!(radial.y.atan2(radial.x).abs() <= 0.6 + 1e-9);
                heights.insert((d.z * 1e6).round() as i64);
            }
        }
        assert!(inside > 3 * 60, "{inside}");
        assert_eq!(
            heights.into_iter().collect::<Vec<_>>(),
            vec![-40000, 0, 40000]
        );
    }

    #[test]
    fn bad_parameters_are_refused() {
        let m = HandModel::default_sdm();
        let rig = Rig::External;
        let mut p = params(0.07);
        p.depth = 0.2;
        assert!(p.validate(&m, &rig).is_err());
        let mut p = params(0.07);
        p.target.axis = [0.0; 3];
        assert!(p.validate(&m, &rig).unwrap_err().message.contains("axis"));
        let mut p = params(f64::NAN);
        p.passes = 3;
        assert!(p.validate(&m, &rig).is_err());
        // Valid but no arm: a conflict, not bad input.
        let r = params(0.07).validate(&m, &rig).unwrap_err();
        assert!(r.conflict);
    }
}
