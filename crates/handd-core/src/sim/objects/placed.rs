//! A box placed in world (a link box at its pose, or a box object), and the
//! small closest-point routines the contact queries share.
//!
//! Units: metres. A `PlacedBox` is the set `{origin + rot · p : lo ≤ p ≤ hi}`;
//! the columns of `rot` are the box's own axes in world.

use nalgebra::{Isometry3, Matrix3, Vector2, Vector3};

use crate::estimation::model::LinkBox;

/// Relative tolerance for ties: two features whose heights along a direction
/// differ by less than `TIE × (largest box edge)` count as equally deep.
pub(crate) const TIE: f64 = 1e-12;

#[derive(Debug, Clone)]
pub(crate) struct PlacedBox {
    pub rot: Matrix3<f64>,
    pub origin: Vector3<f64>,
    pub lo: Vector3<f64>,
    pub hi: Vector3<f64>,
}

/// The lowest part of a box along a direction: the value `min d·x` and the
/// tied set `{lo ≤ p ≤ hi}` (box frame) of points reaching it — a vertex, an
/// edge or a face.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Feature {
    pub value: f64,
    pub lo: Vector3<f64>,
    pub hi: Vector3<f64>,
}

impl Feature {
    pub fn mid(&self) -> Vector3<f64> {
        (self.lo + self.hi) / 2.0
    }

    /// How many box axes are free in the tied set (0 vertex, 1 edge, 2 face).
    pub fn free_axes(&self) -> usize {
        (0..3).filter(|&i| self.hi[i] > self.lo[i]).count()
    }
}

impl PlacedBox {
    pub fn link(b: &LinkBox, world_t_link: &Isometry3<f64>) -> PlacedBox {
        PlacedBox {
            rot: world_t_link.rotation.to_rotation_matrix().into_inner(),
            origin: world_t_link.translation.vector,
            lo: Vector3::from(b.min),
            hi: Vector3::from(b.max),
        }
    }

    /// A box of half extents `half` centred at `center` with axes `rot`.
    pub fn centred(center: Vector3<f64>, half: Vector3<f64>, rot: Matrix3<f64>) -> PlacedBox {
        PlacedBox {
            rot,
            origin: center,
            lo: -half,
            hi: half,
        }
    }

    pub fn to_world(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p + self.origin
    }

    pub fn to_local(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot.tr_mul(&(p - self.origin))
    }

    pub fn axis(&self, i: usize) -> Vector3<f64> {
        self.rot.column(i).into_owned()
    }

    pub fn center(&self) -> Vector3<f64> {
        self.to_world(&((self.lo + self.hi) / 2.0))
    }

    /// The largest edge length (the length scale of tolerances).
    pub fn scale(&self) -> f64 {
        (self.hi - self.lo).max()
    }

    /// Half the width of the box's shadow on a unit direction.
    pub fn radius_along(&self, d: &Vector3<f64>) -> f64 {
        let h = (self.hi - self.lo) / 2.0;
        (0..3).map(|i| h[i] * d.dot(&self.axis(i)).abs()).sum()
    }

    /// Corner `k` in the box frame: bit i of `k` selects `hi` on axis i.
    pub fn corner(&self, k: usize) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            if k >> i & 1 == 1 {
                self.hi[i]
            } else {
                self.lo[i]
            }
        })
    }

    pub fn corners_world(&self) -> [Vector3<f64>; 8] {
        std::array::from_fn(|k| self.to_world(&self.corner(k)))
    }

    /// The twelve edges as world segments.
    pub fn edges_world(&self) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let mut edges = Vec::with_capacity(12);
        for k in 0..8 {
            for i in 0..3 {
                if k >> i & 1 == 0 {
                    let (a, b) = (self.corner(k), self.corner(k | 1 << i));
                    edges.push((self.to_world(&a), self.to_world(&b)));
                }
            }
        }
        edges
    }

    /// `min d·x` over the box and the tied set reaching it (within
    /// `TIE × scale` per axis).
    pub fn lowest_along(&self, d: &Vector3<f64>) -> Feature {
        let dl = self.rot.tr_mul(d);
        let tol = TIE * self.scale();
        let (mut lo, mut hi) = (self.lo, self.hi);
        let mut value = d.dot(&self.origin);
        for i in 0..3 {
            value += (dl[i] * self.lo[i]).min(dl[i] * self.hi[i]);
            if dl[i].abs() * (self.hi[i] - self.lo[i]) <= tol {
                continue;
            }
            if dl[i] > 0.0 {
                hi[i] = lo[i];
            } else {
                lo[i] = hi[i];
            }
        }
        Feature { value, lo, hi }
    }

    /// The parameter interval `[t0, t1]` of the line `p + t·dir` inside the
    /// box grown by `eps`, or `None` when the line misses it.
    pub fn clip_line(&self, p: &Vector3<f64>, dir: &Vector3<f64>, eps: f64) -> Option<(f64, f64)> {
        let (pl, dl) = (self.to_local(p), self.rot.tr_mul(dir));
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..3 {
            let (lo, hi) = (self.lo[i] - eps, self.hi[i] + eps);
            if dl[i] == 0.0 {
                if pl[i] < lo || pl[i] > hi {
                    return None;
                }
                continue;
            }
            let (a, b) = ((lo - pl[i]) / dl[i], (hi - pl[i]) / dl[i]);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        (t0 <= t1).then_some((t0, t1))
    }
}

/// Closest points between segments `[p0, p1]` and `[q0, q1]` (Ericson,
/// Real-Time Collision Detection §5.1.9).
pub(crate) fn closest_points_segments(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    q0: &Vector3<f64>,
    q1: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let tiny = 1e-300;
    let (s, t) = if a <= tiny && e <= tiny {
        (0.0, 0.0)
    } else if a <= tiny {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= tiny {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > tiny {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (p0 + s * d1, q0 + t * d2)
}

/// The convex hull of planar points, counter-clockwise, without collinear
/// or repeated points (Andrew's monotone chain).
pub(crate) fn convex_hull(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut lower = half_hull(pts.iter());
    let mut upper = half_hull(pts.iter().rev());
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

fn half_hull<'a>(pts: impl Iterator<Item = &'a Vector2<f64>>) -> Vec<Vector2<f64>> {
    let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut h: Vec<Vector2<f64>> = Vec::with_capacity(8);
    for p in pts {
        while h.len() >= 2 && cross(&h[h.len() - 2], &h[h.len() - 1], p) <= 0.0 {
            h.pop();
        }
        h.push(*p);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_square_with_interior_and_duplicate_points() {
        let pts = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(1.0, 1.0),
            Vector2::new(0.0, 1.0),
            Vector2::new(0.5, 0.5),
            Vector2::new(1.0, 1.0),
            Vector2::new(0.5, 0.0),
        ];
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        // Counter-clockwise: positive signed area 1.
        let area: f64 = (0..4)
            .map(|i| {
                let (a, b) = (h[i], h[(i + 1) % 4]);
                a.x * b.y - a.y * b.x
            })
            .sum::<f64>()
            / 2.0;
        assert!((area - 1.0).abs() < 1e-15);
    }

    #[test]
    fn crossing_segments_closest_points() {
        let (a, b) = closest_points_segments(
            &Vector3::new(-1.0, 0.0, 0.0),
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::new(0.25, -1.0, 2.0),
            &Vector3::new(0.25, 1.0, 2.0),
        );
        assert!((a - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-15);
        assert!((b - Vector3::new(0.25, 0.0, 2.0)).norm() < 1e-15);
    }

    #[test]
    fn lowest_along_ties_give_face_edge_vertex() {
        let b = PlacedBox::centred(
            Vector3::zeros(),
            Vector3::new(1.0, 2.0, 3.0),
            Matrix3::identity(),
        );
        let f = b.lowest_along(&Vector3::z());
        assert_eq!((f.value, f.free_axes()), (-3.0, 2));
        assert_eq!(f.mid(), Vector3::new(0.0, 0.0, -3.0));
        let e = b.lowest_along(&Vector3::new(0.0, 1.0, 1.0).normalize());
        assert_eq!(e.free_axes(), 1);
        assert_eq!(e.mid(), Vector3::new(0.0, -2.0, -3.0));
        let v = b.lowest_along(&Vector3::new(-1.0, 1.0, 1.0).normalize());
        assert_eq!(v.free_axes(), 0);
        assert!((v.value + 6.0 / 3f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn clip_line_through_box() {
        let b = PlacedBox::centred(
            Vector3::zeros(),
            Vector3::new(1.0, 1.0, 1.0),
            Matrix3::identity(),
        );
        let (t0, t1) = b
            .clip_line(&Vector3::new(0.5, 0.5, -5.0), &Vector3::z(), 0.0)
            .unwrap();
        assert!((t0 - 4.0).abs() < 1e-15 && (t1 - 6.0).abs() < 1e-15);
        assert!(
            b.clip_line(&Vector3::new(1.5, 0.0, 0.0), &Vector3::z(), 0.0)
                .is_none()
        );
    }
}
