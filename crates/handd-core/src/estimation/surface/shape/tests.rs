//! Tests of the shape fits: closed forms, seeded noise, rigid invariance.

use super::super::test_rng::Rng;
use super::*;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use proptest::prelude::*;

/// The paper's cylinder: 127 mm diameter.
const R: f64 = 0.0635;

/// Points on the cylinder (centre `c`, unit axis `a`, radius `r`) at
/// angles `phis` (rad, from the tangent basis' u) and heights `hs`, with
/// Gaussian noise of `sigma` (m) on each coordinate.
fn cylinder_points(
    c: &Vector3<f64>,
    a: &Vector3<f64>,
    r: f64,
    phis: &[f64],
    hs: &[f64],
    sigma: f64,
    rng: &mut Rng,
) -> Vec<Vector3<f64>> {
    let (u, v) = tangent_basis(a);
    let mut out = Vec::new();
    for &h in hs {
        for &p in phis {
            let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
            out.push(c + r * (p.cos() * u + p.sin() * v) + h * a + noise);
        }
    }
    out
}

fn arc(from_deg: f64, to_deg: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| (from_deg + (to_deg - from_deg) * k as f64 / (n - 1) as f64).to_radians())
        .collect()
}

fn v(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

/// The point of the line (c, a) nearest `p`.
fn foot(c: &Vector3<f64>, a: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    c + (p - c).dot(a) * a
}

fn centroid(pts: &[Vector3<f64>]) -> Vector3<f64> {
    pts.iter().sum::<Vector3<f64>>() / pts.len() as f64
}

fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

#[test]
fn circle_of_the_papers_cylinder_is_recovered_exactly() {
    let c = Vector3::new(0.30, 0.0, 0.10);
    let a = Vector3::new(0.2, 1.0, -0.1).normalize();
    let mut rng = Rng::new(1);
    // Points at several heights: the circle fit ignores the axial part.
    let pts = cylinder_points(
        &c,
        &a,
        R,
        &arc(0.0, 330.0, 12),
        &[-0.03, 0.0, 0.05],
        0.0,
        &mut rng,
    );
    let fit = fit_circle(&pts, &(a * 3.0)).unwrap();
    let want = foot(&c, &a, &centroid(&pts));
    assert!((v(fit.center) - want).norm() < 1e-9, "{:?}", fit.center);
    assert!((fit.radius - R).abs() < 1e-9);
    assert!((fit.diameter_mm - 127.0).abs() < 1e-6);
    assert!((v(fit.axis) - a).norm() < 1e-15);
    assert!(fit.rms_residual < 1e-12 && fit.max_abs_residual < 1e-12);
    assert_eq!(fit.n_points, 36);
}

#[test]
fn three_points_determine_the_circle() {
    // The circumcircle of (0,0), (2,0), (0,2) has centre (1,1), radius √2.
    let pts = [[0.0, 0.0, 5.0], [2.0, 0.0, 5.0], [0.0, 2.0, 5.0]].map(v);
    let fit = fit_circle(&pts, &Vector3::z()).unwrap();
    assert!((v(fit.center) - Vector3::new(1.0, 1.0, 5.0)).norm() < 1e-12);
    assert!((fit.radius - 2f64.sqrt()).abs() < 1e-12);
}

#[test]
fn short_noisy_arc_gives_the_radius_within_a_millimetre() {
    let c = Vector3::new(0.30, 0.0, 0.10);
    let a = Vector3::y();
    let mut rng = Rng::new(42);
    let pts = cylinder_points(&c, &a, R, &arc(60.0, 120.0, 200), &[0.0], 0.2e-3, &mut rng);
    let fit = fit_circle(&pts, &a).unwrap();
    assert!((fit.radius - R).abs() < 1e-3, "radius {}", fit.radius);
    // The residual is about the in-plane noise (σ of the radial part).
    assert!(fit.rms_residual > 0.1e-3 && fit.rms_residual < 0.3e-3);
    assert!((v(fit.center) - foot(&c, &a, &centroid(&pts))).norm() < 3e-3);
}

#[test]
fn circle_fit_is_a_minimum_of_the_geometric_misfit() {
    // Independent check of optimality: nudging centre or radius in any
    // direction never lowers the RMS residual.
    let a = Vector3::z();
    let mut rng = Rng::new(3);
    let pts = cylinder_points(
        &Vector3::zeros(),
        &a,
        R,
        &arc(10.0, 100.0, 50),
        &[0.0],
        0.5e-3,
        &mut rng,
    );
    let fit = fit_circle(&pts, &a).unwrap();
    let rms = |c: Vector3<f64>, r: f64| {
        let s: f64 = pts
            .iter()
            .map(|p| (Vector2::new(p.x - c.x, p.y - c.y).norm() - r).powi(2))
            .sum();
        (s / pts.len() as f64).sqrt()
    };
    let c0 = v(fit.center);
    let base = rms(c0, fit.radius);
    assert!((base - fit.rms_residual).abs() < 1e-15);
    let h = 1e-5;
    for d in [
        Vector3::x() * h,
        -Vector3::x() * h,
        Vector3::y() * h,
        -Vector3::y() * h,
    ] {
        assert!(rms(c0 + d, fit.radius) > base);
    }
    assert!(rms(c0, fit.radius + h) > base && rms(c0, fit.radius - h) > base);
}

#[test]
fn tilted_cylinder_from_three_bands() {
    let c = Vector3::new(0.1, -0.2, 0.3);
    let a = Vector3::new(0.3, -0.2, 1.0).normalize();
    let mut rng = Rng::new(5);
    let pts = cylinder_points(
        &c,
        &a,
        R,
        &arc(-40.0, 80.0, 25),
        &[-0.05, 0.0, 0.06],
        0.0,
        &mut rng,
    );
    let guess = Vector3::new(0.0, 0.0, 1.0);
    for fit in [
        fit_cylinder(&pts, None).unwrap(),
        fit_cylinder(&pts, Some(&guess)).unwrap(),
    ] {
        assert!(angle(&v(fit.axis), &a) < 1e-6, "{:?}", fit.axis);
        assert!((fit.radius - R).abs() < 1e-9, "{}", fit.radius);
        assert!((v(fit.center) - foot(&c, &a, &centroid(&pts))).norm() < 1e-9);
        assert!(fit.rms_residual < 1e-12);
    }
    // With the guess the sign follows the guess; without, the largest
    // component (here z) is positive.
    let flipped = fit_cylinder(&pts, Some(&-guess)).unwrap();
    assert!(angle(&v(flipped.axis), &-a) < 1e-6);
    assert!(fit_cylinder(&pts, None).unwrap().axis[2] > 0.0);
}

#[test]
fn noisy_cylinder_bands() {
    let c = Vector3::new(0.3, 0.0, 0.1);
    let a = Vector3::new(1.0, 0.4, -0.2).normalize();
    let mut rng = Rng::new(11);
    let pts = cylinder_points(
        &c,
        &a,
        R,
        &arc(0.0, 120.0, 60),
        &[-0.06, 0.0, 0.06],
        0.2e-3,
        &mut rng,
    );
    let fit = fit_cylinder(&pts, None).unwrap();
    assert!(angle(&v(fit.axis), &a) < 0.01, "{:?}", fit.axis);
    assert!((fit.radius - R).abs() < 1e-3, "{}", fit.radius);
    assert!(fit.rms_residual < 0.3e-3);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let z = Vector3::z();
    let two = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]].map(v);
    assert_eq!(
        fit_circle(&two, &z),
        Err(FitError::TooFewPoints { needed: 3, got: 2 })
    );
    let four = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 1.0],
    ]
    .map(v);
    assert_eq!(
        fit_cylinder(&four, None),
        Err(FitError::TooFewPoints { needed: 5, got: 4 })
    );
    let nan = [[0.0, 0.0, 0.0], [1.0, f64::NAN, 0.0], [0.0, 1.0, 0.0]].map(v);
    assert_eq!(
        fit_circle(&nan, &z),
        Err(FitError::NonFinitePoint { index: 1 })
    );
    let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]].map(v);
    assert_eq!(fit_circle(&tri, &Vector3::zeros()), Err(FitError::BadAxis));
    assert_eq!(
        fit_circle(&tri, &Vector3::new(f64::INFINITY, 0.0, 0.0)),
        Err(FitError::BadAxis)
    );
    let line: Vec<_> = (0..6)
        .map(|k| Vector3::new(1.0, 2.0, 3.0) * k as f64 * 0.01)
        .collect();
    assert_eq!(fit_circle(&line, &z), Err(FitError::Collinear));
    assert_eq!(fit_cylinder(&line, None), Err(FitError::Collinear));
    // Points along the given axis all project to one spot.
    let along: Vec<_> = (0..4).map(|k| Vector3::new(0.1, 0.2, k as f64)).collect();
    assert_eq!(fit_circle(&along, &z), Err(FitError::Coincident));
    let same = vec![Vector3::new(0.1, 0.2, 0.3); 6];
    assert_eq!(fit_cylinder(&same, None), Err(FitError::Coincident));
    // A 50 mm arc of a 100 km circle is straight for any purpose: its
    // radius is beyond 1e6 times the points' spread.
    let mut rng = Rng::new(0);
    let flat = cylinder_points(
        &Vector3::zeros(),
        &z,
        1e5,
        &arc(0.0, 2.9e-5, 20),
        &[0.0],
        0.0,
        &mut rng,
    );
    let r = fit_circle(&flat, &z);
    assert!(
        matches!(r, Err(FitError::Unbounded { radius }) if (radius - 1e5).abs() < 1e3),
        "{r:?}"
    );
}

#[test]
fn fit_serialises_with_the_design_keys() {
    let pts = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]].map(v);
    let json = serde_json::to_value(fit_circle(&pts, &Vector3::z()).unwrap()).unwrap();
    for key in [
        "center",
        "axis",
        "radius",
        "rms_residual",
        "diameter",
        "radius_mm",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
}

fn rigid() -> impl Strategy<Value = Isometry3<f64>> {
    (
        prop::array::uniform3(-3.0..3.0f64),
        prop::array::uniform3(-1.0..1.0f64),
    )
        .prop_map(|(r, t)| {
            Isometry3::from_parts(
                Translation3::from(v(t)),
                UnitQuaternion::from_scaled_axis(v(r)),
            )
        })
}

fn moved(m: &Isometry3<f64>, pts: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    pts.iter().map(|p| (m * Point3::from(*p)).coords).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn circle_fit_is_invariant_to_rigid_motions(m in rigid(), seed in 0u64..1000) {
        let a = Vector3::new(0.1, 0.3, 1.0).normalize();
        let mut rng = Rng::new(seed);
        let pts = cylinder_points(&Vector3::new(0.2, 0.1, 0.0), &a, R, &arc(20.0, 110.0, 40), &[0.0, 0.02], 0.3e-3, &mut rng);
        let f0 = fit_circle(&pts, &a).unwrap();
        let f1 = fit_circle(&moved(&m, &pts), &(m.rotation * a)).unwrap();
        // Rounding only: the motion moves the points metres away, where an
        // f64 carries ~1e-16 m relative; 10 nm is far below any fit error.
        prop_assert!((f1.radius - f0.radius).abs() < 1e-8);
        prop_assert!((f1.rms_residual - f0.rms_residual).abs() < 1e-10);
        let c0 = (m * Point3::from(v(f0.center))).coords;
        prop_assert!((v(f1.center) - c0).norm() < 1e-8);
        prop_assert!((v(f1.axis) - m.rotation * v(f0.axis)).norm() < 1e-12);
    }

    #[test]
    fn cylinder_fit_is_invariant_to_rigid_motions(m in rigid(), seed in 0u64..1000) {
        let a = Vector3::new(-0.4, 0.2, 1.0).normalize();
        let mut rng = Rng::new(seed);
        let pts = cylinder_points(&Vector3::new(0.0, 0.1, 0.2), &a, R, &arc(0.0, 120.0, 20), &[-0.05, 0.0, 0.05], 0.3e-3, &mut rng);
        let f0 = fit_cylinder(&pts, None).unwrap();
        let f1 = fit_cylinder(&moved(&m, &pts), None).unwrap();
        prop_assert!((f1.radius - f0.radius).abs() < 1e-9, "{} {}", f1.radius, f0.radius);
        prop_assert!((f1.rms_residual - f0.rms_residual).abs() < 1e-11);
        let c0 = (m * Point3::from(v(f0.center))).coords;
        prop_assert!((v(f1.center) - c0).norm() < 1e-9);
        // The cylinder's axis has no sign: compare up to it.
        let a0 = m.rotation * v(f0.axis);
        prop_assert!(a0.cross(&v(f1.axis)).norm() < 1e-9);
    }
}
