//! Sessions in MCAP: the events' encoding, and the replay that recomputes a
//! recording's estimates from them.
//!
//! A session file carries the events on the channel [`TOPIC`], one CBOR
//! message each ([`ENCODING`]; CBOR keeps every float, infinities
//! included, bit for bit), in the order the link applied them, beginning
//! with [`Event::Start`]. Its estimates are on `/finger{i}/estimate` as JSON,
//! which the replay compares its own with, byte for byte.

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

use crate::pipeline::Estimate;

use super::{Core, Event};

/// The channel of the session's events.
pub const TOPIC: &str = "/session";
/// Their message encoding.
pub const ENCODING: &str = "cbor";
/// The name of their schema record (CBOR describes itself; the schema's
/// data is empty).
pub const SCHEMA: &str = "handd.SessionEvent";

/// Why a session cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("not a readable MCAP file: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("the file has no session (no {TOPIC} channel): it was recorded without one")]
    NoSession,
    #[error("event {index} of the session does not decode: {message}")]
    Decode { index: u64, message: String },
    #[error("the session's events do not begin with its start state")]
    NoStart,
    #[error("writing the output: {0}")]
    Output(#[from] std::io::Error),
    #[error("an estimate does not serialise: {0}")]
    Json(#[from] serde_json::Error),
}

/// Encodes one event as its message data.
pub fn encode(event: &Event, out: &mut Vec<u8>) -> Result<(), String> {
    out.clear();
    ciborium::into_writer(event, out).map_err(|e| e.to_string())
}

/// Decodes one event.
pub fn decode(data: &[u8]) -> Result<Event, String> {
    ciborium::from_reader(data).map_err(|e| e.to_string())
}

/// The events of the session in `file`, in order, the first its start
/// state (for serving a session as a read-only daemon).
pub fn events(file: &[u8]) -> Result<Vec<Event>, ReplayError> {
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(file)? {
        let m = m?;
        if m.channel.topic != TOPIC {
            continue;
        }
        let index = out.len() as u64;
        out.push(decode(&m.data).map_err(|message| ReplayError::Decode { index, message })?);
    }
    if out.is_empty() {
        return Err(ReplayError::NoSession);
    }
    if !matches!(out[0], Event::Start { .. }) {
        return Err(ReplayError::NoStart);
    }
    Ok(out)
}

/// Whether `bytes` begin as an MCAP file does.
pub fn is_mcap(bytes: &[u8]) -> bool {
    bytes.starts_with(b"\x89MCAP0\r\n")
}

/// Whether an encoded event is a raw frame: a CBOR map of one entry
/// (`0xa1`) keyed by the 5-byte text `frame` (`0x65`), as the variant's
/// external tag is encoded.
pub(super) fn is_frame(data: &[u8]) -> bool {
    data.starts_with(b"\xa1\x65frame")
}

/// What a replay did, and how its estimates compare with the recorded ones.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Events applied.
    pub events: u64,
    /// Estimates recomputed.
    pub estimates: u64,
    /// Estimates the file holds.
    pub recorded: u64,
    /// Recomputed estimates equal, byte for byte, to the recorded one of
    /// their finger and `seq`.
    pub identical: u64,
    /// Recomputed estimates that differ from the recorded one.
    pub differing: u64,
    /// Recomputed estimates the file has no recorded twin of (the
    /// recording lost it, or the replay made one too many).
    pub unmatched: u64,
    /// The first difference: finger, seq, recorded and recomputed JSON.
    pub first_difference: Option<Difference>,
    /// Events that could not be applied (as the live link, the replay logs
    /// and skips them).
    pub rejected: u64,
    /// Span of the session's samples, s (first to last sample time).
    pub span_s: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Difference {
    pub finger: usize,
    pub seq: u64,
    pub recorded: String,
    pub replayed: String,
}

impl Summary {
    /// Every recomputed estimate equals its recorded twin, and every
    /// recorded one was recomputed.
    pub fn exact(&self) -> bool {
        self.differing == 0 && self.unmatched == 0 && self.identical == self.recorded
    }
}

/// Recomputes the estimates of the session in `file` (a whole MCAP file),
/// handing each to `out` as the stream's JSON payload; `progress(done,
/// total)` is called every few thousand events.
pub fn replay(
    file: &[u8],
    mut out: impl FnMut(&Estimate, &[u8]) -> std::io::Result<()>,
    mut progress: impl FnMut(u64, u64),
) -> Result<Summary, ReplayError> {
    // One pass over the file: the recorded estimates (the writer
    // interleaves them with the events in no particular order) and the
    // events, both borrowed from the file where its chunks allow; then the
    // events are applied.
    // Keyed by finger and the message's sequence, which the writer sets to
    // the estimate's `seq` (mod 2³²); the bytes decide.
    // A key seen twice (seq wrapped, or the model changed and seq began
    // again) keeps its later twins in order beside the map.
    let mut recorded: HashMap<(usize, u32), std::borrow::Cow<'_, [u8]>> =
        HashMap::with_capacity(file.len() / 1024);
    let mut twins: HashMap<(usize, u32), VecDeque<std::borrow::Cow<'_, [u8]>>> = HashMap::new();
    let mut session = Vec::new();
    let mut summary = Summary::default();
    // The raw stream lends the messages from the file (the linked one
    // copies each); channels are classified once.
    let mut stream = mcap::read::RawMessageStream::new(file)?;
    let mut kinds: HashMap<u16, Option<usize>> = HashMap::new();
    const SESSION: usize = usize::MAX;
    while let Some(m) = stream.next() {
        let m = m?;
        let id = m.header.channel_id;
        let kind = *kinds.entry(id).or_insert_with(|| {
            let channel = stream.get_channel(id)?;
            if channel.topic == TOPIC {
                return Some(SESSION);
            }
            channel
                .topic
                .strip_prefix("/finger")
                .and_then(|r| r.strip_suffix("/estimate"))
                .and_then(|i| i.parse::<usize>().ok())
        });
        match kind {
            Some(SESSION) => session.push(m.data),
            Some(finger) => {
                summary.recorded += 1;
                let key = (finger, m.header.sequence);
                match recorded.entry(key) {
                    std::collections::hash_map::Entry::Occupied(_) => {
                        twins.entry(key).or_default().push_back(m.data);
                    }
                    std::collections::hash_map::Entry::Vacant(slot) => {
                        slot.insert(m.data);
                    }
                }
            }
            None => {}
        }
    }
    let total = session.len() as u64;
    let mut core: Option<Core> = None;
    let mut span: Option<(f64, f64)> = None;
    let mut made: Vec<Arc<Estimate>> = Vec::new();
    let seen_session = !session.is_empty();
    let mut json = Vec::with_capacity(2048);
    for data in &session {
        let index = summary.events;
        summary.events += 1;
        // Raw frames are for the record: the samples and reports they gave
        // are events of their own. Not decoding them halves the work.
        if is_frame(data) {
            continue;
        }
        let event = decode(data).map_err(|message| ReplayError::Decode { index, message })?;
        if summary.events % 4096 == 0 {
            progress(summary.events, total);
        }
        let core = match (&mut core, event) {
            (_, Event::Start { core: c }) => {
                core = Some(*c);
                continue;
            }
            (None, _) => return Err(ReplayError::NoStart),
            (Some(c), event) => {
                if let Event::Sample { t, .. } = event {
                    let (a, b) = span.get_or_insert((t, t));
                    *a = a.min(t);
                    *b = b.max(t);
                }
                match c.apply(&event) {
                    Ok(Some(e)) => made.push(e),
                    Ok(None) => {}
                    Err(_) => summary.rejected += 1,
                }
                c
            }
        };
        let _ = core;
        for e in made.drain(..) {
            json.clear();
            serde_json::to_writer(&mut json, &*e)?;
            summary.estimates += 1;
            let key = (e.finger, e.seq as u32);
            let twin = match recorded.remove(&key) {
                Some(r) => {
                    // The next twin of the key takes its place.
                    if let Some(next) = twins.get_mut(&key).and_then(VecDeque::pop_front) {
                        recorded.insert(key, next);
                    }
                    Some(r)
                }
                None => None,
            };
            match twin {
                Some(r) if *r == json[..] => summary.identical += 1,
                Some(r) => {
                    summary.differing += 1;
                    summary.first_difference.get_or_insert_with(|| Difference {
                        finger: e.finger,
                        seq: e.seq,
                        recorded: String::from_utf8_lossy(&r).into_owned(),
                        replayed: String::from_utf8_lossy(&json).into_owned(),
                    });
                }
                None => summary.unmatched += 1,
            }
            out(&e, &json)?;
        }
    }
    if !seen_session {
        return Err(ReplayError::NoSession);
    }
    if core.is_none() {
        return Err(ReplayError::NoStart);
    }
    progress(summary.events, total);
    summary.span_s = span.map_or(0.0, |(a, b)| b - a);
    Ok(summary)
}
