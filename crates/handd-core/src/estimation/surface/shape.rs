//! Shape fits of traced points (paper §3.3: the traced object is a cylinder
//! of 127 mm diameter).
//!
//! - [`fit_circle`]: a cylinder of *known* axis direction, i.e. a circle in
//!   the plane perpendicular to that axis. The points are projected onto the
//!   plane, an algebraic (Kåsa) fit gives a start, and Levenberg–Marquardt
//!   refines the geometric distance. Kåsa alone is biased toward small radii
//!   on short arcs, which is what a finger traces; the geometric fit is not.
//! - [`fit_cylinder`]: a free cylinder (axis direction, axis point, radius)
//!   by Levenberg–Marquardt on geometric distance. It has five parameters
//!   and no redundancy: the axis is updated by two angles in its tangent
//!   plane, the axis point by two coordinates in the plane perpendicular to
//!   the axis (re-centred after each step to the axis point nearest the
//!   centroid), and the radius. The start is the circle fit about the given
//!   axis or, without one, about each of the three principal directions of
//!   the points, keeping the best result: the direction of *least* spread is
//!   the radial one for a narrow arc band, not the axis, and which of the
//!   other two is the axis depends on the band's length versus its arc.
//!
//! The residual of a point is its distance to the axis minus the radius;
//! `rms_residual` is their RMS. Everything is computed about the centroid and
//! divided by the points' RMS spread, so the fits are invariant to rigid
//! motions and to the unit of length.
//!
//! Units: metres (world). Pure: no I/O.

use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, SymmetricEigen, Vector2, Vector3};
use serde::Serialize;

use super::super::geometry::to_array;

/// Largest number of Levenberg–Marquardt iterations; the result is then the
/// best found so far (the method never increases the misfit).
const MAX_ITERATIONS: usize = 200;
/// A step this small (in units of the points' spread) ends the iteration.
const STEP_TOL: f64 = 1e-12;
/// A fitted radius this many times the points' spread means the points lie
/// on a line or a plane: no finite circle or cylinder explains them.
const MAX_RADIUS_OVER_SPREAD: f64 = 1e6;
/// Relative eigenvalue of the points' spread below which they are taken as
/// collinear (a ratio of 1e-10 in standard deviation).
const COLLINEAR_TOL: f64 = 1e-20;

/// A fitted circle or cylinder, world frame. `center`, `axis`, `radius` and
/// `rms_residual` are the fixed keys of the API; the rest are beside them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeFit {
    /// The point of the axis in the plane through the points' centroid
    /// perpendicular to the axis, m.
    pub center: [f64; 3],
    /// Unit axis direction. For [`fit_circle`] the given axis, normalised;
    /// for [`fit_cylinder`] signed like the initial axis, or else with its
    /// largest component positive.
    pub axis: [f64; 3],
    pub radius: f64,
    /// RMS of (distance to axis − radius), m.
    pub rms_residual: f64,
    pub diameter: f64,
    /// Largest |distance to axis − radius|, m.
    pub max_abs_residual: f64,
    pub radius_mm: f64,
    pub diameter_mm: f64,
    pub rms_residual_mm: f64,
    pub n_points: usize,
}

/// Why no shape could be fitted.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("need at least {needed} points, got {got}")]
    TooFewPoints { needed: usize, got: usize },
    #[error("point {index} is not finite")]
    NonFinitePoint { index: usize },
    #[error("the axis must be finite and non-zero")]
    BadAxis,
    #[error("the points coincide (seen along the axis, for a circle fit)")]
    Coincident,
    #[error("the points are collinear (seen along the axis, for a circle fit)")]
    Collinear,
    #[error("the best fit has an unbounded radius ({radius} m): the points lie on a line or plane")]
    Unbounded { radius: f64 },
}

/// Fits a circle in the plane perpendicular to `axis` (a cylinder of known
/// axis direction) to at least 3 points, minimising the RMS of
/// |distance to axis| − radius.
pub fn fit_circle(points: &[Vector3<f64>], axis: &Vector3<f64>) -> Result<ShapeFit, FitError> {
    let axis = unit_axis(axis)?;
    let cloud = Cloud::new(points, 3)?;
    let circle = circle_about(&cloud.pts, &axis)?;
    let radius = check_radius(circle.radius, &cloud)?;
    Ok(cloud.finish(points, &circle.center, &axis, radius))
}

/// Fits a free cylinder to at least 5 points, minimising the RMS of
/// |distance to axis| − radius. `initial_axis` starts the search (its sign
/// sets the sign of the answer); without it the three principal directions
/// of the points are tried.
pub fn fit_cylinder(
    points: &[Vector3<f64>],
    initial_axis: Option<&Vector3<f64>>,
) -> Result<ShapeFit, FitError> {
    let cloud = Cloud::new(points, 5)?;
    let eig = SymmetricEigen::new(cloud.covariance());
    let mut sorted = eig.eigenvalues.as_slice().to_vec();
    sorted.sort_by(f64::total_cmp);
    if sorted[1] <= COLLINEAR_TOL * sorted[2] {
        return Err(FitError::Collinear);
    }
    let starts: Vec<Vector3<f64>> = match initial_axis {
        Some(a) => vec![unit_axis(a)?],
        None => (0..3)
            .map(|i| eig.eigenvectors.column(i).into_owned())
            .collect(),
    };
    let mut best: Option<(Cylinder, f64)> = None;
    let mut first_error = FitError::Collinear;
    for axis in starts {
        match circle_about(&cloud.pts, &axis) {
            Ok(c) => {
                let start = Cylinder::new(axis, c.center, c.radius);
                let (cyl, cost) = minimize(&CylinderProblem { pts: &cloud.pts }, start);
                if best.as_ref().is_none_or(|(_, b)| cost < *b) {
                    best = Some((cyl, cost));
                }
            }
            Err(e) => first_error = e,
        }
    }
    let (cyl, _) = best.ok_or(first_error)?;
    let radius = check_radius(cyl.radius, &cloud)?;
    let axis = signed_axis(&cyl.axis, initial_axis);
    Ok(cloud.finish(points, &cyl.point, &axis, radius))
}

/// Points moved to their centroid and divided by their RMS spread.
struct Cloud {
    centroid: Vector3<f64>,
    scale: f64,
    pts: Vec<Vector3<f64>>,
}

impl Cloud {
    fn new(points: &[Vector3<f64>], needed: usize) -> Result<Cloud, FitError> {
        if points.len() < needed {
            return Err(FitError::TooFewPoints {
                needed,
                got: points.len(),
            });
        }
        if let Some(index) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(FitError::NonFinitePoint { index });
        }
        let n = points.len() as f64;
        let centroid = points.iter().sum::<Vector3<f64>>() / n;
        let spread2 = points
            .iter()
            .map(|p| (p - centroid).norm_squared())
            .sum::<f64>()
            / n;
        let scale = spread2.sqrt();
        if scale <= 1e-12 * (1.0 + centroid.norm()) {
            return Err(FitError::Coincident);
        }
        let pts = points.iter().map(|p| (p - centroid) / scale).collect();
        Ok(Cloud {
            centroid,
            scale,
            pts,
        })
    }

    fn covariance(&self) -> Matrix3<f64> {
        self.pts
            .iter()
            .map(|p| p * p.transpose())
            .sum::<Matrix3<f64>>()
            / self.pts.len() as f64
    }

    /// The fit in world, from an axis point and radius in normalised units;
    /// residuals are measured on the original points.
    fn finish(
        &self,
        points: &[Vector3<f64>],
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
        radius: f64,
    ) -> ShapeFit {
        let center = self.centroid + self.scale * point;
        let radius = radius * self.scale;
        let (mut sum2, mut max) = (0.0_f64, 0.0_f64);
        for p in points {
            let w = p - center;
            let d = (w - w.dot(axis) * axis).norm() - radius;
            sum2 += d * d;
            max = max.max(d.abs());
        }
        let rms = (sum2 / points.len() as f64).sqrt();
        ShapeFit {
            center: to_array(&center),
            axis: to_array(axis),
            radius,
            rms_residual: rms,
            diameter: 2.0 * radius,
            max_abs_residual: max,
            radius_mm: radius * 1e3,
            diameter_mm: 2.0 * radius * 1e3,
            rms_residual_mm: rms * 1e3,
            n_points: points.len(),
        }
    }
}

fn unit_axis(axis: &Vector3<f64>) -> Result<Vector3<f64>, FitError> {
    let n = axis.norm();
    if n.is_finite() && n > 0.0 {
        Ok(axis / n)
    } else {
        Err(FitError::BadAxis)
    }
}

fn check_radius(radius: f64, cloud: &Cloud) -> Result<f64, FitError> {
    if radius.is_finite() && radius.abs() <= MAX_RADIUS_OVER_SPREAD {
        Ok(radius.abs())
    } else {
        Err(FitError::Unbounded {
            radius: radius.abs() * cloud.scale,
        })
    }
}

fn signed_axis(axis: &Vector3<f64>, reference: Option<&Vector3<f64>>) -> Vector3<f64> {
    let flip = match reference {
        Some(r) => axis.dot(r) < 0.0,
        None => axis[axis.iamax()] < 0.0,
    };
    if flip { -axis } else { *axis }
}

/// Two unit vectors completing `a` (unit) to a right-handed orthonormal basis.
fn tangent_basis(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let e = Vector3::ith(a.iamin(), 1.0);
    let u = a.cross(&e).normalize();
    (u, a.cross(&u))
}

/// A circle about a known axis, normalised units: `center` is a 3-D point
/// in the plane through the origin (the centroid) perpendicular to the axis.
struct AxisCircle {
    center: Vector3<f64>,
    radius: f64,
}

/// Projects `pts` (normalised) along `axis`, fits Kåsa then the geometric
/// circle.
fn circle_about(pts: &[Vector3<f64>], axis: &Vector3<f64>) -> Result<AxisCircle, FitError> {
    let (u, v) = tangent_basis(axis);
    let q: Vec<Vector2<f64>> = pts
        .iter()
        .map(|p| Vector2::new(p.dot(&u), p.dot(&v)))
        .collect();
    let cov = q.iter().map(|p| p * p.transpose()).sum::<Matrix2<f64>>() / q.len() as f64;
    let eig = cov.symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    if hi <= 1e-24 {
        return Err(FitError::Coincident);
    }
    if lo <= COLLINEAR_TOL * hi {
        return Err(FitError::Collinear);
    }
    let start = kasa(&q).ok_or(FitError::Collinear)?;
    let (c, _) = minimize(&CircleProblem { pts: &q }, start);
    Ok(AxisCircle {
        center: c[0] * u + c[1] * v,
        radius: c[2],
    })
}

/// The algebraic circle fit: least squares of x² + y² + D x + E y + F = 0.
/// Returns (centre x, centre y, radius).
fn kasa(q: &[Vector2<f64>]) -> Option<SVector<f64, 3>> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for p in q {
        let row = Vector3::new(p.x, p.y, 1.0);
        ata += row * row.transpose();
        atb -= row * p.norm_squared();
    }
    let sol = ata.cholesky()?.solve(&atb);
    let (cx, cy) = (-sol[0] / 2.0, -sol[1] / 2.0);
    let r2 = cx * cx + cy * cy - sol[2];
    let c = Vector2::new(cx, cy);
    let r = if r2 > 0.0 {
        r2.sqrt()
    } else {
        q.iter().map(|p| (p - c).norm()).sum::<f64>() / q.len() as f64
    };
    Some(SVector::<f64, 3>::new(cx, cy, r))
}

/// A nonlinear least-squares problem with `P` parameters, linearised about
/// a state and updated by a local step (so the state may live on a manifold).
trait LeastSquares<const P: usize> {
    type State: Clone;
    /// JᵀJ, Jᵀr and Σ r² at `s`.
    fn linearize(&self, s: &Self::State) -> (SMatrix<f64, P, P>, SVector<f64, P>, f64);
    /// Σ r² at `s`.
    fn cost(&self, s: &Self::State) -> f64;
    /// The state moved by the local step `d`.
    fn retract(&self, s: &Self::State, d: &SVector<f64, P>) -> Self::State;
}

/// Levenberg–Marquardt with Marquardt's diagonal scaling. Returns the best
/// state and its Σ r².
fn minimize<const P: usize, L: LeastSquares<P>>(problem: &L, start: L::State) -> (L::State, f64) {
    let mut s = start;
    let (mut jtj, mut jtr, mut cost) = problem.linearize(&s);
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let floor = 1e-12 * jtj.diagonal().max().max(f64::MIN_POSITIVE);
        let mut accepted = None;
        while lambda < 1e16 {
            let mut a = jtj;
            for i in 0..P {
                a[(i, i)] += lambda * jtj[(i, i)].max(floor);
            }
            if let Some(ch) = a.cholesky() {
                let d = -ch.solve(&jtr);
                let cand = problem.retract(&s, &d);
                let c = problem.cost(&cand);
                if c < cost {
                    accepted = Some((cand, d.norm()));
                    break;
                }
            }
            lambda *= 10.0;
        }
        let Some((cand, step)) = accepted else { break };
        s = cand;
        (jtj, jtr, cost) = problem.linearize(&s);
        lambda = (lambda * 0.1).max(1e-15);
        if step <= STEP_TOL {
            break;
        }
    }
    (s, cost)
}

/// Geometric circle fit in the plane: parameters (centre x, centre y, r).
struct CircleProblem<'a> {
    pts: &'a [Vector2<f64>],
}

impl LeastSquares<3> for CircleProblem<'_> {
    type State = SVector<f64, 3>;

    fn linearize(&self, s: &Self::State) -> (SMatrix<f64, 3, 3>, SVector<f64, 3>, f64) {
        let (mut jtj, mut jtr, mut cost) = (SMatrix::<f64, 3, 3>::zeros(), SVector::zeros(), 0.0);
        let c = Vector2::new(s[0], s[1]);
        for p in self.pts {
            let d = p - c;
            let rho = d.norm();
            let n = if rho > 0.0 { d / rho } else { Vector2::zeros() };
            let r = rho - s[2];
            let j = SVector::<f64, 3>::new(-n.x, -n.y, -1.0);
            jtj += j * j.transpose();
            jtr += j * r;
            cost += r * r;
        }
        (jtj, jtr, cost)
    }

    fn cost(&self, s: &Self::State) -> f64 {
        let c = Vector2::new(s[0], s[1]);
        self.pts
            .iter()
            .map(|p| ((p - c).norm() - s[2]).powi(2))
            .sum()
    }

    fn retract(&self, s: &Self::State, d: &SVector<f64, 3>) -> Self::State {
        s + d
    }
}

/// A cylinder in normalised units: unit axis, the axis point nearest the
/// origin (the centroid), radius.
#[derive(Debug, Clone, Copy)]
struct Cylinder {
    axis: Vector3<f64>,
    point: Vector3<f64>,
    radius: f64,
}

impl Cylinder {
    fn new(axis: Vector3<f64>, point: Vector3<f64>, radius: f64) -> Cylinder {
        let point = point - point.dot(&axis) * axis;
        Cylinder {
            axis,
            point,
            radius,
        }
    }

    /// Residual of `x` and its (unit-direction-to-axis, height) terms.
    fn residual(&self, x: &Vector3<f64>) -> (f64, Vector3<f64>, f64) {
        let w = x - self.point;
        let h = w.dot(&self.axis);
        let q = w - h * self.axis;
        let rho = q.norm();
        let n = if rho > 0.0 { q / rho } else { Vector3::zeros() };
        (rho - self.radius, n, h)
    }
}

/// Free cylinder fit. Local step: (tilt of the axis along u, along v; shift
/// of the axis point along u, along v; radius), with (u, v) the tangent
/// basis of the current axis. Tilting pivots the axis about `point`.
struct CylinderProblem<'a> {
    pts: &'a [Vector3<f64>],
}

impl LeastSquares<5> for CylinderProblem<'_> {
    type State = Cylinder;

    fn linearize(&self, s: &Cylinder) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>, f64) {
        let (u, v) = tangent_basis(&s.axis);
        let (mut jtj, mut jtr, mut cost) = (SMatrix::<f64, 5, 5>::zeros(), SVector::zeros(), 0.0);
        for x in self.pts {
            let (r, n, h) = s.residual(x);
            let (nu, nv) = (n.dot(&u), n.dot(&v));
            let j = SVector::<f64, 5>::from([-h * nu, -h * nv, -nu, -nv, -1.0]);
            jtj += j * j.transpose();
            jtr += j * r;
            cost += r * r;
        }
        (jtj, jtr, cost)
    }

    fn cost(&self, s: &Cylinder) -> f64 {
        self.pts.iter().map(|x| s.residual(x).0.powi(2)).sum()
    }

    fn retract(&self, s: &Cylinder, d: &SVector<f64, 5>) -> Cylinder {
        let (u, v) = tangent_basis(&s.axis);
        let axis = (s.axis + d[0] * u + d[1] * v).normalize();
        Cylinder::new(axis, s.point + d[2] * u + d[3] * v, s.radius + d[4])
    }
}

#[cfg(test)]
mod tests;
