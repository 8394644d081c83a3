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
    /// Received chunks (datagrams, reads) dropped because this link's own input queue was full.
    pub rx_overflow: u64,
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
        )
    }
}
