//! COBS framing (Consistent Overhead Byte Stuffing, Cheshire & Baker 1999)
//! with 0x00 as the frame delimiter, and the accumulator that cuts a byte
//! stream into frames and resynchronizes at the next delimiter.
//!
//! COBS replaces every 0x00 of a frame's body by a pointer to the next one,
//! so that 0x00 never occurs inside an encoded frame and can mark its end.
//! The overhead is one byte per 254 bytes of body (at most): the bodies of
//! this protocol (at most 50 bytes) always grow by exactly one byte.
//!
//! Written here rather than taken from the `cobs` crate, whose current
//! version needs a newer Rust than the workspace's 1.85; the streaming
//! accumulator is what the decoder needs, and is small.

use thiserror::Error;

/// The frame delimiter.
pub const DELIMITER: u8 = 0x00;

/// The largest encoded length of a body of `len` bytes (without delimiter).
pub const fn max_encoded_len(len: usize) -> usize {
    len + len / 254 + 1
}

/// Why a COBS block could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum CobsError {
    /// A 0x00 inside an encoded frame (cannot happen after a delimiter split,
    /// but `decode` may be called on any slice).
    #[error("COBS: byte {at} is 0x00 inside a frame")]
    ZeroByte {
        /// Index of the byte in the encoded frame.
        at: usize,
    },
    /// A code byte points past the end of the frame.
    #[error("COBS: code byte {at} (0x{code:02x}) points past the end of the {len}-byte frame")]
    Truncated {
        /// Index of the code byte.
        at: usize,
        /// Its value.
        code: u8,
        /// Length of the encoded frame.
        len: usize,
    },
    /// The decoded body does not fit the output buffer.
    #[error("COBS: decoded frame longer than {capacity} bytes")]
    TooLong {
        /// Size of the output buffer.
        capacity: usize,
    },
    /// The output buffer is smaller than [`max_encoded_len`] of the input.
    #[error("COBS: output buffer of {capacity} bytes too small for {needed}")]
    BufferTooSmall {
        /// Size of the output buffer.
        capacity: usize,
        /// Bytes needed.
        needed: usize,
    },
}

/// Encodes `src` into `dst` (no delimiter added); returns the encoded length.
///
/// `dst` must hold at least [`max_encoded_len`]`(src.len())` bytes.
pub fn encode(src: &[u8], dst: &mut [u8]) -> Result<usize, CobsError> {
    let needed = max_encoded_len(src.len());
    if dst.len() < needed {
        return Err(CobsError::BufferTooSmall {
            capacity: dst.len(),
            needed,
        });
    }
    let mut code_at = 0;
    let mut out = 1;
    let mut code: u8 = 1;
    for &byte in src {
        if byte == DELIMITER {
            dst[code_at] = code;
            code_at = out;
            out += 1;
            code = 1;
        } else {
            dst[out] = byte;
            out += 1;
            code += 1;
            if code == 0xFF {
                dst[code_at] = code;
                code_at = out;
                out += 1;
                code = 1;
            }
        }
    }
    dst[code_at] = code;
    Ok(out)
}

/// Decodes one encoded frame `src` (without its delimiter) into `dst`;
/// returns the decoded length.
pub fn decode(src: &[u8], dst: &mut [u8]) -> Result<usize, CobsError> {
    let mut at = 0;
    let mut out = 0;
    while at < src.len() {
        let code = src[at];
        if code == DELIMITER {
            return Err(CobsError::ZeroByte { at });
        }
        let start = at + 1;
        let end = start + usize::from(code) - 1;
        if end > src.len() {
            return Err(CobsError::Truncated {
                at,
                code,
                len: src.len(),
            });
        }
        let block = &src[start..end];
        if let Some(p) = block.iter().position(|&b| b == DELIMITER) {
            return Err(CobsError::ZeroByte { at: start + p });
        }
        let capacity = dst.len();
        let Some(target) = dst.get_mut(out..out + block.len()) else {
            return Err(CobsError::TooLong { capacity });
        };
        target.copy_from_slice(block);
        out += block.len();
        at = end;
        if code != 0xFF && at < src.len() {
            let Some(slot) = dst.get_mut(out) else {
                return Err(CobsError::TooLong { capacity });
            };
            *slot = 0;
            out += 1;
        }
    }
    Ok(out)
}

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

    fn round_trip(body: &[u8]) {
        let mut enc = vec![0u8; max_encoded_len(body.len())];
        let n = encode(body, &mut enc).unwrap();
        assert!(!enc[..n].contains(&0), "{body:?} -> {:?}", &enc[..n]);
        let mut dec = vec![0u8; body.len()];
        let m = decode(&enc[..n], &mut dec).unwrap();
        assert_eq!(&dec[..m], body);
    }

    #[test]
    fn known_vectors() {
        // The examples of Cheshire & Baker / Wikipedia.
        let cases: &[(&[u8], &[u8])] = &[
            (&[0x00], &[0x01, 0x01]),
            (&[0x00, 0x00], &[0x01, 0x01, 0x01]),
            (&[0x11, 0x22, 0x00, 0x33], &[0x03, 0x11, 0x22, 0x02, 0x33]),
            (&[0x11, 0x22, 0x33, 0x44], &[0x05, 0x11, 0x22, 0x33, 0x44]),
            (&[0x11, 0x00, 0x00, 0x00], &[0x02, 0x11, 0x01, 0x01, 0x01]),
        ];
        for (body, wire) in cases {
            let mut enc = [0u8; 16];
            let n = encode(body, &mut enc).unwrap();
            assert_eq!(&enc[..n], *wire);
            let mut dec = [0u8; 16];
            let m = decode(wire, &mut dec).unwrap();
            assert_eq!(&dec[..m], *body);
        }
    }

    #[test]
    fn long_blocks() {
        for len in [253, 254, 255, 508, 600] {
            let body: Vec<u8> = (0..len).map(|i| (i % 255 + 1) as u8).collect();
            round_trip(&body);
            let mut with_zeros = body.clone();
            with_zeros[len / 2] = 0;
            round_trip(&with_zeros);
        }
    }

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
    fn truncated_is_an_error() {
        let mut dec = [0u8; 8];
        assert_eq!(
            decode(&[0x05, 1, 2], &mut dec),
            Err(CobsError::Truncated {
                at: 0,
                code: 5,
                len: 3
            })
        );
    }
}
