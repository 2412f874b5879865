//! The candump log parser on arbitrary text: it must never panic, and any
//! line it accepts must format and parse back to the same entry.
#![no_main]

use handd_core::bus::candump::{format_line, parse_line, parse_log};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let text = String::from_utf8_lossy(input);
    let _ = parse_log(&text);
    for line in text.lines() {
        if let Ok(e) = parse_line(line) {
            let again = parse_line(&format_line(e.timestamp, &e.interface, &e.frame));
            // Sub-microsecond digits are not kept by the format.
            let again = again.expect("a formatted line parses");
            assert_eq!(again.frame, e.frame);
            assert_eq!(again.interface, e.interface);
            assert_eq!(again.timestamp.as_micros(), e.timestamp.as_micros());
        }
    }
});
