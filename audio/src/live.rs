//! Live audio input for `propsonar listen`: a [`LiveSource`] hands out blocks as they arrive and
//! says when audio went missing ([`Dropout`]) instead of hiding it. [`PipeSource`] reads a WAV or
//! raw PCM pipe (standard input), telling the two apart by the RIFF header; the sound-card source
//! is in `device` (feature `cpal`). [`PaceMonitor`] finds a stalled input from arrival times alone
//! (the clock is passed in, so it is tested without one).

use std::io::Read;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::read::{read_full, AudioStream, RawFormat};
use crate::WavError;

/// A block that arrives this much later than the pace of the input so far is a stall.
pub const STALL_THRESHOLD: Duration = Duration::from_millis(500);

/// Why audio is missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropoutKind {
    /// The input came late: a gap upstream (a pipe went quiet, a recorder stalled) or this
    /// process falling behind the audio's pace.
    Stall,
    /// Blocks were dropped because the reader fell behind the device (its queue was full).
    Overrun,
    /// The device reported an error (an ALSA xrun, a backend error).
    StreamError,
}

impl std::fmt::Display for DropoutKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DropoutKind::Stall => "stall",
            DropoutKind::Overrun => "overrun",
            DropoutKind::StreamError => "stream error",
        })
    }
}

/// Audio that went missing, or may have.
#[derive(Debug, Clone, PartialEq)]
pub struct Dropout {
    pub kind: DropoutKind,
    /// Frames known lost (0 when the loss cannot be counted, e.g. a stall upstream).
    pub lost_frames: u64,
    /// One line for the log.
    pub detail: String,
}

/// What [`LiveSource::next`] gives.
#[derive(Debug)]
pub enum Chunk<'a> {
    /// The next block, one slice per channel, all the same length.
    Audio(&'a [Vec<f32>]),
    /// Audio went missing before the next block: no frame should span this.
    Dropout(Dropout),
    /// The input ended.
    End,
}

/// A live audio input, read block by block as the audio arrives.
pub trait LiveSource {
    /// Sample rate in Hz.
    fn sample_rate_hz(&self) -> u32;
    /// Channels per frame.
    fn channels(&self) -> usize;
    /// Waits for the next block (or dropout, or the end).
    fn next(&mut self) -> Result<Chunk<'_>, WavError>;
}

/// Finds stalls of a live input from when its blocks arrive: a block whose arrival lags its audio
/// time by more than the smallest lag seen so far plus a threshold came late. A file piped faster
/// than real time only ever runs ahead, so it never stalls.
#[derive(Debug, Clone)]
pub struct PaceMonitor {
    threshold: Duration,
    /// Smallest (arrival - audio time) so far, in seconds; re-anchored after a stall.
    min_lag_s: Option<f64>,
}

impl PaceMonitor {
    /// A monitor calling a block late when it lags the pace by more than `threshold`.
    pub fn new(threshold: Duration) -> Self {
        Self { threshold, min_lag_s: None }
    }

    /// A block ending at `audio_end` (audio time since the start) arrived at `arrival` (wall time
    /// since the start). Returns how late it is when it is a stall.
    pub fn on_block(&mut self, arrival: Duration, audio_end: Duration) -> Option<Duration> {
        let lag = arrival.as_secs_f64() - audio_end.as_secs_f64();
        let Some(min) = self.min_lag_s else {
            self.min_lag_s = Some(lag);
            return None;
        };
        let late = lag - min;
        if late > self.threshold.as_secs_f64() {
            self.min_lag_s = Some(lag);
            Some(Duration::from_secs_f64(late))
        } else {
            self.min_lag_s = Some(min.min(lag));
            None
        }
    }
}

/// How to read a pipe that carries no WAV header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawSpec {
    pub format: RawFormat,
    pub channels: usize,
    pub sample_rate_hz: u32,
}

/// The first bytes of a WAV (RIFF) stream.
const RIFF_MAGIC: &[u8; 4] = b"RIFF";

/// Audio from a pipe (standard input): a WAV stream, detected by its RIFF header, or raw
/// interleaved PCM as `raw` says. Blocks are read as they fill, so estimation keeps the input's pace.
pub struct PipeSource<R> {
    stream: AudioStream<std::io::Chain<std::io::Cursor<Vec<u8>>, R>>,
    block_frames: usize,
    block: Vec<Vec<f32>>,
    /// The block in `block` was read but a stall was reported first.
    held: bool,
    frames_read: u64,
    pace: PaceMonitor,
    clock: Box<dyn FnMut() -> Duration + Send>,
}

impl<R> std::fmt::Debug for PipeSource<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PipeSource")
            .field("stream", &self.stream)
            .field("block_frames", &self.block_frames)
            .field("frames_read", &self.frames_read)
            .finish_non_exhaustive()
    }
}

/// Whether the pipe holds a WAV, as [`PipeSource::open`] found it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PipeKind {
    Wav,
    Raw,
}

impl<R: Read> PipeSource<R> {
    /// Opens `reader` (named `name` in errors): a WAV if it starts with "RIFF", else raw PCM per
    /// `raw` (an error naming the missing flags when there is none). Reads `block_frames` frames
    /// per block; stalls are timed on the wall clock.
    pub fn open(
        reader: R,
        name: impl Into<PathBuf>,
        raw: Option<RawSpec>,
        block_frames: usize,
    ) -> Result<(Self, PipeKind), WavError> {
        let start = Instant::now();
        Self::with_clock(reader, name, raw, block_frames, Box::new(move || start.elapsed()))
    }

    /// [`PipeSource::open`] with the clock given (time since the start), for tests.
    pub fn with_clock(
        mut reader: R,
        name: impl Into<PathBuf>,
        raw: Option<RawSpec>,
        block_frames: usize,
        clock: Box<dyn FnMut() -> Duration + Send>,
    ) -> Result<(Self, PipeKind), WavError> {
        let name = name.into();
        let mut magic = [0u8; 4];
        let got = read_full(&mut reader, &mut magic)
            .map_err(|source| WavError::Read { path: name.clone(), source })?;
        let is_wav = &magic[..got] == RIFF_MAGIC;
        let reader = std::io::Cursor::new(magic[..got].to_vec()).chain(reader);
        let (stream, kind) = match (is_wav, raw) {
            (true, _) => (AudioStream::wav(reader, name, None)?, PipeKind::Wav),
            (false, Some(r)) => (
                AudioStream::raw(reader, name, r.format, r.channels, r.sample_rate_hz)?,
                PipeKind::Raw,
            ),
            (false, None) if got == 0 => {
                return Err(WavError::Format { path: name, reason: "the input is empty".into() })
            }
            (false, None) => {
                return Err(WavError::Format {
                    path: name,
                    reason:
                        "no RIFF header; for raw PCM give --sample-format, --channels and --rate"
                            .into(),
                })
            }
        };
        let source = Self {
            stream,
            block_frames: block_frames.max(1),
            block: Vec::new(),
            held: false,
            frames_read: 0,
            pace: PaceMonitor::new(STALL_THRESHOLD),
            clock,
        };
        Ok((source, kind))
    }
}

impl<R: Read> LiveSource for PipeSource<R> {
    fn sample_rate_hz(&self) -> u32 {
        self.stream.sample_rate_hz()
    }

    fn channels(&self) -> usize {
        self.stream.channels()
    }

    fn next(&mut self) -> Result<Chunk<'_>, WavError> {
        if std::mem::take(&mut self.held) {
            return Ok(Chunk::Audio(&self.block));
        }
        let frames = self.stream.read_block(&mut self.block, self.block_frames)?;
        if frames == 0 {
            return Ok(Chunk::End);
        }
        self.frames_read += frames as u64;
        let fs = f64::from(self.stream.sample_rate_hz().max(1));
        let audio_end = Duration::from_secs_f64(self.frames_read as f64 / fs);
        if let Some(late) = self.pace.on_block((self.clock)(), audio_end) {
            self.held = true;
            return Ok(Chunk::Dropout(Dropout {
                kind: DropoutKind::Stall,
                lost_frames: 0,
                detail: format!(
                    "input {:.2} s late at {:.2} s of audio (a gap upstream, or this process \
                     fell behind)",
                    late.as_secs_f64(),
                    audio_end.as_secs_f64()
                ),
            }));
        }
        Ok(Chunk::Audio(&self.block))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn a_steady_or_early_input_never_stalls() {
        let mut pace = PaceMonitor::new(STALL_THRESHOLD);
        // real time with jitter below the threshold
        for k in 1..100u64 {
            let jitter = if k % 7 == 0 { 300 } else { 0 };
            assert_eq!(pace.on_block(ms(k * 100 + 20 + jitter), ms(k * 100)), None, "block {k}");
        }
        // a file piped faster than real time: the audio runs ahead of the clock
        let mut pace = PaceMonitor::new(STALL_THRESHOLD);
        for k in 1..1000u64 {
            assert_eq!(pace.on_block(ms(k), ms(k * 100)), None);
        }
    }

    #[test]
    fn a_late_block_is_a_stall_once_then_the_pace_reanchors() {
        let mut pace = PaceMonitor::new(STALL_THRESHOLD);
        for k in 1..10u64 {
            assert_eq!(pace.on_block(ms(k * 100), ms(k * 100)), None);
        }
        // 2 s of nothing, then blocks continue at the new lag
        assert_eq!(pace.on_block(ms(3000), ms(1000)), Some(ms(2000)));
        for k in 11..20u64 {
            assert_eq!(pace.on_block(ms(k * 100 + 2000), ms(k * 100)), None);
        }
    }

    fn stereo_s16(frames: usize) -> Vec<u8> {
        (0..frames * 2).flat_map(|i| ((i % 300) as i16 * 50).to_le_bytes()).collect()
    }

    /// A clock the test moves: each read returns the next scripted time.
    fn scripted(times_ms: &[u64]) -> Box<dyn FnMut() -> Duration + Send> {
        let times: Vec<u64> = times_ms.to_vec();
        let at = Arc::new(AtomicU64::new(0));
        Box::new(move || {
            let i = at.fetch_add(1, Ordering::Relaxed) as usize;
            ms(times[i.min(times.len() - 1)])
        })
    }

    #[test]
    fn raw_pcm_needs_its_spec_and_a_late_block_is_reported_before_its_audio() {
        let bytes = stereo_s16(4000);
        let e = PipeSource::open(&bytes[..], "<stdin>", None, 1000).expect_err("no spec");
        assert!(e.to_string().contains("--sample-format"), "{e}");
        let spec = RawSpec { format: RawFormat::S16Le, channels: 2, sample_rate_hz: 1000 };
        // four 1 s blocks: on time, on time, 3 s late, on the new pace
        let clock = scripted(&[1000, 2000, 6000, 7000]);
        let (mut src, kind) =
            PipeSource::with_clock(&bytes[..], "<stdin>", Some(spec), 1000, clock).expect("raw");
        assert_eq!(kind, PipeKind::Raw);
        let mut seen = Vec::new();
        loop {
            match src.next().expect("read") {
                Chunk::Audio(b) => seen.push(format!("audio {}", b[0].len())),
                Chunk::Dropout(d) => seen.push(format!("{} {}", d.kind, d.lost_frames)),
                Chunk::End => break,
            }
        }
        assert_eq!(seen, ["audio 1000", "audio 1000", "stall 0", "audio 1000", "audio 1000"]);
    }

    #[test]
    fn a_wav_is_found_by_its_header_whatever_the_raw_flags_say() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("s.wav");
        let channels = [vec![0.25f32; 500], vec![-0.25; 500]];
        crate::write_wav(&path, 8000, &channels, crate::SampleFormat::Pcm16).expect("write");
        let wav = std::fs::read(&path).expect("read back");
        let spec = RawSpec { format: RawFormat::F32Le, channels: 5, sample_rate_hz: 1 };
        let (mut src, kind) = PipeSource::open(&wav[..], "<stdin>", Some(spec), 256).expect("wav");
        assert_eq!((kind, src.channels(), src.sample_rate_hz()), (PipeKind::Wav, 2, 8000));
        let Chunk::Audio(b) = src.next().expect("read") else { panic!("audio first") };
        assert!((b[0][0] - 0.25).abs() < 1e-3 && (b[1][0] + 0.25).abs() < 1e-3);
    }

    #[test]
    fn an_empty_pipe_is_a_one_line_error() {
        let e = PipeSource::open(&[][..], "<stdin>", None, 256).expect_err("empty");
        assert!(e.to_string().contains("empty"), "{e}");
    }
}
