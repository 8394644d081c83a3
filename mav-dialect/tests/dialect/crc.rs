//! The frame checksum (`frame_crc`, table-free) against mavlink-core's table-driven
//! `calculate_crc` and the published CRC-16/MCRF4XX check value.

use propsonar_dialect::frame::frame_crc;
use propsonar_dialect::mavlink_core::calculate_crc;

/// xorshift bytes, fixed seed.
fn bytes(len: usize, seed: &mut u64) -> Vec<u8> {
    (0..len)
        .map(|_| {
            *seed ^= *seed << 13;
            *seed ^= *seed >> 7;
            *seed ^= *seed << 17;
            (*seed >> 24) as u8
        })
        .collect()
}

#[test]
fn frame_crc_equals_mavlink_core_for_every_length_and_crc_extra() {
    let mut seed = 0x00C0_FFEE_u64;
    for len in 0..=300 {
        let data = bytes(len, &mut seed);
        for crc_extra in [0u8, 1, 50, 0x7F, 0x80, 0xFF, data.first().copied().unwrap_or(3)] {
            assert_eq!(
                frame_crc(&data, crc_extra),
                calculate_crc(&data, crc_extra),
                "{len} bytes, crc_extra {crc_extra}"
            );
        }
    }
    for fill in [0x00u8, 0xFE, 0xFD, 0xFF] {
        let data = vec![fill; 280];
        assert_eq!(frame_crc(&data, 0xA5), calculate_crc(&data, 0xA5), "280 x {fill:#04x}");
    }
}

#[test]
fn frame_crc_over_the_check_string_is_the_published_check_value() {
    // CRC-16/MCRF4XX of "123456789" is 0x6F91 (the CRC catalogue's check value); the last byte
    // goes in as the crc_extra.
    assert_eq!(frame_crc(b"12345678", b'9'), 0x6F91);
}
