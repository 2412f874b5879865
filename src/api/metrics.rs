//! `GET /metrics`: Prometheus text exposition (format 0.0.4), written by
//! hand from the daemon's counters (no global recorder to share between
//! tests).

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};

use axum::extract::{Request, State};
use axum::http::{HeaderValue, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::AppState;
use crate::store::{JobFilter, JobStatus};

/// HTTP responses by class.
#[derive(Debug, Default)]
pub struct HttpCounters {
    pub requests: AtomicU64,
    pub status_2xx: AtomicU64,
    pub status_4xx: AtomicU64,
    pub status_5xx: AtomicU64,
}

pub async fn count(State(s): State<AppState>, req: Request, next: Next) -> Response {
    s.http.requests.fetch_add(1, Ordering::Relaxed);
    let r = next.run(req).await;
    let c = match r.status().as_u16() {
        200..=399 => &s.http.status_2xx,
        400..=499 => &s.http.status_4xx,
        _ => &s.http.status_5xx,
    };
    c.fetch_add(1, Ordering::Relaxed);
    r
}

fn metric(out: &mut String, name: &str, kind: &str, help: &str, samples: &[(String, f64)]) {
    let _ = writeln!(out, "# HELP {name} {help}");
    let _ = writeln!(out, "# TYPE {name} {kind}");
    for (labels, v) in samples {
        let _ = writeln!(out, "{name}{labels} {v}");
    }
}

pub async fn metrics(State(s): State<AppState>) -> Response {
    let snap = s.link.snapshot();
    let c = &s.link.live.counters;
    let mut out = String::with_capacity(4096);
    let one = |v: f64| vec![(String::new(), v)];
    metric(
        &mut out,
        "handd_bus_frames_total",
        "counter",
        "CAN frames received.",
        &one(c.frames.load(Ordering::Relaxed) as f64),
    );
    metric(
        &mut out,
        "handd_bus_frames_sent_total",
        "counter",
        "CAN frames sent to the hand.",
        &one(c.frames_sent.load(Ordering::Relaxed) as f64),
    );
    metric(
        &mut out,
        "handd_bus_send_errors_total",
        "counter",
        "CAN frames that could not be sent.",
        &one(c.send_errors.load(Ordering::Relaxed) as f64),
    );
    let bus = &snap.device.bus;
    metric(
        &mut out,
        "handd_bus_error_frames_total",
        "counter",
        "CAN error frames.",
        &one(bus.error_frames as f64),
    );
    metric(
        &mut out,
        "handd_bus_undecodable_total",
        "counter",
        "Frames with a known id that did not decode.",
        &one(bus.undecodable as f64),
    );
    metric(
        &mut out,
        "handd_bus_unknown_id_total",
        "counter",
        "Frames with an id the protocol lacks.",
        &one(bus.unknown_id as f64),
    );
    metric(
        &mut out,
        "handd_bus_off_events_total",
        "counter",
        "Times the bus interface failed (bus-off, device gone).",
        &one(snap.bus_off_events as f64),
    );
    metric(
        &mut out,
        "handd_bus_silent",
        "gauge",
        "1 while no frame arrived for 50 ms.",
        &one(f64::from(u8::from(bus.silent))),
    );
    let per = |f: &dyn Fn(&crate::hand::device::NodeHealth) -> f64| -> Vec<(String, f64)> {
        snap.device
            .nodes
            .iter()
            .enumerate()
            .map(|(i, n)| (format!("{{finger=\"{i}\"}}"), f(n)))
            .collect()
    };
    metric(
        &mut out,
        "handd_sensor_frames_total",
        "counter",
        "Sensor frames per finger.",
        &per(&|n| n.frames as f64),
    );
    metric(
        &mut out,
        "handd_sensor_gaps_total",
        "counter",
        "Sensor samples missed per finger.",
        &per(&|n| n.gaps as f64),
    );
    metric(
        &mut out,
        "handd_link_health",
        "gauge",
        "Fraction of the last second's samples received per finger.",
        &per(&|n| n.link_health),
    );
    metric(
        &mut out,
        "handd_sensor_stale",
        "gauge",
        "1 while a finger's sensor node is stale.",
        &per(&|n| f64::from(u8::from(n.stale))),
    );
    metric(
        &mut out,
        "handd_estimates_total",
        "counter",
        "Estimates published by the pipeline.",
        &one(c.estimates.load(Ordering::Relaxed) as f64),
    );
    let h = s.hub.counters();
    metric(
        &mut out,
        "handd_stream_messages_total",
        "counter",
        "Stream messages rendered by the hub (each once, whatever the number of clients).",
        &one(h.messages.load(Ordering::Relaxed) as f64),
    );
    metric(
        &mut out,
        "handd_stream_dropped_total",
        "counter",
        "Stream messages not delivered because a client fell behind (each client was told).",
        &one(h.dropped.load(Ordering::Relaxed) as f64),
    );
    metric(
        &mut out,
        "handd_stream_hub_missed_estimates_total",
        "counter",
        "Estimates the stream hub itself missed (it fell behind the pipeline).",
        &one(h.missed_estimates.load(Ordering::Relaxed) as f64),
    );
    metric(
        &mut out,
        "handd_stream_sessions",
        "gauge",
        "Stream sessions reading the hub (WebSocket, SSE, Foxglove, recordings).",
        &one(s.hub.sessions() as f64),
    );
    let mut jobs = Vec::new();
    for st in [
        JobStatus::Queued,
        JobStatus::Running,
        JobStatus::Succeeded,
        JobStatus::Failed,
        JobStatus::Cancelled,
    ] {
        let n = s
            .store
            .jobs(&JobFilter {
                status: Some(st),
                kind: None,
                limit: Some(1000),
            })
            .map_or(0, |j| j.len());
        jobs.push((format!("{{status=\"{}\"}}", st.as_str()), n as f64));
    }
    metric(
        &mut out,
        "handd_jobs",
        "gauge",
        "Jobs by status (up to 1000 each).",
        &jobs,
    );
    let h = &s.http;
    metric(
        &mut out,
        "handd_http_responses_total",
        "counter",
        "HTTP responses by status class.",
        &[
            (
                "{class=\"2xx\"}".into(),
                h.status_2xx.load(Ordering::Relaxed) as f64,
            ),
            (
                "{class=\"4xx\"}".into(),
                h.status_4xx.load(Ordering::Relaxed) as f64,
            ),
            (
                "{class=\"5xx\"}".into(),
                h.status_5xx.load(Ordering::Relaxed) as f64,
            ),
        ],
    );
    metric(
        &mut out,
        "handd_uptime_seconds",
        "gauge",
        "Seconds since start.",
        &one(s.started.elapsed().as_secs_f64()),
    );
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4"),
        )],
        out,
    )
        .into_response()
}
