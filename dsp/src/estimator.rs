//! The estimator: one frame per mic in, one `Estimate` out. Owns every buffer (fixed arrays sized by
//! the `MAX_FRAME` const parameter, no heap) and runs FFT -> Hann window (on the bins) -> averaged
//! CSD -> beam or channel spectrum -> delay series -> extraction. The steps' maths is documented
//! where it happens.

use num_complex::Complex32;

use crate::beam::{self, BinCsd, DifferentialPhasors};
use crate::config::{
    Averaging, ConfigError, EstimatorConfig, Extraction, FrameError, Method, PeakSignal, Steering,
};
use crate::extract::{self, Candidate, Decision, Tracker, MAX_CANDIDATES};
use crate::fft::{Fft, MicroFft};
use crate::geometry::Geometry;
use crate::phasor::Phasor;
use crate::plan::Plan;
use crate::refine::BandSpectrum;

/// Rows of the boxcar ring, each `MAX_FRAME` floats: 2 x MAX_FRAME bin-frames of 4 floats, e.g.
/// 8 frames of the default 300 Hz-10 kHz band at any rate >= 22 kHz.
const RING_ROWS: usize = 8;
/// Floats per bin of a stored CSD frame: S11, S22, Re S12, Im S12.
const CSD_FLOATS: usize = 4;
/// Standard deviation added to every distance variance: the geometry model's own error
/// (propeller hubs vs. real noise centres, sound speed) is of this order.
const MODEL_SIGMA_M: f32 = 0.002;

/// One estimate per frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Estimate {
    /// Wall distance from the array centre; the best estimate even when `quality` is low.
    pub distance_m: f32,
    /// The echo lag the distance was taken from.
    pub delay_s: f32,
    /// 0..=100, from the peak-to-side-lobe ratio of the chosen peak.
    pub quality: u8,
    /// Variance of `distance_m` (for DISTANCE_SENSOR.covariance): timing jitter 1 / (rms
    /// bandwidth x PSR) through the local slope of the delay -> distance map, plus a model floor;
    /// the variance of a uniform guess over the search range when nothing was detected.
    pub variance_m2: f32,
    /// Quality reached `detect_quality` and (tracked) the peak belongs to the track.
    pub detected: bool,
}

/// The wall-distance estimator, generic over the FFT backend and its largest frame length.
///
/// `Estimator` (= `Estimator<MicroFft, 4096>`) takes every frame length; firmware wanting the
/// smallest state uses `Estimator<MicroFft, 2048>` (under 128 KiB, see docs/results/dsp-bench.md).
/// Never panics on frames of the configured length; other lengths and non-finite samples are
/// refused with a `FrameError` and leave the state unchanged.
pub struct Estimator<F: Fft = MicroFft, const MAX_FRAME: usize = 4096> {
    config: EstimatorConfig,
    geometry: Geometry,
    plan: Plan,
    fft: F,
    /// FFT work buffer (time samples / packed spectrum), `n` used.
    time: [f32; MAX_FRAME],
    /// In-band spectrum, interleaved: the front mic's FFT during a frame, then the weighted
    /// spectrum W whose inverse is the delay series.
    bins: [f32; MAX_FRAME],
    /// The spectral window per band bin (`plan.spectral_window`, tabulated on the first frame after
    /// construction or `reset`: it was 8 % of a frame's time when evaluated per bin).
    window: [f32; MAX_FRAME],
    /// In-band baseline spectrum (free-field W) subtracted before extraction.
    baseline: [f32; MAX_FRAME],
    has_baseline: bool,
    /// `[..n/2]` the delay series (positive lags), `[n/2..n]` the extraction signal.
    series: [f32; MAX_FRAME],
    /// Averaged CSD per band bin: (S11, S22) and (Re S12, Im S12), interleaved.
    auto: [f32; MAX_FRAME],
    cross: [f32; MAX_FRAME],
    /// Boxcar ring of per-frame CSDs (band bins x CSD_FLOATS per slot).
    ring: [[f32; MAX_FRAME]; RING_ROWS],
    frames_seen: u32,
    tracker: Tracker,
    last_psr: f32,
}

impl<F: Fft, const MAX_FRAME: usize> core::fmt::Debug for Estimator<F, MAX_FRAME> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Estimator")
            .field("config", &self.config)
            .field("frames_seen", &self.frames_seen)
            .field("has_baseline", &self.has_baseline)
            .finish_non_exhaustive()
    }
}

impl<F: Fft, const MAX_FRAME: usize> Estimator<F, MAX_FRAME> {
    /// Checks the config against the geometry and this type's capacity and plans the FFT.
    pub fn new(config: EstimatorConfig, geometry: &Geometry) -> Result<Self, ConfigError> {
        let plan = Plan::new(&config, geometry, MAX_FRAME, Self::ring_bin_frames())?;
        let fft = F::new(config.frame_len)?;
        // Built in place (no local arrays): the firmware rebuilds estimators on its stack.
        Ok(Self {
            config,
            geometry: geometry.clone(),
            plan,
            fft,
            time: [0.0; MAX_FRAME],
            window: [0.0; MAX_FRAME],
            bins: [0.0; MAX_FRAME],
            baseline: [0.0; MAX_FRAME],
            has_baseline: false,
            series: [0.0; MAX_FRAME],
            auto: [0.0; MAX_FRAME],
            cross: [0.0; MAX_FRAME],
            ring: [[0.0; MAX_FRAME]; RING_ROWS],
            frames_seen: 0,
            tracker: Tracker::default(),
            last_psr: 0.0,
        })
    }

    /// Bin-frames the boxcar ring holds (band bins x csd_frames must not exceed it).
    pub const fn ring_bin_frames() -> usize {
        RING_ROWS * MAX_FRAME / CSD_FLOATS
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The latest delay series (positive lags, `frame_len / 2` values, baseline not subtracted):
    /// index i <-> lag i / sample_rate_hz.
    pub fn delay_series(&self) -> &[f32] {
        &self.series[..self.plan.half]
    }

    /// What the extraction searched this frame (same indexing): the real series minus the
    /// baseline (paper), or the chosen peak signal (tracked; the envelope, quadrature, ...).
    pub fn extraction_signal(&self) -> &[f32] {
        &self.series[self.plan.half..self.plan.n]
    }

    /// Inclusive lag-bin range the current extraction mode searches.
    pub fn search_bins(&self) -> (usize, usize) {
        match self.plan.extraction {
            Extraction::Paper => self.plan.paper_bins,
            Extraction::Tracked => self.plan.tracked_bins,
        }
    }

    /// Frames processed since construction or `reset`.
    pub fn frames_processed(&self) -> u32 {
        self.frames_seen
    }

    /// Peak-to-side-lobe ratio behind the latest quality.
    pub fn last_peak_to_sidelobe(&self) -> f32 {
        self.last_psr
    }

    /// Forgets the averaged CSD and the track (the baseline is calibration and is kept).
    pub fn reset(&mut self) {
        self.auto.fill(0.0);
        self.cross.fill(0.0);
        for row in self.ring.iter_mut() {
            row.fill(0.0);
        }
        self.bins.fill(0.0);
        self.series.fill(0.0);
        self.frames_seen = 0;
        self.tracker = Tracker::default();
        self.last_psr = 0.0;
    }

    /// Takes the current averaged result as the free-field baseline (record with no wall in range,
    /// after at least `csd_frames` frames); it is subtracted before every later extraction.
    pub fn capture_baseline(&mut self) {
        let len = 2 * self.plan.band_bins;
        self.baseline[..len].copy_from_slice(&self.bins[..len]);
        self.has_baseline = true;
    }

    /// Sets the baseline from a free-field delay series as returned by `delay_series` (e.g. the
    /// mean of many frames). Negative lags are taken as the mirror of the positive ones (exact for
    /// the even zero-lag leakage that dominates a free-field series).
    pub fn set_baseline(&mut self, series: &[f32]) -> Result<(), FrameError> {
        let (n, half) = (self.plan.n, self.plan.half);
        if series.len() != half {
            return Err(FrameError::Length { channel: 0, expected: half, got: series.len() });
        }
        if let Some(index) = series.iter().position(|v| !v.is_finite()) {
            return Err(FrameError::NonFinite { channel: 0, index });
        }
        self.time[..half].copy_from_slice(series);
        self.time[half] = 0.0;
        for (m, &v) in series.iter().enumerate().skip(1) {
            self.time[n - m] = v;
        }
        self.fft.forward(&mut self.time[..n]);
        let k_lo = self.plan.k_lo;
        for i in 0..self.plan.band_bins {
            let k = k_lo + i;
            self.baseline[2 * i] = self.time[2 * k];
            self.baseline[2 * i + 1] = self.time[2 * k + 1];
        }
        self.has_baseline = true;
        Ok(())
    }

    /// Restarts this estimator's average from `other`'s (same frame, band and method, another
    /// `csd_frames`; `crate::adaptive`): its averaged CSD, its track and its frame count, capped
    /// at its own `csd_frames`, so this exponential average goes on as a cumulative mean from
    /// there and lengthens again up to its `csd_frames`.
    pub(crate) fn adopt_average(&mut self, other: &Self) {
        let len = 2 * self.plan.band_bins.min(other.plan.band_bins);
        self.auto[..len].copy_from_slice(&other.auto[..len]);
        self.cross[..len].copy_from_slice(&other.cross[..len]);
        self.window[..len / 2].copy_from_slice(&other.window[..len / 2]);
        self.frames_seen = other.frames_seen.min(other.csd_frames_u32());
        self.tracker = other.tracker;
        self.last_psr = other.last_psr;
    }

    pub fn clear_baseline(&mut self) {
        self.has_baseline = false;
    }

    pub fn has_baseline(&self) -> bool {
        self.has_baseline
    }

    /// One frame of `frame_len` samples per mic (front = wall side, rear), f32 in [-1, 1].
    pub fn process_frame(&mut self, front: &[f32], rear: &[f32]) -> Result<Estimate, FrameError> {
        let n = self.plan.n;
        for (channel, frame) in [front, rear].into_iter().enumerate() {
            if frame.len() != n {
                return Err(FrameError::Length { channel, expected: n, got: frame.len() });
            }
            // A branch-free scan (it vectorises) first; the position only for a bad frame.
            if frame.iter().fold(false, |bad, v| bad | !v.is_finite()) {
                let index = frame.iter().position(|v| !v.is_finite()).unwrap_or(0);
                return Err(FrameError::NonFinite { channel, index });
            }
        }
        if self.frames_seen == 0 {
            let (k_lo, nb, fs) = (self.plan.k_lo, self.plan.band_bins, self.config.sample_rate_hz);
            for (i, w) in self.window.iter_mut().take(nb).enumerate() {
                *w = self.plan.spectral_window(k_lo + i, fs);
            }
        }
        self.accumulate_csd(front, rear);
        self.weigh_spectrum();
        self.compute_delay_series();
        self.compute_extraction_signal();
        self.frames_seen = self.frames_seen.saturating_add(1);
        Ok(match self.plan.extraction {
            Extraction::Paper => self.extract_paper(),
            Extraction::Tracked => self.extract_tracked(),
        })
    }

    /// Forward FFT of a raw frame into the work buffer (the Hann window is applied on the bins).
    fn frame_fft(&mut self, frame: &[f32]) {
        let n = self.plan.n;
        self.time[..n].copy_from_slice(frame);
        self.fft.forward(&mut self.time[..n]);
    }

    /// Bin k of the periodic-Hann-windowed frame from the unwindowed FFT in the work buffer:
    /// w[m] = 1/2 - 1/4 e^{j 2 pi m / N} - 1/4 e^{-j 2 pi m / N}, so X_w[k] = X[k] / 2 - (X[k-1] +
    /// X[k+1]) / 4, exactly. Three taps on the band bins instead of N window multiplies per frame
    /// (the time-domain window was 11 % of `propsonar estimate`). Needs 1 <= k < n / 2 (the plan's
    /// band guarantees it).
    #[inline(always)]
    fn hann_bin(&self, k: usize) -> Complex32 {
        let half = self.plan.half;
        // Inside (2 <= k, k + 1 < half) the three bins are plain pairs: read them at once.
        if k >= 2 && k + 1 < half {
            if let Some(&[lr, li, cr, ci, rr, ri]) = self.time.get(2 * k - 2..2 * k + 4) {
                let at = |re: f32, im: f32| Complex32::new(re, im);
                return at(cr, ci) * 0.5 - (at(lr, li) + at(rr, ri)) * 0.25;
            }
        }
        let at = |k: usize| match k {
            0 => Complex32::new(self.time[0], 0.0),
            k if k == half => Complex32::new(self.time[1], 0.0),
            k => Complex32::new(self.time[2 * k], self.time[2 * k + 1]),
        };
        at(k) * 0.5 - (at(k - 1) + at(k + 1)) * 0.25
    }

    /// FFT of both mics and the per-bin 2x2 CSD X X^H of this frame, folded into the average.
    fn accumulate_csd(&mut self, front: &[f32], rear: &[f32]) {
        let (k_lo, nb) = (self.plan.k_lo, self.plan.band_bins);
        self.frame_fft(front);
        for i in 0..nb {
            let x = self.hann_bin(k_lo + i);
            self.bins[2 * i] = x.re;
            self.bins[2 * i + 1] = x.im;
        }
        self.frame_fft(rear);

        let frames = self.csd_frames_u32();
        let seen = self.frames_seen;
        // Exponential: a cumulative mean until csd_frames frames were seen, then alpha.
        let alpha = self.plan.alpha.max(1.0 / (seen as f32 + 1.0));
        let slot = (seen % frames) as usize;
        let boxcar = self.plan.averaging == Averaging::Boxcar;
        let ring_full = seen >= frames;
        for i in 0..nb {
            let k = k_lo + i;
            let x1 = Complex32::new(self.bins[2 * i], self.bins[2 * i + 1]);
            let x2 = self.hann_bin(k);
            let s12 = x1 * x2.conj();
            let new = [x1.norm_sqr(), x2.norm_sqr(), s12.re, s12.im];
            let acc = self.acc_get(i);
            let mut updated = [0.0f32; CSD_FLOATS];
            if boxcar {
                let at = (slot * nb + i) * CSD_FLOATS;
                let old = self.ring_get(at);
                let keep = if ring_full { 1.0 } else { 0.0 };
                for j in 0..CSD_FLOATS {
                    updated[j] = acc[j] + new[j] - keep * old[j];
                }
                self.ring_set(at, new);
            } else {
                for j in 0..CSD_FLOATS {
                    updated[j] = acc[j] + alpha * (new[j] - acc[j]);
                }
            }
            self.acc_set(i, updated);
        }
        // Every full turn of the ring the running sums are rebuilt from it: no f32 drift.
        if boxcar && slot + 1 == frames as usize {
            self.resum_ring(frames as usize);
        }
    }

    fn csd_frames_u32(&self) -> u32 {
        self.config.csd_frames as u32
    }

    fn acc_get(&self, i: usize) -> [f32; CSD_FLOATS] {
        [self.auto[2 * i], self.auto[2 * i + 1], self.cross[2 * i], self.cross[2 * i + 1]]
    }

    fn acc_set(&mut self, i: usize, v: [f32; CSD_FLOATS]) {
        self.auto[2 * i] = v[0];
        self.auto[2 * i + 1] = v[1];
        self.cross[2 * i] = v[2];
        self.cross[2 * i + 1] = v[3];
    }

    fn ring_get(&self, at: usize) -> [f32; CSD_FLOATS] {
        let flat = self.ring.as_flattened();
        [flat[at], flat[at + 1], flat[at + 2], flat[at + 3]]
    }

    fn ring_set(&mut self, at: usize, v: [f32; CSD_FLOATS]) {
        self.ring.as_flattened_mut()[at..at + CSD_FLOATS].copy_from_slice(&v);
    }

    fn resum_ring(&mut self, frames: usize) {
        let nb = self.plan.band_bins;
        self.auto[..2 * nb].fill(0.0);
        self.cross[..2 * nb].fill(0.0);
        let flat = self.ring.as_flattened();
        for slot in 0..frames {
            for i in 0..nb {
                let at = (slot * nb + i) * CSD_FLOATS;
                self.auto[2 * i] += flat[at];
                self.auto[2 * i + 1] += flat[at + 1];
                self.cross[2 * i] += flat[at + 2];
                self.cross[2 * i + 1] += flat[at + 3];
            }
        }
    }

    /// The weighted in-band spectrum W into `bins`: beam cross-spectrum or channel difference,
    /// normalised per bin and multiplied by the spectral window.
    fn weigh_spectrum(&mut self) {
        let nb = self.plan.band_bins;
        match self.plan.method {
            Method::Beam => self.weigh_beam(),
            Method::Channel => {
                for i in 0..nb {
                    let (p1, p2) = (self.auto[2 * i], self.auto[2 * i + 1]);
                    // Cal21: each mic's spectrum divided by the mean magnitude over both mics, so
                    // the autocorrelation spectra |X_i|^2 / m^2 are compared; the propeller lines
                    // no longer dominate.
                    let m = 0.5 * (libm::sqrtf(p1.max(0.0)) + libm::sqrtf(p2.max(0.0)));
                    let den = m * m;
                    let w = self.window[i];
                    let d = if den > f32::MIN_POSITIVE { (p1 - p2) / den * w } else { 0.0 };
                    self.bins[2 * i] = if d.is_finite() { d } else { 0.0 };
                    self.bins[2 * i + 1] = 0.0;
                }
            }
        }
    }

    /// Beam cross-spectrum C = E[y_wall conj(y_prop)] = h^T R conj(q) from the averaged CSD R,
    /// where y_wall = h . X looks at the wall and y_prop = q . X at the propellers (crate::beam:
    /// the closed form for differential beams, the general form for delay-and-sum).
    fn weigh_beam(&mut self) {
        let fs = self.config.sample_rate_hz;
        let plan = &self.plan;
        let (k_lo, nb) = (plan.k_lo, plan.band_bins);
        let bin_rad = core::f64::consts::TAU * f64::from(fs) / plan.n as f64;
        // a_m(dir) = e^{j w p_m . dir / c}: a plane wave from `dir` reaches mic m earlier by p.dir/c.
        // A product of such phasors is the phasor of the summed delays.
        let phasor = |tau_s: f32| {
            let step = bin_rad * f64::from(tau_s);
            Phasor::new(step * k_lo as f64, step)
        };
        let ([tu1, tu2], [tv1, tv2]) = (plan.tau_wall_s, plan.tau_prop_s);
        let eps2 = plan.compensation_eps2;
        let weighting = self.config.weighting;
        let differential = self.config.steering == Steering::Differential;
        // Differential: P, Q, Wv, Wu of crate::beam. Delay-and-sum: a1(u), a2(u), a1(v), a2(v).
        let mut phasors = if differential {
            [phasor(tv2 - tu2), phasor(tv1 - tu1), phasor(tv2 - tv1), phasor(tu2 - tu1)]
        } else {
            [phasor(tu1), phasor(tu2), phasor(tv1), phasor(tv2)]
        };
        for i in 0..nb {
            // Four explicit steps: `each_mut().map(..)` was not inlined (4 % of the run).
            let [pa, pb, pc, pd] = &mut phasors;
            let (a, b, c, d) = (pa.next_value(), pb.next_value(), pc.next_value(), pd.next_value());
            let r = BinCsd {
                s11: self.auto[2 * i],
                s22: self.auto[2 * i + 1],
                s12: Complex32::new(self.cross[2 * i], self.cross[2 * i + 1]),
            };
            let value = if differential {
                beam::differential(
                    DifferentialPhasors { p: a, q: b, wv: c, wu: d },
                    r,
                    weighting,
                    eps2,
                )
            } else {
                // Delay-and-sum: h = conj(a(u)) / 2, q = conj(a(v)) / 2.
                let (h, q) = ([a.conj() * 0.5, b.conj() * 0.5], [c.conj() * 0.5, d.conj() * 0.5]);
                beam::general(h, q, r, weighting)
            };
            let value = value.map_or(Complex32::new(0.0, 0.0), |v| v * self.window[i]);
            let ok = value.re.is_finite() && value.im.is_finite();
            self.bins[2 * i] = if ok { value.re } else { 0.0 };
            self.bins[2 * i + 1] = if ok { value.im } else { 0.0 };
        }
    }

    /// Inverse FFT of W (zero outside the band) -> delay series.
    fn compute_delay_series(&mut self) {
        let half = self.plan.half;
        self.inverse_of_band(BandTransform::Weighted);
        self.series[..half].copy_from_slice(&self.time[..half]);
    }

    /// The series the extraction searches into `series[half..n]`.
    fn compute_extraction_signal(&mut self) {
        let (n, half) = (self.plan.n, self.plan.half);
        let kind = match self.plan.extraction {
            Extraction::Paper => PeakSignal::Real,
            Extraction::Tracked => self.plan.peak_signal,
        };
        let plain = !self.has_baseline && !self.uses_remove_even();
        match kind {
            PeakSignal::Real | PeakSignal::Auto if plain => {
                self.series.copy_within(..half, half);
            }
            PeakSignal::Real | PeakSignal::Auto => {
                self.inverse_of_band(BandTransform::Extraction);
                self.series[half..n].copy_from_slice(&self.time[..half]);
            }
            PeakSignal::Quadrature => {
                self.inverse_of_band(BandTransform::Quadrature);
                self.series[half..n].copy_from_slice(&self.time[..half]);
            }
            PeakSignal::Envelope => {
                self.inverse_of_band(BandTransform::Extraction);
                self.series[half..n].copy_from_slice(&self.time[..half]);
                self.inverse_of_band(BandTransform::Quadrature);
                for (e, &h) in self.series[half..n].iter_mut().zip(&self.time[..half]) {
                    *e = libm::sqrtf(*e * *e + h * h);
                }
            }
        }
    }

    fn uses_remove_even(&self) -> bool {
        self.plan.remove_even && self.plan.extraction == Extraction::Tracked
    }

    /// E_k: W minus the baseline, without its real part when the even part is removed.
    fn extraction_bin(&self, i: usize) -> Complex32 {
        let mut e = Complex32::new(self.bins[2 * i], self.bins[2 * i + 1]);
        if self.has_baseline {
            e -= Complex32::new(self.baseline[2 * i], self.baseline[2 * i + 1]);
        }
        if self.uses_remove_even() {
            e.re = 0.0;
        }
        e
    }

    /// Packs an in-band spectrum into the work buffer (zero elsewhere) and inverse-transforms it.
    fn inverse_of_band(&mut self, what: BandTransform) {
        let (n, k_lo, nb) = (self.plan.n, self.plan.k_lo, self.plan.band_bins);
        // Only the bins outside the band are zeroed: the loop below writes every band bin.
        self.time[..2 * k_lo].fill(0.0);
        self.time[2 * (k_lo + nb)..n].fill(0.0);
        for i in 0..nb {
            let v = match what {
                BandTransform::Weighted => Complex32::new(self.bins[2 * i], self.bins[2 * i + 1]),
                BandTransform::Extraction => self.extraction_bin(i),
                // Hilbert transform: -j sgn(f) E
                BandTransform::Quadrature => {
                    let e = self.extraction_bin(i);
                    Complex32::new(e.im, -e.re)
                }
            };
            let k = k_lo + i;
            self.time[2 * k] = v.re;
            self.time[2 * k + 1] = v.im;
        }
        self.fft.inverse(&mut self.time[..n]);
    }

    /// The paper's rule on the real series (minus the baseline): the top three bins in the search
    /// range, the one nearest the previous choice, d = t_d c / 2.
    fn extract_paper(&mut self) -> Estimate {
        let fs = self.config.sample_rate_hz;
        let c = self.geometry.sound_speed_m_s;
        let (half, n) = (self.plan.half, self.plan.n);
        let (lo, hi) = self.plan.paper_bins;
        let signal = &self.series[half..n];
        let top = extract::paper_top_bins(signal, lo, hi);
        let chosen = extract::paper_choice(top, self.tracker.paper_previous_bin).unwrap_or(lo);
        self.tracker.paper_previous_bin = Some(chosen);
        let stats = self.side_lobes(chosen, lo, hi);
        let psr = extract::psr(signal[chosen], stats);
        let quality = extract::quality_from_psr(psr);
        let delay_s = chosen as f32 / fs;
        let detected = quality >= self.config.detect_quality;
        self.last_psr = psr;
        Estimate {
            distance_m: delay_s * c / 2.0,
            delay_s,
            quality,
            variance_m2: self.variance(psr, 0.5 * c / fs, detected),
            detected,
        }
    }

    fn side_lobes(&self, peak: usize, lo: usize, hi: usize) -> (f32, f32) {
        let half = self.plan.half;
        let lobe = self.plan.lobe_bins;
        let exclude = (peak.saturating_sub(lobe), peak + lobe);
        extract::side_lobe_stats(&self.series[half..self.plan.n], lo, hi, exclude)
    }

    /// Tracked extraction: candidates, side-lobe PSR, gate / re-acquisition, sub-sample lag and
    /// the geometry-aware lag -> distance map.
    fn extract_tracked(&mut self) -> Estimate {
        let fs = self.config.sample_rate_hz;
        let (half, n) = (self.plan.half, self.plan.n);
        let (lo, hi) = self.plan.tracked_bins;
        let mut candidates = [Candidate::default(); MAX_CANDIDATES];
        let mut count = extract::local_maxima(&self.series[half..n], lo, hi, &mut candidates);
        let lobe = self.plan.lobe_bins as f32;
        // Lag changes by up to 2 / c per metre of wall motion.
        let speed_bins = self.config.max_speed_m_s * self.plan.frame_dt_s * 2.0
            / self.geometry.sound_speed_m_s
            * fs;
        let gate = (extract::GATE_MIN_LOBES * lobe).max(lobe + speed_bins);
        if let Some(track) = self.tracker.track {
            let g_lo = (libm::ceilf(track.lag_bins - gate).max(lo as f32)) as usize;
            let g_hi = (libm::floorf(track.lag_bins + gate).min(hi as f32)).max(0.0) as usize;
            count = extract::include_gate_maximum(
                &self.series[half..n],
                g_lo,
                g_hi,
                &mut candidates,
                count,
            );
        }
        let stats = match count {
            0 => (0.0, 0.0),
            _ => self.side_lobes(candidates[0].index, lo, hi),
        };
        let mut psrs = [0.0f32; MAX_CANDIDATES];
        for (p, c) in psrs.iter_mut().zip(&candidates[..count]) {
            *p = extract::psr(c.value, stats);
        }
        let thresholds = extract::Thresholds::for_detect_quality(self.config.detect_quality);
        // A partly filled average is too noisy to start a track on (it would be held).
        let averaged = self.frames_seen + 1 >= self.csd_frames_u32();
        let decision = if averaged || self.tracker.track.is_some() {
            self.tracker.decide(&candidates[..count], &psrs[..count], thresholds, gate)
        } else {
            match candidates[..count].first() {
                Some(&best) => Decision::Weak(best),
                None => Decision::Coast(0.0),
            }
        };
        let psr_of = |c: &Candidate| {
            candidates[..count].iter().position(|x| x == c).map_or(0.0, |i| psrs[i])
        };
        let (lag_bins, psr, detected) = match decision {
            Decision::Detected(c) => {
                let lag = self.refine(c);
                self.tracker.set_track_lag(lag);
                (lag, psr_of(&c), true)
            }
            Decision::Weak(c) => (self.refine(c), psr_of(&c), false),
            Decision::Coast(lag) if count == 0 && lag == 0.0 => (lo as f32, 0.0, false),
            Decision::Coast(lag) => (lag, 0.0, false),
        };
        let quality = extract::quality_from_psr(psr);
        let detected = detected && quality >= self.config.detect_quality;
        self.last_psr = psr;
        let delay_s = lag_bins / fs;
        let distance_m = self.geometry.distance_from_delay_m(delay_s);
        let slope = self.metres_per_lag_bin(distance_m, lag_bins);
        Estimate {
            distance_m,
            delay_s,
            quality,
            variance_m2: self.variance(psr, slope, detected),
            detected,
        }
    }

    /// Local slope of the lag -> distance map at `distance_m` (metres per lag bin), from the
    /// forward model (two cheap lag evaluations instead of two more bisections); the bisected
    /// difference where the forward model is flat (a wall touching the array).
    fn metres_per_lag_bin(&self, distance_m: f32, lag_bins: f32) -> f32 {
        const STEP_M: f32 = 1e-3;
        let fs = self.config.sample_rate_hz;
        let (lo, hi) = ((distance_m - STEP_M).max(0.0), distance_m + STEP_M);
        let dlag_bins = (self.geometry.echo_delay_s(hi) - self.geometry.echo_delay_s(lo)) * fs;
        let slope = (hi - lo) / dlag_bins;
        if dlag_bins > 0.0 && slope.is_finite() {
            slope
        } else {
            self.geometry.distance_from_delay_m((lag_bins + 0.5) / fs)
                - self.geometry.distance_from_delay_m((lag_bins - 0.5) / fs)
        }
    }

    /// Sub-sample lag of a candidate: parabola through its neighbours, then band-limited Newton.
    fn refine(&mut self, c: Candidate) -> f32 {
        let (half, n) = (self.plan.half, self.plan.n);
        let signal = &self.series[half..n];
        let i = c.index;
        let start = i as f32 + extract::parabolic_offset(signal[i - 1], signal[i], signal[i + 1]);
        let nb = self.plan.band_bins;
        for j in 0..nb {
            let e = self.extraction_bin(j);
            self.time[2 * j] = e.re;
            self.time[2 * j + 1] = e.im;
        }
        let spectrum = BandSpectrum { bins: &self.time[..2 * nb], k_lo: self.plan.k_lo, n };
        spectrum.refine_peak(self.plan.peak_signal, start)
    }

    /// Distance variance from timing jitter 1 / (beta PSR) (bins) times `slope` (m per bin).
    fn variance(&self, psr: f32, slope_m_per_bin: f32, detected: bool) -> f32 {
        let range = self.config.max_distance_m - self.config.min_distance_m;
        let unknown = range * range / 12.0;
        if !detected || psr <= 0.0 || self.plan.rms_bandwidth_rad <= 0.0 {
            return unknown;
        }
        let sigma_bins = 1.0 / (self.plan.rms_bandwidth_rad * psr);
        let sigma_m = sigma_bins * slope_m_per_bin;
        let v = sigma_m * sigma_m + MODEL_SIGMA_M * MODEL_SIGMA_M;
        if v.is_finite() {
            v.min(unknown.max(MODEL_SIGMA_M * MODEL_SIGMA_M))
        } else {
            unknown
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BandTransform {
    /// W itself (the delay series).
    Weighted,
    /// E = W - baseline (even part removed if configured).
    Extraction,
    /// The Hilbert transform of E.
    Quadrature,
}
