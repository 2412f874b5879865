//! The simulated calibration string, sized for the finger it pulls on.
//!
//! A person calibrating a joint perturbs the fingertip until the joint has
//! swept the range the calibration must cover, watching it move. The
//! simulated string does the same ahead of time: it rehearses its
//! excitation on a copy of the finger in free air (the same flexure law and
//! lag as the simulated hand, in steps of 2–5 ms) and scales
//! its pulls until the calibrated joint sweeps a target span on every axis.
//! So the same job covers the same ranges on a stiff finger and a soft one.
//!
//! The excitation is given in the finger's own axes (its base joint's rest
//! frame: x along the finger, −z toward the pad), so that "toward the pad"
//! is the same pull on every finger of the hand:
//! - a sync pull toward the pad of half the bias, at 0.5 s (60 ms);
//! - from 1 s on, a pull that swings twice from [`BIAS_BACK`] × `bias`
//!   away from the pad to `bias` toward it and back: the flexion, and the
//!   extension a press on a pad causes (a calibration that only flexed the
//!   joint left a pad press at the edge of its range, where a fit is at
//!   its worst);
//! - random pulls (0.3–3 Hz) of [`AXIAL_SHARE`] × `bias` RMS along the
//!   finger and along the pad normal, and `lateral` RMS (at full flexion)
//!   across the pad: the
//!   twist and the abduction. The pulls across the pad follow the swing,
//!   from none at its far side to full at full flexion: a pull across the
//!   pad twists the base through the tip's offset below the twist axis,
//!   which the flexion makes and the extension takes away (at about 15° of
//!   extension the built-in finger's tip is level with the axis). Pulled
//!   across an extended finger, the base abducts with hardly any twist,
//!   and a fit of three axes from two sensors learns the wrong share
//!   between them: with the swing alone the built-in finger's abduction
//!   error tripled (mean 0.15–0.21° → 0.48–0.60° over 4 s on three seeds)
//!   until the pulls followed the swing (0.15–0.18°).
//!
//! A span is max − min of one axis of the joint's deflection from 1 s to
//! the end (the window the calibration job fits). Each round scales the
//! pull toward the pad by the flexion target over the rehearsed flexion
//! span, and the pull across the pad by the larger of the twist and
//! abduction ratios, aiming at [`AIM`] × the target. A point force at the
//! tip turns twist and abduction together, in a ratio fixed by the
//! finger's shape and stiffness, so covering both can mean sweeping one of
//! them further than its target.
//!
//! Limits: no axis of the calibrated joint is swept beyond [`SWEEP_MAX`] ×
//! its target (a fit over far more than the target is a worse fit over the
//! target), no axis of another joint of the finger beyond
//! [`OTHERS_MAX`] × the target (calibrating a stiff distal joint would
//! otherwise fold the soft base joint over, beyond the range its own
//! calibration covers), and the pulls stay at or below [`MAX_BIAS_N`] and
//! [`MAX_LATERAL_N`]. Pulls under which the simulated finger does not
//! settle are backed off as from a ceiling. Where a limit holds the string back short of the
//! target, the plan says which ([`StringLimit`]) and the spans it reaches.
//!
//! Pure and deterministic: the same finger, pose, seed and target give the
//! same excitation.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::excitation::Excitation;
use super::finger::{FingerState, Loads, SimError};
use crate::estimation::kinematics::forward;
use crate::estimation::model::Finger;

/// The rehearsal takes this many steps at most, unless its steps would be
/// longer than [`MAX_STEP_S`] (the flexure lag is 20 ms, the random pulls
/// reach 3 Hz).
pub const REHEARSAL_STEPS: usize = 5000;
/// The shortest and the longest rehearsal step, s.
const MIN_STEP_S: f64 = 0.002;
const MAX_STEP_S: f64 = 0.005;
/// Spans are measured from this time on, s (the calibration job fits from
/// 1 s, after the sync pull).
pub const SPAN_FROM_S: f64 = 1.0;
/// The string aims at this multiple of the target span.
pub const AIM: f64 = 1.1;
/// Rehearsal rounds at most.
const ROUNDS: usize = 8;
/// A plan that sweeps the axis setting each pull no further than this
/// multiple of the aim is taken. Not much more: the flexion sets the tip's
/// lever for twist, so a flexion beyond its target brings twist with less
/// abduction and can hold the pull across the pad back at the twist
/// ceiling before the abduction reaches its target.
const OVERSHOOT: f64 = 1.2;
/// No axis of the calibrated joint is swept beyond this multiple of its
/// target.
pub const SWEEP_MAX: f64 = 1.5;
/// No axis of another joint of the finger is swept beyond this multiple of
/// the target.
pub const OTHERS_MAX: f64 = 1.0;
/// A pull held back by a ceiling aims at this share of it.
const CEILING_AIM: f64 = 0.95;
/// The pull toward the pad at most, N, and the random pull across it, N RMS.
pub const MAX_BIAS_N: f64 = 3.0;
pub const MAX_LATERAL_N: f64 = 1.5;
const PULL_MAX_N: [f64; 2] = [MAX_BIAS_N, MAX_LATERAL_N];
/// The axes each pull drives: the pull toward the pad flexes (y), the pull
/// across the pad twists (x) and abducts (z).
const PULL_AXES: [&[usize]; 2] = [&[1], &[0, 2]];
/// Random pulls along the finger and the pad normal, per newton of bias.
pub const AXIAL_SHARE: f64 = 0.075;
/// The first round's pulls, N (sized for a finger like the built-in one).
const START_BIAS_N: f64 = 0.4;
const START_LATERAL_N: f64 = 0.05;
/// Bias swings over the perturbation.
const BIAS_CYCLES: f64 = 2.0;
/// How far each swing pulls away from the pad, as a share of the pull
/// toward it: a press on a pad extends the joint from where the string
/// found it, so the calibration must cover that side too.
pub const BIAS_BACK: f64 = 0.5;

/// What held the string back from its target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StringLimit {
    /// Pulling harder would sweep `joint`'s `axis` beyond its ceiling:
    /// [`SWEEP_MAX`] × the target for the calibrated joint's own,
    /// [`OTHERS_MAX`] × the target for another joint's.
    Sweep { joint: usize, axis: usize },
    /// The pull reached [`MAX_BIAS_N`] or [`MAX_LATERAL_N`].
    Force,
    /// The rounds ran out before the spans settled on the target (a finger
    /// whose spans do not grow with the pull).
    Rounds,
}

/// A sized calibration excitation.
#[derive(Debug, Clone, PartialEq)]
pub struct StringPlan {
    /// Starting at time 0 (shift it with [`Excitation::starting_at`]).
    pub excitation: Excitation,
    /// The pull toward the pad, N, and the random pull across it, N RMS
    /// at full flexion (it follows the swing: about 0.6 × that over the
    /// whole capture).
    pub bias_n: f64,
    pub lateral_n: f64,
    /// Target and rehearsed spans of the calibrated joint, rad (x, y, z).
    pub target: [f64; 3],
    pub spans: [f64; 3],
    /// Why the spans fall short of the target, if they do.
    pub limit: Option<StringLimit>,
}

impl StringPlan {
    /// Whether the rehearsal swept every axis at least its target.
    pub fn covers(&self) -> bool {
        self.spans.iter().zip(&self.target).all(|(s, t)| s >= t)
    }
}

/// The finger, where it is, and what else acts on it.
#[derive(Debug, Clone, Copy)]
pub struct Rehearsal<'a> {
    pub finger: &'a Finger,
    pub hand: Isometry3<f64>,
    /// Tendon tension, N.
    pub tension: f64,
    /// The flexures' viscoelastic time constant, s.
    pub lag: f64,
}

impl Rehearsal<'_> {
    /// The finger's own axes: the rotation from its base joint's rest frame
    /// to world.
    pub fn frame(&self) -> UnitQuaternion<f64> {
        let zeros = vec![Vector3::zeros(); self.finger.links.len()];
        forward(self.finger, &self.hand, &zeros)
            .map(|p| p.rest_rotation(0))
            .unwrap_or_else(|_| UnitQuaternion::identity())
    }

    /// Max − min of each axis of every joint's deflection from
    /// [`SPAN_FROM_S`] to `duration`, rad.
    pub fn spans(&self, e: &Excitation, duration: f64) -> Result<Vec<[f64; 3]>, SimError> {
        let n = self.finger.links.len();
        let steps = ((duration / MIN_STEP_S).ceil() as usize)
            .min(REHEARSAL_STEPS)
            .max((duration / MAX_STEP_S).ceil() as usize)
            .max(1);
        let dt = duration / steps as f64;
        let mut state = FingerState::at_rest(self.finger);
        let mut lo = vec![[f64::INFINITY; 3]; n];
        let mut hi = vec![[f64::NEG_INFINITY; 3]; n];
        for k in 1..=steps {
            let t = k as f64 * dt;
            let loads = Loads {
                hand: self.hand,
                tension: self.tension,
                tip_force: e.force_at(t),
                objects: &[],
                friction: &[],
                dt,
                lag: self.lag,
            };
            state.step(self.finger, &loads)?;
            if t >= SPAN_FROM_S {
                for (j, th) in state.theta.iter().enumerate() {
                    for a in 0..3 {
                        lo[j][a] = lo[j][a].min(th[a]);
                        hi[j][a] = hi[j][a].max(th[a]);
                    }
                }
            }
        }
        Ok(lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| [0, 1, 2].map(|a| (h[a] - l[a]).max(0.0)))
            .collect())
    }
}

/// The excitation with these pulls, in the finger's axes `frame`.
pub fn excitation(
    seed: u64,
    duration: f64,
    frame: UnitQuaternion<f64>,
    bias_n: f64,
    lateral_n: f64,
) -> Excitation {
    let axial = AXIAL_SHARE * bias_n;
    Excitation::calibration(
        seed,
        Vector3::new(0.0, 0.0, -0.5 * bias_n),
        [axial, lateral_n, axial],
        duration,
    )
    .with_bias_swing(Vector3::new(0.0, 0.0, -bias_n), BIAS_CYCLES, BIAS_BACK)
    // The excitation's force axes: along the finger, across the pad (the
    // lateral pull, which follows the swing), along the pad's normal.
    .following([false, true, false])
    .in_frame(frame)
}

/// Sizes the string on `joint` of the rehearsed finger so that each axis of
/// the joint sweeps at least `target` (rad) over `duration` s, within the
/// limits (module doc).
pub fn plan(
    rehearsal: &Rehearsal,
    joint: usize,
    seed: u64,
    duration: f64,
    target: [f64; 3],
) -> Result<StringPlan, SimError> {
    let n = rehearsal.finger.links.len();
    if joint >= n {
        return Err(SimError::BadInput(format!(
            "joint {joint}: the finger has {n} joints"
        )));
    }
    let sane_target = target.iter().all(|t| t.is_finite() && *t > 0.0);
    if !(duration.is_finite() && duration > SPAN_FROM_S && sane_target) {
        return Err(SimError::BadInput(
            "the string needs a duration over 1 s and positive, finite target spans".into(),
        ));
    }
    let frame = rehearsal.frame();
    let rehearse = |pulls: [f64; 2]| -> Result<(Excitation, Vec<[f64; 3]>), SimError> {
        let e = excitation(seed, duration, frame, pulls[0], pulls[1]);
        let spans = rehearsal.spans(&e, duration)?;
        Ok((e, spans))
    };
    let plan_of = |excitation, pulls: [f64; 2], spans, limit| StringPlan {
        excitation,
        bias_n: pulls[0],
        lateral_n: pulls[1],
        target,
        spans,
        limit,
    };
    let mut pulls = [START_BIAS_N, START_LATERAL_N];
    // The best plan within the limits so far (the one whose worst axis
    // comes closest to its target), the last pulls within them, and the
    // gentlest pulls tried.
    let mut best: Option<(f64, StringPlan)> = None;
    let mut below: Option<[f64; 2]> = None;
    let mut gentlest = pulls;
    for round in 0..ROUNDS {
        gentlest = [gentlest[0].min(pulls[0]), gentlest[1].min(pulls[1])];
        let (e, spans) = match rehearse(pulls) {
            Ok(r) => r,
            // Pulls the simulated finger does not settle under (a solve
            // that fails at some pull): back off as from a ceiling.
            Err(_) if round > 0 => {
                let from = below.unwrap_or([0.5 * pulls[0], 0.5 * pulls[1]]);
                let next = [(pulls[0] * from[0]).sqrt(), (pulls[1] * from[1]).sqrt()];
                if let Some((_, plan)) = best.as_mut() {
                    plan.limit.get_or_insert(StringLimit::Force);
                }
                pulls = next;
                continue;
            }
            Err(e) => return Err(e),
        };
        let round = assess(&spans, joint, target, pulls);
        let plan = plan_of(e, pulls, spans[joint], round.limit);
        if round.within {
            below = Some(pulls);
            if round.settled {
                return Ok(plan);
            }
            let worst = (0..3)
                .map(|a| plan.spans[a] / target[a])
                .fold(f64::INFINITY, f64::min);
            if best.as_ref().is_none_or(|(w, _)| worst > *w) {
                best = Some((worst, plan));
            }
        }
        if round.next == pulls {
            break;
        }
        pulls = round.next;
    }
    let mut plan = match best {
        Some((_, plan)) => plan,
        // Not one round stayed within the ceilings: halve the gentlest
        // pulls tried until one does (or say which ceiling it passes).
        None => {
            let mut pulls = gentlest;
            let mut last = None;
            for _ in 0..6 {
                pulls = [0.5 * pulls[0], 0.5 * pulls[1]];
                let (e, spans) = rehearse(pulls)?;
                let round = assess(&spans, joint, target, pulls);
                let limit = round.limit.or(round
                    .over_at
                    .map(|(joint, axis)| StringLimit::Sweep { joint, axis }));
                let plan = plan_of(e, pulls, spans[joint], limit);
                let within = round.within;
                last = Some(plan);
                if within {
                    break;
                }
            }
            last.ok_or_else(|| SimError::BadInput("no rehearsal".into()))?
        }
    };
    if !plan.covers() && plan.limit.is_none() {
        plan.limit = Some(StringLimit::Rounds);
    }
    Ok(plan)
}

/// One rehearsal judged: the next pulls, whether every ceiling held,
/// whether the pulls may stay as they are, and what holds the string back.
struct Round {
    next: [f64; 2],
    within: bool,
    settled: bool,
    limit: Option<StringLimit>,
    /// The joint and axis furthest beyond its ceiling, if any is.
    over_at: Option<(usize, usize)>,
}

fn assess(spans: &[[f64; 3]], joint: usize, target: [f64; 3], pulls: [f64; 2]) -> Round {
    let s = spans[joint];
    let ceiling = |k: usize| if k == joint { SWEEP_MAX } else { OTHERS_MAX };
    let mut out = Round {
        next: pulls,
        within: true,
        settled: true,
        limit: None,
        over_at: None,
    };
    let mut worst_over = 1.0;
    // Per pull: how much further it should go for its axes of `joint`, and
    // how much further it may go before some axis it drives, of any joint
    // of the finger, passes its ceiling.
    for (pull, axes) in PULL_AXES.iter().enumerate() {
        let want = axes
            .iter()
            .map(|&a| {
                if s[a] > 1e-12 {
                    AIM * target[a] / s[a]
                } else {
                    f64::INFINITY
                }
            })
            .fold(0.0, f64::max);
        let (over, at) = spans
            .iter()
            .enumerate()
            .flat_map(|(k, sp)| {
                axes.iter()
                    .map(move |&a| (sp[a] / (ceiling(k) * target[a]), (k, a)))
            })
            .fold(
                (0.0, (joint, axes[0])),
                |acc, x| if x.0 > acc.0 { x } else { acc },
            );
        let room = if over > 0.0 {
            CEILING_AIM / over
        } else {
            f64::INFINITY
        };
        let force_room = PULL_MAX_N[pull] / pulls[pull];
        let step = want.min(room).min(force_room).clamp(0.25, 4.0);
        out.next[pull] = pulls[pull] * step;
        if over > 1.0 {
            out.within = false;
            if over > worst_over {
                worst_over = over;
                out.over_at = Some(at);
            }
        }
        let covered = axes.iter().all(|&a| s[a] >= target[a]);
        let bound = room.min(force_room) < want;
        out.settled &= if covered {
            want * OVERSHOOT >= 1.0 || bound
        } else {
            bound && (0.9..=1.1).contains(&step)
        };
        if !covered && bound && out.limit.is_none() {
            out.limit = Some(if room < force_room {
                StringLimit::Sweep {
                    joint: at.0,
                    axis: at.1,
                }
            } else {
                StringLimit::Force
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::model::HandModel;
    use crate::sim::hand::{SimConfig, SimHand};
    use crate::sim::scene::Scene;

    const TARGET_DEG: [f64; 3] = [20.0, 40.0, 7.0];
    const DURATION: f64 = 10.0;

    fn target() -> [f64; 3] {
        TARGET_DEG.map(f64::to_radians)
    }

    /// The built-in hand with every finger's base flexure scaled by `k`
    /// per axis (stiffer > 1).
    fn scaled(k: [f64; 3]) -> HandModel {
        let mut m = HandModel::default_sdm();
        for f in &mut m.fingers {
            for (a, ka) in k.iter().enumerate() {
                f.links[0].joint.stiffness[a][a] *= ka;
            }
        }
        m
    }

    /// The spans (max − min from 1 s on) of every joint of `finger` when the
    /// simulated hand (1 kHz, its own solver and lag) feels `e`, with
    /// whether each sample's flexion mean leaned toward the pad.
    fn swept(model: &HandModel, finger: usize, e: &Excitation) -> (Vec<[f64; 3]>, f64) {
        let scene = Scene {
            objects: Vec::new(),
            ..Scene::default_scene()
        };
        let mut sim = SimHand::new(model.clone(), scene, SimConfig::default());
        sim.set_excitation(finger, Some(e.clone()));
        let n = model.fingers[finger].links.len();
        let (mut lo, mut hi) = (vec![[f64::INFINITY; 3]; n], vec![[f64::NEG_INFINITY; 3]; n]);
        let mut flexion = 0.0;
        let steps = (DURATION * sim.rate_hz()) as usize;
        for _ in 0..steps {
            let s = sim.step().unwrap();
            if s.t < SPAN_FROM_S {
                continue;
            }
            let joints = &s.sim_truth.fingers[finger].joints;
            flexion += joints[0][1] / steps as f64;
            for (j, th) in joints.iter().enumerate() {
                for a in 0..3 {
                    lo[j][a] = lo[j][a].min(th[a]);
                    hi[j][a] = hi[j][a].max(th[a]);
                }
            }
        }
        let spans = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| [0, 1, 2].map(|a| h[a] - l[a]))
            .collect();
        (spans, flexion)
    }

    fn rehearsal(model: &HandModel, finger: usize) -> Rehearsal<'_> {
        Rehearsal {
            finger: &model.fingers[finger],
            hand: Isometry3::identity(),
            tension: 0.0,
            lag: SimConfig::default().lag,
        }
    }

    #[test]
    fn the_base_joint_sweeps_the_target_on_soft_and_stiff_fingers() {
        // A base flexure that twists more easily than it abducts (as the
        // paper's finger, whose 20° of twist came with 7° of abduction),
        // as is, 2× softer and 2.5× stiffer: the first round's pulls sweep
        // far too little or far too much, so only the sizing can cover the
        // target, and within the ceiling on every axis.
        for scale in [1.0, 0.5, 2.5] {
            let k = [0.38 * scale, scale, 1.6 * scale];
            let model = scaled(k);
            let plan = plan(&rehearsal(&model, 0), 0, 3, DURATION, target()).unwrap();
            assert_eq!(plan.limit, None, "{k:?}: {:?}", plan.spans);
            assert!(plan.covers(), "{k:?}: {:?}", plan.spans);
            // The simulated hand itself, at its own rate, sweeps what the
            // rehearsal promised: at least the target (5 % for the
            // rehearsal's coarser step), and no axis beyond the ceiling.
            let (spans, _) = swept(&model, 0, &plan.excitation);
            for a in 0..3 {
                let (got, want) = (spans[0][a], target()[a]);
                assert!(
                    got >= 0.95 * want && got <= 1.05 * SWEEP_MAX * want,
                    "{k:?} axis {a}: {:.2}° against {}°",
                    got.to_degrees(),
                    TARGET_DEG[a]
                );
            }
        }
    }

    #[test]
    fn twist_that_only_comes_with_too_much_abduction_is_held_back_and_said() {
        // The built-in finger: a pull across the pad abducts its base about
        // as far as it twists it, so 20° of twist would bring some 20° of
        // abduction, three times its target.
        let model = HandModel::default_sdm();
        let plan = plan(&rehearsal(&model, 0), 0, 4, DURATION, target()).unwrap();
        assert_eq!(plan.limit, Some(StringLimit::Sweep { joint: 0, axis: 2 }));
        assert!(!plan.covers());
        let (spans, _) = swept(&model, 0, &plan.excitation);
        let base = spans[0];
        assert!(base[2] <= 1.05 * SWEEP_MAX * target()[2], "{base:?}");
        assert!(base[2] >= 0.8 * SWEEP_MAX * target()[2], "{base:?}");
        assert!(base[0] < target()[0], "{base:?}");
        assert!(base[1] >= 0.95 * target()[1], "{base:?}");
    }

    #[test]
    fn the_pull_toward_the_pad_flexes_every_finger_toward_its_pad() {
        // Fingers 0 and 2 of the built-in hand face each other: the same
        // world pull would flex one and extend the other.
        let model = HandModel::default_sdm();
        for finger in [0, 2] {
            let plan = plan(&rehearsal(&model, finger), 0, 5, DURATION, target()).unwrap();
            let (spans, flexion) = swept(&model, finger, &plan.excitation);
            assert!(flexion > 0.1, "finger {finger}: mean flexion {flexion} rad");
            assert!(
                spans[0][1] >= 0.95 * target()[1],
                "finger {finger}: {spans:?}"
            );
        }
    }

    #[test]
    fn a_stiff_distal_joint_is_held_back_by_the_soft_base_and_says_so() {
        let model = HandModel::default_sdm();
        let plan = plan(&rehearsal(&model, 0), 1, 2, DURATION, target()).unwrap();
        assert!(!plan.covers());
        assert!(
            matches!(plan.limit, Some(StringLimit::Sweep { joint: 0, .. })),
            "{:?}",
            plan.limit
        );
        let (spans, _) = swept(&model, 0, &plan.excitation);
        for a in 0..3 {
            assert!(
                spans[0][a] <= 1.05 * OTHERS_MAX * target()[a],
                "base axis {a}: {:.1}°",
                spans[0][a].to_degrees()
            );
        }
        // Held back, but as far as the base allows: the base axis that
        // held it is swept close to its ceiling.
        let Some(StringLimit::Sweep { axis, .. }) = plan.limit else {
            unreachable!()
        };
        assert!(
            spans[0][axis] >= 0.8 * OTHERS_MAX * target()[axis],
            "base axis {axis}: {:.1}°",
            spans[0][axis].to_degrees()
        );
    }

    #[test]
    fn a_target_far_below_the_first_pulls_is_reached_from_above() {
        // A tenth of the usual spans on a paper-like base: the first
        // round's pulls sweep several times the ceiling, so the string must
        // back off. It flexes the finger far less then, and with little
        // flexion the tip's lever for twist is short: what held it back is
        // said, and every axis stays within its ceiling.
        let model = scaled([0.38, 1.0, 1.6]);
        let small = target().map(|t| 0.1 * t);
        let plan = plan(&rehearsal(&model, 0), 0, 6, DURATION, small).unwrap();
        assert!(plan.bias_n < START_BIAS_N && plan.lateral_n < START_LATERAL_N);
        let (spans, _) = swept(&model, 0, &plan.excitation);
        let base = spans[0];
        for a in 0..3 {
            assert!(
                base[a] <= 1.05 * SWEEP_MAX * small[a],
                "axis {a}: {:.3}° against {:.3}°",
                base[a].to_degrees(),
                small[a].to_degrees()
            );
        }
        assert!(base[1] >= 0.95 * small[1], "{base:?}");
        if let Some(StringLimit::Sweep { joint, axis }) = plan.limit {
            assert_eq!(joint, 0);
            assert!(base[axis] >= 0.8 * SWEEP_MAX * small[axis], "{base:?}");
        } else {
            assert_eq!(plan.limit, None);
            assert!(plan.covers());
        }
    }

    #[test]
    fn bad_requests_are_refused() {
        let model = HandModel::default_sdm();
        let r = rehearsal(&model, 0);
        assert!(plan(&r, 2, 1, DURATION, target()).is_err());
        assert!(plan(&r, 0, 1, 0.5, target()).is_err());
        assert!(plan(&r, 0, 1, DURATION, [0.1, f64::NAN, 0.1]).is_err());
        assert!(plan(&r, 0, 1, DURATION, [0.1, 0.0, 0.1]).is_err());
    }
}
