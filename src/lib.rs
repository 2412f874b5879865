//! handd: the daemon of a compliant robot hand.
//!
//! # Layout
//!
//! The parts of the daemon, one folder each (the book in `docs/` describes
//! them from the outside). The first eight, from [`bus`] to [`sim`], are the
//! `handd-core` crate (`crates/handd-core`: no HTTP server, no database),
//! re-exported here under the same names; the rest are this crate.
//!
//! - [`bus`] — the project's CAN frame type and the candump log format; the
//!   bus backends build on them.
//! - [`hand`] — the hand's CAN wire protocol (`api/hand.dbc`): typed
//!   messages, encode and decode, the bus-load budget.
//! - [`estimation`] — the paper's mathematics, pure (no I/O, no clock, no
//!   async, no logging): hand model, kinematics, calibration, surface tracing,
//!   contact localisation, force.
//! - [`compute`] — the stateless `/v1/compute/*` requests and answers as
//!   serde types over [`estimation`]; the HTTP API and the `handd compute`
//!   command share them.
//! - [`config`] — the daemon's configuration (TOML file, command line,
//!   defaults), pure so that its file format can be fuzzed without the
//!   daemon; re-exported as `daemon::config`.
//! - [`motion`] — hand trajectories over time, pure: what jobs plan and
//!   arms follow.
//! - [`pipeline`] — samples to estimates at the sensor rate: calibrated
//!   deflections, contact, contact point, force.
//! - [`sim`] — the physically based simulated hand.
//! - [`json`] — JSON parsing that names the offending field.
//! - [`session`] — the events the live estimates are computed from (samples,
//!   actuator reports, poses, calibrations, tares, the model) and the state
//!   they change, pure; a session recording stores them and `handd replay`
//!   recomputes its estimates exactly.
//! - [`export`] — the hand model in other tools' formats (URDF), pure;
//!   `GET /v1/model/urdf` and `handd model urdf` write it.
//! - [`store`] — persistence in SQLite: calibrations, jobs, tares,
//!   settings; transactional, migrated on open.
//! - [`link`] — the one task that owns the bus: frames in, the pipeline,
//!   estimates out; commands through the actuator limits; the heartbeat.
//! - [`rig`] — the arm and tracker beside the hand that jobs drive (the
//!   simulator's, or a real arm's poses from the client).
//! - [`jobs`] — calibration, tare, trace, localize and grasp as persisted,
//!   cancellable state machines.
//! - [`streams`] — the live stream hub: every message rendered once,
//!   shared by `/v1/stream`, Server-Sent Events, `/foxglove` and recordings
//!   through a bounded ring that never waits for a client.
//! - [`recording`] — recordings of the bus (candump logs) and of whole
//!   sessions (MCAP) to files in the data directory.
//! - [`state`] — the running daemon's shared context (store, link, rig,
//!   jobs, hub, recordings, model) and the HTTP side's counters and caps.
//! - [`dashboard`] — the web page at `/`, embedded in the binary; a client
//!   of the public API and `/v1/stream` only.
//! - [`status`] — the hand's status, typed: `GET /v1/hand` and the
//!   `status` topic.
//! - [`control`] — enable, disable, e-stop, recover, a new model, the
//!   calibrations sent to the link: the one path for the HTTP handlers, the
//!   stream's commands and start-up.
//! - [`api`] — the v1 HTTP API (axum), described by `openapi.yaml`; its
//!   handlers work on [`state::State`].
//! - [`daemon`] — wiring only: configuration to a running daemon (start-up,
//!   the HTTP server, shutdown).
//!
//! A module uses only modules above it in this list (tests may use the
//! simulator as a fixture), so there is no circle of imports between them;
//! `scripts/module_layers.py` checks it, and that no module's submodules
//! import each other in a circle.
//!
//! Units are SI everywhere (metres, radians, newtons, seconds, volts);
//! rotations on the wire are `{x, y, z, w}` quaternions; joint deflections are
//! rotation vectors in the joint's rest frame.

pub use handd_core::{bus, compute, config, estimation, hand, motion, pipeline, sim};

#[cfg(feature = "daemon")]
pub mod api;
#[cfg(feature = "daemon")]
pub mod control;
#[cfg(feature = "daemon")]
pub mod daemon;
#[cfg(feature = "daemon")]
pub mod dashboard;
pub mod export;
#[cfg(feature = "daemon")]
pub mod jobs;
#[cfg(feature = "daemon")]
pub mod json;
#[cfg(feature = "daemon")]
pub mod link;
#[cfg(feature = "daemon")]
pub mod recording;
#[cfg(feature = "daemon")]
pub mod rig;
pub mod session;
#[cfg(feature = "daemon")]
pub mod state;
#[cfg(feature = "daemon")]
pub mod status;
#[cfg(feature = "daemon")]
pub mod store;
#[cfg(feature = "daemon")]
pub mod streams;
