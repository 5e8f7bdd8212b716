//! The heartbeat frame (kind 0x04, either way), 4-byte payload.
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 8 | 2 | status, u16: the sender's status bits, 0 = nominal |
//! | 10 | 2 | rx_dropped, u16: frames the sender dropped on receive (wrapping) |
//!
//! A board sends one at least every 100 ms even when it has nothing else to
//! send; the host sends one to the motor board at its `heartbeat_ms`.

use crate::kind::FrameKind;
use crate::wire::{Reader, Writer};

/// Liveness and status of the sender.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Heartbeat {
    /// Status bits of the sender; 0 = nominal (meaning per device, see
    /// `docs/protocol.md`).
    pub status: u16,
    /// Frames the sender dropped on its receive side (wrapping).
    pub rx_dropped: u16,
}

impl Heartbeat {
    /// Payload size, bytes.
    pub const LEN: usize = FrameKind::Heartbeat.payload_len();

    pub(crate) fn write(&self, w: &mut Writer<'_>) {
        w.u16(self.status);
        w.u16(self.rx_dropped);
    }

    pub(crate) fn read(r: &mut Reader<'_>) -> Self {
        Self {
            status: r.u16(),
            rx_dropped: r.u16(),
        }
    }
}
