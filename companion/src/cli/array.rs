//! The M-mic path of `estimate` (and what `listen` shares of it): a `--geometry` file with 3..=8
//! `mics` selects the array estimator (dsp `array`), whose config is read from the same flags;
//! multichannel audio (channel order = the geometry's `mics`) is cut into non-overlapping frames
//! and each estimate carries the wall normal's azimuth and elevation (records: the angle columns,
//! pipeline::CSV_ANGLE_COLUMNS). A two-mic file never comes here, so the pair's path and output
//! stay exactly as they were.

use std::path::Path;

use propsonar_dsp::array::geometry_file::load_array_geometry;
use propsonar_dsp::array::{ArrayConfig, ArrayEstimate, ArrayGeometry};
use propsonar_dsp::{Estimate, FrameError};
use propsonar_eval::array::run::{estimator, Estimator};

use crate::cli::pipeline::{read_config_toml, EstimatorArgs, TimedEstimate, WallAngles};
use crate::cli::CliError;

/// The geometry file's array when it has more than two mics; None for a pair or no file (those
/// take the two-mic path, whose reader reports the file's errors as before).
pub fn array_geometry(path: Option<&Path>) -> Option<ArrayGeometry> {
    load_array_geometry(path?).ok().filter(|g| g.mics.len() > 2)
}

/// Refuses audio with fewer channels than the array has mics (one channel per mic).
pub fn check_channels(name: &str, channels: usize, mics: usize) -> Result<(), CliError> {
    if channels < mics {
        return Err(CliError::input(format!(
            "{name}: {channels} channels; the geometry has {mics} mics (one channel per mic, in \
             its order)"
        )));
    }
    Ok(())
}

impl EstimatorArgs {
    /// The array estimator's config for audio at `sample_rate_hz`: `--config` is read as an
    /// ArrayConfig TOML (any of its fields), `--frame-len` sets the frame and `--csd-frames` the
    /// average (as the exponential weight 1 / frames); `--method` and `--extract` are two-mic
    /// settings and refused.
    pub fn array_config(&self, sample_rate_hz: u32) -> Result<ArrayConfig, CliError> {
        if self.method.is_some() || self.extraction.is_some() {
            return Err(CliError::input(
                "--method and --extract apply to two-mic geometries; this geometry is an array",
            ));
        }
        let mut config: ArrayConfig =
            self.config.as_deref().map(read_config_toml).transpose()?.unwrap_or_default();
        config.sample_rate_hz = sample_rate_hz as f32;
        if let Some(n) = self.frame_len {
            config.frame_len = n;
        }
        if let Some(c) = self.csd_frames {
            if c == 0 {
                return Err(CliError::input("--csd-frames must be at least 1"));
            }
            config.csd_alpha = 1.0 / c as f32;
        }
        config.validate().map_err(|e| CliError::input(format!("array config: {e}")))?;
        Ok(config)
    }
}

/// The array estimate as the records' fields: the distance part as a two-mic [`Estimate`] and
/// the normal's angles.
pub fn timed(time_s: f64, e: &ArrayEstimate) -> TimedEstimate {
    TimedEstimate {
        time_s,
        estimate: Estimate {
            distance_m: e.distance_m,
            delay_s: e.delay_s,
            quality: e.quality,
            variance_m2: e.distance_var_m2,
            detected: e.detected,
        },
        angles: Some(WallAngles {
            azimuth_rad: e.azimuth_rad,
            elevation_rad: e.elevation_rad,
            azimuth_var_rad2: e.azimuth_var_rad2,
            elevation_var_rad2: e.elevation_var_rad2,
        }),
    }
}

/// Multichannel audio blocks in, array estimates out, one per `frame_len` samples (no overlap).
#[derive(Debug)]
pub struct ArrayPipeline {
    estimator: Box<Estimator>,
    /// Per mic: samples not yet framed.
    pending: Vec<Vec<f32>>,
    frame_len: usize,
    sample_rate_hz: f64,
    /// Stream sample at which the next frame starts.
    next_start: u64,
    frames: usize,
    non_finite_frames: usize,
}

impl ArrayPipeline {
    /// A pipeline for a validated `config` and `geometry`.
    pub fn new(config: ArrayConfig, geometry: &ArrayGeometry) -> Result<Self, CliError> {
        let estimator = estimator(config, geometry).map_err(CliError::input)?;
        Ok(Self {
            estimator,
            pending: vec![Vec::new(); geometry.mics.len()],
            frame_len: config.frame_len,
            sample_rate_hz: f64::from(config.sample_rate_hz),
            next_start: 0,
            frames: 0,
            non_finite_frames: 0,
        })
    }

    /// Mics the estimator takes (the first channels of a block are used).
    pub fn mics(&self) -> usize {
        self.pending.len()
    }

    /// Feeds one block (at least [`ArrayPipeline::mics`] channels, equally long) and calls
    /// `on_estimate` with each estimate it completes. A frame with a NaN or infinite sample is
    /// counted and skipped.
    pub fn push(&mut self, block: &[Vec<f32>], mut on_estimate: impl FnMut(&TimedEstimate)) {
        let n = self.frame_len;
        for (pending, channel) in self.pending.iter_mut().zip(block) {
            pending.extend_from_slice(channel);
        }
        let available = self.pending.iter().map(Vec::len).min().unwrap_or(0);
        let mut at = 0;
        while at + n <= available {
            let frame: Vec<&[f32]> = self.pending.iter().map(|c| &c[at..at + n]).collect();
            self.frames += 1;
            match self.estimator.process_frame(&frame) {
                Ok(e) => {
                    let end = self.next_start + n as u64;
                    on_estimate(&timed(end as f64 / self.sample_rate_hz, &e));
                }
                Err(FrameError::NonFinite { .. } | FrameError::Length { .. }) => {
                    self.non_finite_frames += 1
                }
            }
            self.next_start += n as u64;
            at += n;
        }
        for pending in &mut self.pending {
            pending.drain(..at);
        }
    }

    /// `lost_samples` of audio went missing (a dropout): the partial frame is dropped so no frame
    /// spans the gap, and the time base moves past it.
    pub fn skip(&mut self, lost_samples: u64) {
        let pending = self.pending.iter().map(Vec::len).min().unwrap_or(0);
        self.next_start += pending as u64 + lost_samples;
        self.pending.iter_mut().for_each(Vec::clear);
    }

    /// Frames processed (with or without an estimate).
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Frames refused for a NaN or infinite sample.
    pub fn non_finite_frames(&self) -> usize {
        self.non_finite_frames
    }

    /// The estimator (its config and geometry).
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }
}
