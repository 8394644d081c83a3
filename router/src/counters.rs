//! Per-link traffic counters and the one-line status summary the router logs every few seconds.

use std::fmt;

/// What went through one link, both directions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Frames received and accepted by the splitter (checked or unchecked).
    pub rx_frames: u64,
    pub rx_bytes: u64,
    /// Received frames not forwarded anywhere: filtered, duplicate, loop, unroutable target.
    pub rx_dropped: u64,
    /// Received chunks dropped because this link's own input queue was full (streams, internal
    /// links), or datagrams the kernel dropped because the UDP socket's buffer was full (its
    /// SO_RXQ_OVFL count, charged to the peer whose datagram reported it).
    pub rx_overflow: u64,
    /// Datagrams longer than the receive buffer: their tail was cut off (counted, the rest routed).
    pub rx_truncated: u64,
    /// Candidates with a known message id and a wrong checksum.
    pub bad_crc: u64,
    /// Frames with a message id outside the dialect (forwarded unchecked, or dropped if configured).
    pub unchecked: u64,
    /// Bytes that were not part of any frame.
    pub garbage_bytes: u64,
    pub tx_frames: u64,
    pub tx_bytes: u64,
    /// Frames meant for this link that could not go out (link down, queue full, output filter).
    pub tx_dropped: u64,
    /// Unsigned frames dropped on a link that requires signing.
    pub unsigned_dropped: u64,
    /// Frames whose signature did not match the link's key.
    pub bad_signature: u64,
    /// Signed frames refused as replays (timestamp not newer, or a new stream too old).
    pub replayed: u64,
    /// Frames from a (sysid, compid) pinned to another link (an impostor).
    pub impostor: u64,
    /// Commands from a sysid the link may not command from, DISTANCE_SENSOR from a non-sensor.
    pub not_permitted: u64,
}

impl LinkCounters {
    /// Counts a frame refused by the link's signing rules.
    pub(crate) fn count_signature_drop(&mut self, drop: crate::signing::SignatureDrop) {
        use crate::signing::SignatureDrop;
        match drop {
            SignatureDrop::Unsigned => self.unsigned_dropped += 1,
            SignatureDrop::BadSignature => self.bad_signature += 1,
            SignatureDrop::Replayed => self.replayed += 1,
        }
    }
}

/// Human-readable byte count (B, kB, MB; decimal, as network tools print them).
struct Bytes(u64);

impl fmt::Display for Bytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const KB: f64 = 1e3;
        const MB: f64 = 1e6;
        let b = self.0 as f64;
        if b >= MB {
            write!(f, "{:.1} MB", b / MB)
        } else if b >= KB {
            write!(f, "{:.1} kB", b / KB)
        } else {
            write!(f, "{} B", self.0)
        }
    }
}

impl fmt::Display for LinkCounters {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "rx {} ({}) tx {} ({}) drop {}/{} overflow {} crc {} unchecked {}",
            self.rx_frames,
            Bytes(self.rx_bytes),
            self.tx_frames,
            Bytes(self.tx_bytes),
            self.rx_dropped,
            self.tx_dropped,
            self.rx_overflow,
            self.bad_crc,
            self.unchecked
        )?;
        if self.rx_truncated > 0 {
            write!(f, " truncated {}", self.rx_truncated)?;
        }
        // Signing and trust drops only where there are some: most links never have any.
        let signing = [self.unsigned_dropped, self.bad_signature, self.replayed];
        if signing.iter().any(|&n| n > 0) {
            write!(f, " unsigned/badsig/replay {}/{}/{}", signing[0], signing[1], signing[2])?;
        }
        if self.impostor + self.not_permitted > 0 {
            write!(f, " impostor {} denied {}", self.impostor, self.not_permitted)?;
        }
        Ok(())
    }
}
