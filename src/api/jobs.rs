//! `/v1/jobs*`: submitting, listing, cancelling and renewing jobs, and a
//! calibration job's tracker truth.

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::error::{Id, JsonBody, Query, on_store};
use super::{ApiError, AppState, parse_value};
use crate::estimation::calibration::TruthSample;
use crate::jobs::{Refusal, SubmitError};
use crate::store::{JobFilter, JobRecord, JobStatus};

/// The body of `POST /v1/jobs`'s 202.
#[derive(Debug, Serialize)]
pub struct JobAccepted {
    pub id: i64,
    pub status: JobStatus,
}

/// The body of `GET /v1/jobs`.
#[derive(Debug, Serialize)]
pub struct JobList {
    pub jobs: Vec<JobRecord>,
}

fn refusal(r: Refusal) -> ApiError {
    if r.conflict {
        ApiError::conflict(r.code, r.message)
    } else {
        ApiError::invalid(r.message)
    }
}

pub async fn create_job(
    State(s): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Response, ApiError> {
    if !body.is_object() {
        return Err(ApiError::invalid(
            "the body must be a JSON object with a \"kind\"",
        ));
    }
    let rec = s.jobs.submit(body).await.map_err(|e| match e {
        SubmitError::Refused(r) => refusal(r),
        SubmitError::Store(e) => ApiError::from(e),
    })?;
    let mut r = (
        StatusCode::ACCEPTED,
        Json(JobAccepted {
            id: rec.id,
            status: rec.status,
        }),
    )
        .into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/v1/jobs/{}", rec.id)) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    Ok(r)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobQuery {
    status: Option<JobStatus>,
    kind: Option<String>,
    limit: Option<usize>,
    /// The token, when a client passes it as a query parameter.
    #[serde(rename = "token")]
    _token: Option<String>,
}

const KINDS: [&str; 5] = ["calibration", "tare", "trace", "localize", "grasp"];

pub async fn list_jobs(
    State(s): State<AppState>,
    Query(q): Query<JobQuery>,
) -> Result<Json<JobList>, ApiError> {
    if let Some(k) = &q.kind {
        if !KINDS.contains(&k.as_str()) {
            return Err(ApiError::invalid(format!("kind must be one of {KINDS:?}")));
        }
    }
    if q.limit.is_some_and(|l| !(1..=1000).contains(&l)) {
        return Err(ApiError::invalid("limit must be between 1 and 1000"));
    }
    let filter = JobFilter {
        status: q.status,
        kind: q.kind,
        limit: q.limit,
    };
    let jobs = on_store(&s, move |st| st.jobs(&filter)).await?;
    Ok(Json(JobList { jobs }))
}

pub async fn get_job(State(s): State<AppState>, Id(id): Id) -> Result<Json<Value>, ApiError> {
    // Reading a running job is also renewing its lease.
    s.jobs.renew(id);
    let j = on_store(&s, move |st| st.job(id))
        .await?
        .ok_or_else(|| ApiError::not_found("job", id))?;
    Ok(Json(serde_json::to_value(j).unwrap_or(Value::Null)))
}

/// Job `id`, unless it has ended (409 `job_finished`) or does not exist.
async fn unfinished_job(s: &AppState, id: i64) -> Result<JobRecord, ApiError> {
    let j = on_store(s, move |st| st.job(id))
        .await?
        .ok_or_else(|| ApiError::not_found("job", id))?;
    if j.status.is_final() {
        return Err(ApiError::conflict(
            "job_finished",
            format!("job {id} has already {}", j.status.as_str()),
        ));
    }
    Ok(j)
}

pub async fn cancel_job(State(s): State<AppState>, Id(id): Id) -> Result<Json<Value>, ApiError> {
    unfinished_job(&s, id).await?;
    s.jobs.cancel(id, "cancelled by a client").await?;
    // A running job stops within a few milliseconds; report its end.
    let until = tokio::time::Instant::now() + std::time::Duration::from_secs(2);
    loop {
        let j = on_store(&s, move |st| st.job(id))
            .await?
            .ok_or_else(|| ApiError::not_found("job", id))?;
        if j.status.is_final() || tokio::time::Instant::now() >= until {
            return Ok(Json(serde_json::to_value(j).unwrap_or(Value::Null)));
        }
        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    }
}

pub async fn renew_job(State(s): State<AppState>, Id(id): Id) -> Result<Json<Value>, ApiError> {
    let j = unfinished_job(&s, id).await?;
    s.jobs.renew(id);
    Ok(Json(serde_json::to_value(j).unwrap_or(Value::Null)))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TruthBody {
    truth: Vec<TruthSample>,
}

pub async fn post_truth(
    State(s): State<AppState>,
    Id(id): Id,
    JsonBody(body): JsonBody,
) -> Result<Json<Value>, ApiError> {
    let t: TruthBody = parse_value(body).map_err(ApiError::invalid)?;
    if t.truth.len() < 10 {
        return Err(ApiError::invalid("truth needs at least 10 samples"));
    }
    if t.truth
        .iter()
        .any(|x| !x.t.is_finite() || x.angles.iter().any(|a| !a.is_finite()))
    {
        return Err(ApiError::invalid("truth times and angles must be finite"));
    }
    let j = unfinished_job(&s, id).await?;
    s.jobs.post_truth(id, t.truth).map_err(refusal)?;
    Ok(Json(serde_json::to_value(j).unwrap_or(Value::Null)))
}
