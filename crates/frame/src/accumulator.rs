//! The accumulator that cuts a byte stream into COBS-encoded frames at each
//! 0x00 and resynchronizes at the next delimiter, in a fixed buffer.

use crate::cobs::DELIMITER;

/// What the accumulator found at a delimiter.
#[derive(Debug, PartialEq, Eq)]
pub enum Cut<'a> {
    /// The encoded bytes of one frame (non-empty, delimiter stripped).
    Frame(&'a [u8]),
    /// More than the accumulator's capacity arrived without a delimiter:
    /// the bytes were discarded up to this delimiter.
    Overflow {
        /// How many bytes were discarded.
        len: usize,
    },
}

/// Cuts a byte stream into encoded frames at each 0x00, in a fixed buffer
/// of `N` bytes (no allocation).
///
/// Resynchronization: whatever happens inside a frame (a corrupted byte, a
/// lost byte, garbage), the accumulator starts afresh after the next 0x00.
/// Empty frames (two delimiters in a row) are skipped silently, so that a
/// sender may put a delimiter before each frame as well as after it.
#[derive(Debug, Clone)]
pub struct FrameAccumulator<const N: usize> {
    buf: [u8; N],
    len: usize,
    overflow: usize,
}

impl<const N: usize> Default for FrameAccumulator<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameAccumulator<N> {
    /// An empty accumulator.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            overflow: 0,
        }
    }

    /// Forgets any partial frame (after a port was reopened, say).
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = 0;
    }

    /// Takes one byte; at a delimiter, returns what ended there.
    pub fn push(&mut self, byte: u8) -> Option<Cut<'_>> {
        if byte == DELIMITER {
            let len = self.len;
            let overflow = self.overflow;
            self.len = 0;
            self.overflow = 0;
            if overflow > 0 {
                return Some(Cut::Overflow { len: overflow });
            }
            if len == 0 {
                return None;
            }
            return Some(Cut::Frame(&self.buf[..len]));
        }
        if self.overflow > 0 {
            self.overflow += 1;
        } else if self.len < N {
            self.buf[self.len] = byte;
            self.len += 1;
        } else {
            self.overflow = self.len + 1;
            self.len = 0;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accumulator_resyncs_after_overflow() {
        let mut acc = FrameAccumulator::<4>::new();
        for b in [1, 2, 3, 4, 5, 6] {
            assert_eq!(acc.push(b), None);
        }
        assert_eq!(acc.push(0), Some(Cut::Overflow { len: 6 }));
        assert_eq!(acc.push(0), None);
        for b in [7, 8] {
            assert_eq!(acc.push(b), None);
        }
        assert_eq!(acc.push(0), Some(Cut::Frame(&[7, 8])));
    }

    #[test]
    fn empty_frames_are_skipped_and_reset_forgets() {
        let mut acc = FrameAccumulator::<4>::new();
        assert_eq!(acc.push(0), None);
        assert_eq!(acc.push(0), None);
        assert_eq!(acc.push(9), None);
        acc.reset();
        assert_eq!(acc.push(0), None);
    }
}
