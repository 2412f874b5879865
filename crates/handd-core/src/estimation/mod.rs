//! The paper's mathematics as a pure library.
//!
//! Nothing in here does I/O, reads a clock, logs, or is async: inputs are
//! plain data (timestamps included), outputs are plain data. Every formula of
//! the paper lives here and is unit-tested against hand-worked cases.
//!
//! | module | paper | what |
//! |---|---|---|
//! | [`geometry`] | — | wire types (`[x,y,z]`, `{x,y,z,w}`, poses), exp/log map |
//! | [`model`] | §2 | hand model: links, faces, flexures, sensors; validation |
//! | [`kinematics`] | eq. 3–7 | frame chain, pivots, face planes in world |
//! | [`calibration`] | eq. 1–2 | hall voltages → joint deflections; clock sync |
//! | [`surface`] | §3 | contact detection while tracing; circle/cylinder fits |
//! | [`force`] | eq. 8–9 | contact force from deflections and a contact point |
//! | [`localize`] | §4, alg. 4.1.1 | contact localisation from several readings, and live from a held contact |
//!
//! Conventions are the project's (docs: conventions): SI units, rotation
//! vectors θ in each joint's rest frame with rotation `exp([θ]×)`, `τ = K θ`.

pub mod calibration;
pub mod force;
pub mod geometry;
pub mod kinematics;
pub mod localize;
pub mod model;
pub mod surface;
pub mod timed_pose;
