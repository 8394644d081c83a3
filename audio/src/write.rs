//! WAV output through hound: 16/24-bit integer PCM or 32-bit float, written block by block so a
//! file of any length streams to disk. Integer samples are scaled by 2^(bits-1), rounded, clamped.

use std::path::{Path, PathBuf};

use crate::WavError;

/// Sample encodings the writer can produce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SampleFormat {
    /// 16-bit signed integer PCM.
    Pcm16,
    /// 24-bit signed integer PCM.
    Pcm24,
    /// 32-bit IEEE float.
    #[default]
    Float32,
}

impl SampleFormat {
    /// Bytes per sample in the file.
    pub fn bytes_per_sample(self) -> u64 {
        match self {
            Self::Pcm16 => 2,
            Self::Pcm24 => 3,
            Self::Float32 => 4,
        }
    }
}

impl std::str::FromStr for SampleFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "pcm16" | "16" => Ok(Self::Pcm16),
            "pcm24" | "24" => Ok(Self::Pcm24),
            "f32" | "float32" | "32f" => Ok(Self::Float32),
            other => Err(format!("unknown sample format '{other}' (pcm16, pcm24, f32)")),
        }
    }
}

/// Largest data chunk a WAV can describe (its size field is 32 bits), less the header.
pub const MAX_DATA_BYTES: u64 = u32::MAX as u64 - 64;

/// A WAV file being written: blocks of deinterleaved channels in, one header at the end.
pub struct WavWriter {
    path: PathBuf,
    writer: hound::WavWriter<std::io::BufWriter<std::fs::File>>,
    format: SampleFormat,
    channels: usize,
    data_bytes: u64,
}

impl std::fmt::Debug for WavWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WavWriter")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("channels", &self.channels)
            .field("data_bytes", &self.data_bytes)
            .finish_non_exhaustive()
    }
}

impl WavWriter {
    /// Creates `path` for `channels` (1..=65535) at `sample_rate_hz`.
    pub fn create(
        path: impl AsRef<Path>,
        sample_rate_hz: u32,
        channels: usize,
        format: SampleFormat,
    ) -> Result<Self, WavError> {
        let path = path.as_ref().to_path_buf();
        if channels == 0 || channels > usize::from(u16::MAX) {
            return Err(WavError::Shape { path, reason: format!("{channels} channels") });
        }
        let (bits, sample_format) = match format {
            SampleFormat::Pcm16 => (16, hound::SampleFormat::Int),
            SampleFormat::Pcm24 => (24, hound::SampleFormat::Int),
            SampleFormat::Float32 => (32, hound::SampleFormat::Float),
        };
        let spec = hound::WavSpec {
            channels: channels as u16,
            sample_rate: sample_rate_hz,
            bits_per_sample: bits,
            sample_format,
        };
        let writer = hound::WavWriter::create(&path, spec).map_err(|e| match e {
            hound::Error::IoError(source) => WavError::Open { path: path.clone(), source },
            other => WavError::Write { path: path.clone(), reason: other.to_string() },
        })?;
        Ok(Self { path, writer, format, channels, data_bytes: 0 })
    }

    /// Appends one block: `channels` slices of equal length. A file that would outgrow a WAV's
    /// 4 GiB is an error before anything of the block is written.
    pub fn write_block(&mut self, block: &[impl AsRef<[f32]>]) -> Result<(), WavError> {
        let shape = |reason: String| WavError::Shape { path: self.path.clone(), reason };
        if block.len() != self.channels {
            return Err(shape(format!("{} channels, the file has {}", block.len(), self.channels)));
        }
        let frames = block.first().map_or(0, |c| c.as_ref().len());
        if block.iter().any(|c| c.as_ref().len() != frames) {
            return Err(shape("channels of different lengths".into()));
        }
        let bytes = frames as u64 * self.channels as u64 * self.format.bytes_per_sample();
        if self.data_bytes + bytes > MAX_DATA_BYTES {
            return Err(WavError::Write {
                path: self.path.clone(),
                reason: format!("more than the {MAX_DATA_BYTES} data bytes a WAV file can hold"),
            });
        }
        let full_scale = match self.format {
            SampleFormat::Pcm16 => 32_768.0,
            SampleFormat::Pcm24 => 8_388_608.0,
            SampleFormat::Float32 => 1.0,
        };
        // Same scale as the reader (2^(bits-1)), so a round trip is exact up to rounding.
        let (lo, hi) = (-full_scale, full_scale - 1.0);
        let path = &self.path;
        let err = |e: hound::Error| WavError::Write { path: path.clone(), reason: e.to_string() };
        for i in 0..frames {
            for ch in block {
                let s = ch.as_ref()[i];
                match self.format {
                    SampleFormat::Float32 => self.writer.write_sample(s),
                    _ => self
                        .writer
                        .write_sample((f64::from(s) * full_scale).round().clamp(lo, hi) as i32),
                }
                .map_err(err)?;
            }
        }
        self.data_bytes += bytes;
        Ok(())
    }

    /// Writes the header's sizes and closes the file.
    pub fn finalize(self) -> Result<(), WavError> {
        let path = self.path;
        self.writer.finalize().map_err(|e| WavError::Write { path, reason: e.to_string() })
    }
}

/// Writes deinterleaved channels (all the same length, at least one) as a WAV file.
pub fn write_wav(
    path: impl AsRef<Path>,
    sample_rate_hz: u32,
    channels: &[impl AsRef<[f32]>],
    format: SampleFormat,
) -> Result<(), WavError> {
    let mut writer = WavWriter::create(path, sample_rate_hz, channels.len(), format)?;
    writer.write_block(channels)?;
    writer.finalize()
}
