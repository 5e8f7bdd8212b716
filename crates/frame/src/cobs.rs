//! COBS (Consistent Overhead Byte Stuffing, Cheshire & Baker 1999) with
//! 0x00 as the frame delimiter: encode and decode one block.
//!
//! COBS replaces every 0x00 of a frame's body by a pointer to the next one,
//! so that 0x00 never occurs inside an encoded frame and can mark its end.
//! The overhead is one byte per 254 bytes of body (at most): the bodies of
//! this protocol (at most 50 bytes) always grow by exactly one byte.
//!
//! Written here rather than taken from the `cobs` crate, whose current
//! version needs a newer Rust than the workspace's 1.85 (and so that the C
//! twin in `c/bbr_frame.c` can follow it line for line).

use core::fmt;

/// The frame delimiter.
pub const DELIMITER: u8 = 0x00;

/// The largest encoded length of a body of `len` bytes (without delimiter).
pub const fn max_encoded_len(len: usize) -> usize {
    len + len / 254 + 1
}

/// Why a COBS block could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CobsError {
    /// A 0x00 inside an encoded frame (cannot happen after a delimiter split,
    /// but `decode` may be called on any slice).
    ZeroByte {
        /// Index of the byte in the encoded frame.
        at: usize,
    },
    /// A code byte points past the end of the frame.
    Truncated {
        /// Index of the code byte.
        at: usize,
        /// Its value.
        code: u8,
        /// Length of the encoded frame.
        len: usize,
    },
    /// The decoded body does not fit the output buffer.
    TooLong {
        /// Size of the output buffer.
        capacity: usize,
    },
    /// The output buffer is smaller than [`max_encoded_len`] of the input.
    BufferTooSmall {
        /// Size of the output buffer.
        capacity: usize,
        /// Bytes needed.
        needed: usize,
    },
}

impl fmt::Display for CobsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::ZeroByte { at } => write!(f, "COBS: byte {at} is 0x00 inside a frame"),
            Self::Truncated { at, code, len } => write!(
                f,
                "COBS: code byte {at} (0x{code:02x}) points past the end of the {len}-byte frame"
            ),
            Self::TooLong { capacity } => {
                write!(f, "COBS: decoded frame longer than {capacity} bytes")
            }
            Self::BufferTooSmall { capacity, needed } => write!(
                f,
                "COBS: output buffer of {capacity} bytes too small for {needed}"
            ),
        }
    }
}

impl core::error::Error for CobsError {}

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

#[cfg(test)]
mod tests {
    use super::*;

    /// Encodes and decodes `body` (at most 700 bytes) in fixed buffers.
    fn round_trip(body: &[u8]) {
        let mut enc = [0u8; 704];
        let n = encode(body, &mut enc).unwrap();
        assert!(n <= max_encoded_len(body.len()));
        assert!(!enc[..n].contains(&0), "{body:?} -> {:?}", &enc[..n]);
        let mut dec = [0u8; 700];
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
            let mut body = [0u8; 600];
            for (i, b) in body.iter_mut().enumerate() {
                *b = (i % 255 + 1) as u8;
            }
            round_trip(&body[..len]);
            body[len / 2] = 0;
            round_trip(&body[..len]);
        }
    }

    /// docs/protocol.md: a body of at most 253 bytes grows by exactly one
    /// byte; at 254 non-zero bytes the block is full and a second code byte
    /// follows.
    #[test]
    fn a_body_of_at_most_253_bytes_grows_by_exactly_one() {
        let mut enc = [0u8; 704];
        let mut full = [0u8; 254];
        for (i, b) in full.iter_mut().enumerate() {
            *b = (i % 255 + 1) as u8;
        }
        for len in 1..=253 {
            let mut zeros = full;
            zeros[len / 2] = 0;
            for body in [&full[..len], &zeros[..len]] {
                assert_eq!(encode(body, &mut enc).unwrap(), len + 1, "length {len}");
            }
        }
        assert_eq!(encode(&full, &mut enc).unwrap(), 256);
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

    #[test]
    fn small_buffers_are_errors() {
        let mut enc = [0u8; 4];
        assert_eq!(
            encode(&[1, 2, 3, 4], &mut enc),
            Err(CobsError::BufferTooSmall {
                capacity: 4,
                needed: 5
            })
        );
        let mut dec = [0u8; 2];
        assert_eq!(
            decode(&[0x04, 1, 2, 3], &mut dec),
            Err(CobsError::TooLong { capacity: 2 })
        );
    }
}
