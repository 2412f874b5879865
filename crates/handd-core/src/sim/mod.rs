//! The physically based simulated hand, which the daemon runs
//! by default and every end-to-end test runs against.
//!
//! Pure and deterministic — except [`node`], the async loop that puts the
//! firmware on a bus: no I/O, no clock (time is a step counter), and
//! randomness only from seeded generators ([`rng`]), so the same seed gives
//! the same sensor stream bit for bit. SI units; poses are world-frame
//! [`nalgebra::Isometry3`]s. Nothing estimated may read what it knows: its
//! ground truth leaves it only in fields named `sim_truth`.
//!
//! | module | what |
//! |---|---|
//! | [`scene`] | the scene file: mount, objects, friction, seed |
//! | [`scene_error`] | the error of a scene or object that does not validate |
//! | [`objects`] | plane, box, cylinder, sphere; link-box contact queries |
//! | [`finger`] | quasi-static flexures with one frictional contact |
//! | [`hall`] | dipole-field hall sensors, ratiometric output, 16-bit ADC |
//! | [`tracker`] | the magnetic tracker giving calibration truth |
//! | [`arm`] | the simulated arm: it follows [`crate::motion`] trajectories, with seeded jitter |
//! | [`excitation`] | the calibration string: sync pulse, random tip forces |
//! | [`string`] | the calibration string sized for its finger, by rehearsal |
//! | [`hand`] | the whole hand stepped on a virtual clock, with faults |
//! | [`firmware`] | the hand's side of the CAN protocol: frames out, commands in, heartbeat watchdog |
//! | [`node`] | the firmware as a node on any [`crate::bus::Bus`], paced by tokio time |
//! | [`rng`] | the seeded generator |

pub mod arm;
pub mod excitation;
pub mod experiments;
pub mod finger;
pub mod firmware;
pub mod hall;
pub mod hand;
mod newton;
pub mod node;
pub mod objects;
pub mod rng;
pub mod scene;
pub mod scene_error;
pub mod string;
pub mod tracker;
