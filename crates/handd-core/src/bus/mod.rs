//! The CAN bus the daemon owns: the project's frame type, the candump log
//! format, and the [`Bus`] trait with its backends: in-process, candump
//! replay, and kernel SocketCAN.

pub mod backend;
pub mod candump;
pub mod frame;
pub mod kernel;

pub use backend::{Bus, BusError, Endpoint, InProcessBus, Received, Replay, ReplaySpeed};
pub use frame::{CanFrame, FrameError};
pub use kernel::KernelCan;
