//! Block-by-block audio input: a WAV file or stream parsed chunk by chunk (RIFF padding,
//! WAVE_FORMAT_EXTENSIBLE, padded containers), or raw interleaved PCM. Memory per block is bounded
//! by a byte budget and a channel cap, never by what a header claims.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use crate::pcm::{decode, Justify, Layout, SampleKind};
use crate::WavError;

/// Most channels a stream may have: a header claiming more is refused before any allocation.
pub const MAX_CHANNELS: usize = 64;
/// Bytes of sample data decoded per block at most (whatever `max_frames` asks for).
pub const READ_BUDGET_BYTES: usize = 1 << 20;
/// Largest fmt chunk accepted (WAVEFORMATEXTENSIBLE is 40 bytes; anything this big is corrupt).
const MAX_FMT_BYTES: u32 = 1024;
/// Data sizes streaming writers (arecord, sox to a pipe) put in a header they cannot rewrite.
const UNKNOWN_DATA_SIZES: [u32; 2] = [0, u32::MAX];
/// WAVE format tags.
const TAG_PCM: u16 = 1;
const TAG_FLOAT: u16 = 3;
const TAG_EXTENSIBLE: u16 = 0xFFFE;

/// Raw interleaved sample encodings [`AudioStream::raw`] reads (`arecord -f S16_LE` etc.).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawFormat {
    /// Signed 16-bit little endian.
    S16Le,
    /// Signed 32-bit little endian.
    S32Le,
    /// 32-bit float little endian.
    F32Le,
}

impl std::str::FromStr for RawFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "s16le" | "s16_le" => Ok(Self::S16Le),
            "s32le" | "s32_le" => Ok(Self::S32Le),
            "f32le" | "float_le" | "f32_le" => Ok(Self::F32Le),
            other => Err(format!("unknown raw sample format '{other}' (s16le, s32le, f32le)")),
        }
    }
}

/// A WAV file read block by block from disk (constant memory whatever its length).
pub type WavStream = AudioStream<BufReader<File>>;

/// Audio decoded block by block from any reader: a WAV (file, pipe) or raw interleaved PCM.
pub struct AudioStream<R> {
    name: PathBuf,
    reader: R,
    sample_rate_hz: u32,
    channels: usize,
    layout: Layout,
    /// Data bytes not read yet; `None`: until the end of the input.
    remaining_bytes: Option<u64>,
    frames: usize,
    justify: Justify,
    bytes: Vec<u8>,
    scratch: Vec<i32>,
}

impl<R> std::fmt::Debug for AudioStream<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AudioStream")
            .field("name", &self.name)
            .field("sample_rate_hz", &self.sample_rate_hz)
            .field("channels", &self.channels)
            .field("layout", &self.layout)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl WavStream {
    /// Opens the WAV file at `path` and parses its header; the data chunk must fit in the file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, WavError> {
        let path = path.as_ref().to_path_buf();
        let file =
            File::open(&path).map_err(|source| WavError::Open { path: path.clone(), source })?;
        let len = file.metadata().map(|m| m.len()).ok();
        AudioStream::wav(BufReader::new(file), path, len)
    }
}

/// What [`open_wav_input`] reads from: a file or standard input.
pub type InputStream = AudioStream<Box<dyn Read + Send>>;

/// Name standard input has in errors.
pub const STDIN_NAME: &str = "<stdin>";

/// Opens a WAV file, or standard input for `-` (a pipe: a header's unknown data size reads to the end).
pub fn open_wav_input(path: &Path) -> Result<InputStream, WavError> {
    if path == Path::new("-") {
        let stdin: Box<dyn Read + Send> = Box::new(BufReader::new(std::io::stdin()));
        return AudioStream::wav(stdin, STDIN_NAME, None);
    }
    let file =
        File::open(path).map_err(|source| WavError::Open { path: path.to_path_buf(), source })?;
    let len = file.metadata().map(|m| m.len()).ok();
    AudioStream::wav(Box::new(BufReader::new(file)) as Box<dyn Read + Send>, path, len)
}

impl<R: Read> AudioStream<R> {
    /// Parses a WAV header from `reader` (named `name` in errors). With `input_len` (the file's
    /// size) a data chunk that runs past it is refused up front; without (a pipe), a data size of
    /// 0 or 0xFFFFFFFF means "until the end of the input".
    pub fn wav(
        reader: R,
        name: impl Into<PathBuf>,
        input_len: Option<u64>,
    ) -> Result<Self, WavError> {
        let name = name.into();
        let mut header = Header { reader, name, at: 0, input_len };
        let (fmt, data_size) = header.parse()?;
        let Header { reader, name, .. } = header;
        let remaining_bytes = match data_size {
            DataSize::Bytes(n) => Some(n),
            DataSize::UntilEnd => None,
        };
        let frames = remaining_bytes.map_or(0, |n| (n / fmt.block_align as u64) as usize);
        Ok(Self::with_layout(
            reader,
            name,
            fmt.sample_rate_hz,
            fmt.channels,
            fmt.layout,
            remaining_bytes,
            frames,
        ))
    }

    /// Raw interleaved PCM (no header) of `channels` at `sample_rate_hz`, read to the end of input.
    pub fn raw(
        reader: R,
        name: impl Into<PathBuf>,
        format: RawFormat,
        channels: usize,
        sample_rate_hz: u32,
    ) -> Result<Self, WavError> {
        let name = name.into();
        if channels == 0 || channels > MAX_CHANNELS {
            return Err(WavError::Unsupported {
                path: name,
                what: format!("{channels} channels (1..={MAX_CHANNELS})"),
            });
        }
        if sample_rate_hz == 0 {
            return Err(WavError::Format { path: name, reason: "sample rate 0 Hz".into() });
        }
        let layout = match format {
            RawFormat::S16Le => Layout::PCM16,
            RawFormat::S32Le => Layout::PCM32,
            RawFormat::F32Le => Layout::FLOAT32,
        };
        Ok(Self::with_layout(reader, name, sample_rate_hz, channels, layout, None, 0))
    }

    fn with_layout(
        reader: R,
        name: PathBuf,
        sample_rate_hz: u32,
        channels: usize,
        layout: Layout,
        remaining_bytes: Option<u64>,
        frames: usize,
    ) -> Self {
        Self {
            name,
            reader,
            sample_rate_hz,
            channels,
            layout,
            remaining_bytes,
            frames,
            justify: Justify::Unknown,
            bytes: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Sample rate in Hz.
    pub fn sample_rate_hz(&self) -> u32 {
        self.sample_rate_hz
    }

    /// Channel count (1..=[`MAX_CHANNELS`]).
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// How samples are stored.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Frames (samples per channel) the header announces; 0 when the length is unknown (a pipe).
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Duration in seconds, from the header (0 when unknown).
    pub fn duration_s(&self) -> f64 {
        self.frames as f64 / f64::from(self.sample_rate_hz.max(1))
    }

    /// Decodes up to `max_frames` frames (fewer if they exceed [`READ_BUDGET_BYTES`]) into `block`
    /// (resized to one vector per channel, each cleared first) and returns how many were read:
    /// 0 at the end of the data. A data chunk shorter than its header says is a
    /// [`WavError::Format`]; a trailing partial frame is dropped.
    pub fn read_block(
        &mut self,
        block: &mut Vec<Vec<f32>>,
        max_frames: usize,
    ) -> Result<usize, WavError> {
        let n_ch = self.channels;
        block.resize_with(n_ch, Vec::new);
        block.iter_mut().for_each(Vec::clear);
        let frame_bytes = n_ch * self.layout.container_bytes;
        let mut frames = max_frames.min((READ_BUDGET_BYTES / frame_bytes).max(1));
        if let Some(left) = self.remaining_bytes {
            frames = frames.min((left / frame_bytes as u64) as usize);
        }
        if frames == 0 {
            return Ok(0);
        }
        self.bytes.resize(frames * frame_bytes, 0);
        let got = read_full(&mut self.reader, &mut self.bytes)
            .map_err(|source| WavError::Read { path: self.name.clone(), source })?;
        if got < self.bytes.len() && self.remaining_bytes.is_some() {
            return Err(WavError::Format {
                path: self.name.clone(),
                reason: format!(
                    "the data chunk is cut short ({} bytes missing)",
                    self.bytes.len() - got
                ),
            });
        }
        let frames = got / frame_bytes;
        self.bytes.truncate(frames * frame_bytes);
        decode(&self.bytes, self.layout, n_ch, frames, &mut self.justify, &mut self.scratch, block)
            .map_err(|reason| WavError::Format { path: self.name.clone(), reason })?;
        if let Some(left) = &mut self.remaining_bytes {
            *left -= (frames * frame_bytes) as u64;
        }
        Ok(frames)
    }
}

/// Reads until `buf` is full or the input ends; returns the bytes read.
pub(crate) fn read_full(reader: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match reader.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// What the fmt chunk says.
struct Fmt {
    sample_rate_hz: u32,
    channels: usize,
    block_align: u16,
    layout: Layout,
}

enum DataSize {
    Bytes(u64),
    UntilEnd,
}

/// The header parser: tracks its offset so chunk sizes can be checked against the input's length.
struct Header<R> {
    reader: R,
    name: PathBuf,
    at: u64,
    input_len: Option<u64>,
}

impl<R: Read> Header<R> {
    fn format(&self, reason: impl Into<String>) -> WavError {
        WavError::Format { path: self.name.clone(), reason: reason.into() }
    }

    /// Reads exactly `buf.len()` bytes; the end of input is a Format error naming `what`.
    fn read_exact(&mut self, buf: &mut [u8], what: &str) -> Result<(), WavError> {
        let got = read_full(&mut self.reader, buf)
            .map_err(|source| WavError::Read { path: self.name.clone(), source })?;
        if got < buf.len() {
            return Err(self.format(format!("the file ends inside the {what}")));
        }
        self.at += got as u64;
        Ok(())
    }

    /// Skips `n` bytes of a chunk named `id`.
    fn skip(&mut self, n: u64, id: &str) -> Result<(), WavError> {
        let skipped = std::io::copy(&mut (&mut self.reader).take(n), &mut std::io::sink())
            .map_err(|source| WavError::Read { path: self.name.clone(), source })?;
        if skipped < n {
            return Err(self.format(format!("chunk '{id}' runs past the end of the file")));
        }
        self.at += n;
        Ok(())
    }

    fn parse(&mut self) -> Result<(Fmt, DataSize), WavError> {
        let mut riff = [0u8; 12];
        self.read_exact(&mut riff, "RIFF header")?;
        if &riff[0..4] != b"RIFF" || &riff[8..12] != b"WAVE" {
            return Err(self.format("no RIFF/WAVE header"));
        }
        let mut fmt = None;
        loop {
            let mut chunk = [0u8; 8];
            let got = read_full(&mut self.reader, &mut chunk)
                .map_err(|source| WavError::Read { path: self.name.clone(), source })?;
            if got < chunk.len() {
                return Err(self.format(if fmt.is_some() {
                    "no data chunk"
                } else {
                    "no fmt chunk"
                }));
            }
            self.at += 8;
            let id = String::from_utf8_lossy(&chunk[0..4]).into_owned();
            let size = u32::from_le_bytes([chunk[4], chunk[5], chunk[6], chunk[7]]);
            let padded = u64::from(size) + u64::from(size & 1);
            match &chunk[0..4] {
                b"fmt " => {
                    if !(16..=MAX_FMT_BYTES).contains(&size) {
                        return Err(self
                            .format(format!("fmt chunk of {size} bytes (16..={MAX_FMT_BYTES})")));
                    }
                    let mut body = vec![0u8; padded as usize];
                    self.read_exact(&mut body, "fmt chunk")?;
                    fmt = Some(self.parse_fmt(&body[..size as usize])?);
                }
                b"data" => {
                    let Some(fmt) = fmt else {
                        return Err(self.format("no fmt chunk before the data chunk"));
                    };
                    let size = self.data_size(size)?;
                    return Ok((fmt, size));
                }
                _ => {
                    if let Some(len) = self.input_len {
                        if self.at + padded > len {
                            return Err(self.format(format!(
                                "chunk '{id}' of {size} bytes runs past the end of the file ({len} bytes)"
                            )));
                        }
                    }
                    self.skip(padded, &id)?;
                }
            }
        }
    }

    fn data_size(&self, size: u32) -> Result<DataSize, WavError> {
        match self.input_len {
            Some(len) => {
                let end = self.at + u64::from(size);
                if end > len {
                    return Err(self.format(format!(
                        "the data chunk claims {size} bytes but the file ends {} bytes after its start",
                        len.saturating_sub(self.at)
                    )));
                }
                Ok(DataSize::Bytes(u64::from(size)))
            }
            None if UNKNOWN_DATA_SIZES.contains(&size) => Ok(DataSize::UntilEnd),
            None => Ok(DataSize::Bytes(u64::from(size))),
        }
    }

    fn parse_fmt(&self, b: &[u8]) -> Result<Fmt, WavError> {
        let u16_at = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
        let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let (tag, channels, sample_rate_hz) = (u16_at(0), usize::from(u16_at(2)), u32_at(4));
        let (block_align, bits) = (u16_at(12), u16_at(14));
        let unsupported = |what: String| WavError::Unsupported { path: self.name.clone(), what };
        if channels == 0 {
            return Err(self.format("0 channels"));
        }
        if channels > MAX_CHANNELS {
            return Err(unsupported(format!("{channels} channels (at most {MAX_CHANNELS})")));
        }
        if sample_rate_hz == 0 {
            return Err(self.format("sample rate 0 Hz"));
        }
        if block_align == 0 || usize::from(block_align) % channels != 0 {
            return Err(self.format(format!(
                "block_align {block_align} is not a multiple of {channels} channels"
            )));
        }
        let container_bytes = usize::from(block_align) / channels;
        let (kind, valid_bits) = match tag {
            TAG_PCM => (SampleKind::Int, bits),
            TAG_FLOAT => (SampleKind::Float, bits),
            TAG_EXTENSIBLE => {
                if b.len() < 40 {
                    return Err(self.format(format!(
                        "WAVE_FORMAT_EXTENSIBLE fmt chunk of {} bytes (40 needed)",
                        b.len()
                    )));
                }
                if usize::from(bits) != 8 * container_bytes {
                    return Err(self.format(format!(
                        "container of {bits} bits but block_align {block_align} gives {} bytes per sample",
                        container_bytes
                    )));
                }
                let valid = match u16_at(18) {
                    0 => bits,
                    v => v,
                };
                match u16_at(24) {
                    TAG_PCM => (SampleKind::Int, valid),
                    TAG_FLOAT => (SampleKind::Float, valid),
                    sub => return Err(unsupported(format!("extensible sub-format 0x{sub:04x}"))),
                }
            }
            other => {
                return Err(unsupported(format!("format tag 0x{other:04x} (PCM and float only)")))
            }
        };
        if valid_bits == 0 || usize::from(valid_bits) > 8 * container_bytes {
            return Err(self.format(format!(
                "{valid_bits}-bit samples do not fit {container_bytes}-byte containers (block_align {block_align})"
            )));
        }
        let supported = match kind {
            SampleKind::Int => container_bytes <= 4,
            SampleKind::Float => container_bytes == 4 && valid_bits == 32,
        };
        if !supported {
            let k = if kind == SampleKind::Float { "float" } else { "int" };
            return Err(unsupported(format!(
                "{valid_bits}-bit {k} in {container_bytes}-byte containers"
            )));
        }
        Ok(Fmt {
            sample_rate_hz,
            channels,
            block_align,
            layout: Layout { kind, container_bytes, valid_bits },
        })
    }
}
