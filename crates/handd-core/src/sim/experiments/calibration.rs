//! The paper's calibration experiment (§2.2) in the simulator.
//!
//! The hand hangs in free air; a string on finger 0's tip gives one sharp
//! pull, then perturbs the tip in all three axes for several seconds, while
//! the tracker on the link reports its orientation at 100 Hz on its own
//! clock. The eq. 1–2 fit (paper features, automatic clock sync) is then
//! judged twice: against the tracker (what the paper could measure) and
//! against the simulator's true deflections.

use nalgebra::Vector3;
use serde::Serialize;

use super::ExperimentError;
use crate::estimation::calibration::{
    AxisError, Calibration, CalibrationInput, FeatureSpec, SyncMode, TruthSample, VoltageSample,
    calibrate, evaluate,
};
use crate::estimation::model::HandModel;
use crate::sim::excitation::Excitation;
use crate::sim::hand::{SimConfig, SimHand};
use crate::sim::scene::Scene;

/// What the paper reports (§2.2), degrees: mean and max error, and range.
pub const PAPER_MEAN_DEG: [f64; 3] = [0.29, 0.45, 0.13];
pub const PAPER_MAX_DEG: [f64; 3] = [1.75, 4.2, 0.8];
pub const PAPER_RANGE_DEG: [f64; 3] = [20.0, 40.0, 7.0];

/// A recorded calibration capture.
#[derive(Debug, Clone)]
pub struct Capture {
    pub samples: Vec<VoltageSample>,
    pub truth: Vec<TruthSample>,
    /// The true deflection at every sample (simulator truth).
    pub true_theta: Vec<[f64; 3]>,
    /// The tracker's true clock lag, s.
    pub true_offset: f64,
}

/// Records `duration` s of the calibration excitation of `joint` of finger 0
/// of `model`.
pub fn capture(
    config: &SimConfig,
    model: &HandModel,
    joint: usize,
    duration: f64,
) -> Result<Capture, ExperimentError> {
    capture_biased(config, model, joint, duration, PULL_BIAS)
}

/// The bias of the default capture: 0.1 N toward the pad (flexion), N.
pub const PULL_BIAS: Vector3<f64> = Vector3::new(0.0, 0.0, -0.1);

/// As [`capture`], the random forces about `bias` (world, N) instead of
/// [`PULL_BIAS`]: a bias away from the pad (+z) covers the extension that
/// presses on the pads cause.
pub fn capture_biased(
    config: &SimConfig,
    model: &HandModel,
    joint: usize,
    duration: f64,
    bias: Vector3<f64>,
) -> Result<Capture, ExperimentError> {
    super::two_link_finger(model)?;
    if joint > 1 {
        return Err(ExperimentError::Estimation(format!(
            "joint {joint}: the finger has joints 0 and 1"
        )));
    }
    let model = model.clone();
    let scene = Scene {
        objects: Vec::new(),
        ..Scene::default_scene()
    };
    let config = SimConfig {
        tracked: (0, joint),
        ..config.clone()
    };
    let mut sim = SimHand::new(model, scene, config.clone());
    // A sync pull of 0.3 N toward the pad (−z of finger 0), then lateral,
    // flexing and axial wobble of ±0.08–0.15 N about `bias`.
    let e = Excitation::calibration(
        config.seed,
        Vector3::new(0.0, 0.0, -0.3),
        [0.08, 0.15, 0.08],
        duration,
    )
    .with_bias(bias);
    sim.set_excitation(0, Some(e));
    let per_joint: Vec<usize> = sim.model().fingers[0].links.iter().map(|_| 2).collect();
    let first: usize = per_joint[..joint].iter().sum();
    let n = (duration * config.rate_hz).round() as usize;
    let mut cap = Capture {
        samples: Vec::with_capacity(n),
        truth: Vec::new(),
        true_theta: Vec::with_capacity(n),
        true_offset: config.tracker.clock_offset,
    };
    for _ in 0..n {
        let s = sim.step()?;
        if let Some(counts) = &s.counts[0] {
            let v = counts[first..first + 2]
                .iter()
                .map(|&c| config.hall.to_volts(c))
                .collect();
            cap.samples.push(VoltageSample { t: s.t, v });
            cap.true_theta.push(s.sim_truth.fingers[0].joints[joint]);
        }
        if let Some(r) = s.tracker {
            cap.truth.push(TruthSample {
                t: r.t,
                angles: r.angles,
            });
        }
    }
    Ok(cap)
}

/// The experiment's result, degrees beside radians where it helps.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationExperiment {
    pub joint: usize,
    pub duration_s: f64,
    pub hall_noise_v_rms: f64,
    pub tracker_noise_rad_rms: f64,
    pub true_time_offset_s: f64,
    pub found_time_offset_s: f64,
    /// Errors against the tracker (as the paper measured).
    pub vs_tracker: [AxisError; 3],
    /// Errors against the simulator's true deflections.
    pub vs_truth: [AxisError; 3],
    pub paper_mean_deg: [f64; 3],
    pub paper_max_deg: [f64; 3],
    pub paper_range_deg: [f64; 3],
    pub condition_number: f64,
    #[serde(skip)]
    pub calibration: Calibration,
}

/// Captures, fits with automatic sync, and evaluates.
pub fn run(
    config: &SimConfig,
    model: &HandModel,
    joint: usize,
    duration: f64,
) -> Result<CalibrationExperiment, ExperimentError> {
    run_with_offset(config, model, joint, duration, None)
}

/// As [`run`]; with `known_offset` the tracker clock offset found in an
/// earlier capture with the same tracker is applied instead of searching
/// for it (a stiff distal joint moves too little for its own sync pulse).
pub fn run_with_offset(
    config: &SimConfig,
    model: &HandModel,
    joint: usize,
    duration: f64,
    known_offset: Option<f64>,
) -> Result<CalibrationExperiment, ExperimentError> {
    run_biased(config, model, joint, duration, known_offset, PULL_BIAS)
}

/// As [`run_with_offset`], captured with [`capture_biased`].
pub fn run_biased(
    config: &SimConfig,
    model: &HandModel,
    joint: usize,
    duration: f64,
    known_offset: Option<f64>,
    bias: Vector3<f64>,
) -> Result<CalibrationExperiment, ExperimentError> {
    let mut cap = capture_biased(config, model, joint, duration, bias)?;
    let sync = match known_offset {
        Some(dt) => {
            for t in &mut cap.truth {
                t.t += dt;
            }
            SyncMode::None
        }
        None => SyncMode::Auto,
    };
    let input = CalibrationInput {
        features: FeatureSpec::Paper,
        sync,
        ..CalibrationInput::new(cap.samples.clone(), cap.truth.clone())
    };
    let out = calibrate(&input)?;
    let volts: Vec<f64> = cap
        .samples
        .iter()
        .flat_map(|s| s.v.iter().copied())
        .collect();
    let vs_truth = evaluate(&out.calibration, &volts, &cap.true_theta)?;
    Ok(CalibrationExperiment {
        joint,
        duration_s: duration,
        hall_noise_v_rms: config.hall.noise_rms,
        tracker_noise_rad_rms: config.tracker.noise_rms,
        true_time_offset_s: cap.true_offset,
        found_time_offset_s: out.report.time_offset_s + known_offset.unwrap_or(0.0),
        vs_tracker: out.report.per_axis,
        vs_truth,
        paper_mean_deg: PAPER_MEAN_DEG,
        paper_max_deg: PAPER_MAX_DEG,
        paper_range_deg: PAPER_RANGE_DEG,
        condition_number: out.report.condition_number,
        calibration: out.calibration,
    })
}
