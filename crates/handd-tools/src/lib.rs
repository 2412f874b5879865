//! Tools that measure a running handd from the outside: `handd-load` (load
//! on the live stream) and `handd-soak` (load, jobs and injected faults,
//! bounded in time). They are clients of the public HTTP and WebSocket API
//! only, and never link the daemon's library.
//!
//! # Layout
//!
//! - [`spawn`] — starting a `handd` binary on a free loopback port with a
//!   temporary data directory, waiting until it listens, stopping it by its
//!   PID; shared by both tools.

pub mod spawn;
