//! Least squares for A in `θ = A φ(ΔV)`: streaming normal equations with
//! column scaling, Cholesky, and rank-revealing fallbacks.
//!
//! Scaling: with D = diag(column RMS of Φ), the scaled design `Φ D⁻¹` has unit
//! RMS columns; its Gram is `D⁻¹ G D⁻¹`, so the scaling is applied after
//! accumulation and costs nothing per sample. The reported condition number
//! is that of the scaled design, `sqrt(λmax / λmin)` of the scaled Gram.
//!
//! Accumulation is two-level (blocks of [`BLOCK`] samples summed into a
//! total) so that rounding grows with `BLOCK + n / BLOCK` rather than `n`.

use nalgebra::{Cholesky, DMatrix, SVD, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::CalibrationError;
use super::apply::{Calibration, check_rest};
use super::features::FeatureSet;

/// Scaled-design condition number above which the normal equations are not
/// trusted (they square it: 1e6 → 1e12, leaving ~4 significant digits) and a
/// rank-revealing solve is used instead.
pub const MAX_CHOLESKY_CONDITION: f64 = 1e6;

/// Samples per inner accumulation block.
pub const BLOCK: usize = 1024;

/// How the least-squares system was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SolveMethod {
    /// Cholesky of the scaled Gram (well conditioned).
    Cholesky,
    /// SVD of the scaled design matrix (ill conditioned, data in memory).
    Svd,
    /// Truncated eigen pseudo-inverse of the scaled Gram (ill conditioned,
    /// streaming).
    Eigen,
}

/// A fitted calibration and how well posed the fit was.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFit {
    pub calibration: Calibration,
    /// Condition number of the column-scaled design matrix (∞ if singular).
    pub condition_number: f64,
    /// Numerical rank of the scaled design (= m unless a fallback truncated).
    pub rank: usize,
    pub method: SolveMethod,
    pub n_samples: usize,
}

/// The sums of the normal equations.
#[derive(Debug, Clone, PartialEq)]
struct Sums {
    /// ΦᵀΦ, m×m row-major; only the upper triangle is accumulated.
    gram: Vec<f64>,
    /// ΦᵀY, m×3 row-major.
    aty: Vec<f64>,
    /// YᵀY, 3×3.
    yty: [[f64; 3]; 3],
    /// Σ φ_k.
    col_sums: Vec<f64>,
}

impl Sums {
    fn zeros(m: usize) -> Sums {
        Sums {
            gram: vec![0.0; m * m],
            aty: vec![0.0; m * 3],
            yty: [[0.0; 3]; 3],
            col_sums: vec![0.0; m],
        }
    }

    fn add(&mut self, o: &Sums) {
        let pairs = [(&mut self.gram, &o.gram), (&mut self.aty, &o.aty)];
        for (a, b) in pairs {
            a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        }
        self.col_sums
            .iter_mut()
            .zip(&o.col_sums)
            .for_each(|(x, y)| *x += y);
        for i in 0..3 {
            for j in 0..3 {
                self.yty[i][j] += o.yty[i][j];
            }
        }
    }

    fn clear(&mut self) {
        self.gram.fill(0.0);
        self.aty.fill(0.0);
        self.col_sums.fill(0.0);
        self.yty = [[0.0; 3]; 3];
    }

    #[inline]
    fn push(&mut self, phi: &[f64], y: &[f64; 3]) {
        let m = phi.len();
        for i in 0..m {
            let pi = phi[i];
            let row = &mut self.gram[i * m..(i + 1) * m];
            for j in i..m {
                row[j] += pi * phi[j];
            }
            let b = &mut self.aty[i * 3..i * 3 + 3];
            b[0] += pi * y[0];
            b[1] += pi * y[1];
            b[2] += pi * y[2];
            self.col_sums[i] += pi;
        }
        for i in 0..3 {
            for j in 0..3 {
                self.yty[i][j] += y[i] * y[j];
            }
        }
    }
}

/// Streaming normal equations of the calibration fit.
///
/// Holds only the m×m Gram, m×3 ΦᵀY, 3×3 YᵀY, column sums and n (twice, for
/// the two-level summation), never the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationAccumulator {
    features: FeatureSet,
    rest: Vec<f64>,
    total: Sums,
    block: Sums,
    in_block: usize,
    n: usize,
    phi: Vec<f64>,
}

/// The column-scaled normal equations and the eigen-decomposition of their
/// matrix.
struct Scaled {
    /// Column RMS (1 for an all-zero column).
    scale: Vec<f64>,
    /// ΦᵀY scaled, m×3.
    rhs: DMatrix<f64>,
    gram: DMatrix<f64>,
    eigen: SymmetricEigen<f64, nalgebra::Dyn>,
    condition: f64,
}

impl CalibrationAccumulator {
    /// An empty accumulator for `features` evaluated at `V − rest`.
    pub fn new(
        features: FeatureSet,
        rest: Vec<f64>,
    ) -> Result<CalibrationAccumulator, CalibrationError> {
        check_rest(&features, &rest)?;
        let m = features.len();
        Ok(CalibrationAccumulator {
            features,
            rest,
            total: Sums::zeros(m),
            block: Sums::zeros(m),
            in_block: 0,
            n: 0,
            phi: vec![0.0; m],
        })
    }

    /// Adds one sample: one voltage per sensor (V) and the true θ (rad).
    pub fn push(&mut self, volts: &[f64], theta: &[f64; 3]) -> Result<(), CalibrationError> {
        if volts.len() != self.rest.len() {
            return Err(CalibrationError::LengthMismatch {
                what: "voltages",
                expected: self.rest.len(),
                got: volts.len(),
            });
        }
        if volts.iter().any(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFinite {
                what: "voltages",
                index: self.n,
            });
        }
        if theta.iter().any(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFinite {
                what: "truth angles",
                index: self.n,
            });
        }
        for k in 0..self.phi.len() {
            self.phi[k] = self.features.feature_relative(k, volts, &self.rest);
        }
        self.block.push(&self.phi, theta);
        self.n += 1;
        self.in_block += 1;
        if self.in_block == BLOCK {
            self.total.add(&self.block);
            self.block.clear();
            self.in_block = 0;
        }
        Ok(())
    }

    /// Adds another accumulator's samples (same features and rest).
    pub fn merge(&mut self, other: &CalibrationAccumulator) -> Result<(), CalibrationError> {
        if other.features != self.features {
            return Err(CalibrationError::Incompatible {
                reason: "different features",
            });
        }
        if other.rest != self.rest {
            return Err(CalibrationError::Incompatible {
                reason: "different rest voltages",
            });
        }
        self.total.add(&other.total);
        self.total.add(&other.block);
        self.n += other.n;
        Ok(())
    }

    /// Samples pushed so far.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Mean of each feature over the samples (V^degree).
    pub fn feature_means(&self) -> Vec<f64> {
        let n = self.n.max(1) as f64;
        let s = self.sums();
        s.col_sums.iter().map(|x| x / n).collect()
    }

    /// Solves with Cholesky, or the truncated eigen pseudo-inverse when the
    /// scaled condition number exceeds [`MAX_CHOLESKY_CONDITION`].
    pub fn solve(&self) -> Result<CalibrationFit, CalibrationError> {
        let scaled = self.scaled()?;
        if let Some(fit) = self.try_cholesky(&scaled)? {
            return Ok(fit);
        }
        let (xs, rank) = eigen_solve(&scaled);
        self.finish(&scaled, &xs, rank, SolveMethod::Eigen, scaled.condition)
    }

    fn sums(&self) -> Sums {
        let mut s = self.total.clone();
        s.add(&self.block);
        s
    }

    fn scaled(&self) -> Result<Scaled, CalibrationError> {
        let m = self.features.len();
        if self.n < m {
            return Err(CalibrationError::InsufficientSamples {
                needed: m,
                got: self.n,
            });
        }
        let s = self.sums();
        let n = self.n as f64;
        let scale: Vec<f64> = (0..m)
            .map(|k| (s.gram[k * m + k] / n).sqrt())
            .map(|d| if d > 0.0 && d.is_finite() { d } else { 1.0 })
            .collect();
        let gram = DMatrix::from_fn(m, m, |i, j| {
            let g = if i <= j {
                s.gram[i * m + j]
            } else {
                s.gram[j * m + i]
            };
            g / (scale[i] * scale[j])
        });
        let rhs = DMatrix::from_fn(m, 3, |k, a| s.aty[k * 3 + a] / scale[k]);
        let eigen = SymmetricEigen::new(gram.clone());
        let lmax = eigen.eigenvalues.max();
        let lmin = eigen.eigenvalues.min();
        if lmax.is_nan() || lmax <= 0.0 {
            return Err(CalibrationError::NoExcitation);
        }
        let condition = if lmin > 0.0 {
            (lmax / lmin).sqrt()
        } else {
            f64::INFINITY
        };
        Ok(Scaled {
            scale,
            rhs,
            gram,
            eigen,
            condition,
        })
    }

    /// The Cholesky solution, or `None` if the system is too ill conditioned.
    fn try_cholesky(&self, sc: &Scaled) -> Result<Option<CalibrationFit>, CalibrationError> {
        if sc.condition > MAX_CHOLESKY_CONDITION {
            return Ok(None);
        }
        match Cholesky::new(sc.gram.clone()) {
            Some(ch) => {
                let xs = ch.solve(&sc.rhs);
                let m = self.features.len();
                self.finish(sc, &xs, m, SolveMethod::Cholesky, sc.condition)
                    .map(Some)
            }
            None => Ok(None),
        }
    }

    /// Unscales the m×3 solution `xs` into A and packages the fit.
    fn finish(
        &self,
        sc: &Scaled,
        xs: &DMatrix<f64>,
        rank: usize,
        method: SolveMethod,
        condition_number: f64,
    ) -> Result<CalibrationFit, CalibrationError> {
        let rows: Vec<Vec<f64>> = (0..3)
            .map(|a| {
                (0..self.features.len())
                    .map(|k| xs[(k, a)] / sc.scale[k])
                    .collect()
            })
            .collect();
        let calibration = Calibration::new(self.features.clone(), &rows, self.rest.clone())
            .map_err(|e| CalibrationError::SolveFailed {
                reason: e.to_string(),
            })?;
        Ok(CalibrationFit {
            calibration,
            condition_number,
            rank,
            method,
            n_samples: self.n,
        })
    }
}

/// Pseudo-inverse of the scaled Gram keeping eigenvalues above
/// `λmax / MAX_CHOLESKY_CONDITION²`: the solution restricted to the subspace
/// the normal equations resolve as well as the Cholesky path does.
fn eigen_solve(sc: &Scaled) -> (DMatrix<f64>, usize) {
    let lmax = sc.eigen.eigenvalues.max();
    let cut = lmax / (MAX_CHOLESKY_CONDITION * MAX_CHOLESKY_CONDITION);
    let m = sc.gram.nrows();
    let mut xs = DMatrix::zeros(m, 3);
    let mut rank = 0;
    for (i, &l) in sc.eigen.eigenvalues.iter().enumerate() {
        if l > cut {
            let v = sc.eigen.eigenvectors.column(i);
            let coef = v.transpose() * &sc.rhs / l;
            xs += v * coef;
            rank += 1;
        }
    }
    (xs, rank)
}

/// Fits A to in-memory data: `volts` row-major (one row of `rest.len()`
/// voltages per sample), `truth` one θ (rad) per sample.
///
/// Normal equations with Cholesky when well conditioned; otherwise an SVD of
/// the column-scaled design matrix with the LAPACK/numpy rank tolerance
/// `σmax · max(n, m) · ε`.
pub fn fit(
    features: &FeatureSet,
    rest: &[f64],
    volts: &[f64],
    truth: &[[f64; 3]],
) -> Result<CalibrationFit, CalibrationError> {
    let s = rest.len();
    if volts.len() != truth.len() * s {
        return Err(CalibrationError::LengthMismatch {
            what: "voltages (rows × sensors)",
            expected: truth.len() * s,
            got: volts.len(),
        });
    }
    let mut acc = CalibrationAccumulator::new(features.clone(), rest.to_vec())?;
    for (row, t) in volts.chunks_exact(s.max(1)).zip(truth) {
        acc.push(row, t)?;
    }
    let scaled = acc.scaled()?;
    if let Some(fit) = acc.try_cholesky(&scaled)? {
        return Ok(fit);
    }
    let (xs, rank, cond) = svd_solve(&acc, &scaled, volts, truth)?;
    acc.finish(&scaled, &xs, rank, SolveMethod::Svd, cond)
}

/// SVD of the scaled design; returns (solution m×3, rank, σmax/σmin).
fn svd_solve(
    acc: &CalibrationAccumulator,
    sc: &Scaled,
    volts: &[f64],
    truth: &[[f64; 3]],
) -> Result<(DMatrix<f64>, usize, f64), CalibrationError> {
    let (n, m, s) = (truth.len(), acc.features.len(), acc.rest.len());
    let mut design = DMatrix::zeros(n, m);
    for (r, row) in volts.chunks_exact(s.max(1)).enumerate() {
        for k in 0..m {
            design[(r, k)] = acc.features.feature_relative(k, row, &acc.rest) / sc.scale[k];
        }
    }
    let y = DMatrix::from_fn(n, 3, |r, a| truth[r][a]);
    let svd = SVD::new(design, true, true);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    let tol = smax * (n.max(m) as f64) * f64::EPSILON;
    let rank = svd.singular_values.iter().filter(|&&x| x > tol).count();
    let xs = svd
        .solve(&y, tol)
        .map_err(|e| CalibrationError::SolveFailed {
            reason: e.to_string(),
        })?;
    let cond = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    Ok((xs, rank, cond))
}
