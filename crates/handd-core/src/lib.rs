//! handd-core: the parts of handd that need no HTTP server and no database.
//!
//! # Layout
//!
//! One folder (or file) per part, in the order they build on each other:
//!
//! - [`bus`] — the project's CAN frame type, the candump log format and the
//!   bus backends (kernel SocketCAN, in-process, replay).
//! - [`hand`] — the hand's CAN wire protocol (`api/hand.dbc`): typed
//!   messages, encode and decode, the bus-load budget, the host's view of
//!   the device.
//! - [`estimation`] — the paper's mathematics, pure (no I/O, no clock, no
//!   async, no logging): hand model, kinematics, calibration, surface tracing,
//!   contact localisation, force.
//! - [`compute`] — the stateless `/v1/compute/*` requests and answers as
//!   serde types over [`estimation`]; the HTTP API and the `handd compute`
//!   command share them.
//! - [`config`] — the daemon's configuration (TOML file, command line,
//!   defaults), pure so that its file format can be fuzzed without the
//!   daemon.
//! - [`motion`] — hand trajectories over time, pure: what jobs plan and
//!   arms follow.
//! - [`pipeline`] — samples to estimates at the sensor rate: calibrated
//!   deflections, contact, contact point, force.
//! - [`sim`] — the physically based simulated hand.
//!
//! A module uses only modules above it in this list (tests may use the
//! simulator as a fixture). The daemon crate (`handd`) re-exports every one
//! of them under the same name and builds its API, jobs, streams and
//! persistence on top.
//!
//! Units are SI everywhere (metres, radians, newtons, seconds, volts);
//! rotations on the wire are `{x, y, z, w}` quaternions; joint deflections are
//! rotation vectors in the joint's rest frame.

pub mod bus;
pub mod compute;
pub mod config;
pub mod estimation;
pub mod hand;
pub mod motion;
pub mod pipeline;
pub mod sim;
