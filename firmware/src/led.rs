//! What the board LED shows: a blink pattern per state, as a pure function of time.

/// The sensor's state as the LED shows it, in priority order (highest last wins in `App`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LedState {
    /// Powered, no audio frame yet: steady on.
    Booting,
    /// Estimates flowing: one short blink per second (a heartbeat).
    Running,
    /// No audio for longer than NO_AUDIO_TIMEOUT_MS (mic wiring, clocks): fast blink, 5 Hz.
    NoAudio,
    /// A mic clipped within the last second: double blink per second.
    Clipping,
}

/// Milliseconds without an audio block before the state becomes NoAudio (10 DMA blocks).
pub const NO_AUDIO_TIMEOUT_MS: u32 = 250;
/// How long a clip keeps the LED in the Clipping state.
pub const CLIP_HOLD_MS: u32 = 1000;

impl LedState {
    /// Whether the LED is lit at `now_ms`.
    pub fn is_on(self, now_ms: u32) -> bool {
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

    fn duty(state: LedState) -> usize {
        (0..1000).filter(|&t| state.is_on(t)).count()
    }

    #[test]
    fn patterns_are_distinct() {
        assert_eq!(duty(LedState::Booting), 1000);
        assert_eq!(duty(LedState::Running), 50);
        assert_eq!(duty(LedState::NoAudio), 500);
        assert_eq!(duty(LedState::Clipping), 160);
        // NoAudio blinks 5 times a second: count rising edges.
        let edges = (1..1000)
            .filter(|&t| LedState::NoAudio.is_on(t) && !LedState::NoAudio.is_on(t - 1))
            .count();
        assert_eq!(edges, 4); // rising at 200, 400, 600 and 800 ms (0 is the start)
    }
}
