//! The constant-size information of many readings' rows about one contact
//! point, with exponential forgetting, and its solution with a covariance
//! (see [`super::live`] for the derivation).
//!
//! The unknowns are the point c (m, relative to the reference origin) and
//! the systematic deflection errors of the joints, `b_j = D_j β_j` (D_j the
//! diagonal of their standard deviations, β_j of unit prior variance: a
//! calibration error is the same in every reading of a contact). A reading's
//! rows, `a_r · c − d_r = J_r b + white noise`, are whitened by their noise
//! covariance `S = Σ_i J_i (Σw_i + s² Σs_i) J_iᵀ` at the weight point
//! (`S = L Lᵀ`; s² Σs the share of the calibration error that varies over a
//! contact, plus the terms of the module's weighting) into rows
//! `h_r · x = d̃_r` of x = (c, β): `h_r = L⁻¹ (a_r, −J_r D)`. The joints
//! distal to the contacted link add `θ_j − D_j β_j = noise` (they must be
//! undeflected but for their calibration error). Summed:
//!
//! ```text
//!   H = Σ λ^k h hᵀ    g = Σ λ^k h d̃    s = Σ λ^k d̃²    m = Σ λ^k rows
//!   W = Σ λ^2k h hᵀ                                   (the score's white covariance)
//!   E_A = Σ λ^k D̃a Σw D̃aᵀ,  E_b = Σ λ^k D̃a Σw D̃d     (errors in the regressors a)
//!   B_xy = Σ λ^k T_x (θ − θ̄)[y]                     (the blind combination, per joint)
//! ```
//!
//! with k the reading's age. With the prior `|β|²` (P = diag(0, I)) the
//! estimate solves `(H + P − E_A) x = g − E_b` (the corrections on the c
//! block, and with rolling below on (c, ρ)), its covariance is the sandwich
//! `A⁻¹ (W + P + Σ σ²_xy B_xy B_xyᵀ) A⁻¹` (A the matrix on the left; without
//! forgetting and the blind term, W + P = A and this is A⁻¹; T_x is a
//! reading's whitened rows times their coefficient of the joint's error on
//! axis x, see [`Information::blind_covariance`]), and the
//! residual `s − 2 gᵀx + xᵀ H x + |β|²` has about `m − 3` degrees of freedom
//! and, for unit rows, a standard deviation of `√(2 Σ λ^2k rows)`.
//!
//! A rolling contact adds one unknown, the radius ρ of the object it rolls
//! on (see [`super::constraints`]): the first three unknowns are then the
//! object's centre of curvature o, each row gains `b_r ρ`, and ρ has the
//! prior `ρ²/σ_ρ²` (ρ = 0 is a point fixed in the world, so that readings
//! which do not show rolling give the point as before). The contact of the
//! latest reading is `c = o − ρ n` (n its face normal), with the covariance
//! `J Σ Jᵀ`, `J = (I, −n)`. ρ's coefficient in a torque plane, `−τ · n`,
//! is as noisy as the plane, so the correction for noisy regressors covers
//! it too: applied to o alone, it took away the information that tells ρ
//! from o's offset along the normal, and the matrix was seldom positive
//! definite.

use nalgebra::{Matrix3, Matrix4, Matrix4x3, Vector3, Vector4};

use super::constraints::{MAX_LINKS, MAX_ROWS, Rows};

/// The noise of one joint's deflection, 1σ per axis of its rotation vector,
/// rad: `white` is independent from reading to reading, `systematic` is the
/// same in every reading of a contact (a calibration error). `blind` is the
/// combination of the axes the joint's sensors cannot see, as the share of
/// each axis (a unit vector of magnitudes; zero where they see all three):
/// a change of the deflection along it may be misread whole (see
/// [`Information::blind_covariance`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointNoise {
    pub white: [f64; 3],
    pub systematic: [f64; 3],
    #[serde(default)]
    pub blind: [f64; 3],
}

impl JointNoise {
    /// White noise only, the same on every axis.
    pub fn white(sigma: f64) -> JointNoise {
        JointNoise {
            white: [sigma; 3],
            systematic: [0.0; 3],
            blind: [0.0; 3],
        }
    }

    /// The blind combination of a joint read by fewer sensors than it has
    /// axes, from its calibration error `systematic`: a calibration fitted
    /// through the blind combination errs along it, so each axis's share of
    /// the error is its share of the combination (zero without an error).
    /// The pipeline uses the same for a joint with three sensors, whose
    /// calibration's misfit also changes with the deflection.
    pub fn blind_from_error(systematic: &[f64; 3]) -> [f64; 3] {
        let s = Vector3::from(*systematic);
        let n = s.norm();
        if n > 0.0 && n.is_finite() {
            (s.abs() / n).into()
        } else {
            [0.0; 3]
        }
    }

    pub(super) fn white_var(&self) -> Vector3<f64> {
        Vector3::from(self.white.map(|s| s * s))
    }
}

/// How a reading's rows are weighted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Weighting {
    /// The contact point's own uncertainty in every reading (soft pad), m.
    pub surface: f64,
    /// The weight point's distance from the truth (1σ), m.
    pub at_sd: f64,
    /// The share of the systematic error taken to vary from reading to
    /// reading: weighted like white noise, not corrected for as regressor
    /// noise.
    pub varying_share: f64,
}

/// Unknowns: the point (or centre), three bias coordinates per joint and
/// the rolling radius.
const P: usize = 4 + 3 * MAX_LINKS;

/// The most systematic unknowns: three per joint.
pub(super) const BIASES: usize = 3 * MAX_LINKS;

type Square = [[f64; P]; P];

/// The smallest white variance of a distal joint's deflection, rad² (its
/// rows would otherwise be infinitely certain with noise-free data).
const DISTAL_FLOOR: f64 = 1e-18;

/// The accumulated information of one face hypothesis.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct Information {
    /// Unknowns in use: 3 + 3 · links, and one more with rolling.
    p: usize,
    /// Bias unknowns: 3 · links, from index 3.
    biases: usize,
    /// 1/σ_ρ² of the rolling radius (index `3 + biases`), when rolling is
    /// modelled.
    rolling_precision: Option<f64>,
    h: Square,
    g: [f64; P],
    s: f64,
    m: f64,
    /// Σ λ^2k rows: the spread of the residual under forgetting.
    m2: f64,
    w: Square,
    /// The expected noise terms of the normal equations on (c, ρ): ρ's
    /// coefficient is as noisy as the torque planes it comes from.
    ea: Matrix4<f64>,
    eb: Vector4<f64>,
    /// Unweighted face planes (for the geometric residual): Σ n nᵀ, Σ n d,
    /// Σ d², Σ 1.
    gn: Matrix3<f64>,
    gb: Vector3<f64>,
    gs: f64,
    gw: f64,
    /// The calibrations' blind spot (see [`Information::blind_covariance`]):
    /// per joint i, error axis x and deflection axis y (index `9i + 3x + y`)
    /// `Σ_k λ^k T_kx θ_k[y]`, and per joint and error axis (`3i + x`)
    /// `Σ_k λ^k T_kx`, with `T_kx = Σ_r h_r j_r[x]` over reading k's rows;
    /// `Σ λ^k θ_k` and `Σ λ^k` over the readings, and each joint's blind
    /// combination.
    #[serde(default)]
    blind: Vec<[f64; P]>,
    #[serde(default)]
    blind_at_zero: Vec<[f64; P]>,
    #[serde(default)]
    blind_dir: Vec<[f64; 3]>,
    #[serde(default)]
    theta_sum: Vec<[f64; 3]>,
    #[serde(default)]
    theta_weight: f64,
}

/// What the information says about the point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Solution {
    /// Relative to the reference origin, m.
    pub point: Vector3<f64>,
    pub covariance: Matrix3<f64>,
    /// √trace(covariance), m: the RMS of the point's error.
    pub radius: f64,
    /// The weighted squared residual at the solution.
    pub ssr: f64,
    /// Rows less the three coordinates (effective, with forgetting).
    pub dof: f64,
    /// The standard deviation of `ssr` under the noise model (χ²-like).
    pub spread: f64,
}

impl Solution {
    /// RMS residual in units of the noise: about 1 when the hypothesis and
    /// the noise model are right.
    pub fn normalised_residual(&self) -> f64 {
        if self.dof > 0.0 {
            (self.ssr / self.dof).sqrt()
        } else {
            0.0
        }
    }

    /// `ssr` over its 99.98th percentile under the noise model (normal
    /// approximation, mean + 3.5 standard deviations): above 1, the rows are
    /// inconsistent with their noise.
    pub fn excess(&self) -> f64 {
        let bound = self.dof.max(0.0) + 3.5 * self.spread;
        if bound > 0.0 { self.ssr / bound } else { 0.0 }
    }
}

/// The systematic unknowns β (unit prior; joint-major, three per joint) as
/// the readings estimate them.
#[derive(Debug, Clone)]
pub(super) struct Biases {
    pub beta: [f64; BIASES],
    /// The Cholesky factor of the matrix on the left.
    l: Square,
    p: usize,
    count: usize,
}

impl Biases {
    /// The variance of `q · β`'s estimate: `q̃ᵀ A⁻¹ q̃` (q̃ the point's
    /// coordinates zero), `|L⁻¹ q̃|²` by one forward substitution. With
    /// forgetting, A⁻¹ bounds the sandwich covariance from above.
    pub fn variance(&self, q: &[f64; BIASES]) -> f64 {
        let mut b = [0.0; P];
        b[3..3 + self.count].copy_from_slice(&q[..self.count]);
        let y = forward_substitute(&self.l, self.p, &b);
        y[..self.p].iter().map(|v| v * v).sum()
    }
}

impl Information {
    /// Empty information for a finger of `links` links (≤ MAX_LINKS); with
    /// `rolling_sd` > 0 (m), the contact may roll on an object of radius
    /// about that (the prior's 1σ).
    pub fn new(links: usize, rolling_sd: f64) -> Information {
        let biases = 3 * links.min(MAX_LINKS);
        let rolling_precision =
            (rolling_sd > 0.0 && rolling_sd.is_finite()).then(|| rolling_sd.powi(-2));
        Information {
            p: 3 + biases + usize::from(rolling_precision.is_some()),
            biases,
            rolling_precision,
            h: [[0.0; P]; P],
            g: [0.0; P],
            s: 0.0,
            m: 0.0,
            m2: 0.0,
            w: [[0.0; P]; P],
            ea: Matrix4::zeros(),
            eb: Vector4::zeros(),
            gn: Matrix3::zeros(),
            gb: Vector3::zeros(),
            gs: 0.0,
            gw: 0.0,
            // Sized by the first reading (`size_blind`).
            blind: Vec::new(),
            blind_at_zero: Vec::new(),
            blind_dir: Vec::new(),
            theta_sum: Vec::new(),
            theta_weight: 0.0,
        }
    }

    /// Multiplies the weight of everything so far by `lambda` (the white
    /// score covariance by `lambda²`).
    pub fn forget(&mut self, lambda: f64) {
        if lambda == 1.0 {
            return;
        }
        let p = self.p;
        for i in 0..p {
            for j in 0..p {
                self.h[i][j] *= lambda;
                self.w[i][j] *= lambda * lambda;
            }
            self.g[i] *= lambda;
        }
        self.s *= lambda;
        self.m *= lambda;
        self.m2 *= lambda * lambda;
        self.ea *= lambda;
        self.eb *= lambda;
        self.gn *= lambda;
        self.gb *= lambda;
        self.gs *= lambda;
        self.gw *= lambda;
        for col in self.blind.iter_mut().chain(self.blind_at_zero.iter_mut()) {
            for v in col.iter_mut().take(p) {
                *v *= lambda;
            }
        }
        for t in self.theta_sum.iter_mut() {
            for v in t.iter_mut() {
                *v *= lambda;
            }
        }
        self.theta_weight *= lambda;
    }

    /// One whitened row `h · x = d`.
    fn push(&mut self, h: &[f64; P], d: f64) {
        let p = self.p;
        for i in 0..p {
            if h[i] == 0.0 {
                continue;
            }
            for j in 0..p {
                let v = h[i] * h[j];
                self.h[i][j] += v;
                self.w[i][j] += v;
            }
            self.g[i] += h[i] * d;
        }
        self.s += d * d;
    }

    /// Adds one reading's rows, whitened at `at`; `theta` are the
    /// deflections of the finger's joints (joint 0 on: those up to the
    /// contacted link carry the rows, those distal to it must be
    /// undeflected). `noise` has one entry per joint of the finger.
    /// Returns the face row's standard deviation (m), or `None` when the
    /// rows' covariance is not positive definite (nothing added).
    pub fn add(
        &mut self,
        rows: &Rows,
        at: &Vector3<f64>,
        noise: &[JointNoise],
        theta: &[Vector3<f64>],
        w: &Weighting,
    ) -> Option<f64> {
        let m = rows.m;
        let nj = rows.joints;
        let distal_theta = theta.get(nj..).unwrap_or(&[]);
        let mut jac = [[Vector3::zeros(); MAX_LINKS]; MAX_ROWS];
        for (r, row) in jac.iter_mut().enumerate().take(m) {
            for (i, slot) in row.iter_mut().enumerate().take(nj) {
                *slot = rows.residual_jacobian(r, i, at);
            }
        }
        let mut white = [Vector3::zeros(); MAX_LINKS];
        let mut sys = [Vector3::zeros(); MAX_LINKS];
        let mut blind = [Vector3::zeros(); MAX_LINKS];
        for (i, n) in noise.iter().enumerate().take(MAX_LINKS) {
            white[i] = n.white_var();
            sys[i] = Vector3::from(n.systematic);
            blind[i] = Vector3::from(n.blind);
        }
        // White noise and the varying share of the systematic one (at least
        // a millionth of its variance, so that no row is infinitely certain).
        let share = w.varying_share.powi(2).max(1e-6);
        let mut floor = [Vector3::zeros(); MAX_LINKS];
        for i in 0..nj {
            floor[i] = white[i] + sys[i].component_mul(&sys[i]) * share;
        }
        let mut cov = [[0.0; MAX_ROWS]; MAX_ROWS];
        for r in 0..m {
            for q in 0..=r {
                let v: f64 = (0..nj)
                    .map(|i| jac[r][i].component_mul(&floor[i]).dot(&jac[q][i]))
                    .sum();
                cov[r][q] = v;
                cov[q][r] = v;
            }
        }
        // The contact's own uncertainty (surface) moves every row by a · δx;
        // the weight point's error moves the systematic terms, linearised
        // at it, by (Da D β) · δx.
        let point_var = w.surface.powi(2) + w.at_sd.powi(2);
        for (r, row) in cov.iter_mut().enumerate().take(m) {
            let carried: f64 = (0..nj)
                .map(|i| (rows.da[r][i] * Matrix3::from_diagonal(&sys[i])).norm_squared())
                .sum();
            row[r] += rows.a[r].norm_squared() * w.surface.powi(2)
                + carried * point_var
                + row[r] * 1e-12
                + 1e-300;
        }
        let face_sd = cov[0][0].sqrt();
        // This reading's rows summed per joint and error axis, T_x.
        let mut score = [[[0.0; P]; 3]; MAX_LINKS];
        let li = lower_inverse(&cholesky(&cov, m)?, m);
        let whiten =
            |r: usize, f: &dyn Fn(usize) -> f64| -> f64 { (0..=r).map(|k| li[r][k] * f(k)).sum() };
        for r in 0..m {
            let mut h = [0.0; P];
            let a = Vector3::from_fn(|x, _| whiten(r, &|k| rows.a[k][x]));
            h[..3].copy_from_slice(a.as_slice());
            if self.rolling_precision.is_some() {
                h[3 + self.biases] = whiten(r, &|k| rows.b[k]);
            }
            let rolling = self.rolling_precision.is_some();
            let mut js = [Vector3::zeros(); MAX_LINKS];
            for i in 0..nj {
                let j = Vector3::from_fn(|x, _| whiten(r, &|k| jac[k][i][x]));
                js[i] = j;
                for x in 0..3 {
                    h[3 + 3 * i + x] = -j[x] * sys[i][x];
                }
                // δ(a, b) per δθ_i, whitened (b only with rolling).
                let da = Matrix4x3::from_fn(|x, y| {
                    if x < 3 {
                        whiten(r, &|k| rows.da[k][i][(x, y)])
                    } else if rolling {
                        whiten(r, &|k| rows.db[k][i][y])
                    } else {
                        0.0
                    }
                });
                let dd = Vector3::from_fn(|x, _| whiten(r, &|k| rows.dd[k][i][x]));
                self.ea += da * Matrix3::from_diagonal(&white[i]) * da.transpose();
                self.eb += da * dd.component_mul(&white[i]);
            }
            self.push(&h, whiten(r, &|k| rows.d[k]));
            for i in 0..nj {
                if blind[i] == Vector3::zeros() {
                    continue;
                }
                for x in 0..3 {
                    let c = js[i][x];
                    if c != 0.0 {
                        for u in 0..self.p {
                            score[i][x][u] += h[u] * c;
                        }
                    }
                }
            }
        }
        // The blind term needs every carrying joint's deflection (it is
        // left out of a reading without them: its mean would not match).
        if theta.len() >= nj {
            self.size_blind();
            self.add_blind(&score[..nj], &blind[..nj], theta);
            for (sum, t) in self.theta_sum.iter_mut().zip(&theta[..nj]) {
                for (s, v) in sum.iter_mut().zip(t.iter()) {
                    *s += v;
                }
            }
            self.theta_weight += 1.0;
        }
        let mut added = m as f64;
        for (j, theta) in distal_theta.iter().enumerate() {
            let joint = nj + j;
            if joint >= MAX_LINKS {
                break;
            }
            for x in 0..3 {
                let sd = (white[joint][x] + sys[joint][x].powi(2) * share + DISTAL_FLOOR).sqrt();
                let mut h = [0.0; P];
                h[3 + 3 * joint + x] = -sys[joint][x] / sd;
                self.push(&h, -theta[x] / sd);
                added += 1.0;
            }
        }
        self.m += added;
        self.m2 += added;
        let (n, d) = (rows.a[0], rows.d[0]);
        self.gn += n * n.transpose();
        self.gb += n * d;
        self.gs += d * d;
        self.gw += 1.0;
        Some(face_sd)
    }

    /// The blind term's sums at their sizes (empty when new, and in a state
    /// saved before they existed).
    fn size_blind(&mut self) {
        let links = self.biases / 3;
        if self.blind.len() != 9 * links
            || self.blind_at_zero.len() != 3 * links
            || self.blind_dir.len() != links
            || self.theta_sum.len() != links
        {
            self.blind = vec![[0.0; P]; 9 * links];
            self.blind_at_zero = vec![[0.0; P]; 3 * links];
            self.blind_dir = vec![[0.0; 3]; links];
            self.theta_sum = vec![[0.0; 3]; links];
            self.theta_weight = 0.0;
        }
    }

    /// One reading's share of the calibrations' blind spot: `score[i][x]`
    /// the sum of its whitened rows times their coefficient of joint i's
    /// deflection error on axis x, `blind[i]` that joint's blind
    /// combination, `theta` every joint's deflection in this reading (at
    /// least one per entry of `score`; the sums sized by `size_blind`).
    fn add_blind(
        &mut self,
        score: &[[[f64; P]; 3]],
        blind: &[Vector3<f64>],
        theta: &[Vector3<f64>],
    ) {
        let p = self.p;
        for (i, ((t_i, n), t)) in score.iter().zip(blind).zip(theta).enumerate() {
            // The latest combination, zero included (the term then ends).
            self.blind_dir[i] = (*n).into();
            if *n == Vector3::zeros() {
                continue;
            }
            for (x, tx) in t_i.iter().enumerate() {
                for u in 0..p {
                    self.blind_at_zero[3 * i + x][u] += tx[u];
                }
                for y in 0..3 {
                    let col = &mut self.blind[9 * i + 3 * x + y];
                    for u in 0..p {
                        col[u] += tx[u] * t[y];
                    }
                }
            }
        }
    }

    /// RMS distance of `x` from the face planes (forgetting-weighted), m.
    pub fn geometric_residual(&self, x: &Vector3<f64>) -> f64 {
        if self.gw <= 0.0 {
            return 0.0;
        }
        let q = x.dot(&(self.gn * x)) - 2.0 * self.gb.dot(x) + self.gs;
        (q.max(0.0) / self.gw).sqrt()
    }

    /// The prior precision of unknown `i`: 1 for a bias, 1/σ_ρ² for the
    /// rolling radius, none for the point.
    fn prior(&self, i: usize) -> f64 {
        if i < 3 {
            0.0
        } else if i < 3 + self.biases {
            1.0
        } else {
            self.rolling_precision.unwrap_or(0.0)
        }
    }

    /// The matrix on the left (prior and corrections added) factored, the
    /// solution x, and the point block's scale; `None` where it is not
    /// positive definite.
    fn factor(&self) -> Option<(Square, [f64; P], f64)> {
        let p = self.p;
        let mut a = self.h;
        for (i, row) in a.iter_mut().enumerate().take(p).skip(3) {
            row[i] += self.prior(i);
        }
        let mut rhs = self.g;
        let rho = self.rolling_precision.map(|_| 3 + self.biases);
        // The corrections on (c, ρ): indices 0..3 and, with rolling, ρ's.
        let at = |i: usize| if i < 3 { Some(i) } else { rho };
        for u in 0..4 {
            let Some(i) = at(u) else { continue };
            for v in 0..4 {
                let Some(j) = at(v) else { continue };
                a[i][j] -= self.ea[(u, v)];
            }
            rhs[i] -= self.eb[u];
        }
        // The point's block must be well posed on its own scale.
        let scale = (0..3).map(|i| a[i][i]).fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return None;
        }
        let l = cholesky(&a, p)?;
        let x = cholesky_solve(&l, p, &rhs);
        Some((l, x, scale))
    }

    /// The calibrations' errors as the readings see them: the systematic
    /// unknowns β at the solution, and the factor that gives the variance
    /// of any combination of them. `None` where [`Self::solve`] has no
    /// solution.
    pub fn biases(&self) -> Option<Biases> {
        let (l, x, _) = self.factor()?;
        let mut beta = [0.0; BIASES];
        beta[..self.biases].copy_from_slice(&x[3..3 + self.biases]);
        Some(Biases {
            beta,
            l,
            p: self.p,
            count: self.biases,
        })
    }

    /// The contact and its covariance, at the face normal `normal` (world)
    /// of the latest reading when rolling is modelled; `None` while the
    /// information does not fix all three coordinates (also when the
    /// correction for noisy regressors takes away what looked like
    /// information: that was the noise's own).
    pub fn solve(&self, normal: &Vector3<f64>) -> Option<Solution> {
        let p = self.p;
        let (l, x, scale) = self.factor()?;
        let rho = self.rolling_precision.map(|_| 3 + self.biases);
        // The contact is the centre less ρ n (the point itself without
        // rolling): J x with J = (I, −n) on (o, ρ).
        let jrow = |i: usize| -> [f64; P] {
            let mut j = [0.0; P];
            j[i] = 1.0;
            if let Some(r) = rho {
                j[r] = -normal[i];
            }
            j
        };
        let point = Vector3::from_fn(|i, _| {
            let j = jrow(i);
            (0..p).map(|u| j[u] * x[u]).sum()
        });
        // Covariance of the contact: J A⁻¹ (W + P) A⁻¹ Jᵀ.
        // A is symmetric: the rows of J A⁻¹ are A⁻¹ Jᵀ's columns.
        let left: [[f64; P]; 3] = std::array::from_fn(|i| cholesky_solve(&l, p, &jrow(i)));
        // (W + P) Jᵀ-side first: p × 3, then the 3 × 3 product.
        let mut mid_left = [[0.0; 3]; P];
        for (u, row) in mid_left.iter_mut().enumerate().take(p) {
            for (i, slot) in row.iter_mut().enumerate() {
                let mut v = self.prior(u) * left[i][u];
                for w in 0..p {
                    v += self.w[u][w] * left[i][w];
                }
                *slot = v;
            }
        }
        let mut covariance =
            Matrix3::from_fn(|i, k| (0..p).map(|u| left[i][u] * mid_left[u][k]).sum::<f64>());
        // A point block below 1e-12 of its scale is not determined (by the
        // rows' own information: the blind term only widens the radius).
        let own = covariance.trace();
        if !(own.is_finite() && own >= 0.0) || own * scale > 1e12 {
            return None;
        }
        covariance += self.blind_covariance(&left);
        let trace = covariance.trace();
        if !(trace.is_finite() && trace >= 0.0) {
            return None;
        }
        let mut ssr = self.s;
        for i in 0..p {
            ssr -= 2.0 * self.g[i] * x[i];
            let hx: f64 = (0..p).map(|j| self.h[i][j] * x[j]).sum();
            ssr += x[i] * hx;
            ssr += self.prior(i) * x[i] * x[i];
        }
        Some(Solution {
            point,
            covariance,
            radius: trace.sqrt(),
            ssr: ssr.max(0.0),
            dof: self.m - 3.0,
            spread: (2.0 * self.m2).sqrt(),
        })
    }
}

impl Information {
    /// The point's covariance from the calibrations' blind spot, `left` the
    /// rows of `J A⁻¹`.
    ///
    /// Two sensors per joint see two combinations of its three axes: a
    /// deflection change along the third is read as none, so that part of
    /// the calibration error follows the motion (in the simulator a distal
    /// press that abducted the base by 0.25° RMS while rocking was read
    /// with an error of −0.95 times that change). It is neither constant
    /// over the contact (the systematic unknowns) nor new every reading (the
    /// white rows, which average it away), so it is not estimated; it
    /// enters the covariance as an error `M_i (θ_k − θ̄_i)` of joint i in
    /// reading k, θ̄_i the deflection's (forgetting-weighted) mean over the
    /// contact and θ_k the *measured* deflection, with the entries of M_i
    /// independent and of standard deviation `n_x n_y`, n the joint's blind
    /// combination ([`JointNoise::blind`]). The change the sensors miss
    /// comes with the change they see (the same load makes both), so it is
    /// bounded by the measured excursion: on the axes of the blind
    /// combination the error may be as large as the excursion on them, the
    /// signs unknown. (The error itself is `−n nᵀ` times the *true*
    /// excursion, which the measurement hardly shows along n; the
    /// independent entries are a bound, not that matrix.) The estimate's
    /// error from it is `A⁻¹ Σ_xy M_xy B_xy`,
    /// `B_xy = Σ_k λ^k h_k j_k[x] (θ_k − θ̄)[y]`.
    fn blind_covariance(&self, left: &[[f64; P]; 3]) -> Matrix3<f64> {
        let mut out = Matrix3::zeros();
        if self.theta_weight <= 0.0 {
            return out;
        }
        for (k, b) in self.blind.iter().enumerate() {
            let (i, x, y) = (k / 9, (k / 3) % 3, k % 3);
            let (Some(n), Some(b0), Some(t)) = (
                self.blind_dir.get(i),
                self.blind_at_zero.get(3 * i + x),
                self.theta_sum.get(i),
            ) else {
                continue;
            };
            let sd = n[x] * n[y];
            if sd == 0.0 {
                continue;
            }
            let mean = t[y] / self.theta_weight;
            let u = Vector3::from_fn(|r, _| {
                (0..self.p)
                    .map(|w| left[r][w] * (b[w] - mean * b0[w]))
                    .sum::<f64>()
            }) * sd;
            out += u * u.transpose();
        }
        out
    }
}

/// Cholesky factor L (lower) of the leading m×m block; `None` unless
/// positive definite.
fn cholesky<const N: usize>(s: &[[f64; N]; N], m: usize) -> Option<[[f64; N]; N]> {
    let mut l = [[0.0; N]; N];
    for j in 0..m {
        let d = s[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        l[j][j] = d.sqrt();
        for i in j + 1..m {
            let v = s[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            l[i][j] = v / l[j][j];
        }
    }
    Some(l)
}

/// The solution x of `L Lᵀ x = b` on the leading m entries (L from
/// [`cholesky`]).
fn cholesky_solve<const N: usize>(l: &[[f64; N]; N], m: usize, b: &[f64; N]) -> [f64; N] {
    let y = forward_substitute(l, m, b);
    let mut x = [0.0; N];
    for i in (0..m).rev() {
        let v = y[i] - (i + 1..m).map(|k| l[k][i] * x[k]).sum::<f64>();
        x[i] = v / l[i][i];
    }
    x
}

/// The solution y of `L y = b` on the leading m entries (L lower
/// triangular).
fn forward_substitute<const N: usize>(l: &[[f64; N]; N], m: usize, b: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for i in 0..m {
        let v = b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>();
        y[i] = v / l[i][i];
    }
    y
}

/// The inverse of a lower-triangular m×m L (itself lower triangular).
fn lower_inverse<const N: usize>(l: &[[f64; N]; N], m: usize) -> [[f64; N]; N] {
    let mut inv = [[0.0; N]; N];
    for i in 0..m {
        inv[i][i] = 1.0 / l[i][i];
        for j in 0..i {
            let v: f64 = (j..i).map(|k| l[i][k] * inv[k][j]).sum();
            inv[i][j] = -v / l[i][i];
        }
    }
    inv
}

/// The inverse of the leading m×m block of a symmetric positive definite
/// matrix, `(L⁻¹)ᵀ L⁻¹` (the check of [`cholesky`] and [`lower_inverse`]).
#[cfg(test)]
fn spd_inverse<const N: usize>(a: &[[f64; N]; N], m: usize) -> Option<[[f64; N]; N]> {
    let li = lower_inverse(&cholesky(a, m)?, m);
    let mut inv = [[0.0; N]; N];
    for i in 0..m {
        for j in 0..=i {
            let v: f64 = (i..m).map(|k| li[k][i] * li[k][j]).sum();
            inv[i][j] = v;
            inv[j][i] = v;
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_and_inverses_of_a_known_matrix() {
        // [[4,2,0],[2,5,1],[0,1,3]] = L Lᵀ with L = [[2,0,0],[1,2,0],[0,0.5,√2.75]].
        let mut s = [[0.0; 3]; 3];
        s[0] = [4.0, 2.0, 0.0];
        s[1] = [2.0, 5.0, 1.0];
        s[2] = [0.0, 1.0, 3.0];
        let l = cholesky(&s, 3).unwrap();
        assert_eq!(l[0][0], 2.0);
        assert_eq!(l[1][0], 1.0);
        assert_eq!(l[1][1], 2.0);
        assert_eq!(l[2][1], 0.5);
        assert!((l[2][2] - 2.75f64.sqrt()).abs() < 1e-15);
        let li = lower_inverse(&l, 3);
        let inv = spd_inverse(&s, 3).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| li[i][k] * l[k][j]).sum();
                assert!((p - f64::from(u8::from(i == j))).abs() < 1e-15);
                let q: f64 = (0..3).map(|k| s[i][k] * inv[k][j]).sum();
                assert!((q - f64::from(u8::from(i == j))).abs() < 1e-14);
            }
        }
        // [4,2,0;2,5,1;0,1,3] (1, −1, 2)ᵀ = (2, −1, 5)ᵀ.
        let x = cholesky_solve(&l, 3, &[2.0, -1.0, 5.0]);
        for (got, want) in x.iter().zip([1.0, -1.0, 2.0]) {
            assert!((got - want).abs() < 1e-14, "{x:?}");
        }
        s[2][2] = -1.0;
        assert!(cholesky(&s, 3).is_none());
    }
}
