//! The project's own CAN frame type. Hardware and log frames are converted
//! to it at the edge, in one place per backend; everything above the bus
//! works on this type only.
//!
//! Classic CAN: an 11-bit standard or 29-bit extended identifier and 0–8
//! data bytes. Error frames carry the kernel's error class bits in `id`
//! (as SocketCAN does) and are flagged, never decoded as messages.

use std::fmt;

/// Largest standard (11-bit) identifier.
pub const MAX_STANDARD_ID: u32 = 0x7FF;
/// Largest extended (29-bit) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// One classic CAN frame.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u32,
    extended: bool,
    error: bool,
    len: u8,
    data: [u8; 8],
}

/// A frame that cannot exist on a classic CAN bus.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("identifier {id:#x} does not fit {bits} bits")]
    IdTooLarge { id: u32, bits: u8 },
    #[error("{len} data bytes; classic CAN carries at most 8")]
    TooLong { len: usize },
}

impl CanFrame {
    /// A data frame with a standard (11-bit) identifier.
    pub fn new(id: u32, data: &[u8]) -> Result<CanFrame, FrameError> {
        if id > MAX_STANDARD_ID {
            return Err(FrameError::IdTooLarge { id, bits: 11 });
        }
        Self::with_id(id, false, data)
    }

    /// A data frame with an extended (29-bit) identifier.
    pub fn new_extended(id: u32, data: &[u8]) -> Result<CanFrame, FrameError> {
        if id > MAX_EXTENDED_ID {
            return Err(FrameError::IdTooLarge { id, bits: 29 });
        }
        Self::with_id(id, true, data)
    }

    /// An error frame; `class` holds the error class bits.
    pub fn error(class: u32, data: &[u8]) -> Result<CanFrame, FrameError> {
        let mut f = Self::with_id(class & MAX_EXTENDED_ID, false, data)?;
        f.error = true;
        Ok(f)
    }

    fn with_id(id: u32, extended: bool, data: &[u8]) -> Result<CanFrame, FrameError> {
        if data.len() > 8 {
            return Err(FrameError::TooLong { len: data.len() });
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Ok(CanFrame {
            id,
            extended,
            error: false,
            len: data.len() as u8,
            data: buf,
        })
    }

    pub fn id(&self) -> u32 {
        self.id
    }

    pub fn is_extended(&self) -> bool {
        self.extended
    }

    pub fn is_error(&self) -> bool {
        self.error
    }

    /// The data bytes (0–8).
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }
}

impl fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self}")
    }
}

/// candump's compact form: `123#DEADBEEF`, `12345678#..` for extended ids.
impl fmt::Display for CanFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.error {
            write!(f, "{:08X}#", self.id | 0x2000_0000)?;
        } else if self.extended {
            write!(f, "{:08X}#", self.id)?;
        } else {
            write!(f, "{:03X}#", self.id)?;
        }
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_are_enforced() {
        assert!(CanFrame::new(0x7FF, &[0; 8]).is_ok());
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(FrameError::IdTooLarge {
                id: 0x800,
                bits: 11
            })
        );
        assert_eq!(
            CanFrame::new(1, &[0; 9]),
            Err(FrameError::TooLong { len: 9 })
        );
        assert!(CanFrame::new_extended(0x1FFF_FFFF, &[]).is_ok());
    }

    #[test]
    fn displays_like_candump() {
        let f = CanFrame::new(0x123, &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap();
        assert_eq!(f.to_string(), "123#DEADBEEF");
        let e = CanFrame::new_extended(0x1234_5678, &[1]).unwrap();
        assert_eq!(e.to_string(), "12345678#01");
        assert_eq!(f.data(), &[0xDE, 0xAD, 0xBE, 0xEF]);
    }
}
