//! The domain a calibration was fitted on, and whether a reading lies in it.
//!
//! Eq. 1–2 is a cubic polynomial in the rest-relative voltages: inside the
//! voltages it was fitted on it interpolates, outside it extrapolates, and a
//! cubic extrapolated a few spans away gives deflections of any size. So
//! each calibration keeps, per sensor, the interval of `V − V_rest` (volts,
//! relative to the calibration's rest voltages, which is what the features
//! are evaluated on, so a tare that moves the rest moves the domain with it)
//! and, per axis, the interval of the truth θ (rad) it was fitted over.
//!
//! A reading is **out of range** when some sensor's `V − V_rest` lies
//! outside its fitted interval widened by [`RANGE_MARGIN`] of the
//! interval's span on each side, and by at least [`MIN_RANGE_MARGIN_V`].
//!
//! Units: volts, radians. Pure.

use serde::{Deserialize, Serialize};

use super::CalibrationError;

/// Fraction of a sensor's fitted span by which its interval is widened on
/// each side before a reading counts as out of range (10 %).
pub const RANGE_MARGIN: f64 = 0.1;
/// Least widening on each side, V: a few times the output noise of a linear
/// hall IC (about 1 mV RMS), so that noise on a joint held at the edge of
/// its fitted range does not make the flag flicker.
pub const MIN_RANGE_MARGIN_V: f64 = 0.002;

/// What a calibration was fitted on: per sensor `[min, max]` of
/// `V − V_rest` (V), per axis x, y, z `[min, max]` of θ (rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FittedRange {
    /// Per sensor, `[min, max]` of the voltage relative to rest, V.
    pub sensor_v: Vec<[f64; 2]>,
    /// Per axis (x twist, y flexion, z abduction), `[min, max]` of θ, rad.
    pub angles: [[f64; 2]; 3],
}

impl FittedRange {
    /// The range of row-major `volts` (one row of `rest.len()` voltages per
    /// sample) relative to `rest`, and of `truth`. `None` without samples.
    pub fn of(volts: &[f64], rest: &[f64], truth: &[[f64; 3]]) -> Option<FittedRange> {
        let s = rest.len();
        if s == 0 || truth.is_empty() || volts.len() != truth.len() * s {
            return None;
        }
        let mut sensor_v = vec![[f64::INFINITY, f64::NEG_INFINITY]; s];
        for row in volts.chunks_exact(s) {
            for ((r, v), rest) in sensor_v.iter_mut().zip(row).zip(rest) {
                let d = v - rest;
                r[0] = r[0].min(d);
                r[1] = r[1].max(d);
            }
        }
        let mut angles = [[f64::INFINITY, f64::NEG_INFINITY]; 3];
        for t in truth {
            for (r, x) in angles.iter_mut().zip(t) {
                r[0] = r[0].min(*x);
                r[1] = r[1].max(*x);
            }
        }
        Some(FittedRange { sensor_v, angles })
    }

    /// Checks that the range fits a calibration of `sensors` sensors and
    /// holds finite, ordered intervals.
    pub fn validate(&self, sensors: usize) -> Result<(), CalibrationError> {
        if self.sensor_v.len() != sensors {
            return Err(CalibrationError::LengthMismatch {
                what: "fitted range sensors",
                expected: sensors,
                got: self.sensor_v.len(),
            });
        }
        let intervals = self.sensor_v.iter().chain(self.angles.iter());
        if let Some(index) = intervals
            .enumerate()
            .find(|(_, r)| !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]))
            .map(|(i, _)| i)
        {
            return Err(CalibrationError::NonFinite {
                what: "fitted range (finite [min, max] with min ≤ max)",
                index,
            });
        }
        Ok(())
    }

    /// Whether every sensor's `volts − rest` lies inside its widened fitted
    /// interval. `volts` and `rest` have one entry per sensor.
    #[inline]
    pub fn contains(&self, volts: &[f64], rest: &[f64]) -> bool {
        self.sensor_v
            .iter()
            .zip(volts)
            .zip(rest)
            .all(|((r, v), rest)| {
                let m = margin(r);
                let d = v - rest;
                d >= r[0] - m && d <= r[1] + m
            })
    }
}

/// The widening on each side of one interval, V.
fn margin(r: &[f64; 2]) -> f64 {
    (RANGE_MARGIN * (r[1] - r[0])).max(MIN_RANGE_MARGIN_V)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_is_the_min_and_max_relative_to_rest() {
        let volts = [2.6, 2.4, 2.5, 2.55, 2.3, 2.45];
        let truth = [[0.1, -0.2, 0.0], [0.3, 0.0, -0.05], [0.2, 0.1, 0.05]];
        let r = FittedRange::of(&volts, &[2.5, 2.5], &truth).unwrap();
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15;
        assert!(close(r.sensor_v[0], [-0.2, 0.1]), "{:?}", r.sensor_v);
        assert!(close(r.sensor_v[1], [-0.1, 0.05]), "{:?}", r.sensor_v);
        assert_eq!(r.angles, [[0.1, 0.3], [-0.2, 0.1], [-0.05, 0.05]]);
        assert!(FittedRange::of(&[], &[2.5], &[]).is_none());
    }

    #[test]
    fn margin_is_ten_percent_of_the_span_and_at_least_two_millivolts() {
        // Sensor 0 spans 0.1 V (margin 10 mV), sensor 1 spans 5 mV
        // (margin 2 mV, the floor).
        let r = FittedRange {
            sensor_v: vec![[0.0, 0.1], [-0.005, 0.0]],
            angles: [[0.0, 0.0]; 3],
        };
        let rest = [1.0, 2.0];
        let at = |a: f64, b: f64| r.contains(&[1.0 + a, 2.0 + b], &rest);
        assert!(at(0.05, -0.002));
        assert!(at(0.1099, 0.0));
        assert!(!at(0.1101, 0.0));
        assert!(at(-0.0099, 0.0));
        assert!(!at(-0.0101, 0.0));
        assert!(at(0.0, 0.0019));
        assert!(!at(0.0, 0.0021));
        assert!(at(0.0, -0.0069));
        assert!(!at(0.0, -0.0071));
    }

    #[test]
    fn bad_ranges_are_refused() {
        let good = FittedRange {
            sensor_v: vec![[0.0, 0.1]],
            angles: [[0.0, 0.1]; 3],
        };
        assert!(good.validate(1).is_ok());
        assert!(good.validate(2).is_err());
        let mut reversed = good.clone();
        reversed.angles[1] = [0.2, 0.1];
        assert!(reversed.validate(1).is_err());
        let mut nan = good;
        nan.sensor_v[0][0] = f64::NAN;
        assert!(nan.validate(1).is_err());
    }
}
