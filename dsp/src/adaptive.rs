//! Adaptive averaging (issue 16, two mics at hover): the CSD average is long while the wall holds
//! still and short right after it moved. Two estimators see every frame: the short one
//! (`csd_frames`, the default average) and a long one (`adaptive_csd_frames`). The long one's
//! estimate is reported; when the short one has confirmed, for `ADOPT_FRAMES` frames running, a
//! lag more than `ADOPT_TOLERANCE_M` away from the long one's, the long average restarts from the
//! short one (its CSD, its track) and lengthens again frame by frame (a cumulative mean up to
//! `adaptive_csd_frames`). With `adaptive_csd_frames = 0` only the short estimator runs and the
//! estimates are exactly the plain `Estimator`'s.

use crate::config::{ConfigError, EstimatorConfig, FrameError};
use crate::estimator::{Estimate, Estimator};
use crate::fft::{Fft, MicroFft};
use crate::geometry::Geometry;

/// Distance between the two estimates (m) beyond which the short one disagrees: about two
/// delay-resolution cells (c / 2 / bandwidth ~ 18 mm for the default band).
pub const ADOPT_TOLERANCE_M: f32 = 0.04;
/// Consecutive frames of a detected, disagreeing short estimate before the long average restarts.
pub const ADOPT_FRAMES: u32 = 2;

/// The estimator with optional adaptive averaging (see the module comment).
pub struct AdaptiveEstimator<F: Fft = MicroFft, const MAX_FRAME: usize = 4096> {
    short: Estimator<F, MAX_FRAME>,
    long: Option<Estimator<F, MAX_FRAME>>,
    /// Frames running in which the short estimate was detected away from the long one.
    disagreeing: u32,
    /// The long average restarted this frame: the short estimate was reported.
    restarted: bool,
    restarts: u32,
}

impl<F: Fft, const MAX_FRAME: usize> core::fmt::Debug for AdaptiveEstimator<F, MAX_FRAME> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("AdaptiveEstimator")
            .field("short", &self.short)
            .field("adaptive", &self.long.is_some())
            .field("restarts", &self.restarts)
            .finish_non_exhaustive()
    }
}

impl<F: Fft, const MAX_FRAME: usize> AdaptiveEstimator<F, MAX_FRAME> {
    /// The short estimator from `config`, plus the long one when `adaptive_csd_frames > 0`.
    pub fn new(config: EstimatorConfig, geometry: &Geometry) -> Result<Self, ConfigError> {
        config.validate()?;
        let long = match config.adaptive_csd_frames {
            0 => None,
            frames => Some(Estimator::new(
                EstimatorConfig { csd_frames: frames, adaptive_csd_frames: 0, ..config.clone() },
                geometry,
            )?),
        };
        Ok(Self {
            short: Estimator::new(config, geometry)?,
            long,
            disagreeing: 0,
            restarted: false,
            restarts: 0,
        })
    }

    /// One frame per mic (as [`Estimator::process_frame`]); the long average's estimate, or the
    /// short one's in the frame the long average restarts.
    pub fn process_frame(&mut self, front: &[f32], rear: &[f32]) -> Result<Estimate, FrameError> {
        let short = self.short.process_frame(front, rear)?;
        let Some(long_estimator) = self.long.as_mut() else { return Ok(short) };
        // Same length and samples: the long estimator accepts what the short one did.
        let long = long_estimator.process_frame(front, rear)?;
        let apart = libm::fabsf(short.distance_m - long.distance_m) > ADOPT_TOLERANCE_M;
        self.disagreeing = if short.detected && apart { self.disagreeing + 1 } else { 0 };
        self.restarted = self.disagreeing >= ADOPT_FRAMES;
        if self.restarted {
            long_estimator.adopt_average(&self.short);
            self.disagreeing = 0;
            self.restarts = self.restarts.saturating_add(1);
            return Ok(short);
        }
        Ok(long)
    }

    /// The estimator whose estimate [`process_frame`](Self::process_frame) reported last (its
    /// delay series, its config).
    pub fn output(&self) -> &Estimator<F, MAX_FRAME> {
        match &self.long {
            Some(long) if !self.restarted => long,
            _ => &self.short,
        }
    }

    /// The short (`csd_frames`) estimator.
    pub fn short(&self) -> &Estimator<F, MAX_FRAME> {
        &self.short
    }

    /// The config as given (`csd_frames` of the short average).
    pub fn config(&self) -> &EstimatorConfig {
        self.short.config()
    }

    /// Times the long average restarted from the short one.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// Forgets both averages and tracks.
    pub fn reset(&mut self) {
        self.short.reset();
        if let Some(long) = self.long.as_mut() {
            long.reset();
        }
        self.disagreeing = 0;
        self.restarted = false;
    }
}
