//! Exports of the hand model to other tools' formats, pure (text out, no
//! I/O): the HTTP API and the `handd model` command write what these
//! functions return.
//!
//! | module | what |
//! |---|---|
//! | [`urdf`] | the model as URDF: link frames, boxes, each compliant joint as three revolute joints, the stiffness |

pub mod urdf;

pub use urdf::{UrdfError, urdf};

#[cfg(test)]
mod tests;
