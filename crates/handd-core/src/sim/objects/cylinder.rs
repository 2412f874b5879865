//! A finite solid cylinder with flat caps: `center` (midpoint of the axis),
//! unit `axis`, `radius`, `length`.
//!
//! Contact with a link box: the largest support gap `g(d)` over the
//! directions where the signed distance between a box and a finite cylinder
//! can be attained — the normals of the smooth parts of their Minkowski
//! difference and the closest-pair directions:
//!
//! - **side** (all d ⟂ axis at once, exactly): the box's shadow on the plane
//!   ⟂ axis is a convex polygon; its 2D signed distance to the axis minus the
//!   radius is the gap. The contact lifts the polygon's closest point back to
//!   the box (a segment parallel to the axis, or a point), clips it to the
//!   cylinder's length and takes the midpoint, so a pad lying along the
//!   cylinder touches at the middle of the tangent line.
//! - **caps** (d = ±axis): the deepest box feature along the axis, as for a
//!   plane. Its midpoint when that lies on the disk; for an edge overhanging
//!   the rim, the midpoint of the part of the edge over the disk; for a face
//!   overhanging the rim, the midpoint of the chord from the face point
//!   nearest the axis toward the face centre (not the centroid of the
//!   face–disk overlap: an approximation of the point, not of the distance).
//! - **box faces** (d = ± each box axis): a box face against the rim.
//! - **box edges against a rim**: for each of the 12 edges and 2 rims, the
//!   edge points locally closest to the rim circle (16 samples, then the
//!   zero of the derivative around each sampled minimum), and the directions
//!   rim→edge and edge × tangent there. Edges that cannot reach a rim (by a
//!   bound from the other candidates, see `rim_reach`) are skipped.
//!
//! Exactness: when separated the closest pair is one of side, cap, face–rim,
//! edge–rim or vertex–rim, so the distance is exact (the rim pairs to
//! rounding). When penetrating, the largest gap is the exact depth if the
//! minimal translation leaves through the side, a cap, a box face on the
//! rim, or an edge under the rim at one of its locally closest points (the
//! only smooth parts of the Minkowski difference); a deeper edge–rim
//! configuration whose binding pair is not such a point would give a lower
//! bound of the signed distance (too large a depth). The value is
//! continuous and exactly zero at touching.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::placed::{Feature, PlacedBox, TIE, convex_hull};
use super::{BoxContact, check_common, check_finite, check_positive, normalised, unit};
use crate::estimation::geometry::Vec3;
use crate::sim::scene_error::SceneError;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// Midpoint of the axis segment, world, m.
    pub center: Vec3,
    /// Axis direction, normalised on validation.
    pub axis: Vec3,
    pub radius: f64,
    /// Full length between the caps, m.
    pub length: f64,
}

/// The cylinder's geometry as vectors: centre, unit axis, two unit vectors
/// completing a right-handed frame, radius and half length.
#[derive(Debug, Clone, Copy)]
struct Frame {
    c: Vector3<f64>,
    a: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    r: f64,
    hl: f64,
}

/// A candidate contact: the gap along `normal` and a point of the object.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    value: f64,
    normal: Vector3<f64>,
    point_object: Vector3<f64>,
}

impl Frame {
    fn new(cyl: &Cylinder) -> Frame {
        let a = unit(&cyl.axis);
        let helper = if a.x.abs() < 0.6 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = helper.cross(&a).normalize();
        Frame {
            c: Vector3::from(cyl.center),
            a,
            e1,
            e2: a.cross(&e1),
            r: cyl.radius,
            hl: cyl.length / 2.0,
        }
    }

    /// `max d·y` over the cylinder.
    fn support_value(&self, d: &Vector3<f64>) -> f64 {
        let da = d.dot(&self.a);
        d.dot(&self.c) + self.hl * da.abs() + self.r * (d - da * self.a).norm()
    }

    /// A point of the cylinder reaching `max d·y` (the middle of the tied
    /// segment or disk when `d` is within 1e-12 of ⟂ or ∥ to the axis).
    fn support_point(&self, d: &Vector3<f64>) -> Vector3<f64> {
        let da = d.dot(&self.a);
        let dp = d - da * self.a;
        let axial = if da.abs() <= 1e-12 {
            0.0
        } else {
            da.signum() * self.hl
        };
        let radial = match dp.try_normalize(1e-12) {
            Some(u) => self.r * u,
            None => Vector3::zeros(),
        };
        self.c + axial * self.a + radial
    }

    /// The component of `x − o` in the plane ⟂ axis.
    fn flat(&self, x: &Vector3<f64>, o: &Vector3<f64>) -> Vector3<f64> {
        let w = x - o;
        w - self.a.dot(&w) * self.a
    }

    /// Squared distance from `x` to the rim circle centred at `cr`.
    fn dist2_to_rim(&self, x: &Vector3<f64>, cr: &Vector3<f64>) -> f64 {
        let z = self.a.dot(&(x - cr));
        let rho = self.flat(x, cr).norm();
        (rho - self.r).powi(2) + z * z
    }
}

impl Cylinder {
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        let f = Frame::new(self);
        let z = f.a.dot(&(p - f.c));
        let dr = f.flat(p, &f.c).norm() - f.r;
        let dz = z.abs() - f.hl;
        if dr > 0.0 || dz > 0.0 {
            dr.max(0.0).hypot(dz.max(0.0))
        } else {
            dr.max(dz)
        }
    }

    pub fn normal_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let f = Frame::new(self);
        let z = f.a.dot(&(p - f.c));
        let radial = f.flat(p, &f.c);
        let rho_hat = radial.try_normalize(0.0).unwrap_or(f.e1);
        let cap = if z < 0.0 { -f.a } else { f.a };
        let (dr, dz) = (radial.norm() - f.r, z.abs() - f.hl);
        if dr > 0.0 || dz > 0.0 {
            (dr.max(0.0) * rho_hat + dz.max(0.0) * cap).normalize()
        } else if dr > dz {
            rho_hat
        } else {
            cap
        }
    }

    pub(crate) fn contact(&self, b: &PlacedBox) -> BoxContact {
        let f = Frame::new(self);
        let tol = TIE * b.scale().max(f.r);
        let mut found = vec![side(&f, b), cap(&f, b, 1.0), cap(&f, b, -1.0)];
        for i in 0..3 {
            found.push(along(&f, b, b.axis(i)));
            found.push(along(&f, b, -b.axis(i)));
        }
        let mut best = found[0];
        let mut consider = |c: Candidate| {
            if c.value > best.value + tol {
                best = c;
            }
        };
        found.iter().skip(1).for_each(|c| consider(*c));
        for d in rim_directions(&f, b, rim_reach(self, b, &found)) {
            consider(along(&f, b, d));
            consider(along(&f, b, -d));
        }
        BoxContact::from_object_point(best.value, best.point_object, best.normal)
    }

    pub(crate) fn validated(mut self, path: &str) -> Result<Cylinder, SceneError> {
        check_common(&self.name, self.friction, path)?;
        check_finite(&self.center, format!("{path}.center"))?;
        self.axis = normalised(&self.axis, format!("{path}.axis"))?;
        check_positive(self.radius, format!("{path}.radius"))?;
        check_positive(self.length, format!("{path}.length"))?;
        Ok(self)
    }
}

/// The gap along an arbitrary unit direction `d`, touching at the
/// cylinder's support point.
fn along(f: &Frame, b: &PlacedBox, d: Vector3<f64>) -> Candidate {
    Candidate {
        value: b.lowest_along(&d).value - f.support_value(&d),
        normal: d,
        point_object: f.support_point(&d),
    }
}

/// The side candidate: the 2D distance from the axis to the box's shadow.
fn side(f: &Frame, b: &PlacedBox) -> Candidate {
    let shadow: Vec<Vector2<f64>> = b
        .corners_world()
        .iter()
        .map(|v| Vector2::new((v - f.c).dot(&f.e1), (v - f.c).dot(&f.e2)))
        .collect();
    let p2 = origin_vs_polygon(&convex_hull(&shadow), b.scale());
    let normal = p2.dir.x * f.e1 + p2.dir.y * f.e2;
    let foot = f.c + p2.point.x * f.e1 + p2.point.y * f.e2;
    let zm = lift(f, b, &foot);
    Candidate {
        value: p2.signed - f.r,
        normal,
        point_object: f.c + zm * f.a + f.r * normal,
    }
}

/// Axial coordinate of the midpoint of the box points above `foot` (a point
/// of the plane ⟂ axis through the centre), clipped to the cylinder.
fn lift(f: &Frame, b: &PlacedBox, foot: &Vector3<f64>) -> f64 {
    let (z0, z1) = b.clip_line(foot, &f.a, TIE * b.scale()).unwrap_or_else(|| {
        let z = f.a.dot(&(b.center() - f.c));
        (z, z)
    });
    let (lo, hi) = (z0.max(-f.hl), z1.min(f.hl));
    if lo <= hi {
        (lo + hi) / 2.0
    } else if z0 > f.hl {
        f.hl
    } else {
        -f.hl
    }
}

/// The origin against a convex polygon (counter-clockwise): `signed` is the
/// distance to it (> 0 outside) or minus the distance to its boundary
/// (inside); `point` the polygon point where the disk is met; `dir` the unit
/// direction from the origin toward that contact.
#[derive(Debug, Clone, Copy)]
struct Polygon2 {
    signed: f64,
    point: Vector2<f64>,
    dir: Vector2<f64>,
}

fn origin_vs_polygon(hull: &[Vector2<f64>], scale: f64) -> Polygon2 {
    let n = hull.len();
    if n < 3 {
        return origin_vs_segment(hull);
    }
    let mut inside = true;
    // Nearest boundary point: (distance, point, outward normal, at a vertex).
    let mut near = (f64::INFINITY, Vector2::zeros(), Vector2::zeros(), false);
    // Nearest edge line from inside: (distance, outward normal).
    let mut face = (f64::INFINITY, Vector2::zeros());
    for i in 0..n {
        let (p, e) = (hull[i], hull[(i + 1) % n] - hull[i]);
        let m = Vector2::new(e.y, -e.x) / e.norm();
        let fi = m.dot(&p);
        inside &= fi >= 0.0;
        if fi < face.0 {
            face = (fi, m);
        }
        let t = (-p.dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
        let c = p + t * e;
        if c.norm() < near.0 {
            near = (c.norm(), c, m, t <= 0.0 || t >= 1.0);
        }
    }
    if inside {
        return Polygon2 {
            signed: -face.0,
            point: face.0 * face.1,
            dir: -face.1,
        };
    }
    let (d, c, m, vertex) = near;
    let dir = if vertex && d > TIE * scale { c / d } else { -m };
    Polygon2 {
        signed: d,
        point: c,
        dir,
    }
}

/// A degenerate shadow (a point or a segment; not produced by a real box).
fn origin_vs_segment(pts: &[Vector2<f64>]) -> Polygon2 {
    let p = pts.first().copied().unwrap_or_default();
    let e = pts.last().copied().unwrap_or_default() - p;
    let t = if e.norm_squared() > 0.0 {
        (-p.dot(&e) / e.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let c = p + t * e;
    Polygon2 {
        signed: c.norm(),
        point: c,
        dir: c.try_normalize(0.0).unwrap_or_else(Vector2::x),
    }
}

/// A cap candidate, `s = +1` for the cap at `center + axis·length/2`.
fn cap(f: &Frame, b: &PlacedBox, s: f64) -> Candidate {
    let n = s * f.a;
    let low = b.lowest_along(&n);
    let cap_c = f.c + s * f.hl * f.a;
    Candidate {
        value: low.value - n.dot(&cap_c),
        normal: n,
        point_object: cap_point(f, b, &low, &cap_c),
    }
}

/// A point of the cap disk under the deepest feature `low`.
fn cap_point(f: &Frame, b: &PlacedBox, low: &Feature, cap_c: &Vector3<f64>) -> Vector3<f64> {
    let mid = b.to_world(&low.mid());
    let chosen = if f.flat(&mid, cap_c).norm() <= f.r {
        mid
    } else {
        match low.free_axes() {
            1 => edge_over_disk(f, b, low, cap_c).unwrap_or(mid),
            2 => face_over_disk(f, b, low, cap_c, &mid),
            _ => mid,
        }
    };
    let off = f.flat(&chosen, cap_c);
    let len = off.norm();
    cap_c + if len > f.r { off * (f.r / len) } else { off }
}

/// The midpoint of the part of an edge lying over the disk.
fn edge_over_disk(
    f: &Frame,
    b: &PlacedBox,
    low: &Feature,
    cap_c: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let (p, q) = (b.to_world(&low.lo), b.to_world(&low.hi));
    let fp = f.flat(&p, cap_c);
    let (l0, l1) = disk_interval(&fp, &(f.flat(&q, cap_c) - fp), f.r)?;
    let (l0, l1) = (l0.max(0.0), l1.min(1.0));
    (l0 <= l1).then(|| p + (l0 + l1) / 2.0 * (q - p))
}

/// A point of a face overhanging the rim that lies over the disk: the
/// midpoint of the chord from the face point nearest the axis toward the
/// face centre.
fn face_over_disk(
    f: &Frame,
    b: &PlacedBox,
    low: &Feature,
    cap_c: &Vector3<f64>,
    mid: &Vector3<f64>,
) -> Vector3<f64> {
    let cl = b.to_local(cap_c);
    let inner = b.to_world(&Vector3::from_fn(|i, _| cl[i].clamp(low.lo[i], low.hi[i])));
    let fi = f.flat(&inner, cap_c);
    if fi.norm() >= f.r {
        return inner;
    }
    let l1 = disk_interval(&fi, &(f.flat(mid, cap_c) - fi), f.r).map_or(0.0, |(_, l1)| l1.min(1.0));
    inner + l1 / 2.0 * (mid - inner)
}

/// The parameters λ with `|f0 + λ·fd| ≤ r`.
fn disk_interval(f0: &Vector3<f64>, fd: &Vector3<f64>, r: f64) -> Option<(f64, f64)> {
    let (a, hb, c) = (fd.norm_squared(), f0.dot(fd), f0.norm_squared() - r * r);
    if a <= 1e-300 {
        return (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let disc = hb * hb - a * c;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    Some(((-hb - sq) / a, (-hb + sq) / a))
}

/// How far from a rim circle the box may be and still have the rim decide
/// the contact. If the rim binds, the box is `d(box, rim) = s` from it when
/// separated (s ≤ U, any known box–cylinder point-pair distance: corners
/// and the non-rim candidates whose box point is in the box) and within the
/// depth `−s ≤ −max(non-rim gaps)` when penetrating.
fn rim_reach(cyl: &Cylinder, b: &PlacedBox, found: &[Candidate]) -> f64 {
    let corners = b.corners_world().map(|v| cyl.signed_distance(&v));
    let pairs = found
        .iter()
        .filter(|c| c.value > 0.0 && inside(b, &(c.point_object + c.value * c.normal)))
        .map(|c| c.value);
    let upper = corners
        .into_iter()
        .chain(pairs)
        .fold(f64::INFINITY, f64::min);
    let best = found
        .iter()
        .map(|c| c.value)
        .fold(f64::NEG_INFINITY, f64::max);
    upper.max(-best)
}

fn inside(b: &PlacedBox, x: &Vector3<f64>) -> bool {
    let l = b.to_local(x);
    let eps = 1e-9 * b.scale();
    (0..3).all(|i| l[i] >= b.lo[i] - eps && l[i] <= b.hi[i] + eps)
}

/// Candidate directions for box edges (and vertices) against the two rims,
/// for the edges that may come within `reach` of a rim.
fn rim_directions(f: &Frame, b: &PlacedBox, reach: f64) -> Vec<Vector3<f64>> {
    let mut dirs = Vec::new();
    for (p, q) in b.edges_world() {
        for s in [1.0, -1.0] {
            let cr = f.c + s * f.hl * f.a;
            let near = f.dist2_to_rim(&((p + q) / 2.0), &cr).sqrt() - (q - p).norm() / 2.0;
            if near > reach {
                continue;
            }
            for t in closest_to_rim(f, &cr, &p, &q) {
                let x = p + t * (q - p);
                let Some(rho) = f.flat(&x, &cr).try_normalize(TIE * f.r) else {
                    continue;
                };
                let tangent = f.a.cross(&rho);
                for d in [x - cr - f.r * rho, (q - p).cross(&tangent)] {
                    if let Some(u) = d.try_normalize(1e-300) {
                        dirs.push(u);
                    }
                }
            }
        }
    }
    dirs
}

/// The parameters t ∈ [0, 1] of the points of segment `[p, q]` locally
/// closest to the rim circle at `cr`: 16 samples; around each sampled local
/// minimum the zero of the derivative (Illinois regula falsi), which pins
/// the stationary point to rounding where the squared distance itself is
/// too flat to resolve it; golden section where no sign change brackets it.
fn closest_to_rim(f: &Frame, cr: &Vector3<f64>, p: &Vector3<f64>, q: &Vector3<f64>) -> Vec<f64> {
    const SAMPLES: usize = 16;
    let u = q - p;
    let g = |t: f64| f.dist2_to_rim(&(p + t * u), cr);
    let step = 1.0 / SAMPLES as f64;
    let v: Vec<f64> = (0..=SAMPLES).map(|i| g(i as f64 * step)).collect();
    // d/dt of |x − rim(x)|²/2 along the edge (the rim point is the closest).
    let slope = |t: f64| {
        let x = p + t * u;
        let rho = f.flat(&x, cr).try_normalize(0.0).unwrap_or(f.e1);
        u.dot(&(x - cr - f.r * rho))
    };
    (0..=SAMPLES)
        .filter(|&k| (k == 0 || v[k] <= v[k - 1]) && (k == SAMPLES || v[k] < v[k + 1]))
        .map(|k| {
            let tk = k as f64 * step;
            let (lo, hi) = ((tk - step).max(0.0), (tk + step).min(1.0));
            match stationary(&slope, lo, hi) {
                Some(t) => t,
                None => golden_min(&g, lo, hi),
            }
        })
        .collect()
}

/// The minimiser on `[lo, hi]` given the increasing derivative `slope`: an
/// end where the slope already points inward, else the zero of the slope
/// (Illinois), or `None` when the slope does not change sign.
fn stationary(slope: &impl Fn(f64) -> f64, lo: f64, hi: f64) -> Option<f64> {
    let (mut a, mut b) = (lo, hi);
    let (mut fa, mut fb) = (slope(a), slope(b));
    if fa >= 0.0 {
        return (a == 0.0).then_some(0.0);
    }
    if fb <= 0.0 {
        return (b == 1.0).then_some(1.0);
    }
    let (mut c, mut side) = (a, 0);
    for _ in 0..60 {
        let next = ((a * fb - b * fa) / (fb - fa)).clamp(a, b);
        let done = (next - c).abs() <= 1e-16;
        c = next;
        let fc = slope(c);
        if fc == 0.0 || done {
            break;
        }
        if fc < 0.0 {
            (a, fa) = (c, fc);
            if side == -1 {
                fb /= 2.0;
            }
            side = -1;
        } else {
            (b, fb) = (c, fc);
            if side == 1 {
                fa /= 2.0;
            }
            side = 1;
        }
    }
    Some(c)
}

/// Golden-section search for a minimum of `g` on `[lo, hi]`.
fn golden_min(g: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
    let (mut f1, mut f2) = (g(x1), g(x2));
    for _ in 0..48 {
        if f1 < f2 {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - phi * (hi - lo);
            f1 = g(x1);
        } else {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + phi * (hi - lo);
            f2 = g(x2);
        }
    }
    (lo + hi) / 2.0
}
