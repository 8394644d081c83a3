//! The in-process MAVLink "wire" between nodes: every message is encoded to a real MAVLink 2
//! frame (numbered per sender) and decoded again, so virtual runs exercise the same bytes as a link.

use std::collections::HashMap;

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::{encode, Decoder, MavHeader, MavlinkVersion, MAX_FRAME_LEN};

use super::Sender;

/// One direction of a link: numbers each sender's frames and decodes them at the other end.
#[derive(Debug)]
pub struct Wire {
    sequences: HashMap<Sender, u8>,
    decoder: Decoder<MavMessage>,
    /// Frames that failed to encode or decode (always 0 unless something is broken).
    pub errors: u64,
}

impl Default for Wire {
    fn default() -> Self {
        Self::new()
    }
}

impl Wire {
    pub fn new() -> Self {
        Wire { sequences: HashMap::new(), decoder: Decoder::new(), errors: 0 }
    }

    /// Encodes `message` from `sender` into `frame`, with the sender's next sequence number.
    pub fn encode(
        &mut self,
        sender: Sender,
        message: &MavMessage,
        frame: &mut [u8; MAX_FRAME_LEN],
    ) -> Option<usize> {
        let seq = self.sequences.entry(sender).or_insert(0);
        let header =
            MavHeader { system_id: u32::from(sender.0), component_id: sender.1, sequence: *seq };
        *seq = seq.wrapping_add(1);
        match encode(MavlinkVersion::V2, header, message, frame) {
            Ok(len) => Some(len),
            Err(_) => {
                self.errors += 1;
                None
            }
        }
    }

    /// Encodes `message` from `sender` and returns what the receiver decodes.
    pub fn carry(
        &mut self,
        sender: Sender,
        message: &MavMessage,
    ) -> Option<(MavHeader, MavMessage)> {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let len = self.encode(sender, message, &mut frame)?;
        let mut out = None;
        for event in self.decoder.feed(&frame[..len]) {
            match event {
                Ok(decoded) => out = Some((decoded.header, decoded.message)),
                Err(_) => self.errors += 1,
            }
        }
        out
    }
}
