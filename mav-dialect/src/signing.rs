//! MAVLink 2 message signing (mavlink.io devguide, "Message Signing"): sign a frame in place and
//! verify signed frames with the spec's replay rules. no_std and allocation-free; the caller brings
//! the key and the clock (a timestamp in 10 us units since 2015-01-01 00:00 UTC), so it is sans-IO.
//!
//! Signature block (13 bytes after the CRC): link id, 48-bit little-endian timestamp, then the first
//! 6 bytes of SHA-256(secret key (32) + header (STX included) + payload + CRC + link id + timestamp).

use core::fmt;
use core::time::Duration;

use sha2::{Digest, Sha256};

use crate::frame::{frame_crc, CRC_LEN, HEADER_LEN_V2, IFLAG_SIGNED, SIGNATURE_LEN, STX_V2};

/// Secret key length (the spec's 32 bytes).
pub const SIGNING_KEY_LEN: usize = 32;
/// Bytes of the SHA-256 digest the signature keeps.
pub const SIGNATURE_HASH_LEN: usize = 6;
/// Bytes of the timestamp field.
pub const TIMESTAMP_LEN: usize = 6;
/// The largest timestamp the 48-bit field holds.
pub const MAX_TIMESTAMP: u64 = (1 << 48) - 1;
/// Timestamp units per second (the unit is 10 us).
pub const TIMESTAMP_UNITS_PER_S: u64 = 100_000;
/// 2015-01-01 00:00:00 UTC as a Unix time in seconds (the signing epoch).
pub const SIGNING_EPOCH_UNIX_S: u64 = 1_420_070_400;
/// A new stream is accepted only if its timestamp is at most one minute behind the local
/// timestamp (spec; pymavlink uses the same 6,000,000 units).
pub const NEW_STREAM_WINDOW: u64 = 60 * TIMESTAMP_UNITS_PER_S;
/// Hex digits of a key written as text.
const KEY_HEX_LEN: usize = 2 * SIGNING_KEY_LEN;
/// Offsets in a MAVLink 2 header.
const LEN_AT: usize = 1;
const INCOMPAT_AT: usize = 2;
const SYSID_AT: usize = 5;
const COMPID_AT: usize = 6;

/// A 32-byte secret key. `Debug` never prints it.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; SIGNING_KEY_LEN]);

impl fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

/// Why bytes are not a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyError {
    /// Neither 32 raw bytes nor 64 hex digits (surrounding whitespace ignored).
    BadLength {
        /// Bytes found (after trimming whitespace when the content is text).
        got: usize,
    },
    /// 64 characters, but not all hex digits.
    NotHex,
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadLength { got } => write!(
                f,
                "a signing key is {SIGNING_KEY_LEN} raw bytes or {KEY_HEX_LEN} hex digits, got {got} bytes"
            ),
            Self::NotHex => write!(f, "a {KEY_HEX_LEN}-character signing key must be hex digits"),
        }
    }
}

impl core::error::Error for KeyError {}

impl SigningKey {
    /// A key from its 32 bytes.
    pub const fn new(bytes: [u8; SIGNING_KEY_LEN]) -> Self {
        Self(bytes)
    }

    /// The key bytes.
    pub const fn as_bytes(&self) -> &[u8; SIGNING_KEY_LEN] {
        &self.0
    }

    /// A key from a key file's content: exactly 32 raw bytes, or 64 hex digits with optional
    /// surrounding whitespace (a trailing newline).
    pub fn from_file_bytes(content: &[u8]) -> Result<Self, KeyError> {
        if let Ok(raw) = <[u8; SIGNING_KEY_LEN]>::try_from(content) {
            return Ok(Self(raw));
        }
        Self::from_hex(content.trim_ascii())
    }

    /// A key from 64 hex digits (either case).
    pub fn from_hex(hex: &[u8]) -> Result<Self, KeyError> {
        if hex.len() != KEY_HEX_LEN {
            return Err(KeyError::BadLength { got: hex.len() });
        }
        let mut key = [0u8; SIGNING_KEY_LEN];
        for (byte, pair) in key.iter_mut().zip(hex.chunks_exact(2)) {
            let digit = |c: u8| (c as char).to_digit(16).ok_or(KeyError::NotHex);
            // Two hex digits always fit a byte.
            *byte = (digit(pair[0])? * 16 + digit(pair[1])?) as u8;
        }
        Ok(Self(key))
    }
}

/// The signing timestamp for a Unix time: 10 us units since 2015-01-01, 0 before the epoch,
/// [`MAX_TIMESTAMP`] past the 48-bit range (year 2104).
pub fn timestamp_from_unix(since_unix_epoch: Duration) -> u64 {
    let Some(since_2015) = since_unix_epoch.checked_sub(Duration::from_secs(SIGNING_EPOCH_UNIX_S))
    else {
        return 0;
    };
    let units = since_2015.as_micros() / 10;
    u64::try_from(units).map_or(MAX_TIMESTAMP, |units| units.min(MAX_TIMESTAMP))
}

/// The 6-byte signature of `signed_part`: a whole frame from its STX up to and including the
/// timestamp (everything but the 6 signature bytes).
pub fn signature(key: &SigningKey, signed_part: &[u8]) -> [u8; SIGNATURE_HASH_LEN] {
    let mut hash = Sha256::new();
    hash.update(key.0);
    hash.update(signed_part);
    let digest = hash.finalize();
    let mut out = [0u8; SIGNATURE_HASH_LEN];
    out.copy_from_slice(&digest[..SIGNATURE_HASH_LEN]);
    out
}

/// Why a frame cannot be signed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignError {
    /// Only MAVLink 2 frames carry signatures.
    NotV2,
    /// `len` is not the length the header announces for an unsigned frame.
    BadLength {
        /// Length the header announces.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The frame is signed already.
    AlreadySigned,
    /// Incompatibility flags other than "signed" (the frame is not one this spec version knows).
    UnsupportedFlags {
        /// The incompatibility flags byte.
        flags: u8,
    },
    /// The frame's CRC does not match with the given crc_extra: it is corrupt, or the crc_extra
    /// is not its message's.
    BadCrc,
    /// The buffer cannot take the 13-byte signature block.
    BufferTooSmall {
        /// Bytes the signed frame needs.
        needed: usize,
        /// Bytes the buffer has.
        got: usize,
    },
    /// The timestamp does not fit 48 bits.
    TimestampOutOfRange {
        /// The timestamp given.
        timestamp: u64,
    },
}

impl fmt::Display for SignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotV2 => write!(f, "only MAVLink 2 frames can be signed"),
            Self::BadLength { expected, got } => {
                write!(f, "frame is {got} bytes but its header announces {expected}")
            }
            Self::AlreadySigned => write!(f, "frame is already signed"),
            Self::UnsupportedFlags { flags } => {
                write!(f, "unsupported MAVLink 2 incompatibility flags {flags:#04x}")
            }
            Self::BadCrc => write!(f, "frame CRC does not match: not signing a corrupt frame"),
            Self::BufferTooSmall { needed, got } => {
                write!(f, "signed frame needs {needed} bytes, buffer has {got}")
            }
            Self::TimestampOutOfRange { timestamp } => {
                write!(f, "signing timestamp {timestamp} does not fit 48 bits")
            }
        }
    }
}

impl core::error::Error for SignError {}

/// Signs the unsigned MAVLink 2 frame in `buf[..len]` in place: sets the SIGNED incompatibility
/// flag, recomputes the CRC (the flag is covered by it) with the message's `crc_extra`, and appends
/// the signature block. Returns the signed length (`len` + 13). The frame's CRC is checked first,
/// so a corrupt frame is never given a valid signature. On error `buf` is unchanged.
pub fn sign_in_place(
    buf: &mut [u8],
    len: usize,
    crc_extra: u8,
    key: &SigningKey,
    link_id: u8,
    timestamp: u64,
) -> Result<usize, SignError> {
    if buf.first() != Some(&STX_V2) {
        return Err(SignError::NotV2);
    }
    let Some(&payload_len) = buf.get(LEN_AT) else {
        return Err(SignError::BadLength { expected: HEADER_LEN_V2 + CRC_LEN, got: len });
    };
    let crc_at = HEADER_LEN_V2 + usize::from(payload_len);
    let expected = crc_at + CRC_LEN;
    if len < HEADER_LEN_V2 || buf.len() < len {
        return Err(SignError::BadLength { expected, got: len.min(buf.len()) });
    }
    let flags = buf[INCOMPAT_AT];
    if flags & !IFLAG_SIGNED != 0 {
        return Err(SignError::UnsupportedFlags { flags });
    }
    if flags & IFLAG_SIGNED != 0 {
        return Err(SignError::AlreadySigned);
    }
    if len != expected {
        return Err(SignError::BadLength { expected, got: len });
    }
    let needed = expected + SIGNATURE_LEN;
    if buf.len() < needed {
        return Err(SignError::BufferTooSmall { needed, got: buf.len() });
    }
    if timestamp > MAX_TIMESTAMP {
        return Err(SignError::TimestampOutOfRange { timestamp });
    }
    let crc = u16::from_le_bytes([buf[crc_at], buf[crc_at + 1]]);
    if frame_crc(&buf[1..crc_at], crc_extra) != crc {
        return Err(SignError::BadCrc);
    }
    buf[INCOMPAT_AT] |= IFLAG_SIGNED;
    let crc = frame_crc(&buf[1..crc_at], crc_extra);
    buf[crc_at..expected].copy_from_slice(&crc.to_le_bytes());
    let block = expected;
    buf[block] = link_id;
    buf[block + 1..block + 1 + TIMESTAMP_LEN]
        .copy_from_slice(&timestamp.to_le_bytes()[..TIMESTAMP_LEN]);
    let hash_at = block + 1 + TIMESTAMP_LEN;
    let hash = signature(key, &buf[..hash_at]);
    buf[hash_at..needed].copy_from_slice(&hash);
    Ok(needed)
}

/// The signature block of a signed frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignatureBlock {
    /// The sender's link (channel) id.
    pub link_id: u8,
    /// 10 us units since 2015-01-01 00:00 UTC.
    pub timestamp: u64,
    /// First 6 bytes of the SHA-256 digest.
    pub hash: [u8; SIGNATURE_HASH_LEN],
}

/// Why a signed frame is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VerifyError {
    /// Not a MAVLink 2 frame, or its length is not the one the header announces.
    Malformed,
    /// The frame carries no signature.
    Unsigned,
    /// The signature does not match the key (forged, corrupted, or another key).
    BadSignature,
    /// The timestamp is not newer than the last one accepted on this stream (a replay).
    Replayed {
        /// The frame's timestamp.
        timestamp: u64,
        /// The last timestamp accepted on its stream.
        last: u64,
    },
    /// A new stream more than one minute behind the local timestamp (a replay of old traffic).
    Stale {
        /// The frame's timestamp.
        timestamp: u64,
        /// The local timestamp it was compared with.
        local: u64,
    },
    /// Further ahead of the local clock than the verifier allows.
    TooFarAhead {
        /// The frame's timestamp.
        timestamp: u64,
        /// The local timestamp it was compared with.
        local: u64,
    },
}

impl fmt::Display for VerifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Malformed => write!(f, "not a whole MAVLink 2 frame"),
            Self::Unsigned => write!(f, "frame is not signed"),
            Self::BadSignature => write!(f, "signature does not match the key"),
            Self::Replayed { timestamp, last } => {
                write!(f, "replayed: timestamp {timestamp} is not after {last} on its stream")
            }
            Self::Stale { timestamp, local } => write!(
                f,
                "new stream with timestamp {timestamp} more than a minute behind the local {local}"
            ),
            Self::TooFarAhead { timestamp, local } => {
                write!(f, "timestamp {timestamp} too far ahead of the local {local}")
            }
        }
    }
}

impl core::error::Error for VerifyError {}

/// Reads the signature block of the whole frame `frame` (exactly one signed MAVLink 2 frame).
pub fn signature_block(frame: &[u8]) -> Result<SignatureBlock, VerifyError> {
    if frame.len() < HEADER_LEN_V2 || frame[0] != STX_V2 {
        return Err(VerifyError::Malformed);
    }
    let signed = frame[INCOMPAT_AT] & IFLAG_SIGNED != 0;
    let unsigned_len = HEADER_LEN_V2 + usize::from(frame[LEN_AT]) + CRC_LEN;
    let expected = unsigned_len + if signed { SIGNATURE_LEN } else { 0 };
    if frame.len() != expected {
        return Err(VerifyError::Malformed);
    }
    if !signed {
        return Err(VerifyError::Unsigned);
    }
    let block = &frame[unsigned_len..];
    let mut stamp = [0u8; 8];
    stamp[..TIMESTAMP_LEN].copy_from_slice(&block[1..1 + TIMESTAMP_LEN]);
    let mut hash = [0u8; SIGNATURE_HASH_LEN];
    hash.copy_from_slice(&block[1 + TIMESTAMP_LEN..]);
    Ok(SignatureBlock { link_id: block[0], timestamp: u64::from_le_bytes(stamp), hash })
}

/// One signed stream: a sender (sysid, compid) on one of its links.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Stream {
    sysid: u8,
    compid: u8,
    link_id: u8,
    last_timestamp: u64,
}

/// Verifies signed frames of one link with the spec's replay rules, in a fixed table of
/// `STREAMS` streams (sysid, compid, link id):
/// - a known stream's timestamp must increase;
/// - a new stream is accepted if at most one minute ([`NEW_STREAM_WINDOW`]) behind the local
///   timestamp, which is the larger of the caller's clock and the newest timestamp accepted;
/// - optionally, timestamps more than `max_ahead` past the local timestamp are refused.
///
/// The stream table is only updated by frames whose signature matched, so forged frames cannot
/// poison it. A full table forgets its least recently used stream; that stream then counts as new
/// again (so only replays within the last minute could get through for it).
#[derive(Debug, Clone)]
pub struct Verifier<const STREAMS: usize> {
    key: SigningKey,
    streams: [Option<(Stream, u64)>; STREAMS],
    /// Newest timestamp accepted on any stream.
    newest: u64,
    /// Counts accepted frames; orders the streams by last use for eviction.
    uses: u64,
    max_ahead: Option<u64>,
}

impl<const STREAMS: usize> Verifier<STREAMS> {
    /// A verifier with no streams yet and no bound on timestamps ahead of the clock (as pymavlink).
    pub const fn new(key: SigningKey) -> Self {
        Self { key, streams: [None; STREAMS], newest: 0, uses: 0, max_ahead: None }
    }

    /// Refuses timestamps more than `max_ahead` units past the local timestamp: a clock far in
    /// the future on the sender would otherwise make everyone else's new streams look stale.
    pub const fn with_max_ahead(mut self, max_ahead: u64) -> Self {
        self.max_ahead = Some(max_ahead);
        self
    }

    /// The larger of `clock` and the newest timestamp accepted: what the spec calls the local
    /// timestamp (and the lowest timestamp this side should sign with next).
    pub fn local_timestamp(&self, clock: u64) -> u64 {
        clock.max(self.newest)
    }

    /// Checks the signed frame `frame` (one whole frame) at local clock `clock` (10 us units
    /// since 2015) and, when it passes, records its timestamp for its stream.
    pub fn verify(&mut self, frame: &[u8], clock: u64) -> Result<SignatureBlock, VerifyError> {
        let block = signature_block(frame)?;
        let (sysid, compid) = (frame[SYSID_AT], frame[COMPID_AT]);
        let local = self.local_timestamp(clock);
        let slot = self.streams.iter().position(|s| {
            s.is_some_and(|(s, _)| (s.sysid, s.compid, s.link_id) == (sysid, compid, block.link_id))
        });
        match slot.and_then(|i| self.streams[i]) {
            Some((stream, _)) if block.timestamp <= stream.last_timestamp => {
                return Err(VerifyError::Replayed {
                    timestamp: block.timestamp,
                    last: stream.last_timestamp,
                });
            }
            Some(_) => {}
            None if block.timestamp.saturating_add(NEW_STREAM_WINDOW) < local => {
                return Err(VerifyError::Stale { timestamp: block.timestamp, local });
            }
            None => {}
        }
        if self.max_ahead.is_some_and(|ahead| block.timestamp > local.saturating_add(ahead)) {
            return Err(VerifyError::TooFarAhead { timestamp: block.timestamp, local });
        }
        let hash_at = frame.len() - SIGNATURE_HASH_LEN;
        if !same_bytes(&signature(&self.key, &frame[..hash_at]), &block.hash) {
            return Err(VerifyError::BadSignature);
        }
        self.uses += 1;
        let stream =
            Stream { sysid, compid, link_id: block.link_id, last_timestamp: block.timestamp };
        // Reuse the stream's slot, else a free one, else the least recently used one.
        let free = slot
            .or_else(|| self.streams.iter().position(Option::is_none))
            .or_else(|| (0..STREAMS).min_by_key(|&i| self.streams[i].map_or(0, |(_, used)| used)));
        if let Some(i) = free {
            self.streams[i] = Some((stream, self.uses));
        }
        self.newest = self.newest.max(block.timestamp);
        Ok(block)
    }
}

/// Compares two signatures without an early exit on the first differing byte.
fn same_bytes(a: &[u8; SIGNATURE_HASH_LEN], b: &[u8; SIGNATURE_HASH_LEN]) -> bool {
    a.iter().zip(b).fold(0u8, |diff, (x, y)| diff | (x ^ y)) == 0
}

/// Signs the frames of one outgoing link: its key and link id, and timestamps that increase by
/// at least one per frame whatever the clock does (the spec's rule for a sender).
#[derive(Debug, Clone)]
pub struct Signer {
    key: SigningKey,
    link_id: u8,
    last_timestamp: Option<u64>,
}

impl Signer {
    /// A signer for link id `link_id`.
    pub const fn new(key: SigningKey, link_id: u8) -> Self {
        Self { key, link_id, last_timestamp: None }
    }

    /// The link id written into every signature.
    pub const fn link_id(&self) -> u8 {
        self.link_id
    }

    /// Signs `buf[..len]` in place (see [`sign_in_place`]) with the timestamp `clock`, or one
    /// past the previous frame's when the clock has not moved on (or went back).
    pub fn sign(
        &mut self,
        buf: &mut [u8],
        len: usize,
        crc_extra: u8,
        clock: u64,
    ) -> Result<usize, SignError> {
        let timestamp = match self.last_timestamp {
            Some(last) => clock.max(last.saturating_add(1)),
            None => clock,
        };
        let signed = sign_in_place(buf, len, crc_extra, &self.key, self.link_id, timestamp)?;
        self.last_timestamp = Some(timestamp);
        Ok(signed)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::{format, vec, vec::Vec};

    use super::*;
    use crate::frame::MAX_FRAME_LEN;

    /// crc_extra of HEARTBEAT (common.xml).
    const HEARTBEAT_CRC_EXTRA: u8 = 50;
    const KEY: SigningKey = SigningKey::new([0x42; SIGNING_KEY_LEN]);
    /// 2026-01-01 00:00 UTC in signing units (11 years of 365 days + 3 leap days after 2015).
    const CLOCK: u64 = (11 * 365 + 3) * 86_400 * TIMESTAMP_UNITS_PER_S;

    /// An unsigned MAVLink 2 HEARTBEAT from 1/1, hand-built: STX, len 9, flags 0, 0, seq, sysid 1,
    /// compid 1, msgid 0 (3 bytes), payload (custom_mode 0, type 2, autopilot 3, base 0, status
    /// 4, version 3), CRC.
    fn heartbeat(seq: u8) -> ([u8; MAX_FRAME_LEN], usize) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let head = [STX_V2, 9, 0, 0, seq, 1, 1, 0, 0, 0, 0, 0, 0, 0, 2, 3, 0, 4, 3];
        buf[..head.len()].copy_from_slice(&head);
        let crc = frame_crc(&buf[1..head.len()], HEARTBEAT_CRC_EXTRA);
        buf[head.len()..head.len() + 2].copy_from_slice(&crc.to_le_bytes());
        (buf, head.len() + 2)
    }

    fn signed_heartbeat(seq: u8, link_id: u8, timestamp: u64) -> Vec<u8> {
        let (mut buf, len) = heartbeat(seq);
        let len = sign_in_place(&mut buf, len, HEARTBEAT_CRC_EXTRA, &KEY, link_id, timestamp)
            .expect("signable");
        buf[..len].to_vec()
    }

    /// The naive reference: the signature written out from the spec with a fresh hasher.
    fn reference_signature(frame: &[u8]) -> [u8; 6] {
        let mut hash = Sha256::new();
        hash.update([0x42; 32]);
        hash.update(&frame[..frame.len() - 6]);
        let digest = hash.finalize();
        let mut out = [0; 6];
        out.copy_from_slice(&digest[..6]);
        out
    }

    #[test]
    fn signing_sets_the_flag_fixes_the_crc_and_appends_the_block() {
        let timestamp = 0x0102_0304_0506;
        let frame = signed_heartbeat(7, 3, timestamp);
        assert_eq!(frame.len(), 21 + SIGNATURE_LEN);
        assert_eq!(frame[2], IFLAG_SIGNED);
        let crc = frame_crc(&frame[1..19], HEARTBEAT_CRC_EXTRA);
        assert_eq!(frame[19..21], crc.to_le_bytes());
        // link id, then the 48-bit timestamp little-endian, then the hash.
        assert_eq!(frame[21..28], [3, 0x06, 0x05, 0x04, 0x03, 0x02, 0x01]);
        assert_eq!(frame[28..34], reference_signature(&frame));
        let block = signature_block(&frame).expect("signed frame");
        assert_eq!(
            block,
            SignatureBlock { link_id: 3, timestamp, hash: reference_signature(&frame) }
        );
    }

    #[test]
    fn a_known_sha256_vector_holds() {
        // FIPS 180-2 "abc": ba7816bf 8f01cfea ...; the signature keeps the first 6 bytes of
        // SHA-256(key + data), so with the key as the first 32 bytes of the input:
        let mut hash = Sha256::new();
        hash.update(b"abc");
        assert_eq!(hash.finalize()[..6], [0xba, 0x78, 0x16, 0xbf, 0x8f, 0x01]);
    }

    #[test]
    fn sign_refuses_what_it_must_not_sign_and_leaves_the_buffer_alone() {
        let (buf, len) = heartbeat(0);
        let try_sign = |mut b: [u8; MAX_FRAME_LEN], len: usize, size: usize, ts: u64| {
            let before = b;
            let r = sign_in_place(&mut b[..size], len, HEARTBEAT_CRC_EXTRA, &KEY, 0, ts);
            if r.is_err() {
                assert_eq!(b, before, "{r:?} changed the buffer");
            }
            r
        };
        let full = MAX_FRAME_LEN;
        let mut v1 = buf;
        v1[0] = 0xFE;
        assert_eq!(try_sign(v1, len, full, 0), Err(SignError::NotV2));
        assert_eq!(
            try_sign(buf, len - 1, full, 0),
            Err(SignError::BadLength { expected: 21, got: 20 })
        );
        assert_eq!(
            try_sign(buf, len, len + 12, 0),
            Err(SignError::BufferTooSmall { needed: 34, got: 33 })
        );
        assert_eq!(
            try_sign(buf, len, full, MAX_TIMESTAMP + 1),
            Err(SignError::TimestampOutOfRange { timestamp: MAX_TIMESTAMP + 1 })
        );
        let mut corrupt = buf;
        corrupt[12] ^= 0x10;
        assert_eq!(try_sign(corrupt, len, full, 0), Err(SignError::BadCrc));
        let mut flagged = buf;
        flagged[2] = 0x02;
        assert_eq!(try_sign(flagged, len, full, 0), Err(SignError::UnsupportedFlags { flags: 2 }));
        let signed = signed_heartbeat(0, 0, 1);
        let mut again = [0u8; MAX_FRAME_LEN];
        again[..signed.len()].copy_from_slice(&signed);
        assert_eq!(try_sign(again, signed.len(), full, 2), Err(SignError::AlreadySigned));
        assert_eq!(try_sign([0; MAX_FRAME_LEN], 0, 0, 0), Err(SignError::NotV2));
        assert!(matches!(try_sign(buf, len, 1, 0), Err(SignError::BadLength { .. })));
        assert_eq!(try_sign(buf, len, full, MAX_TIMESTAMP), Ok(34));
    }

    #[test]
    fn verify_accepts_good_frames_and_rejects_forgeries_and_replays() {
        let mut verifier = Verifier::<4>::new(KEY);
        let first = signed_heartbeat(0, 0, CLOCK);
        assert_eq!(verifier.verify(&first, CLOCK).map(|b| b.timestamp), Ok(CLOCK));
        // The same bytes again: a replay.
        assert_eq!(
            verifier.verify(&first, CLOCK),
            Err(VerifyError::Replayed { timestamp: CLOCK, last: CLOCK })
        );
        // Any changed byte (payload, header, timestamp, signature) breaks the signature.
        let next = signed_heartbeat(1, 0, CLOCK + 1);
        for at in [4, 12, 20, 23, 30] {
            let mut forged = next.clone();
            forged[at] ^= 0x01;
            assert_eq!(
                verifier.verify(&forged, CLOCK),
                Err(VerifyError::BadSignature),
                "byte {at}"
            );
        }
        // Another key signs differently.
        let mut other = Verifier::<4>::new(SigningKey::new([0x43; 32]));
        assert_eq!(other.verify(&next, CLOCK), Err(VerifyError::BadSignature));
        // Forgeries taught nothing: the genuine next frame still passes.
        assert!(verifier.verify(&next, CLOCK).is_ok());
        assert_eq!(verifier.verify(&heartbeat(2).0[..21], CLOCK), Err(VerifyError::Unsigned));
        assert_eq!(verifier.verify(&next[..30], CLOCK), Err(VerifyError::Malformed));
        assert_eq!(verifier.verify(&[], CLOCK), Err(VerifyError::Malformed));
    }

    #[test]
    fn a_forged_frame_with_a_huge_timestamp_does_not_lock_the_stream() {
        let mut verifier = Verifier::<4>::new(KEY);
        let mut forged = signed_heartbeat(0, 0, MAX_TIMESTAMP);
        forged[33] ^= 0xFF;
        assert_eq!(verifier.verify(&forged, CLOCK), Err(VerifyError::BadSignature));
        assert!(verifier.verify(&signed_heartbeat(1, 0, CLOCK), CLOCK).is_ok());
    }

    #[test]
    fn new_streams_follow_the_one_minute_rule() {
        let mut verifier = Verifier::<4>::new(KEY);
        let minute = NEW_STREAM_WINDOW;
        // Exactly one minute behind: accepted; one unit more: stale.
        assert!(verifier.verify(&signed_heartbeat(0, 1, CLOCK - minute), CLOCK).is_ok());
        assert_eq!(
            verifier.verify(&signed_heartbeat(0, 2, CLOCK - minute - 1), CLOCK),
            Err(VerifyError::Stale { timestamp: CLOCK - minute - 1, local: CLOCK })
        );
        // A known stream may lag the clock by any amount as long as it moves forward.
        assert!(verifier
            .verify(&signed_heartbeat(1, 1, CLOCK - minute + 1), CLOCK + 10 * minute)
            .is_ok());
        // The local timestamp follows the newest accepted frame even when the clock is behind
        // (a companion without a real-time clock).
        assert!(verifier.verify(&signed_heartbeat(0, 3, CLOCK + 5 * minute), 0).is_ok());
        assert_eq!(verifier.local_timestamp(0), CLOCK + 5 * minute);
        assert!(matches!(
            verifier.verify(&signed_heartbeat(0, 4, CLOCK), 0),
            Err(VerifyError::Stale { .. })
        ));
    }

    #[test]
    fn link_ids_are_separate_streams() {
        let mut verifier = Verifier::<4>::new(KEY);
        assert!(verifier.verify(&signed_heartbeat(0, 0, CLOCK + 10), CLOCK).is_ok());
        // Same sender, other link id, older timestamp: its own stream, accepted.
        assert!(verifier.verify(&signed_heartbeat(0, 1, CLOCK + 5), CLOCK).is_ok());
        assert!(matches!(
            verifier.verify(&signed_heartbeat(1, 0, CLOCK + 9), CLOCK),
            Err(VerifyError::Replayed { last, .. }) if last == CLOCK + 10
        ));
    }

    #[test]
    fn max_ahead_bounds_future_timestamps() {
        let mut verifier = Verifier::<2>::new(KEY).with_max_ahead(NEW_STREAM_WINDOW);
        assert!(verifier.verify(&signed_heartbeat(0, 0, CLOCK + NEW_STREAM_WINDOW), CLOCK).is_ok());
        assert_eq!(
            verifier.verify(&signed_heartbeat(0, 1, CLOCK + 3 * NEW_STREAM_WINDOW), CLOCK),
            Err(VerifyError::TooFarAhead {
                timestamp: CLOCK + 3 * NEW_STREAM_WINDOW,
                local: CLOCK + NEW_STREAM_WINDOW
            })
        );
    }

    #[test]
    fn a_full_stream_table_forgets_the_least_recently_used_stream() {
        let mut verifier = Verifier::<2>::new(KEY);
        assert!(verifier.verify(&signed_heartbeat(0, 0, CLOCK), CLOCK).is_ok());
        assert!(verifier.verify(&signed_heartbeat(0, 1, CLOCK), CLOCK).is_ok());
        assert!(verifier.verify(&signed_heartbeat(1, 0, CLOCK + 1), CLOCK).is_ok());
        // Link 2 evicts link 1 (used least recently); link 0 is still remembered.
        assert!(verifier.verify(&signed_heartbeat(0, 2, CLOCK), CLOCK).is_ok());
        assert!(matches!(
            verifier.verify(&signed_heartbeat(2, 0, CLOCK + 1), CLOCK),
            Err(VerifyError::Replayed { .. })
        ));
        // Link 1 is new again: within the minute its old frame passes, never an older one.
        assert!(verifier.verify(&signed_heartbeat(0, 1, CLOCK), CLOCK).is_ok());
    }

    #[test]
    fn signer_timestamps_always_increase() {
        let mut signer = Signer::new(KEY, 9);
        let mut stamps = Vec::new();
        for (seq, clock) in [(0, CLOCK), (1, CLOCK), (2, CLOCK - 100), (3, CLOCK + 50)] {
            let (mut buf, len) = heartbeat(seq);
            let len = signer.sign(&mut buf, len, HEARTBEAT_CRC_EXTRA, clock).expect("signable");
            let block = signature_block(&buf[..len]).expect("signed");
            assert_eq!(block.link_id, 9);
            stamps.push(block.timestamp);
        }
        assert_eq!(stamps, vec![CLOCK, CLOCK + 1, CLOCK + 2, CLOCK + 50]);
    }

    #[test]
    fn keys_read_from_raw_bytes_or_hex_text() {
        let hex = b"000102030405060708090a0b0c0d0e0f101112131415161718191A1B1C1D1E1F\n";
        let key = SigningKey::from_file_bytes(hex).expect("hex key");
        let expected: [u8; 32] = core::array::from_fn(|i| i as u8);
        assert_eq!(key.as_bytes(), &expected);
        assert_eq!(SigningKey::from_file_bytes(&expected), Ok(SigningKey::new(expected)));
        assert_eq!(SigningKey::from_file_bytes(b"abcd"), Err(KeyError::BadLength { got: 4 }));
        let mut not_hex = *b"000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f";
        not_hex[5] = b'g';
        assert_eq!(SigningKey::from_file_bytes(&not_hex), Err(KeyError::NotHex));
        // 32 bytes of text that are not a raw key still read as raw bytes: 32 is always raw.
        assert!(SigningKey::from_file_bytes(&[b' '; 32]).is_ok());
        assert_eq!(format!("{key:?}"), "SigningKey(..)");
    }

    #[test]
    fn unix_time_converts_to_signing_units() {
        let at = |s: u64, us: u32| timestamp_from_unix(Duration::new(s, us * 1000));
        assert_eq!(at(SIGNING_EPOCH_UNIX_S, 0), 0);
        assert_eq!(at(SIGNING_EPOCH_UNIX_S + 1, 25), TIMESTAMP_UNITS_PER_S + 2);
        assert_eq!(at(0, 0), 0);
        assert_eq!(timestamp_from_unix(Duration::MAX), MAX_TIMESTAMP);
    }
}
