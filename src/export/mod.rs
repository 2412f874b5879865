//! Exports of the hand model to other tools' formats, pure (text out, no
//! I/O): the HTTP API and the `handd model` command write what these
//! functions return.
//!
//! | module | what |
//! |---|---|
//! | [`urdf`] | the model as URDF: link frames, boxes, each compliant joint as three revolute joints, the stiffness |
//! | [`rosbag2`] | a session as a rosbag2 directory: joint states, contact wrenches and points, tf (reads and writes files; with the daemon) |

#[cfg(feature = "daemon")]
pub mod rosbag2;
pub mod urdf;

pub use urdf::{UrdfError, urdf};

#[cfg(test)]
mod tests;
