//! The frame decoder on arbitrary frames: it must never panic, and any
//! message it decodes must survive encode → decode unchanged.
#![no_main]

use handd_core::bus::CanFrame;
use handd_core::hand::protocol::{decode, encode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    if input.len() < 5 {
        return;
    }
    let id = u32::from_le_bytes([input[0], input[1], input[2], input[3]]);
    let kind = input[4] % 3;
    let data = &input[5..input.len().min(13)];
    let frame = match kind {
        0 => CanFrame::new(id & 0x7FF, data),
        1 => CanFrame::new_extended(id & 0x1FFF_FFFF, data),
        _ => CanFrame::error(id, data),
    };
    let Ok(frame) = frame else { return };
    if let Ok(message) = decode(&frame) {
        assert_eq!(decode(&encode(&message)), Ok(message), "{frame}");
    }
});
