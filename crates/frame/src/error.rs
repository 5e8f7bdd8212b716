//! Why a received frame was dropped.

use crate::cobs::CobsError;
use crate::kind::{CRC_LEN, FrameKind, HEADER_LEN, MAX_ENCODED_LEN, PROTOCOL_VERSION};
use core::fmt;

/// Why a frame was dropped. Each names the byte or field at fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The COBS layer is broken.
    Cobs(CobsError),
    /// More bytes than the largest frame arrived before a delimiter.
    TooLong {
        /// Bytes discarded.
        len: usize,
    },
    /// Shorter than a header and a CRC.
    TooShort {
        /// Decoded length.
        len: usize,
    },
    /// The CRC (last two bytes) does not match the body.
    Crc {
        /// The CRC in the frame.
        received: u16,
        /// The CRC of the body.
        computed: u16,
    },
    /// Byte 0 is not [`PROTOCOL_VERSION`].
    Version {
        /// Byte 0.
        found: u8,
    },
    /// Byte 1 is not a known kind.
    UnknownKind {
        /// Byte 1.
        found: u8,
    },
    /// The length does not fit the kind.
    Length {
        /// The frame's kind.
        kind: FrameKind,
        /// The body length for that kind.
        expected: usize,
        /// The decoded length.
        found: usize,
    },
    /// A field holds a value the protocol does not allow.
    Field {
        /// The frame's kind.
        kind: FrameKind,
        /// The field's name.
        field: &'static str,
        /// The byte's offset in the body.
        offset: usize,
        /// Its value.
        value: u8,
    },
}

impl From<CobsError> for FrameError {
    fn from(e: CobsError) -> Self {
        Self::Cobs(e)
    }
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Cobs(e) => fmt::Display::fmt(&e, f),
            Self::TooLong { len } => write!(
                f,
                "{len} bytes without a delimiter (a frame has at most {MAX_ENCODED_LEN})"
            ),
            Self::TooShort { len } => write!(
                f,
                "frame of {len} bytes is shorter than header and CRC ({})",
                HEADER_LEN + CRC_LEN
            ),
            Self::Crc { received, computed } => write!(
                f,
                "CRC mismatch: frame says 0x{received:04x}, body gives 0x{computed:04x}"
            ),
            Self::Version { found } => write!(
                f,
                "protocol version {found} (byte 0), this host speaks {PROTOCOL_VERSION}"
            ),
            Self::UnknownKind { found } => write!(f, "unknown frame kind 0x{found:02x} (byte 1)"),
            Self::Length {
                kind,
                expected,
                found,
            } => write!(
                f,
                "{} frame of {found} bytes, expected {expected}",
                kind.name()
            ),
            Self::Field {
                kind,
                field,
                offset,
                value,
            } => write!(
                f,
                "{} field `{field}` (byte {offset}) holds 0x{value:02x}",
                kind.name()
            ),
        }
    }
}

/// The COBS error's own message is the frame error's (as `#[error(transparent)]`
/// would have it), so `source` is none.
impl core::error::Error for FrameError {}
