//! A symmetric 3×3 matrix stored as its six distinct entries, for the many
//! small normal-equation solves of the segment search.

use nalgebra::{Matrix3, Vector3};

/// Entries `[xx, xy, xz, yy, yz, zz]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Sym3(pub [f64; 6]);

impl Sym3 {
    /// The symmetric part of `m`.
    pub fn from_matrix(m: &Matrix3<f64>) -> Sym3 {
        let h = |i: usize, j: usize| 0.5 * (m[(i, j)] + m[(j, i)]);
        Sym3([h(0, 0), h(0, 1), h(0, 2), h(1, 1), h(1, 2), h(2, 2)])
    }

    pub fn to_matrix(self) -> Matrix3<f64> {
        let [a, b, c, d, e, f] = self.0;
        Matrix3::new(a, b, c, b, d, e, c, e, f)
    }

    /// `self + k · other`.
    pub fn add_scaled(self, other: &Sym3, k: f64) -> Sym3 {
        let mut out = self.0;
        for (o, x) in out.iter_mut().zip(other.0) {
            *o += k * x;
        }
        Sym3(out)
    }

    /// `self + k · r rᵀ`.
    pub fn add_outer(self, r: &Vector3<f64>, k: f64) -> Sym3 {
        let [a, b, c, d, e, f] = self.0;
        Sym3([
            a + k * r.x * r.x,
            b + k * r.x * r.y,
            c + k * r.x * r.z,
            d + k * r.y * r.y,
            e + k * r.y * r.z,
            f + k * r.z * r.z,
        ])
    }

    pub fn trace(&self) -> f64 {
        self.0[0] + self.0[3] + self.0[5]
    }

    pub fn mul(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let [a, b, c, d, e, f] = self.0;
        Vector3::new(
            a * v.x + b * v.y + c * v.z,
            b * v.x + d * v.y + e * v.z,
            c * v.x + e * v.y + f * v.z,
        )
    }

    /// The inverse, by the adjugate, when the matrix is positive definite
    /// (Sylvester) and `λmin > rank_tol · λmax` is certain: for a symmetric
    /// positive definite M, λmax ≤ tr and λmin = det / (λ1 λ2) ≥ 4 det / tr²,
    /// so `4 det > rank_tol · tr³` suffices.
    pub fn inverse(&self, rank_tol: f64) -> Option<Sym3> {
        let [a, b, c, d, e, f] = self.0;
        let c00 = d * f - e * e;
        let c01 = c * e - b * f;
        let c02 = b * e - c * d;
        let c11 = a * f - c * c;
        let c12 = b * c - a * e;
        let c22 = a * d - b * b;
        let det = a * c00 + b * c01 + c * c02;
        let tr = a + d + f;
        if !(a > 0.0 && c22 > 0.0 && det * 4.0 > rank_tol * tr * tr * tr) {
            return None;
        }
        let k = 1.0 / det;
        Some(Sym3([c00 * k, c01 * k, c02 * k, c11 * k, c12 * k, c22 * k]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_a_known_matrix_and_rank_refusal() {
        // [[4,1,0],[1,3,1],[0,1,2]]: det = 4·5 − 1·2 = 18.
        let m = Sym3([4.0, 1.0, 0.0, 3.0, 1.0, 2.0]);
        let inv = m.inverse(1e-9).unwrap();
        let prod = m.to_matrix() * inv.to_matrix();
        assert!((prod - Matrix3::identity()).norm() < 1e-15, "{prod}");
        assert!((inv.0[0] - 5.0 / 18.0).abs() < 1e-15);
        // Rank 2 and indefinite matrices are refused.
        assert!(Sym3([1.0, 1.0, 0.0, 1.0, 0.0, 1.0]).inverse(1e-9).is_none());
        assert!(
            Sym3([1.0, 0.0, 0.0, -1.0, 0.0, 1.0])
                .inverse(1e-9)
                .is_none()
        );
        // λ = (1, 1, 1e-12): full rank, but below the rank tolerance.
        assert!(
            Sym3([1.0, 0.0, 0.0, 1.0, 0.0, 1e-12])
                .inverse(1e-9)
                .is_none()
        );
        let v = Vector3::new(1.0, -2.0, 0.5);
        assert!((m.mul(&v) - m.to_matrix() * v).norm() < 1e-15);
        let o = Sym3([0.0; 6]).add_outer(&v, 2.0).to_matrix();
        assert!((o - v * v.transpose() * 2.0).norm() < 1e-15);
    }
}
