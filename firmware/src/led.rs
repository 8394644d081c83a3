//! What the board LED shows: a blink pattern per state, as a pure function of time.

use propsonar_time::{Duration, Instant};

/// The sensor's state as the LED shows it, in priority order (highest last wins in `App`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LedState {
    /// Powered, no audio frame yet: steady on.
    Booting,
    /// Estimates flowing: one short blink per second (a heartbeat).
    Running,
    /// No audio for longer than NO_AUDIO_TIMEOUT (mic wiring, clocks): fast blink, 5 Hz.
    NoAudio,
    /// A mic clipped within the last second: double blink per second.
    Clipping,
}

/// Time without an audio block before the state becomes NoAudio (10 DMA blocks).
pub const NO_AUDIO_TIMEOUT: Duration = Duration::from_millis(250);
/// How long a clip keeps the LED in the Clipping state.
pub const CLIP_HOLD: Duration = Duration::from_millis(1000);

/// Nanoseconds per millisecond: the patterns are laid out in milliseconds.
const NANOS_PER_MS: u64 = 1_000_000;

impl LedState {
    /// Whether the LED is lit at `now`.
    pub fn is_on(self, now: Instant) -> bool {
        let now_ms = now.as_nanos() / NANOS_PER_MS;
        let phase = now_ms % 1000;
        match self {
            LedState::Booting => true,
            LedState::Running => phase < 50,
            LedState::NoAudio => now_ms % 200 < 100,
            LedState::Clipping => phase < 80 || (160..240).contains(&phase),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on_at_ms(state: LedState, t_ms: u64) -> bool {
        state.is_on(Instant::from_millis(t_ms))
    }

    fn duty(state: LedState) -> usize {
        (0..1000).filter(|&t| on_at_ms(state, t)).count()
    }

    #[test]
    fn patterns_are_distinct() {
        assert_eq!(duty(LedState::Booting), 1000);
        assert_eq!(duty(LedState::Running), 50);
        assert_eq!(duty(LedState::NoAudio), 500);
        assert_eq!(duty(LedState::Clipping), 160);
        // NoAudio blinks 5 times a second: count rising edges.
        let edges = (1..1000)
            .filter(|&t| on_at_ms(LedState::NoAudio, t) && !on_at_ms(LedState::NoAudio, t - 1))
            .count();
        assert_eq!(edges, 4); // rising at 200, 400, 600 and 800 ms (0 is the start)
    }

    #[test]
    fn patterns_keep_their_phase_past_the_32_bit_millisecond_wrap() {
        // 2^32 ms (49.7 days) is a multiple of 1000 ms plus 296 ms: a u32 clock would jump there.
        let base_ms = 1000 * (u64::from(u32::MAX) / 1000 + 1);
        assert!(base_ms > u64::from(u32::MAX));
        for state in [LedState::Running, LedState::NoAudio, LedState::Clipping] {
            for t in 0..1000 {
                assert_eq!(on_at_ms(state, base_ms + t), on_at_ms(state, t), "{state:?} at {t} ms");
            }
        }
    }
}
