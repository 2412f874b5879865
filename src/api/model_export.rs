//! `GET /v1/model/urdf`: the current hand model as URDF
//! ([`crate::export::urdf`]), `application/xml`.

use axum::extract::State;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};

use super::{ApiError, AppState};
use crate::export::urdf::{DEFAULT_ROBOT_NAME, urdf};

/// The media type of the URDF document.
pub const URDF_CONTENT_TYPE: &str = "application/xml";

pub async fn get_urdf(State(s): State<AppState>) -> Result<Response, ApiError> {
    // A model whose names collide once joined into URDF names is valid for
    // handd but has no URDF: 409, naming the field.
    let text = urdf(&s.model(), DEFAULT_ROBOT_NAME)
        .map_err(|e| ApiError::conflict("conflict", e.to_string()))?;
    Ok((
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static(URDF_CONTENT_TYPE),
        )],
        text,
    )
        .into_response())
}
