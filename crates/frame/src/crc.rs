//! CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, input and
//! output not reflected, no final XOR; check value of the ASCII string
//! `123456789`: 0x29B1 (the `crc` crate and the CRC catalogue call it
//! CRC-16/IBM-3740). Table-driven, the table built at compile time; the C
//! twin (`c/bbr_frame.c`) computes the same bit by bit.

/// The generator polynomial (x¹⁶ + x¹² + x⁵ + 1, the x¹⁶ implied).
pub const POLYNOMIAL: u16 = 0x1021;
/// The register's value before the first byte.
pub const INITIAL: u16 = 0xFFFF;

const TABLE: [u16; 256] = table();

const fn table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ POLYNOMIAL
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// Continues a CRC over `data` from the register value `crc` (start with
/// [`INITIAL`]), for bytes that arrive in pieces.
pub const fn crc16_update(mut crc: u16, data: &[u8]) -> u16 {
    let mut i = 0;
    while i < data.len() {
        let index = ((crc >> 8) as u8 ^ data[i]) as usize;
        crc = (crc << 8) ^ TABLE[index];
        i += 1;
    }
    crc
}

/// The CRC-16/CCITT-FALSE of `data`.
pub const fn crc16(data: &[u8]) -> u16 {
    crc16_update(INITIAL, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
        assert_eq!(crc16(b""), INITIAL);
    }

    #[test]
    fn in_pieces_is_the_same() {
        let whole = crc16(b"123456789");
        assert_eq!(crc16_update(crc16(b"1234"), b"56789"), whole);
    }

    /// The table against the bit-by-bit definition, for every byte after
    /// a few register values.
    #[test]
    fn table_matches_bitwise() {
        fn bitwise(mut crc: u16, byte: u8) -> u16 {
            crc ^= u16::from(byte) << 8;
            for _ in 0..8 {
                crc = if crc & 0x8000 != 0 {
                    (crc << 1) ^ POLYNOMIAL
                } else {
                    crc << 1
                };
            }
            crc
        }
        for start in [0x0000, 0xFFFF, 0x1234, 0x8001] {
            for byte in 0..=255u8 {
                assert_eq!(crc16_update(start, &[byte]), bitwise(start, byte));
            }
        }
    }
}
