//! Fuzzes the dialect's resynchronising scanner on a script of raw bytes and forged frames
//! (`propsonar_fuzz::Forge::script`), pushed in arbitrary chunks:
//! - decoder policy, as a stream cut anywhere: exactly the events of a naive reference scanner
//!   run over the whole stream at once (chunking changes nothing);
//! - router policy, per datagram (end of input after each): exactly the naive reference's events,
//!   also when the checked frames at a datagram's head are taken in place
//!   (`Scanner::take_checked_in_place`, the router's path), with the same counters and steps;
//! - router policy, as a stream: every byte is a frame's or counted garbage, checked frames
//!   verify, unchecked ones have ids the dialect lacks, and the work stays within
//!   `MAX_STEPS_PER_BYTE` per byte.
#![no_main]

use libfuzzer_sys::fuzz_target;
use propsonar_dialect::frame_view::{
    crc_matches, is_magic, payload_len_possible, CrcExtras, DialectCrcExtras, FrameError, Header,
};
use propsonar_dialect::scanner::{Rejection, MAX_STEPS_PER_BYTE, SCAN_BUF_LEN};
use propsonar_dialect::{MavMessage, ScanPolicy, Scanned, Scanner};
use propsonar_fuzz::{Forge, Piece};

/// What a scanner reported, owned, to compare runs.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Event {
    Frame { bytes: Vec<u8>, checked: bool },
    Rejected(Rejection),
}

const EXTRAS: DialectCrcExtras<MavMessage> = DialectCrcExtras::new();

fuzz_target!(|data: &[u8]| {
    let pieces = Forge::dialect().script(data);
    let stream = propsonar_fuzz::stream(&pieces);

    let mut decoder = Scanner::new(ScanPolicy::DECODER);
    let chunked = feed_stream(&mut decoder, &pieces);
    assert_eq!(chunked, reference(&stream, ScanPolicy::DECODER), "decoder policy vs reference");
    check_accounting(&decoder, &chunked, stream.len());

    let mut router = Scanner::new(ScanPolicy::ROUTER);
    let events = feed_stream(&mut router, &pieces);
    check_accounting(&router, &events, stream.len());

    let mut datagrams = Scanner::new(ScanPolicy::ROUTER);
    let mut in_place = Scanner::new(ScanPolicy::ROUTER);
    for datagram in datagrams_of(&pieces) {
        let mut events = Vec::new();
        assert_eq!(datagrams.push(&datagram), datagram.len(), "a datagram fits an empty scanner");
        drain(&mut datagrams, true, &mut events);
        assert_eq!(datagrams.pending(), 0, "end of input leaves nothing pending");
        let expected = reference(&datagram, ScanPolicy::ROUTER);
        assert_eq!(events, expected, "router datagram vs reference");

        let mut fast_events = Vec::new();
        let mut rest = &datagram[..];
        while let Some(len) = in_place.take_checked_in_place(&EXTRAS, rest) {
            fast_events.push(Event::Frame { bytes: rest[..len].to_vec(), checked: true });
            rest = &rest[len..];
        }
        assert_eq!(in_place.push(rest), rest.len(), "the rest fits an empty scanner");
        drain(&mut in_place, true, &mut fast_events);
        assert_eq!(fast_events, expected, "frames taken in place vs reference");
        assert_eq!(in_place.stats(), datagrams.stats(), "counters with frames taken in place");
        assert_eq!(in_place.steps(), datagrams.steps(), "steps with frames taken in place");
    }
});

/// Pushes every piece cut in two (where its `meta` says), draining between pushes; then the end.
fn feed_stream(scanner: &mut Scanner, pieces: &[Piece]) -> Vec<Event> {
    let mut events = Vec::new();
    for piece in pieces {
        let cut = piece.bytes.len() * usize::from(piece.meta) / 8;
        let (first, second) = piece.bytes.split_at(cut);
        for mut part in [first, second] {
            while !part.is_empty() {
                let taken = scanner.push(part);
                assert!(taken > 0, "a drained scanner takes bytes");
                part = &part[taken..];
                drain(scanner, false, &mut events);
            }
        }
    }
    drain(scanner, true, &mut events);
    assert_eq!(scanner.pending(), 0, "end of input leaves nothing pending");
    events
}

fn drain(scanner: &mut Scanner, end_of_input: bool, events: &mut Vec<Event>) {
    while let Some(scanned) = scanner.next(&EXTRAS, end_of_input) {
        events.push(match scanned {
            Scanned::Frame { frame, checked } => {
                Event::Frame { bytes: frame.as_bytes().to_vec(), checked }
            }
            Scanned::Rejected(rejection) => Event::Rejected(rejection),
        });
    }
}

/// Pieces grouped into datagrams: a piece with `meta` bit 0 ends one; none exceeds the buffer.
fn datagrams_of(pieces: &[Piece]) -> Vec<Vec<u8>> {
    let mut datagrams = vec![Vec::new()];
    for piece in pieces {
        let current = datagrams.last_mut().expect("never empty");
        if current.len() + piece.bytes.len() > SCAN_BUF_LEN {
            datagrams.push(piece.bytes.clone());
        } else {
            current.extend_from_slice(&piece.bytes);
        }
        if piece.meta & 1 != 0 {
            datagrams.push(Vec::new());
        }
    }
    datagrams
}

/// Every byte is in a frame or counted as garbage; checked frames verify and unchecked ones are
/// unknown to the dialect; the work is linear.
fn check_accounting(scanner: &Scanner, events: &[Event], total: usize) {
    let stats = scanner.stats();
    let framed: usize = events
        .iter()
        .map(|e| match e {
            Event::Frame { bytes, .. } => bytes.len(),
            Event::Rejected(_) => 0,
        })
        .sum();
    assert_eq!(framed as u64 + stats.garbage_bytes(), total as u64, "bytes unaccounted for");
    for event in events {
        if let Event::Frame { bytes, checked } = event {
            let header = Header::parse(bytes).expect("a frame has a header");
            assert_eq!(header.frame_len(), bytes.len(), "frame length");
            match EXTRAS.crc_extra(header.msg_id) {
                Some(extra) => {
                    assert!(*checked, "a known id is checked");
                    assert!(crc_matches(&header, bytes, extra), "a checked frame verifies");
                }
                None => assert!(!checked, "an unknown id cannot be checked"),
            }
        }
    }
    let bound = MAX_STEPS_PER_BYTE * (total as u64 + 1);
    assert!(scanner.steps() <= bound, "{} steps for {total} bytes", scanner.steps());
}

/// The scanner's rules written out plainly over the whole input at once (end of input at its
/// end): at each magic byte judge the candidate (flags, a known id's MAVLink 1 length, then
/// completeness and checksum); a frame moves past itself, anything else by one.
fn reference(s: &[u8], policy: ScanPolicy) -> Vec<Event> {
    let mut events = Vec::new();
    let mut i = 0;
    while i < s.len() {
        if !is_magic(s[i]) {
            i += 1;
            continue;
        }
        let event = judge_reference(s, i, policy);
        i += match &event {
            Event::Frame { bytes, .. } => bytes.len(),
            Event::Rejected(_) => 1,
        };
        events.push(event);
    }
    events
}

fn judge_reference(s: &[u8], i: usize, policy: ScanPolicy) -> Event {
    let header = match Header::parse(&s[i..]) {
        Ok(header) => header,
        Err(FrameError::UnsupportedFlags(flags)) => {
            return Event::Rejected(Rejection::UnsupportedFlags { flags })
        }
        Err(_) => return Event::Rejected(Rejection::Incomplete),
    };
    if EXTRAS.crc_extra(header.msg_id).is_some() && !payload_len_possible(&EXTRAS, &header) {
        let (msg_id, payload_len) = (header.msg_id, header.payload_len);
        return Event::Rejected(Rejection::BadLength { msg_id, payload_len });
    }
    let len = header.frame_len();
    let Some(frame) = s.get(i..i + len) else {
        return match EXTRAS.crc_extra(header.msg_id) {
            None if !policy.accept_unknown => {
                Event::Rejected(Rejection::UnknownMessage { msg_id: header.msg_id })
            }
            _ => Event::Rejected(Rejection::Incomplete),
        };
    };
    match EXTRAS.crc_extra(header.msg_id) {
        Some(extra) if crc_matches(&header, frame, extra) => {
            Event::Frame { bytes: frame.to_vec(), checked: true }
        }
        Some(_) => Event::Rejected(Rejection::BadCrc { msg_id: header.msg_id }),
        None if !policy.accept_unknown => {
            Event::Rejected(Rejection::UnknownMessage { msg_id: header.msg_id })
        }
        None if (i + 1..i + len).any(|j| checked_frame_at(s, j)) => {
            Event::Rejected(Rejection::FalseStart)
        }
        None => match s.get(i + len) {
            Some(&next) if !is_magic(next) => {
                Event::Rejected(Rejection::UnframedUnknown { msg_id: header.msg_id })
            }
            _ => Event::Frame { bytes: frame.to_vec(), checked: false },
        },
    }
}

/// Whether a whole frame with a known id and a good checksum starts at `j`.
fn checked_frame_at(s: &[u8], j: usize) -> bool {
    if !is_magic(s[j]) {
        return false;
    }
    let Ok(header) = Header::parse(&s[j..]) else { return false };
    if !payload_len_possible(&EXTRAS, &header) {
        return false;
    }
    let (Some(extra), Some(frame)) =
        (EXTRAS.crc_extra(header.msg_id), s.get(j..j + header.frame_len()))
    else {
        return false;
    };
    crc_matches(&header, frame, extra)
}
