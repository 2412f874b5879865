//! The physically based simulated hand (DESIGN.md §4): the scene it lives in
//! and the rigid objects its links touch.
//!
//! Pure and deterministic like [`crate::estimation`]: no I/O, no clock, no
//! randomness (a scene carries its seed as data). SI units; poses are
//! world-frame [`nalgebra::Isometry3`]s.

pub mod objects;
pub mod scene;
