//! The linear scanner on hostile streams: 1 MB of magic bytes (0xFE, 0xFD, alternating) and seeded
//! random bytes with valid frames interleaved; every valid frame is found, the work stays within
//! `MAX_STEPS_PER_BYTE` per byte (magic-byte floods a couple of steps per byte: their headers are
//! impossible, no checksum is computed), and the output matches a naive rescan-everything
//! reference.

use propsonar_dialect::frame::{frame_crc, HEADER_LEN_V2, IFLAG_SIGNED, SIGNATURE_LEN};
use propsonar_dialect::frame_view::{is_magic, payload_len_possible, Header};
use propsonar_dialect::propsonar::{MavState, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA};
use propsonar_dialect::scanner::{Rejection, MAX_STEPS_PER_BYTE};
use propsonar_dialect::{
    distance_sensor_from_estimate, encode, sensor_heartbeat, CrcExtras, DialectCrcExtras,
    DistanceSensorConfig, MavHeader, MavMessage, MavlinkVersion, MessageData, ScanPolicy, Scanned,
    Scanner, MAX_FRAME_LEN,
};

/// Seed of every random stream here; printed by the assertions that depend on it.
const SEED: u64 = 0x5CA7_7E55_0001;
/// The hostile streams are this long.
const MEGABYTE: usize = 1 << 20;
/// Chunk size of the big streams (a socket read).
const CHUNK_LEN: usize = 4096;

const EXTRAS: DialectCrcExtras<MavMessage> = DialectCrcExtras::new();

/// xorshift64*: deterministic bytes without a dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn next_u8(&mut self) -> u8 {
        (self.next_u64() >> 56) as u8
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn encoded(message: &MavMessage, version: MavlinkVersion, sequence: u8) -> Vec<u8> {
    let header = MavHeader { system_id: 1, component_id: 158, sequence };
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = encode(version, header, message, &mut buf).expect("encode");
    buf[..len].to_vec()
}

/// A few real frames: v1 and v2 heartbeats, a DISTANCE_SENSOR, a signed heartbeat.
fn catalogue(sequence: u8) -> Vec<Vec<u8>> {
    let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: u32::from(sequence),
        ..sensor_heartbeat(MavState::MAV_STATE_ACTIVE)
    });
    let distance = MavMessage::DISTANCE_SENSOR(distance_sensor_from_estimate(
        &DistanceSensorConfig::default(),
        u32::from(sequence) * 50,
        0.5,
        80,
        1.0e-4,
        true,
    ));
    let mut signed = encoded(&heartbeat, MavlinkVersion::V2, sequence);
    signed[2] = IFLAG_SIGNED;
    let crc_at = HEADER_LEN_V2 + usize::from(signed[1]);
    let crc = frame_crc(&signed[1..crc_at], <HEARTBEAT_DATA as MessageData>::EXTRA_CRC);
    signed[crc_at..crc_at + 2].copy_from_slice(&crc.to_le_bytes());
    signed.extend([0x5A; SIGNATURE_LEN]);
    vec![
        encoded(&heartbeat, MavlinkVersion::V1, sequence),
        encoded(&heartbeat, MavlinkVersion::V2, sequence),
        encoded(&distance, MavlinkVersion::V2, sequence),
        signed,
    ]
}

/// Everything the scanner hands out for `stream` pushed as fast as it takes it, end of input at
/// the end; and the scanner afterwards.
fn scan(policy: ScanPolicy, stream: &[u8]) -> (Vec<(Vec<u8>, bool)>, Scanner) {
    let mut scanner = Scanner::new(policy);
    let mut frames = Vec::new();
    let mut rest = stream;
    loop {
        let taken = scanner.push(rest);
        rest = &rest[taken..];
        let end_of_input = rest.is_empty();
        while let Some(event) = scanner.next(&EXTRAS, end_of_input) {
            if let Scanned::Frame { frame, checked } = event {
                frames.push((frame.as_bytes().to_vec(), checked));
            }
        }
        if rest.is_empty() {
            break;
        }
    }
    assert_eq!(scanner.pending(), 0, "end of input leaves nothing pending");
    (frames, scanner)
}

/// Feeds in pieces of `chunk` bytes, resolving only at the very end.
fn scan_chunked(
    policy: ScanPolicy,
    stream: &[u8],
    chunk: usize,
) -> (Vec<(Vec<u8>, bool)>, Scanner) {
    let mut scanner = Scanner::new(policy);
    let mut frames = Vec::new();
    let pieces: Vec<&[u8]> = stream.chunks(chunk.max(1)).collect();
    for (i, piece) in pieces.iter().enumerate() {
        push_and_drain(&mut scanner, piece, i + 1 == pieces.len(), &mut frames);
    }
    assert_eq!(scanner.pending(), 0, "end of input leaves nothing pending");
    (frames, scanner)
}

/// Pushes all of `piece`, taking the frames out between pushes; `last`: the end of input is at
/// its end.
fn push_and_drain(
    scanner: &mut Scanner,
    piece: &[u8],
    last: bool,
    frames: &mut Vec<(Vec<u8>, bool)>,
) {
    let mut rest = piece;
    loop {
        let taken = scanner.push(rest);
        rest = &rest[taken..];
        let end_of_input = last && rest.is_empty();
        while let Some(event) = scanner.next(&EXTRAS, end_of_input) {
            if let Scanned::Frame { frame, checked } = event {
                frames.push((frame.as_bytes().to_vec(), checked));
            }
        }
        if rest.is_empty() {
            break;
        }
        assert!(taken > 0 || scanner.pending() < MAX_FRAME_LEN, "push made no progress");
    }
}

fn assert_steps_per_byte(what: &str, scanner: &Scanner, n: usize, bound: u64) {
    let steps = scanner.steps();
    assert!(
        steps <= bound * n as u64,
        "{what}: {steps} steps for {n} bytes ({:.1}/byte) exceeds {bound}/byte",
        steps as f64 / n as f64
    );
}

fn assert_linear(what: &str, scanner: &Scanner, n: usize) {
    assert_steps_per_byte(what, scanner, n, MAX_STEPS_PER_BYTE);
}

/// Steps per byte a flood of magic bytes may cost: a look at the byte, at its header, at the
/// next byte. A checksum per candidate would be ~260.
const FLOOD_STEPS_PER_BYTE: u64 = 3;

#[test]
fn a_megabyte_of_magic_bytes_is_linear_and_yields_nothing() {
    let alternating: Vec<u8> =
        (0..MEGABYTE).map(|i| if i % 2 == 0 { 0xFE } else { 0xFD }).collect();
    let streams =
        [("0xFE", vec![0xFE; MEGABYTE]), ("0xFD", vec![0xFD; MEGABYTE]), ("FE/FD", alternating)];
    for (name, stream) in &streams {
        // The decoder policy judges these streams exactly as the router's; a slice is enough.
        for (policy, len) in [(ScanPolicy::ROUTER, MEGABYTE), (ScanPolicy::DECODER, MEGABYTE / 8)] {
            let stream = &stream[..len];
            let (frames, scanner) = scan_chunked(policy, stream, CHUNK_LEN);
            assert!(frames.is_empty(), "{name} {policy:?}: made up {} frames", frames.len());
            let what = format!("{name} {policy:?}");
            assert_steps_per_byte(&what, &scanner, stream.len(), FLOOD_STEPS_PER_BYTE);
            assert_eq!(scanner.stats().garbage_bytes(), stream.len() as u64, "{name} {policy:?}");
        }
    }
}

/// Random bytes (a third of them magic) with real frames between; returns the stream and the frames.
fn noisy_stream(rng: &mut Rng, total_len: usize) -> (Vec<u8>, Vec<Vec<u8>>) {
    let mut stream = Vec::with_capacity(total_len + MAX_FRAME_LEN);
    let mut frames = Vec::new();
    let mut sequence = 0u8;
    while stream.len() < total_len {
        for _ in 0..rng.below(300) {
            let b = match rng.below(6) {
                0 => 0xFD,
                1 => 0xFE,
                _ => rng.next_u8(),
            };
            stream.push(b);
        }
        let catalogue = catalogue(sequence);
        let frame = catalogue[rng.below(catalogue.len())].clone();
        sequence = sequence.wrapping_add(1);
        stream.extend_from_slice(&frame);
        frames.push(frame);
    }
    (stream, frames)
}

/// Whether `expected` appears in `got` in order (other frames may sit between).
fn is_subsequence(expected: &[Vec<u8>], got: &[(Vec<u8>, bool)]) -> bool {
    let mut want = expected.iter().peekable();
    for (frame, _) in got {
        if want.peek() == Some(&frame) {
            want.next();
        }
    }
    want.peek().is_none()
}

#[test]
fn random_bytes_with_frames_interleaved_lose_no_frame_and_stay_linear() {
    let mut rng = Rng(SEED);
    let (stream, frames) = noisy_stream(&mut rng, MEGABYTE);
    for policy in [ScanPolicy::DECODER, ScanPolicy::ROUTER] {
        for chunk in [CHUNK_LEN, 37] {
            let (got, scanner) = scan_chunked(policy, &stream, chunk);
            let checked: Vec<_> = got.iter().filter(|(_, checked)| *checked).cloned().collect();
            assert!(
                is_subsequence(&frames, &checked),
                "seed {SEED:#x} {policy:?} chunk {chunk}: a valid frame was lost"
            );
            assert_linear(
                &format!("seed {SEED:#x} {policy:?} chunk {chunk}"),
                &scanner,
                stream.len(),
            );
        }
    }
}

/// The naive decoder semantics, rescanning from every offset: at a magic byte with a whole frame
/// of a known id, a payload length possible for it and a good checksum, take it; otherwise move
/// one byte on.
fn naive_decoder_frames(stream: &[u8]) -> Vec<Vec<u8>> {
    let mut frames = Vec::new();
    let mut at = 0;
    while at < stream.len() {
        let data = &stream[at..];
        let whole = Header::parse(data).ok().and_then(|header| {
            let extra = EXTRAS.crc_extra(header.msg_id)?;
            payload_len_possible(&EXTRAS, &header).then_some(())?;
            let frame = data.get(..header.frame_len())?;
            propsonar_dialect::frame_view::crc_matches(&header, frame, extra).then_some(frame)
        });
        match whole {
            Some(frame) => {
                frames.push(frame.to_vec());
                at += frame.len();
            }
            None => at += 1,
        }
    }
    frames
}

#[test]
fn decoder_policy_matches_the_naive_reference_on_seeded_noise() {
    for round in 0..20u64 {
        let seed = SEED ^ (round << 32);
        let mut rng = Rng(seed);
        let (stream, _) = noisy_stream(&mut rng, 20_000);
        let expected = naive_decoder_frames(&stream);
        let (got, _) = scan(ScanPolicy::DECODER, &stream);
        let got: Vec<Vec<u8>> = got.into_iter().map(|(f, _)| f).collect();
        assert_eq!(got, expected, "seed {seed:#x} all at once");
        for chunk in [1, 7, 300, stream.len()] {
            let (got, _) = scan_chunked(ScanPolicy::DECODER, &stream, chunk);
            let got: Vec<Vec<u8>> = got.into_iter().map(|(f, _)| f).collect();
            assert_eq!(got, expected, "seed {seed:#x} chunked {chunk}");
        }
    }
}

#[test]
fn router_policy_does_not_wait_behind_a_false_start() {
    // A fake v2 header announcing 255 payload bytes of ENCAPSULATED_DATA (131: a length it may
    // have), then one real frame; no end of input.
    let noise = [0xFD, 0xFF, 0x00, 0x00, 0x00, 0x01, 0x01, 131, 0x00, 0x00];
    let real = catalogue(3)[1].clone();
    let stream = [&noise[..], &real].concat();
    let mut scanner = Scanner::new(ScanPolicy::ROUTER);
    assert_eq!(scanner.push(&stream), stream.len());
    let mut events = Vec::new();
    while let Some(event) = scanner.next(&EXTRAS, false) {
        events.push(match event {
            Scanned::Frame { frame, .. } => Ok(frame.as_bytes().to_vec()),
            Scanned::Rejected(r) => Err(r),
        });
    }
    assert_eq!(events, vec![Err(Rejection::FalseStart), Ok(real)]);
    assert_eq!(scanner.pending(), 0);
    // The decoder policy waits for the 267 bytes instead.
    let mut scanner = Scanner::new(ScanPolicy::DECODER);
    scanner.push(&stream);
    assert!(scanner.next(&EXTRAS, false).is_none());
}

#[test]
fn router_policy_passes_cleanly_framed_unknown_ids_unchecked() {
    let mut vendor = vec![0xFD, 4, 0, 0, 7, 1, 1, 0x10, 0xA4, 0x00, 1, 2, 3, 4]; // id 42000
    let crc = frame_crc(&vendor[1..], 0);
    vendor.extend(crc.to_le_bytes());
    let real = catalogue(1)[0].clone();
    let stream = [&vendor[..], &real, &vendor, &[0x00, 0x00]].concat();
    let (got, scanner) = scan(ScanPolicy::ROUTER, &stream);
    // The last vendor frame is followed by a non-magic byte: not cleanly framed.
    assert_eq!(got, vec![(vendor.clone(), false), (real.clone(), true)]);
    assert_eq!(scanner.stats().unchecked, 1);
    let (got, _) = scan(ScanPolicy::DECODER, &stream);
    assert_eq!(got, vec![(real, true)]);
    assert!(stream.iter().filter(|&&b| is_magic(b)).count() >= 3);
}

/// `frame` (unsigned, either version) with its payload cut or zero-padded to `payload_len` bytes
/// and its checksum recomputed with `crc_extra`: well formed, whatever the length.
fn with_payload_len(frame: &[u8], payload_len: u8, crc_extra: u8) -> Vec<u8> {
    let header_len = Header::parse(frame).expect("a frame").header_len();
    let mut grown = frame[..header_len].to_vec();
    let payload = &frame[header_len..frame.len() - 2];
    grown.extend((0..usize::from(payload_len)).map(|i| payload.get(i).copied().unwrap_or(0)));
    grown[1] = payload_len;
    let crc = frame_crc(&grown[1..], crc_extra);
    grown.extend(crc.to_le_bytes());
    grown
}

/// `impossible` is rejected by its length with no checksum computed, and `real` after it is found.
fn assert_rejected_by_length(impossible: &[u8], msg_id: u32, real: &[u8]) {
    let payload_len = impossible[1];
    let stream = [impossible, real].concat();
    for policy in [ScanPolicy::ROUTER, ScanPolicy::DECODER] {
        let mut scanner = Scanner::new(policy);
        scanner.push(&stream);
        let first = scanner.next(&EXTRAS, true);
        assert_eq!(
            first,
            Some(Scanned::Rejected(Rejection::BadLength { msg_id, payload_len })),
            "{policy:?}"
        );
        let steps_before_real = scanner.steps();
        assert!(steps_before_real <= 2, "{policy:?}: {steps_before_real} steps: no checksum");
        let (got, _) = scan(policy, &stream);
        assert_eq!(got, vec![(real.to_vec(), true)], "{policy:?}");
    }
}

#[test]
fn a_mavlink1_frame_with_a_length_its_message_cannot_have_is_rejected_before_its_checksum() {
    // A v1 HEARTBEAT (9 payload bytes) grown to 12 bytes, its checksum recomputed: well formed
    // but impossible (MAVLink 1 carries exactly the base fields).
    let extra = <HEARTBEAT_DATA as MessageData>::EXTRA_CRC;
    let grown = with_payload_len(&catalogue(2)[0], 12, extra);
    assert_rejected_by_length(&grown, 0, &catalogue(2)[0]);
}

#[test]
fn a_mavlink2_frame_longer_than_its_message_is_rejected_before_its_checksum() {
    // A v2 HEARTBEAT (9 bytes, no extensions) grown to 10, and a DISTANCE_SENSOR (14 base bytes
    // + 25 of extensions) grown to 40, checksums recomputed: one byte more than the message has.
    let heartbeat = catalogue(3)[1].clone();
    assert_eq!(Header::parse(&heartbeat).map(|h| h.version), Ok(MavlinkVersion::V2));
    let extra = <HEARTBEAT_DATA as MessageData>::EXTRA_CRC;
    assert_rejected_by_length(&with_payload_len(&heartbeat, 10, extra), 0, &heartbeat);
    let distance = catalogue(3)[2].clone();
    let extra = <DISTANCE_SENSOR_DATA as MessageData>::EXTRA_CRC;
    assert_rejected_by_length(&with_payload_len(&distance, 40, extra), 132, &heartbeat);
    // Every length up to the maximum is checksummed and accepted (trailing zeros are trimmed,
    // never required), so the check refuses nothing a sender may send.
    for payload_len in 1..=39 {
        let frame = with_payload_len(&distance, payload_len, extra);
        assert_eq!(EXTRAS.max_payload_len(132), Some(39));
        let (got, _) = scan(ScanPolicy::DECODER, &frame);
        assert_eq!(got, vec![(frame.clone(), true)], "DISTANCE_SENSOR with {payload_len} bytes");
    }
}

/// Feeds `pieces` (each a datagram, or parts of one stream) to a scanner, taking checked frames
/// in place first where `in_place` says so; returns the frames, the counters and the steps.
fn feed(
    policy: ScanPolicy,
    pieces: &[&[u8]],
    datagrams: bool,
    in_place: bool,
) -> (Vec<(Vec<u8>, bool)>, propsonar_dialect::scanner::ScannerStats, u64) {
    let mut scanner = Scanner::new(policy);
    let mut frames = Vec::new();
    for (i, piece) in pieces.iter().enumerate() {
        let last = datagrams || i + 1 == pieces.len();
        let mut rest = *piece;
        if in_place {
            while let Some(len) = scanner.take_checked_in_place(&EXTRAS, rest) {
                frames.push((rest[..len].to_vec(), true));
                rest = &rest[len..];
            }
        }
        push_and_drain(&mut scanner, rest, last, &mut frames);
    }
    (frames, scanner.stats(), scanner.steps())
}

/// Datagrams of whole frames (the in-place path's case), some with a bad checksum, a truncated
/// tail, garbage before or after, or an unknown message id.
fn datagrams(rng: &mut Rng, count: usize) -> Vec<Vec<u8>> {
    (0..count)
        .map(|n| {
            let mut datagram = Vec::new();
            for _ in 0..1 + rng.below(4) {
                let catalogue = catalogue(n as u8);
                let mut frame = catalogue[rng.below(catalogue.len())].clone();
                match rng.below(10) {
                    0 => {
                        let at = rng.below(frame.len());
                        frame[at] ^= 1 << rng.below(8); // a flipped bit: bad checksum or header
                    }
                    1 => frame.truncate(rng.below(frame.len())),
                    2 => datagram.push(rng.next_u8()),
                    3 if frame[0] == 0xFD => frame[7] = 0xEE, // message id 238 + ...: unknown
                    _ => {}
                }
                datagram.extend_from_slice(&frame);
            }
            if rng.below(8) == 0 {
                datagram.extend((0..rng.below(20)).map(|_| rng.next_u8()));
            }
            datagram
        })
        .collect()
}

#[test]
fn frames_taken_in_place_give_the_same_frames_counters_and_steps_as_pushing_everything() {
    let mut rng = Rng(SEED ^ 0x1A_5EED);
    let whole = datagrams(&mut rng, 3000);
    let (noisy, _) = noisy_stream(&mut rng, 200_000);
    let mut taken_in_place = 0;
    for policy in [ScanPolicy::ROUTER, ScanPolicy::DECODER] {
        // As datagrams, as one stream in the same pieces, and the noisy stream in socket reads.
        let pieces: Vec<&[u8]> = whole.iter().map(Vec::as_slice).collect();
        let reads: Vec<&[u8]> = noisy.chunks(1 + rng.below(700)).collect();
        for (what, pieces, as_datagrams) in
            [("datagrams", &pieces, true), ("stream", &pieces, false), ("noisy", &reads, false)]
        {
            let plain = feed(policy, pieces, as_datagrams, false);
            let fast = feed(policy, pieces, as_datagrams, true);
            assert_eq!(fast.0, plain.0, "{what}, {policy:?}: frames (seed {SEED:#x})");
            assert_eq!(fast.1, plain.1, "{what}, {policy:?}: counters");
            assert_eq!(fast.2, plain.2, "{what}, {policy:?}: steps");
            let mut scanner = Scanner::new(policy);
            taken_in_place += pieces
                .iter()
                .filter(|p| scanner.take_checked_in_place(&EXTRAS, p).is_some())
                .count();
        }
    }
    assert!(taken_in_place > 3000, "the fast path was taken {taken_in_place} times");
}

#[test]
fn nothing_is_taken_in_place_while_bytes_are_pending() {
    let frame = catalogue(1).swap_remove(1);
    let mut scanner = Scanner::new(ScanPolicy::ROUTER);
    assert_eq!(scanner.take_checked_in_place(&EXTRAS, &frame), Some(frame.len()));
    assert_eq!(scanner.stats().frames, 1);
    scanner.push(&frame[..3]);
    assert_eq!(scanner.take_checked_in_place(&EXTRAS, &frame), None, "a partial frame waits");
    assert_eq!(scanner.stats().frames, 1, "nothing counted");
    assert_eq!(scanner.take_checked_in_place(&EXTRAS, &[]), None);
}
