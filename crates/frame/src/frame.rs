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
use crate::heartbeat::Heartbeat;
use crate::imu::ImuSample;
use crate::kind::{CRC_LEN, FrameKind, HEADER_LEN, MAX_BODY_LEN, MAX_WIRE_LEN, PROTOCOL_VERSION};
use crate::motor::{MotorCommand, MotorFeedback};
use crate::wire::{Reader, Writer};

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
