//! Frame parsing and splitting on hand-annotated frames (made with pymavlink 2.4, common.xml),
//! partial reads, and seeded line noise.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

/// HEARTBEAT (id 0) v1 from 1/1: len 9, seq 0, custom_mode 4, type 2, autopilot 3, base_mode 0x51,
/// system_status 3, mavlink_version 3, crc E4 E1.
const HEARTBEAT_V1: [u8; 17] = [
    0xFE, 0x09, 0x00, 0x01, 0x01, 0x00, // magic len seq sys comp msgid
    0x04, 0x00, 0x00, 0x00, 0x02, 0x03, 0x51, 0x03, 0x03, // payload
    0xE4, 0xE1, // crc
];

/// The same HEARTBEAT as MAVLink 2.
const HEARTBEAT_V2: [u8; 21] = [
    0xFD, 0x09, 0x00, 0x00, 0x00, 0x01, 0x01, 0x00, 0x00, 0x00, // header, msgid 0
    0x04, 0x00, 0x00, 0x00, 0x02, 0x03, 0x51, 0x03, 0x03, // payload
    0x7E, 0x22, // crc
];

/// COMMAND_LONG (id 76) v2 from 255/190 to 1/158, command 400 (arm), param1 1; confirmation 0
/// trimmed, so len 0x20. target_system at payload offset 30, target_component at 31.
const COMMAND_LONG_V2: [u8; 44] = [
    0xFD, 0x20, 0x00, 0x00, 0x00, 0xFF, 0xBE, 0x4C, 0x00, 0x00, // header, msgid 76
    0x00, 0x00, 0x80, 0x3F, // param1 = 1.0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // params 2-4
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // params 5-7
    0x90, 0x01, // command 400
    0x01, 0x9E, // target_system 1, target_component 158
    0x0B, 0xD4, // crc
];

/// DISTANCE_SENSOR (id 132) v2 from 1/158, signed (incompat 0x01): 14-byte payload, crc, then the
/// 13-byte signature (link id 0, timestamp 1, 6 signature bytes).
const DISTANCE_SENSOR_SIGNED: [u8; 39] = [
    0xFD, 0x0E, 0x01, 0x00, 0x00, 0x01, 0x9E, 0x84, 0x00, 0x00, // header, signed, msgid 132
    0xE8, 0x03, 0x00, 0x00, 0x14, 0x00, 0x90, 0x01, 0x7B, 0x00, 0x01, 0x07, 0x00,
    0xFF, // payload
    0x45, 0x4B, // crc
    0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x4B, 0x53, 0xE2, 0xDE, 0x27, 0x14, // signature
];

/// crc_extra and target offsets of the messages above, as common.xml defines them.
pub(crate) fn literal_table() -> MessageTable {
    let plain = |crc_extra, v1_len, max_len| MessageInfo {
        crc_extra,
        target_system_offset: None,
        target_component_offset: None,
        v1_payload_len: Some(v1_len),
        max_payload_len: Some(max_len),
    };
    MessageTable::from_entries([
        (0, plain(50, 9, 9)),
        // DISTANCE_SENSOR: 14 base bytes, 25 of extensions.
        (132, plain(85, 14, 39)),
        (
            76,
            MessageInfo {
                crc_extra: 152,
                target_system_offset: Some(30),
                target_component_offset: Some(31),
                v1_payload_len: Some(33),
                max_payload_len: Some(33),
            },
        ),
    ])
}

fn table() -> &'static MessageTable {
    static TABLE: std::sync::OnceLock<MessageTable> = std::sync::OnceLock::new();
    TABLE.get_or_init(literal_table)
}

/// Feeds `bytes` in chunks of the given sizes (cycled) and collects every frame handed out.
fn split_in_chunks(bytes: &[u8], chunk_sizes: &[usize]) -> (Vec<Vec<u8>>, SplitterStats) {
    let mut splitter = FrameSplitter::new();
    let mut frames = Vec::new();
    let mut rest = bytes;
    for &size in chunk_sizes.iter().cycle() {
        if rest.is_empty() {
            break;
        }
        let (chunk, tail) = rest.split_at(size.min(rest.len()));
        rest = tail;
        splitter.push(chunk);
        while let Some(frame) = splitter.next_frame(table(), false) {
            frames.push(frame.bytes().to_vec());
        }
    }
    (frames, splitter.stats())
}

#[test]
fn header_fields_of_v1_and_v2() {
    let v1 = FrameHeader::parse(&HEARTBEAT_V1).expect("v1 header");
    assert_eq!(
        (v1.version, v1.payload_len, v1.sysid, v1.compid, v1.msg_id),
        (MavVersion::V1, 9, 1, 1, 0)
    );
    assert_eq!(v1.frame_len(), HEARTBEAT_V1.len());
    let v2 = FrameHeader::parse(&COMMAND_LONG_V2).expect("v2 header");
    assert_eq!((v2.version, v2.sysid, v2.compid, v2.msg_id), (MavVersion::V2, 255, 190, 76));
    assert_eq!(v2.frame_len(), COMMAND_LONG_V2.len());
    let signed = FrameHeader::parse(&DISTANCE_SENSOR_SIGNED).expect("signed header");
    assert!(signed.is_signed());
    assert_eq!(signed.frame_len(), DISTANCE_SENSOR_SIGNED.len());
}

#[test]
fn whole_frames_parse_and_give_their_target() {
    for bytes in [&HEARTBEAT_V1[..], &HEARTBEAT_V2, &DISTANCE_SENSOR_SIGNED] {
        let frame = Frame::parse(bytes, table()).expect("valid frame");
        assert!(frame.is_checked());
        assert_eq!(frame.target(), None);
        assert_eq!(frame.bytes(), bytes);
    }
    let command = Frame::parse(&COMMAND_LONG_V2, table()).expect("valid command");
    assert_eq!(command.target(), Some(Target { system: 1, component: 158 }));
}

#[test]
fn trimmed_target_fields_read_as_zero() {
    // COMMAND_LONG to 0/0 (broadcast): MAVLink 2 trims both target bytes and the confirmation.
    let mut payload = COMMAND_LONG_V2[10..40].to_vec();
    let mut frame = vec![0xFD, 30, 0, 0, 0, 0xFF, 0xBE, 0x4C, 0, 0];
    frame.append(&mut payload);
    let crc = frame_crc(&frame[1..], 152);
    frame.extend_from_slice(&crc.to_le_bytes());
    let parsed = Frame::parse(&frame, table()).expect("valid trimmed frame");
    assert_eq!(parsed.target(), Some(Target { system: 0, component: 0 }));
}

#[test]
fn bad_frames_are_rejected_with_the_reason() {
    let mut corrupt = HEARTBEAT_V2;
    corrupt[12] ^= 0x40;
    assert_eq!(Frame::parse(&corrupt, table()).err(), Some(FrameError::BadCrc { msg_id: 0 }));
    assert_eq!(
        Frame::parse(&HEARTBEAT_V2[..20], table()).err(),
        Some(FrameError::Truncated { needed: 21, got: 20 })
    );
    let mut longer = HEARTBEAT_V2.to_vec();
    longer.push(0);
    assert_eq!(
        Frame::parse(&longer, table()).err(),
        Some(FrameError::TrailingBytes { expected: 21, got: 22 })
    );
    let mut flags = HEARTBEAT_V2;
    flags[2] = 0x02;
    assert_eq!(Frame::parse(&flags, table()).err(), Some(FrameError::UnsupportedFlags(0x02)));
    assert_eq!(Frame::parse(&[0x55, 0x01], table()).err(), Some(FrameError::BadMagic(0x55)));
}

#[test]
fn splitter_reassembles_frames_from_any_chunking() {
    let stream: Vec<u8> =
        [&HEARTBEAT_V1[..], &COMMAND_LONG_V2, &DISTANCE_SENSOR_SIGNED, &HEARTBEAT_V2].concat();
    // One byte at a time, BlockyReader-like alternation of 0/1/7 byte reads, then everything at once.
    for chunks in [&[1usize][..], &[0, 1, 7], &[3, 50], &[stream.len()]] {
        let chunks: Vec<usize> = chunks.iter().map(|&c| c.max(1)).collect();
        let (frames, stats) = split_in_chunks(&stream, &chunks);
        assert_eq!(frames.len(), 4, "chunks {chunks:?}");
        assert_eq!(frames.concat(), stream, "chunks {chunks:?}");
        assert_eq!(stats, SplitterStats { frames: 4, ..SplitterStats::default() });
    }
}

#[test]
fn corrupt_frame_costs_only_itself() {
    let mut damaged = COMMAND_LONG_V2;
    damaged[20] ^= 0xFF;
    let stream: Vec<u8> = [&HEARTBEAT_V1[..], &damaged, &HEARTBEAT_V2].concat();
    let (frames, stats) = split_in_chunks(&stream, &[5]);
    assert_eq!(frames, vec![HEARTBEAT_V1.to_vec(), HEARTBEAT_V2.to_vec()]);
    assert_eq!(stats.bad_crc, 1);
    assert_eq!(stats.garbage_bytes, damaged.len() as u64);
}

#[test]
fn datagram_tail_is_not_waited_for() {
    // A datagram with a frame, then a truncated frame whose bytes hide a whole heartbeat.
    let mut datagram = HEARTBEAT_V1.to_vec();
    datagram.extend_from_slice(&COMMAND_LONG_V2[..12]);
    datagram.extend_from_slice(&HEARTBEAT_V2);
    let mut splitter = FrameSplitter::new();
    splitter.push(&datagram);
    let mut frames = Vec::new();
    while let Some(frame) = splitter.next_frame(table(), true) {
        frames.push(frame.bytes().to_vec());
    }
    assert_eq!(frames, vec![HEARTBEAT_V1.to_vec(), HEARTBEAT_V2.to_vec()]);
    assert_eq!(splitter.pending(), 0);
}

/// A v2 frame with a message id outside the table (a vendor message): checksum over crc_extra 0.
fn unknown_frame(msg_id: u32, payload: &[u8]) -> Vec<u8> {
    let id = msg_id.to_le_bytes();
    let mut frame = vec![0xFD, payload.len() as u8, 0, 0, 7, 1, 1, id[0], id[1], id[2]];
    frame.extend_from_slice(payload);
    let crc = frame_crc(&frame[1..], 0);
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

#[test]
fn unknown_ids_pass_unchecked_when_framed_cleanly() {
    let vendor = unknown_frame(42_000, &[1, 2, 3, 4]);
    let stream: Vec<u8> = [&HEARTBEAT_V1[..], &vendor, &HEARTBEAT_V2, &vendor].concat();
    let (frames, stats) = split_in_chunks(&stream, &[stream.len()]);
    assert_eq!(frames.concat(), stream);
    assert_eq!((stats.frames, stats.unchecked), (4, 2));
    let parsed = Frame::parse(&vendor, table()).expect("unknown ids parse");
    assert!(!parsed.is_checked());
    assert_eq!(parsed.target(), None);
}

#[test]
fn false_start_with_unknown_id_cannot_swallow_a_real_frame() {
    // Noise: a v1 magic announcing 9 payload bytes with an unknown id (200 is not in the table)
    // right before a real heartbeat: the 17-byte false frame would cover the heartbeat's start.
    let noise = [0xFE, 0x09, 0x00, 0x05, 0x05, 200];
    let stream: Vec<u8> = [&noise[..], &HEARTBEAT_V2, &HEARTBEAT_V1].concat();
    for chunks in [&[1usize][..], &[stream.len()]] {
        let (frames, stats) = split_in_chunks(&stream, chunks);
        assert_eq!(frames, vec![HEARTBEAT_V2.to_vec(), HEARTBEAT_V1.to_vec()], "{chunks:?}");
        assert_eq!(stats.unchecked, 0);
        assert_eq!(stats.garbage_bytes, noise.len() as u64);
    }
}

#[test]
fn false_start_does_not_hold_back_the_last_frame_of_a_stream() {
    // Noise announcing a 255-byte payload, then the last frame before the line goes quiet.
    let noise = [0xFD, 0xFF, 0x00, 0x00, 0x00, 0x01, 0x01, 0x00, 0x00, 0x00];
    let stream: Vec<u8> = [&noise[..], &HEARTBEAT_V2].concat();
    for chunks in [&[1usize][..], &[stream.len()]] {
        let (frames, _) = split_in_chunks(&stream, chunks);
        assert_eq!(frames, vec![HEARTBEAT_V2.to_vec()], "{chunks:?}");
    }
}

#[test]
fn seeded_line_noise_costs_only_the_damaged_frames() {
    const SEED: u64 = 0x5EED_0006;
    const FRAMES: usize = 2000;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let catalogue: [&[u8]; 4] =
        [&HEARTBEAT_V1, &HEARTBEAT_V2, &COMMAND_LONG_V2, &DISTANCE_SENSOR_SIGNED];
    let mut stream = Vec::new();
    let mut intact = Vec::new();
    let mut damaged = 0;
    for _ in 0..FRAMES {
        // Random garbage between frames (no magic bytes in it half of the time).
        let garbage_len = rng.gen_range(0..40);
        for _ in 0..garbage_len {
            stream.push(rng.gen());
        }
        let mut frame = catalogue[rng.gen_range(0..catalogue.len())].to_vec();
        // One frame in ten gets a byte overwritten (a damaged frame).
        if rng.gen_bool(0.1) {
            let at = rng.gen_range(0..frame.len());
            frame[at] ^= rng.gen_range(1..=255u8);
            damaged += 1;
        } else {
            intact.push(frame.clone());
        }
        stream.extend_from_slice(&frame);
    }
    let chunk_sizes: Vec<usize> = (0..64).map(|_| rng.gen_range(1..300)).collect();
    let (frames, stats) = split_in_chunks(&stream, &chunk_sizes);
    let checked: Vec<Vec<u8>> = frames
        .into_iter()
        .filter(|f| Frame::parse(f, table()).is_ok_and(|f| f.is_checked()))
        .collect();
    // Every intact frame comes out, in order; a damaged frame may come out only if the damage
    // left it valid (a flipped bit in the signature block, which the router does not check).
    let mut expected = intact.iter();
    let mut next = expected.next();
    for frame in &checked {
        if Some(frame) == next {
            next = expected.next();
        }
    }
    assert!(
        next.is_none(),
        "seed {SEED:#x}: an intact frame was lost ({} of {} out)",
        checked.len(),
        intact.len()
    );
    assert!(checked.len() <= intact.len() + damaged, "seed {SEED:#x}: noise made up frames");
    assert!(stats.garbage_bytes > 0 && stats.bad_crc > 0, "seed {SEED:#x}: {stats:?}");
}

#[test]
fn dialect_table_matches_common_xml() {
    let table = MessageTable::propsonar();
    assert!(table.len() > 200, "common.xml has over 200 messages, got {}", table.len());
    assert_eq!(
        table.get(0),
        Some(MessageInfo {
            crc_extra: 50,
            target_system_offset: None,
            target_component_offset: None,
            v1_payload_len: Some(9),
            max_payload_len: Some(9),
        })
    );
    // COMMAND_LONG: target_system/target_component after 7 floats and the u16 command.
    assert_eq!(table.get(76), literal_table().get(76));
    assert_eq!(table.get(132).map(|i| (i.crc_extra, i.target_system_offset)), Some((85, None)));
    // COMMAND_ACK: target fields are MAVLink 2 extensions after result_param2 (offsets 8 and 9).
    assert_eq!(
        table.get(77).map(|i| (i.crc_extra, i.target_system_offset, i.target_component_offset)),
        Some((143, Some(8), Some(9)))
    );
    // MANUAL_CONTROL names its target field `target` (offset 10, after four i16 and buttons u16).
    assert_eq!(table.get(69).and_then(|i| i.target_system_offset), Some(10));
    assert_eq!(table.get(69).and_then(|i| i.target_component_offset), None);
}
