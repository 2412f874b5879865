//! The physically based simulated hand (DESIGN.md §4).
pub mod hall;
pub mod rng;
