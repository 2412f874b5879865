//! Minimum-norm least squares by SVD for tall design matrices.
//!
//! `X = Q R` (Householder QR, nalgebra), then `R = U Σ Vᵀ` (m×m), so
//! `x = V Σ⁺ Uᵀ Qᵀ y`, with singular values at or below
//! `σmax · max(n, m) · ε` (the LAPACK / numpy `rcond` default) treated as
//! zero. The SVD runs on the small R instead of the n×m design.
//!
//! nalgebra 0.35's `SVD::new` with singular vectors occasionally returns
//! wrong singular values while the vectors stay orthonormal
//! (dimforge/nalgebra#1172; an exactly duplicated column triggers it). Its
//! result is therefore checked against the identity `Σ σᵢ² = ‖R‖_F²` and a
//! reconstruction of R, and a one-sided Jacobi SVD (Hestenes) is used when
//! the check fails.

use nalgebra::{DMatrix, QR, SVD};

use super::CalibrationError;

/// Relative tolerance of the check of nalgebra's SVD.
const SVD_CHECK_RTOL: f64 = 1e-10;

/// Sweeps after which the Jacobi SVD gives up (it converges in ~10).
const JACOBI_MAX_SWEEPS: usize = 60;

pub(super) struct LeastSquares {
    pub x: DMatrix<f64>,
    pub rank: usize,
    pub condition: f64,
}

/// Minimum-norm solution of `design · x ≈ y` (n×m, n×k, n ≥ m).
pub(super) fn least_squares(
    design: DMatrix<f64>,
    y: DMatrix<f64>,
) -> Result<LeastSquares, CalibrationError> {
    let (n, m) = design.shape();
    if n < m {
        return Err(CalibrationError::InsufficientSamples { needed: m, got: n });
    }
    let qr = QR::new(design);
    let r = qr.r();
    let mut qty = y;
    qr.q_tr_mul(&mut qty);
    let qty = qty.rows(0, m).into_owned();
    let (sigma, u, v) = svd_checked(&r)?;
    let smax = sigma.iter().cloned().fold(0.0, f64::max);
    let smin = sigma.iter().cloned().fold(f64::INFINITY, f64::min);
    let tol = smax * (n.max(m) as f64) * f64::EPSILON;
    let mut x = DMatrix::zeros(m, qty.ncols());
    let mut rank = 0;
    for (j, &s) in sigma.iter().enumerate() {
        if s > tol {
            let coef = u.column(j).transpose() * &qty / s;
            x += v.column(j) * coef;
            rank += 1;
        }
    }
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    Ok(LeastSquares { x, rank, condition })
}

type Decomposition = (Vec<f64>, DMatrix<f64>, DMatrix<f64>);

/// (σ, U, V) of a square matrix: nalgebra's SVD if it passes the check,
/// else Jacobi.
fn svd_checked(r: &DMatrix<f64>) -> Result<Decomposition, CalibrationError> {
    let svd = SVD::new(r.clone(), true, true);
    if let (Some(u), Some(vt)) = (svd.u, svd.v_t) {
        let sigma: Vec<f64> = svd.singular_values.iter().copied().collect();
        let fro2 = r.norm_squared();
        let sum2: f64 = sigma.iter().map(|s| s * s).sum();
        let rebuilt = &u * DMatrix::from_diagonal(&svd.singular_values) * &vt;
        let ok = (sum2 - fro2).abs() <= SVD_CHECK_RTOL * fro2
            && (rebuilt - r).norm() <= SVD_CHECK_RTOL * fro2.sqrt();
        if ok {
            return Ok((sigma, u, vt.transpose()));
        }
    }
    jacobi_svd(r)
}

/// One-sided Jacobi SVD of a square matrix: orthogonalise the columns of
/// `A V` by plane rotations; then σⱼ = ‖(AV)ⱼ‖ and uⱼ = (AV)ⱼ / σⱼ.
fn jacobi_svd(a: &DMatrix<f64>) -> Result<Decomposition, CalibrationError> {
    let m = a.ncols();
    let mut w = a.clone();
    let mut v = DMatrix::<f64>::identity(m, m);
    for _ in 0..JACOBI_MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..m {
            for q in p + 1..m {
                let alpha = w.column(p).norm_squared();
                let beta = w.column(q).norm_squared();
                let gamma = w.column(p).dot(&w.column(q));
                if gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() || gamma == 0.0 {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                rotate(&mut w, p, q, c, c * t);
                rotate(&mut v, p, q, c, c * t);
            }
        }
        if !rotated {
            let sigma: Vec<f64> = (0..m).map(|j| w.column(j).norm()).collect();
            let u = DMatrix::from_fn(m, m, |i, j| {
                if sigma[j] > 0.0 {
                    w[(i, j)] / sigma[j]
                } else {
                    0.0
                }
            });
            return Ok((sigma, u, v));
        }
    }
    Err(CalibrationError::SolveFailed {
        reason: "Jacobi SVD did not converge".into(),
    })
}

/// Columns p, q ← (c·p − s·q, s·p + c·q).
fn rotate(x: &mut DMatrix<f64>, p: usize, q: usize, c: f64, s: f64) {
    for i in 0..x.nrows() {
        let (xp, xq) = (x[(i, p)], x[(i, q)]);
        x[(i, p)] = c * xp - s * xq;
        x[(i, q)] = s * xp + c * xq;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_svd_of_a_hand_worked_matrix() {
        // [[3, 0], [4, 5]]: AᵀA = [[25, 20], [20, 25]], σ² = 45, 5.
        let a = DMatrix::from_row_slice(2, 2, &[3.0, 0.0, 4.0, 5.0]);
        let (mut s, u, v) = jacobi_svd(&a).unwrap();
        let rebuilt =
            &u * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(s.clone())) * v.transpose();
        assert!((rebuilt - &a).norm() < 1e-14);
        s.sort_by(f64::total_cmp);
        assert!((s[0] - 5f64.sqrt()).abs() < 1e-14 && (s[1] - 45f64.sqrt()).abs() < 1e-13);
    }

    #[test]
    fn all_ones_matrix_is_rank_one() {
        // The nalgebra#1172 reproducer: all-ones 3×5 (here tall 5×3), σ₁ = √15.
        let x = DMatrix::from_element(5, 3, 1.0);
        let y = DMatrix::from_element(5, 1, 3.0);
        let sol = least_squares(x, y).unwrap();
        assert_eq!(sol.rank, 1);
        // Minimum norm: x = [1, 1, 1].
        for k in 0..3 {
            assert!((sol.x[(k, 0)] - 1.0).abs() < 1e-14);
        }
    }
}
