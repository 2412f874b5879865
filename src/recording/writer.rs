//! The two file formats a recording writes, as plain writers over
//! `std::io` (no async, no clock): what reaches them is data.
//!
//! - [`CandumpWriter`]: one `candump -l` line per bus frame
//!   (`(1436509052.249713) can0 044#2A366C2BBA`), via
//!   [`crate::bus::candump::format_line`], so `handd --replay` and can-utils
//!   read it back.
//! - [`McapWriter`]: MCAP with JSON messages and a `jsonschema` schema per
//!   channel: `/finger{i}/estimate` (the estimate as
//!   `GET /v1/estimates/latest` gives it), `/finger{i}/joints`
//!   (`{"finger","sync","joints"}`, rad) and `/job` (a job record on every
//!   change). Log and publish times are the estimate's `t` (Unix ns, whole
//!   microseconds); a job event's is when the recorder saw it. The MCAP
//!   sequence of a per-finger message is the estimate's `seq` (mod 2³²).
//!   Chunked, uncompressed, with message indexes and a summary (chunk
//!   indexes, statistics), so seeking readers (Foxglove, the `mcap` Python
//!   package) can index it; the summary and footer are written by
//!   [`McapWriter::finish`] only.

use std::collections::BTreeMap;
use std::io::{self, Seek, SeekFrom, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use serde::Serialize;

use crate::bus::candump::format_line;
use crate::link::BusFrame;
use crate::pipeline::Estimate;
use crate::session::{Event, micros, nanos};
use crate::store::JobRecord;
use crate::streams::schemas::{Payload, bundled};

/// A `std::io` stream that knows how long the file it writes is; the
/// length is shared, so it can be read while another writer owns the stream.
#[derive(Debug)]
pub struct Counting<W> {
    inner: W,
    pos: u64,
    len: Arc<AtomicU64>,
}

impl<W> Counting<W> {
    pub fn new(inner: W) -> Counting<W> {
        Counting {
            inner,
            pos: 0,
            len: Arc::new(AtomicU64::new(0)),
        }
    }

    /// Bytes written so far (the file's length).
    pub fn len(&self) -> u64 {
        self.len.load(Ordering::Relaxed)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The length, readable from elsewhere.
    pub fn shared_len(&self) -> Arc<AtomicU64> {
        self.len.clone()
    }

    pub fn into_inner(self) -> W {
        self.inner
    }
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.len.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for Counting<W> {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        self.pos = self.inner.seek(to)?;
        Ok(self.pos)
    }
}

/// Unix seconds as candump's timestamp.
fn timestamp(t: f64) -> Duration {
    Duration::from_micros(micros(t))
}

/// `candump -l` lines.
#[derive(Debug)]
pub struct CandumpWriter<W: Write> {
    out: Counting<W>,
    interface: String,
}

impl<W: Write> CandumpWriter<W> {
    pub fn new(out: W, interface: &str) -> CandumpWriter<W> {
        CandumpWriter {
            out: Counting::new(out),
            interface: interface.to_string(),
        }
    }

    pub fn frame(&mut self, f: &BusFrame) -> io::Result<()> {
        let mut line = format_line(timestamp(f.t), &self.interface, &f.frame);
        line.push('\n');
        self.out.write_all(line.as_bytes())
    }

    pub fn bytes(&self) -> u64 {
        self.out.len()
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// Flushes and hands back the stream.
    pub fn finish(mut self) -> io::Result<(W, u64)> {
        self.out.flush()?;
        let n = self.out.len();
        Ok((self.out.into_inner(), n))
    }
}

/// The schema of a channel: the stream payload's JSON Schema (draft
/// 2020-12) as one document.
fn schema_text(p: Payload) -> Vec<u8> {
    bundled(p).to_string().into_bytes()
}

/// The `/finger{i}/joints` message.
#[derive(Debug, Serialize)]
struct Joints<'a> {
    finger: usize,
    sync: u16,
    joints: &'a [[f64; 3]],
}

/// Why an MCAP write failed.
#[derive(Debug, thiserror::Error)]
pub enum McapWriteError {
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("CBOR: {0}")]
    Cbor(String),
}

/// The channel ids of one finger: estimate, joints.
type FingerChannels = (u16, u16);

/// Estimates, joints and job events in MCAP.
pub struct McapWriter<W: Write + Seek> {
    mcap: mcap::Writer<Counting<W>>,
    estimate_schema: u16,
    joints_schema: u16,
    fingers: Vec<Option<FingerChannels>>,
    job: u16,
    job_seq: u32,
    /// The session's events: their channel, count and the newest time.
    session: u16,
    session_seq: u32,
    session_t: u64,
    buf: Vec<u8>,
    len: Arc<AtomicU64>,
}

impl<W: Write + Seek> std::fmt::Debug for McapWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapWriter")
            .field("fingers", &self.fingers)
            .finish_non_exhaustive()
    }
}

impl<W: Write + Seek> McapWriter<W> {
    /// Starts the file: header, schemas, the channels of `fingers` fingers
    /// and `/job`, and a `handd` metadata record with `metadata`.
    pub fn new(
        out: W,
        fingers: usize,
        metadata: BTreeMap<String, String>,
    ) -> Result<McapWriter<W>, McapWriteError> {
        let options = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("handd ", env!("CARGO_PKG_VERSION")));
        let out = Counting::new(out);
        let len = out.shared_len();
        let mut mcap = options.create(out)?;
        let mut add = |p: Payload| mcap.add_schema(p.schema_name(), "jsonschema", &schema_text(p));
        let estimate_schema = add(Payload::Estimate)?;
        let joints_schema = add(Payload::Joints)?;
        let job_schema = add(Payload::Job)?;
        let job = mcap.add_channel(job_schema, "/job", "json", &BTreeMap::new())?;
        // CBOR describes itself: the channel has no schema.
        let session = mcap.add_channel(
            0,
            crate::session::replay::TOPIC,
            crate::session::replay::ENCODING,
            &BTreeMap::from([(
                "handd_schema".to_string(),
                crate::session::replay::SCHEMA.to_string(),
            )]),
        )?;
        mcap.write_metadata(&mcap::records::Metadata {
            name: "handd".into(),
            metadata,
        })?;
        let mut w = McapWriter {
            mcap,
            estimate_schema,
            joints_schema,
            fingers: Vec::new(),
            job,
            job_seq: 0,
            session,
            session_seq: 0,
            session_t: 0,
            buf: Vec::with_capacity(1024),
            len,
        };
        for i in 0..fingers {
            w.finger_channels(i)?;
        }
        Ok(w)
    }

    fn finger_channels(&mut self, finger: usize) -> Result<FingerChannels, McapWriteError> {
        if let Some(Some(c)) = self.fingers.get(finger) {
            return Ok(*c);
        }
        let none = BTreeMap::new();
        let e = self.mcap.add_channel(
            self.estimate_schema,
            &format!("/finger{finger}/estimate"),
            "json",
            &none,
        )?;
        let j = self.mcap.add_channel(
            self.joints_schema,
            &format!("/finger{finger}/joints"),
            "json",
            &none,
        )?;
        if self.fingers.len() <= finger {
            self.fingers.resize(finger + 1, None);
        }
        self.fingers[finger] = Some((e, j));
        Ok((e, j))
    }

    fn message(
        &mut self,
        channel_id: u16,
        sequence: u32,
        t: u64,
        body: &impl Serialize,
    ) -> Result<(), McapWriteError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, body)?;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: t,
            publish_time: t,
        };
        self.mcap.write_to_known_channel(&header, &self.buf)?;
        Ok(())
    }

    /// Writes an estimate and its joints: two messages.
    pub fn estimate(&mut self, e: &Estimate) -> Result<(), McapWriteError> {
        let (ce, cj) = self.finger_channels(e.finger)?;
        let t = nanos(e.t);
        let seq = e.seq as u32;
        self.message(ce, seq, t, e)?;
        let joints = Joints {
            finger: e.finger,
            sync: e.sync,
            joints: &e.joints,
        };
        self.message(cj, seq, t, &joints)
    }

    /// Writes a job record seen at `t` (Unix s).
    pub fn job(&mut self, t: f64, job: &JobRecord) -> Result<(), McapWriteError> {
        self.job_seq = self.job_seq.wrapping_add(1);
        self.message(self.job, self.job_seq, nanos(t), job)
    }

    /// Writes a session event (stamped with its own time, or the newest
    /// time seen before it).
    pub fn event(&mut self, event: &Event) -> Result<(), McapWriteError> {
        if let Some(t) = event.time() {
            self.session_t = nanos(t);
        }
        crate::session::replay::encode(event, &mut self.buf).map_err(McapWriteError::Cbor)?;
        self.session_seq = self.session_seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: self.session,
            sequence: self.session_seq,
            log_time: self.session_t,
            publish_time: self.session_t,
        };
        self.mcap.write_to_known_channel(&header, &self.buf)?;
        Ok(())
    }

    /// The file's length so far.
    pub fn bytes(&self) -> u64 {
        self.len.load(Ordering::Relaxed)
    }

    /// Writes the last chunk, the summary and the footer; hands back the
    /// stream and the file's length.
    pub fn finish(mut self) -> Result<(W, u64), McapWriteError> {
        self.mcap.finish()?;
        let out = self.mcap.into_inner();
        let n = out.len();
        Ok((out.into_inner(), n))
    }
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;
    use crate::bus::CanFrame;
    use crate::bus::candump::parse_log;
    use crate::pipeline::{ContactState, Quality};

    fn estimate(finger: usize, seq: u64, t: f64) -> Estimate {
        Estimate {
            t,
            seq,
            finger,
            sync: (seq % 65536) as u16,
            joints: vec![[0.01, -0.02, 0.5], [0.0, 0.25, -1e-3]],
            volts: vec![2.5, 2.4, 2.6, 2.5],
            contact: ContactState::None,
            contact_point: None,
            force: None,
            force_magnitude: None,
            unobservable: None,
            quality: Quality::default(),
            age_s: 0.0,
            hand_pose: nalgebra::Isometry3::identity(),
            counts: [0; 4],
            repeat: false,
        }
    }

    #[test]
    fn candump_lines_parse_back_to_the_same_frames_and_microseconds() {
        let frames = [
            BusFrame {
                t: 1_800_000_000.000_001,
                frame: CanFrame::new(0x044, &[0x2A, 0x36, 0x6C, 0x2B, 0xBA]).unwrap(),
                sent: false,
            },
            BusFrame {
                t: 1_800_000_000.25,
                frame: CanFrame::new_extended(0x1234_5678, &[]).unwrap(),
                sent: true,
            },
        ];
        let mut w = CandumpWriter::new(Vec::new(), "sim0");
        for f in &frames {
            w.frame(f).unwrap();
        }
        let (out, n) = w.finish().unwrap();
        assert_eq!(n, out.len() as u64);
        let text = String::from_utf8(out).unwrap();
        assert_eq!(
            text.lines().next(),
            Some("(1800000000.000001) sim0 044#2A366C2BBA")
        );
        let back = parse_log(&text).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].frame, frames[1].frame);
        assert_eq!(back[1].timestamp, Duration::new(1_800_000_000, 250_000_000));
        assert_eq!(back[0].interface, "sim0");
    }

    /// Read back with the `mcap` crate's reader (summary and messages).
    #[test]
    fn mcap_has_channels_schemas_messages_and_a_summary() {
        let mut w = McapWriter::new(Cursor::new(Vec::new()), 2, BTreeMap::new()).unwrap();
        let t0 = 1_800_000_000.0;
        for seq in 0..300 {
            for finger in 0..2 {
                w.estimate(&estimate(finger, seq, t0 + seq as f64 * 1e-3))
                    .unwrap();
            }
        }
        // A finger the model did not have at the start gets its channels.
        w.estimate(&estimate(3, 7, t0 + 1.0)).unwrap();
        let job: JobRecord = JobRecord {
            id: 4,
            kind: "tare".into(),
            status: crate::store::JobStatus::Running,
            params: serde_json::json!({"kind": "tare"}),
            progress: 0.5,
            message: None,
            result: None,
            error: None,
            created_at: t0,
            started_at: Some(t0),
            finished_at: None,
        };
        w.job(t0 + 0.5, &job).unwrap();
        let before = w.bytes();
        let (out, n) = w.finish().unwrap();
        let bytes = out.into_inner();
        assert_eq!(n, bytes.len() as u64);
        assert!(n > before);
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        let stats = summary.stats.expect("statistics");
        assert_eq!(stats.message_count, 2 * 2 * 300 + 2 + 1);
        // /job, /session and two channels per finger.
        assert_eq!(stats.channel_count, 2 + 2 * 3);
        assert!(!summary.chunk_indexes.is_empty());
        let mut topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
        topics.sort();
        assert_eq!(
            topics,
            [
                "/finger0/estimate",
                "/finger0/joints",
                "/finger1/estimate",
                "/finger1/joints",
                "/finger3/estimate",
                "/finger3/joints",
                "/job",
                "/session"
            ]
        );
        let mut joints0 = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            assert_eq!(
                (
                    schema.encoding.as_str(),
                    m.channel.message_encoding.as_str()
                ),
                ("jsonschema", "json")
            );
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(m.log_time, m.publish_time);
            if m.channel.topic == "/finger0/joints" {
                joints0.push((m.sequence, m.log_time, v));
            } else if m.channel.topic == "/job" {
                assert_eq!(
                    (v["id"].as_i64(), m.log_time),
                    (Some(4), 1_800_000_000_500_000_000)
                );
            }
        }
        assert_eq!(joints0.len(), 300);
        let (seq, t, v) = &joints0[10];
        assert_eq!(*seq, 10);
        assert_eq!(*t, 1_800_000_000_010_000_000);
        assert_eq!(
            *v,
            serde_json::json!({"finger": 0, "sync": 10, "joints": [[0.01, -0.02, 0.5], [0.0, 0.25, -0.001]]})
        );
    }

    /// Each channel's schema is its stream payload's, self-contained (no
    /// `$ref` a reader of the file alone could not follow).
    #[test]
    fn the_channel_schemas_are_the_payload_schemas_bundled() {
        let w = McapWriter::new(Cursor::new(Vec::new()), 1, BTreeMap::new()).unwrap();
        let bytes = w.finish().unwrap().0.into_inner();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        let mut names: Vec<&str> = summary.schemas.values().map(|s| s.name.as_str()).collect();
        names.sort();
        assert_eq!(names, ["handd.Estimate", "handd.Job", "handd.Joints"]);
        for s in summary.schemas.values() {
            let p = Payload::ALL
                .into_iter()
                .find(|p| p.schema_name() == s.name)
                .unwrap();
            let text = std::str::from_utf8(&s.data).unwrap();
            assert!(!text.contains("$ref"), "{}", s.name);
            let v: serde_json::Value = serde_json::from_str(text).unwrap();
            assert_eq!(v, bundled(p));
            assert_eq!(v["type"], "object");
            assert!(v["required"].as_array().is_some_and(|r| !r.is_empty()));
        }
    }
}
