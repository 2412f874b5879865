//! The hand on the bus (docs: the CAN protocol): the wire protocol, bytes
//! in and values out ([`protocol`]), and the host's view of the device
//! built from the frames it receives ([`device`]: link health, gaps, stale
//! sensors, bus errors). `api/hand.dbc` describes the same frames for
//! standard CAN tools.

pub mod device;
pub mod protocol;
