//! The hand on the bus (DESIGN.md §3): the wire protocol, bytes in and
//! values out ([`protocol`]). `api/hand.dbc` describes the same frames for
//! standard CAN tools.

pub mod protocol;
