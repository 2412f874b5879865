//! Step 5 of algorithm 4.1.1: is a single contact force at the candidate
//! point consistent with the deflections of every joint?
//!
//! The verdict at a point is the fit of
//! [`crate::estimation::force::estimate_force`] (angle-space least squares,
//! eq. 8 with the corrected eq. 9, the same rank decision), evaluated by
//! [`point_force`] from maps prepared once per reading — a tenth of the cost
//! of building them per call; a test holds the two to 1e-9. Along a segment
//! the most likely point is found first, by minimising the summed squared
//! angle residual `Σ_readings r_i(t)²` over the segment parameter t; for that
//! search the same residual is written as a function of t:
//!
//! ```text
//!   θ̂_j(t) = (P_j + t Q_j) F,   P_j = A_j [x0 − p_j]×,  Q_j = A_j [dir]×
//!   r(t)²  = Σ_j |θ_j|² − b(t)ᵀ M(t)⁻¹ b(t),
//!   M(t)   = M0 + t M1 + t² M2,  b(t) = b0 + t b1
//! ```
//!
//! (sums over the joints proximal to the contacted link), so each evaluation
//! is a 3×3 solve; the search is a coarse grid refined by safeguarded Newton
//! steps on the analytic first and second derivatives (Brent's method where
//! those are not available). With one proximal joint M is singular along the lever
//! r = c − p_1; since b ⊥ r, adding λ r̂ r̂ᵀ gives the same minimum-norm force.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::constraints::MAX_LINKS;
use super::prepared::{JointModel, Prepared};
use super::sym::Sym3;
use crate::estimation::geometry::skew;

/// The angle residual of one reading along a line, as a function of t.
#[derive(Debug, Clone, Copy)]
pub(super) struct LineResidual {
    m0: Sym3,
    m1: Sym3,
    m2: Sym3,
    b0: Vector3<f64>,
    b1: Vector3<f64>,
    /// Σ |θ_j|² over all joints.
    theta_sq: f64,
    /// For a contact on the first link: lever at t = 0 and its rate.
    single_lever: Option<(Vector3<f64>, Vector3<f64>)>,
}

/// M(t) (regularised along the lever for a first-link contact) inverted,
/// b(t), and the regularisation weight μ (0 if none).
struct System {
    inv: Sym3,
    b: Vector3<f64>,
    mu: f64,
}

impl LineResidual {
    pub fn new(prep: &Prepared, link: usize, x0: &Vector3<f64>, dir: &Vector3<f64>) -> Self {
        // P_j = A_j [x0 − p_j]×, Q_j = A_j [dir]×; with the lever sums
        // (W = AᵀA, h = Aᵀθ): Σ PᵀP = S_xᵀ w S_x − S_xᵀ cw − cwᵀ S_x + d,
        // Σ (PᵀQ + QᵀP) = Z + Zᵀ with Z = S_dᵀ (w S_x − cw), Σ QᵀQ = S_dᵀ w S_d.
        let sums = &prep.sums[link];
        let sx = skew(x0);
        let sd = skew(dir);
        let wx = sums.w * sx;
        let sxc = sx.tr_mul(&sums.cw);
        let m0 = sx.tr_mul(&wx) - sxc - sxc.transpose() + sums.d;
        let z = sd.tr_mul(&(wx - sums.cw));
        let m2 = sd.tr_mul(&(sums.w * sd));
        LineResidual {
            m0: Sym3::from_matrix(&m0),
            // from_matrix keeps the symmetric part (Z + Zᵀ)/2.
            m1: Sym3::from_matrix(&(z * 2.0)),
            m2: Sym3::from_matrix(&m2),
            b0: sums.h.cross(x0) - sums.hp,
            b1: sums.h.cross(dir),
            theta_sq: prep.theta_sq,
            single_lever: (link == 0).then(|| (x0 - prep.joints[0].pivot, *dir)),
        }
    }

    /// r(t)², rad².
    pub fn residual_sq(&self, t: f64) -> f64 {
        match self.system(t) {
            Some(Ok(s)) => (self.theta_sq - s.b.dot(&s.inv.mul(&s.b))).max(0.0),
            Some(Err((m, b))) => (self.theta_sq - b.dot(&pseudo_solve_any(&m, &b))).max(0.0),
            None => self.theta_sq,
        }
    }

    /// The force fit at the point of parameter t, as [`point_force`] would
    /// give it; `None` where the direct solve is not certain (the caller
    /// then uses `point_force`).
    pub fn fit_at(&self, t: f64) -> Option<PointForce> {
        let s = self.system(t)?.ok()?;
        let force = s.inv.mul(&s.b);
        Some(PointForce {
            force,
            unobservable: self.single_lever.map(|(r0, v)| (r0 + v * t).normalize()),
            residual: (self.theta_sq - s.b.dot(&force)).max(0.0).sqrt(),
        })
    }

    /// The system at t: `None` at a pivot (no lever), `Err` (M, b) when the
    /// direct inverse is not certain.
    #[allow(clippy::type_complexity)]
    fn system(&self, t: f64) -> Option<Result<System, (Matrix3<f64>, Vector3<f64>)>> {
        let mut m = self.m0.add_scaled(&self.m1, t).add_scaled(&self.m2, t * t);
        let b = self.b0 + self.b1 * t;
        let mut mu = 0.0;
        if let Some((r0, v)) = self.single_lever {
            let r = r0 + v * t;
            let r2 = r.norm_squared();
            if r2 <= f64::MIN_POSITIVE {
                return None;
            }
            mu = m.trace() / (3.0 * r2);
            m = m.add_outer(&r, mu);
        }
        Some(match m.inverse(RANK_TOL) {
            Some(inv) => Ok(System { inv, b, mu }),
            None => Err((m.to_matrix(), b)),
        })
    }

    /// r(t)² and its first two derivatives in t. With q = bᵀ M⁻¹ b, x = M⁻¹ b
    /// and r² = Σ|θ|² − q: q' = 2 b'ᵀx − xᵀM'x and q'' = 2 yᵀ M⁻¹ y − xᵀM''x
    /// with y = b' − M'x. For a first-link contact M carries μ r rᵀ with μ
    /// held constant (any μ > 0 gives the same q, so its derivatives are
    /// q's); as x ⊥ r, that adds μ r (v·x) to M'x and 2μ (v·x)² to xᵀM''x.
    pub fn with_slopes(&self, t: f64) -> Option<(f64, f64, f64)> {
        let System { inv, b, mu } = self.system(t)?.ok()?;
        let x = inv.mul(&b);
        let m2x = self.m2.mul(&x);
        let mut m1x = self.m1.mul(&x) + m2x * (2.0 * t);
        let mut xm2x = 2.0 * x.dot(&m2x);
        if let Some((r0, v)) = self.single_lever {
            let vx = v.dot(&x);
            m1x += (r0 + v * t) * (mu * vx);
            xm2x += 2.0 * mu * vx * vx;
        }
        let y = self.b1 - m1x;
        let q1 = 2.0 * self.b1.dot(&x) - x.dot(&m1x);
        let q2 = 2.0 * y.dot(&inv.mul(&y)) - xm2x;
        Some(((self.theta_sq - b.dot(&x)).max(0.0), -q1, -q2))
    }
}

/// The relative eigenvalue threshold below which `estimate_force` takes a
/// force direction as unobservable (the same value as in `force.rs`).
const RANK_TOL: f64 = 1e-9;

/// The force fit at one point: what `estimate_force` returns, from the
/// prepared per-reading maps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PointForce {
    pub force: Vector3<f64>,
    pub unobservable: Option<Vector3<f64>>,
    /// Angle-space residual over all joints, rad.
    pub residual: f64,
}

/// The angle-space force fit for a contact on `link` at `c` (relative to the
/// reference origin): `estimate_force`'s least squares and rank decision,
/// with a direct solve where the rank is certainly full ([`solve_spd`]) and
/// its eigen-decomposition otherwise. `None` when no force is observable (no
/// lever arm).
pub(super) fn point_force(prep: &Prepared, link: usize, c: &Vector3<f64>) -> Option<PointForce> {
    let proximal = &prep.joints[..=link];
    let map = |j: &JointModel| j.a * skew(&(c - j.pivot));
    let mut m = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for j in proximal {
        let g = map(j);
        m += g.tr_mul(&g);
        b += g.tr_mul(&j.theta);
    }
    let (force, unobservable) = solve(&m, &b, link, &(c - prep.joints[0].pivot))?;
    let r2: f64 = proximal
        .iter()
        .map(|j| (map(j) * force - j.theta).norm_squared())
        .sum::<f64>()
        + prep.distal_theta_sq(link);
    Some(PointForce {
        force,
        unobservable,
        residual: r2.sqrt(),
    })
}

/// How [`point_force`]'s force at `c` on `link` moves with the deflections:
/// `δF = Σ_j K_j δθ_j` over the joints proximal to the contact, `K_j = M⁺
/// G_jᵀ`, `G_j = A_j [c − p_j]×`, with `M⁺` the fit's minimum-norm inverse
/// (no change along an unobservable axis); zero for the other joints.
/// `None` where [`point_force`] has no force.
pub(super) fn force_gains(
    prep: &Prepared,
    link: usize,
    c: &Vector3<f64>,
) -> Option<[Matrix3<f64>; MAX_LINKS]> {
    let proximal = prep.joints.get(..=link)?;
    let mut gains = [Matrix3::zeros(); MAX_LINKS];
    let mut m = Matrix3::zeros();
    for (j, k) in proximal.iter().zip(gains.iter_mut()) {
        let g = j.a * skew(&(c - j.pivot));
        m += g.tr_mul(&g);
        *k = g.transpose();
    }
    let pinv = minimum_norm_inverse(&m, link, &(c - prep.joints[0].pivot))?;
    for k in gains.iter_mut().take(proximal.len()) {
        *k = pinv * *k;
    }
    Some(gains)
}

/// [`solve`]'s minimum-norm inverse of M: direct where the rank is
/// certainly full, for a first-link contact regularised along the lever and
/// projected off it, else [`pseudo_inverse`].
fn minimum_norm_inverse(
    m: &Matrix3<f64>,
    link: usize,
    lever: &Vector3<f64>,
) -> Option<Matrix3<f64>> {
    let tr = m.trace();
    if !(tr > 0.0 && tr.is_finite()) {
        return None;
    }
    if link == 0 {
        let r2 = lever.norm_squared();
        let reg = m + lever * lever.transpose() * (tr / (3.0 * r2));
        if let Some(inv) = Sym3::from_matrix(&reg).inverse(RANK_TOL) {
            let off = Matrix3::identity() - lever * lever.transpose() / r2;
            return Some(off * inv.to_matrix() * off);
        }
    } else if let Some(inv) = Sym3::from_matrix(m).inverse(RANK_TOL) {
        return Some(inv.to_matrix());
    }
    pseudo_inverse(m)
}

/// The minimum-norm inverse of a symmetric 3×3 M with `estimate_force`'s
/// rank decision (at most one null direction).
fn pseudo_inverse(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let eig = SymmetricEigen::new(*m);
    let lmax = eig.eigenvalues.max();
    if lmax <= 0.0 || !lmax.is_finite() {
        return None;
    }
    let mut inv = Matrix3::zeros();
    let mut nulls = 0;
    for i in 0..3 {
        let v = eig.eigenvectors.column(i);
        let l = eig.eigenvalues[i];
        if l > RANK_TOL * lmax {
            inv += v * v.transpose() / l;
        } else {
            nulls += 1;
        }
    }
    (nulls <= 1).then_some(inv)
}

/// `M⁻¹ b` for a symmetric 3×3 M when its rank is certainly full by
/// `estimate_force`'s measure ([`Sym3::inverse`]).
fn solve_spd(m: &Matrix3<f64>, b: &Vector3<f64>) -> Option<Vector3<f64>> {
    Some(Sym3::from_matrix(m).inverse(RANK_TOL)?.mul(b))
}

/// Minimum-norm solution of `M F = b` with the rank decision of
/// `estimate_force`; `lever` is the contact's lever from the first pivot.
fn solve(
    m: &Matrix3<f64>,
    b: &Vector3<f64>,
    link: usize,
    lever: &Vector3<f64>,
) -> Option<(Vector3<f64>, Option<Vector3<f64>>)> {
    let tr = m.trace();
    if !(tr > 0.0 && tr.is_finite()) {
        return None;
    }
    if link == 0 {
        // One joint: M = [r]×ᵀ W [r]× is singular exactly along r, and b ⊥ r.
        let r2 = lever.norm_squared();
        let reg = m + lever * lever.transpose() * (tr / (3.0 * r2));
        if let Some(x) = solve_spd(&reg, b) {
            return Some((x, Some(lever / r2.sqrt())));
        }
    } else if let Some(x) = solve_spd(m, b) {
        return Some((x, None));
    }
    pseudo_solve(m, b)
}

/// `estimate_force`'s eigen-decomposition solve: minimum norm, one
/// unobservable direction at most.
fn pseudo_solve(
    m: &Matrix3<f64>,
    b: &Vector3<f64>,
) -> Option<(Vector3<f64>, Option<Vector3<f64>>)> {
    let eig = SymmetricEigen::new(*m);
    let lmax = eig.eigenvalues.max();
    if lmax <= 0.0 || !lmax.is_finite() {
        return None;
    }
    let mut x = Vector3::zeros();
    let mut null = None;
    let mut nulls = 0;
    for i in 0..3 {
        let v = eig.eigenvectors.column(i).into_owned();
        let l = eig.eigenvalues[i];
        if l > RANK_TOL * lmax {
            x += v * (v.dot(b) / l);
        } else {
            nulls += 1;
            null = Some(v.normalize());
        }
    }
    (nulls <= 1).then_some((x, null))
}

/// Brent's minimisation (golden section with parabolic steps) of `f` on
/// [lo, hi] to an absolute tolerance `tol`. Returns (argmin, min).
pub(super) fn brent(f: impl Fn(f64) -> f64, lo: f64, hi: f64, tol: f64) -> (f64, f64) {
    const C: f64 = 0.381_966_011_250_105_1;
    let (mut a, mut b) = (lo, hi);
    let mut x = a + C * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let xm = 0.5 * (a + b);
        let tol1 = 0.5 * tol + 1e-12 * x.abs();
        let tol2 = 2.0 * tol1;
        if (x - xm).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut parabolic = false;
        if e.abs() > tol1 {
            let r = (x - w) * (fx - fv);
            let q0 = (x - v) * (fx - fw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            let etemp = e;
            e = d;
            if p.abs() < (0.5 * q * etemp).abs() && p > q * (a - x) && p < q * (b - x) {
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = tol1.copysign(xm - x);
                }
                parabolic = true;
            }
        }
        if !parabolic {
            e = if x >= xm { a - x } else { b - x };
            d = C * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else {
            x + tol1.copysign(d)
        };
        let fu = f(u);
        if fu <= fx {
            if u >= x {
                a = x
            } else {
                b = x
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u
            } else {
                b = u
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx)
}

/// Minimum-norm solution of a symmetric positive semi-definite system.
fn pseudo_solve_any(m: &Matrix3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    pseudo_solve(m, b).map_or_else(Vector3::zeros, |(x, _)| x)
}

/// Golden-section search for the minimum of a unimodal `f` on [lo, hi],
/// to a bracket narrower than `tol`. Returns (argmin, min).
pub(super) fn golden(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, tol: f64) -> (f64, f64) {
    const R: f64 = 0.618_033_988_749_894_9;
    let mut a = hi - R * (hi - lo);
    let mut b = lo + R * (hi - lo);
    let (mut fa, mut fb) = (f(a), f(b));
    while hi - lo > tol {
        if fa <= fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - R * (hi - lo);
            fa = f(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + R * (hi - lo);
            fb = f(b);
        }
    }
    if fa <= fb { (a, fa) } else { (b, fb) }
}

/// Intervals of the coarse grid along a segment before Brent's refinement
/// (the residual along a segment of a few centimetres has one well, or a
/// few far apart; the grid picks the deepest).
const GRID: usize = 2;

/// The minimum over [lo, hi] of a smooth `f` (value) with `df` (value and
/// first two derivatives, `None` where not available): the best of a coarse
/// grid, refined by safeguarded Newton steps between its neighbours (Brent's
/// method if the derivatives fail). Returns (argmin, min).
pub(super) fn minimise(
    f: impl Fn(f64) -> f64,
    df: impl Fn(f64) -> Option<(f64, f64, f64)>,
    lo: f64,
    hi: f64,
    tol: f64,
) -> (f64, f64) {
    if hi - lo <= tol {
        let t = 0.5 * (lo + hi);
        return (t, f(t));
    }
    let step = (hi - lo) / GRID as f64;
    let (k, fk) =
        (0..=GRID)
            .map(|k| (k, f(lo + step * k as f64)))
            .fold(
                (0, f64::INFINITY),
                |best, c| if c.1 < best.1 { c } else { best },
            );
    let mut a = lo + step * k.saturating_sub(1) as f64;
    let mut b = (lo + step * (k + 1) as f64).min(hi);
    let mut t = lo + step * k as f64;
    let mut best = (t, fk);
    for _ in 0..40 {
        let Some((v, s, c)) = df(t) else {
            return brent(&f, a, b, tol);
        };
        if v < best.1 {
            best = (t, v);
        }
        if s > 0.0 {
            b = t;
        } else {
            a = t;
        }
        let newton = t - s / c;
        let next = if c > 0.0 && newton > a && newton < b {
            newton
        } else {
            0.5 * (a + b)
        };
        if (next - t).abs() < tol || b - a < tol {
            break;
        }
        t = next;
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::force::estimate_force;
    use crate::estimation::kinematics::{FingerPose, forward};
    use crate::estimation::localize::Reading;
    use crate::estimation::localize::prepared::Prepared;
    use crate::estimation::model::{Finger, default_finger};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    #[test]
    fn golden_and_grid_find_known_minima() {
        let (t, v) = golden(|t| (t - 0.3).powi(2), -1.0, 1.0, 1e-10);
        assert!((t - 0.3).abs() < 1e-9 && v < 1e-18, "{t} {v}");
        // With an offset, f resolves t only to about √ε.
        let (t, _) = golden(|t| (t + 0.2).powi(2) + 1.0, -1.0, 1.0, 1e-10);
        assert!((t + 0.2).abs() < 1e-7, "{t}");
        // Two wells; the grid picks the deeper one at t = 0.8.
        let f = |t: f64| ((t - 0.2).powi(2) + 0.1).min((t - 0.8).powi(2));
        let df = |t: f64| {
            Some(if t > 0.5 {
                ((t - 0.8).powi(2), 2.0 * (t - 0.8), 2.0)
            } else {
                ((t - 0.2).powi(2) + 0.1, 2.0 * (t - 0.2), 2.0)
            })
        };
        let (t, _) = minimise(f, df, 0.0, 1.0, 1e-10);
        assert!((t - 0.8).abs() < 1e-9, "{t}");
        // Without derivatives it falls back to Brent's method.
        let (t, _) = minimise(f, |_| None, 0.0, 1.0, 1e-10);
        assert!((t - 0.8).abs() < 1e-7, "{t}");
        // A minimum at the end of the interval.
        let (t, _) = minimise(|t| t, |t| Some((t, 1.0, 0.0)), 0.0, 1.0, 1e-10);
        assert!(t < 1e-9);
        // Brent on a non-quadratic well: 1/cosh has its minimum of −1 at 0.
        let (t, v) = brent(|t| -1.0 / (t - 0.123).cosh(), -2.0, 3.0, 1e-9);
        assert!(
            (t - 0.123).abs() < 1e-6 && (v + 1.0).abs() < 1e-12,
            "{t} {v}"
        );
        let (t, _) = brent(|t| (t - 0.7).abs(), 0.0, 1.0, 1e-9);
        assert!((t - 0.7).abs() < 1e-8, "{t}");
    }

    /// A xorshift stream of uniform numbers in [−0.5, 0.5) from `seed`.
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// A random reading of `f` (the base joint deflected up to `base`/2 per
    /// axis, the distal one up to 0.025), a random origin, the reading
    /// prepared about it and its pose.
    fn random_reading(
        f: &Finger,
        rnd: &mut impl FnMut() -> f64,
        base: f64,
    ) -> (Reading, Vector3<f64>, Prepared, FingerPose) {
        let hand = Isometry3::from_parts(
            Translation3::new(rnd(), rnd(), rnd()),
            UnitQuaternion::from_scaled_axis(Vector3::new(rnd(), rnd(), rnd()) * 4.0),
        );
        let joints = vec![
            Vector3::new(rnd(), rnd(), rnd()) * base,
            Vector3::new(rnd(), rnd(), rnd()) * 0.05,
        ];
        let reading = Reading::new(hand, joints);
        let origin = Vector3::new(rnd(), rnd(), rnd());
        let prep = Prepared::new(f, &reading, &[], &origin).unwrap();
        let pose = forward(f, &reading.hand, &reading.joints).unwrap();
        (reading, origin, prep, pose)
    }

    /// `force_gains` is the derivative of `point_force`'s force in each
    /// proximal joint's deflection (central differences of the fit itself,
    /// with the reading's maps held), for contacts on either link; zero for
    /// a joint beyond the contact.
    #[test]
    fn force_gains_are_the_fits_derivatives() {
        let f = default_finger("f");
        let mut rnd = uniform(0x2545_f491_4f6c_dd1d);
        for case in 0..100 {
            let (_, origin, prep, pose) = random_reading(&f, &mut rnd, 0.2);
            let link = case % 2;
            let c_link = Vector3::new(rnd() * 0.1 + 0.03, rnd() * 0.03, rnd() * 0.03);
            let c = pose.to_world(link, &c_link) - origin;
            let gains = force_gains(&prep, link, &c).unwrap();
            for j in 0..2 {
                for x in 0..3 {
                    let h = 1e-6;
                    let at = |d: f64| {
                        let mut p = prep.clone();
                        p.joints[j].theta[x] += d;
                        point_force(&p, link, &c).unwrap().force
                    };
                    let numeric = (at(h) - at(-h)) / (2.0 * h);
                    let analytic = gains[j].column(x).into_owned();
                    let scale = numeric.norm().max(1.0);
                    assert!(
                        (numeric - analytic).norm() < 1e-5 * scale,
                        "{case} joint {j} axis {x}: {numeric} vs {analytic}"
                    );
                }
            }
        }
    }

    /// `point_force` is `estimate_force` (force, rank, residual), for
    /// contacts on either link, at points on and off the links.
    #[test]
    fn point_force_matches_estimate_force() {
        let f = default_finger("f");
        let mut rnd = uniform(0x9e37_79b9_7f4a_7c15);
        for _ in 0..200 {
            let (reading, origin, prep, pose) = random_reading(&f, &mut rnd, 0.4);
            let link = usize::from(rnd() > 0.0);
            let c_link = Vector3::new(rnd() * 0.1 + 0.03, rnd() * 0.03, rnd() * 0.03);
            let c = pose.to_world(link, &c_link);
            let est = estimate_force(&f, &pose, &reading.joints, link, &c).unwrap();
            let fast = point_force(&prep, link, &(c - origin)).unwrap();
            let scale = est.force.norm().max(1e-3);
            assert!(
                (fast.force - est.force).norm() < 1e-9 * scale,
                "{fast:?} {est:?}"
            );
            assert!((fast.residual - est.angle_residual).abs() < 1e-9);
            match (fast.unobservable, est.unobservable) {
                (None, None) => {}
                (Some(a), Some(b)) => assert!(a.cross(&b).norm() < 1e-9),
                other => panic!("rank differs: {other:?}"),
            }
        }
    }

    /// The polynomial form agrees with `estimate_force`'s angle residual at
    /// every point of a line, for contacts on either link.
    #[test]
    fn line_residual_matches_estimate_force() {
        let f = default_finger("f");
        let hand = Isometry3::from_parts(
            Translation3::new(0.2, -0.1, 0.3),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.4, -0.3, 0.2)),
        );
        let reading = Reading {
            hand,
            joints: vec![
                Vector3::new(0.03, -0.2, 0.05),
                Vector3::new(-0.01, 0.02, 0.004),
            ],
            tendon: Vec::new(),
        };
        let origin = Vector3::new(0.1, 0.0, 0.2);
        let prep = Prepared::new(&f, &reading, &[], &origin).unwrap();
        let pose = forward(&f, &reading.hand, &reading.joints).unwrap();
        let x0 = pose.to_world(1, &Vector3::new(0.02, 0.0, -0.007)) - origin;
        let dir = Vector3::new(0.3, 0.9, -0.2).normalize();
        for link in 0..2 {
            let line = LineResidual::new(&prep, link, &x0, &dir);
            for t in [-0.03, -0.01, 0.0, 0.004, 0.02] {
                let c = x0 + dir * t + origin;
                let est = estimate_force(&f, &pose, &reading.joints, link, &c).unwrap();
                let r = line.residual_sq(t).sqrt();
                // The slopes agree with central differences of the value.
                let (v, d1, d2) = line.with_slopes(t).unwrap();
                let h = 1e-5;
                let (vp, vm) = (line.residual_sq(t + h), line.residual_sq(t - h));
                assert!((v - r * r).abs() < 1e-15);
                assert!(
                    (d1 - (vp - vm) / (2.0 * h)).abs() < 1e-6 * (1.0 + d1.abs()),
                    "{d1}"
                );
                let fd2 = (vp - 2.0 * v + vm) / (h * h);
                assert!((d2 - fd2).abs() < 1e-3 * (1.0 + d2.abs()), "{d2} vs {fd2}");
                assert!(
                    (r - est.angle_residual).abs() < 1e-9,
                    "link {link} t {t}: {r} vs {}",
                    est.angle_residual
                );
            }
        }
    }
}
