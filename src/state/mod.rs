//! The shared context of the running daemon: what the HTTP handlers, the
//! WebSocket commands and start-up all work on, and the counters the HTTP
//! side keeps.
//!
//! It sits below the API and the daemon's wiring: [`crate::daemon`] builds
//! it, [`crate::api`] serves from it, and nothing here knows either.
//!
//! | module | what |
//! |---|---|
//! | [`metrics`] | the `/metrics` registry and the counters of the HTTP side |
//! | [`limits`] | the caps on connections and stream sessions, and their slots |

pub mod limits;
pub mod metrics;

use std::sync::{Arc, RwLock};
use std::time::Instant;

use tokio_util::sync::CancellationToken;

use crate::config::Config;
use crate::estimation::model::HandModel;
use crate::jobs::Jobs;
use crate::link::LinkHandle;
use crate::rig::Rig;
use crate::sim::node::SharedFirmware;
use crate::store::Store;

/// Everything the API serves from.
#[derive(Debug)]
pub struct State {
    pub config: Config,
    pub store: Arc<Store>,
    pub link: LinkHandle,
    pub rig: Rig,
    pub jobs: Jobs,
    pub model: Arc<RwLock<HandModel>>,
    pub started: Instant,
    pub started_at: f64,
    pub shutdown: CancellationToken,
    /// The `/metrics` registry and the counters the HTTP side increments.
    pub metrics: Arc<metrics::Metrics>,
    /// The caps on connections and stream sessions.
    pub limits: Arc<limits::Limits>,
    /// The simulated hand's firmware, for the simulator-only test hooks.
    pub sim: Option<SharedFirmware>,
    /// The live streams.
    pub hub: crate::streams::Hub,
    pub recordings: crate::recording::Recordings,
}

impl State {
    pub fn model(&self) -> HandModel {
        self.model
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }
}
