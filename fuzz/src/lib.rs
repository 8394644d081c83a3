//! Shared input shaping for the fuzz targets: a fuzz input read as a script of pieces (raw bytes,
//! MAVLink frames forged with a correct checksum, corrupted or replayed frames), so the targets
//! reach past the checksum that random bytes almost never pass. Each piece carries three bits of
//! metadata the target uses as it likes (a link, a time step, where to cut a push).

use std::sync::OnceLock;

use propsonar_dialect::frame::{
    frame_crc, HEADER_LEN_V1, HEADER_LEN_V2, IFLAG_SIGNED, SIGNATURE_LEN, STX_V1, STX_V2,
};
use propsonar_dialect::frame_view::{CrcExtras, DialectCrcExtras, DialectLengths};
use propsonar_dialect::{MavMessage, Message};

/// The highest message id a script can ask for (two bytes; the dialects' ids are all below).
const MAX_MSG_ID: u32 = u16::MAX as u32;

/// One piece of a script: bytes to feed and three bits of target-defined metadata.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Piece {
    pub meta: u8,
    pub bytes: Vec<u8>,
}

/// A message a forged frame may be: id, CRC_EXTRA, MAVLink 1 payload length (its base fields) and
/// MAVLink 2 maximum (base plus extensions).
#[derive(Debug, Clone, Copy)]
struct Known {
    id: u32,
    crc_extra: u8,
    v1_len: Option<u8>,
    max_len: Option<u8>,
}

/// Messages a forged frame picks from.
#[derive(Debug, Clone)]
pub struct Forge {
    ids: Vec<Known>,
}

impl Forge {
    /// Every message of dialect `M` (ids up to [`MAX_MSG_ID`]).
    pub fn of<M: Message + DialectLengths>() -> Self {
        let extras = DialectCrcExtras::<M>::new();
        let ids = (0..=MAX_MSG_ID)
            .filter_map(|id| {
                let crc_extra = extras.crc_extra(id)?;
                let (v1_len, max_len) = (extras.v1_payload_len(id), extras.max_payload_len(id));
                Some(Known { id, crc_extra, v1_len, max_len })
            })
            .collect();
        Forge { ids }
    }

    /// Every message of the full propsonar dialect (common.xml + propsonar), built once.
    pub fn dialect() -> &'static Forge {
        static FORGE: OnceLock<Forge> = OnceLock::new();
        FORGE.get_or_init(Forge::of::<MavMessage>)
    }

    /// The first message at or after id `wanted` (wrapping around).
    fn pick(&self, wanted: u32) -> Known {
        let at = self.ids.partition_point(|known| known.id < wanted);
        let heartbeat = Known { id: 0, crc_extra: 50, v1_len: Some(9), max_len: Some(9) };
        self.ids.get(at).or(self.ids.first()).copied().unwrap_or(heartbeat)
    }

    /// Reads `data` as a script: each piece starts with an op byte. Low two bits: 0 raw bytes
    /// (op >> 2 of them), 1 a forged frame, 2 a forged frame with one byte flipped, 3 the previous
    /// frame again (a replay). For frames, op bit 2 asks for MAVLink 1 (ids below 256; its payload is the message's
    /// base length unless flags bit 1 is set; a MAVLink 2 payload is at most the message's maximum
    /// unless flags bit 1 is set) and the next
    /// bytes are: message id (2, little-endian: the first id of the dialect at or after it), sysid, compid, sequence, flags (bit 0: signed, with the
    /// 13 signature bytes following the payload), payload length, payload. The top three bits of
    /// the op byte are the piece's `meta`. Missing header bytes read as zero; a payload or raw piece cut short by the
    /// end of the input is as long as what is left (the frame's length byte says so).
    pub fn script(&self, data: &[u8]) -> Vec<Piece> {
        let mut input = Input(data);
        let mut pieces = Vec::new();
        let mut previous: Vec<u8> = Vec::new();
        while let Some(op) = input.byte() {
            let meta = op >> 5;
            let bytes = match op & 3 {
                0 => input.take(usize::from((op >> 2) & 7) * 8 + 1),
                kind @ (1 | 2) => {
                    let mut frame = self.frame(&mut input, op & 4 != 0);
                    if kind == 2 && !frame.is_empty() {
                        let at = usize::from(input.byte().unwrap_or(0)) % frame.len();
                        frame[at] ^= input.byte().unwrap_or(0).max(1);
                    }
                    previous.clone_from(&frame);
                    frame
                }
                _ => previous.clone(),
            };
            pieces.push(Piece { meta, bytes });
        }
        pieces
    }

    /// One frame with a correct checksum from the script's next bytes.
    fn frame(&self, input: &mut Input<'_>, v1: bool) -> Vec<u8> {
        let wanted = u32::from(u16::from_le_bytes([input.byte_or0(), input.byte_or0()]));
        let Known { id: msg_id, crc_extra, v1_len, max_len } = self.pick(wanted);
        let (sysid, compid, seq, flags) =
            (input.byte_or0(), input.byte_or0(), input.byte_or0(), input.byte_or0());
        let mut wanted_len = input.byte_or0();
        let v1 = v1 && msg_id < 256;
        if flags & 2 == 0 {
            // MAVLink 1 frames carry exactly the base fields, MAVLink 2 ones at most base plus
            // extensions (flags bit 1: any length).
            wanted_len = match (v1, v1_len, max_len) {
                (true, Some(len), _) => len,
                (false, _, Some(max)) => wanted_len.min(max),
                _ => wanted_len,
            };
        }
        let payload = input.take(usize::from(wanted_len));
        let payload_len = u8::try_from(payload.len()).unwrap_or(u8::MAX);
        let mut frame = if v1 {
            let mut f = vec![STX_V1, payload_len, seq, sysid, compid, msg_id as u8];
            debug_assert_eq!(f.len(), HEADER_LEN_V1);
            f.extend_from_slice(&payload);
            f
        } else {
            let signed = flags & 1 != 0;
            let id = msg_id.to_le_bytes();
            let incompat = if signed { IFLAG_SIGNED } else { 0 };
            let mut f = vec![
                STX_V2,
                payload_len,
                incompat,
                flags >> 1,
                seq,
                sysid,
                compid,
                id[0],
                id[1],
                id[2],
            ];
            debug_assert_eq!(f.len(), HEADER_LEN_V2);
            f.extend_from_slice(&payload);
            f
        };
        let crc = frame_crc(&frame[1..], crc_extra);
        frame.extend_from_slice(&crc.to_le_bytes());
        if frame[0] == STX_V2 && frame[2] & IFLAG_SIGNED != 0 {
            frame.extend_from_slice(&input.take(SIGNATURE_LEN));
        }
        frame
    }
}

/// The unread rest of a fuzz input.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn byte(&mut self) -> Option<u8> {
        let (&first, rest) = self.0.split_first()?;
        self.0 = rest;
        Some(first)
    }

    fn byte_or0(&mut self) -> u8 {
        self.byte().unwrap_or(0)
    }

    /// Up to `n` bytes: fewer where the input runs out (so the stream stays about as long as the
    /// input, and libFuzzer's -max_len bounds the work per input).
    fn take(&mut self, n: usize) -> Vec<u8> {
        let (taken, rest) = self.0.split_at(n.min(self.0.len()));
        self.0 = rest;
        taken.to_vec()
    }
}

/// The concatenated bytes of `pieces`.
pub fn stream(pieces: &[Piece]) -> Vec<u8> {
    pieces.iter().flat_map(|p| p.bytes.iter().copied()).collect()
}
