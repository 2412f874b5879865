//! Tests of the calibration: synthetic data from known matrices, closed
//! forms, and independent solvers (QR, hand-worked values).

mod clock;
mod solve;
mod wire;

use super::*;

/// Deterministic generator (splitmix64) for synthetic data.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn gauss(&mut self, sd: f64) -> f64 {
        let u = self.uniform(1e-12, 1.0);
        let v = self.uniform(0.0, 1.0);
        sd * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

const A_PAPER: [[f64; 7]; 3] = [
    [0.30, -0.05, 0.02, 0.10, 0.04, -0.01, 0.06],
    [0.80, 0.10, -0.06, -0.40, 0.05, 0.03, -0.12],
    [0.05, 0.01, -0.02, 0.20, -0.03, 0.02, 0.04],
];

const A_CUBIC: [[f64; 9]; 3] = [
    [0.30, 0.10, -0.05, 0.06, 0.04, 0.02, -0.03, 0.01, -0.01],
    [0.80, -0.40, 0.10, -0.12, 0.05, -0.06, 0.02, 0.03, 0.03],
    [0.05, 0.20, 0.01, 0.04, -0.03, -0.02, 0.01, -0.01, 0.02],
];

const REST: [f64; 2] = [2.5, 2.4];

fn rows<const M: usize>(a: &[[f64; M]; 3]) -> Vec<Vec<f64>> {
    a.iter().map(|r| r.to_vec()).collect()
}

/// θ = A φ(V − rest), evaluated by hand-written monomials (independent of
/// the feature machinery).
fn theta_paper(dv: [f64; 2]) -> [f64; 3] {
    let [x, y] = dv;
    let phi = [x, x * x, x * x * x, y, y * y, y * y * y, x * y];
    [0, 1, 2].map(|a| (0..7).map(|k| A_PAPER[a][k] * phi[k]).sum())
}

fn theta_cubic(dv: [f64; 2]) -> [f64; 3] {
    let [x, y] = dv;
    let phi = [
        x,
        y,
        x * x,
        x * y,
        y * y,
        x * x * x,
        x * x * y,
        x * y * y,
        y * y * y,
    ];
    [0, 1, 2].map(|a| (0..9).map(|k| A_CUBIC[a][k] * phi[k]).sum())
}

/// `n` random deflections in ±0.5 V (row-major absolute volts) and θ.
fn random_data(
    n: usize,
    seed: u64,
    model: fn([f64; 2]) -> [f64; 3],
    noise: f64,
) -> (Vec<f64>, Vec<[f64; 3]>) {
    let mut rng = Rng(seed);
    let mut volts = Vec::with_capacity(2 * n);
    let mut truth = Vec::with_capacity(n);
    for _ in 0..n {
        let dv = [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)];
        volts.extend_from_slice(&[REST[0] + dv[0], REST[1] + dv[1]]);
        truth.push(model(dv).map(|t| t + rng.gauss(noise)));
    }
    (volts, truth)
}

fn rel_err(got: &[Vec<f64>], want: &[Vec<f64>]) -> f64 {
    let (mut d, mut w) = (0.0, 0.0);
    for (g, r) in got.iter().flatten().zip(want.iter().flatten()) {
        d += (g - r).powi(2);
        w += r * r;
    }
    (d / w).sqrt()
}

/// Smooth varied excitation of both sensors at sensor time `t` (s).
fn excitation(t: f64) -> [f64; 2] {
    let w = std::f64::consts::TAU;
    [
        0.3 * (w * 1.3 * t).sin() + 0.15 * (w * 3.7 * t + 1.0).sin(),
        0.25 * (w * 0.9 * t).cos() + 0.2 * (w * 2.9 * t + 0.3).sin(),
    ]
}

fn samples_and_truth(volts: &[f64], truth: &[[f64; 3]]) -> (Vec<VoltageSample>, Vec<TruthSample>) {
    let s = volts
        .chunks_exact(2)
        .enumerate()
        .map(|(i, v)| VoltageSample {
            t: i as f64 * 1e-3,
            v: v.to_vec(),
        })
        .collect();
    let t = truth
        .iter()
        .enumerate()
        .map(|(i, a)| TruthSample {
            t: i as f64 * 1e-3,
            angles: *a,
        })
        .collect();
    (s, t)
}
