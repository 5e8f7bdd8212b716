//! The streaming decoder: bytes in, checked frames out, with counters of
//! what was dropped and why. Fixed buffers, no allocation, never panics
//! (a proptest and the `decode` fuzz target check that).

use crate::accumulator::{Cut, FrameAccumulator};
use crate::cobs::{self, CobsError};
use crate::error::FrameError;
use crate::frame::Frame;
use crate::kind::{MAX_BODY_LEN, MAX_ENCODED_LEN};

/// Counts of the decoder's outcomes since it was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecodeStats {
    /// Frames that passed every check.
    pub frames_ok: u64,
    /// Frames whose CRC did not match.
    pub crc_errors: u64,
    /// Frames with broken COBS, too short, too long, or of the wrong length
    /// for their kind.
    pub framing_errors: u64,
    /// Frames of another protocol version.
    pub version_errors: u64,
    /// Frames of an unknown kind or with a forbidden field value.
    pub content_errors: u64,
}

impl DecodeStats {
    /// All dropped frames.
    pub const fn dropped(&self) -> u64 {
        self.crc_errors + self.framing_errors + self.version_errors + self.content_errors
    }

    fn count(&mut self, err: &FrameError) {
        match err {
            FrameError::Crc { .. } => self.crc_errors += 1,
            FrameError::Version { .. } => self.version_errors += 1,
            FrameError::UnknownKind { .. } | FrameError::Field { .. } => self.content_errors += 1,
            FrameError::Cobs(_)
            | FrameError::TooLong { .. }
            | FrameError::TooShort { .. }
            | FrameError::Length { .. } => self.framing_errors += 1,
        }
    }
}

/// Turns a byte stream into frames. Garbage, a broken frame or a lost
/// byte costs the frame it hits; decoding resumes after the next 0x00.
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    acc: FrameAccumulator<MAX_ENCODED_LEN>,
    stats: DecodeStats,
}

impl Decoder {
    /// A decoder at the start of a stream.
    pub const fn new() -> Self {
        Self {
            acc: FrameAccumulator::new(),
            stats: DecodeStats {
                frames_ok: 0,
                crc_errors: 0,
                framing_errors: 0,
                version_errors: 0,
                content_errors: 0,
            },
        }
    }

    /// Forgets a partial frame (the counters stay).
    pub fn reset(&mut self) {
        self.acc.reset();
    }

    /// The counters so far.
    pub const fn stats(&self) -> &DecodeStats {
        &self.stats
    }

    /// Takes one byte; at a delimiter that ends a non-empty frame, returns
    /// the frame or why it was dropped (already counted).
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, FrameError>> {
        let result = match self.acc.push(byte)? {
            Cut::Overflow { len } => Err(FrameError::TooLong { len }),
            Cut::Frame(encoded) => {
                let mut body = [0u8; MAX_BODY_LEN];
                match cobs::decode(encoded, &mut body) {
                    Ok(n) => Frame::decode_body(&body[..n]),
                    Err(CobsError::TooLong { .. }) => {
                        Err(FrameError::TooLong { len: encoded.len() })
                    }
                    Err(e) => Err(FrameError::Cobs(e)),
                }
            }
        };
        match &result {
            Ok(_) => self.stats.frames_ok += 1,
            Err(e) => self.stats.count(e),
        }
        Some(result)
    }

    /// Feeds a chunk of bytes; calls `on_frame` for each good frame and
    /// `on_error` for each dropped one, in stream order.
    pub fn feed(
        &mut self,
        bytes: &[u8],
        mut on_frame: impl FnMut(Frame),
        mut on_error: impl FnMut(FrameError),
    ) {
        for &b in bytes {
            match self.push(b) {
                Some(Ok(frame)) => on_frame(frame),
                Some(Err(e)) => on_error(e),
                None => {}
            }
        }
    }
}
