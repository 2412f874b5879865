//! Clock synchronisation of sensor samples and tracker truth (paper §2.2:
//! "a sharp deflection was applied to allow the synchronization of the two
//! readings"), and resampling of truth onto sample times.
//!
//! Convention: `time_offset_s` is **added to truth timestamps** to put them on
//! the sensor clock: an event at sensor time T appears in truth at
//! `T − time_offset_s`.
//!
//! `auto`: an activity envelope is built from each stream — `Σ_i |V_i −
//! V_rest,i|` for the sensors, `|θ − θ_rest|` for truth (θ_rest the mean
//! over the first `rest_window_s` of truth) — and both are linearly
//! resampled onto one uniform grid of step `sync_step_s`: the sensors over
//! the first `sync_window_s` of samples, truth over the same span widened
//! by ±`max_offset_s`. Each is normalised (zero mean, unit standard
//! deviation). The correlation (Pearson, over the overlapped points) is
//! evaluated at every lag within ±`max_offset_s`; its peak is taken and
//! refined to sub-step precision by fitting a parabola through the peak and
//! its two neighbours.
//!
//! The envelopes are different nonlinear functions of the same deflection,
//! so their peak is unbiased only for a pulse symmetric in time and a window
//! without other motion; otherwise it is off by a fraction of the pulse width
//! (milliseconds). [`auto_offset`] therefore refines it: a calibration fitted
//! at the current offset predicts θ̂ from the voltages, and θ̂ is
//! cross-correlated axis by axis with truth over a narrow lag range. θ̂ and θ
//! are the same signal, so this peak has no shape bias.
//!
//! The envelope needs a rest period before the pull: when the motion starts
//! at once, the envelopes of other motion swamp the pull's: their best
//! alignment correlates weakly, or is off by milliseconds. So
//! [`auto_offset`] ends with the offset that minimises the residual of the
//! calibration fit itself: searched within a few pulse widths of the
//! correlated offset, or, when the correlation is weak, over all of
//! ±`max_offset_s` ([`residual_offset`]) on a coarse grid refined on finer
//! ones. A wrong offset pairs voltages with the angles of another instant,
//! which no calibration fits; the right one is the least-squares minimum.

use serde::{Deserialize, Serialize};

use super::CalibrationError;
use super::apply::Calibration;
use super::features::FeatureSet;
use super::fit::fit;
use super::samples::{TruthSample, VoltageSample};

/// Whether to estimate the clock offset between samples and truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SyncMode {
    /// Offset 0; truth is still resampled onto sample times.
    #[default]
    None,
    /// Cross-correlate the start-up deflection of both streams.
    Auto,
}

/// Tunables of [`estimate_offset`] (seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyncOptions {
    pub window_s: f64,
    pub max_offset_s: f64,
    pub step_s: f64,
    pub rest_window_s: f64,
}

/// How `sync: "auto"` found the offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SyncMethod {
    /// Cross-correlation of the activity envelopes, refined on θ̂.
    #[default]
    Correlation,
    /// The offset that minimises the calibration fit's residual.
    Residual,
}

/// Result of the cross-correlation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyncEstimate {
    /// Added to truth timestamps to put them on the sensor clock (s).
    pub offset_s: f64,
    /// Peak of the normalised cross-correlation (≈ Pearson r, ≤ 1); for
    /// [`SyncMethod::Residual`], the mean Pearson r of θ̂ and θ over the
    /// axes at the offset found.
    pub correlation: f64,
    pub method: SyncMethod,
}

/// Finds the clock offset between `samples` (with rest voltages `rest`) and
/// `truth`. Both must be validated (finite, increasing) by the caller.
pub fn estimate_offset(
    samples: &[VoltageSample],
    rest: &[f64],
    truth: &[TruthSample],
    o: &SyncOptions,
) -> Result<SyncEstimate, CalibrationError> {
    let (Some(first), Some(t_first)) = (samples.first(), truth.first()) else {
        return Err(CalibrationError::InsufficientSamples { needed: 2, got: 0 });
    };
    let h = o.step_s;
    let lags = (o.max_offset_s / h).round() as usize;
    let k = (o.window_s / h).floor() as usize + 1;
    let t0 = first.t;

    let st: Vec<f64> = samples.iter().map(|s| s.t).collect();
    let se: Vec<f64> = samples
        .iter()
        .map(|s| s.v.iter().zip(rest).map(|(v, r)| (v - r).abs()).sum())
        .collect();
    let theta_rest = truth_rest(truth, t_first.t + o.rest_window_s);
    let tt: Vec<f64> = truth.iter().map(|s| s.t).collect();
    let te: Vec<f64> = truth
        .iter()
        .map(|s| {
            (0..3)
                .map(|a| (s.angles[a] - theta_rest[a]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();

    let sensor = normalised(&resample_uniform(&st, &se, t0, h, k))
        .ok_or_else(|| no_activity("sensor voltages"))?;
    let truth_grid = resample_uniform(&tt, &te, t0 - lags as f64 * h, h, k + 2 * lags);
    let truth_n = normalised(&truth_grid).ok_or_else(|| no_activity("truth angles"))?;
    let (lag, correlation) =
        correlation_peak(&[sensor], &[truth_n], &[1.0], lags).ok_or_else(|| {
            CalibrationError::SyncFailed {
                reason: format!(
                    "the correlation peaks at the edge of ±{} s; widen max_offset_s",
                    o.max_offset_s
                ),
            }
        })?;
    Ok(SyncEstimate {
        offset_s: lag * h,
        correlation,
        method: SyncMethod::Correlation,
    })
}

/// Peak over lags L ∈ [−lags, lags] of the mean over channels c, weighted
/// by `weights[c]`, of the Pearson correlation between `s_c[j]` and
/// `τ_c[j + lags − L]` (each `τ_c`
/// has `2·lags` more points than `s_c`; NaN marks a missing point), refined
/// by a parabola through the peak and its neighbours. Correlating with the
/// statistics of the overlapped segment at each lag (rather than a plain dot
/// product) keeps slow motion inside the window from pulling the peak.
/// Returns (L in grid steps, peak correlation), or `None` if the peak is at
/// an edge or nothing overlaps.
fn correlation_peak(
    sensor: &[Vec<f64>],
    truth: &[Vec<f64>],
    weights: &[f64],
    lags: usize,
) -> Option<(f64, f64)> {
    let k = sensor.first()?.len();
    let corr: Vec<f64> = (0..=2 * lags)
        .map(|i| {
            // lag L = i − lags; truth index of sensor point j is j + lags − L.
            let off = 2 * lags - i;
            weighted_mean(
                sensor
                    .iter()
                    .zip(truth)
                    .zip(weights)
                    .filter_map(|((s, t), &w)| Some((pearson(s, &t[off..off + k])?, w))),
            )
            .unwrap_or(f64::NEG_INFINITY)
        })
        .collect();
    let (best, &peak) = corr.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    if best == 0 || best == 2 * lags || !peak.is_finite() {
        return None;
    }
    let (cm, cp) = (corr[best - 1], corr[best + 1]);
    let denom = cm - 2.0 * peak + cp;
    let delta = if denom < 0.0 {
        0.5 * (cm - cp) / denom
    } else {
        0.0
    };
    Some((best as f64 - lags as f64 + delta, peak))
}

/// Σ wᵢ rᵢ / Σ wᵢ over `(rᵢ, wᵢ)`; `None` when the weights sum to nothing.
fn weighted_mean(rs: impl Iterator<Item = (f64, f64)>) -> Option<f64> {
    let (sum, total) = rs.fold((0.0, 0.0), |(s, t), (r, w)| (s + w * r, t + w));
    (total > 0.0).then(|| sum / total)
}

/// Mean and (population) variance of the finite values of `x`; `None`
/// with fewer than two.
fn finite_mean_variance(x: &[f64]) -> Option<(f64, f64)> {
    let finite = || x.iter().filter(|v| v.is_finite());
    let n = finite().count();
    if n < 2 {
        return None;
    }
    let mean = finite().sum::<f64>() / n as f64;
    let var = finite().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    Some((mean, var))
}

/// Variance of the finite values of `x` (0 with fewer than two).
fn finite_variance(x: &[f64]) -> f64 {
    finite_mean_variance(x).map_or(0.0, |(_, var)| var)
}

/// Pearson correlation over the pairs where both are finite; `None` if fewer
/// than half the points (or 3) pair up or either side is flat.
fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let (mut n, mut sa, mut sb, mut saa, mut sbb, mut sab) = (0usize, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        if x.is_finite() && y.is_finite() {
            n += 1;
            sa += x;
            sb += y;
            saa += x * x;
            sbb += y * y;
            sab += x * y;
        }
    }
    if n < 3 || 2 * n < a.len() {
        return None;
    }
    let nf = n as f64;
    let cov = sab - sa * sb / nf;
    let va = saa - sa * sa / nf;
    let vb = sbb - sb * sb / nf;
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

/// Lowest final correlation accepted by [`auto_offset`]. A calibration
/// good enough to use predicts θ with r > 0.99; a wrong alignment (true
/// offset outside ±`max_offset_s`) scores around 0.6.
pub const MIN_SYNC_CORRELATION: f64 = 0.8;

/// Refinement passes of [`auto_offset`] after the envelope estimate.
pub const REFINE_PASSES: usize = 2;

/// The whole `sync: "auto"` estimate: envelope cross-correlation
/// ([`estimate_offset`]), then [`REFINE_PASSES`] passes of
/// [`refine_offset`], each with a calibration fitted at the current offset
/// (a refinement that cannot be made keeps the estimate so far), then the
/// offset of least fit residual within ±[`POLISH_HALF_RANGE_S`] of it. When
/// the envelopes give nothing or their final correlation is below
/// [`MIN_SYNC_CORRELATION`] (a recording without rest before the pull),
/// the offset of least fit residual over all of ±`max_offset_s`
/// ([`residual_offset`]) is taken instead, if its calibration predicts θ
/// with at least that correlation; else the sync fails.
pub fn auto_offset(
    samples: &[VoltageSample],
    rest: &[f64],
    truth: &[TruthSample],
    features: &FeatureSet,
    o: &SyncOptions,
) -> Result<SyncEstimate, CalibrationError> {
    let correlated = correlated_offset(samples, rest, truth, features, o);
    if let Ok(est) = &correlated
        && est.correlation >= MIN_SYNC_CORRELATION
    {
        let near = SyncOptions {
            max_offset_s: est.offset_s.abs() + POLISH_HALF_RANGE_S,
            ..*o
        };
        let polished = ResidualSearch::new(samples, truth, features, &near)
            .ok()
            .and_then(|search| {
                search.minimum(rest, est.offset_s, POLISH_HALF_RANGE_S, POLISH_STEP_S)
            })
            .filter(|&x| (x - est.offset_s).abs() < POLISH_HALF_RANGE_S - POLISH_STEP_S)
            .unwrap_or(est.offset_s);
        return Ok(SyncEstimate {
            offset_s: polished,
            ..*est
        });
    }
    let why = match &correlated {
        Ok(est) => format!(
            "the envelopes' best alignment correlates only {:.3} (< {MIN_SYNC_CORRELATION})",
            est.correlation
        ),
        Err(e) => e.to_string(),
    };
    match residual_offset(samples, rest, truth, features, o) {
        Ok(est) if est.correlation >= MIN_SYNC_CORRELATION => Ok(est),
        Ok(est) => Err(CalibrationError::SyncFailed {
            reason: format!(
                "{why}, and the calibration fitted at the offset of least residual ({:.4} s) \
                 correlates only {:.3}; is the true offset within ±{} s (max_offset_s)?",
                est.offset_s, est.correlation, o.max_offset_s
            ),
        }),
        Err(e) => Err(CalibrationError::SyncFailed {
            reason: format!("{why}; {e}"),
        }),
    }
}

/// [`estimate_offset`] refined by [`refine_offset`].
fn correlated_offset(
    samples: &[VoltageSample],
    rest: &[f64],
    truth: &[TruthSample],
    features: &FeatureSet,
    o: &SyncOptions,
) -> Result<SyncEstimate, CalibrationError> {
    let mut est = estimate_offset(samples, rest, truth, o)?;
    for _ in 0..REFINE_PASSES {
        let (volts, angles) = resample_truth(samples, truth, est.offset_s);
        let Ok(f) = fit(features, rest, &volts, &angles) else {
            break;
        };
        match refine_offset(samples, &f.calibration, truth, est.offset_s, o) {
            Some(e) => est = e,
            None => break,
        }
    }
    if est.correlation.is_nan() {
        est.correlation = f64::NEG_INFINITY;
    }
    Ok(est)
}

/// Half-width of the residual search that polishes a correlated offset, s.
pub const POLISH_HALF_RANGE_S: f64 = 0.02;
/// Coarsest step of that search, s.
pub const POLISH_STEP_S: f64 = 0.002;
/// Coarsest grid step of [`residual_offset`], s.
pub const RESIDUAL_COARSE_STEP_S: f64 = 0.01;
/// Most offsets on the coarse grid of [`residual_offset`] (the step grows
/// beyond [`RESIDUAL_COARSE_STEP_S`] for a wide `max_offset_s`).
pub const RESIDUAL_COARSE_OFFSETS: f64 = 400.0;
/// Finest grid step of the residual searches before their final parabola,
/// s.
pub const RESIDUAL_FINE_STEP_S: f64 = 1e-4;
/// Most samples each trial fit of the residual searches uses (evenly
/// strided).
pub const RESIDUAL_SEARCH_SAMPLES: usize = 20_000;

/// The offset within ±`max_offset_s` that minimises the residual of the
/// calibration fit, and the mean Pearson r of that calibration's θ̂ with θ.
///
/// The trial fits use the features with an intercept (so that rest
/// voltages taken while the joint already moved do not bias them) and the
/// same samples at every offset: those whose time lies inside the truth
/// span at every offset searched, at most [`RESIDUAL_SEARCH_SAMPLES`] of
/// them. The grid has a step of `max(RESIDUAL_COARSE_STEP_S, 2·max_offset_s
/// / RESIDUAL_COARSE_OFFSETS)` (at most `max_offset_s / 2`); see
/// [`ResidualSearch::minimum`] for the refinement. Fails when too few
/// samples overlap truth at every offset, when no trial fits, or when the
/// least residual is at the edge of the range (the true offset is likely
/// beyond it).
pub fn residual_offset(
    samples: &[VoltageSample],
    rest: &[f64],
    truth: &[TruthSample],
    features: &FeatureSet,
    o: &SyncOptions,
) -> Result<SyncEstimate, CalibrationError> {
    let failed = |reason: String| CalibrationError::SyncFailed { reason };
    let m = o.max_offset_s;
    let step = RESIDUAL_COARSE_STEP_S
        .max(2.0 * m / RESIDUAL_COARSE_OFFSETS)
        .min(m / 2.0);
    let search = ResidualSearch::new(samples, truth, features, o)?;
    let best = search
        .minimum(rest, 0.0, m, step)
        .ok_or_else(|| failed("no trial offset could be fitted".into()))?;
    if best.abs() >= m - step {
        return Err(failed(format!(
            "the least fit residual lies at the edge of ±{m} s; widen max_offset_s"
        )));
    }
    let correlation = fit_correlation(samples, rest, truth, &search.features, best)
        .ok_or_else(|| failed("the calibration at the best offset predicts a flat θ".into()))?;
    Ok(SyncEstimate {
        offset_s: best,
        correlation,
        method: SyncMethod::Residual,
    })
}

/// The trial fits of a residual search: the samples they use and the
/// features (with an intercept).
struct ResidualSearch<'a> {
    trial: Vec<VoltageSample>,
    truth: &'a [TruthSample],
    features: FeatureSet,
}

impl<'a> ResidualSearch<'a> {
    /// The samples inside the truth span at every offset within
    /// ±`max_offset_s`, strided down to [`RESIDUAL_SEARCH_SAMPLES`].
    fn new(
        samples: &[VoltageSample],
        truth: &'a [TruthSample],
        features: &FeatureSet,
        o: &SyncOptions,
    ) -> Result<ResidualSearch<'a>, CalibrationError> {
        let (Some(first), Some(last)) = (truth.first(), truth.last()) else {
            return Err(CalibrationError::InsufficientSamples { needed: 2, got: 0 });
        };
        let m = o.max_offset_s;
        let (lo, hi) = (first.t + m, last.t - m);
        let inside: Vec<&VoltageSample> =
            samples.iter().filter(|s| s.t >= lo && s.t <= hi).collect();
        let features = features.with_intercept();
        let needed = 10 * features.len();
        if inside.len() < needed {
            return Err(CalibrationError::SyncFailed {
                reason: format!(
                    "only {} samples overlap the truth at every offset within ±{m} s (need \
                     {needed}); record longer or narrow max_offset_s",
                    inside.len()
                ),
            });
        }
        let stride = inside.len().div_ceil(RESIDUAL_SEARCH_SAMPLES);
        Ok(ResidualSearch {
            trial: inside.into_iter().step_by(stride).cloned().collect(),
            truth,
            features,
        })
    }

    /// The offset of least residual within `centre ± half`: the best of a
    /// grid of step `step`, then of grids ten times finer within one step of
    /// the best, down to [`RESIDUAL_FINE_STEP_S`], and a parabola through
    /// the best and its neighbours. `None` if no trial fits.
    fn minimum(&self, rest: &[f64], centre: f64, half: f64, step: f64) -> Option<f64> {
        let cost = |x: f64| self.residual(rest, x);
        let mut step = step;
        let n = (half / step).floor() as i64;
        let (mut best, mut best_cost) = grid_minimum(-n..=n, |k| centre + k as f64 * step, &cost)?;
        while step > RESIDUAL_FINE_STEP_S * 1.5 {
            let c = best;
            step /= 10.0;
            if let Some(b) = grid_minimum(-10..=10, |k| c + k as f64 * step, &cost) {
                (best, best_cost) = b;
            }
        }
        if let (Some(cm), Some(cp)) = (cost(best - step), cost(best + step)) {
            let denom = cm - 2.0 * best_cost + cp;
            if denom > 0.0 {
                best += (0.5 * (cm - cp) / denom).clamp(-1.0, 1.0) * step;
            }
        }
        Some(best)
    }

    /// The fit residual at `offset`: the sum over axes of the mean squared
    /// θ̂ − θ of a calibration fitted with truth shifted by `offset`. `None`
    /// if nothing overlaps or the fit fails.
    fn residual(&self, rest: &[f64], offset: f64) -> Option<f64> {
        let (volts, angles) = resample_truth(&self.trial, self.truth, offset);
        if angles.is_empty() {
            return None;
        }
        let f = fit(&self.features, rest, &volts, &angles).ok()?;
        let s = rest.len().max(1);
        let mut sum = 0.0;
        for (row, t) in volts.chunks_exact(s).zip(&angles) {
            let p = f.calibration.apply(row).ok()?;
            sum += (0..3).map(|a| (p[a] - t[a]).powi(2)).sum::<f64>();
        }
        let r = sum / angles.len() as f64;
        r.is_finite().then_some(r)
    }
}

/// The argument of least cost over `ks` mapped to offsets by `at`, and its
/// cost; `None` when no trial could be fitted.
fn grid_minimum(
    ks: std::ops::RangeInclusive<i64>,
    at: impl Fn(i64) -> f64,
    cost: &impl Fn(f64) -> Option<f64>,
) -> Option<(f64, f64)> {
    ks.filter_map(|k| {
        let x = at(k);
        cost(x).map(|c| (x, c))
    })
    .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// The mean over axes (those that move) of the Pearson correlation of θ̂
/// and θ, each axis weighted by the variance of its θ, for a calibration
/// with `features` fitted on all `samples` at `offset`. Weighted, because an
/// axis that barely moved (a twist of a tenth of a degree under the
/// tracker's noise) correlates poorly at any offset: in a plain mean it
/// pulls a right alignment below what a wrong one of the axes that moved
/// scores, while by variance the score is the share of θ's motion that the
/// alignment explains.
fn fit_correlation(
    samples: &[VoltageSample],
    rest: &[f64],
    truth: &[TruthSample],
    features: &FeatureSet,
    offset: f64,
) -> Option<f64> {
    let (volts, angles) = resample_truth(samples, truth, offset);
    let f = fit(features, rest, &volts, &angles).ok()?;
    let s = rest.len().max(1);
    let pred: Vec<[f64; 3]> = volts
        .chunks_exact(s)
        .map(|row| f.calibration.apply(row).unwrap_or([f64::NAN; 3]))
        .collect();
    weighted_mean((0..3).filter_map(|a| {
        let p: Vec<f64> = pred.iter().map(|x| x[a]).collect();
        let q: Vec<f64> = angles.iter().map(|x| x[a]).collect();
        Some((pearson(&p, &q)?, finite_variance(&q)))
    }))
}

/// Half-width of the lag search when refining with a preliminary
/// calibration (s).
pub const REFINE_HALF_RANGE_S: f64 = 0.05;

/// Refines a coarse offset: the calibration fitted at that offset predicts θ̂
/// on the sensor clock, and θ̂ is cross-correlated axis by axis with truth
/// within ±[`REFINE_HALF_RANGE_S`]. Unlike the activity envelopes, θ̂ and θ
/// are the same signal, so the peak is not biased by their shapes. Returns
/// `None` when θ̂ is flat or the peak is at the edge of the range.
pub fn refine_offset(
    samples: &[VoltageSample],
    calibration: &Calibration,
    truth: &[TruthSample],
    coarse: f64,
    o: &SyncOptions,
) -> Option<SyncEstimate> {
    let h = o.step_s;
    let lags = (REFINE_HALF_RANGE_S / h).ceil() as usize;
    let k = (o.window_s / h).floor() as usize + 1;
    let t0 = samples.first()?.t;
    let st: Vec<f64> = samples.iter().map(|s| s.t).collect();
    let pred: Vec<[f64; 3]> = samples
        .iter()
        .map(|s| calibration.apply(&s.v).unwrap_or([f64::NAN; 3]))
        .collect();
    let tt: Vec<f64> = truth.iter().map(|s| s.t + coarse).collect();
    let (mut sc, mut tc, mut wc) = (Vec::new(), Vec::new(), Vec::new());
    for a in 0..3 {
        let p: Vec<f64> = pred.iter().map(|x| x[a]).collect();
        let q: Vec<f64> = truth.iter().map(|x| x.angles[a]).collect();
        let s = normalised(&resample_uniform(&st, &p, t0, h, k));
        let q = resample_uniform(&tt, &q, t0 - lags as f64 * h, h, k + 2 * lags);
        if let (Some(s), Some(t)) = (s, normalised(&q)) {
            sc.push(s);
            tc.push(t);
            // An axis counts by how far it moved (see `fit_correlation`).
            wc.push(finite_variance(&q));
        }
    }
    let (lag, correlation) = correlation_peak(&sc, &tc, &wc, lags)?;
    Some(SyncEstimate {
        offset_s: coarse + lag * h,
        correlation,
        method: SyncMethod::Correlation,
    })
}

fn no_activity(what: &str) -> CalibrationError {
    CalibrationError::SyncFailed {
        reason: format!("{what} show no deflection in the sync window (flat envelope)"),
    }
}

/// Mean truth over samples with `t < until` (at least the first sample).
fn truth_rest(truth: &[TruthSample], until: f64) -> [f64; 3] {
    let mut sum = [0.0; 3];
    let mut n = 0usize;
    for s in truth {
        if s.t >= until && n > 0 {
            break;
        }
        for a in 0..3 {
            sum[a] += s.angles[a];
        }
        n += 1;
    }
    sum.map(|x| x / n.max(1) as f64)
}

/// Linear interpolation of `(t, x)` (t increasing) at `t0 + j·h`,
/// j = 0..count; NaN outside `[t_first, t_last]`.
pub fn resample_uniform(t: &[f64], x: &[f64], t0: f64, h: f64, count: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(count);
    let mut i = 0usize;
    for j in 0..count {
        let tj = t0 + j as f64 * h;
        out.push(interpolate(t, &mut i, tj).map_or(f64::NAN, |(a, w)| {
            if w == 0.0 {
                x[a]
            } else {
                x[a] + (x[a + 1] - x[a]) * w
            }
        }));
    }
    out
}

/// For `tq` (queried in increasing order), the knot `a` and weight `w` with
/// `t[a] ≤ tq ≤ t[a+1]`, value = `x[a] + (x[a+1] − x[a])·w`; `None` outside.
/// `cursor` carries the search position between calls.
#[inline]
fn interpolate(t: &[f64], cursor: &mut usize, tq: f64) -> Option<(usize, f64)> {
    let (&first, &last) = (t.first()?, t.last()?);
    if !(tq >= first && tq <= last) {
        return None;
    }
    while *cursor + 1 < t.len() && t[*cursor + 1] <= tq {
        *cursor += 1;
    }
    let a = *cursor;
    if a + 1 == t.len() || t[a] == tq {
        return Some((a, 0.0));
    }
    Some((a, (tq - t[a]) / (t[a + 1] - t[a])))
}

/// Zero mean, unit standard deviation over the finite entries (NaN stays
/// NaN); `None` if fewer than two finite entries or no spread.
fn normalised(x: &[f64]) -> Option<Vec<f64>> {
    let (mean, var) = finite_mean_variance(x)?;
    let sd = var.sqrt();
    if sd.is_nan() || sd <= 1e-300 {
        return None;
    }
    Some(x.iter().map(|v| (v - mean) / sd).collect())
}

/// Truth resampled onto the sample times after adding `offset_s` to the
/// truth timestamps: linear interpolation of the rotation vectors. Samples
/// outside the truth span are dropped. Returns row-major voltages of the
/// kept samples and their truth.
pub fn resample_truth(
    samples: &[VoltageSample],
    truth: &[TruthSample],
    offset_s: f64,
) -> (Vec<f64>, Vec<[f64; 3]>) {
    let tt: Vec<f64> = truth.iter().map(|s| s.t + offset_s).collect();
    let sensors = samples.first().map_or(0, |s| s.v.len());
    let mut volts = Vec::with_capacity(samples.len() * sensors);
    let mut angles = Vec::with_capacity(samples.len());
    let mut cursor = 0usize;
    for s in samples {
        if let Some((a, w)) = interpolate(&tt, &mut cursor, s.t) {
            let p = truth[a].angles;
            let q = truth.get(a + 1).map_or(p, |n| n.angles);
            angles.push([0, 1, 2].map(|i| {
                if w == 0.0 {
                    p[i]
                } else {
                    p[i] + (q[i] - p[i]) * w
                }
            }));
            volts.extend_from_slice(&s.v);
        }
    }
    (volts, angles)
}
