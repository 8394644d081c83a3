//! WAV input and output through hound: 8/16/24/32-bit integer PCM and 32-bit float, any channel count.
//!
//! Samples are f32 in [-1, 1], one `Vec` per channel; integer output is clamped and rounded.

use std::path::{Path, PathBuf};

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

/// Sample encodings [`write_wav`] can produce.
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

/// What can go wrong reading or writing a WAV file.
#[derive(Debug, thiserror::Error)]
pub enum WavError {
    /// The file does not exist or cannot be opened.
    #[error("cannot open {}: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a WAV file hound can decode, or is truncated.
    #[error("{}: not a readable WAV file ({source})", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        source: hound::Error,
    },
    /// A sample encoding this module does not handle (e.g. 64-bit float).
    #[error("{}: unsupported sample format ({bits}-bit {kind})", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// Bits per sample.
        bits: u16,
        /// "int" or "float".
        kind: &'static str,
    },
    /// Channels passed to [`write_wav`] are empty or of different lengths.
    #[error("cannot write {}: {reason}", path.display())]
    Shape {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// Reads a whole WAV file into deinterleaved f32 channels.
pub fn read_wav(path: impl AsRef<Path>) -> Result<Wav, WavError> {
    let path = path.as_ref();
    let reader = open_reader(path)?;
    let spec = reader.spec();
    let n_ch = usize::from(spec.channels.max(1));
    if let Some(channels) = read_pcm_fast(reader, path)? {
        return Ok(Wav { sample_rate_hz: spec.sample_rate, channels });
    }
    // Other encodings (8/32-bit int, odd sizes) through hound's generic sample iterator.
    let reader = open_reader(path)?;
    let interleaved: Vec<f32> = match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Float, 32) => reader.into_samples::<f32>().collect::<Result<_, _>>(),
        (hound::SampleFormat::Int, bits @ 1..=32) => {
            let scale = 1.0 / (1u64 << (bits - 1)) as f64;
            reader
                .into_samples::<i32>()
                .map(|s| s.map(|v| (f64::from(v) * scale) as f32))
                .collect::<Result<_, _>>()
        }
        (fmt, bits) => {
            let kind = if fmt == hound::SampleFormat::Float { "float" } else { "int" };
            return Err(WavError::Unsupported { path: path.to_path_buf(), bits, kind });
        }
    }
    .map_err(|source| WavError::Format { path: path.to_path_buf(), source })?;
    Ok(Wav { sample_rate_hz: spec.sample_rate, channels: deinterleave(&interleaved, n_ch) })
}

type FileReader = hound::WavReader<std::io::BufReader<std::fs::File>>;

fn open_reader(path: &Path) -> Result<FileReader, WavError> {
    let file = std::fs::File::open(path)
        .map_err(|source| WavError::Open { path: path.to_path_buf(), source })?;
    hound::WavReader::new(std::io::BufReader::new(file))
        .map_err(|source| WavError::Format { path: path.to_path_buf(), source })
}

fn deinterleave(interleaved: &[f32], n_ch: usize) -> Vec<Vec<f32>> {
    let frames = interleaved.len() / n_ch;
    let mut channels = vec![Vec::with_capacity(frames); n_ch];
    for frame in interleaved.chunks_exact(n_ch) {
        for (ch, &s) in channels.iter_mut().zip(frame) {
            ch.push(s);
        }
    }
    channels
}

/// 16-bit PCM and 32-bit float decoded straight from the data chunk's bytes (hound has parsed
/// the header and stops at the data), several times faster than per-sample decoding.
fn read_pcm_fast(reader: FileReader, path: &Path) -> Result<Option<Vec<Vec<f32>>>, WavError> {
    use std::io::Read;
    let spec = reader.spec();
    let width = match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Int, 16) => 2,
        (hound::SampleFormat::Float, 32) => 4,
        _ => return Ok(None),
    };
    let n_ch = usize::from(spec.channels.max(1));
    let samples = reader.len() as usize;
    let mut bytes = vec![0u8; samples * width];
    reader.into_inner().read_exact(&mut bytes).map_err(|e| WavError::Format {
        path: path.to_path_buf(),
        source: hound::Error::IoError(e),
    })?;
    // Decode and deinterleave in one pass, channel by channel (sequential writes).
    let frame = n_ch * width;
    let channels = (0..n_ch)
        .map(|c| {
            let at = bytes.chunks_exact(frame).map(|f| &f[c * width..(c + 1) * width]);
            if width == 2 {
                at.map(|b| f32::from(i16::from_le_bytes([b[0], b[1]])) / 32768.0).collect()
            } else {
                at.map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
            }
        })
        .collect();
    Ok(Some(channels))
}

/// Writes deinterleaved channels (all the same length, at least one) as a WAV file.
pub fn write_wav(
    path: impl AsRef<Path>,
    sample_rate_hz: u32,
    channels: &[impl AsRef<[f32]>],
    format: SampleFormat,
) -> Result<(), WavError> {
    let path = path.as_ref();
    let shape = |reason: String| WavError::Shape { path: path.to_path_buf(), reason };
    let n_ch = channels.len();
    if n_ch == 0 || n_ch > usize::from(u16::MAX) {
        return Err(shape(format!("{n_ch} channels")));
    }
    let frames = channels[0].as_ref().len();
    if channels.iter().any(|c| c.as_ref().len() != frames) {
        return Err(shape("channels of different lengths".into()));
    }
    let (bits, sample_format) = match format {
        SampleFormat::Pcm16 => (16, hound::SampleFormat::Int),
        SampleFormat::Pcm24 => (24, hound::SampleFormat::Int),
        SampleFormat::Float32 => (32, hound::SampleFormat::Float),
    };
    let spec = hound::WavSpec {
        channels: n_ch as u16,
        sample_rate: sample_rate_hz,
        bits_per_sample: bits,
        sample_format,
    };
    let format_err = |source| WavError::Format { path: path.to_path_buf(), source };
    let mut writer = hound::WavWriter::create(path, spec).map_err(|e| match e {
        hound::Error::IoError(source) => WavError::Open { path: path.to_path_buf(), source },
        other => format_err(other),
    })?;
    // Same scale as read_wav (2^(bits-1)), so a round trip is exact up to rounding.
    let full_scale = (1i64 << (bits - 1)) as f64;
    let (lo, hi) = (-full_scale, full_scale - 1.0);
    for i in 0..frames {
        for ch in channels {
            let s = ch.as_ref()[i];
            let r = match format {
                SampleFormat::Float32 => writer.write_sample(s),
                _ => writer.write_sample((f64::from(s) * full_scale).round().clamp(lo, hi) as i32),
            };
            r.map_err(format_err)?;
        }
    }
    writer.finalize().map_err(format_err)
}
