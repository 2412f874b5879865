//! Streams of the live hand (the hub lands here).

pub mod foxglove;
