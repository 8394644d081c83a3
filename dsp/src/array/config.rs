//! What the array estimator is told: frame, band, averaging, the fan of look directions it scans,
//! the beams it forms and the distance range it searches. Checked against the geometry and the
//! estimator's capacity by [`ArrayConfig::validate`].

use super::steering::BeamForm;
use crate::config::{
    ConfigError, MAX_FRAME_LEN, MAX_SAMPLE_RATE_HZ, MIN_FRAME_LEN, MIN_SAMPLE_RATE_HZ,
};

/// Most look directions a fan may hold.
pub const MAX_LOOKS: usize = 256;

/// The array estimator's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct ArrayConfig {
    pub sample_rate_hz: f32,
    /// Samples per frame (a power of two, 512..=4096).
    pub frame_len: usize,
    /// Exponential CSD average: weight of a new frame (a cumulative mean until 1 / alpha frames).
    pub csd_alpha: f32,
    /// Band whose bins enter the beams (Hz).
    pub band_low_hz: f32,
    pub band_high_hz: f32,
    /// Fan of look directions: azimuth (+ right) and elevation (+ up) half-widths and steps (deg).
    pub fan_azimuth_deg: f32,
    pub fan_elevation_deg: f32,
    pub fan_step_deg: f32,
    pub beam_form: BeamForm,
    /// Diagonal loading of the null-steering pair's Gram matrix (in units of one mic): bounds the
    /// low-frequency gain where the two look directions' steering vectors nearly coincide.
    pub loading: f32,
    /// Search range of the wall distance (m).
    pub min_distance_m: f32,
    pub max_distance_m: f32,
    /// Quality (0..=100) from which an estimate counts as detected.
    pub detect_quality: u8,
    /// Ambient rejection (crate::array::ambient): measure the strongest direction outside the
    /// fan and away from the propellers, and null it in both beams. Only where the array
    /// resolves directions.
    pub ambient_null: bool,
    /// Ambient candidates closer than this to a propeller's direction are not considered (deg).
    pub ambient_exclude_deg: f32,
}

/// 6 frames of 2048 at 44.1 kHz, the two-mic default's average length, as an exponential weight.
const DEFAULT_CSD_ALPHA: f32 = 1.0 / 6.0;
/// The fan: at least +-60 deg azimuth and +-30 deg elevation.
const DEFAULT_FAN_AZIMUTH_DEG: f32 = 60.0;
const DEFAULT_FAN_ELEVATION_DEG: f32 = 30.0;
/// 15 deg: well inside a 35 mm array's main lobe at 10 kHz (~60 deg), so the coarse peak is
/// never missed; the refinement does the rest.
const DEFAULT_FAN_STEP_DEG: f32 = 15.0;
/// One mic's worth of loading: at most ~6 dB of low-frequency gain over delay-and-sum.
const DEFAULT_LOADING: f32 = 1.0;
/// The two-mic estimator's band (crate::config): 300 Hz to 10 kHz.
const DEFAULT_BAND_LOW_HZ: f32 = 300.0;
const DEFAULT_BAND_HIGH_HZ: f32 = 10_000.0;
/// The paper flies from 0.1 m; the two-mic default's 2.5 m top.
const DEFAULT_MIN_DISTANCE_M: f32 = 0.06;
const DEFAULT_MAX_DISTANCE_M: f32 = 2.5;
const DEFAULT_DETECT_QUALITY: u8 = 30;
/// A propeller's sound reaches a 35 mm array from a cone of about its disc: 205 mm at 0.4 m.
const DEFAULT_AMBIENT_EXCLUDE_DEG: f32 = 15.0;

impl Default for ArrayConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 44_100.0,
            frame_len: 2048,
            csd_alpha: DEFAULT_CSD_ALPHA,
            band_low_hz: DEFAULT_BAND_LOW_HZ,
            band_high_hz: DEFAULT_BAND_HIGH_HZ,
            fan_azimuth_deg: DEFAULT_FAN_AZIMUTH_DEG,
            fan_elevation_deg: DEFAULT_FAN_ELEVATION_DEG,
            fan_step_deg: DEFAULT_FAN_STEP_DEG,
            beam_form: BeamForm::default(),
            loading: DEFAULT_LOADING,
            min_distance_m: DEFAULT_MIN_DISTANCE_M,
            max_distance_m: DEFAULT_MAX_DISTANCE_M,
            detect_quality: DEFAULT_DETECT_QUALITY,
            ambient_null: true,
            ambient_exclude_deg: DEFAULT_AMBIENT_EXCLUDE_DEG,
        }
    }
}

/// Why an array configuration was refused (on top of the two-mic [`ConfigError`]s it shares).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArrayConfigError {
    /// A field both estimators have.
    Config(ConfigError),
    /// The fan's widths or step are not finite, negative, or hold more than MAX_LOOKS directions.
    Fan { looks: usize },
    /// `csd_alpha` outside (0, 1], `loading` negative or `ambient_exclude_deg` outside 0..=180.
    Averaging,
    /// The band holds more bins than the estimator's MAX_BINS.
    Capacity { bins: usize, max: usize },
    /// The geometry.
    Geometry(super::geometry::ArrayGeometryError),
}

impl core::fmt::Display for ArrayConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::Fan { looks } => write!(
                f,
                "the fan (fan_azimuth_deg, fan_elevation_deg, fan_step_deg) must be finite, >= 0, \
                 with a step > 0 and at most {MAX_LOOKS} directions (got {looks})"
            ),
            Self::Averaging => write!(
                f,
                "csd_alpha must be in (0, 1], loading >= 0 and ambient_exclude_deg in 0..=180"
            ),
            Self::Capacity { bins, max } => {
                write!(f, "the band holds {bins} bins, this estimator holds at most {max}")
            }
            Self::Geometry(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for ArrayConfigError {}

impl ArrayConfig {
    /// (azimuth count, elevation count) of the fan's grid, each odd and centred on 0.
    pub fn fan_counts(&self) -> (usize, usize) {
        let count = |half: f32| {
            let steps = libm::floorf(half / self.fan_step_deg + 1e-4);
            if steps.is_finite() && steps >= 0.0 && steps < MAX_LOOKS as f32 {
                2 * steps as usize + 1
            } else {
                usize::MAX / 4
            }
        };
        (count(self.fan_azimuth_deg), count(self.fan_elevation_deg))
    }

    /// Checks everything that does not depend on the estimator's capacity.
    pub fn validate(&self) -> Result<(), ArrayConfigError> {
        let n = self.frame_len;
        if !(MIN_FRAME_LEN..=MAX_FRAME_LEN).contains(&n) || !n.is_power_of_two() {
            return Err(ArrayConfigError::Config(ConfigError::FrameLen { got: n }));
        }
        let rate = self.sample_rate_hz;
        if !(rate.is_finite() && (MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&rate)) {
            return Err(ArrayConfigError::Config(ConfigError::SampleRate { got_hz: rate }));
        }
        let bin_hz = rate / n as f32;
        let (low, high) = (self.band_low_hz, self.band_high_hz.min(0.95 * rate / 2.0));
        if !(low.is_finite() && high.is_finite() && low >= bin_hz && high - low >= 4.0 * bin_hz) {
            return Err(ArrayConfigError::Config(ConfigError::Band {
                low_hz: self.band_low_hz,
                high_hz: self.band_high_hz,
            }));
        }
        let (dmin, dmax) = (self.min_distance_m, self.max_distance_m);
        if !(dmin.is_finite() && dmax.is_finite() && dmin >= 0.0 && dmax > dmin) {
            return Err(ArrayConfigError::Config(ConfigError::DistanceRange {
                min_m: dmin,
                max_m: dmax,
            }));
        }
        if self.detect_quality > 100 {
            return Err(ArrayConfigError::Config(ConfigError::DetectQuality {
                got: self.detect_quality,
            }));
        }
        let fan_ok = [self.fan_azimuth_deg, self.fan_elevation_deg]
            .iter()
            .all(|w| w.is_finite() && *w >= 0.0 && *w <= 90.0)
            && self.fan_step_deg.is_finite()
            && self.fan_step_deg > 0.0;
        let (na, ne) = self.fan_counts();
        let looks = na.saturating_mul(ne);
        if !fan_ok || looks > MAX_LOOKS {
            return Err(ArrayConfigError::Fan { looks });
        }
        let alpha_ok = self.csd_alpha.is_finite() && self.csd_alpha > 0.0 && self.csd_alpha <= 1.0;
        let exclude_ok = (0.0..=180.0).contains(&self.ambient_exclude_deg);
        if !(alpha_ok && exclude_ok && self.loading.is_finite() && self.loading >= 0.0) {
            return Err(ArrayConfigError::Averaging);
        }
        Ok(())
    }

    /// First and last FFT bin of the band (inclusive).
    pub(crate) fn band_bins(&self) -> (usize, usize) {
        let bin_hz = self.sample_rate_hz / self.frame_len as f32;
        let high = self.band_high_hz.min(0.95 * self.sample_rate_hz / 2.0);
        let lo = libm::ceilf(self.band_low_hz / bin_hz) as usize;
        let hi = (libm::floorf(high / bin_hz) as usize).min(self.frame_len / 2 - 1);
        (lo.max(1), hi)
    }
}
