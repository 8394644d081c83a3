//! Sound-card capture through cpal (ALSA on Linux), behind the `cpal` feature: device listing and
//! a [`LiveSource`] fed by the device's callback. The callback never blocks: a full queue drops
//! the block and counts it (an overrun), and every stream error (an ALSA xrun, a lost device) is
//! handed to the reader as a [`Dropout`] or an error, never swallowed.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use cpal::{FromSample, SizedSample};

use crate::live::{Chunk, Dropout, DropoutKind, LiveSource};
use crate::WavError;

/// Blocks the callback may queue ahead of the reader (each a device period, ~10-100 ms).
const QUEUE_BLOCKS: usize = 64;
/// No audio for this long is a stall.
const SILENCE_TIMEOUT: Duration = Duration::from_secs(1);
/// Name sound-card errors carry.
const DEVICE_NAME: &str = "<sound card>";

/// One capture device as `--list-devices` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceInfo {
    /// What `--device` takes (cpal's id, e.g. `alsa:hw:CARD=Device,DEV=0`).
    pub id: String,
    /// The human-readable name.
    pub description: String,
    /// Default input channels and rate, when the device reports them.
    pub default_config: Option<(u16, u32)>,
    /// The host's default input device.
    pub is_default: bool,
}

fn device_error(e: impl std::fmt::Display) -> WavError {
    WavError::Device { reason: e.to_string() }
}

/// The capture devices of the default host (empty on a machine without a sound card).
pub fn list_devices() -> Result<Vec<DeviceInfo>, WavError> {
    let host = cpal::default_host();
    let default_id = host.default_input_device().and_then(|d| d.id().ok()).map(|id| id.to_string());
    let devices = host.input_devices().map_err(device_error)?;
    Ok(devices
        .map(|d| {
            let id = d.id().map_or_else(|_| "?".to_string(), |id| id.to_string());
            DeviceInfo {
                is_default: default_id.as_deref() == Some(id.as_str()),
                description: d.description().map_or_else(|_| String::new(), |x| x.to_string()),
                default_config: d
                    .default_input_config()
                    .ok()
                    .map(|c| (c.channels(), c.sample_rate())),
                id,
            }
        })
        .collect())
}

/// What the callbacks send the reader.
enum Message {
    /// Interleaved f32 samples.
    Audio(Vec<f32>),
    /// A stream error; `fatal` when the device is gone.
    Error { detail: String, xrun: bool, fatal: bool },
}

/// Audio captured from a sound card.
pub struct DeviceSource {
    // Kept alive: dropping it stops the capture.
    _stream: cpal::Stream,
    rx: Receiver<Message>,
    /// Frames the callback dropped because the queue was full, not reported yet.
    overrun_frames: Arc<AtomicU64>,
    /// Stream errors the callback could not queue (the queue was full), not reported yet.
    unsent_errors: Arc<AtomicU64>,
    channels: usize,
    sample_rate_hz: u32,
    block: Vec<Vec<f32>>,
    /// The name of the device, for the log.
    pub name: String,
}

impl std::fmt::Debug for DeviceSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeviceSource")
            .field("name", &self.name)
            .field("channels", &self.channels)
            .field("sample_rate_hz", &self.sample_rate_hz)
            .finish_non_exhaustive()
    }
}

impl DeviceSource {
    /// Opens `device` (an id from [`list_devices`] or a part of a description; default: the
    /// host's default input) with `channels` and `rate` if given, else the device's default.
    pub fn open(
        device: Option<&str>,
        channels: Option<u16>,
        rate: Option<u32>,
    ) -> Result<Self, WavError> {
        let host = cpal::default_host();
        let dev = match device {
            None => host.default_input_device().ok_or_else(|| {
                device_error("no default capture device (no sound card? see --list-devices)")
            })?,
            Some(want) => host
                .input_devices()
                .map_err(device_error)?
                .find(|d| {
                    d.id().is_ok_and(|id| id.to_string() == want || id.id() == want)
                        || d.description().is_ok_and(|x| x.to_string().contains(want))
                })
                .ok_or_else(|| {
                    device_error(format!("no capture device '{want}' (see --list-devices)"))
                })?,
        };
        let name = dev.id().map_or_else(|_| "?".to_string(), |id| id.to_string());
        let supported = choose_config(&dev, channels, rate)?;
        let config = supported.config();
        let (tx, rx) = sync_channel(QUEUE_BLOCKS);
        let overrun_frames = Arc::new(AtomicU64::new(0));
        let unsent_errors = Arc::new(AtomicU64::new(0));
        let n_ch = usize::from(config.channels);
        let stream = match supported.sample_format() {
            cpal::SampleFormat::I16 => {
                build::<i16>(&dev, &config, &tx, &overrun_frames, &unsent_errors, n_ch)
            }
            cpal::SampleFormat::I32 => {
                build::<i32>(&dev, &config, &tx, &overrun_frames, &unsent_errors, n_ch)
            }
            cpal::SampleFormat::F32 => {
                build::<f32>(&dev, &config, &tx, &overrun_frames, &unsent_errors, n_ch)
            }
            other => {
                Err(device_error(format!("{name}: sample format {other} (i16, i32, f32 only)")))
            }
        }?;
        stream.play().map_err(device_error)?;
        Ok(Self {
            _stream: stream,
            rx,
            overrun_frames,
            unsent_errors,
            channels: n_ch,
            sample_rate_hz: config.sample_rate,
            block: Vec::new(),
            name,
        })
    }
}

/// The device's default input config, or the supported one with `channels` at `rate`.
fn choose_config(
    dev: &cpal::Device,
    channels: Option<u16>,
    rate: Option<u32>,
) -> Result<cpal::SupportedStreamConfig, WavError> {
    let default = dev.default_input_config().map_err(device_error)?;
    if channels.is_none_or(|c| c == default.channels())
        && rate.is_none_or(|r| r == default.sample_rate())
    {
        return Ok(default);
    }
    let want_ch = channels.unwrap_or(default.channels());
    let want_rate = rate.unwrap_or(default.sample_rate());
    dev.supported_input_configs()
        .map_err(device_error)?
        .find(|c| {
            c.channels() == want_ch
                && (c.min_sample_rate()..=c.max_sample_rate()).contains(&want_rate)
        })
        .map(|c| c.with_sample_rate(want_rate))
        .ok_or_else(|| {
            device_error(format!("the device cannot capture {want_ch} channels at {want_rate} Hz"))
        })
}

fn build<T>(
    dev: &cpal::Device,
    config: &cpal::StreamConfig,
    tx: &SyncSender<Message>,
    overrun_frames: &Arc<AtomicU64>,
    unsent_errors: &Arc<AtomicU64>,
    channels: usize,
) -> Result<cpal::Stream, WavError>
where
    T: SizedSample,
    f32: FromSample<T>,
{
    let (data_tx, error_tx) = (tx.clone(), tx.clone());
    let lost = Arc::clone(overrun_frames);
    let unsent = Arc::clone(unsent_errors);
    dev.build_input_stream::<T, _, _>(
        *config,
        move |data: &[T], _: &cpal::InputCallbackInfo| {
            let samples: Vec<f32> = data.iter().map(|&s| s.to_sample::<f32>()).collect();
            let frames = (samples.len() / channels.max(1)) as u64;
            if let Err(TrySendError::Full(_)) = data_tx.try_send(Message::Audio(samples)) {
                lost.fetch_add(frames, Ordering::Relaxed);
            }
        },
        move |e: cpal::Error| {
            let kind = e.kind();
            let message = Message::Error {
                detail: e.to_string(),
                xrun: kind == cpal::ErrorKind::Xrun,
                fatal: kind == cpal::ErrorKind::DeviceNotAvailable,
            };
            if error_tx.try_send(message).is_err() {
                // the queue is full of audio the reader has not taken: count it for the reader
                unsent.fetch_add(1, Ordering::Relaxed);
            }
        },
        None,
    )
    .map_err(device_error)
}

impl LiveSource for DeviceSource {
    fn sample_rate_hz(&self) -> u32 {
        self.sample_rate_hz
    }

    fn channels(&self) -> usize {
        self.channels
    }

    fn next(&mut self) -> Result<Chunk<'_>, WavError> {
        let lost = self.overrun_frames.swap(0, Ordering::Relaxed);
        if lost > 0 {
            return Ok(Chunk::Dropout(Dropout {
                kind: DropoutKind::Overrun,
                lost_frames: lost,
                detail: format!("{lost} frames dropped: the estimator fell behind the device"),
            }));
        }
        let unsent = self.unsent_errors.swap(0, Ordering::Relaxed);
        if unsent > 0 {
            return Ok(Chunk::Dropout(Dropout {
                kind: DropoutKind::StreamError,
                lost_frames: 0,
                detail: format!("{unsent} stream errors while the reader was behind"),
            }));
        }
        match self.rx.recv_timeout(SILENCE_TIMEOUT) {
            Ok(Message::Audio(samples)) => {
                let n_ch = self.channels.max(1);
                self.block.resize_with(n_ch, Vec::new);
                for (c, out) in self.block.iter_mut().enumerate() {
                    out.clear();
                    out.extend(samples.iter().skip(c).step_by(n_ch));
                }
                Ok(Chunk::Audio(&self.block))
            }
            Ok(Message::Error { detail, fatal: true, .. }) => {
                Err(device_error(format!("{DEVICE_NAME} {}: {detail}", self.name)))
            }
            Ok(Message::Error { detail, xrun, .. }) => Ok(Chunk::Dropout(Dropout {
                kind: if xrun { DropoutKind::Overrun } else { DropoutKind::StreamError },
                lost_frames: 0,
                detail,
            })),
            Err(RecvTimeoutError::Timeout) => Ok(Chunk::Dropout(Dropout {
                kind: DropoutKind::Stall,
                lost_frames: 0,
                detail: format!("no audio from {} for {} s", self.name, SILENCE_TIMEOUT.as_secs()),
            })),
            Err(RecvTimeoutError::Disconnected) => Ok(Chunk::End),
        }
    }
}
