//! Optional de-duplication window: a frame whose exact bytes were already routed within the window
//! is dropped (redundant paths, loops through other routers). Off when the window is zero.

use std::collections::hash_map::DefaultHasher;
use std::collections::{HashMap, VecDeque};
use std::hash::{Hash, Hasher};
use std::time::Duration;

/// Hashes of recently routed frames with the time they were first seen.
#[derive(Debug, Default)]
pub struct Dedup {
    window: Duration,
    first_seen: HashMap<u64, Duration>,
    order: VecDeque<(Duration, u64)>,
}

impl Dedup {
    pub fn new(window: Duration) -> Self {
        Dedup { window, ..Dedup::default() }
    }

    /// Records `frame` at `now`; true if the same bytes were seen less than `window` ago.
    pub fn is_duplicate(&mut self, now: Duration, frame: &[u8]) -> bool {
        if self.window.is_zero() {
            return false;
        }
        while let Some(&(at, hash)) = self.order.front() {
            if now.saturating_sub(at) < self.window {
                break;
            }
            self.order.pop_front();
            if self.first_seen.get(&hash) == Some(&at) {
                self.first_seen.remove(&hash);
            }
        }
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
}
