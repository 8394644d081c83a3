//! In-process MAVLink "wire": every message between simulated components is encoded to a real
//! MAVLink 2 frame and decoded again, so the SITL exercises the same bytes as a UDP link.

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::{encode, Decoder, MavHeader, MavlinkVersion, MAX_FRAME_LEN};

/// One direction of a link: numbers the frames of one sender and decodes them at the other end.
#[derive(Debug)]
pub struct WirePipe {
    sequence: u8,
    decoder: Decoder<MavMessage>,
    /// Frames that failed to encode or decode (always 0 unless something is broken).
    pub errors: u64,
}

impl Default for WirePipe {
    fn default() -> Self {
        Self::new()
    }
}

impl WirePipe {
    pub fn new() -> Self {
        WirePipe { sequence: 0, decoder: Decoder::new(), errors: 0 }
    }

    /// Encodes `message` from `sender` and returns what the receiver decodes.
    pub fn carry(
        &mut self,
        sender: MavHeader,
        message: &MavMessage,
    ) -> Option<(MavHeader, MavMessage)> {
        let header = MavHeader { sequence: self.sequence, ..sender };
        self.sequence = self.sequence.wrapping_add(1);
        let mut frame = [0u8; MAX_FRAME_LEN];
        let Ok(len) = encode(MavlinkVersion::V2, header, message, &mut frame) else {
            self.errors += 1;
            return None;
        };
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
