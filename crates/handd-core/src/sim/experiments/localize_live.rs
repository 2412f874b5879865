//! Live contact localisation in the simulator, beside the paper's 2- and
//! 3-reading method on the same contacts.
//!
//! Both joints of finger 0 are calibrated first, as in the `localize`
//! experiment (the calibrations and their measured errors go into the
//! pipeline as a calibration job puts them there). Then, per case:
//!
//! 1. a knob (a sphere of 3–8 mm radius, friction 1) is placed 10 mm in
//!    front of a random point of one pad (the proximal and the distal pad in
//!    turn, 3 mm from the pad's edges), the hand at a random orientation;
//! 2. the hand approaches along the pad normal at 5 mm/s until the
//!    pipeline's own contact detector says `contact`, and presses 3 mm
//!    further;
//! 3. the hand rocks ±5° for 2 s about two axes perpendicular to the pad
//!    normal through the point it aimed at (two cycles of
//!    `turn = a·5° sin φ + b·5° sin 2φ`), every sample going through the
//!    [`Pipeline`] exactly as the daemon's link feeds it (counts, the hand
//!    pose of the sample);
//! 4. the hand holds at the pressed pose, then at +5° about each axis, and
//!    the paper's method (algorithm 4.1.1, exhaustive, the pads) runs on the
//!    first 2 and on all 3 of those readings (each the mean of the last
//!    100 ms of the pipeline's calibrated deflections at a hold).
//!
//! Only then are the estimates compared with the simulator's truth. The
//! live figures are over the second half of the rocking: the share of
//! samples whose point is `live`, the error of those points against the
//! true contact point of the same sample, and the share of errors within
//! twice the reported 1-σ radius (`uncertainty_m`).
//!
//! The simulator models one contact per finger: where a second link
//! reaches into the knob as well (a knob in front of the distal pad near
//! its proximal end, caught by the proximal link's end as the finger
//! deflects), that link passes into it unresisted and the truth names one
//! contact where the finger has two. Such a case (a link deeper than
//! [`SECOND_CONTACT_DEPTH`] in the knob during the rocking, where the
//! contact it resolves stays within 2 µm of the surface) is not a
//! test of a single contact: it is kept in `cases`, marked `set_aside`, and
//! left out of the summary's figures, which count it.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::ExperimentError;
use crate::estimation::geometry::{Pose, to_array};
use crate::estimation::kinematics::forward;
use crate::estimation::localize::{self, LocalizeOptions, Reading};
use crate::estimation::model::{FaceRef, HandModel};
use crate::hand::device::Sample;
use crate::motion::Trajectory;
use crate::pipeline::{ContactSource, ContactState, JointCalibration, Pipeline, PipelineConfig};
use crate::sim::finger::SimError;
use crate::sim::hand::{SimConfig, SimHand, SimStep};
use crate::sim::objects::{Object, Sphere};
use crate::sim::rng::SimRng;
use crate::sim::scene::Scene;

/// Rocking amplitude about each axis, rad (5°).
const AMPLITUDE: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Rocking time, s, and cycles in it.
const ROCK_S: f64 = 2.0;
const ROCK_CYCLES: f64 = 2.0;
/// Approach speed, m/s, longest approach, m, and the press beyond contact, m.
const APPROACH_SPEED: f64 = 0.005;
const APPROACH_MAX: f64 = 0.030;
const PRESS: f64 = 0.003;
/// The calibration captures' bias away from the pads, N.
const CALIBRATION_PUSH: f64 = 0.1;
/// The knob's surface is this far in front of the pad at the start, m.
const STANDOFF: f64 = 0.010;
/// 0.1 mm: a link deeper than this in the knob is a second contact the
/// simulator does not resolve. The contact it does resolve leaves its link
/// at most its re-anchoring depth (2 µm) inside the object; the unresolved
/// second contacts seen in the study reached 1.5–6.8 mm.
pub const SECOND_CONTACT_DEPTH: f64 = 1e-4;

/// Whether the deepest penetration of any link into the knob, m, shows a
/// contact the simulator left unresolved.
pub fn second_contact(penetration: f64) -> bool {
    penetration > SECOND_CONTACT_DEPTH
}

/// One case's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct LiveCase {
    /// The case's index in the run, from 0.
    pub case: usize,
    /// `"proximal"` or `"distal"`: the pad aimed at.
    pub pad: String,
    /// The link the simulator says was touched (at the end of the rocking).
    pub touched: Option<String>,
    pub knob_radius_m: f64,
    /// Samples of the second half of the rocking, and those with a live
    /// point.
    pub samples: usize,
    pub live_samples: usize,
    /// Median and largest error of those live points, m (null without any).
    pub live_median_error_m: Option<f64>,
    pub live_max_error_m: Option<f64>,
    /// Share of those errors within twice their reported 1-σ radius.
    pub live_within_2_sigma: Option<f64>,
    /// Median reported 1-σ radius of those points, m.
    pub live_median_uncertainty_m: Option<f64>,
    /// Share of the second half's samples with `single_contact_consistent`
    /// true.
    pub consistent_share: f64,
    /// The paper's method on 2 and on 3 readings: error of its best
    /// candidate against the true contact of the last reading, m (null: no
    /// consistent candidate).
    pub paper_2_error_m: Option<f64>,
    pub paper_3_error_m: Option<f64>,
    /// How far the true contact moved on the object during the rocking, m.
    pub contact_drift_m: f64,
    /// Deepest any link reached into the knob during the rocking, m: above
    /// [`SECOND_CONTACT_DEPTH`] a second contact the simulator leaves
    /// unresolved.
    pub penetration_m: f64,
    /// The case had a second, unresolved contact: not in the summary.
    pub set_aside: bool,
    /// Mean force magnitude during the second half, N (truth).
    pub force_n: f64,
    /// The faces the live points were on, `"link:face"`, with their counts.
    pub live_faces: std::collections::BTreeMap<String, usize>,
    /// Every live point's error, m.
    #[serde(skip)]
    pub errors: Vec<f64>,
}

/// Per pad: the figures over its cases but those set aside.
#[derive(Debug, Clone, Serialize)]
pub struct LiveSummary {
    pub pad: String,
    /// Cases in the figures.
    pub cases: usize,
    /// Cases set aside (a second contact), not in the figures.
    pub set_aside: usize,
    /// Median over the cases of each case's median live error, m.
    pub median_of_medians_m: Option<f64>,
    /// Median and 90th percentile of every live point's error, m.
    pub median_m: Option<f64>,
    pub p90_m: Option<f64>,
    /// Share of every live point's error within 2σ.
    pub within_2_sigma: Option<f64>,
    /// Share of the second half's samples with a live point.
    pub live_share: f64,
    /// The paper's method: median error over the cases that had an answer,
    /// and the share of cases with one.
    pub paper_2_median_m: Option<f64>,
    pub paper_2_answered: f64,
    pub paper_3_median_m: Option<f64>,
    pub paper_3_answered: f64,
}

/// A case the simulator could not run to its end (its equilibrium solve
/// failed to converge): left out of the figures, and said.
#[derive(Debug, Clone, Serialize)]
pub struct FailedCase {
    /// The case's index in the run, from 0.
    pub case: usize,
    pub pad: String,
    pub error: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct LiveExperiment {
    pub cases: Vec<LiveCase>,
    /// Cases the simulator could not settle (not in `cases` or `summary`).
    pub failed: Vec<FailedCase>,
    pub summary: Vec<LiveSummary>,
    /// Calibration mean error per axis vs truth, base and distal joint, rad.
    pub calibration_mean_error: [[f64; 3]; 2],
}

/// Runs `cases` cases from `seed`.
pub fn run(
    config: &SimConfig,
    model: &HandModel,
    cases: usize,
    seed: u64,
) -> Result<LiveExperiment, ExperimentError> {
    // Calibrated for pad contacts: the random forces about a push away from
    // the pads, so that the captures cover the extension the presses cause.
    let bias = Vector3::new(0.0, 0.0, CALIBRATION_PUSH);
    let c0 = super::calibration::run_biased(config, model, 0, 8.0, None, bias)?;
    let c1 =
        super::calibration::run_biased(config, model, 1, 8.0, Some(c0.found_time_offset_s), bias)?;
    let cals = [
        JointCalibration {
            map: c0.calibration.clone(),
            rms: Some(c0.vs_tracker.map(|a| a.rms_error)),
        },
        JointCalibration {
            map: c1.calibration.clone(),
            rms: Some(c1.vs_tracker.map(|a| a.rms_error)),
        },
    ];
    let mut rng = SimRng::fork(seed, "localize-live");
    let mut out = Vec::with_capacity(cases);
    let mut failed = Vec::new();
    for k in 0..cases {
        let case_config = SimConfig {
            seed: seed.wrapping_mul(1_000_003).wrapping_add(k as u64),
            ..config.clone()
        };
        match one_case(&case_config, model, &cals, k % 2, &mut rng) {
            Ok(c) => out.push(LiveCase { case: k, ..c }),
            // The simulator's own failure in one case (a press its
            // equilibrium solve cannot settle) leaves the other cases
            // standing; anything else is an error of the study. The cases
            // share one random stream, so a case that fails early shifts
            // the draws of those after it.
            Err(ExperimentError::Sim(e @ SimError::Solve(_))) => failed.push(FailedCase {
                case: k,
                pad: if k % 2 == 0 { "proximal" } else { "distal" }.into(),
                error: e.to_string(),
            }),
            Err(e) => return Err(e),
        }
    }
    let summary = ["proximal", "distal"]
        .iter()
        .map(|pad| summarise(pad, &out))
        .collect();
    Ok(LiveExperiment {
        cases: out,
        failed,
        summary,
        calibration_mean_error: [
            c0.vs_truth.map(|a| a.mean_abs_error),
            c1.vs_truth.map(|a| a.mean_abs_error),
        ],
    })
}

fn estimation(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Estimation(e.to_string())
}

/// A uniformly random rotation (Shoemake).
fn random_rotation(rng: &mut SimRng) -> UnitQuaternion<f64> {
    let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    ))
}

fn one_case(
    config: &SimConfig,
    model: &HandModel,
    cals: &[JointCalibration; 2],
    link: usize,
    rng: &mut SimRng,
) -> Result<LiveCase, ExperimentError> {
    let model = model.clone();
    let finger = model.fingers[0].clone();
    let mount = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.2), random_rotation(rng));
    let zero = vec![Vector3::zeros(); finger.links.len()];
    let rest = forward(&finger, &mount, &zero).map_err(estimation)?;
    let l = &finger.links[link];
    let pad = FaceRef { link, face: l.pad };
    let (_, mut q) = l.geometry.face_plane(l.pad);
    for (axis, lo, hi) in l.geometry.face_extent(l.pad) {
        q[axis] = lo + 3e-3 + (hi - lo - 6e-3) * rng.uniform();
    }
    let plane = rest.face_plane(&finger, pad);
    let normal = plane.normal;
    let aim = rest.to_world(link, &q);
    let radius = rng.range(0.003, 0.008);
    let knob = Object::Sphere(Sphere {
        center: to_array(&(aim + normal * (STANDOFF + radius))),
        radius,
        name: Some("knob".into()),
        friction: Some(1.0),
    });
    let scene = Scene {
        objects: vec![knob],
        mount: Pose::from_isometry(&mount),
        ..Scene::default_scene()
    };
    let mut sim = SimHand::new(model.clone(), scene, config.clone());
    let mut pipe = Pipeline::new(model, PipelineConfig::default()).map_err(estimation)?;
    for (j, c) in cals.iter().enumerate() {
        pipe.set_joint_calibration(0, j, Some(c.clone()))
            .map_err(estimation)?;
    }
    let mut feed = Feed {
        sim: &mut sim,
        pipe: &mut pipe,
        rate: config.rate_hz,
    };

    // Still for 0.3 s (the noise meters learn the sensors), then approach.
    feed.sim.set_trajectory(
        Trajectory::hold(mount)
            .then(mount, 0.3)
            .then_translate(normal * APPROACH_MAX, APPROACH_SPEED),
    );
    let approach_steps = ((0.3 + APPROACH_MAX / APPROACH_SPEED) * config.rate_hz) as usize;
    let mut detected = None;
    for _ in 0..approach_steps {
        let (_, e) = feed.step()?;
        if e.is_some_and(|e| e.contact == ContactState::Contact) {
            detected = Some(feed.sim.hand_pose());
            break;
        }
    }
    let at = detected.ok_or_else(|| estimation("no contact on the approach"))?;
    let pressed = Isometry3::from_parts(
        Translation3::from(at.translation.vector + normal * PRESS),
        at.rotation,
    );
    // Where the hand aimed, once pressed (the user's guess of the contact):
    // the pivot of the rocking.
    let pivot = aim + (pressed.translation.vector - mount.translation.vector);
    feed.sim
        .set_trajectory(Trajectory::hold(at).then(pressed, 0.6).then(pressed, 0.4));
    feed.run(1.0)?;

    // Rock about two axes perpendicular to the pad normal.
    let a = normal
        .cross(&Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        ))
        .try_normalize(1e-9)
        .unwrap_or_else(|| normal.cross(&Vector3::x()).normalize());
    let b = normal.cross(&a);
    let about = |turn: Vector3<f64>| {
        let r = UnitQuaternion::from_scaled_axis(turn);
        Isometry3::from_parts(
            Translation3::from(r * (pressed.translation.vector - pivot) + pivot),
            r * pressed.rotation,
        )
    };
    let step_s = 0.005;
    let legs = (ROCK_S / step_s).round() as usize;
    let mut rock = Trajectory::hold(pressed);
    for k in 1..=legs {
        let phi = std::f64::consts::TAU * ROCK_CYCLES * k as f64 / legs as f64;
        rock = rock.then(
            about(a * (AMPLITUDE * phi.sin()) + b * (AMPLITUDE * (2.0 * phi).sin())),
            step_s,
        );
    }
    feed.sim.set_trajectory(rock);
    let rock_steps = (ROCK_S * config.rate_hz) as usize;
    let mut faces = std::collections::BTreeMap::new();
    let mut errors = Vec::new();
    let mut sigmas = Vec::new();
    let mut within = 0usize;
    let mut samples = 0usize;
    let mut consistent = 0usize;
    let mut force = 0.0;
    let mut first_truth = None;
    let mut last_truth = None;
    let mut drift: f64 = 0.0;
    let mut touched = None;
    let mut penetration: f64 = 0.0;
    for k in 0..rock_steps {
        let (s, e) = feed.step()?;
        penetration = penetration.max(s.sim_truth.fingers[0].penetration);
        let truth = s.sim_truth.fingers[0].contact.clone();
        if let Some(t) = &truth {
            let p = Vector3::from(t.point);
            let p0 = *first_truth.get_or_insert(p);
            drift = drift.max((p - p0).norm());
            touched = Some(t.link.clone());
        }
        if k < rock_steps / 2 {
            continue;
        }
        samples += 1;
        let Some(e) = e else { continue };
        consistent += usize::from(e.quality.single_contact_consistent == Some(true));
        let (Some(t), Some(cp)) = (&truth, &e.contact_point) else {
            continue;
        };
        force += Vector3::from(t.force).norm();
        last_truth = Some(Vector3::from(t.point));
        if cp.source != ContactSource::Live {
            continue;
        }
        let err = (Vector3::from(cp.point_world) - Vector3::from(t.point)).norm();
        *faces
            .entry(format!("{}:{}", cp.link, cp.face.as_deref().unwrap_or("?")))
            .or_insert(0usize) += 1;
        let sigma = cp.uncertainty_m.unwrap_or(0.0);
        within += usize::from(err <= 2.0 * sigma);
        errors.push(err);
        sigmas.push(sigma);
    }
    let live = errors.len();

    // The paper's method: holds at the pressed pose and +5° about each axis.
    let mut readings = Vec::with_capacity(3);
    let mut paper_truth = last_truth;
    for turn in [Vector3::zeros(), a * AMPLITUDE, b * AMPLITUDE] {
        let from = feed.sim.hand_pose();
        let to = about(turn);
        feed.sim
            .set_trajectory(Trajectory::hold(from).then(to, 0.6).then(to, 0.6));
        let (reading, truth) = feed.hold_and_read(1.2)?;
        readings.push(reading);
        paper_truth = truth.or(paper_truth);
    }
    let opts = LocalizeOptions::default();
    let pads = [
        FaceRef {
            link: 0,
            face: finger.links[0].pad,
        },
        FaceRef {
            link: 1,
            face: finger.links[1].pad,
        },
    ];
    let paper = |n: usize| -> Result<Option<f64>, ExperimentError> {
        let l =
            localize::localize(&finger, &readings[..n], Some(&pads), &opts).map_err(estimation)?;
        Ok(
            match (l.best.and_then(|i| l.candidates.get(i)), paper_truth) {
                (Some(c), Some(t)) => Some((Vector3::from(c.point) - t).norm()),
                _ => None,
            },
        )
    };
    let (paper_2, paper_3) = (paper(2)?, paper(3)?);

    Ok(LiveCase {
        case: 0,
        pad: if link == 0 { "proximal" } else { "distal" }.into(),
        touched,
        knob_radius_m: radius,
        samples,
        live_samples: live,
        live_median_error_m: median(&errors),
        live_max_error_m: errors.iter().copied().reduce(f64::max),
        live_within_2_sigma: (live > 0).then(|| within as f64 / live as f64),
        live_median_uncertainty_m: median(&sigmas),
        consistent_share: consistent as f64 / samples.max(1) as f64,
        paper_2_error_m: paper_2,
        paper_3_error_m: paper_3,
        contact_drift_m: drift,
        penetration_m: penetration,
        set_aside: second_contact(penetration),
        force_n: force / samples.max(1) as f64,
        errors,
        live_faces: faces,
    })
}

/// The simulator feeding the pipeline as the daemon's link does: finger 0's
/// counts with the sample's SYNC and time, the hand pose of the sample.
struct Feed<'a> {
    sim: &'a mut SimHand,
    pipe: &'a mut Pipeline,
    /// Samples per second.
    rate: f64,
}

impl Feed<'_> {
    fn step(&mut self) -> Result<(SimStep, Option<crate::pipeline::Estimate>), ExperimentError> {
        let hand = self.sim.hand_pose();
        let s = self.sim.step()?;
        let e = match s.counts.first().and_then(|c| c.as_ref()) {
            Some(c) if c.len() == 4 => {
                let sample = Sample {
                    finger: 0,
                    sync: s.index as u16,
                    t: s.t,
                    counts: [c[0], c[1], c[2], c[3]],
                };
                self.pipe.process(&sample, &hand, false)
            }
            _ => None,
        };
        Ok((s, e))
    }

    fn run(&mut self, seconds: f64) -> Result<(), ExperimentError> {
        let steps = (seconds * self.rate) as usize;
        for _ in 0..steps {
            self.step()?;
        }
        Ok(())
    }

    /// Steps `seconds`; the mean of the last 100 ms of calibrated
    /// deflections with the hand pose at the end, and the true contact
    /// point then.
    fn hold_and_read(
        &mut self,
        seconds: f64,
    ) -> Result<(Reading, Option<Vector3<f64>>), ExperimentError> {
        let rate = self.rate;
        let steps = (seconds * rate) as usize;
        let window = (0.1 * rate) as usize;
        let mut sum = [Vector3::zeros(); 2];
        let mut n = 0usize;
        let mut last = None;
        for k in 0..steps {
            let (s, e) = self.step()?;
            if k + window >= steps {
                if let Some(e) = e {
                    sum[0] += Vector3::from(e.joints[0]);
                    sum[1] += Vector3::from(e.joints[1]);
                    n += 1;
                }
            }
            last = Some(s);
        }
        let s = last.ok_or_else(|| estimation("empty hold"))?;
        let n = n.max(1) as f64;
        let truth = s.sim_truth.fingers[0]
            .contact
            .as_ref()
            .map(|c| Vector3::from(c.point));
        Ok((
            Reading {
                hand: s.sim_truth.hand_pose.to_isometry(),
                joints: sum.iter().map(|v| v / n).collect(),
                tendon: Vec::new(),
            },
            truth,
        ))
    }
}

fn median(v: &[f64]) -> Option<f64> {
    quantile(v, 0.5)
}

/// The `p` quantile (nearest rank), `None` for no values.
fn quantile(v: &[f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    Some(s[k])
}

fn summarise(pad: &str, cases: &[LiveCase]) -> LiveSummary {
    let set_aside = cases.iter().filter(|c| c.pad == pad && c.set_aside).count();
    let mine: Vec<&LiveCase> = cases
        .iter()
        .filter(|c| c.pad == pad && !c.set_aside)
        .collect();
    let medians: Vec<f64> = mine.iter().filter_map(|c| c.live_median_error_m).collect();
    let all: Vec<f64> = mine.iter().flat_map(|c| c.errors.iter().copied()).collect();
    let samples: usize = mine.iter().map(|c| c.samples).sum();
    let live: usize = mine.iter().map(|c| c.live_samples).sum();
    let within: f64 = mine
        .iter()
        .filter_map(|c| c.live_within_2_sigma.map(|w| w * c.live_samples as f64))
        .sum();
    let paper = |f: fn(&LiveCase) -> Option<f64>| {
        let v: Vec<f64> = mine.iter().filter_map(|c| f(c)).collect();
        (median(&v), v.len() as f64 / mine.len().max(1) as f64)
    };
    let (p2, a2) = paper(|c| c.paper_2_error_m);
    let (p3, a3) = paper(|c| c.paper_3_error_m);
    LiveSummary {
        pad: pad.into(),
        cases: mine.len(),
        set_aside,
        median_of_medians_m: median(&medians),
        median_m: median(&all),
        p90_m: quantile(&all, 0.9),
        within_2_sigma: (live > 0).then(|| within / live as f64),
        live_share: live as f64 / samples.max(1) as f64,
        paper_2_median_m: p2,
        paper_2_answered: a2,
        paper_3_median_m: p3,
        paper_3_answered: a3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(pad: &str, errors: &[f64], within: f64, set_aside: bool) -> LiveCase {
        LiveCase {
            case: 0,
            pad: pad.into(),
            touched: Some(pad.into()),
            knob_radius_m: 0.005,
            samples: 4,
            live_samples: errors.len(),
            live_median_error_m: median(errors),
            live_max_error_m: errors.iter().copied().reduce(f64::max),
            live_within_2_sigma: Some(within),
            live_median_uncertainty_m: Some(1e-3),
            consistent_share: 1.0,
            paper_2_error_m: None,
            paper_3_error_m: None,
            contact_drift_m: 0.0,
            penetration_m: if set_aside { 2e-3 } else { 2e-6 },
            set_aside: second_contact(if set_aside { 2e-3 } else { 2e-6 }),
            force_n: 0.5,
            live_faces: Default::default(),
            errors: errors.to_vec(),
        }
    }

    /// What the simulator leaves a resolved contact (its re-anchoring depth,
    /// 2 µm) is no second contact; 1.5 mm (the shallowest seen) is.
    #[test]
    fn a_link_deep_in_the_knob_is_a_second_contact() {
        assert!(!second_contact(2e-6));
        assert!(!second_contact(0.0));
        assert!(second_contact(1.5e-3));
        assert!(second_contact(1.01e-4) && !second_contact(1e-4));
    }

    /// A case with a second, unresolved contact is counted but left out of
    /// the figures: the median, the coverage and the live share are those
    /// of the other cases alone.
    #[test]
    fn cases_with_a_second_contact_are_counted_but_not_in_the_figures() {
        let cases = [
            case("distal", &[1e-4, 2e-4, 3e-4, 4e-4], 1.0, false),
            case("distal", &[9e-3, 9e-3], 0.0, true),
            case("proximal", &[5e-4], 1.0, false),
        ];
        let s = summarise("distal", &cases);
        assert_eq!((s.cases, s.set_aside), (1, 1));
        // Nearest rank: the 2nd of 4.
        assert_eq!(s.median_m, Some(2e-4));
        assert_eq!(s.p90_m, Some(4e-4));
        assert_eq!(s.within_2_sigma, Some(1.0));
        assert_eq!(s.live_share, 1.0);
        let p = summarise("proximal", &cases);
        assert_eq!((p.cases, p.set_aside, p.median_m), (1, 0, Some(5e-4)));
        // Without the mark the second contact's errors would count.
        let marked_not = [
            cases[0].clone(),
            LiveCase {
                set_aside: false,
                ..cases[1].clone()
            },
        ];
        let all = summarise("distal", &marked_not);
        assert_eq!((all.cases, all.set_aside), (2, 0));
        assert!((all.within_2_sigma.unwrap() - 4.0 / 6.0).abs() < 1e-12);
    }
}
