//! The frame kinds and the sizes of the protocol: version, header, CRC,
//! payload per kind, the largest body and wire frame.

use crate::cobs;

/// The protocol version this crate speaks; a frame of another is dropped.
pub const PROTOCOL_VERSION: u8 = 1;
/// Bytes of the header (version, kind, sequence, device time).
pub const HEADER_LEN: usize = 8;
/// Bytes of the CRC.
pub const CRC_LEN: usize = 2;
/// The largest payload (motor feedback).
pub const MAX_PAYLOAD_LEN: usize = FrameKind::MotorFeedback.payload_len();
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
            Self::ImuSample => 30,
            Self::MotorCommand => 14,
            Self::MotorFeedback => 40,
            Self::Heartbeat => 4,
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

    /// docs/protocol.md, "Baud rate": the bytes on the wire per frame and
    /// what they load at 200 Hz with 10 bits per byte (8N1).
    #[test]
    fn the_baud_rate_section_follows_from_the_frame_sizes() {
        let wire_bytes = |kind: FrameKind| cobs::max_encoded_len(kind.body_len()) + 2;
        assert_eq!(wire_bytes(FrameKind::ImuSample), 43);
        assert_eq!(wire_bytes(FrameKind::MotorCommand), 27);
        assert_eq!(wire_bytes(FrameKind::MotorFeedback), 53);
        assert_eq!(wire_bytes(FrameKind::Heartbeat), 17);
        let bit_s_at_200_hz = |kind: FrameKind| wire_bytes(kind) * 10 * 200;
        assert_eq!(bit_s_at_200_hz(FrameKind::ImuSample), 86_000);
        assert_eq!(bit_s_at_200_hz(FrameKind::MotorFeedback), 106_000);
        // Load of a 115200-baud link, in per cent (rounded).
        let percent_of_115200 = |bit_s: usize| (bit_s * 100 + 57_600) / 115_200;
        assert_eq!(percent_of_115200(86_000), 75);
        assert_eq!(percent_of_115200(106_000), 92);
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
