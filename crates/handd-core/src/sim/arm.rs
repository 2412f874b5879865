//! The simulated arm that carries the hand: it follows
//! [`crate::motion::Trajectory`]s, and its jitter — the paper's "jagged hand
//! trajectory" of a real arm — is drawn here from a seed.
//!
//! Units: m, rad, s. Pure: time is an argument.

use super::rng::SimRng;
pub use crate::motion::{Jitter, Segment, Trajectory, hand_point};

/// Jitter of `terms` sinusoids per axis with frequencies in [f_lo, f_hi]
/// Hz and amplitudes scaled so each axis has RMS `pos_rms` (m) / `rot_rms`
/// (rad), drawn from `seed`.
pub fn jitter(seed: u64, terms: usize, f_lo: f64, f_hi: f64, pos_rms: f64, rot_rms: f64) -> Jitter {
    let mut rng = SimRng::fork(seed, "arm-jitter");
    let terms = terms.max(1);
    // A sum of n unit sinusoids has RMS sqrt(n/2).
    let scale = (2.0 / terms as f64).sqrt();
    let mut draw = |rms: f64| -> Vec<[(f64, f64, f64); 3]> {
        (0..terms)
            .map(|_| {
                [0, 1, 2].map(|_| {
                    let f = rng.range(f_lo, f_hi);
                    let phase = rng.range(0.0, std::f64::consts::TAU);
                    (rms * scale * rng.range(0.5, 1.5), f, phase)
                })
            })
            .collect()
    };
    let position = draw(pos_rms);
    let rotation = draw(rot_rms);
    Jitter::from_terms(position, rotation)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_is_deterministic_bounded_and_near_its_rms() {
        let j = jitter(3, 8, 0.5, 5.0, 0.001, 0.002);
        let j2 = jitter(3, 8, 0.5, 5.0, 0.001, 0.002);
        assert_eq!(j, j2);
        let n = 20_000;
        let mut ss = 0.0;
        for k in 0..n {
            let (dp, _) = j.offset(k as f64 * 0.001);
            assert!(dp.amax() < 0.001 * 8.0 * 1.5 * (2.0f64 / 8.0).sqrt() + 1e-12);
            ss += dp.x * dp.x;
        }
        let rms = (ss / n as f64).sqrt();
        assert!(rms > 0.0004 && rms < 0.002, "{rms}");
    }
}
