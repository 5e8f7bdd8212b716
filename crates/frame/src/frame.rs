//! The frame: header, payload, CRC, and its encoding on the wire
//! (`docs/protocol.md` is the reference, with byte-level test vectors).
//!
//! A frame's body is a header, a payload of fixed size per kind and a CRC:
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 1 | protocol version, [`PROTOCOL_VERSION`] |
//! | 1 | 1 | kind ([`FrameKind`]) |
//! | 2 | 2 | sequence number, u16, wrapping (one counter per sender, all kinds) |
//! | 4 | 4 | the sender's clock in µs, u32, wrapping (≈ 71.6 min) |
//! | 8 | n | payload (n fixed by the kind) |
//! | 8 + n | 2 | CRC-16/CCITT-FALSE of bytes 0 .. 8 + n |
//!
//! Everything is little-endian; physical values are IEEE-754 `f32`. The body
//! is COBS-encoded and sent between two 0x00 delimiters. Encoding and
//! decoding are written out byte by byte (no serde format whose bytes could
//! change between crate versions) and allocate nothing.

use crate::cobs;
use crate::crc::crc16;
use crate::error::FrameError;
use crate::wire::{Reader, Writer};
use crate::{Heartbeat, ImuSample, MotorCommand, MotorFeedback};

/// The protocol version this crate speaks; a frame of another is dropped.
pub const PROTOCOL_VERSION: u8 = 1;
/// Bytes of the header (version, kind, sequence, device time).
pub const HEADER_LEN: usize = 8;
/// Bytes of the CRC.
pub const CRC_LEN: usize = 2;
/// The largest payload (motor feedback).
pub const MAX_PAYLOAD_LEN: usize = MotorFeedback::LEN;
/// The largest body: header, payload and CRC, before COBS.
pub const MAX_BODY_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;
/// The largest COBS-encoded body (without delimiters).
pub const MAX_ENCODED_LEN: usize = cobs::max_encoded_len(MAX_BODY_LEN);
/// The largest frame on the wire: 0x00, the encoded body, 0x00.
pub const MAX_WIRE_LEN: usize = MAX_ENCODED_LEN + 2;

/// The kinds of frame, by their byte at offset 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FrameKind {
    /// IMU board → host: one (averaged) IMU sample.
    ImuSample = 0x01,
    /// Host → motor board: currents or torques for the three motors.
    MotorCommand = 0x02,
    /// Motor board → host: encoders, wheel velocities, currents, faults.
    MotorFeedback = 0x03,
    /// Either way: liveness and status of the sender.
    Heartbeat = 0x04,
}

impl FrameKind {
    /// The kind of a kind byte, if it is one.
    pub const fn from_byte(byte: u8) -> Option<Self> {
        match byte {
            0x01 => Some(Self::ImuSample),
            0x02 => Some(Self::MotorCommand),
            0x03 => Some(Self::MotorFeedback),
            0x04 => Some(Self::Heartbeat),
            _ => None,
        }
    }

    /// The payload size of this kind, in bytes.
    pub const fn payload_len(self) -> usize {
        match self {
            Self::ImuSample => ImuSample::LEN,
            Self::MotorCommand => MotorCommand::LEN,
            Self::MotorFeedback => MotorFeedback::LEN,
            Self::Heartbeat => Heartbeat::LEN,
        }
    }

    /// The body size of this kind (header, payload, CRC), in bytes.
    pub const fn body_len(self) -> usize {
        HEADER_LEN + self.payload_len() + CRC_LEN
    }

    /// A name for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Self::ImuSample => "IMU sample",
            Self::MotorCommand => "motor command",
            Self::MotorFeedback => "motor feedback",
            Self::Heartbeat => "heartbeat",
        }
    }
}

/// A frame's payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Payload {
    /// See [`ImuSample`].
    ImuSample(ImuSample),
    /// See [`MotorCommand`].
    MotorCommand(MotorCommand),
    /// See [`MotorFeedback`].
    MotorFeedback(MotorFeedback),
    /// See [`Heartbeat`].
    Heartbeat(Heartbeat),
}

impl Payload {
    /// The kind of frame that carries this payload.
    pub const fn kind(&self) -> FrameKind {
        match self {
            Self::ImuSample(_) => FrameKind::ImuSample,
            Self::MotorCommand(_) => FrameKind::MotorCommand,
            Self::MotorFeedback(_) => FrameKind::MotorFeedback,
            Self::Heartbeat(_) => FrameKind::Heartbeat,
        }
    }
}

/// One decoded frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The sender's sequence number (wrapping).
    pub seq: u16,
    /// The sender's clock when it built the frame, µs (wrapping u32).
    pub device_time_us: u32,
    /// The payload; its kind is the frame's kind.
    pub payload: Payload,
}

impl Frame {
    /// The frame's kind.
    pub const fn kind(&self) -> FrameKind {
        self.payload.kind()
    }

    /// Writes the body (header, payload, CRC) into `out`; returns its length.
    pub fn encode_body(&self, out: &mut [u8; MAX_BODY_LEN]) -> usize {
        let kind = self.kind();
        let mut w = Writer::new(&mut out[..]);
        w.u8(PROTOCOL_VERSION);
        w.u8(kind as u8);
        w.u16(self.seq);
        w.u32(self.device_time_us);
        match &self.payload {
            Payload::ImuSample(p) => p.write(&mut w),
            Payload::MotorCommand(p) => p.write(&mut w),
            Payload::MotorFeedback(p) => p.write(&mut w),
            Payload::Heartbeat(p) => p.write(&mut w),
        }
        let end = w.pos;
        debug_assert_eq!(end, HEADER_LEN + kind.payload_len());
        let crc = crc16(&out[..end]);
        out[end..end + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
        end + CRC_LEN
    }

    /// Writes the frame as it goes on the wire, 0x00, COBS(body), 0x00,
    /// into `out`; returns its length.
    pub fn encode(&self, out: &mut [u8; MAX_WIRE_LEN]) -> usize {
        let mut body = [0u8; MAX_BODY_LEN];
        let n = self.encode_body(&mut body);
        out[0] = cobs::DELIMITER;
        // The buffer is sized for the largest body: encoding cannot fail.
        let m = cobs::encode(&body[..n], &mut out[1..MAX_WIRE_LEN - 1]).unwrap_or(0);
        out[1 + m] = cobs::DELIMITER;
        m + 2
    }

    /// Decodes a body (COBS already undone): checks length, CRC, version,
    /// kind and the payload's fields.
    pub fn decode_body(body: &[u8]) -> Result<Self, FrameError> {
        let len = body.len();
        if len < HEADER_LEN + CRC_LEN {
            return Err(FrameError::TooShort { len });
        }
        if len > MAX_BODY_LEN {
            return Err(FrameError::TooLong { len });
        }
        let (data, crc) = body.split_at(len - CRC_LEN);
        let received = u16::from_le_bytes([crc[0], crc[1]]);
        let computed = crc16(data);
        if received != computed {
            return Err(FrameError::Crc { received, computed });
        }
        if data[0] != PROTOCOL_VERSION {
            return Err(FrameError::Version { found: data[0] });
        }
        let kind =
            FrameKind::from_byte(data[1]).ok_or(FrameError::UnknownKind { found: data[1] })?;
        if len != kind.body_len() {
            return Err(FrameError::Length {
                kind,
                expected: kind.body_len(),
                found: len,
            });
        }
        let mut r = Reader::new(data);
        r.skip(2);
        let seq = r.u16();
        let device_time_us = r.u32();
        let payload = match kind {
            FrameKind::ImuSample => Payload::ImuSample(ImuSample::read(&mut r)),
            FrameKind::MotorCommand => Payload::MotorCommand(MotorCommand::read(&mut r)?),
            FrameKind::MotorFeedback => Payload::MotorFeedback(MotorFeedback::read(&mut r)),
            FrameKind::Heartbeat => Payload::Heartbeat(Heartbeat::read(&mut r)),
        };
        Ok(Self {
            seq,
            device_time_us,
            payload,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        assert_eq!(FrameKind::ImuSample.body_len(), 40);
        assert_eq!(FrameKind::MotorCommand.body_len(), 24);
        assert_eq!(FrameKind::MotorFeedback.body_len(), 50);
        assert_eq!(FrameKind::Heartbeat.body_len(), 14);
        assert_eq!(MAX_BODY_LEN, 50);
        assert_eq!(MAX_ENCODED_LEN, 51);
        assert_eq!(MAX_WIRE_LEN, 53);
    }

    #[test]
    fn kind_bytes_round_trip() {
        for byte in 0..=255u8 {
            if let Some(kind) = FrameKind::from_byte(byte) {
                assert_eq!(kind as u8, byte);
            }
        }
        assert_eq!(FrameKind::from_byte(0), None);
        assert_eq!(FrameKind::from_byte(5), None);
    }
}
