//! The CAN bus (DESIGN.md §2–3): the project's frame type and the candump
//! log format. Backends (kernel SocketCAN, in-process, replay) build on
//! these.

pub mod candump;
pub mod frame;

pub use frame::{CanFrame, FrameError};
