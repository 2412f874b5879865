//! Least squares for A in `θ = A φ(ΔV)`: streaming normal equations with
//! column scaling, Cholesky, and rank-revealing fallbacks.
//!
//! Scaling: with D = diag(column RMS of Φ), the scaled design `Φ D⁻¹` has unit
//! RMS columns; its Gram is `D⁻¹ G D⁻¹`, so the scaling is applied after
//! accumulation and costs nothing per sample. The reported condition number
//! is that of the scaled design, `sqrt(λmax / λmin)` of the scaled Gram.
//!
//! The sums come from [`CalibrationAccumulator`] (see `accumulator.rs`).

use nalgebra::{Cholesky, DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::CalibrationError;
use super::accumulator::CalibrationAccumulator;
use super::apply::Calibration;
use super::features::FeatureSet;

/// Scaled-design condition number above which the normal equations are not
/// trusted (they square it: 1e6 → 1e12, leaving ~4 significant digits) and a
/// rank-revealing solve is used instead.
pub const MAX_CHOLESKY_CONDITION: f64 = 1e6;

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

    fn scaled(&self) -> Result<Scaled, CalibrationError> {
        let m = self.features.len();
        if self.len() < m {
            return Err(CalibrationError::InsufficientSamples {
                needed: m,
                got: self.len(),
            });
        }
        let s = self.sums();
        let n = self.len() as f64;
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
            n_samples: self.len(),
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
/// the column-scaled design matrix (via its QR factor, see [`super::svd`])
/// with the LAPACK/numpy rank tolerance `σmax · max(n, m) · ε`.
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
    acc.push_rows(volts, truth)?;
    let scaled = acc.scaled()?;
    if let Some(fit) = acc.try_cholesky(&scaled)? {
        return Ok(fit);
    }
    let (xs, rank, cond) = svd_solve(&acc, &scaled, volts, truth)?;
    acc.finish(&scaled, &xs, rank, SolveMethod::Svd, cond)
}

/// Rank-revealing solve of the scaled design; returns (solution m×3, rank,
/// σmax/σmin). See [`super::svd`].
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
    let sol = super::svd::least_squares(design, y)?;
    Ok((sol.x, sol.rank, sol.condition))
}
