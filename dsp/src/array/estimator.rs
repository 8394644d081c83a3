//! The array estimator: one frame per mic in (channel order = the geometry's `mics`), one
//! [`ArrayEstimate`] out: FFT -> M x M CSD average -> the fast scan's M per-mic delay series
//! (crate::array::projected) -> delay series per look direction of the fan -> best (direction,
//! lag) -> refined -> wall plane (normal, distance) searched and refined on the same series, with
//! variances. Owns every buffer (const-generic capacities, no heap).

use num_complex::Complex32;

use super::ambient;
use super::config::{ArrayConfig, ArrayConfigError, MAX_LOOKS};
use super::csd::CsdMatrix;
use super::geometry::{angles_from_direction, direction_from_angles, ArrayGeometry, MAX_MICS};
use super::projected::{self, MicSeries};
use super::scan::{self, BeamInputs, LookPeak};
use super::steering::{self, AmbientTerms, PropellerTerms};
use super::wall::{self, WallPlane};
use crate::config::FrameError;
use crate::extract;
use crate::fft::{Fft, MicroFft};
use crate::geometry::MAX_PROPELLERS;
use crate::phasor::Phasor;

/// The geometry model's own error, as in the two-mic estimator (crate::estimator).
const MODEL_SIGMA_M: f32 = 0.002;
/// Angle floor of the variance (rad): a propeller's noise centre is not its hub (~10 mm at 0.4 m).
const MODEL_SIGMA_RAD: f32 = 0.02;
/// Margin of the lag search beyond the axis model's lags (bins): tilted walls shift the lag.
const SEARCH_MARGIN_BINS: usize = 4;

/// One estimate per frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ArrayEstimate {
    /// Wall distance from the array centre along the normal (m).
    pub distance_m: f32,
    /// The echo lag it was taken from (s).
    pub delay_s: f32,
    /// Wall normal (unit, FRD, pointing from the array to the wall).
    pub normal: [f32; 3],
    /// The normal's azimuth (+ right) and elevation (+ up), rad.
    pub azimuth_rad: f32,
    pub elevation_rad: f32,
    /// Variances of distance (m^2) and of each angle (rad^2; the variance of a uniform guess over
    /// the fan when the array cannot resolve the angle).
    pub distance_var_m2: f32,
    pub azimuth_var_rad2: f32,
    pub elevation_var_rad2: f32,
    /// 0..=100 from the peak-to-side-lobe ratio (the two-mic estimator's scale).
    pub quality: u8,
    pub detected: bool,
    /// The ambient direction that was nulled (unit, FRD), when ambient rejection ran.
    pub ambient_direction: Option<[f32; 3]>,
}

/// The M-mic wall estimator. `MAX_BINS` bounds the band's bin count (1024 holds 300 Hz-10 kHz at
/// 4096 samples and 44.1 kHz).
pub struct ArrayEstimator<
    F: Fft = MicroFft,
    const MAX_FRAME: usize = 4096,
    const MAX_BINS: usize = 1024,
> {
    config: ArrayConfig,
    geometry: ArrayGeometry,
    fft: F,
    k_lo: usize,
    bins: usize,
    /// Search range of the echo lag (bins, inclusive).
    lag_range: (usize, usize),
    /// Mean propeller direction (reports; the propeller beam itself is matched to every
    /// propeller's near-field arrival, steering::propeller_vector).
    propeller_direction: [f32; 3],
    hann: [f32; MAX_FRAME],
    time: [f32; MAX_FRAME],
    spectra: [[Complex32; MAX_BINS]; MAX_MICS],
    csd: CsdMatrix<MAX_BINS>,
    a_v: [[Complex32; MAX_MICS]; MAX_BINS],
    prop: [PropellerTerms; MAX_BINS],
    ambient: [AmbientTerms; MAX_BINS],
    ambient_direction: Option<[f32; 3]>,
    /// 1 / trace R per bin (0 when silent), as in `prop`.
    inv_trace: [f32; MAX_BINS],
    /// The ambient search's per-bin scale (crate::array::ambient::bin_scale) and, this frame,
    /// times 1 / trace R.
    ambient_scale: [f32; MAX_BINS],
    ambient_weight: [f32; MAX_BINS],
    /// Whether `ambient`'s exact-beam terms (R a_x, ...) are those of this frame's average.
    ambient_exact: bool,
    /// Whether `prop` is of this frame's average (the fast scan needs it only where it
    /// measures the ambient direction).
    prop_fresh: bool,
    taper: [f32; MAX_BINS],
    /// The fast scan's per-bin weight (taper x crate::array::projected::bin_scale).
    scan_weight: [f32; MAX_BINS],
    /// The fast scan's per-mic delay series of the current frame (crate::array::projected),
    /// rotated by `frame_len / 4` so that negative lags come first.
    series: [[f32; MAX_FRAME]; MAX_MICS],
    /// Mic positions from the centre in samples of sound travel (r_m x fs / c).
    mic_samples: [[f32; 3]; MAX_MICS],
    /// Each propeller from the centre and its distance: [x, y, z, |s|] (m).
    props: [[f32; 4]; MAX_PROPELLERS],
    /// The steering vectors of the fast scan's propeller-beam nulls per bin
    /// (crate::array::projected::NULL_FRACTIONS) and that beam for the ambient direction `q_for`.
    nulls: [[[Complex32; MAX_MICS]; projected::NULLS]; MAX_BINS],
    /// Nulls in use: NULLS across the fan, or 1 (the axis look) where the array cannot resolve
    /// a direction (it has one look).
    null_count: usize,
    q: [[Complex32; MAX_MICS]; MAX_BINS],
    q_for: Option<Option<[f32; 3]>>,
    looks: heapless::Vec<LookPeak, MAX_LOOKS>,
}

impl<F: Fft, const MAX_FRAME: usize, const MAX_BINS: usize> core::fmt::Debug
    for ArrayEstimator<F, MAX_FRAME, MAX_BINS>
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ArrayEstimator")
            .field("config", &self.config)
            .field("mics", &self.geometry.mics.len())
            .field("frames", &self.csd.frames())
            .finish_non_exhaustive()
    }
}

impl<F: Fft, const MAX_FRAME: usize, const MAX_BINS: usize> ArrayEstimator<F, MAX_FRAME, MAX_BINS> {
    /// Checks config and geometry against each other and this type's capacity.
    pub fn new(config: ArrayConfig, geometry: &ArrayGeometry) -> Result<Self, ArrayConfigError> {
        config.validate()?;
        geometry.validate().map_err(ArrayConfigError::Geometry)?;
        let n = config.frame_len;
        if n > MAX_FRAME {
            return Err(ArrayConfigError::Capacity { bins: n, max: MAX_FRAME });
        }
        let (k_lo, k_hi) = config.band_bins();
        let bins = k_hi + 1 - k_lo;
        if bins > MAX_BINS {
            return Err(ArrayConfigError::Capacity { bins, max: MAX_BINS });
        }
        let fft = F::new(n).map_err(ArrayConfigError::Config)?;
        let fs = config.sample_rate_hz;
        let axis = if geometry.resolves_direction() { [1.0, 0.0, 0.0] } else { geometry.axis() };
        let lag = |d: f32| geometry.echo(axis, d).delay_s * fs;
        let half = n / 2;
        let lo =
            (libm::floorf(lag(config.min_distance_m)) as usize).saturating_sub(SEARCH_MARGIN_BINS);
        let hi = libm::ceilf(lag(config.max_distance_m)) as usize + SEARCH_MARGIN_BINS;
        let lag_range = (lo.max(PEAK_GUARD), hi.min(half - 2).max(lo.max(PEAK_GUARD) + 1));
        let pair = geometry.to_pair();
        let propeller_direction = match &pair {
            Some(p) => p.propeller_direction(),
            None => mean_propeller_direction(geometry),
        };
        let mut hann = [0.0f32; MAX_FRAME];
        for (m, w) in hann.iter_mut().take(n).enumerate() {
            let s = libm::sinf(core::f32::consts::PI * m as f32 / n as f32);
            *w = s * s;
        }
        let mut taper = [0.0f32; MAX_BINS];
        for (i, t) in taper.iter_mut().take(bins).enumerate() {
            // Hann taper across the band: the delay series' side lobes fall off fast.
            let s = libm::sinf(core::f32::consts::PI * (i as f32 + 0.5) / bins as f32);
            *t = s * s;
        }
        let mut estimator = Self {
            config,
            geometry: geometry.clone(),
            fft,
            k_lo,
            bins,
            lag_range,
            propeller_direction,
            hann,
            time: [0.0; MAX_FRAME],
            spectra: [[Complex32::new(0.0, 0.0); MAX_BINS]; MAX_MICS],
            csd: CsdMatrix::new(geometry.mics.len(), bins, config.csd_alpha),
            a_v: [[Complex32::new(0.0, 0.0); MAX_MICS]; MAX_BINS],
            prop: [PropellerTerms {
                r_av: [Complex32::new(0.0, 0.0); MAX_MICS],
                rvv: 0.0,
                inv_trace: 0.0,
            }; MAX_BINS],
            ambient: [AmbientTerms {
                a_x: [Complex32::new(0.0, 0.0); MAX_MICS],
                r_ax: [Complex32::new(0.0, 0.0); MAX_MICS],
                s_vx: Complex32::new(0.0, 0.0),
                s_xx: 0.0,
                g_vx: Complex32::new(0.0, 0.0),
            }; MAX_BINS],
            ambient_direction: None,
            inv_trace: [0.0; MAX_BINS],
            ambient_scale: [0.0; MAX_BINS],
            ambient_weight: [0.0; MAX_BINS],
            ambient_exact: false,
            prop_fresh: false,
            taper,
            scan_weight: [0.0; MAX_BINS],
            series: [[0.0; MAX_FRAME]; MAX_MICS],
            mic_samples: [[0.0; 3]; MAX_MICS],
            props: [[0.0; 4]; MAX_PROPELLERS],
            nulls: [[[Complex32::new(0.0, 0.0); MAX_MICS]; projected::NULLS]; MAX_BINS],
            null_count: if geometry.resolves_direction() { projected::NULLS } else { 1 },
            q: [[Complex32::new(0.0, 0.0); MAX_MICS]; MAX_BINS],
            q_for: None,
            looks: heapless::Vec::new(),
        };
        let mics = geometry.mics.len();
        let centre_leads = steering::plane_leads_s(geometry, [1.0, 0.0, 0.0]);
        let half_fan = config.fan_azimuth_deg.to_radians();
        let resolves = geometry.resolves_direction();
        let null_leads = projected::NULL_FRACTIONS.map(|f| {
            let u = if resolves { direction_from_angles(f * half_fan, 0.0) } else { axis };
            steering::plane_leads_s(geometry, u)
        });
        let rear_leads = steering::plane_leads_s(geometry, [-1.0, 0.0, 0.0]);
        let mut a_rear = [Complex32::new(0.0, 0.0); MAX_MICS];
        for (i, t) in taper.iter().enumerate().take(bins) {
            let omega = estimator.bin_rad_s() * (k_lo + i) as f64;
            steering::propeller_vector(geometry, omega, &mut estimator.a_v[i][..mics]);
            for (v, leads) in estimator.nulls[i].iter_mut().zip(&null_leads) {
                steering::steering(&leads[..mics], omega, &mut v[..mics]);
            }
            let mut a_c = [Complex32::new(0.0, 0.0); MAX_MICS];
            steering::steering(&centre_leads[..mics], omega, &mut a_c[..mics]);
            steering::steering(&rear_leads[..mics], omega, &mut a_rear[..mics]);
            estimator.ambient_scale[i] =
                ambient::bin_scale(&a_rear[..mics], &estimator.a_v[i][..mics], config.loading);
            estimator.scan_weight[i] = t * projected::bin_scale(
                config.beam_form,
                &a_c[..mics],
                &estimator.a_v[i][..mics],
                config.loading,
            );
        }
        let centre = geometry.centre();
        for (q, p) in estimator.props.iter_mut().zip(&geometry.propellers) {
            let s = [0, 1, 2].map(|i| p[i] - centre[i]);
            let direct = libm::sqrtf(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
            *q = [s[0], s[1], s[2], direct];
        }
        for m in 0..mics {
            let r = geometry.relative_mic(m);
            estimator.mic_samples[m] = r.map(|x| x * fs / geometry.sound_speed_m_s);
        }
        Ok(estimator)
    }

    pub fn config(&self) -> &ArrayConfig {
        &self.config
    }

    pub fn geometry(&self) -> &ArrayGeometry {
        &self.geometry
    }

    /// The propellers' mean direction (unit, FRD) from the array centre.
    pub fn propeller_direction(&self) -> [f32; 3] {
        self.propeller_direction
    }

    /// Frames averaged since construction or `reset`.
    pub fn frames_processed(&self) -> u32 {
        self.csd.frames()
    }

    /// The latest frame's best peak per look direction (the fan in azimuth-major order).
    pub fn looks(&self) -> &[LookPeak] {
        &self.looks
    }

    /// Inclusive lag-bin range searched.
    pub fn search_bins(&self) -> (usize, usize) {
        self.lag_range
    }

    /// The averaged CSD.
    pub fn csd(&self) -> &CsdMatrix<MAX_BINS> {
        &self.csd
    }

    pub fn reset(&mut self) {
        self.csd.reset();
        self.looks.clear();
        self.ambient_direction = None;
    }

    fn bin_rad_s(&self) -> f64 {
        core::f64::consts::TAU * f64::from(self.config.sample_rate_hz)
            / self.config.frame_len as f64
    }

    /// One frame of `frame_len` samples per mic, in the geometry's channel order.
    pub fn process_frame(&mut self, channels: &[&[f32]]) -> Result<ArrayEstimate, FrameError> {
        let n = self.config.frame_len;
        let mics = self.geometry.mics.len();
        if channels.len() != mics {
            return Err(FrameError::Length {
                channel: channels.len(),
                expected: mics,
                got: channels.len(),
            });
        }
        for (channel, frame) in channels.iter().enumerate() {
            if frame.len() != n {
                return Err(FrameError::Length { channel, expected: n, got: frame.len() });
            }
            if let Some(index) = frame.iter().position(|v| !v.is_finite()) {
                return Err(FrameError::NonFinite { channel, index });
            }
        }
        for (m, frame) in channels.iter().enumerate() {
            for (t, (&x, &w)) in self.time.iter_mut().zip(frame.iter().zip(&self.hann)) {
                *t = x * w;
            }
            self.fft.forward(&mut self.time[..n]);
            for i in 0..self.bins {
                let k = self.k_lo + i;
                self.spectra[m][i] = Complex32::new(self.time[2 * k], self.time[2 * k + 1]);
            }
        }
        self.csd.accumulate(&self.spectra[..mics]);
        for i in 0..self.bins {
            let trace: f32 = (0..mics).map(|m| self.csd.get(i, m, m).re).sum();
            self.inv_trace[i] = if trace > f32::MIN_POSITIVE { 1.0 / trace } else { 0.0 };
        }
        self.prop_fresh = false;
        self.ambient_exact = false;
        let ambient = self.config.ambient_null && self.geometry.resolves_direction();
        if !ambient {
            self.ambient_direction = None;
        } else if (self.csd.frames() - 1) % AMBIENT_EVERY_FRAMES == 0 {
            self.propeller_terms();
            for i in 0..self.bins {
                self.ambient_weight[i] = self.ambient_scale[i] * self.inv_trace[i];
            }
            self.measure_ambient();
        }
        self.fill_series();
        Ok(self.scan_and_fit())
    }

    /// The fast scan's per-mic delay series of this frame (crate::array::projected): per bin
    /// y = P R q, weighted, one inverse FFT per mic.
    fn fill_series(&mut self) {
        let n = self.config.frame_len;
        let mics = self.geometry.mics.len();
        let ambient = self.ambient_direction.is_some();
        if self.q_for != Some(self.ambient_direction) {
            for i in 0..self.bins {
                self.q[i] = projected::propeller_beam(
                    self.config.beam_form,
                    &self.a_v[i][..mics],
                    &self.nulls[i][..self.null_count],
                    ambient.then_some(&self.ambient[i].a_x[..mics]),
                    self.config.loading,
                );
            }
            self.q_for = Some(self.ambient_direction);
        }
        for s in self.series.iter_mut().take(mics) {
            s[..n].fill(0.0);
        }
        for i in 0..self.bins {
            let y = projected::bin_vector(
                &self.csd,
                i,
                self.config.beam_form,
                &self.a_v[i][..mics],
                &self.q[i][..mics],
                ambient.then_some(&self.ambient[i]),
                self.config.loading,
            );
            let w = self.scan_weight[i] * self.inv_trace[i];
            let k = self.k_lo + i;
            for (s, v) in self.series.iter_mut().zip(&y).take(mics) {
                let v = *v * w;
                if v.is_finite() {
                    s[2 * k] = v.re;
                    s[2 * k + 1] = v.im;
                }
            }
        }
        for s in self.series.iter_mut().take(mics) {
            self.fft.inverse(&mut s[..n]);
            s[..n].rotate_right(n / 4);
        }
    }

    /// The fast scan's view of this frame's series.
    fn mic_series(&self) -> MicSeries<'_, MAX_FRAME> {
        let mics = self.geometry.mics.len();
        let n = self.config.frame_len;
        MicSeries {
            series: &self.series[..mics],
            len: n,
            pad: n / 4,
            mics_samples: &self.mic_samples[..mics],
            props: &self.props[..self.geometry.propellers.len()],
            samples_per_m: self.config.sample_rate_hz / self.geometry.sound_speed_m_s,
        }
    }

    /// The ambient direction this frame (None: rejection off, or the array cannot resolve it).
    pub fn ambient_direction(&self) -> Option<[f32; 3]> {
        self.ambient_direction
    }

    /// Measures the ambient direction and its per-bin terms (crate::array::ambient).
    fn measure_ambient(&mut self) {
        let previous = self.ambient_direction.take();
        let mics = self.geometry.mics.len();
        let n = self.config.frame_len;
        let Some((x, _share)) = ambient::strongest_other(
            &self.geometry,
            &self.csd,
            &self.a_v[..self.bins],
            &self.prop[..self.bins],
            &self.ambient_weight[..self.bins],
            self.k_lo,
            self.config.sample_rate_hz,
            self.config.loading,
            self.config.fan_azimuth_deg.to_radians(),
            self.config.ambient_exclude_deg.to_radians(),
            &mut self.fft,
            &mut self.time[..n],
        ) else {
            return;
        };
        self.ambient_direction = Some(x);
        if previous == Some(x) {
            // Its per-bin steering terms are still those of `x`.
            return;
        }
        let leads = steering::plane_leads_s(&self.geometry, x);
        let mut phasors: [Phasor; MAX_MICS] = core::array::from_fn(|m| {
            let step = self.bin_rad_s() * f64::from(leads[m]);
            Phasor::new(step * self.k_lo as f64, step)
        });
        let mut a_x = [Complex32::new(0.0, 0.0); MAX_MICS];
        for i in 0..self.bins {
            for (a, p) in a_x.iter_mut().zip(phasors.iter_mut()).take(mics) {
                *a = p.next_value();
            }
            // The fast scan needs a_x and a_v^H a_x; the exact beam's terms wait for
            // `series_towards` (exact_ambient_terms).
            let t = &mut self.ambient[i];
            t.a_x[..mics].copy_from_slice(&a_x[..mics]);
            t.g_vx = self.a_v[i][..mics].iter().zip(&a_x[..mics]).map(|(v, x)| v.conj() * x).sum();
        }
    }

    /// The exact beams' per-bin propeller terms (R a_v, a_v^H R a_v) of the current average.
    fn propeller_terms(&mut self) {
        let mics = self.geometry.mics.len();
        for i in 0..self.bins {
            self.prop[i] = PropellerTerms::new(&self.csd, i, &self.a_v[i][..mics]);
        }
        self.prop_fresh = true;
    }

    fn inputs(&self) -> BeamInputs<'_, MAX_BINS> {
        BeamInputs {
            geometry: &self.geometry,
            csd: &self.csd,
            prop: &self.prop[..self.bins],
            a_v: &self.a_v[..self.bins],
            taper: &self.taper[..self.bins],
            form: self.config.beam_form,
            loading: self.config.loading,
            ambient: self.ambient_direction.map(|_| &self.ambient[..self.bins]),
            k_lo: self.k_lo,
            bin_rad_s: self.bin_rad_s(),
        }
    }

    /// The delay series (positive lags, `frame_len / 2` values; index i <-> lag i / fs) of the
    /// beam looking at `direction`, from the current average, into `out`.
    pub fn series_towards(&mut self, direction: [f32; 3], out: &mut [f32]) {
        let n = self.config.frame_len;
        if !self.prop_fresh {
            self.propeller_terms();
        }
        if self.ambient_direction.is_some() && !self.ambient_exact {
            let mics = self.geometry.mics.len();
            for i in 0..self.bins {
                let a_x = self.ambient[i].a_x;
                self.ambient[i] =
                    AmbientTerms::new(&self.csd, i, &self.a_v[i][..mics], &a_x[..mics]);
            }
            self.ambient_exact = true;
        }
        let mut beam = [Complex32::new(0.0, 0.0); MAX_BINS];
        self.inputs().beam_spectrum(direction, &mut beam[..self.bins]);
        self.inverse(&beam);
        let len = out.len().min(n / 2);
        out[..len].copy_from_slice(&self.time[..len]);
    }

    /// The fast scan's delay series (crate::array::projected) of the look at `direction`, at the
    /// lags 1..frame_len / 2 - 2 (index i <-> lag i / fs; out[0] = 0), into `out`: what the
    /// estimator's fan and plane search score.
    pub fn fast_series_towards(&self, direction: [f32; 3], out: &mut [f32]) {
        let n = self.config.frame_len;
        let len = out.len().min(n / 2);
        if len < 3 {
            return;
        }
        out[0] = 0.0;
        self.mic_series().look_series(direction, 1, len - 2, out);
        out[len - 1] = 0.0;
    }

    /// Inverse FFT of an in-band spectrum (zero elsewhere) into `time`.
    fn inverse(&mut self, spectrum: &[Complex32; MAX_BINS]) {
        let n = self.config.frame_len;
        self.time[..n].fill(0.0);
        for (i, v) in spectrum.iter().enumerate().take(self.bins) {
            let k = self.k_lo + i;
            self.time[2 * k] = v.re;
            self.time[2 * k + 1] = v.im;
        }
        self.fft.inverse(&mut self.time[..n]);
    }

    fn scan_and_fit(&mut self) -> ArrayEstimate {
        let n = self.config.frame_len;
        let fs = self.config.sample_rate_hz;
        let resolves = self.geometry.resolves_direction();
        let (lo, hi) = self.lag_range;
        let mics = self.geometry.mics.len();
        self.looks.clear();
        let elevation = self.geometry.resolves_elevation();
        let (na, ne) = match (resolves, elevation) {
            (true, true) => self.config.fan_counts(),
            (true, false) => (self.config.fan_counts().0, 1),
            _ => (1, 1),
        };
        let step = self.config.fan_step_deg.to_radians();
        let axis_angles = angles_from_direction(self.geometry.axis());
        for ia in 0..na {
            for ie in 0..ne {
                let (az, el) = if resolves {
                    ((ia as f32 - (na / 2) as f32) * step, (ie as f32 - (ne / 2) as f32) * step)
                } else {
                    axis_angles
                };
                let ms = MicSeries {
                    series: &self.series[..mics],
                    len: n,
                    pad: n / 4,
                    mics_samples: &self.mic_samples[..mics],
                    props: &self.props[..self.geometry.propellers.len()],
                    samples_per_m: fs / self.geometry.sound_speed_m_s,
                };
                ms.look_series(direction_from_angles(az, el), lo - 1, hi + 1, &mut self.time);
                let (value, lag_bins, psr) = scan::series_peak(&self.time[..n / 2], lo, hi);
                // MAX_LOOKS bounds the fan (validated): cannot fail.
                let _ = self.looks.push(LookPeak {
                    azimuth_rad: az,
                    elevation_rad: el,
                    value,
                    lag_bins,
                    psr,
                });
            }
        }
        // The direction: the look whose delay series stands out most (PSR), then the vertex of
        // the parabola through its grid neighbours' PSRs in azimuth and in elevation. The peak
        // value itself is a poor direction criterion for a small array: its broad main lobe
        // takes in both propellers' images (+-7 deg apart on the paper's vehicle) and their
        // frame-to-frame imbalance moves its maximum by the lobe's width.
        let mut best_index = 0;
        for (i, l) in self.looks.iter().enumerate() {
            if l.psr > self.looks[best_index].psr {
                best_index = i;
            }
        }
        let best = self.looks.get(best_index).copied().unwrap_or_default();
        let (ia, ie) = (best_index / ne.max(1), best_index % ne.max(1));
        let psr_at = |a: usize, e: usize| self.looks[a * ne + e].psr;
        // (offset in steps, curvature -f''/f in rad^-2) along one grid axis.
        let vertex = |left: Option<f32>, right: Option<f32>| -> (f32, f32) {
            match (left, right) {
                (Some(l), Some(r)) if best.psr > 0.0 => {
                    let den = l - 2.0 * best.psr + r;
                    (
                        extract::parabolic_offset(l, best.psr, r),
                        (-den / (step * step * best.psr)).max(0.0),
                    )
                }
                _ => (0.0, 0.0),
            }
        };
        let (da, curv_a) = vertex(
            ia.checked_sub(1).map(|a| psr_at(a, ie)),
            (ia + 1 < na).then(|| psr_at(ia + 1, ie)),
        );
        let (de, curv_e) = vertex(
            ie.checked_sub(1).map(|e| psr_at(ia, e)),
            (ie + 1 < ne).then(|| psr_at(ia, ie + 1)),
        );
        let start = LookPeak {
            azimuth_rad: best.azimuth_rad + if resolves { da * step } else { 0.0 },
            elevation_rad: best.elevation_rad + if resolves { de * step } else { 0.0 },
            ..best
        };
        let mut refined = {
            let ms = self.mic_series();
            scan::refine(
                |az, el, lag| ms.response(direction_from_angles(az, el), lag),
                start,
                step,
                false,
            )
        };
        refined.curvature[0] = curv_a;
        refined.curvature[1] = curv_e;
        let arrival = direction_from_angles(refined.azimuth_rad, refined.elevation_rad);
        let lag_bins = refined.lag_bins.clamp(lo as f32, hi as f32);
        let peak_delay_s = lag_bins / fs;
        let plane = if resolves {
            // A second lag reading: the best look (by PSR) whose peak lag is elsewhere and that
            // stands out nearly as much. A turned wall puts the near and the far propellers'
            // images at two lags, and the looks on either side peak at one each.
            let other = self
                .looks
                .iter()
                .filter(|l| {
                    let apart = libm::fabsf(l.lag_bins - lag_bins);
                    apart > OTHER_LAG_MIN_BINS
                        && apart <= OTHER_LAG_MAX_BINS
                        && l.psr >= OTHER_LAG_MIN_PSR_SHARE * best.psr
                })
                .max_by(|a, b| a.psr.total_cmp(&b.psr))
                .map(|l| l.lag_bins.clamp(lo as f32, hi as f32) / fs);
            let (plane, curvature) = self.best_plane(arrival, peak_delay_s, other, step);
            // The angles' curvatures are the plane score's (the PSR grid's only seed it).
            refined.curvature[0] = curvature[0];
            refined.curvature[1] = curvature[1];
            plane
        } else {
            wall::fit_wall(&self.geometry, arrival, peak_delay_s)
        };
        let delay_s = self.geometry.echo(plane.normal, plane.distance_m).delay_s;
        let (azimuth_rad, elevation_rad) = angles_from_direction(plane.normal);
        let psr = best.psr;
        let quality = extract::quality_from_psr(psr);
        let psr2 = (psr * psr).max(1.0);
        let angle_var = |curv: f32, half_width_deg: f32| {
            if resolves && curv > 0.0 {
                1.0 / (psr2 * curv) + MODEL_SIGMA_RAD * MODEL_SIGMA_RAD
            } else {
                let w = 2.0 * half_width_deg.max(self.config.fan_step_deg).to_radians();
                w * w / 12.0
            }
        };
        let lag_var_s2 = if refined.curvature[2] > 0.0 {
            1.0 / (psr2 * refined.curvature[2]) / (fs * fs)
        } else {
            let span = (hi - lo) as f32 / fs;
            span * span / 12.0
        };
        let slope = wall::distance_slope(&self.geometry, plane.normal, delay_s);
        ArrayEstimate {
            distance_m: plane.distance_m,
            delay_s,
            normal: plane.normal,
            azimuth_rad,
            elevation_rad,
            distance_var_m2: slope * slope * lag_var_s2 + MODEL_SIGMA_M * MODEL_SIGMA_M,
            azimuth_var_rad2: angle_var(refined.curvature[0], self.config.fan_azimuth_deg),
            elevation_var_rad2: if elevation {
                angle_var(refined.curvature[1], self.config.fan_elevation_deg)
            } else {
                angle_var(0.0, self.config.fan_elevation_deg)
            },
            quality,
            detected: quality >= self.config.detect_quality,
            ambient_direction: self.ambient_direction,
        }
    }
}

impl<F: Fft, const MAX_FRAME: usize, const MAX_BINS: usize> ArrayEstimator<F, MAX_FRAME, MAX_BINS> {
    /// The wall plane behind the peak (arrival, delay). The peak's direction is the broad main
    /// lobe of a small array over several propeller images, and its lag may be the image of
    /// one pair only (a near or turned wall separates the pairs' lags); the plane whose
    /// predicted images the beams hear best ([`MicSeries::plane_score`], sharp in the normal's
    /// azimuth) is searched over the fan's azimuths and those lag readings, then refined over
    /// (azimuth, elevation, distance).
    fn best_plane(
        &self,
        arrival: [f32; 3],
        delay_s: f32,
        other_delay_s: Option<f32>,
        step_rad: f32,
    ) -> (WallPlane, [f32; 2]) {
        let fs = self.config.sample_rate_hz;
        let (na, _) = self.config.fan_counts();
        let ms = self.mic_series();
        let score = |normal: [f32; 3], d: f32| ms.plane_score(normal, d);
        let (_, el) = angles_from_direction(arrival);
        // Every fan azimuth (at the peak's elevation) as the normal, each with the distances at
        // which one propeller's image has the peak's lag, and their mean weighted as the echo
        // model weighs the propellers (the model's own root lies between them): the best per
        // azimuth.
        let fine = step_rad / PLANE_SEARCH_SUBSTEPS as f32;
        let half = (na / 2) * PLANE_SEARCH_SUBSTEPS;
        let lags = [Some(delay_s * fs), other_delay_s.map(|d| d * fs)];
        let mut per_azimuth: heapless::Vec<
            (f32, WallPlane),
            { MAX_LOOKS * PLANE_SEARCH_SUBSTEPS },
        > = heapless::Vec::new();
        for ia in 0..=2 * half {
            let az = (ia as f32 - half as f32) * fine;
            let normal = direction_from_angles(az, el);
            let mut best = (f32::NEG_INFINITY, WallPlane { normal, distance_m: 0.0 });
            for lag in lags.iter().flatten() {
                let (mut sum, mut weights) = (0.0f32, 0.0f32);
                for p in 0..self.geometry.propellers.len() {
                    let (d, w) = ms.distance_for_propeller(p, normal, *lag);
                    (sum, weights) = (sum + w * d, weights + w);
                    let value = score(normal, d);
                    if value > best.0 {
                        best = (value, WallPlane { normal, distance_m: d });
                    }
                }
                if weights > 0.0 {
                    let d = sum / weights;
                    let value = score(normal, d);
                    if value > best.0 {
                        best = (value, WallPlane { normal, distance_m: d });
                    }
                }
            }
            // MAX_LOOKS x SUBSTEPS bounds the grid (the fan is validated): cannot fail.
            let _ = per_azimuth.push(best);
        }
        // The plane score is sharp in distance and the candidates' distances are only the
        // peak lag's readings, so the grid's best is not always the best plane (two propeller
        // groups' images at two lags give two near-equal candidates, often mirrored): the
        // azimuth grid's best local maxima are each refined, and the best refined plane wins.
        let mut seeds: heapless::Vec<(f32, WallPlane), PLANE_REFINE_SEEDS> = heapless::Vec::new();
        let fitted = wall::fit_wall(&self.geometry, arrival, delay_s);
        let _ = seeds.push((score(fitted.normal, fitted.distance_m), fitted));
        let count = per_azimuth.len();
        let mut maxima: heapless::Vec<(f32, WallPlane), { MAX_LOOKS * PLANE_SEARCH_SUBSTEPS }> =
            heapless::Vec::new();
        for i in 0..count {
            let v = per_azimuth[i].0;
            let left = if i > 0 { per_azimuth[i - 1].0 } else { f32::NEG_INFINITY };
            let right = if i + 1 < count { per_azimuth[i + 1].0 } else { f32::NEG_INFINITY };
            if v.is_finite() && v >= left && v >= right {
                let _ = maxima.push(per_azimuth[i]);
            }
        }
        maxima.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        for m in maxima.iter().take(PLANE_REFINE_SEEDS - 1) {
            let _ = seeds.push(*m);
        }
        let step_m = 0.5 * self.geometry.sound_speed_m_s / fs;
        let elevation = self.geometry.resolves_elevation();
        let mut best: Option<(f32, [f32; 3], [f32; 3])> = None;
        for (_, seed) in &seeds {
            let (az, el) = angles_from_direction(seed.normal);
            let (x, curvature) =
                scan::refine_plane(score, (az, el, seed.distance_m), 0.5 * fine, step_m, elevation);
            let value = score(direction_from_angles(x[0], x[1]), x[2]);
            if best.is_none_or(|b| value > b.0) {
                best = Some((value, x, curvature));
            }
        }
        let (_, [az, el, d], curvature) = best.unwrap_or((0.0, [0.0, 0.0, 0.0], [0.0; 3]));
        (
            WallPlane { normal: direction_from_angles(az, el), distance_m: d },
            [curvature[0], curvature[1]],
        )
    }
}

/// A look's peak lag counts as a second reading when it is this far from the best look's (bins).
const OTHER_LAG_MIN_BINS: f32 = 3.0;
/// ... and at most this far: the lag spread of one wall's propeller images (the paper's vehicle:
/// 13 bins for a wall turned 22.5 deg at 0.3 m).
const OTHER_LAG_MAX_BINS: f32 = 24.0;
/// ... and when its look's PSR is at least this share of the best look's (a far wall's looks
/// have weak side peaks that are no echo).
const OTHER_LAG_MIN_PSR_SHARE: f32 = 0.85;

/// Plane seeds refined per frame: the wall fitted to the peak, and the azimuth grid's best
/// local maxima.
const PLANE_REFINE_SEEDS: usize = 3;

/// The plane search's azimuth grid is the fan's step divided by this: the plane score is only
/// a few degrees wide (a wrong normal moves each propeller image's lag by samples).
const PLANE_SEARCH_SUBSTEPS: usize = 3;

/// The ambient direction is measured on the first frame and every this many after it, and held
/// in between: it moves slowly, and the CSD average it is measured on spans about 1 / csd_alpha
/// (6) frames.
const AMBIENT_EVERY_FRAMES: u32 = 2;

/// Lowest lag bin searched: the zero-lag peak of the direct sound and its first side lobes.
const PEAK_GUARD: usize = 4;

/// Unit vector from the array centre towards the mean propeller direction (as
/// `Geometry::propeller_direction` for a pair).
fn mean_propeller_direction(geometry: &ArrayGeometry) -> [f32; 3] {
    use super::geometry::{add, normalise, sub};
    let centre = geometry.centre();
    let sum =
        geometry.propellers.iter().fold([0.0f32; 3], |acc, p| add(acc, normalise(sub(*p, centre))));
    if super::geometry::norm(sum) > 0.0 {
        normalise(sum)
    } else {
        [-1.0, 0.0, 0.0]
    }
}
