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
    let mut stream = WavStream::open(path)?;
    let n_ch = stream.channels();
    // Reserve what the header announces, up to a bound: a corrupt header cannot demand gigabytes
    // before the short data chunk is found (a Format error).
    let reserve = stream.frames().min(MAX_RESERVE_FRAMES);
    let mut channels = vec![Vec::with_capacity(reserve); n_ch];
    let mut block = vec![Vec::new(); n_ch];
    while stream.read_block(&mut block, STREAM_BLOCK_FRAMES)? > 0 {
        for (all, part) in channels.iter_mut().zip(&block) {
            all.extend_from_slice(part);
        }
    }
    Ok(Wav { sample_rate_hz: stream.sample_rate_hz(), channels })
}

/// Frames [`read_wav`] decodes per block (64 KiB of 16-bit stereo).
const STREAM_BLOCK_FRAMES: usize = 16_384;
/// Most frames [`read_wav`] reserves up front from the header (~95 s at 44.1 kHz); longer files grow.
const MAX_RESERVE_FRAMES: usize = 1 << 22;

type FileReader = hound::WavReader<std::io::BufReader<std::fs::File>>;

/// A WAV file read block by block (constant memory whatever the file's length): `propsonar
/// estimate` streams through it. 16-bit PCM and 32-bit float are decoded straight from the data
/// chunk's bytes; the other encodings go through hound's sample iterator.
pub struct WavStream {
    path: PathBuf,
    sample_rate_hz: u32,
    channels: usize,
    /// Samples (all channels) not read yet, from the header.
    remaining: usize,
    frames: usize,
    decoder: Decoder,
}

enum Decoder {
    /// 16-bit int (width 2) or 32-bit float (width 4) from the raw data bytes.
    Raw { data: std::io::BufReader<std::fs::File>, width: usize, bytes: Vec<u8> },
    /// Integer PCM of another size, scaled by 1 / 2^(bits-1).
    Int { reader: FileReader, scale: f64, interleaved: Vec<f32> },
}

impl std::fmt::Debug for WavStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WavStream")
            .field("path", &self.path)
            .field("sample_rate_hz", &self.sample_rate_hz)
            .field("channels", &self.channels)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl WavStream {
    /// Opens `path` and parses its header; refuses encodings this module does not decode.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, WavError> {
        let path = path.as_ref().to_path_buf();
        let reader = open_reader(&path)?;
        let spec = reader.spec();
        let channels = usize::from(spec.channels.max(1));
        let remaining = reader.len() as usize;
        let decoder = match (spec.sample_format, spec.bits_per_sample) {
            (hound::SampleFormat::Int, 16) => {
                Decoder::Raw { data: reader.into_inner(), width: 2, bytes: Vec::new() }
            }
            (hound::SampleFormat::Float, 32) => {
                Decoder::Raw { data: reader.into_inner(), width: 4, bytes: Vec::new() }
            }
            (hound::SampleFormat::Int, bits @ 1..=32) => Decoder::Int {
                reader,
                scale: 1.0 / (1u64 << (bits - 1)) as f64,
                interleaved: Vec::new(),
            },
            (fmt, bits) => {
                let kind = if fmt == hound::SampleFormat::Float { "float" } else { "int" };
                return Err(WavError::Unsupported { path, bits, kind });
            }
        };
        Ok(Self {
            path,
            sample_rate_hz: spec.sample_rate,
            channels,
            remaining,
            frames: remaining / channels,
            decoder,
        })
    }

    /// Sample rate in Hz.
    pub fn sample_rate_hz(&self) -> u32 {
        self.sample_rate_hz
    }

    /// Channel count.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Frames (samples per channel) the header announces.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Duration in seconds, from the header.
    pub fn duration_s(&self) -> f64 {
        self.frames as f64 / f64::from(self.sample_rate_hz.max(1))
    }

    /// Decodes up to `max_frames` frames into `block` (resized to one vector per channel, each
    /// cleared first) and returns how many were read: 0 at the end of the data. A data chunk
    /// shorter than its header says is a [`WavError::Format`].
    pub fn read_block(
        &mut self,
        block: &mut Vec<Vec<f32>>,
        max_frames: usize,
    ) -> Result<usize, WavError> {
        use std::io::Read;
        let n_ch = self.channels;
        block.resize_with(n_ch, Vec::new);
        block.iter_mut().for_each(Vec::clear);
        let frames = (self.remaining / n_ch).min(max_frames);
        if frames == 0 {
            return Ok(0);
        }
        let samples = frames * n_ch;
        let path = &self.path;
        let format_err = |source| WavError::Format { path: path.clone(), source };
        match &mut self.decoder {
            Decoder::Raw { data, width, bytes } => {
                let width = *width;
                bytes.resize(samples * width, 0);
                data.read_exact(bytes).map_err(|e| format_err(hound::Error::IoError(e)))?;
                // Decoded and deinterleaved channel by channel: sequential writes into outputs
                // sized up front, no per-sample capacity checks.
                let frame = n_ch * width;
                for (c, out) in block.iter_mut().enumerate() {
                    out.resize(frames, 0.0);
                    let at = bytes.chunks_exact(frame).map(|f| &f[c * width..]);
                    if width == 2 {
                        for (o, b) in out.iter_mut().zip(at) {
                            *o = f32::from(i16::from_le_bytes([b[0], b[1]])) * (1.0 / 32768.0);
                        }
                    } else {
                        for (o, b) in out.iter_mut().zip(at) {
                            *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                        }
                    }
                }
            }
            Decoder::Int { reader, scale, interleaved } => {
                interleaved.clear();
                for sample in reader.samples::<i32>().take(samples) {
                    interleaved.push((f64::from(sample.map_err(format_err)?) * *scale) as f32);
                }
                if interleaved.len() < samples {
                    let e = std::io::Error::from(std::io::ErrorKind::UnexpectedEof);
                    return Err(format_err(hound::Error::IoError(e)));
                }
                for frame in interleaved.chunks_exact(n_ch) {
                    for (out, &v) in block.iter_mut().zip(frame) {
                        out.push(v);
                    }
                }
            }
        }
        self.remaining -= samples;
        Ok(frames)
    }
}

fn open_reader(path: &Path) -> Result<FileReader, WavError> {
    let file = std::fs::File::open(path)
        .map_err(|source| WavError::Open { path: path.to_path_buf(), source })?;
    hound::WavReader::new(std::io::BufReader::new(file))
        .map_err(|source| WavError::Format { path: path.to_path_buf(), source })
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
