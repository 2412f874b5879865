//! Kernel SocketCAN as a [`Bus`] (`handd --can can0`, `vcan0` in tests):
//! the `socketcan` crate over tokio. This is the one place kernel frames
//! become [`CanFrame`]s and back.
//!
//! Error frames are asked for (`ERR_MASK_ALL`) and delivered as
//! [`CanFrame::error`] with the kernel's error class bits, so bus-off and
//! error-passive states reach the device state. Remote frames are not part
//! of the hand's protocol; they are skipped and counted.

use socketcan::{
    EmbeddedFrame, ExtendedId, Frame, Id, SocketOptions, StandardId, id::ERR_MASK_ALL,
    tokio::CanSocket,
};
use tokio::time::Instant;

use super::backend::{Bus, BusError, Received};
use super::frame::CanFrame;

/// A kernel CAN interface.
#[derive(Debug)]
pub struct KernelCan {
    socket: CanSocket,
    epoch: Instant,
    /// Remote frames received and skipped.
    pub remote_frames: u64,
}

/// Why an interface could not be opened.
#[derive(Debug, thiserror::Error)]
#[error("cannot open CAN interface {iface:?}: {reason}")]
pub struct OpenError {
    pub iface: String,
    pub reason: String,
}

impl KernelCan {
    /// Opens `iface` (e.g. `can0`, `vcan0`). A missing interface and a
    /// kernel without CAN support are told apart in the message.
    pub fn open(iface: &str) -> Result<KernelCan, OpenError> {
        let fail = |reason: String| OpenError {
            iface: iface.to_string(),
            reason,
        };
        let socket = CanSocket::open(iface).map_err(|e| {
            fail(match e.raw_os_error() {
                Some(19) => "no such interface (ENODEV)".into(),
                Some(97) => "this kernel has no CAN support (EAFNOSUPPORT)".into(),
                _ => e.to_string(),
            })
        })?;
        socket
            .set_error_mask(ERR_MASK_ALL)
            .map_err(|e| fail(format!("cannot enable error frames: {e}")))?;
        Ok(KernelCan {
            socket,
            epoch: Instant::now(),
            remote_frames: 0,
        })
    }
}

/// Our frame as a kernel data frame.
fn to_kernel(frame: &CanFrame) -> Option<socketcan::CanFrame> {
    let id: Id = if frame.is_extended() {
        ExtendedId::new(frame.id())?.into()
    } else {
        StandardId::new(u16::try_from(frame.id()).ok()?)?.into()
    };
    socketcan::CanFrame::new(id, frame.data())
}

/// A kernel frame as ours (`None` for remote frames).
fn from_kernel(frame: &socketcan::CanFrame) -> Option<CanFrame> {
    match frame {
        socketcan::CanFrame::Data(d) => {
            let f = if d.is_extended() {
                CanFrame::new_extended(d.raw_id(), d.data())
            } else {
                CanFrame::new(d.raw_id(), d.data())
            };
            f.ok()
        }
        socketcan::CanFrame::Error(e) => CanFrame::error(e.error_bits(), e.data()).ok(),
        socketcan::CanFrame::Remote(_) => None,
    }
}

impl Bus for KernelCan {
    async fn send(&mut self, frame: CanFrame) -> Result<(), BusError> {
        let Some(k) = to_kernel(&frame) else {
            return Err(BusError::Io(format!("cannot send {frame} as a data frame")));
        };
        self.socket
            .write_frame(k)
            .await
            .map_err(|e| BusError::Io(e.to_string()))
    }

    async fn recv(&mut self) -> Result<Received, BusError> {
        loop {
            let k = self
                .socket
                .read_frame()
                .await
                .map_err(|e| BusError::Io(e.to_string()))?;
            match from_kernel(&k) {
                Some(frame) => {
                    return Ok(Received {
                        frame,
                        t: self.epoch.elapsed().as_secs_f64(),
                    });
                }
                None => self.remote_frames += 1,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_convert_both_ways() {
        for f in [
            CanFrame::new(0x102, &[1, 0, 0x34, 0x12, 0xFF, 0xFF, 0, 0]).unwrap(),
            CanFrame::new(0x7FF, &[]).unwrap(),
            CanFrame::new_extended(0x1234_5678, &[9]).unwrap(),
        ] {
            let k = to_kernel(&f).expect("a data frame");
            assert_eq!(from_kernel(&k), Some(f));
        }
    }

    #[test]
    fn opening_without_can_is_a_clear_error() {
        // This machine's kernel may or may not have CAN; a made-up name is
        // missing either way and must be an error, not a panic.
        let e = KernelCan::open("nosuchcan9").unwrap_err();
        assert!(e.to_string().contains("nosuchcan9"), "{e}");
    }
}
