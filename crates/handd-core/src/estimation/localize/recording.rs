//! Localisation from a continuous recording: hundreds or thousands of
//! readings of one held contact, in time order, through the recursive
//! localiser of [`super::live`] instead of the exhaustive search over face
//! tuples (whose work grows as faces^readings).
//!
//! One contact on one face throughout (the hypotheses are faces, not
//! tuples), no forgetting. Two passes, each linear in the readings: the
//! first whitens every reading's rows at the running estimate; the second
//! whitens them all at the first pass's point, so that early readings are
//! weighted as well as late ones. The answer has the shape of
//! [`super::localize`]'s: one candidate per face hypothesis, the same face
//! for every reading, with the per-reading force fits at the final point
//! (a third pass, for the listed candidates only).
//!
//! A candidate is consistent when the recursive tests pass (determined,
//! extent in the last reading, pressing on average, normalised residual);
//! `force_residual` is still the worst reading's angle residual, for
//! information, since among thousands of readings some are in the noise's
//! tail. `score` is the squared normalised residual.

use nalgebra::Vector3;

use super::constraints::ReadingFrame;
use super::energy::point_force;
use super::live::{Hypothesis, JointNoise, LiveLocalizer, LiveOptions};
use super::{
    Candidate, CandidateKind, Localization, LocalizeError, LocalizeOptions, Method, Reading, Stage,
};
use crate::estimation::geometry::to_array;
use crate::estimation::kinematics::forward;
use crate::estimation::model::{FaceRef, Finger};

/// The most readings of one recording.
pub const MAX_RECORDING_READINGS: usize = 5000;

/// The recursive localiser's options for a localisation request.
fn live_options(opts: &LocalizeOptions) -> LiveOptions {
    LiveOptions {
        forgetting: 1.0,
        extent_tolerance: opts.extent_tolerance,
        ..LiveOptions::default()
    }
}

/// Localises one held contact from many readings (faces already resolved,
/// readings validated).
pub(super) fn run(
    finger: &Finger,
    readings: &[Reading],
    faces: &[FaceRef],
    opts: &LocalizeOptions,
) -> Result<Localization, LocalizeError> {
    let noise = vec![JointNoise::white(opts.angle_noise); finger.links.len()];
    let live = live_options(opts);
    let mut first = LiveLocalizer::new(finger, Some(faces), live)?;
    for r in readings {
        first.update(finger, r, &noise);
    }
    let weights: Vec<Option<(Vector3<f64>, f64)>> = first
        .hypotheses()
        .map(|h| {
            h.point
                .zip(h.uncertainty)
                .filter(|(_, u)| *u <= live.max_uncertainty)
        })
        .collect();
    let mut second = LiveLocalizer::new(finger, Some(faces), live)?;
    for r in readings {
        second.update_weighted(finger, r, &noise, Some(&weights));
    }
    let pads = super::live::pads(finger);
    let mut ranked: Vec<&Hypothesis> = second.hypotheses().collect();
    ranked.sort_by(|a, b| rank(a, &pads).total_cmp(&rank(b, &pads)));
    let keep = ranked.len().min(opts.max_candidates_reported);
    let candidates: Vec<Candidate> = ranked[..keep]
        .iter()
        .map(|h| candidate(finger, readings, h, opts))
        .collect();
    let best = candidates.first().filter(|c| c.consistent).map(|_| 0);
    Ok(Localization {
        candidates,
        best,
        omitted: ranked.len() - keep,
        pruned: 0,
        method: Method::Recursive,
    })
}

/// Consistent hypotheses first (pads before other faces) by residual, then
/// the determined ones, then the rest by uncertainty.
fn rank(h: &Hypothesis, pads: &[FaceRef]) -> f64 {
    let residual = h.residual.unwrap_or(f64::INFINITY);
    if h.consistent() {
        residual.min(1e9) + if pads.contains(&h.face) { 0.0 } else { 1e9 }
    } else if h.determined() {
        2e9 + residual.min(1e9)
    } else {
        4e9 + h.uncertainty.unwrap_or(1e9).min(1e9)
    }
}

fn candidate(
    finger: &Finger,
    readings: &[Reading],
    h: &Hypothesis,
    opts: &LocalizeOptions,
) -> Candidate {
    let name = finger.face_name(h.face);
    let point = h
        .point
        .unwrap_or_else(|| face_centre(finger, readings, h.face));
    let stage = if !h.determined() {
        Stage::Conditioning
    } else if h.verdict.outside.is_some() || h.verdict.off_plane.is_some() {
        Stage::Extent
    } else {
        Stage::Force
    };
    let mut c = Candidate {
        faces: vec![name.clone(); readings.len()],
        kind: CandidateKind::Point,
        point: to_array(&point),
        segment: None,
        geometric_residual: h.geometric_residual,
        force: [0.0; 3],
        force_residual: 0.0,
        consistent: h.consistent(),
        rejected_because: reasons(h, &name, opts),
        stage,
        forces: Vec::new(),
        unobservable: Vec::new(),
        force_residuals: Vec::new(),
        point_link: Vec::new(),
        score: h.residual.map_or(f64::INFINITY, |r| r * r).min(f64::MAX),
        uncertainty_m: h.uncertainty.filter(|u| u.is_finite()),
        face_refs: vec![h.face; readings.len()],
    };
    if stage == Stage::Force {
        per_reading_fits(finger, readings, h.face, &point, &mut c);
    }
    c.point_link = readings
        .iter()
        .map(|r| {
            forward(finger, &r.hand, &r.joints)
                .map_or([f64::NAN; 3], |p| to_array(&p.to_link(h.face.link, &point)))
        })
        .collect();
    c
}

/// The force fit at `point` in every reading.
fn per_reading_fits(
    finger: &Finger,
    readings: &[Reading],
    face: FaceRef,
    point: &Vector3<f64>,
    c: &mut Candidate,
) {
    for r in readings {
        let fit = forward(finger, &r.hand, &r.joints)
            .ok()
            .and_then(|pose| ReadingFrame::new(finger, &pose, &r.joints, point))
            .and_then(|frame| point_force(&frame.prepared, face.link, &Vector3::zeros()));
        let (force, unobservable, residual) = match fit {
            Some(f) => (
                to_array(&f.force),
                f.unobservable.map(|u| to_array(&u)),
                f.residual,
            ),
            None => {
                let all: f64 = r.joints.iter().map(|j| j.norm_squared()).sum();
                ([0.0; 3], None, all.sqrt())
            }
        };
        c.forces.push(force);
        c.unobservable.push(unobservable);
        c.force_residuals.push(residual);
        c.force_residual = c.force_residual.max(residual);
    }
    c.force = c.forces.last().copied().unwrap_or([0.0; 3]);
}

/// The face's centre in the last reading (where an undetermined candidate
/// is shown).
fn face_centre(finger: &Finger, readings: &[Reading], face: FaceRef) -> Vector3<f64> {
    let (_, centre) = finger.links[face.link].geometry.face_plane(face.face);
    readings
        .last()
        .and_then(|r| forward(finger, &r.hand, &r.joints).ok())
        .map_or(Vector3::zeros(), |p| p.to_world(face.link, &centre))
}

fn reasons(h: &Hypothesis, name: &str, opts: &LocalizeOptions) -> Vec<String> {
    let v = &h.verdict;
    let mut out = Vec::new();
    let mm = |m: f64| m * 1e3;
    if let Some(r) = v.undetermined {
        out.push(match r {
            Some(r) => format!(
                "the readings do not determine the point: 1-σ uncertainty {:.2} mm > {:.2} mm",
                mm(r),
                mm(super::live::DEFAULT_MAX_UNCERTAINTY)
            ),
            None => "the readings do not determine the point (the hand did not move enough)".into(),
        });
    }
    if let Some(by) = v.outside {
        out.push(format!(
            "outside {name} in the last reading by {:.2} mm (> {:.2} mm and twice the uncertainty)",
            mm(by),
            mm(opts.extent_tolerance)
        ));
    }
    if let Some(by) = v.off_plane {
        out.push(format!(
            "{:.2} mm off the plane of {name} in the last reading",
            mm(by)
        ));
    }
    if let Some(ratio) = v.friction {
        out.push(format!(
            "no force explaining the readings presses into {name} within its friction cone \
             (tangential / normal {ratio:.2} > μ = {:.2})",
            super::live::DEFAULT_MAX_FRICTION
        ));
    }
    if v.no_lever {
        out.push("the point lies on the joint axes: no lever arm for a force".into());
    }
    if let Some(excess) = v.residual {
        out.push(format!(
            "the readings' residual is {excess:.2} times its bound ({:.2}² × its 99.98th \
             percentile under the noise): no single force on {name} explains them",
            super::live::DEFAULT_RESIDUAL_TOLERANCE
        ));
    }
    out
}
