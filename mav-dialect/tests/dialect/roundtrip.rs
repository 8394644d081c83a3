//! Every custom message (and the standard ones the sensor sends) survives encode -> decode in
//! MAVLink 2, and in MAVLink 1 where the id fits; frames fed one byte at a time and in chunks.

use propsonar_dialect::propsonar::{
    MavDistanceSensor, MavSensorOrientation, MavState, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA,
    PROPSONAR_DELAY_SERIES_DATA,
};
use propsonar_dialect::samples;
use propsonar_dialect::{
    encode, sensor_heartbeat, Decoder, EncodeError, FrameWriter, MavHeader, MavMessage,
    MavlinkVersion, Message, MAX_FRAME_LEN,
};

fn delay_series() -> PROPSONAR_DELAY_SERIES_DATA {
    let mut data = [0u8; 128];
    for (i, d) in data.iter_mut().enumerate() {
        *d = (i * 37 % 251) as u8;
    }
    PROPSONAR_DELAY_SERIES_DATA {
        time_boot_ms: 99_000,
        sample_rate_hz: 44_100,
        value_min: -0.25,
        value_max: 1.5,
        sequence: 65_535,
        first_lag: 12,
        lag_step: 3,
        total_len: 300,
        offset: 256,
        count: 44,
        data,
    }
}

fn distance_sensor() -> DISTANCE_SENSOR_DATA {
    DISTANCE_SENSOR_DATA {
        time_boot_ms: 5000,
        min_distance: 5,
        max_distance: 200,
        current_distance: 62,
        mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
        id: 3,
        orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_YAW_90,
        covariance: 4,
        horizontal_fov: 0.5,
        vertical_fov: 0.25,
        quaternion: [0.0; 4],
        signal_quality: 87,
    }
}

fn heartbeat() -> HEARTBEAT_DATA {
    sensor_heartbeat(MavState::MAV_STATE_ACTIVE)
}

fn messages() -> Vec<MavMessage> {
    vec![
        MavMessage::PROPSONAR_STATUS(samples::status()),
        MavMessage::PROPSONAR_DELAY_SERIES(delay_series()),
        MavMessage::DISTANCE_SENSOR(distance_sensor()),
        MavMessage::HEARTBEAT(heartbeat()),
    ]
}

fn header(sequence: u8) -> MavHeader {
    MavHeader { system_id: 1, component_id: 158, sequence }
}

#[test]
fn every_message_round_trips_in_v2_byte_by_byte() {
    for (i, msg) in messages().into_iter().enumerate() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let len = encode(MavlinkVersion::V2, header(i as u8), &msg, &mut buf).expect("encode");
        let mut decoder = Decoder::<MavMessage>::new();
        let mut out = Vec::new();
        for &b in &buf[..len] {
            out.extend(decoder.push(b));
        }
        assert_eq!(out.len(), 1, "{}: one event", msg.message_name());
        let frame = out.remove(0).expect("decoded");
        assert_eq!(frame.header, header(i as u8));
        assert_eq!(frame.version, MavlinkVersion::V2);
        assert!(!frame.signed);
        assert_eq!(frame.message, msg, "{}", msg.message_name());
        assert_eq!(decoder.stats().frames, 1);
        assert_eq!(decoder.buffered_len(), 0);
    }
}

#[test]
fn all_messages_in_one_chunk_decode_in_order() {
    let mut stream = Vec::new();
    let mut writer = FrameWriter::new(7, 158);
    for msg in messages() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        stream.extend_from_slice(writer.write(&msg, &mut buf).expect("encode"));
    }
    let mut decoder = Decoder::<MavMessage>::new();
    let frames: Vec<_> = decoder.feed(&stream).map(|r| r.expect("decoded")).collect();
    assert_eq!(frames.len(), messages().len());
    for (i, (frame, msg)) in frames.iter().zip(messages()).enumerate() {
        assert_eq!(frame.message, msg);
        assert_eq!(frame.header.sequence, i as u8, "FrameWriter numbers frames");
        assert_eq!(frame.header.system_id, 7);
    }
}

#[test]
fn v1_round_trips_for_8bit_ids_and_refuses_custom_ids() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let msg = MavMessage::DISTANCE_SENSOR(distance_sensor());
    let len = encode(MavlinkVersion::V1, header(9), &msg, &mut buf).expect("v1 encode");
    assert_eq!(buf[0], 0xFE);
    let mut decoder = Decoder::<MavMessage>::new();
    let frames: Vec<_> = decoder.feed(&buf[..len]).collect();
    let frame = frames.into_iter().next().expect("one event").expect("decoded");
    assert_eq!(frame.version, MavlinkVersion::V1);
    // MAVLink 1 has no extension fields: they come back zero.
    let DISTANCE_SENSOR_DATA { current_distance, signal_quality, horizontal_fov, .. } =
        match frame.message {
            MavMessage::DISTANCE_SENSOR(d) => d,
            other => panic!("unexpected {other:?}"),
        };
    assert_eq!((current_distance, signal_quality, horizontal_fov), (62, 0, 0.0));

    let status = MavMessage::PROPSONAR_STATUS(samples::status());
    assert_eq!(
        encode(MavlinkVersion::V1, header(0), &status, &mut buf),
        Err(EncodeError::MessageIdTooLargeForV1 { msg_id: 53_100 })
    );
}

#[test]
fn trailing_zeros_are_truncated_and_restored() {
    let mut msg = delay_series();
    msg.count = 10;
    msg.data[10..].fill(0);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(
        MavlinkVersion::V2,
        header(1),
        &MavMessage::PROPSONAR_DELAY_SERIES(msg.clone()),
        &mut buf,
    )
    .expect("encode");
    // 26 bytes of fixed fields + 10 data bytes, not 26 + 128 (MAVLink 2 payload truncation).
    assert_eq!(usize::from(buf[1]), 26 + 10);
    assert_eq!(len, 10 + 26 + 10 + 2);
    let mut decoder = Decoder::<MavMessage>::new();
    let frame = decoder.feed(&buf[..len]).next().expect("event").expect("decoded");
    assert_eq!(frame.message, MavMessage::PROPSONAR_DELAY_SERIES(msg));
}

#[test]
fn system_ids_above_255_are_refused() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let h = MavHeader { system_id: 300, component_id: 1, sequence: 0 };
    assert_eq!(
        encode(MavlinkVersion::V2, h, &MavMessage::HEARTBEAT(heartbeat()), &mut buf),
        Err(EncodeError::SystemIdTooLarge { system_id: 300 })
    );
}
