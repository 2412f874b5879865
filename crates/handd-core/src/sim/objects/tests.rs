//! Cylinder contacts worked by hand, approach paths through zero, and
//! randomised checks of every object against an independent brute force
//! (the exact SDF sampled on a grid of the box).

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_4, SQRT_2};

use super::*;
use crate::estimation::geometry::Quat;

/// The default finger's distal link box: 45 × 18 × 14 mm, pad −z.
const DISTAL: LinkBox = LinkBox {
    min: [0.0, -0.009, -0.007],
    max: [0.045, 0.009, 0.007],
};

const R127: f64 = 0.0635;

/// The paper's 127 mm cylinder of the default scene: axis z, x = 0.30,
/// z ∈ [−0.05, 0.25].
fn paper_cylinder() -> Object {
    cylinder([0.30, 0.0, 0.10], [0.0, 0.0, 1.0], R127, 0.30)
}

fn cylinder(center: Vec3, axis: Vec3, radius: f64, length: f64) -> Object {
    Object::Cylinder(Cylinder {
        name: None,
        friction: None,
        center,
        axis,
        radius,
        length,
    })
}

fn pose(rot: Matrix3<f64>, t: Vector3<f64>) -> Isometry3<f64> {
    let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
    Isometry3::from_parts(Translation3::from(t), r)
}

/// Link x along world z, link y along world y, link z along world −x: the
/// pad (−z) faces +x and lies parallel to a z axis.
fn pad_facing_x() -> Matrix3<f64> {
    Matrix3::from_columns(&[Vector3::z(), Vector3::y(), -Vector3::x()])
}

fn close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> bool {
    (a - b).norm() <= tol
}

#[test]
fn distal_pad_along_the_cylinder_side_touches_mid_tangent_line() {
    let cyl = paper_cylinder();
    // Pad plane at world x = 0.2355: 1 mm from the side at x = 0.2365.
    let iso = pose(pad_facing_x(), Vector3::new(0.2355 - 0.007, 0.0, 0.12));
    let c = cyl.contact_with_box(&DISTAL, &iso);
    assert!((c.distance - 0.001).abs() < 1e-14, "{}", c.distance);
    assert!(close(&c.normal, &-Vector3::x(), 1e-14));
    // Tangent line z ∈ [0.12, 0.165]: midpoint 0.1425.
    assert!(close(
        &c.point_box,
        &Vector3::new(0.2355, 0.0, 0.1425),
        1e-14
    ));
    assert!(close(
        &c.point_object,
        &Vector3::new(0.2365, 0.0, 0.1425),
        1e-14
    ));

    // Near the top cap: z ∈ [0.23, 0.275] clipped to [0.23, 0.25]; pressed 0.5 mm in.
    let iso = pose(pad_facing_x(), Vector3::new(0.237 - 0.007, 0.0, 0.23));
    let c = cyl.contact_with_box(&DISTAL, &iso);
    assert!((c.distance + 0.0005).abs() < 1e-14, "{}", c.distance);
    assert!(
        close(&c.point_object, &Vector3::new(0.2365, 0.0, 0.24), 1e-12),
        "{c:?}"
    );
    assert!(close(&c.point_box, &Vector3::new(0.237, 0.0, 0.24), 1e-12));
}

#[test]
fn pad_beside_the_axis_touches_at_its_vertical_edge() {
    // The pad spans y ∈ [0.011, 0.029]: the closest shadow point to the axis
    // is the corner (0.2355, 0.011), a vertical edge of the box.
    let iso = pose(pad_facing_x(), Vector3::new(0.2355 - 0.007, 0.02, 0.0));
    let c = paper_cylinder().contact_with_box(&DISTAL, &iso);
    let rho = 0.0645f64.hypot(0.011);
    assert!((c.distance - (rho - R127)).abs() < 1e-14);
    let n = Vector3::new(-0.0645, 0.011, 0.0) / rho;
    assert!(close(&c.normal, &n, 1e-13));
    assert!(close(
        &c.point_box,
        &Vector3::new(0.2355, 0.011, 0.0225),
        1e-14
    ));
}

#[test]
fn box_edge_parallel_to_the_axis_against_the_side() {
    // Turn the pad 45° about the axis direction: the shadow corner at
    // (+0.007, −0.009) (hand x, y) moves to (0.016, −0.002)/√2 from the
    // centre and is the point nearest the axis.
    let k = 0.0007;
    let rot =
        Rotation3::from_axis_angle(&Vector3::z_axis(), FRAC_PI_4).into_inner() * pad_facing_x();
    let centre = Vector3::new(0.30 - R127 - k - 0.016 / SQRT_2, 0.002 / SQRT_2, 0.0);
    let c = paper_cylinder().contact_with_box(&DISTAL, &pose(rot, centre));
    assert!((c.distance - k).abs() < 1e-14, "{}", c.distance);
    assert!(close(&c.normal, &-Vector3::x(), 1e-12));
    assert!(close(
        &c.point_box,
        &Vector3::new(0.30 - R127 - k, 0.0, 0.0225),
        1e-14
    ));
}

#[test]
fn pad_on_the_top_cap_and_overhanging_the_rim() {
    let cyl = paper_cylinder();
    let flat = Matrix3::identity();
    let iso = pose(flat, Vector3::new(0.28, 0.01, 0.25 + 0.007 + 0.001));
    let c = cyl.contact_with_box(&DISTAL, &iso);
    assert!((c.distance - 0.001).abs() < 1e-14);
    assert!(close(&c.normal, &Vector3::z(), 1e-15));
    assert!(close(
        &c.point_object,
        &Vector3::new(0.3025, 0.01, 0.25),
        1e-14
    ));
    // Pad x ∈ [0.35, 0.395]: only x ≤ 0.3635 lies over the disk. The point
    // is the middle of the chord from the face point nearest the axis
    // (x = 0.35) to where it leaves the disk (x = 0.3635).
    let iso = pose(flat, Vector3::new(0.35, 0.0, 0.25 + 0.007 + 0.001));
    let c = cyl.contact_with_box(&DISTAL, &iso);
    assert!((c.distance - 0.001).abs() < 1e-14);
    assert!(close(
        &c.point_object,
        &Vector3::new(0.35675, 0.0, 0.25),
        1e-14
    ));
}

/// A box whose edge (link x axis, at y = z = 0) crosses the rim point
/// (r, 0, hl) of an origin-centred z cylinder at 45°, offset by `k` along
/// the rim's diagonal w = (1, 0, 1)/√2, with its body turned so that no box
/// face and neither the side nor the cap sees the rim.
fn oblique_edge_over_rim(k: f64) -> (Object, Isometry3<f64>, LinkBox) {
    let u = Vector3::new(1.0, 0.0, -1.0) / SQRT_2;
    let p = Vector3::new(0.5, 1.0 / SQRT_2, 0.5);
    let q = Vector3::new(0.5, -1.0 / SQRT_2, 0.5);
    let w = Vector3::new(1.0, 0.0, 1.0) / SQRT_2;
    let b = LinkBox {
        min: [-0.02, 0.0, 0.0],
        max: [0.02, 0.018, 0.014],
    };
    let cyl = cylinder([0.0; 3], [0.0, 0.0, 1.0], R127, 0.30);
    let iso = pose(
        Matrix3::from_columns(&[u, p, q]),
        Vector3::new(R127, 0.0, 0.15) + k * w,
    );
    (cyl, iso, b)
}

#[test]
fn oblique_edge_against_the_rim_separated_and_penetrating() {
    let w = Vector3::new(1.0, 0.0, 1.0) / SQRT_2;
    let rim = Vector3::new(R127, 0.0, 0.15);
    for k in [0.002, -0.0005] {
        let (cyl, iso, b) = oblique_edge_over_rim(k);
        let c = cyl.contact_with_box(&b, &iso);
        assert!((c.distance - k).abs() < 1e-12, "k {k}: {}", c.distance);
        assert!(close(&c.normal, &w, 1e-9), "{:?}", c.normal);
        assert!(close(&c.point_object, &rim, 1e-9));
        // Side and cap alone would say −14.5 mm: the rim is what matters.
        let brute = grid_min_sdf(&cyl, &b, &iso, 21);
        assert!(if k > 0.0 {
            brute >= k - 1e-12
        } else {
            brute < 0.0
        });
    }
}

/// `(min SDF over an n³ grid of the box, half the grid cell diagonal)`.
fn grid_min_sdf(o: &Object, b: &LinkBox, iso: &Isometry3<f64>, n: usize) -> f64 {
    grid(b, n)
        .map(|p| o.signed_distance(&(iso * Point3::from(p)).coords))
        .fold(f64::INFINITY, f64::min)
}

fn grid(b: &LinkBox, n: usize) -> impl Iterator<Item = Vector3<f64>> + '_ {
    let at = move |i: usize, a: usize| b.min[a] + (b.max[a] - b.min[a]) * i as f64 / (n - 1) as f64;
    (0..n * n * n).map(move |k| Vector3::new(at(k % n, 0), at(k / n % n, 1), at(k / (n * n), 2)))
}

fn half_cell(b: &LinkBox, n: usize) -> f64 {
    (0..3)
        .map(|a| ((b.max[a] - b.min[a]) / (n - 1) as f64).powi(2))
        .sum::<f64>()
        .sqrt()
        / 2.0
}

/// Walks the box from `start` along `dir` in 0.1 mm steps over 10 mm and
/// checks the distance: one sign change, at `expected_zero` (m along the
/// path), and linear with slope −1 over the whole path.
fn approach(o: &Object, b: &LinkBox, start: Isometry3<f64>, dir: Vector3<f64>, expected_zero: f64) {
    let s: Vec<f64> = (0..=100)
        .map(|i| {
            let lam = i as f64 * 1e-4;
            let iso =
                Isometry3::from_parts(Translation3::from(lam * dir), Default::default()) * start;
            o.contact_with_box(b, &iso).distance
        })
        .collect();
    let changes = s
        .windows(2)
        .filter(|w| (w[0] > 0.0) != (w[1] > 0.0))
        .count();
    assert_eq!(changes, 1, "{s:?}");
    for (i, v) in s.iter().enumerate() {
        let want = expected_zero - i as f64 * 1e-4;
        assert!(
            (v - want).abs() < 1e-12,
            "{} step {i}: {v} vs {want}",
            o.kind()
        );
    }
}

#[test]
fn approach_paths_cross_zero_once_and_linearly() {
    let down = -Vector3::z();
    let plane = Object::Plane(Plane {
        name: None,
        friction: None,
        point: [0.0; 3],
        normal: [0.0, 0.0, 1.0],
    });
    let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2);
    let lowest = (0..8)
        .map(|k| {
            let c = Vector3::from_fn(|i, _| {
                if k >> i & 1 == 1 {
                    DISTAL.max[i]
                } else {
                    DISTAL.min[i]
                }
            });
            (tilt * c).z
        })
        .fold(f64::INFINITY, f64::min);
    let start = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.004 - lowest), tilt);
    approach(&plane, &DISTAL, start, down, 0.004);

    let ball = Object::Sphere(Sphere {
        name: None,
        friction: None,
        center: [0.02, 0.0, 0.0],
        radius: 0.02,
    });
    approach(
        &ball,
        &DISTAL,
        Isometry3::translation(0.0, 0.0, 0.027 + 0.006),
        down,
        0.006,
    );

    let start = pose(
        pad_facing_x(),
        Vector3::new(0.2365 - 0.007 - 0.003, 0.0, 0.1),
    );
    approach(&paper_cylinder(), &DISTAL, start, Vector3::x(), 0.003);

    let (cyl, iso, b) = oblique_edge_over_rim(0.005);
    approach(&cyl, &b, iso, -Vector3::new(1.0, 0.0, 1.0) / SQRT_2, 0.005);

    let block = Object::Cuboid(Cuboid {
        name: None,
        friction: None,
        center: [0.0, 0.0, -0.05],
        size: [0.2, 0.2, 0.1],
        orientation: Quat::IDENTITY,
    });
    approach(
        &block,
        &DISTAL,
        Isometry3::translation(0.01, 0.02, 0.007 + 0.005),
        down,
        0.005,
    );
}

fn arb_pose(reach: f64) -> impl Strategy<Value = Isometry3<f64>> {
    let t = prop::array::uniform3(-reach..reach);
    let r = prop::array::uniform3(-3.2f64..3.2);
    (t, r).prop_map(|(t, r)| {
        Isometry3::from_parts(
            Translation3::from(Vector3::from(t)),
            UnitQuaternion::from_scaled_axis(Vector3::from(r)),
        )
    })
}

/// The checks every contact must pass against the exact SDF on a grid.
fn check_against_brute_force(
    o: &Object,
    iso: &Isometry3<f64>,
    exact_separated: bool,
) -> Result<(), TestCaseError> {
    let c = o.contact_with_box(&DISTAL, iso);
    let n = 15;
    let (brute, band) = (grid_min_sdf(o, &DISTAL, iso, n), half_cell(&DISTAL, n));
    prop_assert!((c.normal.norm() - 1.0).abs() < 1e-12);
    prop_assert!((c.point_box - (c.point_object + c.distance * c.normal)).norm() < 1e-9);
    if brute < -1e-12 {
        prop_assert!(
            c.distance < 0.0,
            "grid inside by {brute}, distance {}",
            c.distance
        );
    }
    if c.distance > 0.0 {
        prop_assert!(
            brute >= c.distance - 1e-12,
            "grid {brute} < distance {}",
            c.distance
        );
    } else {
        prop_assert!(
            brute <= band + 1e-12,
            "penetrating {} but grid {brute}",
            c.distance
        );
    }
    if exact_separated {
        prop_assert!(o.signed_distance(&c.point_object).abs() < 1e-9);
        if c.distance > 0.0 {
            prop_assert!(
                brute <= c.distance + band + 1e-12,
                "grid {brute} ≫ distance {}",
                c.distance
            );
            prop_assert!((o.signed_distance(&c.point_box) - c.distance).abs() < 1e-9);
            let local = iso
                .inverse_transform_point(&Point3::from(c.point_box))
                .coords;
            prop_assert!(DISTAL.contains(&local, 1e-9));
        }
    }
    Ok(())
}

/// The support gap `g(d) = min_{x∈box} d·x − h(d)` of the box at `iso`
/// against a convex object with support function `h`, from the box corners.
fn support_gap(h: &dyn Fn(&Vector3<f64>) -> f64, iso: &Isometry3<f64>, d: &Vector3<f64>) -> f64 {
    grid(&DISTAL, 2)
        .map(|p| (iso * Point3::from(p)).coords.dot(d))
        .fold(f64::INFINITY, f64::min)
        - h(d)
}

/// The reported distance is the support gap along the reported normal, and
/// no nearby direction has a larger gap (the normal is a local maximiser, as
/// the exact signed distance `max_d g(d)` requires).
fn check_local_max(
    h: &dyn Fn(&Vector3<f64>) -> f64,
    iso: &Isometry3<f64>,
    c: &BoxContact,
) -> Result<(), TestCaseError> {
    let n = c.normal;
    prop_assert!((support_gap(h, iso, &n) - c.distance).abs() < 1e-12);
    let t1 = n.cross(&Vector3::new(0.3, 0.5, 0.8)).normalize();
    let t2 = n.cross(&t1);
    for eps in [1e-3, 1e-6] {
        for k in 0..8 {
            let phi = k as f64 * std::f64::consts::FRAC_PI_4;
            let d = (n + eps * (phi.cos() * t1 + phi.sin() * t2)).normalize();
            let g = support_gap(h, iso, &d);
            prop_assert!(
                g <= c.distance + 1e-12,
                "gap {g} along {d:?} > distance {}",
                c.distance
            );
        }
    }
    Ok(())
}

fn cylinder_support(
    c: Vector3<f64>,
    a: Vector3<f64>,
    r: f64,
    hl: f64,
) -> impl Fn(&Vector3<f64>) -> f64 {
    move |d: &Vector3<f64>| {
        let along = d.dot(&a);
        d.dot(&c) + hl * along.abs() + r * (d - along * a).norm()
    }
}

proptest! {
    #[test]
    fn plane_matches_brute_force(iso in arb_pose(0.05)) {
        let o = Object::Plane(Plane { name: None, friction: None, point: [0.0, 0.0, 0.01], normal: [0.2, -0.1, 1.0] }).validated("p").unwrap();
        check_against_brute_force(&o, &iso, true)?;
    }

    #[test]
    fn sphere_matches_brute_force(iso in arb_pose(0.07)) {
        let o = Object::Sphere(Sphere { name: None, friction: None, center: [0.01, 0.0, 0.0], radius: 0.03 });
        check_against_brute_force(&o, &iso, true)?;
    }

    #[test]
    fn cylinder_matches_brute_force(iso in arb_pose(0.08)) {
        let o = cylinder([0.0, 0.01, 0.0], [1.0, 1.0, 1.0], 0.03, 0.06).validated("c").unwrap();
        check_against_brute_force(&o, &iso, true)?;
        let h = cylinder_support(Vector3::new(0.0, 0.01, 0.0), Vector3::new(1.0, 1.0, 1.0).normalize(), 0.03, 0.03);
        check_local_max(&h, &iso, &o.contact_with_box(&DISTAL, &iso))?;
    }

    #[test]
    fn block_matches_brute_force(iso in arb_pose(0.08)) {
        let q = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.9));
        let o = Object::Cuboid(Cuboid { name: None, friction: None, center: [0.0; 3], size: [0.06, 0.04, 0.03], orientation: Quat::from_unit(&q) });
        check_against_brute_force(&o, &iso, false)?;
        // SAT is exact when penetrating: its axis maximises the gap locally.
        let c = o.contact_with_box(&DISTAL, &iso);
        if c.distance <= 0.0 {
            let (half, axes) = (Vector3::new(0.03, 0.02, 0.015), q.to_rotation_matrix().into_inner());
            let h = move |d: &Vector3<f64>| (0..3).map(|i| half[i] * d.dot(&axes.column(i)).abs()).sum::<f64>();
            check_local_max(&h, &iso, &c)?;
        }
    }
}
