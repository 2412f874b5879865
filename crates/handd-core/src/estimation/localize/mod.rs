//! Contact localisation from several readings (paper §4, algorithm 4.1.1).
//!
//! A reading is the hand pose (`world_T_hand`, from the arm) and the joint
//! deflections (one rotation vector per link, rad) while a finger touches an
//! object at one fixed object point. Between readings the hand is perturbed
//! by a few degrees (the paper: approach along the pad normal, then perturb),
//! so each face of the finger lies in a different world plane each time. For
//! every tuple of faces, one face per reading:
//!
//! 1. project the face planes to world (eq. 6–7, [`FingerPose::face_plane`]);
//! 2. conditioning test on `N = Σ n nᵀ`: reject nearly parallel planes, else
//!    classify the intersection as a point or a line;
//! 3. least-squares intersection of the planes `n · x = d`;
//! 4. extent test: the point must lie within every reading's face
//!    rectangle; a line is clipped to the part that does — a segment;
//! 5. "minimum-energy" test: a single contact force at the point, on that
//!    reading's face link, must explain the deflections of *every* joint
//!    (angle-space residual of [`estimate_force`] within tolerance; joints
//!    distal to the contacted link must be undeflected — the paper's
//!    "antagonistic deflection" argument), and it must press into the face.
//!    The paper names the test after the elastic energy; what is tested here
//!    is the static equilibrium of the elastic joints under one contact force,
//!    which is what that energy's minimum means. For a segment the most
//!    likely point is the one of least summed squared residual.
//!
//! Pressing: `F · n < 0` with n the face's outward normal in world. When the
//! force has an unobservable axis u (a contact on the first link: the force
//! along the lever cannot be seen from one joint), any multiple of u may be
//! added, so the test can only fail when u is parallel to the face
//! (|u · n| < sin `min_angle`) and `F · n ≥ 0`. For first-link contacts the
//! pressing test is therefore nearly always passed: that is a limit of the
//! sensing, not of the test.
//!
//! With three or more readings the tuples are pruned pairwise first. A
//! point that passes the extent test lies within `extent_tolerance` (ε) of
//! every face plane and rectangle, so for any two of its readings, whose
//! planes meet at angle φ, it lies within ρ = ε / sin(φ/2) (φ ≤ 90°; else
//! cos) of their intersection line, and the nearest point of that line is
//! within ε + ρ of both rectangles. A pair failing that cannot be part of a
//! consistent tuple: every tuple containing it is counted in
//! [`Localization::pruned`] and not listed. The pruning never changes which
//! candidates are consistent.
//!
//! That is the exhaustive method, for a handful of readings (at most
//! [`MAX_READINGS`]). A continuous recording of one held contact — hundreds
//! or thousands of readings in time order — goes through the recursive
//! localiser of [`live`] instead (one face for all readings, constant work
//! per reading, see `recording`); [`localize`] switches at more than
//! [`MAX_READINGS`] readings unless told which to use.
//!
//! Units: m, rad, N. Positions are world. Pure: no I/O, no clock, no logging.

mod constraints;
mod energy;
mod evaluate;
mod information;
mod intersect;
pub mod live;
mod prepared;
mod recording;
mod report;
mod sym;
pub mod synth;
#[cfg(test)]
mod tests;

pub use recording::MAX_RECORDING_READINGS;

use std::f64::consts::PI;

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use super::model::{FaceRef, Finger};
#[cfg(doc)]
use super::{force::estimate_force, kinematics::FingerPose};

/// One configuration of the finger touching the object.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    /// `world_T_hand`.
    pub hand: Isometry3<f64>,
    /// One rotation vector per link, rad, in each joint's rest frame: the
    /// finger as measured.
    pub joints: Vec<Vector3<f64>>,
    /// The share of `joints` the tendon's tension causes (one per link, or
    /// empty for none): the contact's share is the difference.
    pub tendon: Vec<Vector3<f64>>,
}

impl Reading {
    /// A reading with the tendon slack.
    pub fn new(hand: Isometry3<f64>, joints: Vec<Vector3<f64>>) -> Reading {
        Reading {
            hand,
            joints,
            tendon: Vec::new(),
        }
    }

    /// The deflections the contact causes: `joints` less `tendon` (see
    /// [`contact_share`]).
    pub fn load(&self) -> Vec<Vector3<f64>> {
        let mut out = Vec::with_capacity(self.joints.len());
        contact_share(&self.joints, &self.tendon, &mut out);
        out
    }
}

/// The contact's share of measured deflections into `out` (cleared first):
/// `joints` less the tendon's share `tendon`, or all of `joints` when
/// `tendon` is empty or of another length.
pub fn contact_share(
    joints: &[Vector3<f64>],
    tendon: &[Vector3<f64>],
    out: &mut Vec<Vector3<f64>>,
) {
    out.clear();
    if tendon.len() == joints.len() {
        out.extend(joints.iter().zip(tendon).map(|(j, t)| j - t));
    } else {
        out.extend_from_slice(joints);
    }
}

/// The assumed noise of one joint-angle component: the paper's calibration
/// reaches 0.13°–0.45° mean error per axis (§2.2); 0.3° is their middle.
pub const ANGLE_NOISE: f64 = 0.3 * PI / 180.0;

/// 2°: the face normals come from the kinematics, whose orientation error
/// is about 0.3° per joint axis, ≈ 0.4° for a distal face (two joints in
/// series). Planes 2° apart are five such errors apart, so their
/// intersection is still known to about 20 %; closer, it is noise.
pub const DEFAULT_MIN_ANGLE: f64 = 2.0 * PI / 180.0;

/// 1 mm: a point 0.115 m from the base moves 0.115 m · √2 · 0.3° ≈ 0.85 mm
/// under the angle noise of two joints; the soft fingerpad adds a little.
pub const DEFAULT_EXTENT_TOLERANCE: f64 = 1e-3;

/// 3.7 × 0.3° ≈ 1.1°: at the true contact the angle residual is the part of
/// the noise the force cannot absorb — 6 deflection components less 3 force
/// components for a distal contact (χ with 3 degrees of freedom), 6 less 2
/// for a proximal one (χ₄). 3.7σ is the 99th percentile of σχ₄.
pub const DEFAULT_ANGLE_TOLERANCE: f64 = 3.7 * ANGLE_NOISE;

/// Candidates listed by default (consistent ones first).
pub const DEFAULT_MAX_CANDIDATES_REPORTED: usize = 8;

/// Tunables of [`localize`]; see the `DEFAULT_*` constants for the reasons
/// behind the defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizeOptions {
    /// Planes whose normals differ by less than this are degenerate, rad.
    pub min_angle: f64,
    /// How far outside a face rectangle (in plane or off plane) a point may
    /// be, m.
    pub extent_tolerance: f64,
    /// Largest angle-space residual of the force fit in any reading, rad.
    pub angle_tolerance: f64,
    /// At most this many candidates are listed.
    pub max_candidates_reported: usize,
    /// White noise of every deflection component, rad: the weights of the
    /// recursive method and the candidates' uncertainty.
    pub angle_noise: f64,
    /// `None`: exhaustive up to [`MAX_READINGS`] readings, recursive beyond.
    pub method: Option<Method>,
}

/// How a localisation was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Algorithm 4.1.1 over every tuple of faces, one face per reading.
    Exhaustive,
    /// The recursive localiser over the readings in order, one face for
    /// all of them ([`live`]).
    Recursive,
}

impl Default for LocalizeOptions {
    fn default() -> Self {
        LocalizeOptions {
            min_angle: DEFAULT_MIN_ANGLE,
            extent_tolerance: DEFAULT_EXTENT_TOLERANCE,
            angle_tolerance: DEFAULT_ANGLE_TOLERANCE,
            max_candidates_reported: DEFAULT_MAX_CANDIDATES_REPORTED,
            angle_noise: ANGLE_NOISE,
            method: None,
        }
    }
}

/// The answer of `POST /v1/compute/localize`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Localization {
    /// Ranked: consistent candidates by score, then the rejected ones, those
    /// that passed more tests first.
    pub candidates: Vec<Candidate>,
    /// Index of the best consistent candidate, if any.
    pub best: Option<usize>,
    /// Face tuples tested in full but not listed (beyond
    /// `max_candidates_reported`).
    pub omitted: usize,
    /// Face tuples discarded by the pairwise pre-test (≥ 3 readings).
    pub pruned: u64,
    pub method: Method,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CandidateKind {
    Point,
    Segment,
}

/// The last test of algorithm 4.1.1 a candidate went through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    Conditioning,
    Extent,
    Force,
}

/// One face tuple and what the tests made of it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// `"<link>:<face>"`, one per reading.
    pub faces: Vec<String>,
    pub kind: CandidateKind,
    /// World, m. For a segment its most likely point; for a candidate
    /// rejected by the conditioning test, the reference point projected on
    /// the mean plane (meaningless but finite).
    pub point: [f64; 3],
    /// World end points of the clipped segment.
    pub segment: Option<[[f64; 3]; 2]>,
    /// RMS distance of `point` from the readings' planes, m.
    pub geometric_residual: f64,
    /// Force of the object on the finger in the last reading, world, N
    /// (zero when the force test was not reached).
    pub force: [f64; 3],
    /// The worst reading's angle-space residual of the force fit, rad (zero
    /// when the force test was not reached).
    pub force_residual: f64,
    pub consistent: bool,
    pub rejected_because: Vec<String>,
    /// The last test this candidate went through.
    pub stage: Stage,
    /// Per reading (empty when the force test was not reached): force, world,
    /// N; the component along `unobservable` is the minimum-norm zero.
    pub forces: Vec<[f64; 3]>,
    /// Per reading: the unobservable force axis (world), if any.
    pub unobservable: Vec<Option<[f64; 3]>>,
    /// Per reading: angle-space residual, rad.
    pub force_residuals: Vec<f64>,
    /// Per reading: `point` in the frame of that reading's face link, m.
    pub point_link: Vec<[f64; 3]>,
    /// `(geometric_residual / extent_tolerance)² + (force_residual /
    /// angle_tolerance)²`; ranks the consistent candidates (lower is better).
    /// For the recursive method, the squared normalised residual.
    pub score: f64,
    /// 1-σ radius of `point`'s uncertainty from the readings' information
    /// and `angle_noise`, m; `null` when not consistent or not determined.
    pub uncertainty_m: Option<f64>,
    #[serde(skip)]
    pub face_refs: Vec<FaceRef>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalizeError {
    #[error("localisation needs at least 2 readings, got {got}")]
    TooFewReadings { got: usize },
    #[error("reading {reading}: expected {expected} joint deflections (one per link), got {got}")]
    JointCount {
        reading: usize,
        expected: usize,
        got: usize,
    },
    #[error("reading {reading}: {what} is not finite")]
    NonFinite { reading: usize, what: &'static str },
    #[error("face on link {link} does not exist (the finger has {links} links)")]
    UnknownFace { link: usize, links: usize },
    #[error("the face list is empty")]
    NoFaces,
    #[error("the stiffness of joint {link} is singular")]
    SingularStiffness { link: usize },
    #[error("option {name} = {value} is invalid: {expected}")]
    InvalidOption {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("at most {max} readings are localised at once, got {got}")]
    TooManyReadings { got: usize, max: usize },
    #[error("the recursive localiser takes fingers of at most {max} links, this one has {links}")]
    TooManyLinks { links: usize, max: usize },
    #[error(
        "more than {max} face tuples would have to be evaluated (their number grows as \
         faces^readings); name fewer faces or give fewer, more different readings"
    )]
    TooManyTuples { max: u64 },
}

/// The most readings the exhaustive search takes (the localize job makes at
/// most 9). Bounds the pairwise pre-test's table, readings² · faces².
pub const MAX_READINGS: usize = 16;

/// The most face tuples one localisation evaluates. Readings that barely
/// differ prune almost nothing, and the tuples grow as faces^readings; the
/// budget keeps such a request to about a second instead of forever.
pub const MAX_TUPLES: u64 = 200_000;

/// Localises a single contact from two or more readings; `faces` restricts
/// the faces considered (default: every face of every link). See the module
/// documentation for the tests applied. Up to [`MAX_READINGS`] readings
/// the exhaustive search runs (unless `opts.method` says otherwise), beyond
/// them the recursive one, up to [`MAX_RECORDING_READINGS`].
pub fn localize(
    finger: &Finger,
    readings: &[Reading],
    faces: Option<&[FaceRef]>,
    opts: &LocalizeOptions,
) -> Result<Localization, LocalizeError> {
    validate_options(opts)?;
    let method = opts.method.unwrap_or(if readings.len() <= MAX_READINGS {
        Method::Exhaustive
    } else {
        Method::Recursive
    });
    let max = match method {
        Method::Exhaustive => MAX_READINGS,
        Method::Recursive => MAX_RECORDING_READINGS,
    };
    validate_readings(finger, readings, max)?;
    let faces = resolve_faces(finger, faces)?;
    match method {
        Method::Exhaustive => evaluate::run(finger, readings, &faces, opts, true),
        Method::Recursive => recording::run(finger, readings, &faces, opts),
    }
}

fn validate_options(o: &LocalizeOptions) -> Result<(), LocalizeError> {
    let bad = |name, value, expected| {
        Err(LocalizeError::InvalidOption {
            name,
            value,
            expected,
        })
    };
    if !(o.min_angle > 0.0 && o.min_angle < PI / 2.0) {
        return bad("min_angle", o.min_angle, "in (0, π/2) rad");
    }
    if !(o.angle_noise.is_finite() && o.angle_noise > 0.0) {
        return bad("angle_noise", o.angle_noise, "finite and > 0 rad");
    }
    for (name, v) in [
        ("extent_tolerance", o.extent_tolerance),
        ("angle_tolerance", o.angle_tolerance),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return bad(name, v, "finite and ≥ 0");
        }
    }
    Ok(())
}

fn validate_readings(
    finger: &Finger,
    readings: &[Reading],
    max: usize,
) -> Result<(), LocalizeError> {
    if readings.len() < 2 {
        return Err(LocalizeError::TooFewReadings {
            got: readings.len(),
        });
    }
    if readings.len() > max {
        return Err(LocalizeError::TooManyReadings {
            got: readings.len(),
            max,
        });
    }
    for (i, r) in readings.iter().enumerate() {
        if r.joints.len() != finger.links.len() {
            return Err(LocalizeError::JointCount {
                reading: i,
                expected: finger.links.len(),
                got: r.joints.len(),
            });
        }
        let q = r.hand.rotation.coords;
        let t = r.hand.translation.vector;
        if !(q.iter().chain(t.iter()).all(|v| v.is_finite())) {
            return Err(LocalizeError::NonFinite {
                reading: i,
                what: "the hand pose",
            });
        }
        if !r
            .joints
            .iter()
            .flat_map(|j| j.iter())
            .all(|v| v.is_finite())
        {
            return Err(LocalizeError::NonFinite {
                reading: i,
                what: "a joint deflection",
            });
        }
    }
    Ok(())
}

/// The face list, checked, duplicates dropped (first occurrence kept).
fn resolve_faces(
    finger: &Finger,
    faces: Option<&[FaceRef]>,
) -> Result<Vec<FaceRef>, LocalizeError> {
    let Some(list) = faces else {
        return Ok(finger.all_faces());
    };
    let mut out: Vec<FaceRef> = Vec::with_capacity(list.len());
    for f in list {
        if f.link >= finger.links.len() {
            return Err(LocalizeError::UnknownFace {
                link: f.link,
                links: finger.links.len(),
            });
        }
        if !out.contains(f) {
            out.push(*f);
        }
    }
    if out.is_empty() {
        return Err(LocalizeError::NoFaces);
    }
    Ok(out)
}
