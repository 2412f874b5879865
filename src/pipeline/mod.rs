//! The live pipeline: one sensor sample in, one estimate out, at the sensor
//! rate.
//!
//! ADC counts → volts → calibrated joint deflections (the active
//! calibration of each joint, with the newest tare's rest voltages) →
//! contact detection (the paper's running average and thresholds on the
//! base joint) → contact point → force (paper §5). The contact point is the
//! finger's tip while nothing better is known (the tracing assumption), or
//! the point a localise job found, held in its link's frame for as long as
//! the contact persists.
//!
//! A joint whose sensor voltages lie outside what its calibration was
//! fitted on is flagged in `quality.out_of_range`: its deflection is an
//! extrapolation of the fit, so no force is computed from it.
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
use crate::estimation::model::{Finger, HandModel};
use crate::estimation::surface::{ContactDetector, OptionsError, TraceOptions};
use crate::hand::device::Sample;
use crate::hand::protocol::{ADC_SUPPLY_V, counts_to_volts};

#[cfg(test)]
mod tests;

/// Host-clock gap after which the sample clock is re-anchored (the 16-bit
/// SYNC counter wraps every 65.5 s at 1 kHz), s.
const REANCHOR_AFTER: f64 = 30.0;

/// Tunables of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineConfig {
    /// Contact detection on the base joint (window, thresholds).
    pub detection: TraceOptions,
    /// Sensor samples per second per finger, Hz.
    pub rate_hz: f64,
    /// ADC reference, V.
    pub supply_v: f64,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            detection: TraceOptions::default(),
            rate_hz: 1000.0,
            supply_v: ADC_SUPPLY_V,
        }
    }
}

/// A contact point known on a link (from a localise job), in the link's
/// frame, m.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldContact {
    pub link: usize,
    pub point_link: Vector3<f64>,
    pub face: Option<String>,
}

/// Where the estimate's contact point comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactSource {
    /// The finger's tip (the tracing assumption).
    Tip,
    /// The point a localise job found.
    Localized,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactPoint {
    /// Link name.
    pub link: String,
    /// Face name (`"-z"`), when known.
    pub face: Option<String>,
    pub source: ContactSource,
    pub point_link: [f64; 3],
    pub point_world: [f64; 3],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactState {
    None,
    Contact,
}

#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct Quality {
    /// Some joint has no active calibration (its deflection is reported as
    /// zero).
    pub calibration_missing: bool,
    /// The finger's sensor node is stale.
    pub stale: bool,
    /// The estimate assumes a single contact on the finger (always true of
    /// this method, paper §5; reported so clients can say so).
    pub single_contact_assumed: bool,
    /// Per joint: the sample's sensor voltages lie outside what the joint's
    /// calibration was fitted on (with a margin, see
    /// `estimation::calibration::range`). Such a joint's deflection is an
    /// extrapolation: no force is computed from it. `false` for a joint
    /// without a calibration or whose fitted range is unknown.
    pub out_of_range: Vec<bool>,
}

/// One estimate of one finger, at the sensor rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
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

#[derive(Debug, Clone)]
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
}

#[derive(Debug, Clone, Copy)]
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

    fn time(&mut self, sync: u16, host: f64, rate: f64) -> f64 {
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
        self.anchor_t + (at - self.anchor_sync as i64) as f64 / rate
    }
}

/// The per-finger state of the live estimates.
#[derive(Debug, Clone)]
pub struct Pipeline {
    model: HandModel,
    config: PipelineConfig,
    fingers: Vec<FingerPipe>,
    /// The hand's sample clock, one for all fingers (the SYNC is the
    /// hand's), so that samples of one SYNC carry one time.
    clock: Option<Clock>,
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
        })
    }

    pub fn model(&self) -> &HandModel {
        &self.model
    }

    pub fn config(&self) -> &PipelineConfig {
        &self.config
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
        let fi = usize::from(sample.finger);
        let finger = self.model.fingers.get(fi)?;
        let pipe = self.fingers.get_mut(fi)?;
        let rate = self.config.rate_hz;
        let t = match &mut self.clock {
            Some(c) => c.time(sample.sync, sample.t, rate),
            None => {
                self.clock = Some(Clock::new(sample.sync, sample.t));
                sample.t
            }
        };
        let volts: Vec<f64> = sample
            .counts
            .iter()
            .map(|&c| counts_to_volts(c, self.config.supply_v))
            .collect();
        let mut quality = Quality {
            stale,
            single_contact_assumed: true,
            out_of_range: vec![false; finger.links.len()],
            ..Quality::default()
        };
        let mut joints = Vec::with_capacity(finger.links.len());
        for (j, idx) in pipe.sensors.iter().enumerate() {
            let v: Vec<f64> = idx.iter().map(|&k| volts[k]).collect();
            let cal = pipe.effective[j].as_ref();
            let theta = cal.and_then(|c| c.apply(&v).ok());
            if theta.is_none() {
                quality.calibration_missing = true;
            }
            quality.out_of_range[j] =
                theta.is_some() && cal.and_then(|c| c.in_range(&v)) == Some(false);
            joints.push(Vector3::from(theta.unwrap_or([0.0; 3])));
        }
        let contact = pipe
            .detector
            .push(&joints)
            .map(|o| o.contact)
            .unwrap_or(false);
        if !contact {
            pipe.held = None;
        }
        pipe.seq += 1;
        let mut estimate = Estimate {
            t,
            seq: pipe.seq,
            finger: fi,
            sync: sample.sync,
            joints: joints.iter().map(to_array).collect(),
            volts,
            contact: if contact {
                ContactState::Contact
            } else {
                ContactState::None
            },
            contact_point: None,
            force: None,
            force_magnitude: None,
            unobservable: None,
            quality,
            // The sample's time is the hand's clock anchored to the host's
            // at the first sample; a sample that arrives early of that
            // anchor is not younger than new.
            age_s: (sample.t - t).max(0.0),
            hand_pose: *hand_pose,
            counts: sample.counts,
            repeat: false,
        };
        if contact {
            contact_and_force(
                finger,
                hand_pose,
                &joints,
                pipe.held.as_ref(),
                &mut estimate,
            );
        }
        Some(estimate)
    }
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
    Ok(FingerPipe {
        sensors,
        calibrations: vec![None; n],
        rest: vec![None; n],
        effective: vec![None; n],
        detector: ContactDetector::new(n, &detection)?,
        held: None,
        seq: 0,
    })
}

impl FingerPipe {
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

/// The contact point (held, else the tip) and the force at it, unless a
/// joint the force needs is out of its calibration's range.
fn contact_and_force(
    finger: &Finger,
    hand: &Isometry3<f64>,
    joints: &[Vector3<f64>],
    held: Option<&HeldContact>,
    out: &mut Estimate,
) {
    let Ok(pose) = forward(finger, hand, joints) else {
        return;
    };
    let last = finger.links.len() - 1;
    let (link, point_link, face, source) = match held {
        Some(h) if h.link < finger.links.len() => (
            h.link,
            h.point_link,
            h.face.clone(),
            ContactSource::Localized,
        ),
        _ => {
            let Some(tip) = finger.links[last].tip else {
                return;
            };
            let tip = Vector3::from(tip);
            let face = Some(finger.links[last].pad.as_str().to_string());
            (last, tip, face, ContactSource::Tip)
        }
    };
    let world = pose.to_world(link, &point_link);
    out.contact_point = Some(ContactPoint {
        link: finger.links[link].name.clone(),
        face,
        source,
        point_link: to_array(&point_link),
        point_world: to_array(&world),
    });
    // The force at a point on `link` rests on the deflections of joints
    // 0..=link; an extrapolated one would give any number.
    if out.quality.out_of_range.iter().take(link + 1).any(|&o| o) {
        return;
    }
    if let Ok(f) = estimate_force(finger, &pose, joints, link, &world) {
        out.force = Some(to_array(&f.force));
        out.force_magnitude = Some(f.force.norm());
        out.unobservable = f.unobservable.as_ref().map(to_array);
    }
}
