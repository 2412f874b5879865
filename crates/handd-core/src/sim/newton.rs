//! A small dense Newton solver with a finite-difference Jacobian, for the
//! simulator's equilibrium equations (7 to 9 unknowns).

use nalgebra::{DMatrix, DVector};

/// Why a solve did not converge.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NewtonError {
    #[error("singular Jacobian at iteration {iteration}")]
    Singular { iteration: usize },
    #[error("no convergence after {iterations} iterations (residual {residual:.3e})")]
    NoConvergence { iterations: usize, residual: f64 },
}

/// Solves `f(x) = 0` from `x0` until the max-norm of the residual is below
/// `tol`. Each iteration takes a damped step: the step is halved until the
/// residual norm decreases (at most 30 halvings). When the iterations run
/// out (or stall) with the residual still below `accept`, that point is
/// returned: finite-difference Jacobians limit the last digits.
pub fn solve<F>(
    mut x: DVector<f64>,
    tol: f64,
    accept: f64,
    max_iter: usize,
    f: F,
) -> Result<DVector<f64>, NewtonError>
where
    F: Fn(&DVector<f64>) -> DVector<f64>,
{
    let mut r = f(&x);
    for iteration in 0..max_iter {
        if r.amax() < tol {
            return Ok(x);
        }
        let j = jacobian(&x, &r, &f);
        let Some(step) = j.lu().solve(&(-&r)) else {
            if r.amax() < accept {
                return Ok(x);
            }
            return Err(NewtonError::Singular { iteration });
        };
        let norm0 = r.norm();
        let mut alpha = 1.0;
        loop {
            let trial = &x + &step * alpha;
            let rt = f(&trial);
            if rt.norm() < norm0 || alpha < 1e-9 {
                x = trial;
                r = rt;
                break;
            }
            alpha *= 0.5;
        }
    }
    if r.amax() < accept {
        return Ok(x);
    }
    Err(NewtonError::NoConvergence {
        iterations: max_iter,
        residual: r.amax(),
    })
}

/// Gauss–Newton for systems that may be singular or inconsistent: each step
/// is the damped least-squares step `−(JᵀJ + εI)⁻¹ Jᵀ r` with ε a 1e-12
/// fraction of JᵀJ's trace, so directions the equations do not determine
/// keep their starting values (Jᵀ r has no component along them). Stops when the residual norm stops decreasing; returns the point
/// and its residual, which is zero only when the system is consistent.
pub fn least_squares<F>(
    mut x: DVector<f64>,
    max_iter: usize,
    f: F,
) -> Result<(DVector<f64>, DVector<f64>), NewtonError>
where
    F: Fn(&DVector<f64>) -> DVector<f64>,
{
    let mut r = f(&x);
    for iteration in 0..max_iter {
        if r.amax() < 1e-15 {
            break;
        }
        let j = jacobian(&x, &r, &f);
        let mut jtj = j.transpose() * &j;
        let eps = 1e-12 * jtj.trace().max(f64::MIN_POSITIVE);
        for i in 0..jtj.nrows() {
            jtj[(i, i)] += eps;
        }
        let step = jtj
            .cholesky()
            .ok_or(NewtonError::Singular { iteration })?
            .solve(&(-(j.transpose() * &r)));
        let mut alpha = 1.0;
        let accepted = loop {
            let trial = &x + &step * alpha;
            let rt = f(&trial);
            if rt.norm() < r.norm() {
                break Some((trial, rt));
            }
            alpha *= 0.5;
            if alpha < 1e-6 {
                break None;
            }
        };
        match accepted {
            Some((xt, rt)) => {
                // Stalled: an inconsistent system has reached its least
                // squares point (to the precision of the Jacobian).
                let stalled = r.norm() - rt.norm() < 1e-3 * r.norm();
                x = xt;
                r = rt;
                if stalled {
                    break;
                }
            }
            None => break,
        }
    }
    Ok((x, r))
}

/// Forward-difference Jacobian (one evaluation per unknown, reusing `r`).
fn jacobian<F>(x: &DVector<f64>, r: &DVector<f64>, f: &F) -> DMatrix<f64>
where
    F: Fn(&DVector<f64>) -> DVector<f64>,
{
    let n = x.len();
    let mut j = DMatrix::zeros(r.len(), n);
    let mut xp = x.clone();
    for c in 0..n {
        let h = 1e-8 * x[c].abs().max(1e-2);
        xp[c] = x[c] + h;
        let d = (f(&xp) - r) / h;
        j.set_column(c, &d);
        xp[c] = x[c];
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_nonlinear_system() {
        // x² + y² = 4, x = y  →  x = y = √2.
        let f = |v: &DVector<f64>| {
            DVector::from_vec(vec![v[0] * v[0] + v[1] * v[1] - 4.0, v[0] - v[1]])
        };
        let x = solve(DVector::from_vec(vec![1.0, 0.5]), 1e-13, 1e-13, 50, f).unwrap();
        assert!((x[0] - 2f64.sqrt()).abs() < 1e-12 && (x[1] - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn reports_singular_systems() {
        let f = |v: &DVector<f64>| DVector::from_vec(vec![v[0] + v[1] - 1.0, 2.0 * (v[0] + v[1])]);
        assert!(solve(DVector::from_vec(vec![0.0, 0.0]), 1e-12, 1e-12, 20, f).is_err());
    }
}
