//! The grasp job: wind the tendon in (position mode, at `speed`) until a
//! finger reports contact, the motor current reaches `current_max` (the
//! force limit: tension is proportional to current), or the tendon reaches
//! `position_max`; then hold for `hold_s` and report. Cancelling releases
//! the tendon. Every setpoint is clamped to the model's actuator limits on
//! its way to the bus, and values above them are refused here.
//!
//! The contact flag is the live pipeline's: the deflection beyond what the
//! tendon's tension alone gives (the finger's expected position) read past
//! the detection thresholds, so a grasp in free air closes to its current or
//! position limit and one on an object stops where a finger meets it.

use std::time::Duration;

use serde::Deserialize;
use serde_json::json;

use super::{Ctx, Done, Refusal, Stop};
use crate::estimation::model::HandModel;
use crate::hand::protocol::Setpoint;
use crate::link::LinkError;
use crate::pipeline::ContactState;
use crate::rig::Rig;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Tendon speed, m/s.
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Force limit as motor current, A (at most the model's `current_max`).
    pub current_max: Option<f64>,
    /// Tendon travel limit, m (at most the model's `position_max`).
    pub position_max: Option<f64>,
    /// Hold time after closing, s.
    #[serde(default = "default_hold")]
    pub hold_s: f64,
    pub lease_s: Option<f64>,
}

fn default_speed() -> f64 {
    0.005
}
fn default_hold() -> f64 {
    1.0
}

impl Params {
    pub fn validate(&self, model: &HandModel, _rig: &Rig) -> Result<(), Refusal> {
        let l = model.actuator;
        if !(self.speed.is_finite() && (1e-4..=0.05).contains(&self.speed)) {
            return Err(Refusal::invalid(
                "speed must be between 0.0001 and 0.05 m/s",
            ));
        }
        if let Some(c) = self.current_max {
            if !(c.is_finite() && c > 0.0 && c <= l.current_max) {
                return Err(Refusal::invalid(format!(
                    "current_max must be positive and at most the model's limit, {} A",
                    l.current_max
                )));
            }
        }
        if let Some(x) = self.position_max {
            if !(x.is_finite() && x > l.position_min && x <= l.position_max) {
                return Err(Refusal::invalid(format!(
                    "position_max must be within the model's tendon range, {}..{} m",
                    l.position_min, l.position_max
                )));
            }
        }
        if !(self.hold_s.is_finite() && (0.0..=600.0).contains(&self.hold_s)) {
            return Err(Refusal::invalid("hold_s must be between 0 and 600 s"));
        }
        Ok(())
    }
}

pub async fn run(ctx: &mut Ctx, p: Params) -> Result<Done, Stop> {
    let l = ctx.model.actuator;
    let current_max = p.current_max.unwrap_or(l.current_max);
    let position_max = p.position_max.unwrap_or(l.position_max);
    let link = ctx.services.link.clone();
    let step = Duration::from_millis(10);
    let mut position = l.position_min.max(0.0);
    let mut rx = ctx.estimates();
    let fingers = ctx.model.fingers.len();
    let mut in_contact = vec![false; fingers];
    let reason;
    ctx.progress(0.0, "closing").await;
    loop {
        position = (position + p.speed * step.as_secs_f64()).min(position_max);
        link.setpoint(Setpoint::PositionUm((position * 1e6).round() as i32))
            .await
            .map_err(|e| match e {
                LinkError::ActuatorFault(_) => Stop::failed("actuator_fault", e.to_string()),
                _ => Stop::failed("actuator", e.to_string()),
            })?;
        ctx.sleep(step).await?;
        while let Ok(e) = rx.try_recv() {
            if let Some(c) = in_contact.get_mut(e.finger) {
                *c = e.contact == ContactState::Contact;
            }
        }
        let current = link
            .snapshot()
            .actuator
            .map_or(0.0, |a| f64::from(a.current_ma) * 1e-3);
        if in_contact.iter().any(|&c| c) {
            reason = "contact";
            break;
        }
        if current >= current_max {
            reason = "current_limit";
            break;
        }
        if position >= position_max {
            reason = "position_limit";
            break;
        }
        ctx.progress(0.5 * position / position_max, "closing").await;
    }
    ctx.progress(0.5, "holding").await;
    ctx.sleep(Duration::from_secs_f64(p.hold_s)).await?;
    let snap = link.snapshot();
    let contacts: Vec<usize> = (0..fingers).filter(|&f| in_contact[f]).collect();
    let status = snap.actuator.map(|a| {
        json!({
            "position": f64::from(a.position_um) * 1e-6,
            "current": f64::from(a.current_ma) * 1e-3,
            "temperature": a.temperature,
        })
    });
    Ok(Done::Result(json!({
        "reason": reason,
        "contacts": contacts,
        "position": position,
        "actuator": status,
    })))
}
