//! The localize job (paper §4): approach along a direction until contact is
//! detected, press a little, perturb the hand at least twice, and run
//! algorithm 4.1.1 on the readings. Afterwards the live estimate uses the
//! found point, held in its link's frame while the contact lasts.
//!
//! The approach keeps the hand's orientation and translates it so that the
//! centre of the last link's pad starts 20 mm before `approach.point`. It
//! gets there around the target, not through it: the target is taken to
//! lie beyond the plane through `approach.point` square to
//! `approach.direction`, so the hand first backs away along the direction
//! until every corner of the finger is [`CLEARANCE`] behind that plane,
//! crosses over behind it, and comes forward to the start ([`transit`]).
//! Then it
//! moves along `approach.direction` at 5 mm/s (at most 60 mm) until the
//! 10-sample average of the base joint's deflection exceeds 1.5° on any
//! axis; it presses 3 mm further. Each reading is the mean of the last
//! 100 ms of a 1.2 s hold; the perturbations tilt the hand by ±4°, ±8°, …
//! about its y axis through the last joint's pivot. By default only the
//! pads are considered (the paper's advice: skip the faces that cannot
//! touch given the approach).

use std::time::Duration;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use serde_json::json;

use super::{Ctx, Done, Refusal, Stop, check_finger, check_vec};
use crate::estimation::geometry::to_array;
use crate::estimation::kinematics::forward;
use crate::estimation::localize::{self, LocalizeOptions, Reading};
use crate::estimation::model::{FaceRef, Finger, HandModel};
use crate::estimation::surface::{ContactDetector, TraceOptions};
use crate::link::Command;
use crate::motion::Trajectory;
use crate::pipeline::HeldContact;
use crate::rig::Rig;

const STANDOFF: f64 = 0.020;
const APPROACH_SPEED: f64 = 0.005;
const APPROACH_MAX: f64 = 0.060;
const PRESS: f64 = 0.003;
const HOLD_S: f64 = 1.5;
const READ_S: f64 = 0.5;
/// How far behind the target's plane every corner of the finger stays
/// while the hand crosses over to the approach's start, m.
pub const CLEARANCE: f64 = 0.030;
/// Speed of the moves to the start, m/s.
const TRANSIT_SPEED: f64 = 0.05;

/// The waypoints from the hand at `hand` to `start` (same orientation),
/// around the target: the finger's `corners` (in world, the hand at
/// `hand`, undeflected) never come nearer than [`CLEARANCE`] to the plane
/// through `point` square to `dir` (unit) while the hand moves across it;
/// the last leg goes straight along `dir` to `start`. Legs of no length are
/// left out.
pub fn transit(
    hand: &Isometry3<f64>,
    start: &Isometry3<f64>,
    dir: &Vector3<f64>,
    point: &Vector3<f64>,
    corners: &[Vector3<f64>],
) -> Vec<Isometry3<f64>> {
    // The hand only translates, so every corner moves with it: the finger's
    // front (its corner farthest along dir) at a hand translation t is
    // front_now + dir·(t − t_now), linear in t.
    let front_now = corners
        .iter()
        .map(|c| dir.dot(&(c - point)))
        .fold(f64::NEG_INFINITY, f64::max);
    let t_now = hand.translation.vector;
    let front_at = |t: &Vector3<f64>| front_now + dir.dot(&(t - t_now));
    let back = |t: Vector3<f64>| t - dir * (front_at(&t) + CLEARANCE).max(0.0);
    let at = |t: Vector3<f64>| Isometry3::from_parts(Translation3::from(t), hand.rotation);
    let legs = [
        back(t_now),
        back(start.translation.vector),
        start.translation.vector,
    ];
    let mut out: Vec<Isometry3<f64>> = Vec::with_capacity(3);
    let mut last = t_now;
    for t in legs {
        if (t - last).norm() > 1e-9 {
            out.push(at(t));
            last = t;
        }
    }
    out
}

/// The corners of every link box of `finger`, undeflected, the hand at
/// `hand`, in world.
fn finger_corners(finger: &Finger, hand: &Isometry3<f64>) -> Vec<Vector3<f64>> {
    let zero = vec![Vector3::zeros(); finger.links.len()];
    let Ok(pose) = forward(finger, hand, &zero) else {
        return Vec::new();
    };
    let mut out = Vec::with_capacity(8 * finger.links.len());
    for (k, link) in finger.links.iter().enumerate() {
        let (lo, hi) = (link.geometry.min, link.geometry.max);
        for m in 0..8 {
            let c = Vector3::new(
                if m & 1 == 0 { lo[0] } else { hi[0] },
                if m & 2 == 0 { lo[1] } else { hi[1] },
                if m & 4 == 0 { lo[2] } else { hi[2] },
            );
            out.push(pose.to_world(k, &c));
        }
    }
    out
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Approach {
    pub point: [f64; 3],
    pub direction: [f64; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub finger: usize,
    pub approach: Approach,
    #[serde(default = "default_perturbations")]
    pub perturbations: usize,
    /// Tilt of each perturbation, rad.
    #[serde(default = "default_tilt")]
    pub tilt: f64,
    /// Faces to consider (`"<link>:<face>"`); the pads by default.
    pub faces: Option<Vec<String>>,
    pub lease_s: Option<f64>,
}

fn default_perturbations() -> usize {
    2
}
fn default_tilt() -> f64 {
    4f64.to_radians()
}

impl Params {
    pub fn validate(&self, model: &HandModel, rig: &Rig) -> Result<(), Refusal> {
        check_finger(model, self.finger)?;
        check_vec("approach.point", &self.approach.point, false)?;
        check_vec("approach.direction", &self.approach.direction, true)?;
        if !(2..=8).contains(&self.perturbations) {
            return Err(Refusal::invalid(
                "perturbations must be between 2 and 8 (the method needs at least two)",
            ));
        }
        if !(self.tilt.is_finite() && (0.01..=0.3).contains(&self.tilt)) {
            return Err(Refusal::invalid("tilt must be between 0.01 and 0.3 rad"));
        }
        let finger = &model.fingers[self.finger];
        if let Some(faces) = &self.faces {
            if faces.is_empty() {
                return Err(Refusal::invalid("faces must not be empty"));
            }
            for f in faces {
                if finger.face_ref(f).is_none() {
                    return Err(Refusal::invalid(format!(
                        "faces: {f:?} is not a face of finger {} (\"<link>:<face>\", face one of +x -x +y -y +z -z)",
                        self.finger
                    )));
                }
            }
        }
        if rig.arm.is_none() {
            return Err(Refusal::conflict(
                "needs_arm",
                "localize jobs drive the arm, which only the simulated hand has in this daemon; \
                 with a real arm, record the readings and POST them to /v1/compute/localize",
            ));
        }
        Ok(())
    }
}

fn faces(finger: &Finger, p: &Params) -> Vec<FaceRef> {
    match &p.faces {
        Some(names) => names.iter().filter_map(|n| finger.face_ref(n)).collect(),
        None => finger
            .links
            .iter()
            .enumerate()
            .map(|(link, l)| FaceRef { link, face: l.pad })
            .collect(),
    }
}

pub async fn run(ctx: &mut Ctx, p: Params) -> Result<Done, Stop> {
    let rig = ctx.arm()?;
    let finger = ctx.model.fingers[p.finger].clone();
    let n = finger.links.len();
    let active = ctx.on_store(|st| st.active_calibrations()).await?;
    let missing: Vec<usize> = (0..n)
        .filter(|&j| !active.iter().any(|c| c.finger == p.finger && c.joint == j))
        .collect();
    if !missing.is_empty() {
        return Err(Stop::failed(
            "not_calibrated",
            format!(
                "finger {} joints {missing:?} have no active calibration: localisation needs every joint",
                p.finger
            ),
        ));
    }
    let dir = Vector3::from(p.approach.direction).normalize();
    let point = Vector3::from(p.approach.point);
    // Where the last pad's centre is now, and the hand pose that puts it
    // STANDOFF before the point.
    let hand = rig.hand_pose();
    let last = n - 1;
    let pad = FaceRef {
        link: last,
        face: finger.links[last].pad,
    };
    let zero = vec![Vector3::zeros(); n];
    let rest =
        forward(&finger, &hand, &zero).map_err(|e| Stop::failed("internal", e.to_string()))?;
    let (_, centre_link) = finger.links[last].geometry.face_plane(pad.face);
    let centre = {
        let b = &finger.links[last].geometry;
        let mut c = centre_link;
        for a in 0..3 {
            if a != pad.face.axis() {
                c[a] = 0.5 * (b.min[a] + b.max[a]);
            }
        }
        rest.to_world(last, &c)
    };
    let start = Isometry3::from_parts(
        Translation3::from(hand.translation.vector + (point - dir * STANDOFF - centre)),
        hand.rotation,
    );
    ctx.progress(0.0, "moving around the target to the start of the approach")
        .await;
    let cancel = ctx.cancel.clone();
    let corners = finger_corners(&finger, &hand);
    for waypoint in transit(&hand, &start, &dir, &point, &corners) {
        rig.move_to(waypoint, TRANSIT_SPEED, &cancel).await?;
    }
    ctx.sleep(Duration::from_millis(300)).await?;

    // Approach until contact.
    ctx.progress(0.2, "approaching").await;
    let opts = TraceOptions {
        thresholds: [1.5f64.to_radians(); 3],
        ..TraceOptions::default()
    };
    let mut detector =
        ContactDetector::new(n, &opts).map_err(|e| Stop::failed("internal", e.to_string()))?;
    let mut rx = ctx.estimates();
    let approach = Trajectory::hold(start).then_translate(dir * APPROACH_MAX, APPROACH_SPEED);
    let detected = {
        let follow = rig.follow(approach, &cancel);
        tokio::pin!(follow);
        loop {
            tokio::select! {
                r = &mut follow => { r?; break None; }
                e = ctx.next_estimate(&mut rx, p.finger) => {
                    let e = e?;
                    let j: Vec<Vector3<f64>> = e.joints.iter().map(|x| Vector3::from(*x)).collect();
                    if detector.push(&j).is_ok_and(|o| o.contact) {
                        break Some(rig.hand_pose());
                    }
                }
            }
        }
    };
    let Some(at) = detected else {
        return Err(Stop::failed(
            "no_contact",
            format!(
                "no contact within {:.0} mm of the approach start: check approach.point and direction",
                (APPROACH_MAX + 0.0) * 1e3
            ),
        ));
    };
    let pressed = Isometry3::from_parts(
        Translation3::from(at.translation.vector + dir * PRESS),
        at.rotation,
    );
    // Perturbations: tilts about the hand's y axis through the last pivot.
    let axis = at.rotation * Vector3::y();
    let pose_now =
        forward(&finger, &pressed, &zero).map_err(|e| Stop::failed("internal", e.to_string()))?;
    let pivot = pose_now.pivot(last);
    let mut holds = vec![pressed];
    for k in 0..p.perturbations {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let step = (k / 2 + 1) as f64;
        let rot = UnitQuaternion::from_scaled_axis(axis * (sign * step * p.tilt));
        let t = pressed.translation.vector;
        let moved = rot * (t - pivot) + pivot;
        holds.push(Isometry3::from_parts(
            Translation3::from(moved),
            rot * pressed.rotation,
        ));
    }
    let mut readings = Vec::with_capacity(holds.len());
    // Per reading, the joints that read outside their calibration's range.
    let mut out_of_range: Vec<Vec<bool>> = Vec::with_capacity(holds.len());
    for (k, target) in holds.iter().enumerate() {
        ctx.progress(
            0.3 + 0.6 * k as f64 / holds.len() as f64,
            &format!("reading {} of {}", k + 1, holds.len()),
        )
        .await;
        rig.move_to(*target, 0.005, &cancel).await?;
        let (reading, outside) = hold_and_read(ctx, &mut rx, p.finger, n).await?;
        readings.push(reading);
        out_of_range.push(outside);
    }
    ctx.progress(0.95, "localising").await;
    let face_refs = faces(&finger, &p);
    let loc = localize::localize(
        &finger,
        &readings,
        Some(&face_refs),
        &LocalizeOptions::default(),
    )
    .map_err(|e| Stop::failed("unsolvable", e.to_string()))?;
    if loc.best.is_none() {
        let result = result_json(&loc, &readings, &out_of_range, None)?;
        return Err(Stop::failed_with(
            "no_consistent_contact",
            no_consistent_contact(&loc, &out_of_range),
            result,
        ));
    }
    // Hold the best point for the live force estimate.
    let mut held = None;
    if let Some(best) = loc.best.and_then(|i| loc.candidates.get(i)) {
        let last_reading = readings.last().expect("at least one reading");
        if let (Ok(pose), Some(link)) = (
            forward(&finger, &last_reading.hand, &last_reading.joints),
            best.faces
                .first()
                .and_then(|f| finger.face_ref(f))
                .map(|f| f.link),
        ) {
            let p_link = pose.to_link(link, &Vector3::from(best.point));
            held = Some(json!({"link": finger.links[link].name, "point_link": to_array(&p_link)}));
            let _ = ctx
                .services
                .link
                .send(Command::HoldContact {
                    finger: p.finger,
                    held: Some(HeldContact {
                        link,
                        point_link: p_link,
                        face: best
                            .faces
                            .first()
                            .map(|f| f.split(':').nth(1).unwrap_or(f).to_string()),
                        uncertainty: best.uncertainty_m,
                    }),
                })
                .await;
        }
    }
    Ok(Done::Result(result_json(
        &loc,
        &readings,
        &out_of_range,
        held,
    )?))
}

/// Most candidates whose reasons the error message of a failed job lists;
/// the job's `result` has them all.
const REASONS_LISTED: usize = 6;

/// Why no candidate was consistent, in words: each (listed) candidate's
/// faces and the reasons it was rejected, and the joints that read outside
/// their calibration's range (their deflections are extrapolations).
fn no_consistent_contact(loc: &localize::Localization, out_of_range: &[Vec<bool>]) -> String {
    let listed: Vec<String> = loc
        .candidates
        .iter()
        .take(REASONS_LISTED)
        .map(|c| format!("{}: {}", c.faces.join(" / "), c.rejected_because.join("; ")))
        .collect();
    let more = loc.candidates.len().saturating_sub(REASONS_LISTED) + loc.omitted;
    let mut m = format!(
        "no candidate contact is consistent with the readings ({} tested)",
        loc.candidates.len() + loc.omitted
    );
    if !listed.is_empty() {
        m.push_str(": ");
        m.push_str(&listed.join(" | "));
    }
    if more > 0 {
        m.push_str(&format!(" | and {more} more (see result.candidates)"));
    }
    let joints = out_of_range.first().map_or(0, Vec::len);
    let outside: Vec<String> = (0..joints)
        .filter_map(|j| {
            let at: Vec<String> = (0..out_of_range.len())
                .filter(|&r| out_of_range[r].get(j).copied().unwrap_or(false))
                .map(|r| r.to_string())
                .collect();
            (!at.is_empty()).then(|| format!("joint {j} in readings {}", at.join(", ")))
        })
        .collect();
    if !outside.is_empty() {
        m.push_str(&format!(
            ". Outside the range its calibration was fitted on (the deflections are \
             extrapolated): {}",
            outside.join("; ")
        ));
    }
    m
}

/// The job's result: the localisation, the readings it rests on, and the
/// point held for the live estimate.
fn result_json(
    loc: &localize::Localization,
    readings: &[Reading],
    out_of_range: &[Vec<bool>],
    held: Option<serde_json::Value>,
) -> Result<serde_json::Value, Stop> {
    let mut result =
        serde_json::to_value(loc).map_err(|e| Stop::failed("internal", e.to_string()))?;
    if let Some(obj) = result.as_object_mut() {
        obj.insert(
            "readings".into(),
            json!(
                readings
                    .iter()
                    .zip(out_of_range)
                    .map(|(r, o)| json!({
                        "hand_pose": crate::estimation::geometry::Pose::from_isometry(&r.hand),
                        "joints": r.joints.iter().map(to_array).collect::<Vec<_>>(),
                        "out_of_range": o,
                    }))
                    .collect::<Vec<_>>()
            ),
        );
        obj.insert("held".into(), held.unwrap_or(serde_json::Value::Null));
    }
    Ok(result)
}

/// Holds for HOLD_S and averages the last READ_S of deflections; also
/// says which joints read outside their calibration's range meanwhile.
async fn hold_and_read(
    ctx: &Ctx,
    rx: &mut tokio::sync::broadcast::Receiver<std::sync::Arc<crate::pipeline::Estimate>>,
    finger: usize,
    n: usize,
) -> Result<(Reading, Vec<bool>), Stop> {
    ctx.sleep(Duration::from_secs_f64(HOLD_S - READ_S)).await?;
    // Drop what queued during the hold.
    *rx = rx.resubscribe();
    let end = tokio::time::Instant::now() + Duration::from_secs_f64(READ_S);
    let mut sum = vec![Vector3::zeros(); n];
    let mut count = 0usize;
    let mut hand = None;
    let mut outside = vec![false; n];
    while tokio::time::Instant::now() < end {
        let e = ctx.next_estimate(rx, finger).await?;
        for (j, th) in e.joints.iter().enumerate().take(n) {
            sum[j] += Vector3::from(*th);
        }
        for (o, &e) in outside.iter_mut().zip(&e.quality.out_of_range) {
            *o |= e;
        }
        hand = Some(e.hand_pose);
        count += 1;
    }
    let hand = hand.ok_or_else(|| Stop::failed("hand_silent", "no samples while holding"))?;
    let c = count.max(1) as f64;
    Ok((
        Reading {
            hand,
            joints: sum.iter().map(|v| v / c).collect(),
            tendon: Vec::new(),
        },
        outside,
    ))
}

#[cfg(test)]
mod transit_tests {
    use super::*;

    fn front(
        corners: &[Vector3<f64>],
        shift: &Vector3<f64>,
        dir: &Vector3<f64>,
        point: &Vector3<f64>,
    ) -> f64 {
        corners
            .iter()
            .map(|c| dir.dot(&(c + shift - point)))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    #[test]
    fn the_finger_crosses_over_behind_the_target() {
        let finger = HandModel::default_sdm().fingers[0].clone();
        let rot = UnitQuaternion::from_euler_angles(0.2, -0.4, 0.9);
        // The hand beyond the target plane (a trace job left it on the far
        // side), the start well to one side and behind it.
        let dir = Vector3::new(-0.5, 0.0, -0.866).normalize();
        let point = Vector3::new(0.18, 0.10, 0.07);
        let hand = Isometry3::from_parts(Translation3::new(0.05, 0.12, 0.02), rot);
        let corners = finger_corners(&finger, &hand);
        let t0 = hand.translation.vector;
        let f = |t: &Vector3<f64>| front(&corners, &(t - t0), &dir, &point);
        // As the job's start: the finger's front 20 mm before the plane,
        // here 0.2 m to one side.
        let side = Vector3::y().cross(&dir).normalize() * 0.2;
        let start =
            Isometry3::from_parts(Translation3::from(t0 + side + dir * (-0.020 - f(&t0))), rot);
        assert!((f(&start.translation.vector) + 0.020).abs() < 1e-12);
        let path = transit(&hand, &start, &dir, &point, &corners);
        assert_eq!(path.len(), 3, "{path:?}");
        // Before: the finger reaches beyond the plane; the straight line to
        // the start keeps it there for part of the way.
        assert!(f(&t0) > 0.0, "{}", f(&t0));
        let mid = (t0 + start.translation.vector) / 2.0;
        assert!(f(&mid) > -CLEARANCE, "{}", f(&mid));
        // Backed off, across, and in: the first two waypoints (and, as the
        // front is linear in the translation, the leg between them) are
        // CLEARANCE behind the plane; the last leg is along dir only.
        for w in &path[..2] {
            let v = f(&w.translation.vector);
            assert!((v + CLEARANCE).abs() < 1e-12, "{v}");
            assert!(w.rotation.angle_to(&rot) < 1e-15);
        }
        let first = path[0].translation.vector - t0;
        assert!(
            first.cross(&dir).norm() < 1e-12 && first.dot(&dir) < 0.0,
            "backs straight off"
        );
        let last = path[2].translation.vector - path[1].translation.vector;
        assert!(
            last.cross(&dir).norm() < 1e-12 && last.dot(&dir) > 0.0,
            "comes straight in"
        );
        assert_eq!(path[2], start);
    }

    #[test]
    fn a_hand_already_behind_the_plane_goes_across_and_in() {
        let finger = HandModel::default_sdm().fingers[0].clone();
        let dir = Vector3::z();
        let point = Vector3::new(0.0, 0.0, 0.5);
        let hand = Isometry3::translation(0.0, 0.0, 0.0);
        let corners = finger_corners(&finger, &hand);
        let t0 = hand.translation.vector;
        let f = |t: &Vector3<f64>| front(&corners, &(t - t0), &dir, &point);
        assert!(f(&t0) < -CLEARANCE);
        // The start on the approach line far enough back: no back-off, no
        // cross-over leg at another depth, one straight move.
        let start = Isometry3::translation(0.1, 0.0, 0.0);
        let path = transit(&hand, &start, &dir, &point, &corners);
        assert_eq!(path, vec![start]);
        // A start nearer the plane (the finger's front 20 mm before it):
        // across behind it, then in.
        let z = -0.020 - f(&t0);
        let start = Isometry3::translation(0.1, 0.0, z);
        let path = transit(&hand, &start, &dir, &point, &corners);
        assert_eq!(path.len(), 2, "{path:?}");
        assert!((f(&path[0].translation.vector) + CLEARANCE).abs() < 1e-12);
        assert_eq!(path[1], start);
    }
}
