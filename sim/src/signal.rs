//! What each source emits: white, pink, synthetic propeller, a recording, or test impulses.
//!
//! [`SignalModel`] is the description in a scene; [`SignalGen`] the running, seeded generator.
//! All noise models are scaled to unit RMS; the source's level scales them.

use std::path::PathBuf;

use crate::noise::{PinkNoise, WhiteNoise};
use crate::propeller::{PropellerNoise, PropellerParams};
use crate::recording::{LoopBuffer, RecordingPlayer};

/// Relative spread (1 sigma) of the shaft rate between synthetic propellers of one scene (3 %).
pub const PROPELLER_RATE_JITTER: f64 = 0.03;

/// The signal a source emits.
#[derive(Debug, Clone, PartialEq)]
pub enum SignalModel {
    /// Unit-variance white Gaussian noise.
    White,
    /// Unit-RMS pink (1/f) noise.
    Pink,
    /// Synthetic propeller: shaft harmonics over a broadband floor (rate jittered per source).
    Propeller(PropellerParams),
    /// One channel of a WAV file, resampled, unit RMS, looped, starting at `offset_s`.
    Recording {
        /// The WAV file.
        path: PathBuf,
        /// Which channel of it.
        channel: usize,
        /// Where in the recording this source starts (seconds, wraps).
        offset_s: f64,
    },
    /// Unit impulses emitted at these times (seconds): for closed-form tests.
    Impulses(Vec<f64>),
    /// Nothing.
    Silence,
}

/// A running generator; `next_sample` returns the sample for consecutive emission indices.
#[derive(Debug, Clone)]
pub enum SignalGen {
    /// See [`SignalModel::White`].
    White(WhiteNoise),
    /// See [`SignalModel::Pink`].
    Pink(PinkNoise),
    /// See [`SignalModel::Propeller`].
    Propeller(Box<PropellerNoise>),
    /// See [`SignalModel::Recording`].
    Recording(RecordingPlayer),
    /// Sorted emission indices of the impulses and the next one to emit.
    Impulses {
        /// Sample indices.
        at: Vec<i64>,
        /// Index into `at` of the next impulse.
        next: usize,
    },
    /// See [`SignalModel::Silence`].
    Silence,
}

impl SignalGen {
    /// Builds the generator for `model` on its own random stream. `recording` must be the loaded
    /// buffer when `model` is a recording.
    pub fn new(
        model: &SignalModel,
        sample_rate_hz: f64,
        seed: u64,
        stream: u64,
        recording: Option<LoopBuffer>,
    ) -> Self {
        match model {
            SignalModel::White => Self::White(WhiteNoise::new(seed, stream)),
            SignalModel::Pink => Self::Pink(PinkNoise::new(seed, stream)),
            SignalModel::Propeller(p) => Self::Propeller(Box::new(PropellerNoise::new(
                p,
                sample_rate_hz,
                seed,
                stream,
                PROPELLER_RATE_JITTER,
            ))),
            SignalModel::Recording { offset_s, .. } => match recording {
                Some(buf) => {
                    let offset = (offset_s.max(0.0) * sample_rate_hz) as usize;
                    Self::Recording(RecordingPlayer::new(buf, offset))
                }
                None => Self::Silence,
            },
            SignalModel::Impulses(times) => {
                let mut at: Vec<i64> =
                    times.iter().map(|t| (t * sample_rate_hz).round() as i64).collect();
                at.sort_unstable();
                Self::Impulses { at, next: 0 }
            }
            SignalModel::Silence => Self::Silence,
        }
    }

    /// The sample for emission index `index` (called with consecutive indices).
    #[inline]
    pub fn next_sample(&mut self, index: i64) -> f64 {
        match self {
            Self::White(g) => g.next_sample(),
            Self::Pink(g) => g.next_sample(),
            Self::Propeller(g) => g.next_sample(),
            Self::Recording(g) => g.next_sample(),
            Self::Impulses { at, next } => {
                while *next < at.len() && at[*next] < index {
                    *next += 1;
                }
                if *next < at.len() && at[*next] == index {
                    *next += 1;
                    1.0
                } else {
                    0.0
                }
            }
            Self::Silence => 0.0,
        }
    }
}
