//! Optional de-duplication window: a frame whose exact bytes were already routed within the window
//! is dropped (redundant paths, loops through other routers). Off when the window is zero.

use std::collections::hash_map::DefaultHasher;
use std::collections::{HashMap, VecDeque};
use std::hash::{Hash, Hasher};

use propsonar_time::{Duration, Instant};

/// Hashes of recently routed frames with the time they were first seen.
#[derive(Debug, Default)]
pub struct Dedup {
    window: Duration,
    first_seen: HashMap<u64, Instant>,
    /// `(first seen, hash)`, oldest first: what [`Dedup::expire`] forgets next.
    order: VecDeque<(Instant, u64)>,
}

impl Dedup {
    pub fn new(window: Duration) -> Self {
        Dedup { window, ..Dedup::default() }
    }

    /// Records `frame` at `now`; true if the same bytes were seen less than `window` ago.
    pub fn is_duplicate(&mut self, now: Instant, frame: &[u8]) -> bool {
        if self.window.is_zero() {
            return false;
        }
        self.expire(now);
        let mut hasher = DefaultHasher::new();
        frame.hash(&mut hasher);
        let hash = hasher.finish();
        if self.first_seen.contains_key(&hash) {
            return true;
        }
        self.first_seen.insert(hash, now);
        self.order.push_back((now, hash));
        false
    }

    /// When the oldest remembered frame leaves the window; `None` when nothing is remembered.
    pub fn next_expiry(&self) -> Option<Instant> {
        self.order.front().map(|&(at, _)| at + self.window)
    }

    /// Forgets every frame first seen `window` or longer before `now`.
    pub fn expire(&mut self, now: Instant) {
        while let Some(&(at, hash)) = self.order.front() {
            if now - at < self.window {
                break;
            }
            self.order.pop_front();
            if self.first_seen.get(&hash) == Some(&at) {
                self.first_seen.remove(&hash);
            }
        }
    }

    /// Frames remembered now.
    pub fn len(&self) -> usize {
        self.first_seen.len()
    }

    /// Whether no frame is remembered.
    pub fn is_empty(&self) -> bool {
        self.first_seen.is_empty()
    }
}
