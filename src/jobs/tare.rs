//! The tare job: with the fingers in free air and still, the mean hall
//! voltages of every joint become its rest voltages (`V_rest` of eq. 1),
//! replacing the calibration's own, so that sensor drift does not read as
//! deflection. The result also gives the calibrated deflection the old rest
//! voltages would have read (the drift, rad) and the fingertips' expected
//! rest positions in the hand frame.

use std::time::Duration;

use serde::Deserialize;
use serde_json::json;

use super::{Ctx, Done, Refusal, Stop, check_finger};
use crate::estimation::geometry::to_array;
use crate::estimation::kinematics::forward;
use crate::estimation::model::HandModel;
use crate::link::{Command, unix_now};
use crate::pipeline::{ContactState, sensor_indices};
use crate::store::NewTare;

/// A joint whose voltages vary more than this (standard deviation) is not
/// at rest, V.
const STILL_V: f64 = 0.010;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// One finger, or every finger when omitted.
    pub finger: Option<usize>,
    #[serde(default = "default_duration")]
    pub duration_s: f64,
}

fn default_duration() -> f64 {
    1.0
}

impl Params {
    pub fn validate(&self, model: &HandModel) -> Result<(), Refusal> {
        if let Some(f) = self.finger {
            check_finger(model, f)?;
        }
        if !(self.duration_s.is_finite() && (0.1..=60.0).contains(&self.duration_s)) {
            return Err(Refusal::invalid("duration_s must be between 0.1 and 60 s"));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Default)]
struct Moments {
    n: usize,
    sum: Vec<f64>,
    sum2: Vec<f64>,
    contact: bool,
    joints_sum: Vec<[f64; 3]>,
}

pub async fn run(ctx: &mut Ctx, p: Params) -> Result<Done, Stop> {
    let fingers: Vec<usize> = match p.finger {
        Some(f) => vec![f],
        None => (0..ctx.model.fingers.len()).collect(),
    };
    let mut m: Vec<Moments> = vec![Moments::default(); ctx.model.fingers.len()];
    let mut rx = ctx.estimates();
    let end = tokio::time::Instant::now() + Duration::from_secs_f64(p.duration_s);
    ctx.progress(0.0, "recording rest voltages").await;
    loop {
        let e = tokio::select! {
            r = rx.recv() => match r {
                Ok(e) => e,
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                Err(_) => return Err(Stop::failed("hand_silent", "the link stopped")),
            },
            () = tokio::time::sleep_until(end) => break,
            () = ctx.cancel.cancelled() => return Err(Stop::Cancelled),
        };
        let Some(mm) = m.get_mut(e.finger) else {
            continue;
        };
        if mm.sum.is_empty() {
            mm.sum = vec![0.0; e.volts.len()];
            mm.sum2 = vec![0.0; e.volts.len()];
            mm.joints_sum = vec![[0.0; 3]; e.joints.len()];
        }
        mm.n += 1;
        for (k, v) in e.volts.iter().enumerate() {
            mm.sum[k] += v;
            mm.sum2[k] += v * v;
        }
        for (j, th) in e.joints.iter().enumerate() {
            for a in 0..3 {
                mm.joints_sum[j][a] += th[a];
            }
        }
        mm.contact |= e.contact == ContactState::Contact;
    }
    let now = unix_now();
    let mut rest = Vec::new();
    let mut tares = Vec::new();
    for &f in &fingers {
        let mm = &m[f];
        if mm.n < 10 {
            return Err(Stop::failed(
                "hand_silent",
                format!("finger {f} sent {} samples in {} s", mm.n, p.duration_s),
            ));
        }
        if mm.contact {
            return Err(Stop::failed(
                "not_at_rest",
                format!("finger {f} is in contact: tare needs the fingers in free air"),
            ));
        }
        let n = mm.n as f64;
        let mean: Vec<f64> = mm.sum.iter().map(|s| s / n).collect();
        let std: Vec<f64> = mm
            .sum2
            .iter()
            .zip(&mean)
            .map(|(s2, mu)| (s2 / n - mu * mu).max(0.0).sqrt())
            .collect();
        let finger = &ctx.model.fingers[f];
        let drift: Vec<[f64; 3]> = mm.joints_sum.iter().map(|s| s.map(|x| x / n)).collect();
        for (j, idx) in sensor_indices(finger).iter().enumerate() {
            let volts: Vec<f64> = idx.iter().map(|&k| mean[k]).collect();
            let volts_std: Vec<f64> = idx.iter().map(|&k| std[k]).collect();
            if let Some(s) = volts_std.iter().find(|&&s| s > STILL_V) {
                return Err(Stop::failed(
                    "not_at_rest",
                    format!(
                        "finger {f} joint {j} is moving ({:.1} mV standard deviation; at most {:.0} mV)",
                        s * 1e3,
                        STILL_V * 1e3
                    ),
                ));
            }
            rest.push(json!({
                "finger": f, "joint": j, "volts": volts, "volts_std": volts_std,
                "drift": drift.get(j).copied().unwrap_or([0.0; 3]),
            }));
            tares.push(NewTare {
                finger: f,
                joint: j,
                created_at: now,
                job_id: Some(ctx.id),
                volts,
                volts_std,
            });
        }
    }
    for t in &tares {
        let tare = t.clone();
        ctx.on_store(move |st| st.insert_tare(&tare)).await?;
        let _ = ctx
            .services
            .link
            .send(Command::Rest {
                finger: t.finger,
                joint: t.joint,
                rest: Some(t.volts.clone()),
            })
            .await;
    }
    let tips: Vec<_> = fingers
        .iter()
        .map(|&f| {
            let finger = &ctx.model.fingers[f];
            let zero = vec![nalgebra::Vector3::zeros(); finger.links.len()];
            let tip = forward(finger, &nalgebra::Isometry3::identity(), &zero)
                .ok()
                .and_then(|p| p.tip(finger))
                .map(|t| to_array(&t));
            json!({"finger": f, "tip_hand": tip})
        })
        .collect();
    Ok(Done::Result(json!({"rest": rest, "rest_pose": tips})))
}
