//! Throughput of surface tracing: the per-sample contact detector (the live
//! pipeline runs it at 1 kHz per finger) and the shape fits on a trace-sized
//! point set.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use handd::estimation::surface::{ContactDetector, TraceOptions, fit_circle, fit_cylinder};
use nalgebra::Vector3;

/// 1000 points on three 120° bands of a 127 mm cylinder along y, with a
/// deterministic ±0.2 mm ripple.
fn band_points() -> Vec<Vector3<f64>> {
    (0..1000)
        .map(|k| {
            let phi = (30.0 + 120.0 * (k % 334) as f64 / 333.0_f64).to_radians();
            let y = 0.02 * ((k / 334) as f64 - 1.0);
            let r = 0.0635 + 0.2e-3 * (k as f64 * 0.7).sin();
            Vector3::new(0.3 + r * phi.cos(), y, 0.1 + r * phi.sin())
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut det = ContactDetector::new(2, &TraceOptions::default()).unwrap();
    let mut k = 0u32;
    c.bench_function("detector_push_2_joints", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let th = Vector3::new(0.0, 0.15 * (k as f64 * 1e-3).sin(), 0.0);
            let out = det.push(black_box(&[th, Vector3::zeros()])).unwrap();
            black_box(out.contact)
        })
    });
    let pts = band_points();
    c.bench_function("fit_circle_1000", |b| {
        b.iter(|| fit_circle(black_box(&pts), &Vector3::y()).unwrap().radius)
    });
    c.bench_function("fit_cylinder_1000_no_guess", |b| {
        b.iter(|| fit_cylinder(black_box(&pts), None).unwrap().radius)
    });
    c.bench_function("fit_cylinder_1000_with_axis", |b| {
        b.iter(|| {
            fit_cylinder(black_box(&pts), Some(&Vector3::y()))
                .unwrap()
                .radius
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
