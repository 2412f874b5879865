//! The candump log format (`candump -l`), read and written.
//!
//! One frame per line:
//!
//! ```text
//! (1436509052.249713) vcan0 044#2A366C2BBA
//! (1436509052.250001) can0 12345678#0102          extended id (8 hex digits)
//! (1436509052.250100) can0 20000004#0004000000000000   error frame (CAN_ERR_FLAG)
//! ```
//!
//! The timestamp is seconds and microseconds, kept exactly (no float
//! round trip), so that a replayed log reproduces the recorded timing to the
//! microsecond. Remote frames (`123#R`) and CAN FD frames (`123##1…`) are
//! not part of the hand's protocol and are reported as unsupported, not
//! silently dropped. Parsing never panics: every bad line is a typed error
//! with its reason. Pure: text in, frames out; files are the caller's.

use std::fmt::Write as _;
use std::time::Duration;

use super::frame::{CanFrame, MAX_EXTENDED_ID};

/// The error-frame flag in candump's 8-digit identifiers.
const ERR_FLAG: u32 = 0x2000_0000;

/// One logged frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEntry {
    /// Time since the Unix epoch (or any origin the recorder used).
    pub timestamp: Duration,
    pub interface: String,
    pub frame: CanFrame,
}

/// Why a line is not a candump log frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CandumpError {
    #[error("expected `(seconds.micros) interface id#data`")]
    Shape,
    #[error("bad timestamp {0:?}")]
    Timestamp(String),
    #[error("bad identifier {0:?}")]
    Id(String),
    #[error("bad data {0:?}: hex byte pairs, at most 8 bytes")]
    Data(String),
    #[error("{0} frames are not supported")]
    Unsupported(&'static str),
}

/// Parses one log line (surrounding whitespace ignored).
pub fn parse_line(line: &str) -> Result<LogEntry, CandumpError> {
    let mut parts = line.split_whitespace();
    let (Some(ts), Some(iface), Some(frame), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(CandumpError::Shape);
    };
    let timestamp = parse_timestamp(ts)?;
    let frame = parse_frame(frame)?;
    Ok(LogEntry {
        timestamp,
        interface: iface.to_string(),
        frame,
    })
}

fn parse_timestamp(ts: &str) -> Result<Duration, CandumpError> {
    let bad = || CandumpError::Timestamp(ts.to_string());
    let inner = ts
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(bad)?;
    let (secs, frac) = inner.split_once('.').ok_or_else(bad)?;
    if secs.is_empty()
        || frac.is_empty()
        || frac.len() > 9
        || !all_digits(secs)
        || !all_digits(frac)
    {
        return Err(bad());
    }
    let secs: u64 = secs.parse().map_err(|_| bad())?;
    let nanos: u32 = format!("{frac:0<9}").parse().map_err(|_| bad())?;
    Ok(Duration::new(secs, nanos))
}

fn all_digits(s: &str) -> bool {
    s.bytes().all(|b| b.is_ascii_digit())
}

/// Parses candump's compact frame form, `123#0102`.
pub fn parse_frame(text: &str) -> Result<CanFrame, CandumpError> {
    let (id, data) = text.split_once('#').ok_or(CandumpError::Shape)?;
    if data.starts_with('#') {
        return Err(CandumpError::Unsupported("CAN FD"));
    }
    if data.starts_with('R') || data.starts_with('r') {
        return Err(CandumpError::Unsupported("remote"));
    }
    let bytes = parse_hex_bytes(data).ok_or_else(|| CandumpError::Data(data.to_string()))?;
    let bad_id = || CandumpError::Id(id.to_string());
    if !id.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad_id());
    }
    let value = u32::from_str_radix(id, 16).map_err(|_| bad_id())?;
    let frame = match id.len() {
        3 => CanFrame::new(value, &bytes),
        8 if value & ERR_FLAG != 0 => CanFrame::error(value & !ERR_FLAG & MAX_EXTENDED_ID, &bytes),
        8 => CanFrame::new_extended(value, &bytes),
        _ => return Err(bad_id()),
    };
    frame.map_err(|_| bad_id())
}

fn parse_hex_bytes(data: &str) -> Option<Vec<u8>> {
    if data.len() % 2 != 0 || data.len() > 16 || !data.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    (0..data.len() / 2)
        .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).ok())
        .collect()
}

/// Formats one log line as `candump -l` writes it (no newline).
pub fn format_line(timestamp: Duration, interface: &str, frame: &CanFrame) -> String {
    let mut s = String::with_capacity(48);
    // Writing to a String cannot fail.
    let _ = write!(
        s,
        "({}.{:06}) {interface} {frame}",
        timestamp.as_secs(),
        timestamp.subsec_micros()
    );
    s
}

/// Parses a whole log; blank lines are skipped, and the first bad line is
/// an error naming its (1-based) number.
pub fn parse_log(text: &str) -> Result<Vec<LogEntry>, (usize, CandumpError)> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| parse_line(l).map_err(|e| (i + 1, e)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parses_the_documented_example() {
        let e = parse_line("(1436509052.249713) vcan0 044#2A366C2BBA").unwrap();
        assert_eq!(e.timestamp, Duration::new(1436509052, 249_713_000));
        assert_eq!(e.interface, "vcan0");
        assert_eq!(e.frame.id(), 0x044);
        assert_eq!(e.frame.data(), &[0x2A, 0x36, 0x6C, 0x2B, 0xBA]);
        assert!(!e.frame.is_extended());
    }

    #[test]
    fn extended_error_and_empty_frames() {
        let e = parse_line("(1.000001) can0 12345678#0102").unwrap();
        assert!(e.frame.is_extended());
        assert_eq!(e.frame.id(), 0x1234_5678);
        let err = parse_line("(2.5) can0 20000004#0004000000000000").unwrap();
        assert!(err.frame.is_error());
        assert_eq!(err.frame.id(), 4);
        let empty = parse_line("(3.000000) can0 710#").unwrap();
        assert!(empty.frame.data().is_empty());
    }

    #[test]
    fn bad_lines_say_why() {
        assert_eq!(parse_line(""), Err(CandumpError::Shape));
        assert_eq!(parse_line("(1.0) can0"), Err(CandumpError::Shape));
        assert!(matches!(
            parse_line("1.0 can0 123#00"),
            Err(CandumpError::Timestamp(_))
        ));
        assert!(matches!(
            parse_line("(1.0) can0 12#00"),
            Err(CandumpError::Id(_))
        ));
        assert!(matches!(
            parse_line("(1.0) can0 800#00"),
            Err(CandumpError::Id(_))
        ));
        assert!(matches!(
            parse_line("(1.0) can0 123#0"),
            Err(CandumpError::Data(_))
        ));
        assert!(matches!(
            parse_line("(1.0) can0 123#000102030405060708"),
            Err(CandumpError::Data(_))
        ));
        assert_eq!(
            parse_line("(1.0) can0 123#R"),
            Err(CandumpError::Unsupported("remote"))
        );
        assert_eq!(
            parse_line("(1.0) can0 123##1AA"),
            Err(CandumpError::Unsupported("CAN FD"))
        );
        assert_eq!(parse_log("(1.0) a 123#00\n\nbad\n").unwrap_err().0, 3);
    }

    #[test]
    fn formats_like_candump() {
        let f = CanFrame::new(0x102, &[1, 0, 0x34, 0x12]).unwrap();
        assert_eq!(
            format_line(Duration::new(12, 3_000), "vcan0", &f),
            "(12.000003) vcan0 102#01003412"
        );
    }

    proptest! {
        #[test]
        fn round_trip(secs in 0u64..4_000_000_000, us in 0u32..1_000_000,
                      id in 0u32..0x800, data in prop::collection::vec(any::<u8>(), 0..=8)) {
            let f = CanFrame::new(id, &data).unwrap();
            let t = Duration::new(secs, us * 1000);
            let line = format_line(t, "vcan0", &f);
            let e = parse_line(&line).unwrap();
            prop_assert_eq!(e.timestamp, t);
            prop_assert_eq!(e.frame, f);
        }

        #[test]
        fn never_panics(line in ".{0,64}") {
            let _ = parse_line(&line);
        }
    }
}
