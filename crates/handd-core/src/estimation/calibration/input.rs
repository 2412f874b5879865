//! The `POST /v1/compute/calibration` request, answer and computation.

use serde::{Deserialize, Serialize};

use super::CalibrationError;
use super::apply::Calibration;
use super::features::FeatureSpec;
use super::fit::{SolveMethod, fit};
use super::range::FittedRange;
pub use super::samples::{TruthSample, VoltageSample};
use super::stats::{AxisError, evaluate};
use super::sync::{self, SyncMethod, SyncMode, SyncOptions};

/// Default length of the rest window at the start of the samples (s).
pub const DEFAULT_REST_WINDOW_S: f64 = 0.2;
/// Default span of the start of the recording searched for the sync pulse (s).
pub const DEFAULT_SYNC_WINDOW_S: f64 = 3.0;
/// Default bound on |clock offset| searched by `sync: "auto"` (s).
pub const DEFAULT_MAX_OFFSET_S: f64 = 1.0;
/// Default grid step of the sync cross-correlation (s).
pub const DEFAULT_SYNC_STEP_S: f64 = 0.001;
/// Most points (`sync_window_s / sync_step_s`) and most lags
/// (`2 · max_offset_s / sync_step_s + 1`) of the sync grid.
pub const MAX_SYNC_POINTS: f64 = 1e6;
/// Most correlation terms (points × lags) of the sync search: 4·10^8 is
/// about a second of arithmetic; the defaults need 6·10^6.
pub const MAX_SYNC_WORK: f64 = 4e8;

/// The calibration request of `POST /v1/compute/calibration`, with tunables
/// beside its fixed keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationInput {
    pub samples: Vec<VoltageSample>,
    pub truth: Vec<TruthSample>,
    /// Rest voltages; when absent, the mean of the first `rest_window_s`.
    #[serde(default)]
    pub rest: Option<Vec<f64>>,
    #[serde(default)]
    pub features: FeatureSpec,
    #[serde(default)]
    pub sync: SyncMode,
    #[serde(default = "d_rest_window")]
    pub rest_window_s: f64,
    #[serde(default = "d_sync_window")]
    pub sync_window_s: f64,
    #[serde(default = "d_max_offset")]
    pub max_offset_s: f64,
    #[serde(default = "d_sync_step")]
    pub sync_step_s: f64,
}

fn d_rest_window() -> f64 {
    DEFAULT_REST_WINDOW_S
}
fn d_sync_window() -> f64 {
    DEFAULT_SYNC_WINDOW_S
}
fn d_max_offset() -> f64 {
    DEFAULT_MAX_OFFSET_S
}
fn d_sync_step() -> f64 {
    DEFAULT_SYNC_STEP_S
}

impl CalibrationInput {
    /// A request with paper features, no sync, rest from the rest window.
    pub fn new(samples: Vec<VoltageSample>, truth: Vec<TruthSample>) -> CalibrationInput {
        CalibrationInput {
            samples,
            truth,
            rest: None,
            features: FeatureSpec::Paper,
            sync: SyncMode::None,
            rest_window_s: DEFAULT_REST_WINDOW_S,
            sync_window_s: DEFAULT_SYNC_WINDOW_S,
            max_offset_s: DEFAULT_MAX_OFFSET_S,
            sync_step_s: DEFAULT_SYNC_STEP_S,
        }
    }

    fn sync_options(&self) -> Result<SyncOptions, CalibrationError> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(value)
            } else {
                Err(CalibrationError::InvalidOption {
                    name,
                    value,
                    reason: "must be finite and > 0",
                })
            }
        };
        let o = SyncOptions {
            rest_window_s: positive("rest_window_s", self.rest_window_s)?,
            window_s: positive("sync_window_s", self.sync_window_s)?,
            max_offset_s: positive("max_offset_s", self.max_offset_s)?,
            step_s: positive("sync_step_s", self.sync_step_s)?,
        };
        if o.step_s * 2.0 > o.max_offset_s || o.step_s * 2.0 > o.window_s {
            return Err(CalibrationError::InvalidOption {
                name: "sync_step_s",
                value: o.step_s,
                reason: "must be at most half of max_offset_s and of sync_window_s",
            });
        }
        // The sync grid has window/step points and 2·offset/step + 1 lags;
        // bounding both keeps a short request from asking for an unbounded
        // allocation or hours of correlation.
        let points = o.window_s / o.step_s;
        let lags = 2.0 * o.max_offset_s / o.step_s + 1.0;
        if points > MAX_SYNC_POINTS || lags > MAX_SYNC_POINTS || points * lags > MAX_SYNC_WORK {
            return Err(CalibrationError::InvalidOption {
                name: "sync_step_s",
                value: o.step_s,
                reason: "too fine for sync_window_s and max_offset_s: the sync grid may have at \
                         most 10^6 points and 10^6 lags, and points × lags at most 4·10^8",
            });
        }
        Ok(o)
    }
}

/// The calibration answer: the fixed API keys (`matrix`, `features`,
/// `time_offset_s`, `condition_number`, `per_axis`, `n_samples`) and extras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationReport {
    /// A, 3 rows (θx, θy, θz) of m coefficients.
    pub matrix: Vec<Vec<f64>>,
    /// Canonical feature names, in column order.
    pub features: Vec<String>,
    /// Added to truth timestamps to put them on the sensor clock (s).
    pub time_offset_s: f64,
    /// Of the column-scaled design (`null` in JSON when singular).
    pub condition_number: f64,
    /// Errors on the fitted data, x, y, z.
    pub per_axis: [AxisError; 3],
    /// Samples used in the fit (inside the truth span).
    pub n_samples: usize,
    /// Rest voltages used (V).
    pub rest: Vec<f64>,
    pub rank: usize,
    pub method: SolveMethod,
    /// Samples dropped because they lie outside the (shifted) truth span.
    pub n_dropped: usize,
    /// Peak normalised cross-correlation of `sync: "auto"`, else `null`.
    pub sync_correlation: Option<f64>,
    /// How `sync: "auto"` found the offset, else `null`.
    pub sync_method: Option<SyncMethod>,
    /// The sensor voltages (relative to `rest`) and angles the fit saw;
    /// readings outside them are out of range for this calibration.
    pub fitted_range: Option<FittedRange>,
}

/// What [`calibrate`] returns: the report and the calibration to store.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOutcome {
    pub report: CalibrationReport,
    pub calibration: Calibration,
}

/// The whole calibration computation of `POST /v1/compute/calibration`.
pub fn calibrate(input: &CalibrationInput) -> Result<CalibrationOutcome, CalibrationError> {
    let opts = input.sync_options()?;
    let sensors = check_samples(&input.samples)?;
    let features = input.features.resolve_for(sensors)?;
    check_truth(&input.truth)?;
    let rest = match &input.rest {
        Some(r) if r.len() != sensors => {
            return Err(CalibrationError::LengthMismatch {
                what: "rest voltages",
                expected: sensors,
                got: r.len(),
            });
        }
        Some(r) => r.clone(),
        None => rest_from_window(&input.samples, opts.rest_window_s),
    };
    super::apply::check_rest(&features, &rest)?;
    let (offset, corr, method) = match input.sync {
        SyncMode::None => (0.0, None, None),
        SyncMode::Auto => {
            let e = sync::auto_offset(&input.samples, &rest, &input.truth, &features, &opts)?;
            (e.offset_s, Some(e.correlation), Some(e.method))
        }
    };
    let (volts, truth) = sync::resample_truth(&input.samples, &input.truth, offset);
    let f = fit(&features, &rest, &volts, &truth)?;
    let per_axis = evaluate(&f.calibration, &volts, &truth)?;
    let fitted_range = FittedRange::of(&volts, &rest, &truth);
    let calibration = match &fitted_range {
        Some(r) => f.calibration.with_range(r.clone())?,
        None => f.calibration,
    };
    let report = CalibrationReport {
        matrix: calibration.matrix_rows(),
        features: features.names(),
        time_offset_s: offset,
        condition_number: f.condition_number,
        per_axis,
        n_samples: truth.len(),
        rest,
        rank: f.rank,
        method: f.method,
        n_dropped: input.samples.len() - truth.len(),
        sync_correlation: corr,
        sync_method: method,
        fitted_range,
    };
    Ok(CalibrationOutcome {
        report,
        calibration,
    })
}

/// Non-empty, one voltage count, finite, increasing times. Returns the
/// sensor count.
fn check_samples(samples: &[VoltageSample]) -> Result<usize, CalibrationError> {
    let first = samples
        .first()
        .ok_or(CalibrationError::InsufficientSamples { needed: 1, got: 0 })?;
    let sensors = first.v.len();
    for (i, s) in samples.iter().enumerate() {
        if s.v.len() != sensors {
            return Err(CalibrationError::LengthMismatch {
                what: "sample voltages",
                expected: sensors,
                got: s.v.len(),
            });
        }
        if !s.t.is_finite() {
            return Err(CalibrationError::NonFinite {
                what: "sample times",
                index: i,
            });
        }
        if s.v.iter().any(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFinite {
                what: "sample voltages",
                index: i,
            });
        }
        if i > 0 && s.t <= samples[i - 1].t {
            return Err(CalibrationError::NotMonotonic {
                what: "sample",
                index: i,
            });
        }
    }
    Ok(sensors)
}

fn check_truth(truth: &[TruthSample]) -> Result<(), CalibrationError> {
    if truth.len() < 2 {
        return Err(CalibrationError::InsufficientSamples {
            needed: 2,
            got: truth.len(),
        });
    }
    for (i, s) in truth.iter().enumerate() {
        if !s.t.is_finite() {
            return Err(CalibrationError::NonFinite {
                what: "truth times",
                index: i,
            });
        }
        if s.angles.iter().any(|v| !v.is_finite()) {
            return Err(CalibrationError::NonFinite {
                what: "truth angles",
                index: i,
            });
        }
        if i > 0 && s.t <= truth[i - 1].t {
            return Err(CalibrationError::NotMonotonic {
                what: "truth",
                index: i,
            });
        }
    }
    Ok(())
}

/// Mean voltages over `t < t_first + window` (at least the first sample).
fn rest_from_window(samples: &[VoltageSample], window: f64) -> Vec<f64> {
    let Some(first) = samples.first() else {
        return Vec::new();
    };
    let until = first.t + window;
    let mut sum = vec![0.0; first.v.len()];
    let mut n = 0usize;
    for s in samples {
        if s.t >= until && n > 0 {
            break;
        }
        sum.iter_mut().zip(&s.v).for_each(|(a, v)| *a += v);
        n += 1;
    }
    sum.into_iter().map(|x| x / n as f64).collect()
}
