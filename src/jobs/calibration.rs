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
//! The fit leaves out the first second (the pull is for the clock sync
//! only; see [`fit_after_sync`]). The distal joint is stiff: its own sync pull moves it too little to find
//! the clock offset, so when the base joint of the same finger was
//! calibrated earlier in this run, its offset is reused (same tracker, same
//! clocks) instead of searched for.
//!
//! The report says, in `excitation`, whether the recording moved the joint
//! over a span wide enough for use on every axis (`per_axis[].wide_enough`),
//! and which axes fell short. The calibration keeps the voltages it was
//! fitted on: live readings outside them are flagged `out_of_range`.

use std::time::Duration;

use serde::Deserialize;
use serde_json::{Value, json};

use super::{Ctx, Done, Refusal, Stop, check_finger};
use crate::compute;
use crate::estimation::calibration::{
    AxisError, CalibrationInput, FeatureSpec, MIN_SPAN_TO_RMS_ERROR, MIN_USABLE_SPAN_RAD, SyncMode,
    TruthSample, VoltageSample,
};
use crate::estimation::model::HandModel;
use crate::link::{Command, unix_now};
use crate::pipeline::{JointCalibration, sensor_indices};
use crate::sim::string::{OTHERS_MAX, SWEEP_MAX, StringLimit, StringPlan};
use crate::store::{CalibrationSource, NewCalibration, on_blocking_thread};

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
        let sensors = sensor_indices(&model.fingers[self.finger])[self.joint].len();
        if sensors == 0 {
            return Err(Refusal::invalid(format!(
                "joint {} of finger {} has no hall sensors to calibrate",
                self.joint, self.finger
            )));
        }
        let features = self
            .features
            .resolve_for(sensors)
            .map_err(|e| Refusal::invalid(format!("features: {e}")))?;
        if features.sensors_needed() > sensors {
            return Err(Refusal::invalid(format!(
                "features: they read sensor V{} but joint {} of finger {} has {sensors} hall sensor{}",
                features.sensors_needed() - 1,
                self.joint,
                self.finger,
                if sensors == 1 { "" } else { "s" }
            )));
        }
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
    let mut samples: Vec<VoltageSample> = Vec::with_capacity((p.duration_s * 1100.0) as usize);
    let mut truth: Vec<TruthSample> = Vec::new();
    let rig = ctx.calibration_rig();
    // The simulated string is sized (rehearsed) before anything is
    // recorded, so that the recording starts with the string: its rest
    // window, sync pull and fit window are where the fit expects them.
    let plan = match &rig {
        Some(r) => {
            let (r, seed) = (r.clone(), ctx.services.seed ^ ctx.id as u64);
            let (finger, joint, duration) = (p.finger, p.joint, p.duration_s);
            let plan = tokio::task::spawn_blocking(move || r.excite(finger, joint, seed, duration))
                .await
                .map_err(|e| Stop::failed("internal", e.to_string()))?;
            Some(plan.map_err(|e| Stop::failed("excitation", e))?)
        }
        None => None,
    };
    let mut estimates = ctx.estimates();
    let mut feed = rig.as_ref().map(|r| r.tracker());
    let started = tokio::time::Instant::now();
    let end = started + Duration::from_secs_f64(p.duration_s);
    ctx.progress(0.0, "recording").await;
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
        ctx.progress(0.9 * done, "recording").await;
    }
    if let Some(r) = &rig {
        r.stop_excitation(p.finger);
    }
    if rig.is_none() {
        ctx.progress(0.9, "waiting for tracker data at POST /v1/jobs/{id}/truth")
            .await;
        truth = ctx.posted_truth(TRUTH_TIMEOUT).await?;
    }
    ctx.progress(0.95, "fitting").await;
    let known_offset = if p.joint > 0 {
        base_joint_offset(ctx, p.finger).await?
    } else {
        None
    };
    let mut input = CalibrationInput::new(samples, truth);
    input.features = p.features.clone();
    let answer = tokio::task::spawn_blocking(move || fit_after_sync(input, known_offset))
        .await
        .map_err(|e| Stop::failed("internal", e.to_string()))?;
    let answer = answer.map_err(|e| Stop::failed(e.code, e.message))?;
    let cal = answer.calibration.clone();
    let mut report =
        serde_json::to_value(&answer).map_err(|e| Stop::failed("internal", e.to_string()))?;
    if let Some(obj) = report.as_object_mut() {
        obj.insert(
            "excitation".into(),
            excitation_verdict(&answer.report.per_axis, p.joint, plan.as_ref()),
        );
    }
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
        fitted_range: cal.fitted_range().cloned(),
    };
    let activate = p.activate;
    // The link gets the calibration first, so that when a client sees the
    // job succeed the estimates already use it; if storing then fails, the
    // joint's previous calibration goes back.
    let link = ctx.services.link.clone();
    if activate {
        let _ = link
            .send(Command::Calibration {
                finger: p.finger,
                joint: p.joint,
                calibration: Some(JointCalibration::with_report(cal.clone(), &report)),
            })
            .await;
    }
    ctx.note("done").await;
    let id = ctx.id;
    let stored = on_blocking_thread(&ctx.services.store, move |st| {
        st.finish_calibration_job(id, &new, activate, unix_now(), |rec| {
            json!({
                "calibration_id": rec.id,
                "activated": activate,
                "report": report,
            })
        })
    })
    .await;
    let rec = match stored {
        Ok((rec, _)) => rec,
        Err(e) => {
            if activate {
                let previous =
                    on_blocking_thread(&ctx.services.store, |st| st.active_calibrations())
                        .await
                        .ok()
                        .and_then(|all| {
                            all.into_iter()
                                .find(|c| c.finger == p.finger && c.joint == p.joint)
                        })
                        .and_then(|c| JointCalibration::try_from(&c).ok());
                let _ = link
                    .send(Command::Calibration {
                        finger: p.finger,
                        joint: p.joint,
                        calibration: previous,
                    })
                    .await;
            }
            return Err(e.into());
        }
    };
    tracing::info!(job = ctx.id, calibration = rec.id, "calibration stored");
    Ok(Done::Stored)
}

/// The sync pull is over and the random perturbation has begun this long
/// after the start of the recording, s.
const FIT_FROM_S: f64 = 1.0;

/// Two stages: the clock offset from the whole recording (the sharp pull at
/// 0.5 s), unless known; then the fit on the perturbation alone, from
/// [`FIT_FROM_S`] on, with the rest voltages of the first
/// `rest_window_s`. The pull is for the sync only: it is a 60 ms transient
/// that a 100 Hz tracker resolves poorly, and fitting it would put the
/// tracker's interpolation error into the calibration.
fn fit_after_sync(
    mut input: CalibrationInput,
    known_offset: Option<f64>,
) -> Result<compute::CalibrationAnswer, compute::ComputeError> {
    let offset = match known_offset {
        Some(dt) => dt,
        None => {
            input.sync = SyncMode::Auto;
            compute::calibration(&input)?.report.time_offset_s
        }
    };
    let Some(t0) = input.samples.first().map(|s| s.t) else {
        return Err(compute::ComputeError::invalid("no samples were recorded"));
    };
    let rest_until = t0 + input.rest_window_s;
    let rest_samples: Vec<&VoltageSample> = input
        .samples
        .iter()
        .take_while(|s| s.t < rest_until)
        .collect();
    if rest_samples.is_empty() {
        return Err(compute::ComputeError::invalid(
            "no samples in the rest window",
        ));
    }
    let n = rest_samples.len() as f64;
    let width = rest_samples[0].v.len();
    let rest: Vec<f64> = (0..width)
        .map(|k| {
            rest_samples
                .iter()
                .map(|s| s.v.get(k).copied().unwrap_or(0.0))
                .sum::<f64>()
                / n
        })
        .collect();
    input.rest = Some(rest);
    input.samples.retain(|s| s.t >= t0 + FIT_FROM_S);
    for t in &mut input.truth {
        t.t += offset;
    }
    input.sync = SyncMode::None;
    let mut answer = compute::calibration(&input)?;
    answer.report.time_offset_s = offset;
    Ok(answer)
}

/// Whether the recording moved the joint over a span wide enough for use
/// on every axis (see `estimation::calibration::AxisError::wide_enough`),
/// and if not, which axes fell short and what follows; with the simulated
/// string, what it was sized to reach and what held it back.
fn excitation_verdict(per_axis: &[AxisError; 3], joint: usize, plan: Option<&StringPlan>) -> Value {
    let names = ["x", "y", "z"];
    let short: Vec<&str> = names
        .iter()
        .zip(per_axis)
        .filter(|(_, a)| !a.wide_enough)
        .map(|(n, _)| *n)
        .collect();
    let spans = per_axis
        .iter()
        .map(|a| format!("{:.2}°", a.range_deg))
        .collect::<Vec<_>>()
        .join(", ");
    let message = if short.is_empty() {
        format!(
            "the recording moved joint {joint} over {spans} (x, y, z): wide enough on every axis"
        )
    } else {
        let how = match plan {
            Some(plan) => format!("the simulated string {}", string_story(plan, joint)),
            None => "perturb the joint further while recording".to_string(),
        };
        format!(
            "the recording moved joint {joint} over {spans} (x, y, z); axis {} is narrower than \
             use needs (at least {:.0}° and {MIN_SPAN_TO_RMS_ERROR} × its RMS error), so \
             {how}: readings beyond the fitted range are flagged out_of_range and get no force",
            short.join(", "),
            MIN_USABLE_SPAN_RAD.to_degrees()
        )
    };
    let mut out = json!({"covered": short.is_empty(), "narrow_axes": short, "message": message});
    if let (Some(plan), Some(obj)) = (plan, out.as_object_mut()) {
        obj.insert(
            "string".into(),
            json!({
                "target_span_deg": plan.target.map(f64::to_degrees),
                "rehearsed_span_deg": plan.spans.map(f64::to_degrees),
                "pull_toward_pad_n": plan.bias_n,
                "pull_across_pad_n_rms": plan.lateral_n,
                "limit": plan.limit,
            }),
        );
    }
    out
}

/// What the simulated string was sized to reach, and what held it back.
fn string_story(plan: &StringPlan, joint: usize) -> String {
    let deg = |v: [f64; 3]| {
        v.iter()
            .map(|x| format!("{:.1}°", x.to_degrees()))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (target, reached) = (deg(plan.target), deg(plan.spans));
    match plan.limit {
        Some(StringLimit::Sweep { joint: k, axis }) => format!(
            "stopped at {reached} of its target {target}: pulling harder would sweep joint \
             {k}'s {} axis beyond {} × its target",
            ["x", "y", "z"][axis.min(2)],
            if k == joint { SWEEP_MAX } else { OTHERS_MAX }
        ),
        Some(StringLimit::Force) => {
            format!("reached its strongest pull at {reached} of its target {target}")
        }
        Some(StringLimit::Rounds) => {
            format!("could not settle its pulls on its target {target} (rehearsed {reached})")
        }
        None => format!(
            "was sized to sweep {reached} (target {target}), but the recording swept less: the \
             finger touched something or the hand moved"
        ),
    }
}

async fn next_report(
    feed: &mut Option<crate::rig::TrackerFeed>,
) -> Option<crate::sim::tracker::TrackerReport> {
    match feed {
        Some(f) => f.next().await,
        None => std::future::pending().await,
    }
}

/// The clock offset found by this run's newest calibration of the base
/// joint of `finger`.
async fn base_joint_offset(ctx: &Ctx, finger: usize) -> Result<Option<f64>, Stop> {
    let all = ctx.on_store(|st| st.calibrations()).await?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_names_the_axes_too_narrow_for_use() {
        let deg = 1f64.to_radians();
        let axes = [0.65, 1.23, 0.71].map(|d| AxisError::new(0.0, 0.0, 0.0005, d * deg));
        // A simulated string held back by the base joint's flexion.
        let plan = StringPlan {
            excitation: crate::sim::string::excitation(1, 10.0, Default::default(), 1.0, 0.1),
            bias_n: 1.0,
            lateral_n: 0.1,
            target: [20.0, 40.0, 7.0].map(|d| d * deg),
            spans: [0.6, 1.2, 0.7].map(|d| d * deg),
            limit: Some(StringLimit::Sweep { joint: 0, axis: 1 }),
        };
        let v = excitation_verdict(&axes, 1, Some(&plan));
        assert_eq!(v["covered"], json!(false));
        assert_eq!(v["narrow_axes"], json!(["x", "z"]));
        let m = v["message"].as_str().unwrap();
        assert!(
            m.contains("0.65°, 1.23°, 0.71°") && m.contains("axis x, z"),
            "{m}"
        );
        assert!(
            m.contains("would sweep joint 0's y axis beyond 1 × its target"),
            "{m}"
        );
        assert_eq!(
            v["string"]["limit"],
            json!({"kind": "sweep", "joint": 0, "axis": 1})
        );
        assert_eq!(
            v["string"]["target_span_deg"][1].as_f64().map(f64::round),
            Some(40.0)
        );
        // Real hardware: the operator is asked to perturb further.
        let v = excitation_verdict(&axes, 1, None);
        assert!(
            v["message"]
                .as_str()
                .unwrap()
                .contains("perturb the joint further")
        );
        assert!(v.get("string").is_none());
        let wide = [20.0, 40.0, 7.0].map(|d| AxisError::new(0.0, 0.0, 0.005, d * deg));
        let v = excitation_verdict(&wide, 0, None);
        assert_eq!(
            (v["covered"].clone(), v["narrow_axes"].clone()),
            (json!(true), json!([]))
        );
    }
}
