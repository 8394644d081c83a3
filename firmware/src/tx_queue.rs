//! Outgoing byte queue of one port: whole MAVLink frames in, any number of bytes out (as the
//! UART FIFO or USB endpoint accepts them). A frame that does not fit is dropped whole, never cut.

use heapless::Deque;

/// Bytes buffered per port: > 1 s of the default stream at 115200 baud is not needed (stale
/// distances are useless), ~2 s of the status/parameter bursts is.
pub const TX_QUEUE_BYTES: usize = 2048;

#[derive(Debug, Default)]
pub struct TxQueue {
    bytes: Deque<u8, TX_QUEUE_BYTES>,
    dropped_frames: u32,
}

impl TxQueue {
    pub fn new() -> Self {
        Self::default()
    }

    /// Queues a whole frame; returns false (and counts it) if it does not fit.
    pub fn push_frame(&mut self, frame: &[u8]) -> bool {
        if self.bytes.capacity() - self.bytes.len() < frame.len() {
            self.dropped_frames = self.dropped_frames.wrapping_add(1);
            return false;
        }
        for &b in frame {
            // Cannot fail: space checked above.
            let _ = self.bytes.push_back(b);
        }
        true
    }

    /// The oldest queued bytes (a contiguous run, possibly not all of them).
    pub fn peek(&self) -> &[u8] {
        self.bytes.as_slices().0
    }

    /// Removes `n` bytes from the front (after they were written out).
    pub fn consume(&mut self, n: usize) {
        for _ in 0..n.min(self.bytes.len()) {
            self.bytes.pop_front();
        }
    }

    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    pub fn clear(&mut self) {
        self.bytes.clear();
    }

    /// Frames dropped for lack of space since boot.
    pub fn dropped_frames(&self) -> u32 {
        self.dropped_frames
    }

    /// Takes everything queued (tests and the QEMU harness).
    pub fn drain_to(&mut self, out: &mut impl Extend<u8>) {
        out.extend(self.bytes.iter().copied());
        self.bytes.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_kept_whole_or_dropped_whole() {
        let mut q = TxQueue::new();
        let big = [7u8; TX_QUEUE_BYTES - 10];
        assert!(q.push_frame(&big));
        assert!(!q.push_frame(&[1u8; 11]));
        assert_eq!(q.dropped_frames(), 1);
        assert!(q.push_frame(&[2u8; 10]));
        assert_eq!(q.len(), TX_QUEUE_BYTES);
        q.consume(TX_QUEUE_BYTES - 10);
        let mut rest = Vec::new();
        while !q.is_empty() {
            let n = q.peek().len().min(3);
            rest.extend_from_slice(&q.peek()[..n]);
            q.consume(n);
        }
        assert_eq!(rest, vec![2u8; 10]);
    }
}
