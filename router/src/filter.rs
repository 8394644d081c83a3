//! Per-link allow/block filters on message id, source system and source component. An empty allow
//! list allows everything; a block list always wins.

use serde::Deserialize;

use crate::mavframe::FrameHeader;

/// One direction's filter of a link (what it may receive from, or send to, the router).
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Filter {
    pub allow_msg_ids: Vec<u32>,
    pub block_msg_ids: Vec<u32>,
    pub allow_src_systems: Vec<u8>,
    pub block_src_systems: Vec<u8>,
    pub allow_src_components: Vec<u8>,
    pub block_src_components: Vec<u8>,
}

/// Whether `value` passes one allow/block pair.
fn passes<T: PartialEq>(allow: &[T], block: &[T], value: &T) -> bool {
    (allow.is_empty() || allow.contains(value)) && !block.contains(value)
}

impl Filter {
    /// Whether a frame with this header passes.
    pub fn accepts(&self, header: &FrameHeader) -> bool {
        passes(&self.allow_msg_ids, &self.block_msg_ids, &header.msg_id)
            && passes(&self.allow_src_systems, &self.block_src_systems, &header.sysid)
            && passes(&self.allow_src_components, &self.block_src_components, &header.compid)
    }

    /// Whether the filter lets everything through (then it is not checked at all).
    pub fn is_open(&self) -> bool {
        *self == Filter::default()
    }
}
