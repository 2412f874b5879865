//! The trace job (paper §3): drag the fingertip across a roughly known
//! shape, collect the contact points of the live estimates, fit the shape.
//!
//! The target is a guess — a cylinder with an approximate centre, axis and
//! radius. The hand goes around the target (150 mm outside the guessed
//! surface, never through it) to the far side, then probes radially at
//! 10 mm/s until the finger feels the surface (1.5° on the base joint),
//! which gives the surface's distance from the guessed axis there. The
//! passes then sweep `passes` arcs about the guessed axis at that distance,
//! at heights spread ±40 mm along it, the finger trailing at 60° to the
//! inward radius with its pad toward the surface and the undeflected tip
//! `depth` (default 12.5 mm) inside: the compliant finger bends and stays in
//! contact however far off the guessed radius was. Each pass approaches
//! radially from 50 mm outside, sweeps, and retracts.
//!
//! The points are the paper's: the tip of each sample, through the chain of
//! its calibrated deflections, for every sample whose 10-sample-averaged
//! base deflection exceeds the thresholds (`surface::trace`). The circle is fitted about the
//! guessed axis, and a free cylinder beside it.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use serde_json::json;

use super::{Ctx, Done, Refusal, Stop, check_finger, check_vec};
use crate::estimation::kinematics::forward;
use crate::estimation::model::HandModel;
use crate::estimation::surface::{self, TraceOptions, TraceSample, fit_circle, fit_cylinder};
use crate::motion::Trajectory;
use crate::rig::Rig;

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
/// 12.5 mm past the probed surface: deeper, the contact creeps from the
/// tip onto the pad and the traced points move inward (−0.3 mm of diameter
/// per mm of depth on the 127 mm cylinder); shallower, the finger loses the
/// surface where it curves away.
fn default_depth() -> f64 {
    0.0125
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
        if self
            .thresholds
            .iter()
            .any(|t| !(t.is_finite() && *t > 0.0 && *t < 1.0))
        {
            return Err(Refusal::invalid("thresholds must be between 0 and 1 rad"));
        }
        if !(self.sweep.is_finite() && (0.05..=1.5).contains(&self.sweep)) {
            return Err(Refusal::invalid("sweep must be between 0.05 and 1.5 rad"));
        }
        if rig.arm.is_none() {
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

/// The geometry of a trace: the frame of the guessed cylinder, with `u`
/// pointing from the hand's side to the far side where the arcs are.
#[derive(Debug, Clone)]
pub struct Plan {
    frame: Frame,
    tip: Vector3<f64>,
    guess: f64,
    depth: f64,
    sweep: f64,
    speed: f64,
    heights: Vec<f64>,
    incline: f64,
}

/// The radial probe starts this far outside the guessed surface and goes
/// this far inside it, m.
const PROBE_OUT: f64 = 0.05;
const PROBE_IN: f64 = 0.04;
const PROBE_SPEED: f64 = 0.01;

impl Plan {
    pub fn new(p: &Params, tip_hand: &Vector3<f64>, hand_now: &Isometry3<f64>) -> Plan {
        let c = Vector3::from(p.target.center);
        let a = Vector3::from(p.target.axis).normalize();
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
        let heights: Vec<f64> = if p.passes == 1 {
            vec![0.0]
        } else {
            (0..p.passes)
                .map(|k| -0.04 + 0.08 * k as f64 / (p.passes - 1) as f64)
                .collect()
        };
        Plan {
            frame: Frame { c, a, u, v },
            tip: *tip_hand,
            guess: p.target.radius,
            depth: p.depth,
            sweep: p.sweep,
            speed: p.speed,
            heights,
            incline: 60f64.to_radians(),
        }
    }

    fn at(&self, phi: f64, h: f64, reach: f64) -> Isometry3<f64> {
        self.frame.pose(phi, h, reach, self.incline, &self.tip)
    }

    /// Around the target, never through it: out to 150 mm beyond the
    /// guessed surface on the hand's side (φ = π), along an arc at that
    /// reach, and in to the probe's start.
    pub fn approach(&self, hand_now: &Isometry3<f64>) -> Trajectory {
        use std::f64::consts::{PI, TAU};
        let safe = self.guess + 0.15;
        let h0 = self.heights[0];
        let side = self.at(PI, h0, safe);
        let lead = ((side.translation.vector - hand_now.translation.vector).norm() / 0.1).max(1.0);
        let mut t = Trajectory::hold(*hand_now).then(side, lead);
        let start = TAU - self.sweep;
        let steps = ((start - PI) / 10f64.to_radians()).ceil() as usize;
        for k in 1..=steps {
            let phi = PI + (start - PI) * k as f64 / steps as f64;
            t = t.then(self.at(phi, h0, safe), 10f64.to_radians() * safe / 0.1);
        }
        t.then(self.at(-self.sweep, h0, self.guess + PROBE_OUT), 1.0)
    }

    /// The radial probe at the start of the first pass, from outside the
    /// guessed surface inward until contact (the caller stops it).
    pub fn probe(&self) -> Trajectory {
        let h0 = self.heights[0];
        let from = self.at(-self.sweep, h0, self.guess + PROBE_OUT);
        let to = self.at(-self.sweep, h0, self.guess - PROBE_IN);
        Trajectory::hold(from).then(to, (PROBE_OUT + PROBE_IN) / PROBE_SPEED)
    }

    /// Where the undeflected tip is, as a distance from the guessed axis,
    /// for the hand at `hand`.
    pub fn reach_of(&self, hand: &Isometry3<f64>) -> f64 {
        let tip = hand * nalgebra::Point3::from(self.tip);
        let d = tip.coords - self.frame.c;
        (d - self.frame.a * self.frame.a.dot(&d)).norm()
    }

    /// The passes for a surface at `radius` from the guessed axis, from the
    /// hand pose `from`: each approaches radially from 50 mm outside, sweeps
    /// the arc with the undeflected tip `depth` inside, and retracts.
    pub fn passes(&self, radius: f64, from: &Isometry3<f64>) -> Trajectory {
        let inside = radius - self.depth;
        let outside = radius + 0.05;
        let legs = ((2.0 * self.sweep) / 1f64.to_radians()).ceil().max(1.0) as usize;
        let leg_time = 2.0 * self.sweep / legs as f64 * radius / self.speed;
        let mut t = Trajectory::hold(*from);
        for &h in &self.heights {
            t = t
                .then(self.at(-self.sweep, h, outside), 0.5)
                .then(self.at(-self.sweep, h, inside), 0.4);
            for k in 1..=legs {
                let phi = -self.sweep + 2.0 * self.sweep * k as f64 / legs as f64;
                t = t.then(self.at(phi, h, inside), leg_time);
            }
            t = t.then(self.at(self.sweep, h, outside), 0.4);
        }
        t
    }
}

#[derive(Debug, Clone)]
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
    let rig = ctx.arm()?;
    let finger = ctx.model.fingers[p.finger].clone();
    let active = ctx.on_store(|st| st.active_calibrations()).await?;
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
    let plan = Plan::new(&p, &tip, &rig.hand_pose());
    let cancel = ctx.cancel.clone();
    ctx.progress(0.0, "moving around the target to the first pass")
        .await;
    rig.follow(plan.approach(&rig.hand_pose()), &cancel).await?;
    ctx.sleep(std::time::Duration::from_millis(300)).await?;
    // Find the surface: probe radially until the finger feels it, so that
    // the passes keep their depth whatever the error of the guess.
    ctx.progress(0.05, "probing for the surface").await;
    let detect = TraceOptions {
        thresholds: [crate::pipeline::LIVE_THRESHOLD_DEG.to_radians(); 3],
        ..TraceOptions::default()
    };
    let mut detector =
        crate::estimation::surface::ContactDetector::new(finger.links.len(), &detect)
            .map_err(|e| Stop::failed("internal", e.to_string()))?;
    let mut rx = ctx.estimates();
    let found = {
        let follow = rig.follow(plan.probe(), &cancel);
        tokio::pin!(follow);
        loop {
            tokio::select! {
                r = &mut follow => { r?; break None; }
                e = ctx.next_estimate(&mut rx, p.finger) => {
                    let e = e?;
                    let j: Vec<Vector3<f64>> = e.joints.iter().map(|x| Vector3::from(*x)).collect();
                    if detector.push(&j).is_ok_and(|o| o.contact) {
                        break Some(e.hand_pose);
                    }
                }
            }
        }
    };
    let Some(touch) = found else {
        return Err(Stop::failed(
            "no_contact",
            format!(
                "the finger found no surface between {:.0} mm outside and {:.0} mm inside the \
                 guessed radius: check the target",
                PROBE_OUT * 1e3,
                PROBE_IN * 1e3
            ),
        ));
    };
    let surface_radius = plan.reach_of(&touch);
    let trajectory = plan.passes(surface_radius, &rig.hand_pose());
    let total = trajectory.duration();
    let mut samples: Vec<TraceSample> = Vec::with_capacity((total * 1000.0) as usize + 16);
    let started = tokio::time::Instant::now();
    ctx.progress(0.1, "tracing").await;
    rx = rx.resubscribe();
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
            0.1 + 0.85 * started.elapsed().as_secs_f64() / total.max(1e-3),
            "tracing",
        )
        .await;
    }
    ctx.progress(0.95, "fitting").await;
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
        "probed_radius": surface_radius,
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
        let t = Plan::new(&p, &tip, &hand).passes(0.07, &hand);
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
        let rig = Rig::external();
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
