//! propsonar-audio: audio in and out for propsonar. A streaming reader for WAV files and pipes
//! (every PCM/float container layout, bounded memory whatever the header claims) and for raw
//! interleaved PCM on stdin; a block-by-block WAV writer. Samples are f32 in [-1, 1], one `Vec`
//! per channel. Live input (`live`: pipes with stall detection; `device`: sound cards through cpal,
//! feature `cpal`) for `propsonar listen`. Not the acoustics (propsonar-sim) nor the estimator (propsonar-dsp).

#[cfg(feature = "cpal")]
pub mod device;
mod error;
pub mod live;
pub mod pcm;
pub mod read;
pub mod write;

use std::path::Path;

pub use error::WavError;
pub use read::{
    open_wav_input, AudioStream, InputStream, RawFormat, WavStream, MAX_CHANNELS,
    READ_BUDGET_BYTES, STDIN_NAME,
};
pub use write::{write_wav, SampleFormat, WavWriter};

/// A decoded WAV file: deinterleaved channels of f32 samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Wav {
    /// Sample rate in Hz.
    pub sample_rate_hz: u32,
    /// One vector per channel, all the same length.
    pub channels: Vec<Vec<f32>>,
}

impl Wav {
    /// Number of frames (samples per channel).
    pub fn frames(&self) -> usize {
        self.channels.first().map_or(0, Vec::len)
    }

    /// Duration in seconds.
    pub fn duration_s(&self) -> f64 {
        self.frames() as f64 / f64::from(self.sample_rate_hz.max(1))
    }
}

/// Frames [`read_wav`] asks for per block.
const WHOLE_FILE_BLOCK_FRAMES: usize = 16_384;
/// Most frames [`read_wav`] reserves up front from the header (~95 s at 44.1 kHz); longer files grow.
const MAX_RESERVE_FRAMES: usize = 1 << 22;

/// Reads a whole WAV file into deinterleaved f32 channels.
pub fn read_wav(path: impl AsRef<Path>) -> Result<Wav, WavError> {
    read_all(WavStream::open(path)?)
}

/// Reads a whole WAV held in memory (e.g. one embedded with `include_bytes!`), named `name` in errors.
pub fn read_wav_bytes(bytes: &[u8], name: &str) -> Result<Wav, WavError> {
    read_all(AudioStream::wav(bytes, name, Some(bytes.len() as u64))?)
}

fn read_all<R: std::io::Read>(mut stream: AudioStream<R>) -> Result<Wav, WavError> {
    let n_ch = stream.channels();
    // Reserve what the header announces, up to a bound: a lying header cannot demand gigabytes.
    let reserve = stream.frames().min(MAX_RESERVE_FRAMES);
    let mut channels = vec![Vec::with_capacity(reserve); n_ch];
    let mut block = Vec::new();
    while stream.read_block(&mut block, WHOLE_FILE_BLOCK_FRAMES)? > 0 {
        for (all, part) in channels.iter_mut().zip(&block) {
            all.extend_from_slice(part);
        }
    }
    Ok(Wav { sample_rate_hz: stream.sample_rate_hz(), channels })
}
