//! What the router must know per message id without decoding payloads: the crc_extra byte that seeds
//! the checksum, the payload offsets of target_system / target_component (as mavlink-router's
//! generated `mavlink_msg_entry_t` table has them) and the payload lengths a frame may announce (MAVLink
//! 1: the base fields; MAVLink 2: at most base plus extensions), which let the scanner reject a
//! candidate by its header, before any checksum.
//!
//! Looked up several times per frame (header check, checksum, target), so the ids below
//! [`DENSE_IDS`] (all of common.xml's but a few) sit in one array indexed by id: a lookup is one
//! cache line, where a hash map cost a keyed hash and three lines, at 1k frames/s all cold (see
//! router/benches/router_core.rs).

use std::sync::OnceLock;

use propsonar_dialect::frame_view::{CrcExtras, DialectCrcExtras, DialectLengths};
use propsonar_dialect::mavlink_core::{MavlinkVersion, Message};

/// Value written into a target field while probing for its offset (any nonzero byte would do).
const PROBE_BYTE: u8 = 0xA5;
/// A payload buffer as large as `Message::ser` may need (it panics on anything smaller than 280).
const SER_BUF_LEN: usize = 280;

/// Per-message facts from the dialect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageInfo {
    /// The CRC_EXTRA byte (mavlink.io, "CRC_EXTRA Calculation").
    pub crc_extra: u8,
    /// Byte offset of `target_system` in the wire payload, if the message has one.
    pub target_system_offset: Option<u8>,
    /// Byte offset of `target_component` in the wire payload, if the message has one.
    pub target_component_offset: Option<u8>,
    /// Payload length of a MAVLink 1 frame of this message (its base fields), if known.
    pub v1_payload_len: Option<u8>,
    /// Largest payload of a MAVLink 2 frame of this message (base plus extensions), if known.
    pub max_payload_len: Option<u8>,
}

/// Message ids below this are found by index; the others by binary search.
const DENSE_IDS: usize = 512;

/// Message id -> [`MessageInfo`] for every message of a dialect.
#[derive(Debug, Clone)]
pub struct MessageTable {
    /// Indexed by message id, for ids below [`DENSE_IDS`].
    dense: Box<[Option<MessageInfo>]>,
    /// The other ids, sorted.
    sparse: Vec<(u32, MessageInfo)>,
    len: usize,
}

impl Default for MessageTable {
    fn default() -> Self {
        MessageTable::from_entries([])
    }
}

impl MessageTable {
    /// A table from explicit entries (tests, or dialects known only at run time); where an id
    /// comes twice, the last entry counts.
    pub fn from_entries(entries: impl IntoIterator<Item = (u32, MessageInfo)>) -> Self {
        let mut dense = vec![None; DENSE_IDS].into_boxed_slice();
        let mut sparse: Vec<(u32, MessageInfo)> = Vec::new();
        for (id, info) in entries {
            match dense.get_mut(id as usize) {
                Some(slot) => *slot = Some(info),
                None => match sparse.iter_mut().find(|(known, _)| *known == id) {
                    Some(entry) => entry.1 = info,
                    None => sparse.push((id, info)),
                },
            }
        }
        sparse.sort_unstable_by_key(|&(id, _)| id);
        let len = dense.iter().flatten().count() + sparse.len();
        MessageTable { dense, sparse, len }
    }

    /// The table of propsonar's dialect (common.xml + propsonar.xml), built once.
    pub fn propsonar() -> &'static MessageTable {
        static TABLE: OnceLock<MessageTable> = OnceLock::new();
        TABLE.get_or_init(|| {
            MessageTable::from_dialect::<propsonar_dialect::MavMessage>(
                propsonar_dialect::MavMessage::all_ids(),
            )
        })
    }

    /// Builds the table of a generated dialect: crc_extra from the generated code, and the target
    /// offsets found by serialising each message's default with a marked target field and seeing
    /// which payload byte changes (the generated field order is the wire order).
    pub fn from_dialect<M: Message + DialectLengths>(ids: &[u32]) -> Self {
        let entries = ids.iter().filter_map(|&id| {
            let info = MessageInfo {
                crc_extra: M::extra_crc(id),
                target_system_offset: probe_offset::<M>(id, |m| m.target_system_id_mut())?,
                target_component_offset: probe_offset::<M>(id, |m| m.target_component_id_mut())?,
                v1_payload_len: DialectCrcExtras::<M>::new().v1_payload_len(id),
                max_payload_len: M::max_payload_len(id),
            };
            Some((id, info))
        });
        MessageTable::from_entries(entries)
    }

    /// The facts for `msg_id`, or `None` when the dialect does not define it.
    #[inline]
    pub fn get(&self, msg_id: u32) -> Option<MessageInfo> {
        match self.dense.get(msg_id as usize) {
            Some(slot) => *slot,
            None => self
                .sparse
                .binary_search_by_key(&msg_id, |&(id, _)| id)
                .ok()
                .map(|at| self.sparse[at].1),
        }
    }

    /// Number of message ids known.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no message id is known.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl CrcExtras for MessageTable {
    #[inline]
    fn crc_extra(&self, msg_id: u32) -> Option<u8> {
        self.get(msg_id).map(|info| info.crc_extra)
    }

    #[inline]
    fn v1_payload_len(&self, msg_id: u32) -> Option<u8> {
        self.get(msg_id).and_then(|info| info.v1_payload_len)
    }

    #[inline]
    fn max_payload_len(&self, msg_id: u32) -> Option<u8> {
        self.get(msg_id).and_then(|info| info.max_payload_len)
    }
}

/// Offset in the wire payload of message `id` of the field `field` selects: `Some(None)` if the
/// message has no such field, `None` if `id` is not in the dialect.
fn probe_offset<M: Message>(
    id: u32,
    field: impl Fn(&mut M) -> Option<&mut u8>,
) -> Option<Option<u8>> {
    let plain = M::default_message_from_id(id)?;
    let mut marked = M::default_message_from_id(id)?;
    let Some(slot) = field(&mut marked) else {
        return Some(None);
    };
    *slot = PROBE_BYTE;
    let (mut plain_buf, mut marked_buf) = ([0u8; SER_BUF_LEN], [0u8; SER_BUF_LEN]);
    let plain_len = plain.ser(MavlinkVersion::V2, &mut plain_buf);
    let marked_len = marked.ser(MavlinkVersion::V2, &mut marked_buf);
    // MAVLink 2 trims trailing zeros, so compare over the longer of the two lengths.
    let offset = (0..plain_len.max(marked_len)).find(|&i| plain_buf[i] != marked_buf[i]);
    Some(offset.and_then(|o| u8::try_from(o).ok()))
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    fn info(n: u32) -> MessageInfo {
        MessageInfo {
            crc_extra: n as u8,
            target_system_offset: (n % 3 == 0).then_some((n % 200) as u8),
            target_component_offset: None,
            v1_payload_len: Some((n % 250) as u8),
            max_payload_len: (n % 5 != 0).then_some((n % 255) as u8),
        }
    }

    #[test]
    fn lookups_agree_with_a_hash_map_for_every_id_dense_or_sparse_last_entry_winning() {
        // Ids on both sides of the dense range, some twice (the last one counts), and the
        // extremes.
        let mut entries: Vec<(u32, MessageInfo)> = Vec::new();
        let mut state = 0x9E37_79B9u32;
        for n in 0..600 {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let id = if n % 2 == 0 { state % 1024 } else { state % 70_000 };
            entries.push((id, info(n)));
        }
        entries.extend([(0, info(7)), (511, info(8)), (512, info(9)), (u32::MAX, info(10))]);
        entries.push((entries[3].0, info(11)));
        let naive: HashMap<u32, MessageInfo> = entries.iter().copied().collect();
        let table = MessageTable::from_entries(entries);
        assert_eq!(table.len(), naive.len());
        for id in (0..70_000).chain([u32::MAX - 1, u32::MAX]) {
            assert_eq!(table.get(id), naive.get(&id).copied(), "message id {id}");
        }
        assert!(MessageTable::default().is_empty());
        assert_eq!(MessageTable::default().get(0), None);
    }

    #[test]
    fn the_dialect_table_has_heartbeat_and_the_propsonar_messages() {
        let table = MessageTable::propsonar();
        assert_eq!(table.get(0).map(|i| i.crc_extra), Some(50), "HEARTBEAT's CRC_EXTRA");
        assert!(table.get(53_100).is_some() && table.get(53_101).is_some());
        assert_eq!(table.get(53_099), None);
    }
}
