//! The constant-size information of many readings' rows about one contact
//! point, with exponential forgetting, and its solution with a covariance
//! (see [`super::live`] for the derivation).
//!
//! Per reading the rows are whitened by their noise covariance
//! `S = Σ_i J_i Σ_i J_iᵀ` (J_i the rows' residual Jacobians at the weight
//! point, Σ_i = diag(σ_i²) the deflection noise of joint i, white plus
//! systematic), `S = L Lᵀ`, `ã = L⁻¹ a`, and summed:
//!
//! ```text
//!   A = Σ λ^k ã ãᵀ    b = Σ λ^k ã d̃    s = Σ λ^k d̃²    m = Σ λ^k rows
//!   E_A = Σ λ^k D̃a Σw D̃aᵀ,  E_b = Σ λ^k D̃a Σw D̃d      (errors in the regressors)
//!   B_i = Σ λ^k ã J̃_iᵀ                                 (a bias δθ_i moves the score)
//!   C  = Σ λ^2k (Σ_i B_ik Σw_i B_ikᵀ)                    (white noise of the score)
//! ```
//!
//! with k the reading's age. The point solves `(A − E_A) c = b − E_b`, its
//! covariance is the sandwich `(A − E_A)⁻¹ (C + Σ_i B_i Σs_i B_iᵀ) (A −
//! E_A)⁻¹`, and the weighted residual `s − 2 bᵀc + cᵀ A c` has about
//! `m − 3` degrees of freedom and, for rows of unit variance, a standard
//! deviation of `√(2 Σ λ^2k rows)`. Positions relative to the reference
//! origin.

use nalgebra::{Matrix3, Vector3};

use super::constraints::{MAX_LINKS, MAX_ROWS, Rows};
use super::sym::Sym3;

/// The noise of one joint's deflection, 1σ per axis of its rotation vector,
/// rad: `white` is independent from reading to reading, `systematic` is the
/// same in every reading of a contact (a calibration error).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointNoise {
    pub white: [f64; 3],
    pub systematic: [f64; 3],
}

impl JointNoise {
    /// White noise only, the same on every axis.
    pub fn white(sigma: f64) -> JointNoise {
        JointNoise {
            white: [sigma; 3],
            systematic: [0.0; 3],
        }
    }

    fn total_var(&self, k: usize) -> f64 {
        self.white[k].powi(2) + self.systematic[k].powi(2)
    }

    fn white_var(&self) -> Vector3<f64> {
        Vector3::from(self.white.map(|s| s * s))
    }

    fn systematic_var(&self) -> Vector3<f64> {
        Vector3::from(self.systematic.map(|s| s * s))
    }
}

/// `m · diag(v) · nᵀ` for 3×3 m, n.
fn scaled_outer(m: &Matrix3<f64>, v: &Vector3<f64>, n: &Matrix3<f64>) -> Matrix3<f64> {
    m * Matrix3::from_diagonal(v) * n.transpose()
}

/// The accumulated information of one face hypothesis.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Information {
    a: Matrix3<f64>,
    b: Vector3<f64>,
    s: f64,
    m: f64,
    /// Σ λ^2k rows: the spread of the residual under forgetting.
    m2: f64,
    ea: Matrix3<f64>,
    eb: Vector3<f64>,
    c: Matrix3<f64>,
    bias: [Matrix3<f64>; MAX_LINKS],
    /// Unweighted face planes (for the geometric residual): Σ n nᵀ, Σ n d,
    /// Σ d², Σ 1.
    gn: Matrix3<f64>,
    gb: Vector3<f64>,
    gs: f64,
    gw: f64,
}

/// What the information says about the point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Solution {
    /// Relative to the reference origin, m.
    pub point: Vector3<f64>,
    pub covariance: Matrix3<f64>,
    /// √trace(covariance), m: the RMS of the point's error.
    pub radius: f64,
    /// The weighted squared residual at `point`.
    pub ssr: f64,
    /// Rows less the three coordinates (effective, with forgetting).
    pub dof: f64,
    /// The standard deviation of `ssr` under the noise model (χ²-like,
    /// `√(2 Σ λ^2k rows)`).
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

/// The relative rank tolerance of the 3×3 solves.
const RANK_TOL: f64 = 1e-12;

impl Information {
    pub fn new() -> Information {
        Information {
            a: Matrix3::zeros(),
            b: Vector3::zeros(),
            s: 0.0,
            m: 0.0,
            m2: 0.0,
            ea: Matrix3::zeros(),
            eb: Vector3::zeros(),
            c: Matrix3::zeros(),
            bias: [Matrix3::zeros(); MAX_LINKS],
            gn: Matrix3::zeros(),
            gb: Vector3::zeros(),
            gs: 0.0,
            gw: 0.0,
        }
    }

    /// Multiplies the weight of everything so far by `lambda` (the white
    /// score covariance by `lambda²`).
    pub fn forget(&mut self, lambda: f64) {
        if lambda == 1.0 {
            return;
        }
        self.a *= lambda;
        self.b *= lambda;
        self.s *= lambda;
        self.m *= lambda;
        self.m2 *= lambda * lambda;
        self.ea *= lambda;
        self.eb *= lambda;
        self.c *= lambda * lambda;
        for b in &mut self.bias {
            *b *= lambda;
        }
        self.gn *= lambda;
        self.gb *= lambda;
        self.gs *= lambda;
        self.gw *= lambda;
    }

    /// Adds one reading's rows, whitened at `at`; `distal_*` are the
    /// deflections and noise of the joints distal to the contacted link,
    /// which must be zero. `surface` (m) is added in quadrature to the face
    /// row's noise. Returns the face row's standard deviation (m), or `None`
    /// when the rows' covariance is not positive definite (nothing added).
    pub fn add(
        &mut self,
        rows: &Rows,
        at: &Vector3<f64>,
        noise: &[JointNoise],
        distal_theta: &[Vector3<f64>],
        distal_noise: &[JointNoise],
        surface: f64,
    ) -> Option<f64> {
        let m = rows.m;
        let nj = rows.joints;
        // Residual Jacobians and their covariance.
        let mut jac = [[Vector3::zeros(); MAX_LINKS]; MAX_ROWS];
        for (r, row) in jac.iter_mut().enumerate().take(m) {
            for (i, slot) in row.iter_mut().enumerate().take(nj) {
                *slot = rows.residual_jacobian(r, i, at);
            }
        }
        let mut tot = [Vector3::zeros(); MAX_LINKS];
        let mut white = [Vector3::zeros(); MAX_LINKS];
        for (i, n) in noise[..nj].iter().enumerate() {
            tot[i] = Vector3::new(n.total_var(0), n.total_var(1), n.total_var(2));
            white[i] = n.white_var();
        }
        let mut cov = [[0.0; MAX_ROWS]; MAX_ROWS];
        for r in 0..m {
            for q in 0..=r {
                let v: f64 = (0..nj)
                    .map(|i| jac[r][i].component_mul(&tot[i]).dot(&jac[q][i]))
                    .sum();
                cov[r][q] = v;
                cov[q][r] = v;
            }
        }
        // The weight point itself is uncertain by the surface noise: every
        // row's residual gets |a|² s² (for the face row, s²).
        for (r, row) in cov.iter_mut().enumerate().take(m) {
            row[r] += rows.a[r].norm_squared() * surface * surface + row[r] * 1e-12 + 1e-300;
        }
        let face_sd = cov[0][0].sqrt();
        let li = lower_inverse(&cholesky(&cov, m)?, m);
        let whiten = |r: usize, f: &dyn Fn(usize) -> f64| -> f64 {
            (0..=r).map(|k| li[r][k] * f(k)).sum()
        };
        let mut score_jac = [Matrix3::zeros(); MAX_LINKS];
        for r in 0..m {
            let a = Vector3::from_fn(|x, _| whiten(r, &|k| rows.a[k][x]));
            let d = whiten(r, &|k| rows.d[k]);
            self.a += a * a.transpose();
            self.b += a * d;
            self.s += d * d;
            for i in 0..nj {
                let j = Vector3::from_fn(|x, _| whiten(r, &|k| jac[k][i][x]));
                score_jac[i] += a * j.transpose();
                let da = Matrix3::from_fn(|x, y| whiten(r, &|k| rows.da[k][i][(x, y)]));
                let dd = Vector3::from_fn(|x, _| whiten(r, &|k| rows.dd[k][i][x]));
                self.ea += scaled_outer(&da, &white[i], &da);
                self.eb += da * dd.component_mul(&white[i]);
            }
        }
        let mut added = m as f64;
        for i in 0..nj {
            self.bias[i] += score_jac[i];
            self.c += scaled_outer(&score_jac[i], &white[i], &score_jac[i]);
        }
        for (theta, n) in distal_theta.iter().zip(distal_noise) {
            for k in 0..3 {
                self.s += theta[k] * theta[k] / n.total_var(k).max(1e-300);
            }
            added += 3.0;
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

    /// RMS distance of `x` from the face planes (forgetting-weighted), m.
    pub fn geometric_residual(&self, x: &Vector3<f64>) -> f64 {
        if self.gw <= 0.0 {
            return 0.0;
        }
        let q = x.dot(&(self.gn * x)) - 2.0 * self.gb.dot(x) + self.gs;
        (q.max(0.0) / self.gw).sqrt()
    }

    /// The point and its covariance, with the systematic noise `noise`
    /// (one per joint); `None` while the information does not fix all three
    /// coordinates. The correction for noisy regressors is used when it
    /// would make the system singular: then what looked like information is
    /// the noise's own, and the point is not determined.
    pub fn solve(&self, noise: &[JointNoise]) -> Option<Solution> {
        let inv = Sym3::from_matrix(&(self.a - self.ea))
            .inverse(RANK_TOL)?
            .to_matrix();
        let point = inv * (self.b - self.eb);
        let mut score = self.c;
        for (b, n) in self.bias.iter().zip(noise) {
            score += scaled_outer(b, &n.systematic_var(), b);
        }
        let covariance = inv * score * inv;
        let ssr = (self.s - 2.0 * self.b.dot(&point) + point.dot(&(self.a * point))).max(0.0);
        Some(Solution {
            point,
            covariance,
            radius: covariance.trace().max(0.0).sqrt(),
            ssr,
            dof: self.m - 3.0,
            spread: (2.0 * self.m2).sqrt(),
        })
    }
}

/// Cholesky factor L (lower) of the leading m×m block; `None` unless
/// positive definite.
fn cholesky(s: &[[f64; MAX_ROWS]; MAX_ROWS], m: usize) -> Option<[[f64; MAX_ROWS]; MAX_ROWS]> {
    let mut l = [[0.0; MAX_ROWS]; MAX_ROWS];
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

/// The inverse of a lower-triangular m×m L (itself lower triangular).
fn lower_inverse(l: &[[f64; MAX_ROWS]; MAX_ROWS], m: usize) -> [[f64; MAX_ROWS]; MAX_ROWS] {
    let mut inv = [[0.0; MAX_ROWS]; MAX_ROWS];
    for i in 0..m {
        inv[i][i] = 1.0 / l[i][i];
        for j in 0..i {
            let v: f64 = (j..i).map(|k| l[i][k] * inv[k][j]).sum();
            inv[i][j] = -v / l[i][i];
        }
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_and_lower_inverse_of_a_known_matrix() {
        // [[4,2,0],[2,5,1],[0,1,3]] = L Lᵀ with L = [[2,0,0],[1,2,0],[0,0.5,√2.75]].
        let mut s = [[0.0; MAX_ROWS]; MAX_ROWS];
        s[0][0] = 4.0;
        s[0][1] = 2.0;
        s[1][0] = 2.0;
        s[1][1] = 5.0;
        s[1][2] = 1.0;
        s[2][1] = 1.0;
        s[2][2] = 3.0;
        let l = cholesky(&s, 3).unwrap();
        assert_eq!(l[0][0], 2.0);
        assert_eq!(l[1][0], 1.0);
        assert_eq!(l[1][1], 2.0);
        assert_eq!(l[2][1], 0.5);
        assert!((l[2][2] - 2.75f64.sqrt()).abs() < 1e-15);
        let li = lower_inverse(&l, 3);
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| li[i][k] * l[k][j]).sum();
                assert!((p - f64::from(u8::from(i == j))).abs() < 1e-15);
            }
        }
        s[2][2] = -1.0;
        assert!(cholesky(&s, 3).is_none());
    }
}
