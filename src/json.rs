//! JSON helpers shared by the HTTP API, the jobs (their stored parameters)
//! and the stream protocol.

use serde::de::DeserializeOwned;
use serde_json::Value;

/// A typed value from JSON, naming the offending field.
pub fn parse_value<T: DeserializeOwned>(v: Value) -> Result<T, String> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        if path == "." {
            e.into_inner().to_string()
        } else {
            format!("{path}: {}", e.into_inner())
        }
    })
}
