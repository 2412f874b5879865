//! External forces on the fingertip: the calibration experiment's string.
//!
//! The paper attached a string to the tip, gave one sharp pull to mark the
//! start (for synchronising the tracker and the sensors), then perturbed the
//! tip "in all three axes over the course of several seconds". An
//! [`Excitation`] is that: a raised-cosine pulse of a given force, then a
//! band-limited random force (a seeded sum of sinusoids per axis, faded in
//! and out) about a bias that may swing slowly from one side to the other,
//! with the random force of chosen axes following the swing, all as a pure
//! function of time (N, in the excitation's frame:
//! world axes unless [`Excitation::in_frame`] gives others).

use nalgebra::{UnitQuaternion, Vector3};

use super::rng::SimRng;

#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Start of the sync pulse, s.
    pub pulse_at: f64,
    /// Pulse length, s (a raised cosine).
    pub pulse_duration: f64,
    /// Peak pulse force, N, in `frame`.
    pub pulse_force: Vector3<f64>,
    /// Start and end of the random perturbation, s.
    pub random_from: f64,
    pub random_to: f64,
    /// Force added during the random perturbation (faded in and out with
    /// it), N, in `frame`: constant, or the peak of a swing that may go
    /// to the other side (`bias_cycles`, `bias_back`).
    pub bias: Vector3<f64>,
    /// Swing the bias slowly between −`bias_back` × it and full (`n`
    /// raised-cosine cycles over the random window, starting from the far
    /// side) instead of holding it, so that the capture covers every
    /// deflection from a pull the other way to the full bias.
    pub bias_cycles: Option<f64>,
    /// The share of the bias the swing reaches on the other side (0: it
    /// swings from zero to full and back).
    pub bias_back: f64,
    /// Random axes whose pulls follow the bias's swing: scaled from zero
    /// at its far side to full at full bias.
    pub random_follows_swing: [bool; 3],
    /// The frame the pulse, bias and random axes are given in, as a
    /// rotation to world (identity: world axes).
    pub frame: UnitQuaternion<f64>,
    /// (amplitude N, frequency Hz, phase) per axis per term.
    terms: Vec<[(f64, f64, f64); 3]>,
}

impl Excitation {
    /// The default calibration excitation: rest until 0.5 s, a 60 ms pull of
    /// `pulse_force`, rest until 1.0 s, then random forces of about
    /// `rms` N per axis (0.3–3 Hz) until `duration` s, faded over 0.5 s.
    pub fn calibration(
        seed: u64,
        pulse_force: Vector3<f64>,
        rms: [f64; 3],
        duration: f64,
    ) -> Excitation {
        let mut rng = SimRng::fork(seed, "excitation");
        let n = 6;
        let scale = (2.0 / n as f64).sqrt();
        let terms = (0..n)
            .map(|_| {
                [0, 1, 2].map(|i| {
                    let f = rng.range(0.3, 3.0);
                    let ph = rng.range(0.0, std::f64::consts::TAU);
                    (rms[i] * scale, f, ph)
                })
            })
            .collect();
        Excitation {
            pulse_at: 0.5,
            pulse_duration: 0.06,
            pulse_force,
            random_from: 1.0,
            random_to: duration,
            bias: Vector3::zeros(),
            bias_cycles: None,
            bias_back: 0.0,
            random_follows_swing: [false; 3],
            frame: UnitQuaternion::identity(),
            terms,
        }
    }

    /// The same excitation starting `t0` s later (absolute time).
    pub fn starting_at(mut self, t0: f64) -> Excitation {
        self.pulse_at += t0;
        self.random_from += t0;
        self.random_to += t0;
        self
    }

    /// The bias swung `cycles` times between −`back` × `bias` and `bias`
    /// (`back` = 0: from zero to full and back; a negative `back` is
    /// taken as 0).
    pub fn with_bias_swing(mut self, bias: Vector3<f64>, cycles: f64, back: f64) -> Excitation {
        self.bias = bias;
        self.bias_cycles = Some(cycles);
        self.bias_back = back.max(0.0);
        self
    }

    /// The same excitation with the random pulls of the axes marked
    /// following the bias's swing.
    pub fn following(mut self, axes: [bool; 3]) -> Excitation {
        self.random_follows_swing = axes;
        self
    }

    /// The same excitation with a constant `bias` force during the random
    /// part (so the perturbation explores one side of a sensor's range).
    pub fn with_bias(mut self, bias: Vector3<f64>) -> Excitation {
        self.bias = bias;
        self
    }

    /// The same excitation with its pulse, bias and random axes given in
    /// `frame` (a rotation to world) instead of in world axes: a finger's
    /// own axes, so that "toward the pad" is the same pull on every finger.
    pub fn in_frame(mut self, frame: UnitQuaternion<f64>) -> Excitation {
        self.frame = frame;
        self
    }

    /// The tip force at time `t`, world, N.
    pub fn force_at(&self, t: f64) -> Vector3<f64> {
        let mut f = Vector3::zeros();
        let u = (t - self.pulse_at) / self.pulse_duration;
        if (0.0..=1.0).contains(&u) {
            f += self.pulse_force * (0.5 - 0.5 * (std::f64::consts::TAU * u).cos());
        }
        if t > self.random_from && t < self.random_to {
            let fade = ((t - self.random_from) / 0.5)
                .min((self.random_to - t) / 0.5)
                .clamp(0.0, 1.0);
            let swing = self.bias_cycles.map_or(1.0, |n| {
                let u = (t - self.random_from) / (self.random_to - self.random_from).max(1e-9);
                let e = self.bias_back;
                0.5 * (1.0 + e) * (1.0 - (std::f64::consts::TAU * n * u).cos()) - e
            });
            f += self.bias * (fade * swing);
            let follow = (swing + self.bias_back) / (1.0 + self.bias_back);
            let gain = self
                .random_follows_swing
                .map(|on| if on { follow } else { 1.0 });
            for axis in &self.terms {
                for (i, (a, fr, ph)) in axis.iter().enumerate() {
                    f[i] += fade
                        * gain[i]
                        * a
                        * (std::f64::consts::TAU * fr * (t - self.random_from) + ph).sin();
                }
            }
        }
        self.frame * f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulse_peaks_mid_way_and_rest_is_zero() {
        let e = Excitation::calibration(1, Vector3::new(0.0, 0.0, 0.3), [0.1; 3], 6.0);
        assert_eq!(e.force_at(0.2), Vector3::zeros());
        assert!((e.force_at(0.53) - Vector3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
        assert_eq!(e.force_at(0.8), Vector3::zeros());
        assert_eq!(e.force_at(6.5), Vector3::zeros());
        let mid = e.force_at(3.0);
        assert!(mid.norm() > 0.0 && mid.amax() < 0.1 * 6.0 * (2.0f64 / 6.0).sqrt() + 1e-12);
    }

    #[test]
    fn the_bias_swings_between_the_far_side_and_full() {
        // No random part: the force is the swung bias alone. A 9 s window
        // (1 s to 10 s) with two cycles: full at a quarter and three
        // quarters of it (3.25 s, 7.75 s), −back × full at its middle
        // (5.5 s), and zero at its ends.
        let bias = Vector3::new(0.0, 0.0, -2.0);
        let e = Excitation::calibration(1, Vector3::zeros(), [0.0; 3], 10.0)
            .with_bias_swing(bias, 2.0, 0.5);
        for (t, want) in [(3.25, bias), (7.75, bias), (5.5, -0.5 * bias)] {
            assert!(
                (e.force_at(t) - want).norm() < 1e-12,
                "{t} s: {}",
                e.force_at(t)
            );
        }
        assert_eq!(e.force_at(1.0), Vector3::zeros());
        assert_eq!(e.force_at(10.0), Vector3::zeros());
        // It starts from its far side, faded in: at 1.25 s the fade is a
        // half and the swing's phase is 2π · 2 · 0.25 / 9 = π/9.
        let early = 0.5 * (0.75 * (1.0 - (std::f64::consts::PI / 9.0).cos()) - 0.5);
        assert!((e.force_at(1.25) - early * bias).norm() < 1e-12);
        assert!(early < -0.2);
        // Without a far side, the swing never leaves the bias's side.
        let one_sided = Excitation::calibration(1, Vector3::zeros(), [0.0; 3], 10.0)
            .with_bias_swing(bias, 2.0, 0.0);
        assert!((one_sided.force_at(5.5)).norm() < 1e-12);
        assert!((one_sided.force_at(3.25) - bias).norm() < 1e-12);
    }

    #[test]
    fn random_pulls_that_follow_the_swing_vanish_at_its_far_side() {
        // Random pulls on y only, following the swing: zero where the bias
        // is at its far side (5.5 s), full where it is full (3.25 s: the
        // same as an excitation whose pulls do not follow).
        let bias = Vector3::new(0.0, 0.0, -1.0);
        let free = Excitation::calibration(2, Vector3::zeros(), [0.0, 0.3, 0.0], 10.0)
            .with_bias_swing(bias, 2.0, 0.5);
        let follows = free.clone().following([false, true, false]);
        assert!((follows.force_at(5.5) - (-0.5 * bias)).norm() < 1e-12);
        assert!(free.force_at(5.5).y.abs() > 1e-3, "{}", free.force_at(5.5));
        assert!((follows.force_at(3.25) - free.force_at(3.25)).norm() < 1e-12);
        // An eighth of the window in (2.125 s) the swing's cosine is zero:
        // the bias is at 0.75 × 1 − 0.5 = a quarter of full, and the pulls
        // at (0.25 + 0.5) / 1.5 = half.
        let (f, g) = (free.force_at(2.125), follows.force_at(2.125));
        assert!(
            (f.z - (-0.25)).abs() < 1e-12 && (g.z - (-0.25)).abs() < 1e-12,
            "{f} {g}"
        );
        assert!(
            (g.y - 0.5 * f.y).abs() < 1e-12 && f.y.abs() > 1e-3,
            "{f} {g}"
        );
    }
}
