//! Sub-sample peak refinement: the delay series is band-limited, so it (and its quadrature and
//! envelope) can be evaluated exactly at any fractional lag from the in-band spectrum; Newton steps
//! on the derivative then find the true maximum instead of a parabola's guess.

use num_complex::Complex32;

use crate::config::PeakSignal;
use crate::phasor::Phasor;

/// Newton iterations after the parabolic start (each one costs one pass over the band).
const NEWTON_ITERATIONS: usize = 4;
/// Largest Newton step (bins); the start is within half a bin of the true peak.
const MAX_STEP_BINS: f32 = 0.5;

/// The in-band extraction spectrum E_k, k = k_lo + i, as interleaved (re, im) pairs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BandSpectrum<'a> {
    pub bins: &'a [f32],
    pub k_lo: usize,
    pub n: usize,
}

/// Value, first and second derivative (per bin^2) of a signal at a lag.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Taylor {
    value: f32,
    d1: f32,
    d2: f32,
}

impl BandSpectrum<'_> {
    /// x(t) and h(t) (real series and its Hilbert transform) with two derivatives at lag `t` bins:
    /// x = 2/N sum Re(E z), h = 2/N sum Im(E z), z = e^{j w_k t}, w_k = 2 pi k / N. `REAL` and
    /// `QUAD` say which of the two are wanted (the other comes back zero): the sums of each are
    /// the same operations in the same order either way.
    #[inline(always)]
    fn evaluate<const REAL: bool, const QUAD: bool>(&self, lag_bins: f32) -> (Taylor, Taylor) {
        let n = self.n as f64;
        let step = core::f64::consts::TAU * f64::from(lag_bins) / n;
        let mut z = Phasor::new(step * self.k_lo as f64, step);
        let (mut x, mut x1, mut x2) = (0.0f32, 0.0f32, 0.0f32);
        let (mut h, mut h1, mut h2) = (0.0f32, 0.0f32, 0.0f32);
        // N is a power of two: multiplying by 1 / N is exactly dividing by it (and cheaper).
        let inv_n = 1.0 / self.n as f32;
        for (i, pair) in self.bins.chunks_exact(2).enumerate() {
            let e = Complex32::new(pair[0], pair[1]);
            let ez = e * z.next_value();
            let w = core::f32::consts::TAU * (self.k_lo + i) as f32 * inv_n;
            if REAL {
                x += ez.re;
                x1 -= w * ez.im;
                x2 -= w * w * ez.re;
            }
            if QUAD {
                h += ez.im;
                h1 += w * ez.re;
                h2 -= w * w * ez.im;
            }
        }
        let s = 2.0 / self.n as f32;
        (
            Taylor { value: s * x, d1: s * x1, d2: s * x2 },
            Taylor { value: s * h, d1: s * h1, d2: s * h2 },
        )
    }

    /// The signal (to maximise) with derivatives; the envelope is maximised as its square.
    fn signal(&self, kind: PeakSignal, lag_bins: f32) -> Taylor {
        match kind {
            PeakSignal::Quadrature => self.evaluate::<false, true>(lag_bins).1,
            PeakSignal::Envelope => {
                let (x, h) = self.evaluate::<true, true>(lag_bins);
                Taylor {
                    value: x.value * x.value + h.value * h.value,
                    d1: 2.0 * (x.value * x.d1 + h.value * h.d1),
                    d2: 2.0 * (x.d1 * x.d1 + x.value * x.d2 + h.d1 * h.d1 + h.value * h.d2),
                }
            }
            PeakSignal::Real | PeakSignal::Auto => self.evaluate::<true, false>(lag_bins).0,
        }
    }

    /// Newton refinement of a maximum starting at `start_bins`; stays within +-1 bin of the start
    /// and falls back to the start where the curvature is not that of a maximum.
    pub(crate) fn refine_peak(&self, kind: PeakSignal, start_bins: f32) -> f32 {
        let mut t = start_bins;
        for _ in 0..NEWTON_ITERATIONS {
            let s = self.signal(kind, t);
            if !(s.d2 < 0.0 && s.d1.is_finite()) {
                break;
            }
            let step = (-s.d1 / s.d2).clamp(-MAX_STEP_BINS, MAX_STEP_BINS);
            t += step;
            if libm::fabsf(step) < 1e-4 {
                break;
            }
        }
        if libm::fabsf(t - start_bins) <= 1.0 && t.is_finite() {
            t
        } else {
            start_bins
        }
    }
}
