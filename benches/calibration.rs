//! Calibration fit (eq. 1–2, "paper" features) at 1e3, 1e5 and 1e6 samples,
//! and the per-sample cost of applying a calibration.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use handd::estimation::calibration::{Calibration, FeatureSpec, fit};

const REST: [f64; 2] = [2.5, 2.4];

/// Row-major voltages and θ from smooth two-sensor excitation (±0.5 V).
fn data(n: usize) -> (Vec<f64>, Vec<[f64; 3]>) {
    let w = std::f64::consts::TAU;
    let mut volts = Vec::with_capacity(2 * n);
    let mut truth = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64 * 1e-3;
        let x = 0.3 * (w * 1.3 * t).sin() + 0.15 * (w * 3.7 * t + 1.0).sin();
        let y = 0.25 * (w * 0.9 * t).cos() + 0.2 * (w * 2.9 * t + 0.3).sin();
        volts.extend_from_slice(&[REST[0] + x, REST[1] + y]);
        truth.push([
            0.3 * x + 0.1 * y * y,
            0.8 * x - 0.4 * y + 0.1 * x * y,
            0.2 * y,
        ]);
    }
    (volts, truth)
}

fn bench_fit(c: &mut Criterion) {
    let features = FeatureSpec::Paper.resolve_for(2).expect("paper features");
    let mut g = c.benchmark_group("calibration_fit");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    for n in [1_000usize, 100_000, 1_000_000] {
        let (volts, truth) = data(n);
        g.bench_function(format!("paper/{n}"), |b| {
            b.iter(|| {
                fit(
                    black_box(&features),
                    &REST,
                    black_box(&volts),
                    black_box(&truth),
                )
            })
        });
    }
    g.finish();
}

fn bench_apply(c: &mut Criterion) {
    let features = FeatureSpec::Paper.resolve_for(2).expect("paper features");
    let (volts, truth) = data(2_000);
    let cal: Calibration = fit(&features, &REST, &volts, &truth)
        .expect("fit")
        .calibration;
    let mut g = c.benchmark_group("calibration_apply");
    g.warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    g.bench_function("paper/one_sample", |b| {
        b.iter(|| cal.apply(black_box(&[2.61, 2.28])))
    });
    g.finish();
}

criterion_group!(benches, bench_fit, bench_apply);
criterion_main!(benches);
