//! The simulated magnetic tracker used as calibration ground truth (the
//! paper's Ascension MiniBird on the link).
//!
//! It reports, at its own rate and on its own clock, the orientation of the
//! link relative to the joint's rest frame as a rotation vector — i.e. the
//! joint deflection θ that eq. 1–2 are fitted to — with white noise per axis.
//! Its clock runs `clock_offset` behind the sensor clock: a report made at
//! sensor time t is stamped `t − clock_offset`, so truth `t + time_offset_s`
//! is the sensor time (the convention of the calibration fit).
//!
//! Default noise: 0.1° RMS per axis, the orientation *resolution* that
//! Ascension specified for the Flock of Birds / MiniBird family (their static
//! *accuracy*, 0.5° RMS, is dominated by slowly varying field distortion, a
//! bias over a few-second capture rather than sample-to-sample noise). The
//! value is a setting, stated with the results.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::rng::SimRng;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Report rate, Hz.
    pub rate_hz: f64,
    /// How far the tracker clock lags the sensor clock, s.
    pub clock_offset: f64,
    /// White orientation noise per axis, rad RMS.
    pub noise_rms: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            rate_hz: 100.0,
            clock_offset: 0.137,
            noise_rms: 0.1f64.to_radians(),
        }
    }
}

/// One tracker report: tracker-clock time and the measured deflection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackerReport {
    pub t: f64,
    pub angles: [f64; 3],
}

#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    rng: SimRng,
    next_due: f64,
}

impl Tracker {
    pub fn new(config: TrackerConfig, seed: u64) -> Tracker {
        Tracker {
            config,
            rng: SimRng::fork(seed, "tracker"),
            next_due: 0.0,
        }
    }

    /// Called at every simulator step with the sensor-clock time and the
    /// true deflection; returns a report when one is due.
    pub fn sample(&mut self, t: f64, theta: &Vector3<f64>) -> Option<TrackerReport> {
        if t + 1e-12 < self.next_due || self.config.rate_hz <= 0.0 {
            return None;
        }
        self.next_due += 1.0 / self.config.rate_hz;
        let s = self.config.noise_rms;
        let angles = [
            theta.x + self.rng.normal(s),
            theta.y + self.rng.normal(s),
            theta.z + self.rng.normal(s),
        ];
        Some(TrackerReport {
            t: t - self.config.clock_offset,
            angles,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_at_its_rate_on_its_clock() {
        let mut tr = Tracker::new(
            TrackerConfig {
                noise_rms: 0.0,
                ..Default::default()
            },
            1,
        );
        let th = Vector3::new(0.1, 0.2, 0.3);
        let reports: Vec<_> = (0..1000)
            .filter_map(|k| tr.sample(k as f64 * 0.001, &th))
            .collect();
        assert_eq!(reports.len(), 100);
        assert!((reports[1].t - (0.010 - 0.137)).abs() < 1e-12);
        assert_eq!(reports[5].angles, [0.1, 0.2, 0.3]);
    }
}
