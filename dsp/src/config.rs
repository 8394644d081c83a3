//! Estimator configuration: the method, every selectable alternative of the pipeline (so the
//! simulator's eval can measure them against each other) and the typed errors of a bad config.
//! Checking happens in `EstimatorConfig::validate`; the derived per-frame constants live in `plan.rs`.

use core::fmt;
use core::str::FromStr;

use crate::geometry::GeometryError;

/// Smallest and largest supported frame (FFT) length; every power of two in between works.
pub const MIN_FRAME_LEN: usize = 512;
pub const MAX_FRAME_LEN: usize = 4096;
/// Supported sample rates (issue 2: any rate in 8-96 kHz; a Teensy's audio clock is 44117.647 Hz).
pub const MIN_SAMPLE_RATE_HZ: f32 = 8_000.0;
pub const MAX_SAMPLE_RATE_HZ: f32 = 96_000.0;
/// Longest CSD average accepted (frames); beyond that the estimate lags the vehicle by seconds.
pub const MAX_CSD_FRAMES: usize = 64;
/// The spectral window is clipped to this fraction of Nyquist so its taper stays inside the band.
pub const MAX_BAND_FRACTION_OF_NYQUIST: f32 = 0.95;

/// How the delay series is formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Method {
    /// The paper's Algorithm 1: a beam towards the wall cross-correlated with one towards the
    /// propellers.
    #[default]
    Beam,
    /// The paper's baseline (its reference Cal21): difference of the two mics' normalised
    /// autocorrelation spectra.
    Channel,
}

/// How a distance is taken from the delay series.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Extraction {
    /// Exactly the paper's rule: the top three delay bins, the one nearest the previous estimate,
    /// d = t_d c / 2.
    Paper,
    /// Sub-sample peak, geometry-aware lag -> distance, gating, re-acquisition, quality, variance.
    #[default]
    Tracked,
}

/// Beam steering of the beam method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Steering {
    /// First-order differential pair: each beam puts a null on the other look direction, with
    /// low-frequency gain compensation (limited by `max_compensation_gain_db`). At 15 mm spacing this
    /// is the only one with real directivity below several kHz.
    #[default]
    Differential,
    /// Delay-and-sum towards each look direction (almost omnidirectional below c / (2 spacing)).
    DelayAndSum,
}

/// Per-bin normalisation of the beam cross-spectrum ("normalise CSD by trace", Algorithm 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Weighting {
    /// Divide by the trace of the averaged 2x2 CSD (the paper): whitens the tonal propeller lines,
    /// but keeps the differential compensation gain, so low bins (where mic noise is amplified
    /// most) weigh up to max_gain^2 more.
    Trace,
    /// PHAT: unit magnitude per bin (the measured floor of DESIGN.md).
    Phat,
    /// SCOT (default): divide by the geometric mean of the two beam powers, i.e. the coherence of
    /// the beams. Whitens like the others, cancels the compensation gain, and bins where noise
    /// swamps the echo keep only the small coherence the average leaves them. Measured best on the
    /// analytic scenes with 0 to -10 dB mic noise (docs/results/dsp-bench.md).
    #[default]
    Scot,
}

/// Window over frequency applied to the normalised spectrum inside [band_low_hz, band_high_hz].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum SpectralWindow {
    /// Flat band: narrowest delay peak, highest side lobes.
    Rectangular,
    /// Flat with raised-cosine edges over a quarter of the band.
    #[default]
    Tukey,
    /// Hann over the band: lowest side lobes (least masking of short delays), widest peak.
    Hann,
}

/// How the CSD is averaged over frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Averaging {
    /// Default: exponential average with the same noise reduction as a `csd_frames` boxcar
    /// (alpha = 2 / (csd_frames + 1)); a cumulative mean while fewer frames were seen. Fits any
    /// config in the fixed state. At the default 6 frames of 2048 samples, 95 % of its weight is
    /// in the last 0.42 s of audio. Measured best for a moving wall: 94 % of estimates within
    /// 20 mm on a 0.1 m/s ramp, against 22 % for the 8-frame boxcar, whose equal weights smear the
    /// moving echo's phase (docs/results/eval-report.md, window table).
    #[default]
    Exponential,
    /// Exact moving average of the last `csd_frames` frames (the paper's), kept as a running sum
    /// over a ring of in-band CSD frames; the ring must fit the estimator's capacity (it does for
    /// every `with_frame` default: band bins x frames ~ bandwidth x window).
    Boxcar,
}

/// What the extraction looks for the peak in (tracked mode; paper mode always uses the real series).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum PeakSignal {
    /// Beam: the real series. Channel: its quadrature (see `Quadrature`).
    #[default]
    Auto,
    /// The real delay series (sharpest peak, needs an in-phase echo such as a rigid wall's).
    Real,
    /// The Hilbert transform of the series. The channel series has a +/- doublet around the echo
    /// (the two mics hear it at lags differing by the spacing); its quadrature is one peak in the
    /// middle, at the array centre's lag.
    Quadrature,
    /// The Hilbert envelope (the paper's figures): insensitive to the echo's phase (soft walls).
    Envelope,
}

/// What is done about the direct path's zero-lag peak (beam method).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum DirectPath {
    /// Only excluded from the search range (lags below `min_distance_m`), plus the baseline if one
    /// is set.
    Exclude,
    /// Default: also drop the even part of the series (tracked extraction). With two mics
    /// symmetric about the centre, both the direct path's leakage between the beams and the
    /// independent self-noise of matched mics have a real beam cross-spectrum, i.e. an even lag
    /// function around zero lag, while the echo sits at positive lags only. Without this, loud
    /// mic noise makes the zero-lag lobe win with high confidence (measured: a false lock at
    /// 0.05 m for walls beyond 0.5 m at 0 dB mic noise).
    #[default]
    RemoveEven,
}

/// Error of parsing one of the config enums from text (CLI, config files).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParseEnumError {
    /// What was expected, e.g. "beam|channel".
    pub expected: &'static str,
}

impl fmt::Display for ParseEnumError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "expected one of {}", self.expected)
    }
}

impl core::error::Error for ParseEnumError {}

macro_rules! text_enum {
    ($ty:ident { $first:literal => $first_variant:ident $(, $text:literal => $variant:ident)* $(,)? }) => {
        impl FromStr for $ty {
            type Err = ParseEnumError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                if s.eq_ignore_ascii_case($first) {
                    return Ok(Self::$first_variant);
                }
                $(if s.eq_ignore_ascii_case($text) { return Ok(Self::$variant); })*
                Err(ParseEnumError { expected: concat!($first $(, "|", $text)*) })
            }
        }
        impl $ty {
            /// The text form accepted by `FromStr`.
            pub const fn as_str(self) -> &'static str {
                match self {
                    Self::$first_variant => $first,
                    $(Self::$variant => $text),*
                }
            }
        }
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }
    };
}

text_enum!(Method { "beam" => Beam, "channel" => Channel });
text_enum!(Extraction { "paper" => Paper, "tracked" => Tracked });
text_enum!(Steering { "differential" => Differential, "delay-and-sum" => DelayAndSum });
text_enum!(Weighting { "trace" => Trace, "phat" => Phat, "scot" => Scot });
text_enum!(SpectralWindow { "rectangular" => Rectangular, "tukey" => Tukey, "hann" => Hann });
text_enum!(Averaging { "exponential" => Exponential, "boxcar" => Boxcar });
text_enum!(PeakSignal {
    "auto" => Auto, "real" => Real, "quadrature" => Quadrature, "envelope" => Envelope
});
text_enum!(DirectPath { "exclude" => Exclude, "remove-even" => RemoveEven });

/// Everything the estimator needs besides the geometry. `Default` is the recommended setup.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct EstimatorConfig {
    /// Audio sample rate (8-96 kHz, any value: the Teensy's is 44117.647 Hz).
    pub sample_rate_hz: f32,
    /// Samples per mic per frame: a power of two in 512..=4096.
    pub frame_len: usize,
    /// Samples between the starts of consecutive frames (the caller's framing; only used for the
    /// tracker's time base). Default: `frame_len` (no overlap).
    pub hop_len: usize,
    pub method: Method,
    pub extraction: Extraction,
    /// Frames in the CSD average (1..=64).
    pub csd_frames: usize,
    pub averaging: Averaging,
    pub steering: Steering,
    /// Look direction of the wall beam (body frame, any length). Default +x.
    pub wall_direction: [f32; 3],
    /// Look direction of the reference beam. Default -x; `Geometry::propeller_direction` is a
    /// vehicle-specific alternative.
    pub propeller_direction: [f32; 3],
    /// Largest low-frequency gain of the differential compensation (dB); limits how much mic
    /// self-noise is amplified where the differential response is small.
    pub max_compensation_gain_db: f32,
    pub weighting: Weighting,
    pub spectral_window: SpectralWindow,
    /// Band of the spectral window. The default top stays below spatial aliasing of a 15 mm array,
    /// c / (2 x 0.015 m) = 11.4 kHz; both are clipped to 0.95 x Nyquist.
    pub band_low_hz: f32,
    pub band_high_hz: f32,
    pub direct_path: DirectPath,
    pub peak_signal: PeakSignal,
    /// Search range of the echo (wall distance from the array centre).
    pub min_distance_m: f32,
    pub max_distance_m: f32,
    /// Fastest wall approach the tracker follows without re-acquiring (gate growth per second).
    pub max_speed_m_s: f32,
    /// Quality (0..=100) from which an estimate counts as `detected`.
    pub detect_quality: u8,
    /// Adaptive averaging (`crate::adaptive`), 0 = off (default): a second, long exponential CSD
    /// average of up to this many frames (> `csd_frames`, <= 64) gives the estimate while the wall
    /// holds still, and restarts from the short `csd_frames` average when that one confirms a
    /// different lag (a step). Needs `Averaging::Exponential`.
    pub adaptive_csd_frames: usize,
}

/// Default band edges: below ~300 Hz a 15 mm differential pair needs > 20 dB of compensation and
/// the blade-pass lines of a 205 mm prop carry little delay information; 10 kHz is 0.87 of the
/// spatial-aliasing limit of 15 mm and the top of the measured propeller harmonics.
const DEFAULT_BAND_LOW_HZ: f32 = 300.0;
const DEFAULT_BAND_HIGH_HZ: f32 = 10_000.0;
/// 8 frames of 2048 averaged: the measured floor of DESIGN.md.
const DEFAULT_CSD_FRAMES: usize = 6;
/// The default CSD average's length in audio: 6 frames of 2048 samples at 44.1 kHz.
const DEFAULT_AVERAGE_WINDOW_S: f32 = 6.0 * 2048.0 / 44_100.0;
/// The paper tested from 4 cm; below ~3 cm the echo merges with the zero-lag peak.
const DEFAULT_MIN_DISTANCE_M: f32 = 0.04;
const DEFAULT_MAX_DISTANCE_M: f32 = 2.5;
/// A multirotor approaching a wall in position control rarely exceeds this.
const DEFAULT_MAX_SPEED_M_S: f32 = 3.0;
/// 20 dB: compensation is exact down to ~400 Hz for 15 mm spacing.
const DEFAULT_MAX_COMPENSATION_GAIN_DB: f32 = 20.0;
const DEFAULT_DETECT_QUALITY: u8 = 30;

impl Default for EstimatorConfig {
    /// 44.1 kHz (the firmware sets its real 44117.647 Hz), 2048-sample frames, beam, tracked.
    fn default() -> Self {
        Self {
            sample_rate_hz: 44_100.0,
            frame_len: 2048,
            hop_len: 2048,
            method: Method::Beam,
            extraction: Extraction::Tracked,
            csd_frames: DEFAULT_CSD_FRAMES,
            averaging: Averaging::default(),
            steering: Steering::Differential,
            wall_direction: [1.0, 0.0, 0.0],
            propeller_direction: [-1.0, 0.0, 0.0],
            max_compensation_gain_db: DEFAULT_MAX_COMPENSATION_GAIN_DB,
            weighting: Weighting::Scot,
            spectral_window: SpectralWindow::Tukey,
            band_low_hz: DEFAULT_BAND_LOW_HZ,
            band_high_hz: DEFAULT_BAND_HIGH_HZ,
            direct_path: DirectPath::RemoveEven,
            peak_signal: PeakSignal::Auto,
            min_distance_m: DEFAULT_MIN_DISTANCE_M,
            max_distance_m: DEFAULT_MAX_DISTANCE_M,
            max_speed_m_s: DEFAULT_MAX_SPEED_M_S,
            detect_quality: DEFAULT_DETECT_QUALITY,
            adaptive_csd_frames: 0,
        }
    }
}

impl EstimatorConfig {
    /// Default config at another frame length and sample rate (hop = frame length), averaging
    /// over the same length of audio as the default (6 x 2048 samples at 44.1 kHz): as many
    /// frames as fit it, 1..=`MAX_CSD_FRAMES`.
    pub fn with_frame(sample_rate_hz: f32, frame_len: usize) -> Self {
        let frames = DEFAULT_AVERAGE_WINDOW_S * sample_rate_hz / frame_len.max(1) as f32;
        let csd_frames = if frames.is_finite() {
            (libm::roundf(frames) as usize).clamp(1, MAX_CSD_FRAMES)
        } else {
            DEFAULT_CSD_FRAMES
        };
        Self { sample_rate_hz, frame_len, hop_len: frame_len, csd_frames, ..Self::default() }
    }

    /// The spectral window's band after clipping to 0.95 x Nyquist.
    pub fn effective_band_hz(&self) -> (f32, f32) {
        let top = MAX_BAND_FRACTION_OF_NYQUIST * 0.5 * self.sample_rate_hz;
        (self.band_low_hz.min(top), self.band_high_hz.min(top))
    }

    /// The peak signal actually used by tracked extraction (`Auto` resolved per method).
    pub fn resolved_peak_signal(&self) -> PeakSignal {
        match (self.peak_signal, self.method) {
            (PeakSignal::Auto, Method::Beam) => PeakSignal::Real,
            (PeakSignal::Auto, Method::Channel) => PeakSignal::Quadrature,
            (other, _) => other,
        }
    }

    /// Checks everything that does not depend on the estimator's capacity.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let n = self.frame_len;
        if !(MIN_FRAME_LEN..=MAX_FRAME_LEN).contains(&n) || !n.is_power_of_two() {
            return Err(ConfigError::FrameLen { got: n });
        }
        let rate = self.sample_rate_hz;
        if !(rate.is_finite() && (MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&rate)) {
            return Err(ConfigError::SampleRate { got_hz: rate });
        }
        if self.hop_len == 0 || self.hop_len > n {
            return Err(ConfigError::HopLen { got: self.hop_len, frame_len: n });
        }
        if self.csd_frames == 0 || self.csd_frames > MAX_CSD_FRAMES {
            return Err(ConfigError::CsdFrames { got: self.csd_frames, max: MAX_CSD_FRAMES });
        }
        let (low, high) = self.effective_band_hz();
        let bin_hz = rate / n as f32;
        // At least a few bins in the band, and the band must not start at DC.
        if !(low.is_finite() && high.is_finite() && low >= bin_hz && high - low >= 4.0 * bin_hz) {
            return Err(ConfigError::Band { low_hz: self.band_low_hz, high_hz: self.band_high_hz });
        }
        let (dmin, dmax) = (self.min_distance_m, self.max_distance_m);
        if !(dmin.is_finite() && dmax.is_finite() && dmin >= 0.0 && dmax > dmin) {
            return Err(ConfigError::DistanceRange { min_m: dmin, max_m: dmax });
        }
        if !(self.max_speed_m_s.is_finite() && self.max_speed_m_s >= 0.0) {
            return Err(ConfigError::MaxSpeed { got_m_s: self.max_speed_m_s });
        }
        for dir in [self.wall_direction, self.propeller_direction] {
            let len2 = dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2];
            if !(len2.is_finite() && len2 > 1e-12) {
                return Err(ConfigError::LookDirection);
            }
        }
        let g = self.max_compensation_gain_db;
        if !(g.is_finite() && (0.0..=60.0).contains(&g)) {
            return Err(ConfigError::CompensationGain { got_db: g });
        }
        if self.detect_quality > 100 {
            return Err(ConfigError::DetectQuality { got: self.detect_quality });
        }
        let long = self.adaptive_csd_frames;
        if long != 0
            && (long <= self.csd_frames
                || long > MAX_CSD_FRAMES
                || self.averaging != Averaging::Exponential)
        {
            return Err(ConfigError::AdaptiveCsdFrames { got: long, csd_frames: self.csd_frames });
        }
        Ok(())
    }
}

/// Why a configuration was refused. One-line `Display` messages name the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConfigError {
    FrameLen {
        got: usize,
    },
    SampleRate {
        got_hz: f32,
    },
    HopLen {
        got: usize,
        frame_len: usize,
    },
    CsdFrames {
        got: usize,
        max: usize,
    },
    Band {
        low_hz: f32,
        high_hz: f32,
    },
    DistanceRange {
        min_m: f32,
        max_m: f32,
    },
    MaxSpeed {
        got_m_s: f32,
    },
    LookDirection,
    CompensationGain {
        got_db: f32,
    },
    DetectQuality {
        got: u8,
    },
    /// `adaptive_csd_frames` is not 0 and not in csd_frames+1..=64 with exponential averaging.
    AdaptiveCsdFrames {
        got: usize,
        csd_frames: usize,
    },
    /// The estimator type was built for shorter frames (its `MAX_FRAME` const parameter).
    Capacity {
        frame_len: usize,
        capacity: usize,
    },
    /// A boxcar of `csd_frames` in-band CSD frames does not fit the fixed ring; use fewer frames,
    /// a narrower band or `Averaging::Exponential`.
    BoxcarTooLong {
        needed_bin_frames: usize,
        capacity_bin_frames: usize,
    },
    /// The FFT backend does not support this length.
    FftLen {
        got: usize,
    },
    Geometry(GeometryError),
}

impl From<GeometryError> for ConfigError {
    fn from(e: GeometryError) -> Self {
        Self::Geometry(e)
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::FrameLen { got } => write!(
                f,
                "frame_len {got} is not a power of two in {MIN_FRAME_LEN}..={MAX_FRAME_LEN}"
            ),
            Self::SampleRate { got_hz } => write!(
                f,
                "sample_rate_hz {got_hz} is outside {MIN_SAMPLE_RATE_HZ}..={MAX_SAMPLE_RATE_HZ}"
            ),
            Self::HopLen { got, frame_len } => {
                write!(f, "hop_len {got} must be in 1..={frame_len} (frame_len)")
            }
            Self::CsdFrames { got, max } => write!(f, "csd_frames {got} must be in 1..={max}"),
            Self::Band { low_hz, high_hz } => write!(
                f,
                "band {low_hz}..{high_hz} Hz is empty or starts at DC for this rate and frame"
            ),
            Self::DistanceRange { min_m, max_m } => {
                write!(f, "distance range {min_m}..{max_m} m must satisfy 0 <= min < max")
            }
            Self::MaxSpeed { got_m_s } => write!(f, "max_speed_m_s {got_m_s} must be >= 0"),
            Self::LookDirection => f.write_str("a look direction is zero or not finite"),
            Self::CompensationGain { got_db } => {
                write!(f, "max_compensation_gain_db {got_db} must be in 0..=60")
            }
            Self::DetectQuality { got } => write!(f, "detect_quality {got} must be in 0..=100"),
            Self::AdaptiveCsdFrames { got, csd_frames } => write!(
                f,
                "adaptive_csd_frames {got} must be 0 (off) or in {}..={MAX_CSD_FRAMES} with \
                 exponential averaging",
                csd_frames + 1
            ),
            Self::Capacity { frame_len, capacity } => write!(
                f,
                "frame_len {frame_len} exceeds this estimator's capacity of {capacity} samples"
            ),
            Self::BoxcarTooLong { needed_bin_frames, capacity_bin_frames } => write!(
                f,
                "boxcar needs {needed_bin_frames} bin-frames, the ring holds \
                 {capacity_bin_frames}: use fewer csd_frames, a narrower band or exponential"
            ),
            Self::FftLen { got } => write!(f, "FFT length {got} is not supported by the backend"),
            Self::Geometry(e) => write!(f, "geometry: {e}"),
        }
    }
}

impl core::error::Error for ConfigError {}

/// Why a frame was refused. The estimator's state is unchanged after an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// A channel's slice is not `frame_len` long (channel 0 = front, 1 = rear).
    Length { channel: usize, expected: usize, got: usize },
    /// A sample is NaN or infinite (it would poison the averaged CSD for good).
    NonFinite { channel: usize, index: usize },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Length { channel, expected, got } => {
                write!(f, "channel {channel}: frame has {got} samples, expected {expected}")
            }
            Self::NonFinite { channel, index } => {
                write!(f, "channel {channel}: sample {index} is not finite")
            }
        }
    }
}

impl core::error::Error for FrameError {}
