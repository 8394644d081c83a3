//! The byte-fed decoder on hostile input: seeded garbage between frames, every split point,
//! corrupted CRCs, signed frames, unsupported flags, unknown ids, payloads that do not parse.

use propsonar_dialect::frame::{frame_crc, HEADER_LEN_V2, IFLAG_SIGNED, SIGNATURE_LEN};
use propsonar_dialect::propsonar::{MavState, HEARTBEAT_DATA, PARAM_REQUEST_READ_DATA};
use propsonar_dialect::{
    distance_sensor_from_estimate, encode, sensor_heartbeat, DecodeError, Decoder,
    DistanceSensorConfig, MavHeader, MavMessage, MavlinkVersion, MessageData, MAX_FRAME_LEN,
};

/// Seed of the garbage generator; printed by every assertion that depends on it.
const SEED: u64 = 0x5EED_D1A1_EC70;

/// xorshift64*: deterministic bytes without a dependency.
struct Rng(u64);

impl Rng {
    fn next_u8(&mut self) -> u8 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
    }
}

fn heartbeat(custom_mode: u32) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        ..sensor_heartbeat(MavState::MAV_STATE_ACTIVE)
    })
}

fn frame(msg: &MavMessage, sequence: u8) -> Vec<u8> {
    let header = MavHeader { system_id: 1, component_id: 158, sequence };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(MavlinkVersion::V2, header, msg, &mut buf).expect("encode");
    buf[..len].to_vec()
}

/// Rewrites the CRC of a MAVLink 2 frame after its header or payload was patched.
fn fix_crc(bytes: &mut [u8], crc_extra: u8) {
    let crc_at = HEADER_LEN_V2 + usize::from(bytes[1]);
    let crc = frame_crc(&bytes[1..crc_at], crc_extra);
    bytes[crc_at..crc_at + 2].copy_from_slice(&crc.to_le_bytes());
}

fn sample_messages() -> Vec<MavMessage> {
    (0..40)
        .map(|i| {
            if i % 2 == 0 {
                heartbeat(i)
            } else {
                MavMessage::DISTANCE_SENSOR(distance_sensor_from_estimate(
                    &DistanceSensorConfig::default(),
                    i * 50,
                    0.1 + i as f32 * 0.04,
                    (i * 2) as u8,
                    1.0e-4,
                    true,
                ))
            }
        })
        .collect()
}

fn decode_all(decoder: &mut Decoder, bytes: &[u8]) -> Vec<MavMessage> {
    decoder.feed(bytes).filter_map(Result::ok).map(|f| f.message).collect()
}

#[test]
fn resyncs_after_seeded_garbage_and_finds_every_frame() {
    let mut rng = Rng(SEED);
    let messages = sample_messages();
    let mut stream = Vec::new();
    let mut garbage_stx = 0;
    for (i, msg) in messages.iter().enumerate() {
        // 0..=300 garbage bytes, with plenty of fake STX markers
        let n = usize::from(rng.next_u8()) + usize::from(rng.next_u8() % 46);
        for _ in 0..n {
            let b = match rng.next_u8() % 8 {
                0 => 0xFD,
                1 => 0xFE,
                _ => rng.next_u8(),
            };
            garbage_stx += usize::from(b == 0xFD || b == 0xFE);
            stream.push(b);
        }
        stream.extend(frame(msg, i as u8));
    }
    assert!(garbage_stx > 100, "seed {SEED:#x}: the garbage must contain fake STX bytes");
    let mut decoder = Decoder::new();
    let mut decoded = Vec::new();
    // odd-sized chunks, so candidates straddle feeds
    for chunk in stream.chunks(37) {
        decoded.extend(decode_all(&mut decoder, chunk));
    }
    // a fake STX shortly before the last frame may still be waiting for bytes: end of input
    decoded.extend(decoder.flush().filter_map(Result::ok).map(|f| f.message));
    assert_eq!(decoder.buffered_len(), 0);
    assert_eq!(decoded, messages, "seed {SEED:#x}");
    let stats = decoder.stats();
    assert_eq!(stats.frames, messages.len() as u32);
    assert!(stats.skipped_bytes > 0);
    assert!(stats.unknown_message + stats.bad_crc + stats.unsupported_flags > 0);
}

#[test]
fn every_split_point_gives_the_same_frames() {
    let mut stream = frame(&heartbeat(1), 0);
    stream.extend(frame(&sample_messages()[1], 1));
    let whole = decode_all(&mut Decoder::new(), &stream);
    assert_eq!(whole.len(), 2);
    for split in 0..=stream.len() {
        let mut decoder = Decoder::new();
        let mut got = decode_all(&mut decoder, &stream[..split]);
        got.extend(decode_all(&mut decoder, &stream[split..]));
        assert_eq!(got, whole, "split at {split}");
    }
}

#[test]
fn counts_each_corrupted_frame_once_and_keeps_the_rest() {
    let messages: Vec<MavMessage> = (0..10).map(heartbeat).collect();
    let mut stream = Vec::new();
    let corrupt = [2usize, 5, 9];
    for (i, msg) in messages.iter().enumerate() {
        let mut f = frame(msg, i as u8);
        // precondition for an exact count: no STX byte inside the frame after its own
        assert!(f[1..].iter().all(|&b| b != 0xFD && b != 0xFE), "frame {i}: {f:02x?}");
        if corrupt.contains(&i) {
            f[HEADER_LEN_V2] ^= 0x01;
        }
        stream.extend(f);
    }
    let mut decoder = Decoder::new();
    let events: Vec<_> = decoder.feed(&stream).collect();
    let errors: Vec<_> = events.iter().filter_map(|e| e.as_ref().err()).collect();
    assert_eq!(errors, vec![&DecodeError::BadCrc { msg_id: 0 }; 3]);
    assert_eq!(decoder.stats().bad_crc, 3);
    let good: Vec<MavMessage> =
        events.into_iter().filter_map(Result::ok).map(|f| f.message).collect();
    let expected: Vec<MavMessage> = messages
        .into_iter()
        .enumerate()
        .filter(|(i, _)| !corrupt.contains(i))
        .map(|(_, m)| m)
        .collect();
    assert_eq!(good, expected);
}

#[test]
fn signed_frames_decode_and_are_marked() {
    let mut f = frame(&heartbeat(7), 3);
    f[2] = IFLAG_SIGNED;
    fix_crc(&mut f, <HEARTBEAT_DATA as MessageData>::EXTRA_CRC);
    f.extend([0x11u8; SIGNATURE_LEN]); // link id, timestamp, signature (not verified)
    f.extend(frame(&heartbeat(8), 4));
    let mut decoder = Decoder::new();
    let frames: Vec<_> = decoder.feed(&f).map(|e| e.expect("valid")).collect();
    assert_eq!(frames.len(), 2);
    assert!(frames[0].signed);
    assert!(!frames[1].signed);
    assert_eq!(frames[0].message, heartbeat(7));
}

#[test]
fn unsupported_incompatibility_flags_are_dropped() {
    let mut f = frame(&heartbeat(1), 0);
    f[2] = 0x02; // not defined by the MAVLink 2 spec (rust-mavlink's 32-bit sysid extension)
    fix_crc(&mut f, <HEARTBEAT_DATA as MessageData>::EXTRA_CRC);
    f.extend(frame(&heartbeat(2), 1));
    let mut decoder = Decoder::new();
    let events: Vec<_> = decoder.feed(&f).collect();
    assert_eq!(events[0], Err(DecodeError::UnsupportedFlags { flags: 0x02 }));
    assert_eq!(decode_all(&mut Decoder::new(), &f), vec![heartbeat(2)]);
}

#[test]
fn unknown_message_ids_are_reported_and_skipped() {
    let mut f = frame(&heartbeat(1), 0);
    f[7..10].copy_from_slice(&[0x60, 0xEA, 0x00]); // id 60000: storm32, not in this dialect
    f.extend(frame(&heartbeat(2), 1));
    let mut decoder = Decoder::new();
    let events: Vec<_> = decoder.feed(&f).collect();
    assert_eq!(events[0], Err(DecodeError::UnknownMessage { msg_id: 60_000 }));
    assert_eq!(events.last().cloned().map(|e| e.map(|f| f.message)), Some(Ok(heartbeat(2))));
    assert!(decoder.stats().unknown_message >= 1);
}

#[test]
fn payloads_that_do_not_parse_are_typed_errors() {
    let mut f = frame(&heartbeat(1), 0);
    // HEARTBEAT payload: custom_mode u32, type, autopilot, base_mode, system_status, version
    f[HEADER_LEN_V2 + 7] = 200; // system_status outside MAV_STATE
    fix_crc(&mut f, <HEARTBEAT_DATA as MessageData>::EXTRA_CRC);
    let mut decoder = Decoder::new();
    let events: Vec<_> = decoder.feed(&f).collect();
    assert_eq!(events, vec![Err(DecodeError::InvalidPayload { msg_id: 0 })]);
    assert_eq!(decoder.stats().invalid_payload, 1);
    assert_eq!(decoder.buffered_len(), 0, "the frame is consumed");
}

#[test]
fn a_request_from_a_ground_station_decodes() {
    let msg = MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 158,
        param_id: propsonar_dialect::params::METHOD.param_id().into(),
    });
    let bytes = frame(&msg, 9);
    assert_eq!(decode_all(&mut Decoder::new(), &bytes), vec![msg]);
}

#[test]
fn flush_gives_up_a_pending_candidate_and_finds_the_frame_behind_it() {
    // a fake STX claiming a 200-byte ENCAPSULATED_DATA (at most 255 bytes)... then a real, short
    // frame
    let mut stream = vec![0xFD, 200, 0, 0, 0, 1, 1, 131, 0, 0];
    stream.extend(frame(&heartbeat(5), 0));
    let mut decoder = Decoder::new();
    assert!(decoder.feed(&stream).next().is_none(), "the fake candidate waits for 212 bytes");
    let flushed: Vec<_> = decoder.flush().collect();
    assert_eq!(flushed.len(), 1);
    assert_eq!(flushed[0].as_ref().map(|f| &f.message), Ok(&heartbeat(5)));
    assert_eq!(decoder.buffered_len(), 0);
}
