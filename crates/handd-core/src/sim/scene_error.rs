//! The error of a scene or one of its objects that failed to parse or
//! validate (below both, so objects validate themselves without the scene).

/// A scene that failed to parse or validate; `field` is the path of the
/// offending value, e.g. `objects[1].radius`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid scene: {field}: {message}")]
pub struct SceneError {
    pub field: String,
    pub message: String,
}

impl SceneError {
    pub(crate) fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        SceneError {
            field: field.into(),
            message: message.into(),
        }
    }
}
