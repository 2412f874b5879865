//! The pipeline of algorithm 4.1.1 over every face tuple, and the ranked
//! answer. Candidates are kept as small records (reasons as values, per
//! reading data in shared arenas) and only the reported ones become
//! [`Candidate`]s with names and text.

use std::ops::Range;

use nalgebra::Vector3;

use super::energy::{LineResidual, PointForce, minimise, point_force};
use super::intersect::{
    Intersection, face_interval, intersect_many, intersect_two, point_violation,
};
use super::live::{DEFAULT_SURFACE_NOISE, JointNoise, point_uncertainty};
use super::prepared::{FaceGeom, PrepareError, Prepared};
use super::report::{Context, Reason, describe};
use super::{
    Candidate, CandidateKind, Localization, LocalizeError, LocalizeOptions, MAX_TUPLES, Method,
    Reading, Stage,
};
use crate::estimation::geometry::to_array;
use crate::estimation::model::{FaceRef, Finger};

/// The segment search stops when the bracket is this short, m.
const SEARCH_TOL: f64 = 1e-6;

#[derive(Debug, Clone)]
struct Work {
    stage: Stage,
    kind: CandidateKind,
    /// The intersection line (for wording a miss), relative to the origin.
    line: Option<(Vector3<f64>, Vector3<f64>)>,
    /// The clipped parameter range of a segment.
    segment: Option<(f64, f64)>,
    point: Vector3<f64>,
    geometric_residual: f64,
    reasons: Range<usize>,
    /// Start of this candidate's verdicts (one per reading).
    verdicts: Option<usize>,
    score: f64,
}

impl Work {
    fn consistent(&self) -> bool {
        self.stage == Stage::Force && self.reasons.is_empty()
    }
}

struct Run<'a> {
    finger: &'a Finger,
    readings: &'a [Reading],
    prepared: Vec<Prepared>,
    geoms: Vec<FaceGeom>,
    origin: Vector3<f64>,
    opts: &'a LocalizeOptions,
    /// `1 − cos(min_angle)`, the λ threshold of the conditioning test.
    gap: f64,
    works: Vec<Work>,
    tuples: Vec<usize>,
    reasons: Vec<Reason>,
    verdicts: Vec<PointForce>,
    lines: Vec<LineResidual>,
    pruned: u64,
    /// Tuples evaluated so far, against [`MAX_TUPLES`].
    evaluated: u64,
}

/// Algorithm 4.1.1 over every face tuple; `prune` enables the pairwise
/// pre-test for three or more readings (off only to test that it is exact).
pub(super) fn run(
    finger: &Finger,
    readings: &[Reading],
    faces: &[FaceRef],
    opts: &LocalizeOptions,
    prune: bool,
) -> Result<Localization, LocalizeError> {
    let geoms: Vec<FaceGeom> = faces.iter().map(|f| FaceGeom::new(finger, *f)).collect();
    let origin = readings[0].hand.translation.vector;
    let prepared = readings
        .iter()
        .enumerate()
        .map(|(i, r)| {
            Prepared::new(finger, r, &geoms, &origin).map_err(|e| match e {
                PrepareError::SingularStiffness { link } => {
                    LocalizeError::SingularStiffness { link }
                }
                PrepareError::Kinematics => LocalizeError::JointCount {
                    reading: i,
                    expected: finger.links.len(),
                    got: r.joints.len(),
                },
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut run = Run {
        finger,
        readings,
        prepared,
        geoms,
        origin,
        opts,
        gap: 1.0 - opts.min_angle.cos(),
        works: Vec::new(),
        tuples: Vec::new(),
        reasons: Vec::new(),
        verdicts: Vec::new(),
        lines: Vec::new(),
        pruned: 0,
        evaluated: 0,
    };
    if readings.len() == 2 || !prune {
        let n = run.geoms.len();
        if (n as u64).saturating_pow(readings.len() as u32) > MAX_TUPLES {
            return Err(LocalizeError::TooManyTuples { max: MAX_TUPLES });
        }
        run.works.reserve(n * n);
        run.tuples.reserve(2 * n * n);
        run.reasons.reserve(2 * n * n);
        run.verdicts.reserve(2 * n * n);
        let r = readings.len();
        let mut tuple = vec![0; r];
        for k in 0..n.pow(r as u32) {
            let mut rest = k;
            for slot in tuple.iter_mut().rev() {
                *slot = rest % n;
                rest /= n;
            }
            run.evaluate(&tuple);
        }
    } else if !run.enumerate_pruned() {
        return Err(LocalizeError::TooManyTuples { max: MAX_TUPLES });
    }
    Ok(run.finish())
}

impl Run<'_> {
    fn readings(&self) -> usize {
        self.prepared.len()
    }

    fn frame(&self, reading: usize, face: usize) -> &super::prepared::LinkFrame {
        &self.prepared[reading].links[self.geoms[face].face.link]
    }

    fn evaluate(&mut self, tuple: &[usize]) {
        let inter = if tuple.len() == 2 {
            intersect_two(
                self.prepared[0].planes[tuple[0]],
                self.prepared[1].planes[tuple[1]],
                self.gap,
            )
        } else {
            let planes: Vec<_> = (0..tuple.len())
                .map(|i| self.prepared[i].planes[tuple[i]])
                .collect();
            intersect_many(&planes, self.gap)
        };
        self.tuples.extend_from_slice(tuple);
        let start = self.reasons.len();
        let work = match inter {
            Intersection::Degenerate { angle, point } => {
                self.reasons.push(Reason::Parallel { angle });
                Work {
                    stage: Stage::Conditioning,
                    kind: CandidateKind::Point,
                    line: None,
                    segment: None,
                    point,
                    geometric_residual: self.geometric_residual(tuple, &point),
                    reasons: start..start,
                    verdicts: None,
                    score: 0.0,
                }
            }
            Intersection::Point { x } => self.point_candidate(tuple, x),
            Intersection::Line { x0, dir } => self.segment_candidate(tuple, x0, dir),
        };
        self.works.push(work);
        let end = self.reasons.len();
        if let Some(w) = self.works.last_mut() {
            w.reasons = start..end;
        }
    }

    /// RMS distance of `x` from the tuple's planes.
    fn geometric_residual(&self, tuple: &[usize], x: &Vector3<f64>) -> f64 {
        let sum: f64 = tuple
            .iter()
            .enumerate()
            .map(|(i, &f)| {
                let (n, d) = self.prepared[i].planes[f];
                (n.dot(x) - d).powi(2)
            })
            .sum();
        (sum / tuple.len() as f64).sqrt()
    }

    fn score(&self, geometric: f64, other: f64, other_tol: f64) -> f64 {
        let e = self.opts.extent_tolerance.max(1e-12);
        (geometric / e).powi(2) + (other / other_tol.max(1e-12)).powi(2)
    }

    fn point_candidate(&mut self, tuple: &[usize], x: Vector3<f64>) -> Work {
        let tol = self.opts.extent_tolerance;
        let mut worst = 0.0f64;
        for (i, &f) in tuple.iter().enumerate() {
            let q = self.frame(i, f).link_point(&x);
            let (out, off) = point_violation(&q, &self.geoms[f]);
            if out > tol {
                self.reasons.push(Reason::Outside {
                    reading: i,
                    by: out,
                });
            }
            if off > tol {
                self.reasons.push(Reason::OffPlane {
                    reading: i,
                    by: off,
                });
            }
            worst = worst.max(out).max(off);
        }
        let geometric_residual = self.geometric_residual(tuple, &x);
        let mut work = Work {
            stage: Stage::Extent,
            kind: CandidateKind::Point,
            line: None,
            segment: None,
            point: x,
            geometric_residual,
            reasons: 0..0,
            verdicts: None,
            score: self.score(geometric_residual, worst, tol),
        };
        if worst <= tol {
            self.force_stage(tuple, &mut work, None);
        }
        work
    }

    fn segment_candidate(&mut self, tuple: &[usize], x0: Vector3<f64>, dir: Vector3<f64>) -> Work {
        let tol = self.opts.extent_tolerance;
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let (mut at_lo, mut at_hi) = (0, 0);
        let mut misses = false;
        for (i, &f) in tuple.iter().enumerate() {
            let (a, b) = face_interval(self.frame(i, f), &self.geoms[f], &x0, &dir, tol);
            if a > b {
                // Reported for the first reading it misses; the rest is moot.
                self.reasons.push(Reason::LineMisses { reading: i });
                misses = true;
                break;
            }
            if a > lo {
                (lo, at_lo) = (a, i);
            }
            if b < hi {
                (hi, at_hi) = (b, i);
            }
        }
        if !misses && lo > hi {
            self.reasons.push(Reason::Disjoint {
                first: at_hi,
                second: at_lo,
                gap: lo - hi,
            });
        }
        let mid = if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            0.0
        };
        let mut work = Work {
            stage: Stage::Extent,
            kind: CandidateKind::Segment,
            line: Some((x0, dir)),
            segment: None,
            point: x0 + dir * mid,
            geometric_residual: 0.0,
            reasons: 0..0,
            verdicts: None,
            score: self.score(0.0, (lo - hi).clamp(0.0, 1.0), tol),
        };
        if !misses && lo <= hi && lo.is_finite() && hi.is_finite() {
            let t = self.most_likely(tuple, &x0, &dir, lo, hi);
            work.point = x0 + dir * t;
            work.segment = Some((lo, hi));
            work.geometric_residual = self.geometric_residual(tuple, &work.point);
            self.force_stage(tuple, &mut work, Some(t));
        }
        work
    }

    /// The segment parameter of least summed squared force residual.
    fn most_likely(
        &mut self,
        tuple: &[usize],
        x0: &Vector3<f64>,
        dir: &Vector3<f64>,
        lo: f64,
        hi: f64,
    ) -> f64 {
        self.lines.clear();
        for (i, &f) in tuple.iter().enumerate() {
            let link = self.geoms[f].face.link;
            self.lines
                .push(LineResidual::new(&self.prepared[i], link, x0, dir));
        }
        let lines = &self.lines;
        let f = |t: f64| lines.iter().map(|l| l.residual_sq(t)).sum::<f64>();
        let df = |t: f64| {
            lines.iter().try_fold((0.0, 0.0, 0.0), |acc, l| {
                let (v, d1, d2) = l.with_slopes(t)?;
                Some((acc.0 + v, acc.1 + d1, acc.2 + d2))
            })
        };
        minimise(f, df, lo, hi, SEARCH_TOL).0
    }

    /// Step 5 at `work.point`: the force fit of `estimate_force` in every
    /// reading (see [`point_force`]); `line_t` is the segment parameter of
    /// the point when `self.lines` holds the segment's residual models.
    fn force_stage(&mut self, tuple: &[usize], work: &mut Work, line_t: Option<f64>) {
        let sin_min = self.opts.min_angle.sin();
        let tol = self.opts.angle_tolerance;
        work.verdicts = Some(self.verdicts.len());
        work.stage = Stage::Force;
        let mut worst = 0.0f64;
        for (i, &f) in tuple.iter().enumerate() {
            let prep = &self.prepared[i];
            let g = &self.geoms[f];
            let link = g.face.link;
            let fit = line_t
                .and_then(|t| self.lines[i].fit_at(t))
                .or_else(|| point_force(prep, link, &work.point));
            let Some(fit) = fit else {
                // No force is observable: nothing of the deflection is explained.
                self.reasons.push(Reason::NoLever { reading: i });
                let all: f64 = prep.joints.iter().map(|j| j.theta.norm_squared()).sum();
                self.verdicts.push(PointForce {
                    force: Vector3::zeros(),
                    unobservable: None,
                    residual: all.sqrt(),
                });
                worst = worst.max(all.sqrt());
                continue;
            };
            if fit.residual > tol {
                self.reasons.push(Reason::Residual {
                    reading: i,
                    residual: fit.residual,
                });
            }
            let n = prep.links[link].rot * g.normal;
            let along_normal = fit.force.dot(&n);
            if along_normal >= 0.0 {
                match fit.unobservable {
                    Some(u) if u.dot(&n).abs() >= sin_min => {}
                    u => self.reasons.push(Reason::Pulls {
                        reading: i,
                        along_normal,
                        unobservable: u.is_some(),
                    }),
                }
            }
            worst = worst.max(fit.residual);
            self.verdicts.push(fit);
        }
        work.score = self.score(work.geometric_residual, worst, tol);
    }

    /// Three or more readings: every tuple, pruned by pairs of readings.
    /// The pruned enumeration; `false` when it would exceed [`MAX_TUPLES`].
    fn enumerate_pruned(&mut self) -> bool {
        let (r, n) = (self.readings(), self.geoms.len());
        let mut feasible = vec![true; r * r * n * n];
        for i in 0..r {
            for j in i + 1..r {
                for a in 0..n {
                    for b in 0..n {
                        feasible[((i * r + j) * n + a) * n + b] = self.pair_feasible(i, j, a, b);
                    }
                }
            }
        }
        let mut tuple = Vec::with_capacity(r);
        self.descend(&mut tuple, &feasible)
    }

    /// Evaluates every feasible completion of `tuple`; `false` (and stops)
    /// once the budget is spent.
    fn descend(&mut self, tuple: &mut Vec<usize>, feasible: &[bool]) -> bool {
        let (r, n) = (self.readings(), self.geoms.len());
        let depth = tuple.len();
        if depth == r {
            if self.evaluated >= MAX_TUPLES {
                return false;
            }
            self.evaluated += 1;
            self.evaluate(tuple);
            return true;
        }
        let below = (n as u64).saturating_pow((r - depth - 1) as u32);
        for f in 0..n {
            let ok = tuple
                .iter()
                .enumerate()
                .all(|(i, &a)| feasible[((i * r + depth) * n + a) * n + f]);
            if ok {
                tuple.push(f);
                let within = self.descend(tuple, feasible);
                tuple.pop();
                if !within {
                    return false;
                }
            } else {
                self.pruned = self.pruned.saturating_add(below);
            }
        }
        true
    }

    /// Can faces `a` (reading i) and `b` (reading j) hold a point that
    /// passes the extent test? (The bound of the module documentation.)
    /// Nearly parallel pairs are kept: they carry no line.
    fn pair_feasible(&self, i: usize, j: usize, a: usize, b: usize) -> bool {
        let (pa, pb) = (self.prepared[i].planes[a], self.prepared[j].planes[b]);
        match intersect_two(pa, pb, self.gap) {
            Intersection::Line { x0, dir } => {
                let eps = self.opts.extent_tolerance;
                // min(sin φ/2, cos φ/2) = √((1 − |cos φ|) / 2).
                let half = ((1.0 - pa.0.dot(&pb.0).abs()) / 2.0).sqrt();
                let slack = eps + eps / half;
                let (l1, h1) = face_interval(self.frame(i, a), &self.geoms[a], &x0, &dir, slack);
                let (l2, h2) = face_interval(self.frame(j, b), &self.geoms[b], &x0, &dir, slack);
                l1.max(l2) <= h1.min(h2)
            }
            _ => true,
        }
    }

    fn finish(self) -> Localization {
        // Rank keys: consistent first, then by stage reached, then by score.
        let mut order: Vec<(u8, f64, usize)> = self
            .works
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let group = if w.consistent() { 0 } else { 3 - w.stage as u8 };
                (group, w.score, i)
            })
            .collect();
        let by_rank = |a: &(u8, f64, usize), b: &(u8, f64, usize)| {
            a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2))
        };
        let keep = order.len().min(self.opts.max_candidates_reported);
        if keep > 0 && keep < order.len() {
            order.select_nth_unstable_by(keep - 1, by_rank);
        }
        order[..keep].sort_unstable_by(by_rank);
        let names: Vec<String> = self
            .geoms
            .iter()
            .map(|g| self.finger.face_name(g.face))
            .collect();
        let candidates: Vec<Candidate> = order[..keep]
            .iter()
            .map(|&(_, _, w)| self.candidate(w, &names))
            .collect();
        let best = candidates.first().filter(|c| c.consistent).map(|_| 0);
        Localization {
            candidates,
            best,
            omitted: order.len() - keep,
            pruned: self.pruned,
            method: Method::Exhaustive,
        }
    }

    fn candidate(&self, w: usize, names: &[String]) -> Candidate {
        let r = self.readings();
        let work = &self.works[w];
        let tuple = &self.tuples[w * r..(w + 1) * r];
        let world = |x: &Vector3<f64>| to_array(&(x + self.origin));
        let verdicts: &[PointForce] = work.verdicts.map_or(&[], |v| &self.verdicts[v..v + r]);
        let cx = Context {
            names,
            prepared: &self.prepared,
            geoms: &self.geoms,
            tuple,
            line: work.line,
            opts: self.opts,
        };
        let face_refs: Vec<FaceRef> = tuple.iter().map(|&f| self.geoms[f].face).collect();
        let uncertainty_m = if work.consistent() {
            let noise = vec![JointNoise::white(self.opts.angle_noise); self.finger.links.len()];
            point_uncertainty(
                self.finger,
                self.readings,
                &face_refs,
                &(work.point + self.origin),
                &noise,
                DEFAULT_SURFACE_NOISE,
            )
        } else {
            None
        };
        Candidate {
            faces: tuple.iter().map(|&f| names[f].clone()).collect(),
            kind: work.kind,
            point: world(&work.point),
            segment: work
                .segment
                .zip(work.line)
                .map(|((lo, hi), (x0, dir))| [world(&(x0 + dir * lo)), world(&(x0 + dir * hi))]),
            geometric_residual: work.geometric_residual,
            force: verdicts.last().map_or([0.0; 3], |v| to_array(&v.force)),
            force_residual: verdicts.iter().map(|v| v.residual).fold(0.0, f64::max),
            consistent: work.consistent(),
            rejected_because: self.reasons[work.reasons.clone()]
                .iter()
                .map(|reason| describe(reason, &cx))
                .collect(),
            stage: work.stage,
            forces: verdicts.iter().map(|v| to_array(&v.force)).collect(),
            unobservable: verdicts
                .iter()
                .map(|v| v.unobservable.map(|u| to_array(&u)))
                .collect(),
            force_residuals: verdicts.iter().map(|v| v.residual).collect(),
            point_link: tuple
                .iter()
                .enumerate()
                .map(|(i, &f)| to_array(&self.frame(i, f).link_point(&work.point)))
                .collect(),
            score: work.score,
            uncertainty_m,
            face_refs,
        }
    }
}
