//! The look-direction scan: for each direction u of the fan, the whitened beam
//! cross-spectrum W_u (crate::array::steering) and its delay series; the echo is the highest
//! peak over (direction, lag) in the search range, then refined off the grid by parabolic steps
//! on the continuous response f(u, tau) = (2/N) sum_k Re(W_u[k] e^{j w_k tau}).

use num_complex::Complex32;

use super::csd::CsdMatrix;
use super::geometry::{direction_from_angles, ArrayGeometry, MAX_MICS};
use super::steering::{self, AmbientTerms, BeamForm, PropellerTerms};
use crate::extract;
use crate::phasor::Phasor;

/// Lag bins either side of a peak left out of its side-lobe statistics (the main lobe of a
/// 300 Hz-10 kHz PHAT peak is about +-2 bins at 44.1 kHz).
pub(crate) const PEAK_EXCLUDE_BINS: usize = 3;
/// Refinement rounds; each halves the step (a 15 deg grid ends at under 1 deg steps, the
/// parabolic vertex inside it).
const REFINE_ROUNDS: usize = 5;
/// Rounds of the plane refinement (each halves its steps).
const PLANE_ROUNDS: usize = 4;

/// One look direction's best echo candidate.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct LookPeak {
    pub azimuth_rad: f32,
    pub elevation_rad: f32,
    /// Peak value of the delay series (normalised: PHAT, window sum scaled by 2 / N).
    pub value: f32,
    /// Peak lag in bins, with the parabolic sub-bin offset.
    pub lag_bins: f32,
    /// Peak-to-side-lobe ratio in the search range.
    pub psr: f32,
}

/// What a beam spectrum is computed from, borrowed from the estimator.
pub(crate) struct BeamInputs<'a, const B: usize> {
    pub geometry: &'a ArrayGeometry,
    pub csd: &'a CsdMatrix<B>,
    pub prop: &'a [PropellerTerms],
    pub a_v: &'a [[Complex32; MAX_MICS]],
    pub taper: &'a [f32],
    pub form: BeamForm,
    pub loading: f32,
    /// The ambient direction's terms per bin when it is nulled.
    pub ambient: Option<&'a [AmbientTerms]>,
    /// First band bin (FFT index) and rad/s per bin.
    pub k_lo: usize,
    pub bin_rad_s: f64,
}

impl<const B: usize> BeamInputs<'_, B> {
    /// W_u[i] = C_u / trace R x taper for every band bin i, into `out`.
    pub(crate) fn beam_spectrum(&self, u: [f32; 3], out: &mut [Complex32]) {
        let mics = self.geometry.mics.len();
        let leads = steering::plane_leads_s(self.geometry, u);
        let mut phasors: [Phasor; MAX_MICS] = core::array::from_fn(|m| {
            let step = self.bin_rad_s * f64::from(leads[m]);
            Phasor::new(step * self.k_lo as f64, step)
        });
        let mut a_u = [Complex32::new(0.0, 0.0); MAX_MICS];
        for (i, o) in out.iter_mut().enumerate().take(self.csd.bins()) {
            for (a, p) in a_u.iter_mut().zip(phasors.iter_mut()).take(mics) {
                *a = p.next_value();
            }
            let c = match self.ambient {
                Some(amb) => steering::cross_with_null(
                    self.csd,
                    i,
                    &a_u[..mics],
                    &self.a_v[i][..mics],
                    &self.prop[i],
                    &amb[i],
                    self.loading,
                ),
                None => steering::cross_phase_form(
                    self.form,
                    self.csd,
                    i,
                    &a_u[..mics],
                    &self.a_v[i][..mics],
                    &self.prop[i],
                    self.loading,
                ),
            };
            // Whitened by the bin's total power, the same for every look direction: a PHAT
            // weighting (1 / |C|) would divide each look by its own direct-sound leakage and
            // bias the direction towards the looks that leak most.
            let w = self.taper[i] * self.prop[i].inv_trace;
            *o = if c.is_finite() { c * w } else { Complex32::new(0.0, 0.0) };
        }
    }
}

/// Highest peak of `series[lo..=hi]`, with its parabolic offset and PSR.
pub(crate) fn series_peak(series: &[f32], lo: usize, hi: usize) -> (f32, f32, f32) {
    let mut best = lo;
    for i in lo..=hi {
        if series[i] > series[best] {
            best = i;
        }
    }
    let offset = if best > 0 && best + 1 < series.len() {
        extract::parabolic_offset(series[best - 1], series[best], series[best + 1])
    } else {
        0.0
    };
    let exclude = (best.saturating_sub(PEAK_EXCLUDE_BINS), best + PEAK_EXCLUDE_BINS);
    let stats = extract::side_lobe_stats(series, lo, hi, exclude);
    (series[best], best as f32 + offset, extract::psr(series[best], stats))
}

/// The continuous peak near a grid peak: (azimuth, elevation, lag_bins) and the curvatures
/// -f''/f of each coordinate at the end (rad^-2, rad^-2, bins^-2). `angles` false: lag only.
pub(crate) struct Refined {
    pub azimuth_rad: f32,
    pub elevation_rad: f32,
    pub lag_bins: f32,
    pub curvature: [f32; 3],
}

/// Coordinate-wise parabolic ascent from `start` with first steps `step_rad` (angles) and half a
/// bin (lag); `scratch` holds one beam spectrum.
pub(crate) fn refine(
    eval: impl Fn(f32, f32, f32) -> f32,
    start: LookPeak,
    step_rad: f32,
    angles: bool,
) -> Refined {
    let (mut az, mut el, mut lag) = (start.azimuth_rad, start.elevation_rad, start.lag_bins);
    let mut h = [step_rad * 0.5, step_rad * 0.5, 0.5];
    let mut curvature = [0.0f32; 3];
    for _ in 0..REFINE_ROUNDS {
        let coords = if angles { 0..3 } else { 2..3 };
        for c in coords {
            let at = |x: f32| match c {
                0 => (x, el, lag),
                1 => (az, x, lag),
                _ => (az, el, x),
            };
            let x0 = [az, el, lag][c];
            let f0 = {
                let (a, e, l) = at(x0);
                eval(a, e, l)
            };
            let fm = {
                let (a, e, l) = at(x0 - h[c]);
                eval(a, e, l)
            };
            let fp = {
                let (a, e, l) = at(x0 + h[c]);
                eval(a, e, l)
            };
            let den = fm - 2.0 * f0 + fp;
            curvature[c] = if f0 > 0.0 { (-den / (h[c] * h[c] * f0)).max(0.0) } else { 0.0 };
            // The vertex when the three points bend down, else a step towards the larger side.
            let shift = if den < 0.0 {
                (0.5 * (fm - fp) / den).clamp(-1.0, 1.0) * h[c]
            } else if fp > fm {
                h[c]
            } else if fm > fp {
                -h[c]
            } else {
                0.0
            };
            match c {
                0 => az += shift,
                1 => el += shift,
                _ => lag += shift,
            }
            h[c] *= 0.5;
        }
    }
    Refined { azimuth_rad: az, elevation_rad: el, lag_bins: lag, curvature }
}

/// Coordinate-wise parabolic ascent of the plane score (crate::array::projected::MicSeries::plane_score) over the normal's azimuth and elevation
/// (first steps `step_rad`; the elevation only with `elevation`) and the distance (first step
/// `step_m`), from `start`: the end point and the curvatures -f''/f there (rad^-2, rad^-2, m^-2).
pub(crate) fn refine_plane(
    score: impl Fn([f32; 3], f32) -> f32,
    start: (f32, f32, f32),
    step_rad: f32,
    step_m: f32,
    elevation: bool,
) -> ([f32; 3], [f32; 3]) {
    let mut x = [start.0, start.1, start.2];
    let mut curvature = [0.0f32; 3];
    let mut h = [step_rad, step_rad, step_m];
    let score = |x: [f32; 3]| score(direction_from_angles(x[0], x[1]), x[2].max(0.0));
    for _ in 0..PLANE_ROUNDS {
        for c in 0..3 {
            if c == 1 && !elevation {
                continue;
            }
            let f0 = score(x);
            let mut xm = x;
            xm[c] -= h[c];
            let mut xp = x;
            xp[c] += h[c];
            let (fm, fp) = (score(xm), score(xp));
            let den = fm - 2.0 * f0 + fp;
            curvature[c] = if f0 > 0.0 { (-den / (h[c] * h[c] * f0)).max(0.0) } else { 0.0 };
            let shift = if den < 0.0 {
                (0.5 * (fm - fp) / den).clamp(-1.0, 1.0) * h[c]
            } else if fp > f0.max(fm) {
                h[c]
            } else if fm > f0.max(fp) {
                -h[c]
            } else {
                0.0
            };
            x[c] += shift;
            h[c] *= 0.5;
        }
    }
    x[2] = x[2].max(0.0);
    (x, curvature)
}
