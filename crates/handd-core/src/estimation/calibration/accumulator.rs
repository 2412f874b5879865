//! Streaming normal equations `ΦᵀΦ`, `ΦᵀY` of the calibration fit.
//!
//! Samples are staged in a fixed buffer of [`BLOCK`] feature rows (stored by
//! column), and every full block is folded into the running sums with dot
//! products of its columns. That is two-level summation — rounding grows
//! with `BLOCK + n / BLOCK` instead of `n` — and lets the dot products run at
//! full speed. Memory is O(m² + m·BLOCK) whatever the number of samples.

use super::CalibrationError;
use super::apply::check_rest;
use super::features::{FeatureSet, int_pow};

/// Rows per accumulation block.
pub const BLOCK: usize = 1024;

/// The sums of the normal equations.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Sums {
    /// ΦᵀΦ, m×m row-major; only the upper triangle is filled.
    pub gram: Vec<f64>,
    /// ΦᵀY, m×3 row-major.
    pub aty: Vec<f64>,
    /// YᵀY, 3×3.
    pub yty: [[f64; 3]; 3],
    /// Σ φ_k.
    pub col_sums: Vec<f64>,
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
        self.gram.iter_mut().zip(&o.gram).for_each(|(x, y)| *x += y);
        self.aty.iter_mut().zip(&o.aty).for_each(|(x, y)| *x += y);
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
}

/// Dot product with eight independent partial sums (vectorisable).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
}

/// Streaming normal equations of the calibration fit.
///
/// Holds the m×m Gram, m×3 ΦᵀY, 3×3 YᵀY, column sums and n, plus one
/// staging block of at most [`BLOCK`] rows — never the whole design matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationAccumulator {
    pub(super) features: FeatureSet,
    pub(super) rest: Vec<f64>,
    total: Sums,
    /// Staged features, column k at `k * BLOCK`.
    phi: Vec<f64>,
    /// Staged truth, axis a at `a * BLOCK`.
    y: Vec<f64>,
    /// Staged voltage deflections, sensor s at `s * BLOCK` (scratch).
    dv: Vec<f64>,
    fill: usize,
    n: usize,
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
            total: Sums::zeros(m),
            phi: vec![0.0; m * BLOCK],
            y: vec![0.0; 3 * BLOCK],
            dv: vec![0.0; rest.len() * BLOCK],
            fill: 0,
            n: 0,
            features,
            rest,
        })
    }

    /// Adds one sample: one voltage per sensor (V) and the true θ (rad).
    pub fn push(&mut self, volts: &[f64], theta: &[f64; 3]) -> Result<(), CalibrationError> {
        self.check_row(volts, theta, self.n)?;
        let f = self.fill;
        for k in 0..self.features.len() {
            self.phi[k * BLOCK + f] = self.features.feature_relative(k, volts, &self.rest);
        }
        for a in 0..3 {
            self.y[a * BLOCK + f] = theta[a];
        }
        self.advance(1);
        Ok(())
    }

    /// Adds many samples at once: `volts` row-major (`rest.len()` per row),
    /// one θ per row. Same result as pushing them one by one, faster.
    /// On error nothing of the offending block is added.
    pub fn push_rows(&mut self, volts: &[f64], truth: &[[f64; 3]]) -> Result<(), CalibrationError> {
        let s = self.rest.len();
        if volts.len() != truth.len() * s {
            return Err(CalibrationError::LengthMismatch {
                what: "voltages (rows × sensors)",
                expected: truth.len() * s,
                got: volts.len(),
            });
        }
        let mut done = 0;
        while done < truth.len() {
            let take = (BLOCK - self.fill).min(truth.len() - done);
            let rows = &volts[done * s..(done + take) * s];
            let ys = &truth[done..done + take];
            for (r, (v, t)) in rows.chunks_exact(s.max(1)).zip(ys).enumerate() {
                self.check_row(v, t, self.n + r)?;
            }
            self.stage_columns(rows, ys);
            self.advance(take);
            done += take;
        }
        Ok(())
    }

    fn check_row(
        &self,
        volts: &[f64],
        theta: &[f64; 3],
        index: usize,
    ) -> Result<(), CalibrationError> {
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
                index,
            });
        }
        if theta.iter().any(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFinite {
                what: "truth angles",
                index,
            });
        }
        Ok(())
    }

    /// Writes validated rows into the staging block, column by column.
    fn stage_columns(&mut self, rows: &[f64], ys: &[[f64; 3]]) {
        let (f, take, s) = (self.fill, ys.len(), self.rest.len());
        for (si, &r0) in self.rest.iter().enumerate() {
            let col = &mut self.dv[si * BLOCK + f..si * BLOCK + f + take];
            for (r, c) in col.iter_mut().enumerate() {
                *c = rows[r * s + si] - r0;
            }
        }
        for (k, m) in self.features.monomials().iter().enumerate() {
            let col = &mut self.phi[k * BLOCK + f..k * BLOCK + f + take];
            col.fill(1.0);
            for &(si, p) in m.factors() {
                let dv = &self.dv[si * BLOCK + f..si * BLOCK + f + take];
                match p {
                    1 => col.iter_mut().zip(dv).for_each(|(c, x)| *c *= x),
                    2 => col.iter_mut().zip(dv).for_each(|(c, x)| *c *= x * x),
                    3 => col.iter_mut().zip(dv).for_each(|(c, x)| *c *= x * x * x),
                    _ => col
                        .iter_mut()
                        .zip(dv)
                        .for_each(|(c, x)| *c *= int_pow(*x, p)),
                }
            }
        }
        for a in 0..3 {
            for (r, t) in ys.iter().enumerate() {
                self.y[a * BLOCK + f + r] = t[a];
            }
        }
    }

    fn advance(&mut self, rows: usize) {
        self.fill += rows;
        self.n += rows;
        if self.fill == BLOCK {
            let mut total = std::mem::replace(&mut self.total, Sums::zeros(0));
            self.add_staged(&mut total);
            self.total = total;
            self.fill = 0;
        }
    }

    /// Adds the staged rows' sums into `into`.
    fn add_staged(&self, into: &mut Sums) {
        let (m, f) = (self.features.len(), self.fill);
        let phi = |k: usize| &self.phi[k * BLOCK..k * BLOCK + f];
        let y = |a: usize| &self.y[a * BLOCK..a * BLOCK + f];
        for i in 0..m {
            for j in i..m {
                into.gram[i * m + j] += dot(phi(i), phi(j));
            }
            for a in 0..3 {
                into.aty[i * 3 + a] += dot(phi(i), y(a));
            }
            into.col_sums[i] += phi(i).iter().sum::<f64>();
        }
        for a in 0..3 {
            for b in 0..3 {
                into.yty[a][b] += dot(y(a), y(b));
            }
        }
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
        self.total.add(&other.sums());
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
        self.sums().col_sums.iter().map(|x| x / n).collect()
    }

    /// Per-axis RMS residual of `θ ≈ A φ` computed from the sums alone
    /// (`(YᵀY − 2 AΦᵀY + AΦᵀΦAᵀ) / n`; loses digits when the fit is
    /// nearly exact — use [`ErrorAccumulator`](super::ErrorAccumulator) in
    /// a second pass for exact figures). `rows` is A as 3 rows of m.
    pub fn rms_residual(&self, rows: &[Vec<f64>]) -> Option<[f64; 3]> {
        let m = self.features.len();
        if self.n == 0 || rows.len() != 3 || rows.iter().any(|r| r.len() != m) {
            return None;
        }
        let s = self.sums();
        let g = |i: usize, j: usize| {
            if i <= j {
                s.gram[i * m + j]
            } else {
                s.gram[j * m + i]
            }
        };
        Some([0, 1, 2].map(|a| {
            let x = &rows[a];
            let xb: f64 = (0..m).map(|k| x[k] * s.aty[k * 3 + a]).sum();
            let xgx: f64 = (0..m)
                .flat_map(|i| (0..m).map(move |j| (i, j)))
                .map(|(i, j)| x[i] * g(i, j) * x[j])
                .sum();
            ((s.yty[a][a] - 2.0 * xb + xgx).max(0.0) / self.n as f64).sqrt()
        }))
    }

    /// Running sums including the staged block.
    pub(super) fn sums(&self) -> Sums {
        let mut s = self.total.clone();
        self.add_staged(&mut s);
        s
    }
}
