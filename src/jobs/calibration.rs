//! The calibration job (paper §2.2): perturb one joint while recording its
//! hall voltages and the tracker's truth, synchronise the two clocks, fit
//! eq. 1–2, and store the calibration with its accuracy report.
//!
//! In simulation the simulated string pulls the fingertip (one sharp pull
//! for the clock sync, then random pulls) and the simulated tracker rides on
//! the link. With real hardware the job records the voltages for
//! `duration_s` while the operator perturbs the finger, then waits for the
//! tracker recording to be posted to `POST /v1/jobs/{id}/truth`.
//!
//! The distal joint is stiff: its own sync pull moves it too little to find
//! the clock offset, so when the base joint of the same finger was
//! calibrated earlier in this run, its offset is reused (same tracker, same
//! clocks) instead of searched for.

use std::time::Duration;

use serde::Deserialize;
use serde_json::json;

use super::{Ctx, Done, Refusal, Stop, check_finger};
use crate::compute;
use crate::daemon::link::{Command, unix_now};
use crate::estimation::calibration::{
    CalibrationInput, FeatureSpec, SyncMode, TruthSample, VoltageSample,
};
use crate::estimation::model::HandModel;
use crate::pipeline::sensor_indices;
use crate::store::{CalibrationSource, NewCalibration};

/// How long a hardware calibration job waits for its tracker data.
const TRUTH_TIMEOUT: Duration = Duration::from_secs(600);

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub finger: usize,
    pub joint: usize,
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    #[serde(default = "default_features")]
    pub features: FeatureSpec,
    /// Make it the joint's active calibration when done.
    #[serde(default)]
    pub activate: bool,
    pub lease_s: Option<f64>,
}

fn default_duration() -> f64 {
    10.0
}

/// The features of a calibration job when the request names none.
pub fn default_features() -> FeatureSpec {
    FeatureSpec::Paper
}

impl Params {
    pub fn validate(&self, model: &HandModel) -> Result<(), Refusal> {
        check_finger(model, self.finger)?;
        let links = model.fingers[self.finger].links.len();
        if self.joint >= links {
            return Err(Refusal::invalid(format!(
                "joint {} does not exist (finger {} has {links} joints)",
                self.joint, self.finger
            )));
        }
        if !(self.duration_s.is_finite() && (3.0..=120.0).contains(&self.duration_s)) {
            return Err(Refusal::invalid(
                "duration_s must be between 3 and 120 s (the sync pull comes at 0.5 s)",
            ));
        }
        self.features
            .resolve()
            .map_err(|e| Refusal::invalid(format!("features: {e}")))?;
        Ok(())
    }
}

pub async fn run(ctx: &mut Ctx, p: Params) -> Result<Done, Stop> {
    let sensors = sensor_indices(&ctx.model.fingers[p.finger])[p.joint].clone();
    if sensors.is_empty() {
        return Err(Stop::failed(
            "no_sensors",
            format!(
                "joint {} of finger {} has no hall sensors",
                p.joint, p.finger
            ),
        ));
    }
    let mut estimates = ctx.estimates();
    let mut samples: Vec<VoltageSample> = Vec::with_capacity((p.duration_s * 1100.0) as usize);
    let mut truth: Vec<TruthSample> = Vec::new();
    let started = tokio::time::Instant::now();
    let end = started + Duration::from_secs_f64(p.duration_s);
    let rig = ctx.sim().ok();
    let mut feed = rig.as_ref().map(|r| r.tracker());
    if let Some(r) = &rig {
        r.excite_for_calibration(
            p.finger,
            p.joint,
            ctx.services.seed ^ ctx.id as u64,
            p.duration_s,
        );
    }
    ctx.progress(0.0, "recording");
    loop {
        tokio::select! {
            e = ctx.next_estimate(&mut estimates, p.finger) => {
                let e = e?;
                samples.push(VoltageSample {
                    t: e.t,
                    v: sensors.iter().map(|&k| e.volts[k]).collect(),
                });
            }
            r = next_report(&mut feed) => {
                if let Some(r) = r {
                    truth.push(TruthSample { t: r.t, angles: r.angles });
                }
            }
            () = tokio::time::sleep_until(end) => break,
        }
        let done = started.elapsed().as_secs_f64() / p.duration_s;
        ctx.progress(0.9 * done, "recording");
    }
    if let Some(r) = &rig {
        r.stop_excitation(p.finger);
    }
    if rig.is_none() {
        ctx.progress(0.9, "waiting for tracker data at POST /v1/jobs/{id}/truth");
        truth = ctx.posted_truth(TRUTH_TIMEOUT).await?;
    }
    ctx.progress(0.95, "fitting");
    let known_offset = if p.joint > 0 {
        base_joint_offset(ctx, p.finger)?
    } else {
        None
    };
    let mut input = CalibrationInput::new(samples, truth);
    input.features = p.features.clone();
    match known_offset {
        Some(dt) => {
            for t in &mut input.truth {
                t.t += dt;
            }
            input.sync = SyncMode::None;
        }
        None => input.sync = SyncMode::Auto,
    }
    let answer = tokio::task::spawn_blocking(move || {
        let a = compute::calibration(&input);
        (a, known_offset)
    })
    .await
    .map_err(|e| Stop::failed("internal", e.to_string()))?;
    let (answer, known_offset) = answer;
    let mut answer = answer.map_err(|e| Stop::failed(e.code, e.message))?;
    if let Some(dt) = known_offset {
        // Report the offset applied, whoever found it.
        answer.report.time_offset_s += dt;
    }
    let cal = answer.calibration.clone();
    let report =
        serde_json::to_value(&answer).map_err(|e| Stop::failed("internal", e.to_string()))?;
    let new = NewCalibration {
        finger: p.finger,
        joint: p.joint,
        created_at: unix_now(),
        source: CalibrationSource::Job,
        job_id: Some(ctx.id),
        features: cal.features().names(),
        matrix: cal.matrix_rows(),
        rest: cal.rest().to_vec(),
        report: report.clone(),
    };
    let activate = p.activate;
    ctx.note("done");
    let (rec, _) =
        ctx.services
            .store
            .finish_calibration_job(ctx.id, &new, activate, unix_now(), |rec| {
                json!({
                    "calibration_id": rec.id,
                    "activated": activate,
                    "report": report,
                })
            })?;
    if activate {
        let _ = ctx
            .services
            .link
            .send(Command::Calibration {
                finger: p.finger,
                joint: p.joint,
                calibration: Some(cal),
            })
            .await;
    }
    tracing::info!(job = ctx.id, calibration = rec.id, "calibration stored");
    Ok(Done::Stored)
}

async fn next_report(
    feed: &mut Option<crate::daemon::rig::TrackerFeed>,
) -> Option<crate::sim::tracker::TrackerReport> {
    match feed {
        Some(f) => f.next().await,
        None => std::future::pending().await,
    }
}

/// The clock offset found by this run's newest calibration of the base
/// joint of `finger`.
fn base_joint_offset(ctx: &Ctx, finger: usize) -> Result<Option<f64>, Stop> {
    let all = ctx.services.store.calibrations()?;
    Ok(all
        .iter()
        .rev()
        .filter(|c| c.finger == finger && c.joint == 0 && c.created_at >= ctx.services.started_at)
        .filter(|c| c.source == CalibrationSource::Job)
        .find_map(|c| {
            c.report
                .get("time_offset_s")
                .and_then(serde_json::Value::as_f64)
        }))
}
