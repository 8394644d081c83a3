//! Reconnect delays for links that must never give up (serial replug, TCP client): doubling from a
//! short first retry up to a ceiling, back to the start after a success.

use std::time::Duration;

/// First retry after a failure: short, so a replugged cable is back almost at once.
pub const FIRST_RETRY: Duration = Duration::from_millis(100);
/// Longest wait between two attempts.
pub const MAX_RETRY: Duration = Duration::from_secs(2);

/// Exponential backoff state.
#[derive(Debug, Clone)]
pub struct Backoff {
    next: Duration,
}

impl Default for Backoff {
    fn default() -> Self {
        Backoff { next: FIRST_RETRY }
    }
}

impl Backoff {
    /// The delay before the next attempt (doubles each call, up to [`MAX_RETRY`]).
    pub fn next_delay(&mut self) -> Duration {
        let delay = self.next;
        self.next = (self.next * 2).min(MAX_RETRY);
        delay
    }

    /// After a successful connection.
    pub fn reset(&mut self) {
        self.next = FIRST_RETRY;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubles_to_the_ceiling_and_resets() {
        let mut backoff = Backoff::default();
        let delays: Vec<u64> = (0..7).map(|_| backoff.next_delay().as_millis() as u64).collect();
        assert_eq!(delays, [100, 200, 400, 800, 1600, 2000, 2000]);
        backoff.reset();
        assert_eq!(backoff.next_delay(), FIRST_RETRY);
    }
}
