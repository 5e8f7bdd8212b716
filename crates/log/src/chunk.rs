//! A chunk's records, read with bounded memory from a file that may be damaged.
//!
//! mcap's own chunk reader trusts the lengths it decompresses: one flipped
//! bit in a chunk's compressed data can make a record's length read as
//! 7·10¹⁸ bytes, which the reader then reserves, and the process aborts
//! (found by `replay.rs`'s bit-flip test in CI). Here the chunk is
//! decompressed first, never to more than its header's uncompressed size
//! and never beyond [`MAX_CHUNK_BYTES`], its CRC checked, and only then are
//! its records parsed, by a reader whose record length is limited to the
//! decompressed bytes. Every failure is a reason string: the caller counts
//! the chunk as bad and goes on.

use mcap::records::{ChunkHeader, Record};
use std::io::Read;

/// The most a chunk may decompress to \[bytes\]. bbr's writer ends a chunk
/// every 0.9 s (about 0.5 MB at 200 Hz); a header claiming more than this
/// is damage, not data.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// The chunk's records, decompressed and checked.
pub fn records(header: &ChunkHeader, data: &[u8]) -> Result<Vec<Record<'static>>, String> {
    let bytes = decompress(header, data)?;
    let mut out = Vec::new();
    for r in mcap::read::LinearReader::sans_magic(&bytes) {
        out.push(r.map_err(|e| e.to_string())?.into_owned());
    }
    Ok(out)
}

/// The chunk's uncompressed bytes, checked against its header's size and
/// CRC.
pub fn decompress(header: &ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    let size = header.uncompressed_size;
    if size > MAX_CHUNK_BYTES {
        return Err(format!(
            "the chunk's header says it holds {size} bytes, more than the {MAX_CHUNK_BYTES} a chunk may"
        ));
    }
    let compressed = usize::try_from(header.compressed_size)
        .ok()
        .and_then(|n| data.get(..n))
        .ok_or_else(|| {
            format!(
                "the chunk's header says {} compressed bytes, the record holds {}",
                header.compressed_size,
                data.len()
            )
        })?;
    let mut bytes = Vec::new();
    match header.compression.as_str() {
        "" => bytes.extend_from_slice(compressed),
        "zstd" => {
            let decoder =
                zstd::stream::read::Decoder::new(compressed).map_err(|e| format!("zstd: {e}"))?;
            // One byte more than the header says, to see a chunk that holds more.
            decoder
                .take(size + 1)
                .read_to_end(&mut bytes)
                .map_err(|e| format!("zstd: {e}"))?;
        }
        other => {
            return Err(format!(
                "compression '{other}' is not one bbr reads (bbr writes zstd)"
            ));
        }
    }
    if bytes.len() as u64 != size {
        return Err(format!(
            "the chunk decompresses to {}{} bytes, its header says {size}",
            bytes.len(),
            if bytes.len() as u64 > size {
                " or more"
            } else {
                ""
            }
        ));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&bytes);
        if crc != header.uncompressed_crc {
            return Err(format!(
                "the chunk's CRC is {crc:#010x}, its header says {:#010x}",
                header.uncompressed_crc
            ));
        }
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(size: u64, compressed: u64, compression: &str, crc: u32) -> ChunkHeader {
        ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: size,
            uncompressed_crc: crc,
            compression: compression.to_string(),
            compressed_size: compressed,
        }
    }

    #[test]
    fn a_header_claiming_more_than_the_bound_is_refused_before_any_allocation() {
        let e = decompress(&header(u64::MAX, 0, "zstd", 0), &[]).unwrap_err();
        assert!(e.contains("more than the"), "{e}");
    }

    #[test]
    fn a_zstd_chunk_reads_back_and_a_wrong_size_or_crc_is_named() {
        let plain = b"0123456789abcdef".repeat(100);
        let z = zstd::bulk::compress(&plain, 3).unwrap();
        let crc = crc32fast::hash(&plain);
        let n = plain.len() as u64;
        let zn = z.len() as u64;
        assert_eq!(decompress(&header(n, zn, "zstd", crc), &z).unwrap(), plain);
        let short = decompress(&header(n - 1, zn, "zstd", crc), &z).unwrap_err();
        assert!(short.contains("or more"), "{short}");
        let long = decompress(&header(n + 1, zn, "zstd", crc), &z).unwrap_err();
        assert!(
            long.contains(&format!("its header says {}", n + 1)),
            "{long}"
        );
        let bad_crc = decompress(&header(n, zn, "zstd", crc ^ 1), &z).unwrap_err();
        assert!(bad_crc.contains("CRC"), "{bad_crc}");
        let past = decompress(&header(n, zn + 1, "zstd", crc), &z).unwrap_err();
        assert!(past.contains("compressed bytes"), "{past}");
        let lz4 = decompress(&header(n, zn, "lz4", crc), &z).unwrap_err();
        assert!(lz4.contains("'lz4'"), "{lz4}");
    }

    #[test]
    fn a_record_length_beyond_the_chunk_is_an_error_not_an_allocation() {
        // A message record whose length field says 2^62 bytes.
        let mut plain = vec![mcap::records::op::MESSAGE];
        plain.extend_from_slice(&(1u64 << 62).to_le_bytes());
        plain.extend_from_slice(&[0; 32]);
        let n = plain.len() as u64;
        let h = header(n, n, "", crc32fast::hash(&plain));
        assert!(records(&h, &plain).is_err());
    }
}
