//! Steps 2–4 of algorithm 4.1.1: the conditioning test, the least-squares
//! intersection of the planes `n_i · x = d_i`, and the extent test against
//! the face rectangles.
//!
//! With `N = Σ n nᵀ` (eigenvalues λ1 ≥ λ2 ≥ λ3) and `g = 1 − cos(min_angle)`:
//! λ2 < g means every normal is within about `min_angle` of one line (the
//! planes are nearly parallel or anti-parallel) and the candidate is
//! degenerate; λ3 ≥ g gives a point (solve `N x = Σ n d`); otherwise the
//! planes meet in a line along the λ3 eigenvector, through the least-squares
//! point in the span of the two strong eigenvectors. For two planes at angle
//! φ the eigenvalues are exactly 1 ± |cos φ| and 0, so λ2 < g is φ < min_angle
//! (or φ > 180° − min_angle); that case is solved in closed form.
//!
//! Positions are relative to the reference origin of [`super::prepared`].

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::prepared::{FaceGeom, LinkFrame};

/// The outcome of the conditioning test and the intersection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Intersection {
    /// The planes are too close to parallel; `angle` (rad) is the spread
    /// equivalent to λ2, `point` the reference origin projected onto the
    /// mean plane (only for reporting).
    Degenerate {
        angle: f64,
        point: Vector3<f64>,
    },
    /// The planes meet in the line `x0 + t dir` (|dir| = 1).
    Line {
        x0: Vector3<f64>,
        dir: Vector3<f64>,
    },
    Point {
        x: Vector3<f64>,
    },
}

/// The angle whose λ-equivalent is `lambda2`: `acos(1 − λ2)`.
fn spread_angle(lambda2: f64) -> f64 {
    (1.0 - lambda2).clamp(-1.0, 1.0).acos()
}

/// Two planes, closed form: x0 = α n1 + β n2 with n_i · x0 = d_i.
pub(super) fn intersect_two(
    (n1, d1): (Vector3<f64>, f64),
    (n2, d2): (Vector3<f64>, f64),
    gap: f64,
) -> Intersection {
    let c = n1.dot(&n2);
    let lambda2 = 1.0 - c.abs();
    if lambda2 < gap {
        let mean = if c >= 0.0 { n1 + n2 } else { n1 - n2 };
        let b = if c >= 0.0 { d1 + d2 } else { d1 - d2 };
        let m2 = mean.norm_squared();
        let point = if m2 > 0.0 { mean * (b / m2) } else { n1 * d1 };
        return Intersection::Degenerate {
            angle: spread_angle(lambda2),
            point,
        };
    }
    let s = 1.0 - c * c;
    let alpha = (d1 - c * d2) / s;
    let beta = (d2 - c * d1) / s;
    Intersection::Line {
        x0: n1 * alpha + n2 * beta,
        dir: n1.cross(&n2).normalize(),
    }
}

/// Any number of planes, through the eigen-decomposition of `N`.
pub(super) fn intersect_many(planes: &[(Vector3<f64>, f64)], gap: f64) -> Intersection {
    let mut n = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (normal, d) in planes {
        n += normal * normal.transpose();
        b += normal * *d;
    }
    let eig = SymmetricEigen::new(n);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let lambda = order.map(|i| eig.eigenvalues[i]);
    let vec = order.map(|i| eig.eigenvectors.column(i).into_owned());
    let solve =
        |k: usize| -> Vector3<f64> { (0..k).map(|i| vec[i] * (vec[i].dot(&b) / lambda[i])).sum() };
    if lambda[1] < gap {
        Intersection::Degenerate {
            angle: spread_angle(lambda[1]),
            point: solve(1),
        }
    } else if lambda[2] >= gap {
        Intersection::Point { x: solve(3) }
    } else {
        Intersection::Line {
            x0: solve(2),
            dir: vec[2].normalize(),
        }
    }
}

/// The interval of `t` with `lo ≤ q + t w ≤ hi`; empty is `lo > hi`.
fn slab(q: f64, w: f64, lo: f64, hi: f64) -> (f64, f64) {
    if w.abs() < 1e-12 {
        if q >= lo && q <= hi {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (f64::INFINITY, f64::NEG_INFINITY)
        }
    } else {
        let k = 1.0 / w;
        let (a, b) = ((lo - q) * k, (hi - q) * k);
        if a <= b { (a, b) } else { (b, a) }
    }
}

/// The interval of `t` for which `x0 + t dir` lies within `tol` of the
/// rectangle of face `g` (in-plane bounds and off-plane distance).
pub(super) fn face_interval(
    frame: &LinkFrame,
    g: &FaceGeom,
    x0: &Vector3<f64>,
    dir: &Vector3<f64>,
    tol: f64,
) -> (f64, f64) {
    let q = frame.link_point(x0);
    let w = frame.link_dir(dir);
    let (mut lo, mut hi) = slab(q[g.axis], w[g.axis], g.level - tol, g.level + tol);
    for (k, min, max) in g.extent {
        let (a, b) = slab(q[k], w[k], min - tol, max + tol);
        lo = lo.max(a);
        hi = hi.min(b);
    }
    (lo, hi)
}

/// How far a link-frame point is outside face `g`'s rectangle in its plane
/// and how far it is off the plane (m, both ≥ 0).
pub(super) fn point_violation(q: &Vector3<f64>, g: &FaceGeom) -> (f64, f64) {
    let outside = g
        .extent
        .iter()
        .map(|&(k, min, max)| (min - q[k]).max(q[k] - max).max(0.0))
        .fold(0.0, f64::max);
    (outside, (q[g.axis] - g.level).abs())
}

/// The largest violation of a point (in-plane or off-plane), m.
fn violation(frame: &LinkFrame, g: &FaceGeom, x: &Vector3<f64>) -> f64 {
    let (outside, off) = point_violation(&frame.link_point(x), g);
    outside.max(off)
}

/// The smallest distance by which the line `x0 + t dir` misses the
/// rectangle of face `g` (minimum over t of the largest axis violation, a
/// convex function of t, by golden-section search over ±1 m). Used only to
/// word rejections.
pub(super) fn line_miss(
    frame: &LinkFrame,
    g: &FaceGeom,
    x0: &Vector3<f64>,
    dir: &Vector3<f64>,
) -> f64 {
    let f = |t: f64| violation(frame, g, &(x0 + dir * t));
    let (_, value) = super::energy::golden(f, -1.0, 1.0, 1e-9);
    value
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(n: Vector3<f64>, x: Vector3<f64>) -> (Vector3<f64>, f64) {
        let n = n.normalize();
        (n, n.dot(&x))
    }

    #[test]
    fn two_planes_at_known_angle() {
        // z = 0.01 and a plane through (0, 0, 0.01) tilted by 10° about x:
        // they meet in the line through (0, 0, 0.01) along x.
        let a = 10f64.to_radians();
        let p = Vector3::new(0.0, 0.0, 0.01);
        let p1 = plane(Vector3::z(), p);
        let p2 = plane(Vector3::new(0.0, -a.sin(), a.cos()), p);
        let gap = 1.0 - 2f64.to_radians().cos();
        match intersect_two(p1, p2, gap) {
            Intersection::Line { x0, dir } => {
                assert!((x0 - p).norm() < 1e-15, "{x0:?}");
                assert!((dir.cross(&Vector3::x())).norm() < 1e-15);
            }
            other => panic!("{other:?}"),
        }
        // The eigen path gives the same line (up to the direction's sign).
        match intersect_many(&[p1, p2], gap) {
            Intersection::Line { x0, dir } => {
                assert!((x0 - p).norm() < 1e-12, "{x0:?}");
                assert!(dir.cross(&Vector3::x()).norm() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn nearly_parallel_and_anti_parallel_planes_are_degenerate() {
        let gap = 1.0 - 2f64.to_radians().cos();
        let a = 1.5f64.to_radians();
        let p1 = plane(Vector3::z(), Vector3::zeros());
        let p2 = plane(Vector3::new(0.0, a.sin(), a.cos()), Vector3::zeros());
        let p3 = plane(-Vector3::new(a.sin(), 0.0, a.cos()), Vector3::zeros());
        for other in [p2, p3] {
            match intersect_two(p1, other, gap) {
                Intersection::Degenerate { angle, .. } => {
                    assert!((angle - a).abs() < 1e-9, "{}", angle.to_degrees())
                }
                r => panic!("{r:?}"),
            }
        }
    }

    #[test]
    fn three_planes_meet_in_their_common_point() {
        let p = Vector3::new(0.02, -0.01, 0.03);
        let planes = [
            plane(Vector3::new(0.0, 0.1, 1.0), p),
            plane(Vector3::new(0.1, 0.0, 1.0), p),
            plane(Vector3::new(-0.1, -0.1, 1.0), p),
        ];
        match intersect_many(&planes, 1.0 - 2f64.to_radians().cos()) {
            Intersection::Point { x } => assert!((x - p).norm() < 1e-12, "{x:?}"),
            r => panic!("{r:?}"),
        }
        // Normals in one plane (all rotated about x): a line along x.
        let planes = [
            plane(Vector3::new(0.0, 0.0, 1.0), p),
            plane(Vector3::new(0.0, 0.1, 1.0), p),
            plane(Vector3::new(0.0, -0.2, 1.0), p),
        ];
        match intersect_many(&planes, 1.0 - 2f64.to_radians().cos()) {
            Intersection::Line { x0, dir } => {
                assert!(dir.cross(&Vector3::x()).norm() < 1e-12);
                assert!(((x0 - p).cross(&Vector3::x())).norm() < 1e-12);
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn clipping_a_line_to_a_face() {
        // The face z = −0.007 of the box [0, 0.045] × [−0.009, 0.009] in the
        // identity frame, and the line through (0, 0.003, −0.007) along
        // (1, 1, 0)/√2: x = s/√2 ≥ 0 gives s ≥ 0 and y = 0.003 + s/√2 ≤ 0.009
        // gives s ≤ 0.006√2 (before x reaches 0.045).
        let g = FaceGeom {
            face: crate::estimation::model::FaceRef {
                link: 0,
                face: crate::estimation::model::Face::NegZ,
            },
            axis: 2,
            level: -0.007,
            extent: [(0, 0.0, 0.045), (1, -0.009, 0.009)],
            normal: -Vector3::z(),
        };
        let frame = LinkFrame {
            rot: Matrix3::identity(),
            origin: Vector3::zeros(),
        };
        let dir = Vector3::new(1.0, 1.0, 0.0).normalize();
        let x0 = Vector3::new(0.0, 0.003, -0.007);
        let (lo, hi) = face_interval(&frame, &g, &x0, &dir, 0.0);
        assert!(lo.abs() < 1e-15 && (hi - 0.006 * 2f64.sqrt()).abs() < 1e-15);
        // Lifted 2 mm off the plane, it misses by 2 mm.
        let lifted = x0 + Vector3::new(0.0, 0.0, 0.002);
        let (lo, hi) = face_interval(&frame, &g, &lifted, &dir, 1e-3);
        assert!(lo > hi);
        let miss = line_miss(&frame, &g, &lifted, &dir);
        assert!((miss - 0.002).abs() < 1e-8, "{miss}");
    }
}
