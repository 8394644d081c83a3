//! A DISTANCE_SENSOR MAVLink 2 frame written out byte by byte, with its CRC and CRC_EXTRA
//! computed here by hand (MAVLink's x25 CRC, bit for bit as in the spec), not by the crate.

use propsonar_dialect::propsonar::DISTANCE_SENSOR_DATA;
use propsonar_dialect::samples;
use propsonar_dialect::{
    encode, Decoder, MavHeader, MavMessage, MavlinkVersion, MessageData, MAX_FRAME_LEN,
};

/// DISTANCE_SENSOR from (default config, t = 1234 ms, 0.6234 m, quality 87, 4e-4 m^2, detected),
/// sysid 1, compid 158, sequence 7.
#[rustfmt::skip]
const GOLDEN: [u8; 51] = [
    0xFD,                   // STX (MAVLink 2)
    39,                     // payload length: 39, nothing truncated (signal_quality != 0 is last)
    0x00,                   // incompatibility flags: unsigned
    0x00,                   // compatibility flags
    7,                      // sequence
    1,                      // system id: the vehicle's
    158,                    // component id: MAV_COMP_ID_PERIPHERAL
    0x84, 0x00, 0x00,       // message id 132, 24-bit little endian
    // payload, fields in wire order (by size, then XML order; extensions last)
    0xD2, 0x04, 0x00, 0x00, // time_boot_ms = 1234
    0x05, 0x00,             // min_distance = 5 cm (0.05 m)
    0xC8, 0x00,             // max_distance = 200 cm (2 m)
    0x3E, 0x00,             // current_distance = 62 cm (0.6234 m rounded)
    0x01,                   // type = MAV_DISTANCE_SENSOR_ULTRASOUND
    0x00,                   // id = 0
    0x00,                   // orientation = MAV_SENSOR_ROTATION_NONE (forward)
    0x04,                   // covariance = 4 cm^2 (4e-4 m^2)
    0x00, 0x00, 0x00, 0x00, // horizontal_fov = 0 (unknown)          [extension]
    0x00, 0x00, 0x00, 0x00, // vertical_fov = 0 (unknown)            [extension]
    0x00, 0x00, 0x00, 0x00, // quaternion[0..4] = 0 (not custom)     [extension]
    0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00,
    87,                     // signal_quality = 87 %                 [extension]
    0xAB, 0x17,             // CRC 0x17AB, little endian (x25 over bytes 1..49, then CRC_EXTRA 85)
];

/// One step of MAVLink's CRC-16/MCRF4XX ("x25"), as crc_accumulate() in the MAVLink spec.
fn crc_accumulate(byte: u8, crc: u16) -> u16 {
    let mut tmp = byte ^ (crc & 0xFF) as u8;
    tmp ^= tmp << 4;
    let tmp = u16::from(tmp);
    (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)
}

fn x25(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF, |crc, &b| crc_accumulate(b, crc))
}

/// CRC_EXTRA from the message definition (MAVLink spec): x25 over "NAME ", then "type name " per
/// base field in wire order (extensions excluded), folded to a byte.
fn crc_extra(name: &str, fields: &[(&str, &str)]) -> u8 {
    let mut text = format!("{name} ");
    for (ty, field) in fields {
        text.push_str(&format!("{ty} {field} "));
    }
    let crc = x25(text.as_bytes());
    ((crc & 0xFF) ^ (crc >> 8)) as u8
}

#[test]
fn crc_extra_of_distance_sensor_is_85() {
    let extra = crc_extra(
        "DISTANCE_SENSOR",
        &[
            ("uint32_t", "time_boot_ms"),
            ("uint16_t", "min_distance"),
            ("uint16_t", "max_distance"),
            ("uint16_t", "current_distance"),
            ("uint8_t", "type"),
            ("uint8_t", "id"),
            ("uint8_t", "orientation"),
            ("uint8_t", "covariance"),
        ],
    );
    assert_eq!(extra, 85, "the value in MAVLink's C headers (MAVLINK_MSG_ID_DISTANCE_SENSOR_CRC)");
    assert_eq!(<DISTANCE_SENSOR_DATA as MessageData>::EXTRA_CRC, extra);
}

#[test]
fn golden_crc_matches_hand_computation() {
    let body = &GOLDEN[1..GOLDEN.len() - 2];
    let mut crc = x25(body);
    crc = crc_accumulate(85, crc);
    assert_eq!(crc.to_le_bytes(), [GOLDEN[49], GOLDEN[50]]);
}

#[test]
fn encoder_writes_the_golden_frame() {
    let msg = samples::distance_sensor();
    let header = MavHeader { system_id: 1, component_id: 158, sequence: 7 };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(MavlinkVersion::V2, header, &MavMessage::DISTANCE_SENSOR(msg), &mut buf)
        .expect("encode");
    assert_eq!(&buf[..len], &GOLDEN[..]);
}

#[test]
fn decoder_reads_the_golden_frame() {
    let mut decoder = Decoder::<MavMessage>::new();
    let frame = decoder.feed(&GOLDEN).next().expect("one event").expect("valid frame");
    assert_eq!(frame.header, MavHeader { system_id: 1, component_id: 158, sequence: 7 });
    let MavMessage::DISTANCE_SENSOR(d) = frame.message else { panic!("not DISTANCE_SENSOR") };
    assert_eq!(
        (d.current_distance, d.min_distance, d.max_distance, d.covariance, d.signal_quality),
        (62, 5, 200, 4, 87)
    );
}

#[test]
fn a_flipped_bit_fails_the_crc() {
    let mut bad = GOLDEN;
    bad[20] ^= 0x10;
    let mut decoder = Decoder::<MavMessage>::new();
    let events: Vec<_> = decoder.feed(&bad).collect();
    assert!(events.iter().all(Result::is_err));
    assert_eq!(decoder.stats().bad_crc, 1);
    assert_eq!(decoder.stats().frames, 0);
}
