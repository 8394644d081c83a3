//! The MAVLink checksum: CRC-16/MCRF4XX (X.25 polynomial, init 0xFFFF, no final xor), accumulated
//! over the header after the magic byte, the payload and the message's crc_extra byte.

/// Initial value of the MAVLink checksum (mavlink.io, "Checksum").
const CRC_INIT: u16 = 0xFFFF;

/// Accumulates one byte into an X.25 checksum (the reference `crc_accumulate` of the C library).
#[inline]
fn accumulate(crc: u16, byte: u8) -> u16 {
    let mut tmp = byte ^ (crc & 0xFF) as u8;
    tmp ^= tmp << 4;
    let tmp = u16::from(tmp);
    (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)
}

/// CRC-16/MCRF4XX of `data`.
pub fn crc_x25(data: &[u8]) -> u16 {
    data.iter().fold(CRC_INIT, |crc, &b| accumulate(crc, b))
}

/// The checksum a frame must carry: over `covered` (header without magic, then payload) and `crc_extra`.
pub fn frame_crc(covered: &[u8], crc_extra: u8) -> u16 {
    accumulate(crc_x25(covered), crc_extra)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_of_crc16_mcrf4xx() {
        // The catalogue check value of CRC-16/MCRF4XX over "123456789".
        assert_eq!(crc_x25(b"123456789"), 0x6F91);
    }

    #[test]
    fn heartbeat_v1_checksum() {
        // pymavlink-made HEARTBEAT v1 from 1/1: checksum E4 E1 (little endian), crc_extra 50.
        let frame = [
            0xFE, 0x09, 0x00, 0x01, 0x01, 0x00, 0x04, 0x00, 0x00, 0x00, 0x02, 0x03, 0x51, 0x03,
            0x03, 0xE4, 0xE1,
        ];
        assert_eq!(frame_crc(&frame[1..15], 50), 0xE1E4);
    }
}
