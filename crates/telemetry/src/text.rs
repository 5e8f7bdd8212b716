//! NUL-padded UTF-8 text in fixed-size byte arrays (the fault detail of a
//! sample, the reason of a refusal): written and read without allocating.

/// Writes `text` into `buf`, truncated on a character boundary to fit, and
/// pads the rest with NUL bytes. Returns how many bytes of `text` were kept.
pub fn write_padded(buf: &mut [u8], text: &str) -> usize {
    let mut len = text.len().min(buf.len());
    while !text.is_char_boundary(len) {
        len -= 1;
    }
    let (head, tail) = buf.split_at_mut(len);
    head.copy_from_slice(&text.as_bytes()[..len]);
    tail.fill(0);
    len
}

/// Reads the text of `buf` up to its first NUL byte (all of it if it has
/// none). Bytes that are not valid UTF-8 (only a foreign writer produces
/// them) end the text there.
pub fn read_padded(buf: &[u8]) -> &str {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let bytes = &buf[..end];
    match std::str::from_utf8(bytes) {
        Ok(s) => s,
        // `valid_up_to` is a char boundary, so the prefix is valid UTF-8.
        Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or(""),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_text_is_nul_padded_and_reads_back() {
        let mut buf = [0xffu8; 8];
        assert_eq!(write_padded(&mut buf, "abc"), 3);
        assert_eq!(&buf, b"abc\0\0\0\0\0");
        assert_eq!(read_padded(&buf), "abc");
    }

    #[test]
    fn long_text_is_truncated_on_a_char_boundary() {
        let mut buf = [0u8; 5];
        // "é" takes two bytes: "abcé" is 5 bytes, "abcdé" would be 6.
        assert_eq!(write_padded(&mut buf, "abcdé"), 4);
        assert_eq!(read_padded(&buf), "abcd");
        assert_eq!(write_padded(&mut buf, "abcé!"), 5);
        assert_eq!(read_padded(&buf), "abcé");
        let mut buf = [0u8; 4];
        assert_eq!(write_padded(&mut buf, "°°°"), 4);
        assert_eq!(read_padded(&buf), "°°");
    }

    #[test]
    fn a_full_buffer_reads_whole_and_invalid_utf8_stops_the_text() {
        assert_eq!(read_padded(b"full"), "full");
        assert_eq!(read_padded(b"ok\xc3(\0"), "ok");
        assert_eq!(read_padded(b""), "");
    }
}
