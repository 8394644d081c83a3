//! Recorded propeller noise as a source: one channel of a WAV, resampled, scaled to unit RMS and
//! made seamlessly loopable (cross-faded ends), read from a chosen start offset.

use std::path::Path;
use std::sync::Arc;

use crate::data::load_recording;
use crate::error::SimError;
use crate::resample::resample;

/// Length of the cross-fade that joins the end of a recording to its start (20 ms).
pub const LOOP_CROSSFADE_S: f64 = 0.020;

/// A loopable, unit-RMS recording at the scene's sample rate.
#[derive(Debug, Clone)]
pub struct LoopBuffer {
    samples: Arc<Vec<f32>>,
}

impl LoopBuffer {
    /// Loads `channel` of `path` (see [`load_recording`]: embedded or on disk), resampled to `sample_rate_hz`.
    pub fn load(path: &Path, channel: usize, sample_rate_hz: f64) -> Result<Self, SimError> {
        let wav = load_recording(path)
            .map_err(|source| SimError::Recording { path: path.to_path_buf(), source })?;
        let ch = wav.channels.get(channel).ok_or_else(|| {
            SimError::InvalidScene(format!(
                "recording {} has {} channel(s), channel {channel} asked for",
                path.display(),
                wav.channels.len()
            ))
        })?;
        let resampled = resample(ch, f64::from(wav.sample_rate_hz), sample_rate_hz);
        Self::from_samples(resampled, sample_rate_hz).ok_or_else(|| {
            SimError::InvalidScene(format!("recording {} is too short or silent", path.display()))
        })
    }

    /// Makes a loop from samples already at the scene rate; `None` if too short or silent.
    pub fn from_samples(mut samples: Vec<f32>, sample_rate_hz: f64) -> Option<Self> {
        let fade = (LOOP_CROSSFADE_S * sample_rate_hz) as usize;
        if samples.len() < 4 * fade.max(1) {
            return None;
        }
        // Remove DC, then fold the last `fade` samples into the first with an equal-power fade.
        let mean = samples.iter().map(|&s| f64::from(s)).sum::<f64>() / samples.len() as f64;
        samples.iter_mut().for_each(|s| *s -= mean as f32);
        let len = samples.len() - fade;
        for i in 0..fade {
            let a = (i as f64 + 0.5) / fade as f64 * std::f64::consts::FRAC_PI_2;
            let head = f64::from(samples[i]) * a.sin();
            let tail = f64::from(samples[len + i]) * a.cos();
            samples[i] = (head + tail) as f32;
        }
        samples.truncate(len);
        let rms = (samples.iter().map(|&s| f64::from(s).powi(2)).sum::<f64>() / len as f64).sqrt();
        if rms < 1e-9 {
            return None;
        }
        samples.iter_mut().for_each(|s| *s = (f64::from(*s) / rms) as f32);
        Some(Self { samples: Arc::new(samples) })
    }

    /// Number of samples in one loop.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether the loop is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Sample at loop position `i` (wraps).
    #[inline]
    pub fn at(&self, i: usize) -> f32 {
        self.samples[i % self.samples.len()]
    }
}

/// A reader over a [`LoopBuffer`] starting at a given offset.
#[derive(Debug, Clone)]
pub struct RecordingPlayer {
    buffer: LoopBuffer,
    position: usize,
}

impl RecordingPlayer {
    /// Starts reading `buffer` at sample `offset` (wrapped).
    pub fn new(buffer: LoopBuffer, offset: usize) -> Self {
        let position = offset % buffer.len().max(1);
        Self { buffer, position }
    }

    /// Next sample.
    #[inline]
    pub fn next_sample(&mut self) -> f64 {
        let s = self.buffer.at(self.position);
        self.position += 1;
        if self.position == self.buffer.len() {
            self.position = 0;
        }
        f64::from(s)
    }
}
