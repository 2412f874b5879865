//! The daemon's metrics: a `prometheus-client` registry that lives in the
//! daemon's state (no global: every in-process daemon of the tests has its
//! own), rendered as Prometheus text (format 0.0.4) by `GET /metrics`.
//!
//! The registry holds three kinds of figures: counters the HTTP side
//! increments itself (responses by status class, connections, sessions,
//! timeouts), the job counts (one `GROUP BY` over the store, set at each
//! scrape), and the bus, sensor and stream figures, read at each scrape from
//! the link's snapshot and the hub's counters by a collector. A scrape runs
//! on a blocking thread, since it reads SQLite.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric};
use prometheus_client::metrics::counter::{ConstCounter, Counter};
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::{ConstGauge, Gauge};
use prometheus_client::registry::Registry;

use crate::link::Live;
use crate::sim::node::SharedFirmware;
use crate::store::JobStatus;
use crate::streams::Hub;

/// One label: name and value.
type Label = [(&'static str, &'static str); 1];

/// The status classes counted, in order of [`class_index`].
const CLASSES: [&str; 5] = ["1xx", "2xx", "3xx", "4xx", "5xx"];

/// Where a status code falls in [`CLASSES`]: its hundreds digit less one,
/// `None` outside 100–599 (which no HTTP response has).
pub fn class_index(status: u16) -> Option<usize> {
    match status {
        100..=599 => Some(usize::from(status / 100) - 1),
        _ => None,
    }
}

/// Why a connection or session was refused, as the `reason` label.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// The daemon's cap was reached: 503.
    Limit,
    /// The client address's cap was reached: 503.
    AddressLimit,
    /// Over the cap and too many refusals already under way: closed
    /// without an answer.
    Overload,
}

impl Refused {
    pub fn label(self) -> &'static str {
        match self {
            Refused::Limit => "limit",
            Refused::AddressLimit => "address_limit",
            Refused::Overload => "overload",
        }
    }
}

/// Which timeout closed a connection or answered a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timeout {
    /// A request head not complete in time: the connection is closed.
    Header,
    /// A kept-alive connection idle too long: closed.
    Idle,
    /// A request body paused too long: 408.
    Body,
}

impl Timeout {
    const ALL: [Timeout; 3] = [Timeout::Header, Timeout::Idle, Timeout::Body];

    fn label(self) -> &'static str {
        match self {
            Timeout::Header => "header",
            Timeout::Idle => "idle",
            Timeout::Body => "body",
        }
    }
}

/// The stream endpoints whose sessions are counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    Stream,
    Foxglove,
    Sse,
}

impl Endpoint {
    const ALL: [Endpoint; 3] = [Endpoint::Stream, Endpoint::Foxglove, Endpoint::Sse];

    pub fn label(self) -> &'static str {
        match self {
            Endpoint::Stream => "stream",
            Endpoint::Foxglove => "foxglove",
            Endpoint::Sse => "sse",
        }
    }
}

/// The daemon's registry and the handles the HTTP side increments.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    responses: [Counter; 5],
    jobs: Family<Label, Gauge>,
    pub connections: Gauge,
    connections_refused: Family<Label, Counter>,
    timeouts: Family<Label, Counter>,
    sessions: Family<Label, Gauge>,
    sessions_refused: Family<Label, Counter>,
    /// WebSocket sessions closed for staying without a subscription.
    pub sessions_unsubscribed: Counter,
}

impl Metrics {
    /// The registry with every metric at zero; the bus, sensor and stream
    /// figures are read from `live` and `hub` at each scrape.
    pub fn new(live: Arc<Live>, hub: Hub, sim: Option<SharedFirmware>) -> Metrics {
        let mut registry = Registry::default();
        registry.register_collector(Box::new(LiveFigures {
            live,
            hub,
            started: Instant::now(),
        }));
        if let Some(sim) = sim {
            registry.register_collector(Box::new(SimFigures(sim)));
        }
        let responses: [Counter; 5] = Default::default();
        registry.register_collector(Box::new(ByClass(responses.clone())));
        let jobs = Family::<Label, Gauge>::default();
        for st in JOB_STATUSES {
            drop(jobs.get_or_create(&[("status", st.as_str())]));
        }
        registry.register("handd_jobs", "Jobs by status", jobs.clone());
        let connections = Gauge::default();
        registry.register(
            "handd_http_connections",
            "Open HTTP connections, upgraded WebSockets included",
            connections.clone(),
        );
        let connections_refused = Family::<Label, Counter>::default();
        for r in [Refused::Limit, Refused::AddressLimit, Refused::Overload] {
            drop(connections_refused.get_or_create(&[("reason", r.label())]));
        }
        registry.register(
            "handd_http_connections_refused",
            "HTTP connections refused: 503 at the daemon's cap (limit) or the address's \
             (address_limit), closed unanswered beyond both (overload)",
            connections_refused.clone(),
        );
        let timeouts = Family::<Label, Counter>::default();
        for t in Timeout::ALL {
            drop(timeouts.get_or_create(&[("phase", t.label())]));
        }
        registry.register(
            "handd_http_timeouts",
            "Connections closed for a slow request head (header) or idleness (idle), and \
             requests answered 408 for a stalled body (body)",
            timeouts.clone(),
        );
        let sessions = Family::<Label, Gauge>::default();
        for e in Endpoint::ALL {
            drop(sessions.get_or_create(&[("endpoint", e.label())]));
        }
        registry.register(
            "handd_api_sessions",
            "Open stream sessions by endpoint (stream, foxglove, sse)",
            sessions.clone(),
        );
        let sessions_refused = Family::<Label, Counter>::default();
        for r in [Refused::Limit, Refused::AddressLimit] {
            drop(sessions_refused.get_or_create(&[("reason", r.label())]));
        }
        registry.register(
            "handd_api_sessions_refused",
            "Stream sessions refused with 503 at the daemon's cap (limit) or the address's \
             (address_limit)",
            sessions_refused.clone(),
        );
        let sessions_unsubscribed = Counter::default();
        registry.register(
            "handd_api_sessions_unsubscribed_closed",
            "WebSocket sessions closed for staying without a subscription",
            sessions_unsubscribed.clone(),
        );
        Metrics {
            registry,
            responses,
            jobs,
            connections,
            connections_refused,
            timeouts,
            sessions,
            sessions_refused,
            sessions_unsubscribed,
        }
    }

    /// Counts one response of `status`.
    pub fn response(&self, status: u16) {
        if let Some(i) = class_index(status) {
            self.responses[i].inc();
        }
    }

    pub fn connection_refused(&self, why: Refused) {
        self.connections_refused
            .get_or_create(&[("reason", why.label())])
            .inc();
    }

    pub fn timed_out(&self, what: Timeout) {
        self.timeouts
            .get_or_create(&[("phase", what.label())])
            .inc();
    }

    /// The open-sessions gauge of `endpoint`.
    pub fn sessions(&self, endpoint: Endpoint) -> Gauge {
        self.sessions
            .get_or_create_owned(&[("endpoint", endpoint.label())])
    }

    pub fn session_refused(&self, why: Refused) {
        self.sessions_refused
            .get_or_create(&[("reason", why.label())])
            .inc();
    }

    /// The exposition text, with the job counts `jobs` (by status).
    pub fn render(&self, jobs: &[(JobStatus, u64)]) -> Result<String, std::fmt::Error> {
        for st in JOB_STATUSES {
            let n = jobs.iter().find(|(s, _)| *s == st).map_or(0, |(_, n)| *n);
            self.jobs
                .get_or_create(&[("status", st.as_str())])
                .set(i64::try_from(n).unwrap_or(i64::MAX));
        }
        let mut out = String::with_capacity(8192);
        prometheus_client::encoding::prometheus_text::encode(&mut out, &self.registry)?;
        Ok(out)
    }
}

const JOB_STATUSES: [JobStatus; 5] = [
    JobStatus::Queued,
    JobStatus::Running,
    JobStatus::Succeeded,
    JobStatus::Failed,
    JobStatus::Cancelled,
];

/// The responses by status class, written in class order.
#[derive(Debug)]
struct ByClass([Counter; 5]);

impl Collector for ByClass {
    fn encode(&self, mut enc: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let mut e = enc.encode_descriptor(
            "handd_http_responses",
            "HTTP responses by status class (a WebSocket upgrade is 1xx).",
            None,
            prometheus_client::metrics::MetricType::Counter,
        )?;
        for (class, counter) in CLASSES.iter().zip(&self.0) {
            counter.encode(e.encode_family(&[("class", *class)])?)?;
        }
        Ok(())
    }
}

/// The simulated hand's own figures, read at each scrape.
#[derive(Debug)]
struct SimFigures(SharedFirmware);

impl Collector for SimFigures {
    fn encode(&self, mut enc: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let (failures, power_cycles) = {
            let fw = crate::sim::node::lock(&self.0);
            (fw.hand().solver_failures(), fw.power_cycles)
        };
        one(
            &mut enc,
            "handd_sim_solver_failures",
            "Simulator steps whose contact could not be settled: the finger was released to rest (the simulated hand goes on).",
            ConstCounter::new(failures),
        )?;
        one(
            &mut enc,
            "handd_sim_power_cycles",
            "Times the simulated hand was restarted by recover after its simulation stopped.",
            ConstCounter::new(power_cycles),
        )
    }
}

/// The bus, sensor and stream figures, read at each scrape.
#[derive(Debug)]
struct LiveFigures {
    live: Arc<Live>,
    hub: Hub,
    started: Instant,
}

/// Writes one family without labels.
fn one<M: EncodeMetric>(
    enc: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    m: M,
) -> Result<(), std::fmt::Error> {
    let e = enc.encode_descriptor(name, help, None, m.metric_type())?;
    m.encode(e)
}

/// Writes one family with a `finger` label per value.
fn per_finger<M: EncodeMetric>(
    enc: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    values: Vec<M>,
) -> Result<(), std::fmt::Error> {
    let Some(first) = values.first() else {
        return Ok(());
    };
    let mut e = enc.encode_descriptor(name, help, None, first.metric_type())?;
    for (i, m) in values.iter().enumerate() {
        let finger = i.to_string();
        m.encode(e.encode_family(&[("finger", finger.as_str())])?)?;
    }
    Ok(())
}

impl Collector for LiveFigures {
    fn encode(&self, mut enc: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let snap = self
            .live
            .snapshot
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone();
        let c = &self.live.counters;
        let n = |a: &std::sync::atomic::AtomicU64| ConstCounter::new(a.load(Ordering::Relaxed));
        let e = &mut enc;
        one(e, "handd_bus_frames", "CAN frames received.", n(&c.frames))?;
        one(
            e,
            "handd_bus_frames_sent",
            "CAN frames sent to the hand.",
            n(&c.frames_sent),
        )?;
        one(
            e,
            "handd_bus_send_errors",
            "CAN frames that could not be sent.",
            n(&c.send_errors),
        )?;
        let bus = &snap.device.bus;
        one(
            e,
            "handd_bus_error_frames",
            "CAN error frames.",
            ConstCounter::new(bus.error_frames),
        )?;
        one(
            e,
            "handd_bus_undecodable",
            "Frames with a known id that did not decode.",
            ConstCounter::new(bus.undecodable),
        )?;
        one(
            e,
            "handd_bus_unknown_id",
            "Frames with an id the protocol lacks.",
            ConstCounter::new(bus.unknown_id),
        )?;
        one(
            e,
            "handd_bus_off_events",
            "Times the bus interface failed (bus-off, device gone).",
            ConstCounter::new(snap.bus_off_events),
        )?;
        one(
            e,
            "handd_bus_silent",
            "1 while no frame arrived for 50 ms.",
            ConstGauge::new(i64::from(bus.silent)),
        )?;
        let nodes = &snap.device.nodes;
        per_finger(
            e,
            "handd_sensor_frames",
            "Sensor frames per finger.",
            nodes.iter().map(|n| ConstCounter::new(n.frames)).collect(),
        )?;
        per_finger(
            e,
            "handd_sensor_gaps",
            "Sensor samples missed per finger.",
            nodes.iter().map(|n| ConstCounter::new(n.gaps)).collect(),
        )?;
        per_finger(
            e,
            "handd_link_health",
            "Fraction of the last second's samples received per finger.",
            nodes
                .iter()
                .map(|n| ConstGauge::new(n.link_health))
                .collect(),
        )?;
        per_finger(
            e,
            "handd_sensor_stale",
            "1 while a finger's sensor node is stale.",
            nodes
                .iter()
                .map(|n| ConstGauge::new(i64::from(n.stale)))
                .collect(),
        )?;
        let latest = self
            .live
            .latest
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .iter()
            .map(|e| {
                e.as_ref()
                    .map_or(0, |e| e.quality.stuck_sensors.len() as i64)
            })
            .collect::<Vec<_>>();
        per_finger(
            e,
            "handd_sensor_stuck",
            "Sensors of a finger whose count is stuck while their joint moves (the newest estimate's).",
            latest.into_iter().map(ConstGauge::new).collect(),
        )?;
        one(
            e,
            "handd_estimates",
            "Estimates published by the pipeline.",
            n(&c.estimates),
        )?;
        let h = self.hub.counters();
        one(
            e,
            "handd_stream_messages",
            "Stream messages rendered by the hub (each once, whatever the number of clients).",
            n(&h.messages),
        )?;
        one(
            e,
            "handd_stream_dropped",
            "Stream messages not delivered because a client fell behind (each client was told).",
            n(&h.dropped),
        )?;
        one(
            e,
            "handd_stream_hub_missed_estimates",
            "Estimates the stream hub itself missed (it fell behind the pipeline).",
            n(&h.missed_estimates),
        )?;
        one(
            e,
            "handd_stream_sessions",
            "Stream sessions reading the hub (WebSocket, SSE, Foxglove, recordings).",
            ConstGauge::new(i64::try_from(self.hub.sessions()).unwrap_or(i64::MAX)),
        )?;
        one(
            e,
            "handd_uptime_seconds",
            "Seconds since start.",
            ConstGauge::new(self.started.elapsed().as_secs_f64()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::class_index;

    #[test]
    fn status_classes_are_the_hundreds_digit() {
        // A WebSocket upgrade, the first and last of each class, a redirect.
        let cases = [
            (101, Some(0)),
            (100, Some(0)),
            (199, Some(0)),
            (200, Some(1)),
            (204, Some(1)),
            (299, Some(1)),
            (301, Some(2)),
            (303, Some(2)),
            (304, Some(2)),
            (400, Some(3)),
            (426, Some(3)),
            (499, Some(3)),
            (500, Some(4)),
            (503, Some(4)),
            (599, Some(4)),
            (99, None),
            (600, None),
        ];
        for (status, want) in cases {
            assert_eq!(class_index(status), want, "status {status}");
        }
    }
}
