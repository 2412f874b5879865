//! The live pipeline: one sensor sample in, one estimate out, at the sensor
//! rate.
//!
//! ADC counts → volts → calibrated joint deflections (the active
//! calibration of each joint, with the newest tare's rest voltages) →
//! the tendon's share taken out → contact detection (the paper's running
//! average and thresholds on the base joint) → contact point → force
//! (paper §5). While a contact is held,
//! every sample (the hand pose at its time and the deflections) is a reading
//! of the recursive localiser ([`crate::estimation::localize::live`]). The
//! contact point is the one a localise job found, held in its link's frame
//! for as long as the contact persists (`"job"`); else, once the readings
//! determine the point, the live localiser's (`"live"`); else the finger's
//! tip (`"tip"`, the tracing assumption). The localiser forgets everything
//! when the contact ends.
//!
//! The localiser's noise model per joint axis: white noise measured here,
//! from the second differences of the calibrated deflections
//! (`E[(θ_k − 2θ_{k−1} + θ_{k−2})²] = 6σ²` for white noise, blind to any
//! motion slower than a few samples), and the calibration's own measured
//! error as the systematic part (the same through a contact); 0.3° for
//! either while it is not known.
//!
//! The tendon flexes the joints too. The paper detects contact as a
//! deflection from the finger's *expected* position; handd's expected
//! position is the tendon's: each joint's `K⁻¹·T·m_j` (stiffness K, tension
//! T, moment arm m_j), followed with the model's `tendon.lag_s` by the same
//! implicit-Euler lag as the flexure (`θ_e ← (K⁻¹·T·m_j + β θ_e)/(1 + β)`,
//! β = lag/Δt). T is read from the actuator's reported current
//! (`actuator.tension_per_amp`, at most `tension_max`), reported at a tenth
//! of the sample rate, and extrapolated between reports along its last
//! slope for at most one report interval. Contact detection, the force and
//! the live localiser see the contact's share of the deflection, `θ − θ_e`;
//! the kinematics, and the estimate's `joints`, the measured θ.
//!
//! A joint whose sensor voltages lie outside what its calibration was
//! fitted on is flagged in `quality.out_of_range`: its deflection is an
//! extrapolation of the fit, so no force is computed from it, and while the
//! detection joint is out of range the contact state holds at what it was
//! (an extrapolated deflection would decide anything).
//!
//! A stuck sensor (its count unchanged for [`STUCK_S`] while another sensor
//! of its joint keeps moving: live sensor noise alone moves a count almost
//! every sample) is listed in `quality.stuck_sensors`; its joint's deflection
//! is wrong, so it is treated like a joint out of range (no force from it,
//! no reading for the localiser, the contact state holds) until the sensor
//! moves again.
//!
//! Synchronous and allocation-light: the task that owns the bus calls
//! [`Pipeline::process`] for every sample and publishes the result. Time is
//! the hand's sample clock — the SYNC counter, unwrapped, anchored to the
//! host clock at the first sample — so host scheduling jitter does not reach
//! the estimates and a replayed log gives the same times at any speed.

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;

use crate::estimation::calibration::Calibration;
use crate::estimation::force::estimate_force;
use crate::estimation::geometry::to_array;
use crate::estimation::kinematics::forward;
use crate::estimation::localize::live::{JointNoise, LiveLocalizer, LiveOptions, LiveStatus};
use crate::estimation::localize::{ANGLE_NOISE, DEFAULT_ANGLE_TOLERANCE, Reading, contact_share};
use crate::estimation::model::{Finger, HandModel};
use crate::estimation::surface::{ContactDetector, OptionsError, TraceOptions};
use crate::estimation::timed_pose::PoseAt;
use crate::hand::device::Sample;
use crate::hand::protocol::{ADC_SUPPLY_V, ActuatorStatus, counts_to_volts};

/// A joint's calibration as the pipeline uses it: the map from sensor
/// voltages to the deflection, and the per-axis RMS error its report
/// measured (rad), which the live localiser takes as the joint's noise.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointCalibration {
    pub map: Calibration,
    pub rms: Option<[f64; 3]>,
}

impl JointCalibration {
    /// The map, with the error of its calibration report
    /// (`per_axis[k].rms_error`, rad) where the report has one.
    pub fn with_report(map: Calibration, report: &serde_json::Value) -> JointCalibration {
        let rms = (|| {
            let axes = report.get("per_axis")?.as_array()?;
            let mut out = [0.0; 3];
            for (k, slot) in out.iter_mut().enumerate() {
                *slot = axes.get(k)?.get("rms_error")?.as_f64()?;
            }
            Some(out)
        })();
        JointCalibration { map, rms }
    }
}

#[cfg(test)]
mod tests;

/// Host-clock gap after which the sample clock is re-anchored (the 16-bit
/// SYNC counter wraps every 65.5 s at 1 kHz), s.
const REANCHOR_AFTER: f64 = 30.0;

/// Tunables of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PipelineConfig {
    /// Contact detection on the base joint (window, thresholds).
    pub detection: TraceOptions,
    /// Sensor samples per second per finger, Hz.
    pub rate_hz: f64,
    /// ADC reference, V.
    pub supply_v: f64,
    /// The recursive localiser (its `forgetting` is set from
    /// `live_memory_s` and `rate_hz`).
    pub live: LiveOptions,
    /// Time constant of the localiser's forgetting, s: a contact that slides
    /// is followed with about this lag.
    pub live_memory_s: f64,
}

/// 1 s: about one rocking cycle of the hand, and a millimetre of lag for
/// a contact sliding at 1 mm/s.
pub const DEFAULT_LIVE_MEMORY_S: f64 = 1.0;

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            detection: TraceOptions::default(),
            rate_hz: 1000.0,
            supply_v: ADC_SUPPLY_V,
            live: LiveOptions::default(),
            live_memory_s: DEFAULT_LIVE_MEMORY_S,
        }
    }
}

/// Contact-detection thresholds of the live estimates, degrees per axis on
/// the 10-sample average of the base joint: 5× the calibration's typical
/// 0.3° error, so that a light touch shows and noise does not. (The trace
/// job uses the paper's larger tracing thresholds on its own.)
pub const LIVE_THRESHOLD_DEG: f64 = 1.5;

impl PipelineConfig {
    /// The settings of the daemon's live estimates, whatever the bus: what an
    /// offline run over a captured log needs to reproduce them.
    pub fn live() -> PipelineConfig {
        PipelineConfig {
            detection: TraceOptions {
                thresholds: [LIVE_THRESHOLD_DEG.to_radians(); 3],
                ..Default::default()
            },
            ..PipelineConfig::default()
        }
    }
}

/// A contact point known on a link (from a localise job), in the link's
/// frame, m.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeldContact {
    pub link: usize,
    pub point_link: Vector3<f64>,
    pub face: Option<String>,
    /// 1-σ radius of the point's uncertainty, m.
    pub uncertainty: Option<f64>,
}

/// Where the estimate's contact point comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactSource {
    /// The finger's tip (the tracing assumption).
    Tip,
    /// Localised from the hand's motion during this contact.
    Live,
    /// The point a localise job found.
    Job,
}

#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ContactPoint {
    /// Link name.
    pub link: String,
    /// Face name (`"-z"`), when known.
    pub face: Option<String>,
    pub source: ContactSource,
    pub point_link: [f64; 3],
    pub point_world: [f64; 3],
    /// 1-σ radius of the point's uncertainty, m (`None` for the tip).
    pub uncertainty_m: Option<f64>,
    /// Readings of this contact the live localiser has taken (the live
    /// point rests on them).
    pub readings: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactState {
    None,
    Contact,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, serde::Deserialize)]
pub struct Quality {
    /// Some joint has no active calibration (its deflection is reported as
    /// zero).
    pub calibration_missing: bool,
    /// The finger's sensor node is stale.
    pub stale: bool,
    /// Whether one contact force explains the deflections: `true` when the
    /// point in use passes the force-consistency test, `false` when no
    /// face hypothesis or point does, `None` without contact.
    pub single_contact_consistent: Option<bool>,
    /// Per joint: the sample's sensor voltages lie outside what the joint's
    /// calibration was fitted on (with a margin, see
    /// `estimation::calibration::range`). Such a joint's deflection is an
    /// extrapolation: no force is computed from it. `false` for a joint
    /// without a calibration or whose fitted range is unknown.
    pub out_of_range: Vec<bool>,
    /// How far the hand pose used is from a known one in time, s: 0 when
    /// the sample's time lies between two timed poses (or the simulator
    /// gives the pose), else the time from the nearest known pose; `None`
    /// before any pose is known (the identity is used).
    pub pose_age_s: Option<f64>,
    /// The pose was extrapolated past the newest known one (at most
    /// [`crate::estimation::timed_pose::MAX_EXTRAPOLATION_S`], then held).
    pub pose_extrapolated: bool,
    /// Sensors (indices into the sample's counts) whose count has not moved
    /// for [`STUCK_S`] while another sensor of their joint kept moving.
    pub stuck_sensors: Vec<usize>,
}

/// How long a sensor's count must stay unchanged, while another of its
/// joint's moves on at least half of those samples, for it to count as
/// stuck, s.
pub const STUCK_S: f64 = 0.05;

/// Per sensor of a finger: how long its count has not changed, and on how
/// many of those samples another sensor of its joint changed.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
struct StuckMeter {
    last: Option<[u16; 4]>,
    unchanged: [u32; 4],
    others_moved: [u32; 4],
}

impl StuckMeter {
    /// One sample's counts; `sensors` are the count indices of each joint.
    /// Returns the stuck sensors after it, given the samples `window`.
    fn push(&mut self, counts: &[u16; 4], sensors: &[Vec<usize>], window: u32) -> Vec<usize> {
        let Some(last) = self.last.replace(*counts) else {
            return Vec::new();
        };
        let moved: [bool; 4] = std::array::from_fn(|k| counts[k] != last[k]);
        let mut stuck = Vec::new();
        for joint in sensors {
            for &k in joint {
                if moved[k] {
                    self.unchanged[k] = 0;
                    self.others_moved[k] = 0;
                    continue;
                }
                self.unchanged[k] = self.unchanged[k].saturating_add(1);
                if joint.iter().any(|&o| o != k && moved[o]) {
                    self.others_moved[k] = self.others_moved[k].saturating_add(1);
                }
                if self.unchanged[k] >= window && 2 * self.others_moved[k] >= self.unchanged[k] {
                    stuck.push(k);
                }
            }
        }
        stuck.sort_unstable();
        stuck
    }
}

/// One estimate of one finger, at the sensor rate.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Estimate {
    /// Sample time on the hand's clock, anchored to the host clock, s.
    pub t: f64,
    /// Estimates of this finger since start, consecutive unless a sample
    /// was lost on the bus.
    pub seq: u64,
    pub finger: usize,
    /// SYNC counter of the sample.
    pub sync: u16,
    /// Calibrated deflection of every joint, rad (rotation vectors).
    pub joints: Vec<[f64; 3]>,
    /// Sensor voltages, V.
    pub volts: Vec<f64>,
    pub contact: ContactState,
    pub contact_point: Option<ContactPoint>,
    /// Force of the object on the finger, world, N.
    pub force: Option<[f64; 3]>,
    pub force_magnitude: Option<f64>,
    /// Unit direction (world) along which the force is not observable.
    pub unobservable: Option<[f64; 3]>,
    pub quality: Quality,
    /// How old the estimate's data are, s: from the sample's time to its
    /// arrival on the host; for a stale estimate (its finger's node is
    /// silent, `repeat`), or one served by `/v1/estimates/latest`, from
    /// the sample's time to then.
    pub age_s: f64,
    /// The hand pose used, for clients drawing the hand.
    #[serde(skip)]
    pub hand_pose: Isometry3<f64>,
    /// Raw ADC counts.
    #[serde(skip)]
    pub counts: [u16; 4],
    /// The last sample's values again (its `t`), marked stale because the
    /// finger's node has gone silent; not a new sample.
    #[serde(skip)]
    pub repeat: bool,
}

impl Estimate {
    /// This estimate as of host time `now` (s) with its finger's node
    /// silent: stale, aged, a repeat (same `seq`; see
    /// [`Pipeline::stale`] for the next estimate of a silent finger).
    pub fn gone_stale(&self, now: f64) -> Estimate {
        let mut e = self.clone();
        e.quality.stale = true;
        e.age_s = (now - e.t).max(0.0);
        e.repeat = true;
        e
    }
}

#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum PipelineError {
    #[error("detection: {0}")]
    Options(#[from] OptionsError),
    #[error("finger {finger} has {needed} sensors; a SENSORS frame carries 4")]
    TooManySensors { finger: usize, needed: usize },
    #[error("finger {finger} joint {joint} does not exist")]
    NoSuchJoint { finger: usize, joint: usize },
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct FingerPipe {
    /// Indices into the 4 counts of each joint's sensors.
    sensors: Vec<Vec<usize>>,
    calibrations: Vec<Option<Calibration>>,
    rest: Vec<Option<Vec<f64>>>,
    /// The calibration with the tare's rest voltages, as applied.
    effective: Vec<Option<Calibration>>,
    detector: ContactDetector,
    held: Option<HeldContact>,
    seq: u64,
    /// SYNC of the previous sample (a gap restarts the noise meters).
    last_sync: Option<u16>,
    /// `None` for a finger with more links than the localiser takes.
    live: Option<LiveLocalizer>,
    /// The contact state of the previous sample (held while the detection
    /// joint is out of its calibration's range).
    contact: bool,
    /// The tendon's deflection of each joint per newton of tension,
    /// `K⁻¹ m_j`, rad/N (empty: no tendon).
    tendon_per_newton: Vec<Vector3<f64>>,
    /// The expected tendon-driven deflection of each joint, rad, and the
    /// sample count it is as of.
    expected: Vec<Vector3<f64>>,
    expected_at: Option<i64>,
    /// This sample's tendon share of each joint (the expected deflection,
    /// zero for a joint without a calibration) and the contact's share of
    /// the deflections: buffers kept so a sample allocates nothing for them.
    tendon_now: Vec<Vector3<f64>>,
    load: Vec<Vector3<f64>>,
    /// Per joint, this sample: out of range or with a stuck sensor.
    suspect: Vec<bool>,
    /// White noise of each joint's deflection, measured.
    white: Vec<NoiseMeter>,
    stuck: StuckMeter,
    /// Each joint's calibration error (systematic), rad per axis.
    accuracy: Vec<Option<[f64; 3]>>,
}

/// A running estimate of white noise per axis from second differences of
/// consecutive samples: `σ² ≈ E[(θ_k − 2θ_{k−1} + θ_{k−2})²] / 6`,
/// exponentially averaged over about `NOISE_WINDOW` samples.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct NoiseMeter {
    last: [Option<Vector3<f64>>; 2],
    var: Vector3<f64>,
    count: usize,
}

/// Samples in the white-noise average (2 s at 1 kHz), and before it is used.
const NOISE_WINDOW: usize = 2000;
const NOISE_MIN_SAMPLES: usize = 50;

impl NoiseMeter {
    fn new() -> NoiseMeter {
        NoiseMeter {
            last: [None, None],
            var: Vector3::zeros(),
            count: 0,
        }
    }

    /// A sample (`None`: uncalibrated, or a gap before it). Once measured,
    /// a second difference beyond 5σ (a step: a touch, a release) is not
    /// noise and is left out.
    fn push(&mut self, theta: Option<Vector3<f64>>) {
        if let (Some(t), Some(a), Some(b)) = (theta, self.last[0], self.last[1]) {
            let d2 = (t - a * 2.0 + b).map(|x| x * x / 6.0);
            let step = self.count >= NOISE_MIN_SAMPLES
                && (0..3).any(|k| d2[k] > 25.0 * self.var[k].max(1e-18));
            if !step {
                self.count += 1;
                let k = 1.0 / (self.count.min(NOISE_WINDOW) as f64);
                self.var += (d2 - self.var) * k;
            }
        }
        self.last = [theta, self.last[0]];
    }

    /// σ per axis, rad, once enough samples are in.
    fn sigma(&self) -> Option<[f64; 3]> {
        (self.count >= NOISE_MIN_SAMPLES).then(|| self.var.map(f64::sqrt).into())
    }
}

#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
struct Clock {
    anchor_t: f64,
    anchor_sync: u64,
    last_sync: u16,
    unwrapped: u64,
    last_host: f64,
}

impl Clock {
    fn new(sync: u16, host: f64) -> Clock {
        Clock {
            anchor_t: host,
            anchor_sync: u64::from(sync),
            last_sync: sync,
            unwrapped: u64::from(sync),
            last_host: host,
        }
    }

    /// The sample's time, s, and its count on the unwrapped SYNC clock.
    fn time(&mut self, sync: u16, host: f64, rate: f64) -> (f64, i64) {
        if host - self.last_host > REANCHOR_AFTER || host < self.last_host - REANCHOR_AFTER {
            *self = Clock::new(sync, host);
        }
        // Fingers share the clock: a sample of an earlier SYNC than the
        // newest seen (another finger's frame came first) steps back.
        let d = i64::from(sync.wrapping_sub(self.last_sync) as i16);
        let at = self.unwrapped as i64 + d;
        if d > 0 {
            self.unwrapped = at as u64;
            self.last_sync = sync;
        }
        self.last_host = self.last_host.max(host);
        (
            self.anchor_t + (at - self.anchor_sync as i64) as f64 / rate,
            at,
        )
    }
}

/// The per-finger state of the live estimates.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Pipeline {
    model: HandModel,
    config: PipelineConfig,
    fingers: Vec<FingerPipe>,
    /// The hand's sample clock, one for all fingers (the SYNC is the
    /// hand's), so that samples of one SYNC carry one time.
    clock: Option<Clock>,
    tension: Tension,
}

/// The tendon tension as the actuator reports it: the last two reports,
/// each with the sample count it came at.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
struct Tension {
    last: Option<(i64, f64)>,
    before: Option<(i64, f64)>,
}

/// Reports further apart than this (samples) give no slope: one was lost.
const TENSION_SLOPE_SPAN: i64 = 50;

impl Tension {
    fn report(&mut self, at: i64, tension: f64) {
        match self.last {
            // A second report within one sample replaces the first.
            Some((t0, _)) if t0 == at => self.last = Some((at, tension)),
            // The clock was re-anchored: no slope across it.
            Some((t0, _)) if at < t0 => {
                self.before = None;
                self.last = Some((at, tension));
            }
            _ => {
                self.before = self.last;
                self.last = Some((at, tension));
            }
        }
    }

    /// The tension at sample count `at`: the last report, moved along the
    /// last two reports' slope for at most their spacing, within
    /// `[0, max]`.
    fn at(&self, at: i64, max: f64) -> f64 {
        let Some((t1, v1)) = self.last else {
            return 0.0;
        };
        let slope = match self.before {
            Some((t0, v0)) if t1 > t0 && t1 - t0 <= TENSION_SLOPE_SPAN => {
                let span = t1 - t0;
                (v1 - v0) / span as f64 * (at - t1).clamp(0, span) as f64
            }
            _ => 0.0,
        };
        (v1 + slope).clamp(0.0, max)
    }
}

impl Pipeline {
    pub fn new(model: HandModel, config: PipelineConfig) -> Result<Pipeline, PipelineError> {
        let fingers = model
            .fingers
            .iter()
            .enumerate()
            .map(|(i, f)| finger_pipe(i, f, &config))
            .collect::<Result<_, _>>()?;
        Ok(Pipeline {
            model,
            config,
            fingers,
            clock: None,
            tension: Tension::default(),
        })
    }

    /// An ACTUATOR_STATUS report: the tendon tension its current means
    /// (the model's `actuator.tension_per_amp`, at most `tension_max`), as
    /// of the newest sample.
    pub fn actuator_status(&mut self, status: &ActuatorStatus) {
        self.actuator_current(status.current_a());
    }

    /// The motor current of an ACTUATOR_STATUS report, A (what
    /// [`Pipeline::actuator_status`] takes from it).
    pub fn actuator_current(&mut self, amps: f64) {
        let tension = self.model.actuator.tension_from_current(amps);
        self.set_tension(tension);
    }

    /// The tendon tension as of the newest sample, N.
    pub fn set_tension(&mut self, tension: f64) {
        let at = self.clock.map_or(0, |c| c.unwrapped as i64);
        let tension = if tension.is_finite() {
            tension.max(0.0)
        } else {
            0.0
        };
        self.tension.report(at, tension);
    }

    pub fn model(&self) -> &HandModel {
        &self.model
    }

    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// Uses a joint's calibration and its measured error together (`None`:
    /// uncalibrated, no error known).
    pub fn set_joint_calibration(
        &mut self,
        finger: usize,
        joint: usize,
        calibration: Option<JointCalibration>,
    ) -> Result<(), PipelineError> {
        let (map, rms) = match calibration {
            Some(c) => (Some(c.map), c.rms),
            None => (None, None),
        };
        self.set_calibration(finger, joint, map)?;
        self.set_accuracy(finger, joint, rms)
    }

    /// Uses `calibration` for a joint (`None`: uncalibrated).
    pub fn set_calibration(
        &mut self,
        finger: usize,
        joint: usize,
        calibration: Option<Calibration>,
    ) -> Result<(), PipelineError> {
        let pipe = self
            .fingers
            .get_mut(finger)
            .filter(|f| joint < f.calibrations.len())
            .ok_or(PipelineError::NoSuchJoint { finger, joint })?;
        pipe.calibrations[joint] = calibration;
        pipe.refresh(joint);
        Ok(())
    }

    /// Rest voltages of a joint from a tare, used instead of the
    /// calibration's own (`None`: the calibration's).
    pub fn set_rest(
        &mut self,
        finger: usize,
        joint: usize,
        rest: Option<Vec<f64>>,
    ) -> Result<(), PipelineError> {
        let pipe = self
            .fingers
            .get_mut(finger)
            .filter(|f| joint < f.rest.len())
            .ok_or(PipelineError::NoSuchJoint { finger, joint })?;
        pipe.rest[joint] = rest;
        pipe.refresh(joint);
        Ok(())
    }

    /// The measured error of a joint's calibration, rad per axis (its RMS
    /// against the truth it was fitted to): the systematic part of the live
    /// localiser's noise. `None`: 0.3°.
    pub fn set_accuracy(
        &mut self,
        finger: usize,
        joint: usize,
        rms: Option<[f64; 3]>,
    ) -> Result<(), PipelineError> {
        let pipe = self
            .fingers
            .get_mut(finger)
            .filter(|f| joint < f.accuracy.len())
            .ok_or(PipelineError::NoSuchJoint { finger, joint })?;
        pipe.accuracy[joint] = rms.filter(|r| r.iter().all(|v| v.is_finite() && *v >= 0.0));
        Ok(())
    }

    /// The live localiser's noise model of a finger's joints as it stands.
    pub fn noise(&self, finger: usize) -> Option<Vec<JointNoise>> {
        self.fingers.get(finger).map(FingerPipe::noise)
    }

    /// A finger's live localiser as of its latest sample (`None` for a
    /// finger the localiser cannot handle), to inspect every hypothesis.
    pub fn live_localizer(&self, finger: usize) -> Option<&LiveLocalizer> {
        self.fingers.get(finger).and_then(|f| f.live.as_ref())
    }

    /// Holds a localised contact point until the contact ends.
    pub fn hold_contact(&mut self, finger: usize, held: Option<HeldContact>) {
        if let Some(f) = self.fingers.get_mut(finger) {
            f.held = held;
        }
    }

    /// The next estimate of a finger whose node is silent, at host time
    /// `now` (s): the values of `last` (its newest estimate) again, stale,
    /// aged, with the next `seq`, so that the finger's estimates go on at
    /// the sensor rate and say they are stale.
    pub fn stale(&mut self, last: &Estimate, now: f64) -> Estimate {
        let mut e = last.gone_stale(now);
        if let Some(pipe) = self.fingers.get_mut(last.finger) {
            pipe.seq += 1;
            e.seq = pipe.seq;
        }
        e
    }

    /// Whether a joint has a calibration.
    pub fn is_calibrated(&self, finger: usize, joint: usize) -> bool {
        self.fingers
            .get(finger)
            .and_then(|f| f.calibrations.get(joint))
            .is_some_and(Option::is_some)
    }

    /// One sample of one finger, with the hand pose at its time and whether
    /// the finger's node is stale. `None` for a finger the model lacks.
    pub fn process(
        &mut self,
        sample: &Sample,
        hand_pose: &Isometry3<f64>,
        stale: bool,
    ) -> Option<Estimate> {
        self.process_at(sample, |_| Some(PoseAt::exact(*hand_pose)), stale)
    }

    /// [`Pipeline::process`] with the hand pose asked for at the sample's
    /// time (`pose_at(t)`, e.g. [`PoseHistory::at`]); `None` from it means
    /// no pose is known (the identity is used, `quality.pose_age_s` null).
    ///
    /// [`PoseHistory::at`]: crate::estimation::timed_pose::PoseHistory::at
    pub fn process_at(
        &mut self,
        sample: &Sample,
        pose_at: impl FnOnce(f64) -> Option<PoseAt>,
        stale: bool,
    ) -> Option<Estimate> {
        let fi = usize::from(sample.finger);
        let finger = self.model.fingers.get(fi)?;
        let pipe = self.fingers.get_mut(fi)?;
        let rate = self.config.rate_hz;
        let (t, at) = match &mut self.clock {
            Some(c) => c.time(sample.sync, sample.t, rate),
            None => {
                self.clock = Some(Clock::new(sample.sync, sample.t));
                (sample.t, i64::from(sample.sync))
            }
        };
        let tension = self.tension.at(at, self.model.actuator.tension_max);
        pipe.expect(finger, at, tension, rate);
        let volts: Vec<f64> = sample
            .counts
            .iter()
            .map(|&c| counts_to_volts(c, self.config.supply_v))
            .collect();
        let window = (STUCK_S * rate).round().max(2.0) as u32;
        let stuck_sensors = pipe.stuck.push(&sample.counts, &pipe.sensors, window);
        let pose = pose_at(t);
        let hand_pose = pose.map_or_else(Isometry3::identity, |p| p.pose);
        let mut quality = Quality {
            stale,
            out_of_range: vec![false; finger.links.len()],
            pose_age_s: pose.map(|p| p.age_s),
            pose_extrapolated: pose.is_some_and(|p| p.extrapolated),
            stuck_sensors,
            ..Quality::default()
        };
        let gap = pipe
            .last_sync
            .is_some_and(|s| sample.sync != s.wrapping_add(1));
        pipe.last_sync = Some(sample.sync);
        let mut joints = Vec::with_capacity(finger.links.len());
        for (j, idx) in pipe.sensors.iter().enumerate() {
            let v: Vec<f64> = idx.iter().map(|&k| volts[k]).collect();
            let cal = pipe.effective[j].as_ref();
            let theta = cal.and_then(|c| c.apply(&v).ok());
            if theta.is_none() {
                quality.calibration_missing = true;
                // A joint without a calibration reads zero, not the
                // finger: no tendon share to take out of it.
                if let Some(e) = pipe.tendon_now.get_mut(j) {
                    *e = Vector3::zeros();
                }
            }
            quality.out_of_range[j] =
                theta.is_some() && cal.and_then(|c| c.in_range(&v)) == Some(false);
            if gap {
                pipe.white[j].push(None);
            }
            pipe.white[j].push(theta.map(Vector3::from));
            joints.push(Vector3::from(theta.unwrap_or([0.0; 3])));
        }
        let head = Estimate {
            t,
            seq: 0,
            finger: fi,
            sync: sample.sync,
            joints: Vec::new(),
            volts,
            contact: ContactState::None,
            contact_point: None,
            force: None,
            force_magnitude: None,
            unobservable: None,
            quality,
            // The sample's time is the hand's clock anchored to the host's
            // at the first sample; a sample that arrives early of that
            // anchor is not younger than new.
            age_s: (sample.t - t).max(0.0),
            hand_pose,
            counts: sample.counts,
            repeat: false,
        };
        Some(conclude(finger, pipe, &joints, head))
    }

    /// [`Pipeline::process`] from calibrated deflections (tests of what
    /// follows the calibration), with the sample count `sync`.
    #[cfg(test)]
    pub(crate) fn process_deflections(
        &mut self,
        finger: usize,
        sync: u16,
        joints: &[Vector3<f64>],
        hand_pose: &Isometry3<f64>,
    ) -> Option<Estimate> {
        let f = self.model.fingers.get(finger)?;
        let pipe = self.fingers.get_mut(finger)?;
        for (m, th) in pipe.white.iter_mut().zip(joints) {
            m.push(Some(*th));
        }
        let rate = self.config.rate_hz;
        let (_, at) = self
            .clock
            .get_or_insert_with(|| Clock::new(sync, 0.0))
            .time(sync, 0.0, rate);
        let tension = self.tension.at(at, self.model.actuator.tension_max);
        pipe.expect(f, at, tension, rate);
        let head = Estimate {
            t: f64::from(sync) * 1e-3,
            seq: 0,
            finger,
            sync,
            joints: Vec::new(),
            volts: Vec::new(),
            contact: ContactState::None,
            contact_point: None,
            force: None,
            force_magnitude: None,
            unobservable: None,
            quality: Quality::default(),
            age_s: 0.0,
            hand_pose: *hand_pose,
            counts: [0; 4],
            repeat: false,
        };
        Some(conclude(f, pipe, joints, head))
    }
}

/// Contact detection, the live localiser, the contact point and the force:
/// `head` with the sample's time, voltages and quality filled in; `joints`
/// as measured, `pipe.tendon_now` the expected tendon-driven share of them.
fn conclude(
    finger: &Finger,
    pipe: &mut FingerPipe,
    joints: &[Vector3<f64>],
    mut estimate: Estimate,
) -> Estimate {
    contact_share(joints, &pipe.tendon_now, &mut pipe.load);
    // Joints whose deflection cannot be trusted: out of their calibration's
    // range, or with a stuck sensor.
    pipe.suspect.clear();
    let stuck = &estimate.quality.stuck_sensors;
    pipe.suspect.extend((0..joints.len()).map(|j| {
        estimate.quality.out_of_range.get(j) == Some(&true)
            || (!stuck.is_empty()
                && pipe
                    .sensors
                    .get(j)
                    .is_some_and(|idx| idx.iter().any(|k| stuck.contains(k))))
    }));
    let watched = pipe.detector.options().joint;
    let contact = if pipe.suspect.get(watched) == Some(&true) {
        pipe.contact
    } else {
        pipe.detector
            .push(&pipe.load)
            .map(|o| o.contact)
            .unwrap_or(false)
    };
    pipe.contact = contact;
    if !contact {
        pipe.held = None;
        if let Some(live) = &mut pipe.live {
            if live.readings() > 0 {
                live.reset();
            }
        }
    }
    pipe.seq += 1;
    estimate.seq = pipe.seq;
    estimate.joints = joints.iter().map(to_array).collect();
    estimate.contact = if contact {
        ContactState::Contact
    } else {
        ContactState::None
    };
    if contact {
        let noise = pipe.noise();
        // A reading with a joint missing or outside its calibration's range
        // would put a wrong constraint into the localiser.
        let live = if estimate.quality.calibration_missing || pipe.suspect.iter().any(|&o| o) {
            None
        } else {
            let reading = Reading {
                hand: estimate.hand_pose,
                joints: joints.to_vec(),
                tendon: pipe.tendon_now.clone(),
            };
            pipe.live
                .as_mut()
                .map(|l| l.update(finger, &reading, &noise))
        };
        let known = Known {
            held: pipe.held.as_ref(),
            live: live.as_ref(),
            noise: &noise,
        };
        let hand = estimate.hand_pose;
        contact_and_force(
            finger,
            &hand,
            joints,
            &pipe.load,
            &pipe.suspect,
            &known,
            &mut estimate,
        );
    }
    estimate
}

/// Which of a SENSORS frame's counts belong to each joint: the model's
/// sensor groups, in order.
pub fn sensor_indices(f: &Finger) -> Vec<Vec<usize>> {
    let mut sensors = vec![Vec::new(); f.links.len()];
    let mut next = 0usize;
    for g in &f.sensors {
        for _ in 0..g.count {
            if let Some(s) = sensors.get_mut(g.joint) {
                s.push(next);
            }
            next += 1;
        }
    }
    sensors
}

fn finger_pipe(i: usize, f: &Finger, config: &PipelineConfig) -> Result<FingerPipe, PipelineError> {
    let n = f.links.len();
    let sensors = sensor_indices(f);
    let next: usize = sensors.iter().map(Vec::len).sum();
    if next > 4 {
        return Err(PipelineError::TooManySensors {
            finger: i,
            needed: next,
        });
    }
    let detection = TraceOptions {
        joint: config.detection.joint.min(n - 1),
        ..config.detection
    };
    let live = LiveOptions {
        forgetting: LiveOptions::forgetting_for(config.live_memory_s, config.rate_hz),
        ..config.live
    };
    Ok(FingerPipe {
        sensors,
        calibrations: vec![None; n],
        rest: vec![None; n],
        effective: vec![None; n],
        detector: ContactDetector::new(n, &detection)?,
        held: None,
        seq: 0,
        live: LiveLocalizer::new(f, None, live).ok(),
        contact: false,
        stuck: StuckMeter::default(),
        tendon_per_newton: tendon_per_newton(f),
        expected: Vec::new(),
        expected_at: None,
        tendon_now: Vec::with_capacity(n),
        load: Vec::with_capacity(n),
        suspect: Vec::with_capacity(n),
        white: vec![NoiseMeter::new(); n],
        accuracy: vec![None; n],
        last_sync: None,
    })
}

/// `K_j⁻¹ m_j` per joint, rad/N (empty without a tendon, or with a joint
/// whose stiffness cannot be inverted).
fn tendon_per_newton(f: &Finger) -> Vec<Vector3<f64>> {
    let Some(t) = &f.tendon else {
        return Vec::new();
    };
    f.links
        .iter()
        .zip(&t.moment_arms)
        .map(|(l, m)| {
            l.joint
                .stiffness_matrix()
                .try_inverse()
                .map(|k| k * Vector3::from(*m))
        })
        .collect::<Option<Vec<_>>>()
        .unwrap_or_default()
}

impl FingerPipe {
    /// Advances the expected tendon-driven deflection (`expected`; empty
    /// without a tendon) to sample count `at` under `tension` (N), with the
    /// finger's `tendon.lag_s` at `rate` samples per second, and starts this
    /// sample's tendon share (`tendon_now`) from it. A sample of a count not
    /// after the last one leaves it; a gap of n samples is one implicit-Euler
    /// step of n periods.
    fn expect(&mut self, finger: &Finger, at: i64, tension: f64, rate: f64) {
        if !self.tendon_per_newton.is_empty() {
            let lag_samples = finger.tendon.as_ref().map_or(0.0, |t| t.lag_s) * rate;
            let target = self.tendon_per_newton.iter().map(|c| c * tension);
            let step = self
                .expected_at
                .filter(|_| !self.expected.is_empty())
                .map(|last| at - last);
            match step {
                Some(0) => {}
                Some(n) if n > 0 => {
                    let beta = lag_samples.max(0.0) / n as f64;
                    for (e, g) in self.expected.iter_mut().zip(target) {
                        *e = (g + *e * beta) / (1.0 + beta);
                    }
                    self.expected_at = Some(at);
                }
                // The first sample, or the clock was re-anchored: the
                // finger taken to be at rest under the tension it reports.
                _ => {
                    self.expected = target.collect();
                    self.expected_at = Some(at);
                }
            }
        }
        self.tendon_now.clear();
        self.tendon_now.extend_from_slice(&self.expected);
    }

    /// The noise model of every joint: measured white noise (0.3° until
    /// measured), the calibration's error (0.3° when unknown) and, for a
    /// calibrated joint, the combination along that error in which the
    /// calibration's error may follow the motion. With fewer sensors than
    /// axes that is the blind combination; with three sensors a cubic's
    /// misfit still changes with the deflection (through the daemon, a
    /// base joint with three sensors pressed and rocked had 0–3 % of the
    /// live point's errors within 2σ without the term, 100 % with it).
    fn noise(&self) -> Vec<JointNoise> {
        self.white
            .iter()
            .zip(&self.accuracy)
            .zip(&self.effective)
            .map(|((w, a), c)| {
                let systematic = a.unwrap_or([ANGLE_NOISE; 3]);
                let blind = match c {
                    Some(_) => JointNoise::blind_from_error(&systematic),
                    _ => [0.0; 3],
                };
                JointNoise {
                    white: w.sigma().unwrap_or([ANGLE_NOISE; 3]),
                    systematic,
                    blind,
                }
            })
            .collect()
    }

    /// Rebuilds the applied calibration of `joint` from its calibration and
    /// tare (a tare with the wrong number of voltages is ignored).
    fn refresh(&mut self, joint: usize) {
        self.effective[joint] =
            self.calibrations[joint]
                .as_ref()
                .map(|c| match &self.rest[joint] {
                    Some(rest) if rest.len() == c.rest().len() => {
                        c.with_rest(rest.clone()).unwrap_or_else(|_| c.clone())
                    }
                    _ => c.clone(),
                });
    }
}

/// What is known of the contact besides this sample.
struct Known<'a> {
    held: Option<&'a HeldContact>,
    live: Option<&'a LiveStatus>,
    noise: &'a [JointNoise],
}

/// 3.7σ: the 99th percentile of the angle residual of a single contact
/// (χ with 3–4 degrees of freedom) in units of the deflection noise.
const RESIDUAL_SIGMAS: f64 = DEFAULT_ANGLE_TOLERANCE / ANGLE_NOISE;

/// The contact point (held, else live, else the tip), the force at it and
/// the single-contact verdict, unless a joint the force needs is out of its
/// calibration's range (then neither).
///
/// `joints` are the measured deflections (the kinematics), `load` the
/// contact's share of them (the force).
fn contact_and_force(
    finger: &Finger,
    hand: &Isometry3<f64>,
    joints: &[Vector3<f64>],
    load: &[Vector3<f64>],
    suspect: &[bool],
    known: &Known,
    out: &mut Estimate,
) {
    let (held, live) = (known.held, known.live);
    let Ok(pose) = forward(finger, hand, joints) else {
        return;
    };
    let last = finger.links.len() - 1;
    let readings = live.map_or(0, |l| l.readings);
    // A localize job's point, asked for and measured at several
    // configurations, is kept while its contact lasts; else the live
    // localiser's once its readings determine the point; else the tip.
    let (link, world, face, source, uncertainty) = match (held, live.and_then(|l| l.best)) {
        (Some(h), _) if h.link < finger.links.len() => (
            h.link,
            pose.to_world(h.link, &h.point_link),
            h.face.clone(),
            ContactSource::Job,
            h.uncertainty,
        ),
        (_, Some(fix)) => (
            fix.face.link,
            fix.point,
            Some(fix.face.face.as_str().to_string()),
            ContactSource::Live,
            Some(fix.uncertainty),
        ),
        _ => {
            let Some(tip) = finger.links[last].tip else {
                return;
            };
            let tip = pose.to_world(last, &Vector3::from(tip));
            let face = Some(finger.links[last].pad.as_str().to_string());
            (last, tip, face, ContactSource::Tip, None)
        }
    };
    out.contact_point = Some(ContactPoint {
        link: finger.links[link].name.clone(),
        face,
        source,
        point_link: to_array(&pose.to_link(link, &world)),
        point_world: to_array(&world),
        uncertainty_m: uncertainty,
        readings,
    });
    // The force at a point on `link` rests on the deflections of joints
    // 0..=link; an extrapolated one would give any number, and so would
    // any verdict on it.
    if suspect.iter().take(link + 1).any(|&o| o) {
        return;
    }
    let fit = estimate_force(finger, &pose, load, link, &world).ok();
    if let Some(f) = &fit {
        out.force = Some(to_array(&f.force));
        out.force_magnitude = Some(f.force.norm());
        out.unobservable = f.unobservable.as_ref().map(to_array);
    }
    out.quality.single_contact_consistent = Some(match live {
        Some(l) if l.best.is_some() => true,
        // Determined face hypotheses, none consistent: no single contact.
        Some(l) if l.determined > 0 => false,
        // Not determined yet: the point in use, tested on this sample
        // against the RMS deflection noise.
        _ => fit.is_some_and(|f| f.angle_residual <= RESIDUAL_SIGMAS * rms_noise(known.noise)),
    });
}

/// The RMS over joints and axes of the total (white and systematic)
/// deflection noise, rad.
fn rms_noise(noise: &[JointNoise]) -> f64 {
    let (sum, n) = noise.iter().fold((0.0, 0.0), |(s, n), j| {
        let v: f64 = (0..3)
            .map(|k| j.white[k].powi(2) + j.systematic[k].powi(2))
            .sum();
        (s + v, n + 3.0)
    });
    if n > 0.0 {
        (sum / n).sqrt()
    } else {
        ANGLE_NOISE
    }
}
