//! Recursive contact localisation: every sample of a held contact is a
//! reading, folded into a constant-size information form per face
//! hypothesis, so the point is known live and sharpens as the hand moves.
//!
//! # The model
//!
//! The contact is at a point c that is fixed in the world (on the object)
//! and lies on one face of link L. Every reading k (hand pose and measured
//! deflections θ_j) puts c, for that face, on:
//!
//! 1. **the face plane** (eq. 6–7): `n_k · c = n_k · x_k`, n_k and x_k the
//!    face's normal and a point of it, through the forward kinematics;
//! 2. **a torque plane through each joint pivot** j ≤ L: the joint holds
//!    `τ_j = R_j K_j θ_j = (c − p_j) × F` (eq. 8), which is perpendicular to
//!    the lever, so `τ_j · c = τ_j · p_j`. With two joints the two planes
//!    meet in the force's line of action; the face plane cuts that line at
//!    the contact, so one reading can already fix a distal contact. With one
//!    joint, c is fixed to a line on the face, and the hand's motion turns
//!    the face plane about it;
//! 3. **the consistency of one force** across the joints (no c): for two
//!    joints `τ_{j−1} − τ_j = (p_j − p_{j−1}) × F`, so
//!    `(τ_{j−1} − τ_j) · (p_j − p_{j−1}) = 0`; with the two torque planes
//!    these are exactly the three conditions for one force F at c to give
//!    both measured torques. Joints distal to L must be undeflected.
//!
//! Why the world frame: the world point is what stays fixed while the hand
//! rocks about the contact, and the face plane holds wherever on the face
//! the contact is, so a pad rolling over a rounded object (the contact
//! moving on the pad) keeps every row true. Solving in the link frame would
//! need the point fixed on the finger as well, which rolling breaks. A
//! contact that slides over the object moves c itself; the forgetting below
//! follows it.
//!
//! Every row is linear in c, so readings add: the normal equations of all
//! rows so far are a 3×3 matrix, a 3-vector and a scalar, whatever their
//! number, each update costs the same, and each step multiplies the old
//! sums by λ (exponential forgetting, memory 1/(1 − λ) readings). Nothing
//! is kept of a contact after it ends ([`LiveLocalizer::reset`]).
//!
//! # A contact that rolls
//!
//! A pad rocked on a rounded object rolls on it: the contact moves over
//! the object by about its radius times the rocking angle (0.5–1 mm for a
//! knob of 6 mm at ±5°), so no single world point satisfies every reading.
//! On a sphere of centre o and radius ρ the contact of reading k is
//! `o − ρ n_k` (n_k the face's outward normal), and every row stays linear
//! in (o, ρ) (see [`super::constraints`]). Each hypothesis therefore keeps
//! a second information form with ρ as a fourth unknown. The tests and the
//! choice among hypotheses use the fixed point, as above; the reported
//! point is the rolling contact of the latest reading where the readings
//! show the rolling — where it lowers the weighted residual by more than
//! [`ROLLING_EVIDENCE`] — and the fixed point otherwise. The face rows
//! say little of ρ (they are tangent planes of the sphere, a
//! second-order effect); the torque planes, which pass through the moving
//! contact, show it.
//!
//! Rolling that the readings do not show beyond doubt is not excluded by
//! them either: a rocking of a few degrees on a small knob moves the
//! contact by a few tenths of a millimetre, as much as the error of the
//! point after a second of readings, while lowering the residual by less
//! than the evidence asks. So where the fixed point is reported, its
//! radius is `√(r² + |c_roll − c|²)`: it reaches the rolling contact of the
//! latest reading as well. In the simulator (distal pad, presses on knobs
//! of 3–8 mm, three seeds) this and the rolling form's noise correction
//! (see [`super::information`]) took the share of errors within twice the
//! radius from 34–52 % to 72–92 %.
//!
//! # Noise and the uncertainty
//!
//! The rows are weighted by their noise, derived from the deflections':
//! an error δθ_i of joint i (rad, in its rest frame) turns every link from
//! i on by the world rotation `ω_i = R_i J_l(θ_i) δθ_i` about p_i, which
//! moves a carried plane (a, d) by `δa = ω × a`, `δd = ω · (a × p_i)`, and
//! changes the measured torque by `R_i K_i δθ_i`. Each reading's rows are
//! whitened by the covariance this gives at the current estimate (generalised
//! least squares); the weight point itself is uncertain by `surface_noise`
//! (the pad is soft, its box an idealisation).
//!
//! Each joint's noise has a white part (new every reading) and a
//! systematic part (the same through a contact: a calibration error, which
//! does not average out). The systematic errors are unknowns beside the
//! point, with their variance as a prior (a random effect): a row direction
//! that a calibration error could shift in every reading alike — the torque
//! planes under a bias of the stiff abduction axis, say — carries no more
//! than that error allows, and the point's covariance includes it. Its
//! square-rooted trace, the RMS of the point's 3-D error, is the 1-σ radius
//! reported (with forgetting, the sandwich form; see
//! [`super::information`]). A 3-D Gaussian error lies within twice that
//! radius with probability 95.4 % (all of it along one axis) to 99.3 %
//! (isotropic).
//!
//! A joint read by fewer sensors than it has axes (two hall sensors, three
//! axes) has a third, blind combination of its axes: a change of the
//! deflection along it is read as none, so part of the calibration error
//! follows the motion. It is neither constant over the contact nor white,
//! so it is not estimated: the point's covariance carries an error of each
//! joint proportional to its deflection's excursion from its mean over the
//! contact, along that combination ([`JointNoise::blind`], see
//! [`super::information`]). In the simulator it took the distal pads'
//! share of errors within twice the radius from 81–86 % to 98–100 % on the
//! two seeds that missed.
//!
//! The face normal of a noisy reading is itself noisy, and least squares
//! with noisy regressors is biased toward the pivots by about
//! `(σ_θ / rocking angle)²` of the lever; the expected noise terms of the
//! normal equations are subtracted (the errors-in-variables correction).
//!
//! # Tests of a hypothesis
//!
//! A hypothesis is **determined** once at least `min_readings` readings are
//! in and the radius is at most `max_uncertainty` (an ill-conditioned
//! information matrix — the hand has not moved — has a large or no radius).
//! It is **consistent** when, as in algorithm 4.1.1, the point lies within
//! the face in the current reading (extent, with the tolerance plus twice the
//! radius), the force there (the fits of [`super::energy`] averaged in the
//! link frame, any multiple of an unobservable axis added) presses into the
//! face within its friction cone (μ = `max_friction`) or outside it by less
//! than its errors allow (below), and
//! the weighted residual of all rows (the force consistency, or
//! "minimum-energy", test in its least-squares form: χ²-distributed under
//! the noise model) is at most κ² (`residual_tolerance`) times its 99.98th
//! percentile. Of the consistent hypotheses the one with the least RMS
//! residual in noise units is the answer, a pad before any other face and
//! the pad of the loaded link before another pad.
//!
//! Why the pads first: under a load in the finger's plane of flexion (a
//! press along the pad normal), the two flexion torques fix the force's line
//! of action only to that plane, and a few degrees of rocking leave the
//! plane of an adjacent face (the tip's end face, say) tangent to a sphere
//! about the contact — consistent to second order in the rocking angle. The
//! same readings are then also explained by a contact on the edge that face
//! shares with the pad, with a different force. The model names the pad as
//! the face that is meant to touch; where both explain the readings, the
//! pad is reported. A press on another face is still found: the pad then
//! fails the friction cone (the force lies along it).
//!
//! The friction test allows for the force's own error. A calibration
//! error of a fraction of a degree turns the torque a stiff joint reads,
//! and with it the fitted force: in the simulator a press whose true force
//! lay on the edge of the cone (the pad slipping on the knob as the hand
//! rocked) was fitted leaning 2.6 : 1, and the pad lost to the link's end
//! face 56 mm away. So a mean force outside the cone is first corrected
//! for the calibration errors the readings estimate with the point
//! ([`Information::biases`]), and rejected only where its excess
//! `|F_t| − μ F_n` (least over the unobservable axis, [`cone_violation`])
//! is more than `friction_sigmas` (2) standard deviations: those of the
//! estimated errors, of the calibrations' varying share and of the white
//! noise averaged over the readings, carried to the excess to first order
//! ([`super::energy::force_gains`], at the latest reading's maps; the
//! blind term, the point's own error and the correlation of the estimated
//! errors with the white noise are left out). A pad that passes only so
//! ([`Hypothesis::friction_within_errors`]) did not tell itself from the
//! other faces that pass: the reported radius then reaches halfway to the
//! farthest of them, as for two pads. The allowance rests on the
//! calibration's measured error, one standard deviation per axis for its
//! whole range, and a hard press where the calibration errs most can turn
//! the force further (in the simulator the base's abduction read 5° off,
//! four times its measured RMS, and a pad 0.5 mm from the truth needed a
//! friction of 2.4 and lost to a side face 11.5 mm away). So where a face
//! that is not a pad answers and a pad failed the friction test alone with
//! a smaller residual, by a force that still presses into it and leans no
//! more than [`FRICTION_ONLY_RIVAL`] × μ, the radius reaches halfway to
//! that pad's point too.
//!
//! Which pad: a contact on link L loads joint L and leaves every joint
//! beyond it unloaded. Within the calibration's error and the pad's
//! softness, two pads can explain the same rocking motion: a press on the
//! proximal pad by a point on the distal pad whose force's line of action
//! passes through the distal pivot, and a press on the distal pad by a
//! point on the proximal pad with the distal joint's load taken for
//! calibration error (in the simulator both happened, the points 6–7 mm
//! apart, the wrong one with the smaller residual). So where both explain
//! the readings, the pad of the most distal loaded joint is reported: the
//! distal pad when the distal joint is loaded, the proximal pad when it is
//! not. A joint is loaded ([`LOAD_SIGNIFICANCE`]) when its mean load stands
//! out of its calibration's error, or when its load varies over the
//! readings more than the noise model lets an unloaded joint's deflection
//! vary. The mean alone missed a press near the distal pivot: its lever of
//! a few millimetres left the distal load within the calibration's error,
//! and the proximal pad was reported 6 mm off (one distal press in five in
//! the simulator); the rocking still swings the force, and with it the
//! distal torque, by several times the joint's white noise. The choice can
//! still be wrong, so the reported radius then also reaches halfway to the
//! other pad's point: twice the radius covers it.
//!
//! Units: m, rad, N. Positions in world; internally relative to the first
//! reading's last pivot. Pure: no I/O, no clock.

use nalgebra::Vector3;

use super::constraints::{MAX_LINKS, ReadingFrame, rows};
use super::energy::{PointForce, force_gains, point_force};
use super::information::{BIASES, Information, Solution, Weighting};
use super::intersect::point_violation;
use super::prepared::FaceGeom;
use super::{DEFAULT_EXTENT_TOLERANCE, LocalizeError, Reading};
use crate::estimation::kinematics::forward;
use crate::estimation::model::{FaceRef, Finger};

pub use super::information::JointNoise;

/// A world point (m) and its 1σ (m) at which a hypothesis's rows are
/// whitened.
pub(super) type WeightPoint = (Vector3<f64>, f64);

/// 5 mm: a point less certain than this is not reported (the tip or a
/// job's point stays). A tenth of the pads' length.
pub const DEFAULT_MAX_UNCERTAINTY: f64 = 0.005;

/// 1.5: the weighted residual may exceed the 99.98th percentile of its
/// distribution under the noise model by at most 1.5² — the noise may be
/// underestimated by half (pad softness, calibration misfit that varies over
/// the motion) before a hypothesis is rejected.
pub const DEFAULT_RESIDUAL_TOLERANCE: f64 = 1.5;

/// 0.1 mm of face-plane noise beyond the deflections': the soft pad and the
/// box model of the link.
pub const DEFAULT_SURFACE_NOISE: f64 = 1e-4;

/// Readings before a point may be reported (10 ms at 1 kHz).
pub const DEFAULT_MIN_READINGS: usize = 10;

/// μ = 1: a rubber pad on common objects grips with μ of about 0.3–1; a
/// force needing more friction than that to stay put is not a contact on
/// that face.
pub const DEFAULT_MAX_FRICTION: f64 = 1.0;

/// 3: where a face that is not a pad answers, a pad that failed the
/// friction test alone, by a force needing at most this multiple of
/// `max_friction` (leaning at most 72° from its normal with μ = 1), and
/// that fitted the readings better, is a rival the radius reaches (in the
/// simulator a press at the edge of the calibrated range turned a pad's
/// force to 2.1–2.6 : 1). A press on another face puts the force along the
/// pad or pulling off it, far beyond.
pub const FRICTION_ONLY_RIVAL: f64 = 3.0;

/// 2: a force outside the friction cone by less than twice the standard
/// deviation of its excess (from the calibration's error and the white
/// noise, see [`cone_violation`]) may still be inside it.
pub const DEFAULT_FRICTION_SIGMAS: f64 = 2.0;

fn default_friction_sigmas() -> f64 {
    DEFAULT_FRICTION_SIGMAS
}

/// A quarter: a calibration's error is a smooth function of the deflection,
/// and a held contact sweeps a few degrees of it, so part of it changes
/// from reading to reading.
pub const DEFAULT_VARYING_SHARE: f64 = 0.25;

/// Tunables of the recursive localiser.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LiveOptions {
    /// λ in (0, 1]: the weight of the past after each reading (1: no
    /// forgetting).
    pub forgetting: f64,
    /// Largest 1-σ radius of a reported point, m.
    pub max_uncertainty: f64,
    /// κ: the weighted residual may be at most κ² times its 99.98th
    /// percentile under the noise model.
    pub residual_tolerance: f64,
    /// Extent test tolerance, m (added to twice the radius).
    pub extent_tolerance: f64,
    /// Face-plane noise beyond the deflections', m.
    pub surface_noise: f64,
    pub min_readings: usize,
    /// μ: the force must lie within the friction cone `|F_t| ≤ μ F_n` of
    /// the face (pressing into it).
    pub max_friction: f64,
    /// How many standard deviations of its own error a force may lie
    /// outside the friction cone and still pass (0: the fitted force is
    /// taken as exact, neither corrected for the estimated calibration
    /// errors nor allowed any error).
    #[serde(default = "default_friction_sigmas")]
    pub friction_sigmas: f64,
    /// The share of the systematic deflection error taken to vary from
    /// reading to reading (weighted like white noise).
    pub varying_share: f64,
    /// The 1σ of the prior on the radius of the object the contact rolls on,
    /// m; 0: the contact is a point fixed in the world.
    #[serde(default = "default_rolling_sd")]
    pub rolling_sd: f64,
}

fn default_rolling_sd() -> f64 {
    DEFAULT_ROLLING_SD
}

/// 1 m: no preference among the radii of the objects a finger touches; the
/// prior only keeps the information regular while the motion has not yet
/// shown the radius (the rolling contact is reported only once it has, see
/// [`ROLLING_EVIDENCE`]). A tighter prior would bias an exact answer.
pub const DEFAULT_ROLLING_SD: f64 = 1.0;

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            forgetting: 1.0,
            max_uncertainty: DEFAULT_MAX_UNCERTAINTY,
            residual_tolerance: DEFAULT_RESIDUAL_TOLERANCE,
            extent_tolerance: DEFAULT_EXTENT_TOLERANCE,
            surface_noise: DEFAULT_SURFACE_NOISE,
            min_readings: DEFAULT_MIN_READINGS,
            max_friction: DEFAULT_MAX_FRICTION,
            friction_sigmas: DEFAULT_FRICTION_SIGMAS,
            varying_share: DEFAULT_VARYING_SHARE,
            rolling_sd: DEFAULT_ROLLING_SD,
        }
    }
}

impl LiveOptions {
    /// λ for a memory (time constant) of `memory_s` at `rate_hz` readings
    /// per second: `exp(−1 / (rate · memory))`; infinite memory gives 1.
    pub fn forgetting_for(memory_s: f64, rate_hz: f64) -> f64 {
        if memory_s.is_finite() && memory_s > 0.0 && rate_hz > 0.0 {
            (-1.0 / (rate_hz * memory_s)).exp()
        } else {
            1.0
        }
    }

    fn validate(&self) -> Result<(), LocalizeError> {
        let bad = |name, value, expected| {
            Err(LocalizeError::InvalidOption {
                name,
                value,
                expected,
            })
        };
        if !(self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return bad("forgetting", self.forgetting, "in (0, 1]");
        }
        for (name, v) in [
            ("max_friction", self.max_friction),
            ("friction_sigmas", self.friction_sigmas),
            ("varying_share", self.varying_share),
            ("max_uncertainty", self.max_uncertainty),
            ("residual_tolerance", self.residual_tolerance),
            ("extent_tolerance", self.extent_tolerance),
            ("surface_noise", self.surface_noise),
            ("rolling_sd", self.rolling_sd),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "finite and ≥ 0");
            }
        }
        Ok(())
    }
}

/// What failed for a hypothesis (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Verdict {
    /// Not determined: the radius (m) if the point is solvable at all.
    pub undetermined: Option<Option<f64>>,
    /// The point is outside the face rectangle by this much, m.
    pub outside: Option<f64>,
    /// The point is this far off the face plane, m.
    pub off_plane: Option<f64>,
    /// No force explaining the deflections (their forgetting-weighted mean,
    /// link frame) lies within the face's friction cone, by more than its
    /// errors allow (weighed only where the other tests pass): the tested
    /// force's tangential-to-normal ratio (infinite when it pulls).
    pub friction: Option<f64>,
    /// No force can act at the point (it lies on the pivots).
    pub no_lever: bool,
    /// The residual is too large: its ratio to its bound (κ² × the
    /// 99.98th percentile), > 1.
    pub residual: Option<f64>,
}

impl Verdict {
    pub fn consistent(&self) -> bool {
        *self == Verdict::default()
    }
}

/// The force fit at a point in one reading (what
/// [`crate::estimation::force::estimate_force`] gives).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceFit {
    /// World, N.
    pub force: Vector3<f64>,
    /// The unobservable axis (world), if any.
    pub unobservable: Option<Vector3<f64>>,
    /// Angle-space residual over all joints, rad.
    pub residual: f64,
}

impl From<PointForce> for ForceFit {
    fn from(p: PointForce) -> ForceFit {
        ForceFit {
            force: p.force,
            unobservable: p.unobservable,
            residual: p.residual,
        }
    }
}

/// One face hypothesis after the latest reading.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hypothesis {
    pub face: FaceRef,
    /// The least-squares point, world, m (`None` while not solvable).
    pub point: Option<Vector3<f64>>,
    /// 1-σ radius, m; for a consistent hypothesis where the contact may
    /// roll unseen, it reaches the rolling contact too (see the module doc).
    pub uncertainty: Option<f64>,
    /// RMS residual of all rows in units of their noise.
    pub residual: Option<f64>,
    /// RMS distance of the point from the face planes, m.
    pub geometric_residual: f64,
    /// The force fit at the point in the latest reading (determined only).
    pub force: Option<ForceFit>,
    pub verdict: Verdict,
    /// Where the readings say the contact rolls (see [`ROLLING_EVIDENCE`]):
    /// the contact of the latest reading, world, m, and its 1-σ radius.
    #[serde(default)]
    pub rolling: Option<(Vector3<f64>, f64)>,
    /// The mean force needs more friction than μ, but by less than its
    /// errors allow (`friction_sigmas`): the friction test could not
    /// tell this face from another (determined only).
    #[serde(default)]
    pub friction_within_errors: bool,
}

impl Hypothesis {
    pub fn determined(&self) -> bool {
        self.verdict.undetermined.is_none()
    }

    pub fn consistent(&self) -> bool {
        self.verdict.consistent()
    }
}

/// The reported point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LiveFix {
    pub face: FaceRef,
    /// World, m.
    pub point: Vector3<f64>,
    /// 1-σ radius, m.
    pub uncertainty: f64,
    pub residual: f64,
}

/// The state after a reading.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LiveStatus {
    /// Readings since the last reset.
    pub readings: usize,
    pub best: Option<LiveFix>,
    /// Hypotheses that are determined.
    pub determined: usize,
    /// Hypotheses that are determined and consistent.
    pub consistent: usize,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Track {
    geom: FaceGeom,
    /// Links of the finger.
    links: usize,
    /// The face's centre, link frame, and the largest distance of a point
    /// of the face from it, m.
    centre: Vector3<f64>,
    half_diagonal: f64,
    /// The rows of a point fixed in the world, which decide the tests.
    info: Information,
    /// The same rows with the contact rolling on a curved object.
    rolling: Information,
    /// Where the rows are whitened (relative): the last determined point,
    /// and its radius.
    weight_at: Option<WeightPoint>,
    /// Forgetting-weighted Σ F and Σ u (unobservable axis, sign-aligned),
    /// link frame, and Σ 1, while determined.
    force_sum: Vector3<f64>,
    axis_sum: Vector3<f64>,
    force_weight: f64,
    /// Σ λ^2k of the same readings: the mean's white variance is
    /// `σ² Σλ^2k / (Σλ^k)²` (0 in a state saved before it: then 1/Σλ^k).
    #[serde(default)]
    force_weight2: f64,
    report: Hypothesis,
}

/// The recursive localiser of one finger (one contact at a time).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct LiveLocalizer {
    tracks: Vec<Track>,
    /// The links' pad faces (preferred among consistent hypotheses).
    pads: Vec<FaceRef>,
    origin: Option<Vector3<f64>>,
    readings: usize,
    opts: LiveOptions,
    /// Forgetting-weighted Σ of each joint's load (the contact's share of
    /// its deflection), Σ of its square (per axis), Σ 1 and Σ 1².
    #[serde(default)]
    load_sum: Vec<Vector3<f64>>,
    #[serde(default)]
    load_sq: Vec<Vector3<f64>>,
    #[serde(default)]
    load_weight: f64,
    #[serde(default)]
    load_weight2: f64,
    /// Per joint, whether its load stands out of its noise, by its mean or
    /// by its variation (see [`LOAD_SIGNIFICANCE`]).
    #[serde(default)]
    loaded: Vec<bool>,
}

/// How much smaller (in noise units squared) the weighted residual of a
/// rolling contact must be than that of a fixed point before the rolling
/// contact is reported: 10.83, the 99.9th percentile of χ² with one degree
/// of freedom (the radius is one more unknown).
pub const ROLLING_EVIDENCE: f64 = 10.83;

/// A joint is loaded when the Mahalanobis norm of its mean load, under its
/// systematic error plus its white noise averaged over the readings, is at
/// least this (3σ), or when its load varies over the readings by this many
/// standard deviations more than the noise model lets an unloaded joint's
/// deflection vary (with the noise allowed to be κ² = `residual_tolerance²`
/// larger, as in the residual test).
pub const LOAD_SIGNIFICANCE: f64 = 3.0;

impl LiveLocalizer {
    /// A localiser over `faces` (every face of every link by default).
    pub fn new(
        finger: &Finger,
        faces: Option<&[FaceRef]>,
        opts: LiveOptions,
    ) -> Result<LiveLocalizer, LocalizeError> {
        opts.validate()?;
        if finger.links.len() > MAX_LINKS {
            return Err(LocalizeError::TooManyLinks {
                links: finger.links.len(),
                max: MAX_LINKS,
            });
        }
        let faces = super::resolve_faces(finger, faces)?;
        let tracks = faces
            .iter()
            .map(|&face| {
                let geom = FaceGeom::new(finger, face);
                let geometry = &finger.links[face.link].geometry;
                let (_, centre) = geometry.face_plane(face.face);
                let half_diagonal = geometry
                    .face_extent(face.face)
                    .iter()
                    .map(|(_, lo, hi)| (0.5 * (hi - lo)).powi(2))
                    .sum::<f64>()
                    .sqrt();
                Track {
                    geom,
                    links: finger.links.len(),
                    centre,
                    half_diagonal,
                    info: Information::new(finger.links.len(), 0.0),
                    rolling: Information::new(finger.links.len(), opts.rolling_sd),
                    weight_at: None,
                    force_sum: Vector3::zeros(),
                    axis_sum: Vector3::zeros(),
                    force_weight: 0.0,
                    force_weight2: 0.0,
                    report: Hypothesis {
                        face,
                        point: None,
                        uncertainty: None,
                        residual: None,
                        geometric_residual: 0.0,
                        force: None,
                        verdict: Verdict {
                            undetermined: Some(None),
                            ..Verdict::default()
                        },
                        rolling: None,
                        friction_within_errors: false,
                    },
                }
            })
            .collect();
        let n = finger.links.len();
        Ok(LiveLocalizer {
            tracks,
            pads: pads(finger),
            origin: None,
            readings: 0,
            opts,
            load_sum: vec![Vector3::zeros(); n],
            load_sq: vec![Vector3::zeros(); n],
            load_weight: 0.0,
            load_weight2: 0.0,
            loaded: vec![false; n],
        })
    }

    pub fn options(&self) -> &LiveOptions {
        &self.opts
    }

    /// Forgets everything (the contact ended).
    pub fn reset(&mut self) {
        self.origin = None;
        self.readings = 0;
        self.load_sum.iter_mut().for_each(|v| *v = Vector3::zeros());
        self.load_sq.iter_mut().for_each(|v| *v = Vector3::zeros());
        self.load_weight = 0.0;
        self.load_weight2 = 0.0;
        self.loaded.iter_mut().for_each(|l| *l = false);
        for t in &mut self.tracks {
            t.info = Information::new(t.links, 0.0);
            t.rolling = Information::new(t.links, self.opts.rolling_sd);
            t.report.rolling = None;
            t.weight_at = None;
            t.force_sum = Vector3::zeros();
            t.axis_sum = Vector3::zeros();
            t.force_weight = 0.0;
            t.force_weight2 = 0.0;
            t.report.point = None;
            t.report.uncertainty = None;
            t.report.residual = None;
            t.report.geometric_residual = 0.0;
            t.report.force = None;
            t.report.friction_within_errors = false;
            t.report.verdict = Verdict {
                undetermined: Some(None),
                ..Verdict::default()
            };
        }
    }

    /// Readings since the last reset.
    pub fn readings(&self) -> usize {
        self.readings
    }

    /// Every hypothesis as of the latest reading.
    pub fn hypotheses(&self) -> impl Iterator<Item = &Hypothesis> {
        self.tracks.iter().map(|t| &t.report)
    }

    /// Per joint, whether its load stands out of its noise (see
    /// [`LOAD_SIGNIFICANCE`]): which pad is preferred.
    pub fn loaded(&self) -> &[bool] {
        &self.loaded
    }

    /// The reference origin of this contact (world), once a reading is in.
    pub fn origin(&self) -> Option<Vector3<f64>> {
        self.origin
    }

    /// Takes one reading; `noise` has one entry per joint. A reading whose
    /// joint count does not match the finger, or that is not finite, is
    /// ignored.
    pub fn update(
        &mut self,
        finger: &Finger,
        reading: &Reading,
        noise: &[JointNoise],
    ) -> LiveStatus {
        self.update_weighted(finger, reading, noise, None)
    }

    /// [`LiveLocalizer::update`] with the rows of hypothesis i whitened at
    /// `weights[i]` (world point and its 1σ, m) where given, instead of at
    /// its running estimate.
    pub(super) fn update_weighted(
        &mut self,
        finger: &Finger,
        reading: &Reading,
        noise: &[JointNoise],
        weights: Option<&[Option<WeightPoint>]>,
    ) -> LiveStatus {
        let n = finger.links.len();
        if reading.joints.len() != n || noise.len() < n {
            return self.status();
        }
        let Ok(pose) = forward(finger, &reading.hand, &reading.joints) else {
            return self.status();
        };
        let origin = *self.origin.get_or_insert_with(|| pose.pivot(n - 1));
        let load = reading.load();
        let Some(frame) = ReadingFrame::new(finger, &pose, &load, &origin) else {
            return self.status();
        };
        self.readings += 1;
        let opts = self.opts;
        let readings = self.readings;
        self.weigh_load(&load, noise);
        for (i, t) in self.tracks.iter_mut().enumerate() {
            let fixed = weights
                .and_then(|w| w.get(i).copied().flatten())
                .map(|(x, sd)| (x - origin, sd));
            t.update(&frame, noise, &load, &opts, readings, fixed);
            t.report.point = t.report.point.map(|p| p + origin);
            t.report.rolling = t.report.rolling.map(|(p, r)| (p + origin, r));
        }
        self.status()
    }

    /// Folds one reading's load into the per-joint means and spreads and
    /// decides which joints are loaded.
    ///
    /// Two signs of a load, either enough: its mean stands out of the
    /// joint's systematic error (a calibration bias could fake a constant
    /// load up to that size), or it varies from reading to reading more
    /// than the noise model lets any deflection vary (white noise plus the
    /// varying share of the calibration error: the weights the localiser
    /// gives the rows that say an unloaded joint is undeflected). The second
    /// catches a press close to a joint's pivot, whose small lever leaves the
    /// mean load within the calibration's error, while the hand's motion
    /// still turns the force and so the torque.
    fn weigh_load(&mut self, load: &[Vector3<f64>], noise: &[JointNoise]) {
        let lambda = self.opts.forgetting;
        let share = self.opts.varying_share;
        let tolerance = self.opts.residual_tolerance.powi(2).max(1.0);
        if self.load_sum.len() != load.len() || self.load_sq.len() != load.len() {
            self.load_sum = vec![Vector3::zeros(); load.len()];
            self.load_sq = vec![Vector3::zeros(); load.len()];
            self.loaded = vec![false; load.len()];
            self.load_weight = 0.0;
            self.load_weight2 = 0.0;
        }
        self.load_weight = self.load_weight * lambda + 1.0;
        self.load_weight2 = self.load_weight2 * lambda * lambda + 1.0;
        let w = self.load_weight;
        // Effective readings under forgetting: (Σ λ^k)² / Σ λ^2k.
        let n_eff = w * w / self.load_weight2;
        for (j, l) in load.iter().enumerate() {
            let sum = self.load_sum[j] * lambda + l;
            let sq = self.load_sq[j] * lambda + l.component_mul(l);
            self.load_sum[j] = sum;
            self.load_sq[j] = sq;
            let Some(n) = noise.get(j) else {
                self.loaded[j] = true;
                continue;
            };
            let mean = sum / w;
            let (mut m2, mut spread, mut axes) = (0.0, 0.0, 0.0);
            for k in 0..3 {
                let var = n.white[k].powi(2) / n_eff + n.systematic[k].powi(2);
                m2 += if var > 0.0 {
                    mean[k].powi(2) / var
                } else if mean[k] != 0.0 {
                    f64::INFINITY
                } else {
                    0.0
                };
                let allowed = n.white[k].powi(2) + (share * n.systematic[k]).powi(2);
                let seen = (sq[k] / w - mean[k].powi(2)).max(0.0);
                if allowed > 0.0 {
                    spread += seen / allowed;
                    axes += 1.0;
                } else if seen > 0.0 {
                    spread = f64::INFINITY;
                }
            }
            // Σ over the axes of the spread in units of its allowance: at
            // most `axes` on average for an unloaded joint, with a standard
            // deviation of `axes · √(2 / (axes (n − 1)))` (χ²). The white
            // noise is metered from sample to sample and misses slow drift,
            // so the allowance may be low by as much as the residual test
            // lets the noise be (κ², `tolerance`), and the spread must exceed
            // that too.
            let varies = n_eff > 2.0
                && if axes > 0.0 {
                    spread
                        > tolerance
                            * axes
                            * (1.0 + LOAD_SIGNIFICANCE * (2.0 / (axes * (n_eff - 1.0))).sqrt())
                } else {
                    spread > 0.0
                };
            self.loaded[j] = m2 >= LOAD_SIGNIFICANCE * LOAD_SIGNIFICANCE || varies;
        }
    }

    fn status(&self) -> LiveStatus {
        let mut best: Option<&Hypothesis> = None;
        // Pads first; of the pads, the one of the most distal loaded joint's
        // link first (the proximal pad when no joint stands out); then the
        // least residual.
        let loaded = self.loaded.iter().rposition(|&l| l).unwrap_or(0);
        let key = |h: &Hypothesis| {
            let pad = self.pads.contains(&h.face);
            (
                u8::from(!pad),
                if pad { h.face.link.abs_diff(loaded) } else { 0 },
                h.residual,
            )
        };
        let (mut determined, mut consistent) = (0, 0);
        for h in self.hypotheses() {
            if !h.determined() {
                continue;
            }
            determined += 1;
            if !h.consistent() {
                continue;
            }
            consistent += 1;
            if best.is_none_or(|b| key(h) < key(b)) {
                best = Some(h);
            }
        }
        // Another consistent pad explains the readings too (or any other
        // consistent face, where the friction test passed the answer only
        // within the force's errors): the point is one of (at least) two,
        // so its radius reaches halfway to the farthest other one (twice the
        // radius covers it).
        // A face that is not a pad, where a pad fitted the readings better
        // and failed the friction test alone, is no better told from that
        // pad: the friction test rests on the fitted force, which a
        // calibration's error at the deflection of a hard press can turn
        // further than its measured error allows, the geometry does not.
        // The pad's force must still press into it, and lean no further
        // than a turn by such an error can take it: a press on another face
        // puts the force along the pad (or pulling off it), far beyond.
        let friction_only = |h: &Hypothesis| {
            h.verdict
                .friction
                .is_some_and(|r| r.is_finite() && r <= FRICTION_ONLY_RIVAL * self.opts.max_friction)
                && Verdict {
                    friction: None,
                    ..h.verdict
                }
                .consistent()
        };
        let rival = |p: &Vector3<f64>, best: &Hypothesis| {
            let off_pad = !self.pads.contains(&best.face);
            self.hypotheses()
                .filter(|h| {
                    h.face != best.face
                        && ((h.consistent()
                            && (best.friction_within_errors || self.pads.contains(&h.face)))
                            || (off_pad
                                && self.pads.contains(&h.face)
                                && friction_only(h)
                                && matches!((h.residual, best.residual),
                                    (Some(a), Some(b)) if a < b)))
                })
                .filter_map(|h| h.point.map(|q| (q - p).norm()))
                .fold(0.0, f64::max)
        };
        LiveStatus {
            readings: self.readings,
            best: best.and_then(|h| {
                // The contact as it rolls, where the readings show it.
                let (point, radius) = match h.rolling {
                    Some(r) => r,
                    None => (h.point?, h.uncertainty?),
                };
                let uncertainty = radius.hypot(0.5 * rival(&point, h));
                Some(LiveFix {
                    face: h.face,
                    point,
                    uncertainty,
                    residual: h.residual?,
                })
            }),
            determined,
            consistent,
        }
    }
}

/// The pad of every link.
pub(super) fn pads(finger: &Finger) -> Vec<FaceRef> {
    finger
        .links
        .iter()
        .enumerate()
        .map(|(link, l)| FaceRef { link, face: l.pad })
        .collect()
}

impl Track {
    /// One reading: rows, solve, tests. `report.point` is left relative.
    fn update(
        &mut self,
        frame: &ReadingFrame,
        noise: &[JointNoise],
        theta: &[Vector3<f64>],
        opts: &LiveOptions,
        readings: usize,
        fixed: Option<WeightPoint>,
    ) {
        let link = self.geom.face.link;
        let lf = &frame.prepared.links[link];
        let (at, at_sd) = fixed
            .or(self.weight_at)
            .unwrap_or_else(|| (lf.rot * self.centre + lf.origin, self.half_diagonal));
        self.info.forget(opts.forgetting);
        self.rolling.forget(opts.forgetting);
        self.force_sum *= opts.forgetting;
        self.axis_sum *= opts.forgetting;
        self.force_weight *= opts.forgetting;
        self.force_weight2 *= opts.forgetting * opts.forgetting;
        let rows = rows(frame, &self.geom);
        let weighting = Weighting {
            surface: opts.surface_noise,
            at_sd,
            varying_share: opts.varying_share,
        };
        let face_sd = self
            .info
            .add(&rows, &at, noise, theta, &weighting)
            .unwrap_or(0.0);
        let normal = lf.rot * self.geom.normal;
        let report = &mut self.report;
        report.force = None;
        report.rolling = None;
        report.friction_within_errors = false;
        if opts.rolling_sd > 0.0 {
            self.rolling.add(&rows, &at, noise, theta, &weighting);
        }
        let Some(sol) = self.info.solve(&normal) else {
            report.point = None;
            report.uncertainty = None;
            report.residual = None;
            report.geometric_residual = 0.0;
            report.verdict = Verdict {
                undetermined: Some(None),
                ..Verdict::default()
            };
            return;
        };
        report.point = Some(sol.point);
        report.uncertainty = Some(sol.radius);
        // Whiten at the estimate as soon as it is better known than the face.
        let known = self.weight_at.map_or(self.half_diagonal, |(_, sd)| sd);
        if fixed.is_none() && sol.radius < known {
            self.weight_at = Some((sol.point, sol.radius));
        }
        report.residual = Some(sol.normalised_residual());
        report.geometric_residual = self.info.geometric_residual(&sol.point);
        let determined = readings >= opts.min_readings && sol.radius <= opts.max_uncertainty;
        if !determined {
            report.verdict = Verdict {
                undetermined: Some(Some(sol.radius)),
                ..Verdict::default()
            };
            return;
        }
        self.weight_at = Some((sol.point, sol.radius));
        self.report.verdict = self.tests(frame, &sol, face_sd, noise, opts);
        // Rolling is reported where it explains the rows much better than
        // a fixed point does (its one more unknown is worth its χ²₁).
        // Otherwise the fixed point is reported, and its radius reaches the
        // rolling contact too: the readings do not exclude the rolling,
        // they only do not show it beyond doubt. Weighed for a consistent
        // hypothesis only: no test looks at it, and only a consistent one
        // can be the answer.
        if opts.rolling_sd > 0.0
            && self.report.verdict.consistent()
            && let Some(r) = self.rolling.solve(&normal)
        {
            if sol.ssr - r.ssr > ROLLING_EVIDENCE {
                self.report.rolling = Some((r.point, r.radius));
            } else {
                self.report.uncertainty = Some(sol.radius.hypot((r.point - sol.point).norm()));
            }
        }
    }

    /// Whether the mean force `mean` (link frame) of a point outside the
    /// friction cone is outside it beyond its errors: the force with the
    /// calibration errors the readings estimate ([`Information::biases`])
    /// taken out, if it still needs more friction than μ by more than
    /// `friction_sigmas` standard deviations of that excess. Its error is
    /// the estimated calibration errors' own, their varying share and the
    /// white noise averaged over the readings, carried through
    /// [`force_gains`] to first order. The force tested (link frame) when
    /// it is outside, `None` when it may be inside.
    fn outside_cone(
        &self,
        frame: &ReadingFrame,
        point: &Vector3<f64>,
        noise: &[JointNoise],
        opts: &LiveOptions,
        mean: &Vector3<f64>,
        axis: Option<&Vector3<f64>>,
    ) -> Option<Vector3<f64>> {
        let link = self.geom.face.link;
        let lf = &frame.prepared.links[link];
        let (Some(gains), Some(biases)) = (
            force_gains(&frame.prepared, link, point),
            self.info.biases(),
        ) else {
            return Some(*mean);
        };
        let joints = (link + 1).min(noise.len()).min(MAX_LINKS);
        let sd = |j: usize| Vector3::from(noise[j].systematic);
        let mut shift = Vector3::zeros();
        for (j, k) in gains.iter().enumerate().take(joints) {
            let b = Vector3::from_fn(|x, _| biases.beta[3 * j + x]);
            shift -= k * sd(j).component_mul(&b);
        }
        let corrected = mean + lf.link_dir(&shift);
        let (violation, grad) =
            cone_violation(&corrected, axis, &self.geom.normal, opts.max_friction)?;
        if violation <= 0.0 {
            return None;
        }
        // The excess's sensitivity to each joint's deflection error (per
        // unit of β for the calibration's part).
        let grad = lf.rot * grad;
        let share = opts.varying_share.powi(2);
        let white_share = if self.force_weight2 > 0.0 {
            self.force_weight2 / (self.force_weight * self.force_weight)
        } else {
            1.0 / self.force_weight
        };
        let mut q = [0.0; BIASES];
        let mut var = 0.0;
        for j in 0..joints {
            let per_rad = gains[j].tr_mul(&grad);
            let per_beta = per_rad.component_mul(&sd(j));
            q[3 * j..3 * j + 3].copy_from_slice(per_beta.as_slice());
            var += per_beta.norm_squared() * share
                + per_rad.component_mul(&per_rad).dot(&noise[j].white_var()) * white_share;
        }
        var += biases.variance(&q);
        // NaN (no standard deviation to speak of) counts as outside.
        (violation.is_nan() || violation > opts.friction_sigmas * var.max(0.0).sqrt())
            .then_some(corrected)
    }

    /// Extent, pressing and residual tests of a determined point.
    fn tests(
        &mut self,
        frame: &ReadingFrame,
        sol: &Solution,
        face_sd: f64,
        noise: &[JointNoise],
        opts: &LiveOptions,
    ) -> Verdict {
        let g = &self.geom;
        let lf = &frame.prepared.links[g.face.link];
        let mut v = Verdict::default();
        let tol = opts.extent_tolerance + 2.0 * sol.radius;
        let (outside, off) = point_violation(&lf.link_point(&sol.point), g);
        if outside > tol {
            v.outside = Some(outside);
        }
        if off > tol + 3.0 * face_sd {
            v.off_plane = Some(off);
        }
        let excess = sol.excess() / opts.residual_tolerance.powi(2);
        if excess > 1.0 {
            v.residual = Some(excess);
        }
        // The force's errors are weighed only for a point that passes the
        // other tests (they cannot make a rejected one consistent).
        let others_pass = v.consistent();
        match point_force(&frame.prepared, g.face.link, &sol.point) {
            Some(fit) => {
                // The mean force in the link frame: one reading's fit is as
                // noisy as the stiff joint's deflection is small.
                self.force_sum += lf.link_dir(&fit.force);
                if let Some(u) = fit.unobservable {
                    let u = lf.link_dir(&u);
                    self.axis_sum += if u.dot(&self.axis_sum) < 0.0 { -u } else { u };
                }
                self.force_weight += 1.0;
                self.force_weight2 += 1.0;
                let mean = self.force_sum / self.force_weight;
                let axis = self.axis_sum.try_normalize(1e-12);
                let mu = opts.max_friction;
                let outside = match cone_violation(&mean, axis.as_ref(), &g.normal, mu) {
                    // A NaN excess is outside.
                    Some((violation, _)) if violation.is_nan() || violation > 0.0 => {
                        if others_pass && opts.friction_sigmas > 0.0 {
                            let o = self.outside_cone(
                                frame,
                                &sol.point,
                                noise,
                                opts,
                                &mean,
                                axis.as_ref(),
                            );
                            self.report.friction_within_errors = o.is_none();
                            o
                        } else {
                            Some(mean)
                        }
                    }
                    _ => None,
                };
                if let Some(tested) = outside {
                    let normal = -tested.dot(&g.normal);
                    let tangential = (tested + g.normal * normal).norm();
                    v.friction = Some(if normal > 0.0 {
                        tangential / normal
                    } else {
                        f64::INFINITY
                    });
                }
                self.report.force = Some(fit.into());
            }
            None => v.no_lever = true,
        }
        v
    }
}

/// The least violation `|F_t| − μ F_n` (N) of the friction cone of the
/// face of outward normal `n` over the forces `force + λ u` (any λ when the
/// axis `u` is unobservable, else λ = 0), and its gradient in the force at
/// the best λ. `None` where it has no lower bound: the cone then contains
/// the axis, and far enough along it the force is inside. With `a + λ b`
/// the normal part, `t + λ w` the tangential one, `c = μ b / |w|`, `t⊥`
/// the part of t across w (length d) and `l₀ = −t·w/|w|²`, the excess is
/// convex in λ and its least value (for |c| < 1 at
/// `λ = l₀ + c d / (|w| √(1 − c²))`, for |c| = 1 its limit far along the
/// axis) is `d √(1 − c²) − μ (a + b l₀)`, with the gradient
/// `μ n + √(1 − c²) t⊥/d + c w/|w|`.
pub(super) fn cone_violation(
    force: &Vector3<f64>,
    u: Option<&Vector3<f64>>,
    n: &Vector3<f64>,
    mu: f64,
) -> Option<(f64, Vector3<f64>)> {
    let parts = |f: &Vector3<f64>| {
        let a = -f.dot(n);
        (a, f + n * a)
    };
    let (a, t) = parts(force);
    let Some(u) = u else {
        let tn = t.norm();
        let grad = n * mu + if tn > 0.0 { t / tn } else { Vector3::zeros() };
        return Some((tn - mu * a, grad));
    };
    let (b, w) = parts(u);
    let wn = w.norm();
    if wn == 0.0 {
        // The axis along the normal: the normal part is free.
        return if b != 0.0 {
            None
        } else {
            cone_violation(force, None, n, mu)
        };
    }
    let c = mu * b / wn;
    if c.abs() > 1.0 {
        return None;
    }
    let l0 = -t.dot(&w) / (wn * wn);
    let across = t + w * l0;
    let d = across.norm();
    let root = (1.0 - c * c).max(0.0).sqrt();
    let across_dir = if d > 0.0 {
        across / d
    } else {
        Vector3::zeros()
    };
    let grad = n * mu + across_dir * root + w * (c / wn);
    Some((d * root - mu * (a + b * l0), grad))
}

/// Whether some force `force + λ u` (any λ when the axis `u` is
/// unobservable, else λ = 0) presses into the face of outward normal `n`
/// within the friction cone `|F_t| ≤ μ F_n`, `F_n = −F · n`. With
/// `a + λ b` the normal part and `t + λ w` the tangential one, the cone is
/// the quadratic `(|w|² − μ²b²) λ² + 2 (t·w − μ²ab) λ + |t|² − μ²a² ≤ 0`
/// (the check of [`cone_violation`]).
#[cfg(test)]
pub(super) fn within_cone(
    force: &Vector3<f64>,
    u: Option<&Vector3<f64>>,
    n: &Vector3<f64>,
    mu: f64,
) -> bool {
    let a = -force.dot(n);
    let t = force + n * a;
    let Some(u) = u else {
        return a > 0.0 && t.norm() <= mu * a;
    };
    let b = -u.dot(n);
    let w = u + n * b;
    let mu2 = mu * mu;
    let qa = w.norm_squared() - mu2 * b * b;
    let qb = t.dot(&w) - mu2 * a * b;
    let qc = t.norm_squared() - mu2 * a * a;
    // λ must make the normal part positive: λ > −a/b (b > 0), λ < −a/b
    // (b < 0), any λ with a > 0 (b = 0).
    if qa < 0.0 {
        // The cone contains the line's direction (so b ≠ 0): far enough
        // along it, towards a positive normal part, the force is inside.
        return true;
    }
    if qa == 0.0 {
        let dir = if b >= 0.0 { 1.0 } else { -1.0 };
        return qb * dir < 0.0 || (qb == 0.0 && qc <= 0.0 && b != 0.0);
    }
    let disc = qb * qb - qa * qc;
    if disc < 0.0 {
        return false;
    }
    let r = disc.sqrt();
    let (lo, hi) = ((-qb - r) / qa, (-qb + r) / qa);
    if b > 0.0 {
        hi > -a / b
    } else if b < 0.0 {
        lo < -a / b
    } else {
        a > 0.0
    }
}

/// The 1-σ radius (m) of `point` (world) on the faces `faces` (one per
/// reading) from `readings` with white deflection noise `noise` (one per
/// joint), or `None` when the readings do not fix the point: the
/// uncertainty of a point found by the exhaustive search.
pub fn point_uncertainty(
    finger: &Finger,
    readings: &[Reading],
    faces: &[FaceRef],
    point: &Vector3<f64>,
    noise: &[JointNoise],
    surface_noise: f64,
) -> Option<f64> {
    let n = finger.links.len();
    if n > MAX_LINKS || noise.len() < n || faces.len() != readings.len() {
        return None;
    }
    let origin = *point;
    // A point found from a handful of readings: fixed, not rolling.
    let mut info = Information::new(n, 0.0);
    for (r, f) in readings.iter().zip(faces) {
        let pose = forward(finger, &r.hand, &r.joints).ok()?;
        let load = r.load();
        let frame = ReadingFrame::new(finger, &pose, &load, &origin)?;
        let rows = rows(&frame, &FaceGeom::new(finger, *f));
        let w = Weighting {
            surface: surface_noise,
            at_sd: 0.0,
            varying_share: DEFAULT_VARYING_SHARE,
        };
        info.add(&rows, &Vector3::zeros(), noise, &load, &w)?;
    }
    info.solve(&Vector3::zeros()).map(|s| s.radius)
}

#[cfg(test)]
mod choice_tests {
    use super::*;
    use crate::estimation::model::{Face, HandModel};

    /// A localiser whose hypotheses say what the test sets: every face
    /// undetermined but those given (face, point, residual, verdict).
    fn with(hypotheses: &[(FaceRef, Vector3<f64>, f64, Verdict)]) -> LiveLocalizer {
        let finger = HandModel::default_sdm().fingers[0].clone();
        let mut l = LiveLocalizer::new(&finger, None, LiveOptions::default()).unwrap();
        for t in &mut l.tracks {
            t.report.verdict.undetermined = Some(None);
            if let Some((_, p, r, v)) = hypotheses.iter().find(|h| h.0 == t.report.face) {
                t.report.point = Some(*p);
                t.report.uncertainty = Some(1e-3);
                t.report.residual = Some(*r);
                t.report.verdict = *v;
            }
        }
        l
    }

    fn friction(ratio: f64) -> Verdict {
        Verdict {
            friction: Some(ratio),
            ..Verdict::default()
        }
    }

    /// A side face answers where the pad failed the friction test alone:
    /// if the pad fitted the readings better, the radius reaches halfway to
    /// the pad's point (1 mm and half of 10 mm in quadrature); if the pad
    /// fitted worse, or failed a geometric test too, it is 1 mm; and a pad
    /// that answers is not widened by a side face that failed friction.
    #[test]
    fn a_side_face_is_not_told_from_a_better_fitting_pad_that_failed_friction_alone() {
        let pad = FaceRef {
            link: 0,
            face: HandModel::default_sdm().fingers[0].links[0].pad,
        };
        let side = FaceRef {
            link: 0,
            face: Face::PosY,
        };
        let (p_side, p_pad) = (Vector3::new(0.01, 0.01, 0.0), Vector3::new(0.02, 0.01, 0.0));
        let ok = Verdict::default();
        let radius = |h: &[(FaceRef, Vector3<f64>, f64, Verdict)]| {
            let b = with(h).status().best.unwrap();
            (b.face, b.uncertainty)
        };
        let (face, r) = radius(&[(side, p_side, 0.6, ok), (pad, p_pad, 0.5, friction(2.4))]);
        assert_eq!(face, side);
        assert!((r - 1e-3f64.hypot(5e-3)).abs() < 1e-12, "{r}");
        let (_, r) = radius(&[(side, p_side, 0.6, ok), (pad, p_pad, 0.7, friction(2.4))]);
        assert!((r - 1e-3).abs() < 1e-12, "{r}");
        let outside = Verdict {
            outside: Some(2e-3),
            ..friction(2.4)
        };
        let (_, r) = radius(&[(side, p_side, 0.6, ok), (pad, p_pad, 0.5, outside)]);
        assert!((r - 1e-3).abs() < 1e-12, "{r}");
        let (face, r) = radius(&[(pad, p_pad, 0.6, ok), (side, p_side, 0.5, friction(2.4))]);
        assert_eq!(face, pad);
        assert!((r - 1e-3).abs() < 1e-12, "{r}");
        // A pad force along the pad or pulling off it (a press on the side
        // face) is no rival, however well the pad fits.
        for ratio in [3.01, 40.0, f64::INFINITY] {
            let (face, r) = radius(&[(side, p_side, 0.6, ok), (pad, p_pad, 0.5, friction(ratio))]);
            assert_eq!(face, side);
            assert!((r - 1e-3).abs() < 1e-12, "{ratio}: {r}");
        }
        let (_, r) = radius(&[(side, p_side, 0.6, ok), (pad, p_pad, 0.5, friction(3.0))]);
        assert!((r - 1e-3f64.hypot(5e-3)).abs() < 1e-12, "{r}");
    }
}
