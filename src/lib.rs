//! handd: the daemon of a compliant robot hand.
//!
//! # Layout
//!
//! The parts of DESIGN.md §2, one folder each:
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
//! - [`sim`] — the physically based simulated hand.
//!
//! Units are SI everywhere (metres, radians, newtons, seconds, volts);
//! rotations on the wire are `{x, y, z, w}` quaternions; joint deflections are
//! rotation vectors in the joint's rest frame.

pub mod bus;
pub mod compute;
pub mod estimation;
pub mod hand;
pub mod sim;
