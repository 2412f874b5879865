//! The physically based simulated hand (DESIGN.md §4).
pub mod arm;
// finger: waits for objects
pub mod hall;
mod newton;
pub mod rng;
pub mod tracker;
