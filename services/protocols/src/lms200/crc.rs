//! The SICK LMS-2xx CRC-16.

/// CRC-16 of an LMS telegram, computed over every byte from STX through the status byte.
///
/// This is the SICK algorithm exactly as the manufacturer's reference C gives it (sicktoolbox,
/// Player, USick): each step first shifts the register (XOR-ing polynomial 0x8005 when the top bit
/// falls out), then XORs in the 16-bit word `current byte | previous byte << 8`. It is *not* one of
/// the standard table CRCs, so no crc crate can replace it. The result goes on the wire little-endian.
///
/// It is linear: every single-bit error is detected (tested exhaustively on the real 732-byte
/// telegram), but some two-bit errors are not.
pub fn crc16(data: &[u8]) -> u16 {
    let mut crc: u16 = 0;
    let mut previous: u8 = 0;
    for &current in data {
        crc = if crc & 0x8000 != 0 {
            ((crc & 0x7fff) << 1) ^ 0x8005
        } else {
            crc << 1
        };
        crc ^= u16::from(current) | (u16::from(previous) << 8);
        previous = current;
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_published_stream_start_vector() {
        // 02 00 02 00 20 24 | 34 08 (escrowdis/fusion, many drivers).
        assert_eq!(crc16(&[0x02, 0x00, 0x02, 0x00, 0x20, 0x24]), 0x0834);
    }

    #[test]
    fn previous_byte_matters() {
        // A plain shift-register CRC would give the same value for both orders of equal-weight words;
        // this one mixes in the previous byte, so swapping two bytes changes it.
        assert_ne!(crc16(&[0x01, 0x02, 0x03]), crc16(&[0x02, 0x01, 0x03]));
    }

    #[test]
    fn empty_is_zero() {
        assert_eq!(crc16(&[]), 0);
    }
}
