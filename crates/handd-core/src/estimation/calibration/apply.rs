//! A fitted calibration and its cheap evaluation for the live pipeline.

use serde::{Deserialize, Serialize};

use super::CalibrationError;
use super::features::FeatureSet;
use super::range::FittedRange;

/// A calibration of one joint: `θ = A · φ(V − V_rest)`.
///
/// On the wire: `{"matrix": [[..m], [..m], [..m]], "features": [names],
/// "rest": [volts], "fitted_range": {..}}` (matrix as 3 rows of m, rows =
/// θx, θy, θz; `fitted_range` absent for a calibration whose domain is
/// unknown, see [`FittedRange`]). Validated when deserialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CalibrationWire", into = "CalibrationWire")]
pub struct Calibration {
    features: FeatureSet,
    /// Column k of A (the three axis coefficients of feature k).
    columns: Vec<[f64; 3]>,
    rest: Vec<f64>,
    /// What it was fitted on; `None` when unknown.
    range: Option<FittedRange>,
}

#[derive(Serialize, Deserialize)]
struct CalibrationWire {
    matrix: Vec<Vec<f64>>,
    features: Vec<String>,
    rest: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fitted_range: Option<FittedRange>,
}

impl TryFrom<CalibrationWire> for Calibration {
    type Error = CalibrationError;

    fn try_from(w: CalibrationWire) -> Result<Calibration, CalibrationError> {
        let features = FeatureSet::from_names(&w.features)?;
        let c = Calibration::new(features, &w.matrix, w.rest)?;
        match w.fitted_range {
            Some(r) => c.with_range(r),
            None => Ok(c),
        }
    }
}

impl From<Calibration> for CalibrationWire {
    fn from(c: Calibration) -> CalibrationWire {
        CalibrationWire {
            matrix: c.matrix_rows(),
            features: c.features.names(),
            rest: c.rest,
            fitted_range: c.range,
        }
    }
}

impl Calibration {
    /// Builds a calibration from A as 3 rows of m coefficients (rad per
    /// feature unit) and the rest voltages (one per sensor).
    pub fn new(
        features: FeatureSet,
        rows: &[Vec<f64>],
        rest: Vec<f64>,
    ) -> Result<Calibration, CalibrationError> {
        let m = features.len();
        if rows.len() != 3 {
            return Err(CalibrationError::LengthMismatch {
                what: "matrix rows",
                expected: 3,
                got: rows.len(),
            });
        }
        for row in rows {
            if row.len() != m {
                return Err(CalibrationError::LengthMismatch {
                    what: "matrix columns",
                    expected: m,
                    got: row.len(),
                });
            }
        }
        if let Some(index) = rows.iter().flatten().position(|x| !x.is_finite()) {
            return Err(CalibrationError::NonFinite {
                what: "matrix",
                index,
            });
        }
        check_rest(&features, &rest)?;
        let columns = (0..m)
            .map(|k| [rows[0][k], rows[1][k], rows[2][k]])
            .collect();
        Ok(Calibration {
            features,
            columns,
            rest,
            range: None,
        })
    }

    /// The same calibration, fitted on `range` (one interval per sensor).
    pub fn with_range(mut self, range: FittedRange) -> Result<Calibration, CalibrationError> {
        range.validate(self.rest.len())?;
        self.range = Some(range);
        Ok(self)
    }

    /// The same calibration with other rest voltages (a tare), keeping its
    /// fitted range (which is relative to rest).
    pub fn with_rest(&self, rest: Vec<f64>) -> Result<Calibration, CalibrationError> {
        if rest.len() != self.rest.len() {
            return Err(CalibrationError::LengthMismatch {
                what: "rest voltages",
                expected: self.rest.len(),
                got: rest.len(),
            });
        }
        check_rest(&self.features, &rest)?;
        Ok(Calibration {
            rest,
            ..self.clone()
        })
    }

    /// What the calibration was fitted on, when known.
    pub fn fitted_range(&self) -> Option<&FittedRange> {
        self.range.as_ref()
    }

    /// Whether a reading of every sensor (V) lies inside the fitted range
    /// (with its margin); `None` when the range is unknown. `volts` must
    /// have `rest().len()` entries.
    #[inline]
    pub fn in_range(&self, volts: &[f64]) -> Option<bool> {
        self.range.as_ref().map(|r| r.contains(volts, &self.rest))
    }

    /// A as 3 rows of m.
    pub fn matrix_rows(&self) -> Vec<Vec<f64>> {
        (0..3)
            .map(|a| self.columns.iter().map(|c| c[a]).collect())
            .collect()
    }

    /// Coefficient of feature `k` on axis `axis` (0 = x, 1 = y, 2 = z).
    pub fn coefficient(&self, axis: usize, k: usize) -> Option<f64> {
        self.columns.get(k).and_then(|c| c.get(axis)).copied()
    }

    /// The features, in column order.
    pub fn features(&self) -> &FeatureSet {
        &self.features
    }

    /// Rest voltages, one per sensor (V).
    pub fn rest(&self) -> &[f64] {
        &self.rest
    }

    /// Joint deflection θ (rad) for one reading of every sensor (V).
    ///
    /// No allocation; a handful of multiplies per feature.
    #[inline]
    pub fn apply(&self, volts: &[f64]) -> Result<[f64; 3], CalibrationError> {
        if volts.len() != self.rest.len() {
            return Err(CalibrationError::LengthMismatch {
                what: "voltages",
                expected: self.rest.len(),
                got: volts.len(),
            });
        }
        if let Some(index) = volts.iter().position(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFinite {
                what: "voltages",
                index,
            });
        }
        Ok(self.apply_unchecked(volts))
    }

    /// [`apply`](Self::apply) without the length and finiteness checks;
    /// `volts` must have `rest().len()` entries.
    #[inline]
    pub(crate) fn apply_unchecked(&self, volts: &[f64]) -> [f64; 3] {
        let mut theta = [0.0; 3];
        for (k, c) in self.columns.iter().enumerate() {
            let phi = self.features.feature_relative(k, volts, &self.rest);
            theta[0] += c[0] * phi;
            theta[1] += c[1] * phi;
            theta[2] += c[2] * phi;
        }
        theta
    }
}

/// Rest voltages must be finite and cover every sensor the features use.
pub(crate) fn check_rest(features: &FeatureSet, rest: &[f64]) -> Result<(), CalibrationError> {
    if let Some(index) = rest.iter().position(|x| !x.is_finite()) {
        return Err(CalibrationError::NonFinite {
            what: "rest voltages",
            index,
        });
    }
    if features.sensors_needed() > rest.len() {
        let (name, sensor) = features
            .monomials()
            .iter()
            .flat_map(|m| m.factors().iter().map(move |f| (m.name(), f.0)))
            .find(|(_, s)| *s >= rest.len())
            .unwrap_or_default();
        return Err(CalibrationError::SensorOutOfRange {
            feature: name,
            sensor,
            sensors: rest.len(),
        });
    }
    Ok(())
}
