//! Constants derived once from a validated config and geometry: band bins, steering delays,
//! compensation limit, search ranges in lag bins, peak-lobe width. Nothing here changes per frame.

use crate::config::{
    Averaging, ConfigError, DirectPath, EstimatorConfig, Extraction, Method, PeakSignal,
    SpectralWindow,
};
use crate::geometry::Geometry;

/// Fraction of the band that the Tukey window tapers (split over both edges).
const TUKEY_TAPER_FRACTION: f32 = 0.25;
/// Half-width of the region around a peak left out of the side-lobe statistics, in units of the
/// delay resolution fs / bandwidth (the main lobe of a band-limited peak spans about +-1 of them).
const PEAK_EXCLUSION_RESOLUTIONS: f32 = 1.5;
/// Fewest lag bins a search range must span.
const MIN_SEARCH_BINS: usize = 4;

#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Plan {
    pub n: usize,
    pub half: usize,
    /// First and last bin of the band (inclusive) and their count.
    pub k_lo: usize,
    pub k_hi: usize,
    pub band_bins: usize,
    pub band_low_hz: f32,
    pub band_high_hz: f32,
    pub window: SpectralWindow,
    /// Arrival-time offsets p_m . dir / c of mic m for the wall (u) and propeller (v) directions.
    pub tau_wall_s: [f32; 2],
    pub tau_prop_s: [f32; 2],
    /// Regularisation of the differential compensation, eps^2 with max gain 1 / (2 eps).
    pub compensation_eps2: f32,
    /// Exponential average coefficient for >= csd_frames frames.
    pub alpha: f32,
    pub method: Method,
    pub averaging: Averaging,
    pub remove_even: bool,
    pub peak_signal: PeakSignal,
    pub extraction: Extraction,
    /// Inclusive lag-bin search ranges: tracked (geometry-aware) and paper (2 d / c).
    pub tracked_bins: (usize, usize),
    pub paper_bins: (usize, usize),
    /// Main-lobe half width (bins) excluded from side-lobe statistics.
    pub lobe_bins: usize,
    /// RMS bandwidth of the spectral window in rad/sample (timing jitter = 1 / (beta x PSR)).
    pub rms_bandwidth_rad: f32,
    /// Time between frames.
    pub frame_dt_s: f32,
}

impl Plan {
    pub(crate) fn new(
        config: &EstimatorConfig,
        geometry: &Geometry,
        capacity: usize,
        ring_bin_frames: usize,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        geometry.validate()?;
        let n = config.frame_len;
        if n > capacity {
            return Err(ConfigError::Capacity { frame_len: n, capacity });
        }
        let half = n / 2;
        let fs = config.sample_rate_hz;
        let bin_hz = fs / n as f32;
        let (low_hz, high_hz) = config.effective_band_hz();
        let k_lo = (libm::ceilf(low_hz / bin_hz) as usize).max(1);
        let k_hi = (libm::floorf(high_hz / bin_hz) as usize).min(half - 1);
        if k_hi < k_lo + 4 {
            return Err(ConfigError::Band {
                low_hz: config.band_low_hz,
                high_hz: config.band_high_hz,
            });
        }
        let band_bins = k_hi - k_lo + 1;
        if config.averaging == Averaging::Boxcar && band_bins * config.csd_frames > ring_bin_frames
        {
            return Err(ConfigError::BoxcarTooLong {
                needed_bin_frames: band_bins * config.csd_frames,
                capacity_bin_frames: ring_bin_frames,
            });
        }

        let c = geometry.sound_speed_m_s;
        let centre = geometry.array_centre();
        let unit = |d: [f32; 3]| {
            let len = libm::sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            [d[0] / len, d[1] / len, d[2] / len]
        };
        let (u, v) = (unit(config.wall_direction), unit(config.propeller_direction));
        let tau = |m: usize, dir: [f32; 3]| {
            let p = geometry.mics[m];
            ((p[0] - centre[0]) * dir[0]
                + (p[1] - centre[1]) * dir[1]
                + (p[2] - centre[2]) * dir[2])
                / c
        };
        let max_gain = libm::powf(10.0, config.max_compensation_gain_db / 20.0);
        let eps = 0.5 / max_gain;

        let lag_bin = |delay_s: f32| delay_s * fs;
        let last_bin = half - 2;
        let tracked_lo =
            (libm::ceilf(lag_bin(geometry.echo_delay_s(config.min_distance_m))) as usize).max(1);
        let tracked_hi = (libm::ceilf(lag_bin(geometry.echo_delay_s(config.max_distance_m)))
            as usize)
            .min(last_bin);
        let paper_lo = (libm::ceilf(lag_bin(2.0 * config.min_distance_m / c)) as usize).max(1);
        let paper_hi =
            (libm::floorf(lag_bin(2.0 * config.max_distance_m / c)) as usize).min(last_bin);
        if tracked_hi < tracked_lo + MIN_SEARCH_BINS || paper_hi < paper_lo + MIN_SEARCH_BINS {
            return Err(ConfigError::DistanceRange {
                min_m: config.min_distance_m,
                max_m: config.max_distance_m,
            });
        }
        let lobe_bins =
            (libm::ceilf(PEAK_EXCLUSION_RESOLUTIONS * fs / (high_hz - low_hz)) as usize).max(2);

        let mut plan = Self {
            n,
            half,
            k_lo,
            k_hi,
            band_bins,
            band_low_hz: low_hz,
            band_high_hz: high_hz,
            window: config.spectral_window,
            tau_wall_s: [tau(0, u), tau(1, u)],
            tau_prop_s: [tau(0, v), tau(1, v)],
            compensation_eps2: eps * eps,
            alpha: 2.0 / (config.csd_frames as f32 + 1.0),
            method: config.method,
            averaging: config.averaging,
            remove_even: config.direct_path == DirectPath::RemoveEven
                && config.method == Method::Beam,
            peak_signal: config.resolved_peak_signal(),
            extraction: config.extraction,
            tracked_bins: (tracked_lo, tracked_hi),
            paper_bins: (paper_lo, paper_hi),
            lobe_bins,
            rms_bandwidth_rad: 0.0,
            frame_dt_s: config.hop_len as f32 / fs,
        };
        let (mut num, mut den) = (0.0f32, 0.0f32);
        for k in k_lo..=k_hi {
            let w = plan.spectral_window(k, fs);
            let omega = core::f32::consts::TAU * k as f32 / n as f32;
            num += omega * omega * w * w;
            den += w * w;
        }
        plan.rms_bandwidth_rad = if den > 0.0 { libm::sqrtf(num / den) } else { 0.0 };
        Ok(plan)
    }

    /// Spectral window value at bin `k` (0 outside the band).
    pub(crate) fn spectral_window(&self, k: usize, sample_rate_hz: f32) -> f32 {
        let f = k as f32 * sample_rate_hz / self.n as f32;
        let width = self.band_high_hz - self.band_low_hz;
        if width <= 0.0 || f < self.band_low_hz || f > self.band_high_hz {
            return 0.0;
        }
        let x = (f - self.band_low_hz) / width;
        match self.window {
            SpectralWindow::Rectangular => 1.0,
            SpectralWindow::Hann => {
                let s = libm::sinf(core::f32::consts::PI * x);
                s * s
            }
            SpectralWindow::Tukey => {
                let edge = 0.5 * TUKEY_TAPER_FRACTION;
                let t = if x < edge {
                    x / edge
                } else if x > 1.0 - edge {
                    (1.0 - x) / edge
                } else {
                    return 1.0;
                };
                0.5 * (1.0 - libm::cosf(core::f32::consts::PI * t))
            }
        }
    }
}
