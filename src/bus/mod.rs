//! The CAN bus (DESIGN.md §2–3): the project's frame type, the candump log
//! format, and the [`Bus`] trait with its in-process and replay backends
//! (kernel SocketCAN is the third, to come).

pub mod backend;
pub mod candump;
pub mod frame;

pub use backend::{Bus, BusError, Endpoint, InProcessBus, Received, Replay, ReplaySpeed};
pub use frame::{CanFrame, FrameError};
