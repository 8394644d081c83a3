//! The M x M cross-spectral density of the array, averaged over frames, per band bin: R_mk =
//! E[X_m conj(X_k)], stored as its upper triangle (Hermitian). Fixed capacity: MAX_MICS mics,
//! `MAX_BINS` bins; a cumulative mean for the first 1 / alpha frames, then exponential.

use num_complex::Complex32;

use super::geometry::MAX_MICS;

/// Upper-triangle entries (diagonal included) of a MAX_MICS x MAX_MICS matrix.
pub const PAIRS: usize = MAX_MICS * (MAX_MICS + 1) / 2;

/// Index of (m, k), m <= k, in the upper triangle stored row by row.
pub(crate) const fn pair_index(m: usize, k: usize, mics: usize) -> usize {
    m * mics - m * (m + 1) / 2 + k
}

/// The averaged CSD of `mics` channels over `bins` bins.
#[derive(Clone)]
pub struct CsdMatrix<const MAX_BINS: usize> {
    mics: usize,
    bins: usize,
    alpha: f32,
    frames: u32,
    r: [[Complex32; PAIRS]; MAX_BINS],
}

impl<const MAX_BINS: usize> core::fmt::Debug for CsdMatrix<MAX_BINS> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CsdMatrix")
            .field("mics", &self.mics)
            .field("bins", &self.bins)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl<const MAX_BINS: usize> CsdMatrix<MAX_BINS> {
    /// `mics` in 1..=MAX_MICS and `bins` <= MAX_BINS (the caller checked both); `alpha` in (0, 1].
    pub(crate) fn new(mics: usize, bins: usize, alpha: f32) -> Self {
        Self {
            mics: mics.min(MAX_MICS),
            bins: bins.min(MAX_BINS),
            alpha,
            frames: 0,
            r: [[Complex32::new(0.0, 0.0); PAIRS]; MAX_BINS],
        }
    }

    pub fn mics(&self) -> usize {
        self.mics
    }

    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Frames averaged since construction or `reset`.
    pub fn frames(&self) -> u32 {
        self.frames
    }

    pub(crate) fn reset(&mut self) {
        for row in self.r.iter_mut().take(self.bins) {
            row.fill(Complex32::new(0.0, 0.0));
        }
        self.frames = 0;
    }

    /// Folds one frame in: `spectra[m][i]` is mic m's windowed spectrum at band bin i.
    pub(crate) fn accumulate(&mut self, spectra: &[[Complex32; MAX_BINS]]) {
        let (mics, bins) = (self.mics.min(spectra.len()), self.bins);
        let alpha = self.alpha.max(1.0 / (self.frames as f32 + 1.0));
        for i in 0..bins {
            let row = &mut self.r[i];
            let mut at = 0;
            for m in 0..mics {
                let xm = spectra[m][i];
                for xk in spectra.iter().take(mics).skip(m) {
                    let new = xm * xk[i].conj();
                    row[at] += (new - row[at]) * alpha;
                    at += 1;
                }
            }
        }
        self.frames = self.frames.saturating_add(1);
    }

    /// R_mk at band bin `bin` (Hermitian: the lower triangle is the conjugate).
    #[inline]
    pub fn get(&self, bin: usize, m: usize, k: usize) -> Complex32 {
        if m <= k {
            self.r[bin][pair_index(m, k, self.mics)]
        } else {
            self.r[bin][pair_index(k, m, self.mics)].conj()
        }
    }

    /// a^H R b at band bin `bin` (a, b of length `mics`).
    pub fn quadratic(&self, bin: usize, a: &[Complex32], b: &[Complex32]) -> Complex32 {
        let mut sum = Complex32::new(0.0, 0.0);
        for (m, am) in a.iter().enumerate().take(self.mics) {
            let mut rb = Complex32::new(0.0, 0.0);
            for (k, bk) in b.iter().enumerate().take(self.mics) {
                rb += self.get(bin, m, k) * bk;
            }
            sum += am.conj() * rb;
        }
        sum
    }

    /// a^H R a at band bin `bin`: real (R is Hermitian), from the upper triangle only.
    #[inline]
    pub fn hermitian_form(&self, bin: usize, a: &[Complex32]) -> f32 {
        let row = &self.r[bin];
        let mut sum = 0.0f32;
        let mut at = 0;
        for m in 0..self.mics {
            sum += a[m].norm_sqr() * row[at].re;
            at += 1;
            let mut off = Complex32::new(0.0, 0.0);
            for ak in a.iter().take(self.mics).skip(m + 1) {
                off += row[at] * ak;
                at += 1;
            }
            sum += 2.0 * (a[m].conj() * off).re;
        }
        sum
    }

    /// R b at band bin `bin` into `out` (both of length `mics`), from the upper triangle.
    #[inline]
    pub fn times(&self, bin: usize, b: &[Complex32], out: &mut [Complex32]) {
        let row = &self.r[bin];
        let mics = self.mics.min(out.len()).min(b.len());
        out[..mics].fill(Complex32::new(0.0, 0.0));
        let mut at = 0;
        for m in 0..mics {
            out[m] += row[at] * b[m];
            at += 1;
            for k in m + 1..mics {
                let r = row[at];
                out[m] += r * b[k];
                out[k] += r.conj() * b[m];
                at += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::vec::Vec;

    const SEED: u64 = 16;

    fn random(rng: &mut ChaCha8Rng) -> Complex32 {
        Complex32::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0))
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // the brute force reads as the formula
    fn the_average_is_the_brute_force_mean_and_the_forms_agree() {
        const BINS: usize = 5;
        let mut rng = ChaCha8Rng::seed_from_u64(SEED);
        for mics in [2usize, 3, 4, 8] {
            // alpha small: the first frames are a cumulative mean.
            let mut csd = CsdMatrix::<BINS>::new(mics, BINS, 0.01);
            let frames: Vec<Vec<[Complex32; BINS]>> = (0..7)
                .map(|_| (0..mics).map(|_| core::array::from_fn(|_| random(&mut rng))).collect())
                .collect();
            for f in &frames {
                csd.accumulate(f);
            }
            for bin in 0..BINS {
                for m in 0..mics {
                    for k in 0..mics {
                        let want =
                            frames.iter().map(|f| f[m][bin] * f[k][bin].conj()).sum::<Complex32>()
                                / frames.len() as f32;
                        let got = csd.get(bin, m, k);
                        assert!((want - got).norm() < 1e-5, "seed {SEED} M {mics} ({m},{k})");
                    }
                }
                let a: Vec<Complex32> = (0..mics).map(|_| random(&mut rng)).collect();
                let b: Vec<Complex32> = (0..mics).map(|_| random(&mut rng)).collect();
                let mut brute = Complex32::new(0.0, 0.0);
                for m in 0..mics {
                    for k in 0..mics {
                        brute += a[m].conj() * csd.get(bin, m, k) * b[k];
                    }
                }
                assert!((csd.quadratic(bin, &a, &b) - brute).norm() < 1e-4);
                let aa = csd.quadratic(bin, &a, &a);
                assert!((csd.hermitian_form(bin, &a) - aa.re).abs() < 1e-4 && aa.im.abs() < 1e-4);
                let mut rb = [Complex32::new(0.0, 0.0); MAX_MICS];
                csd.times(bin, &b, &mut rb[..mics]);
                let via: Complex32 = a.iter().zip(&rb).map(|(x, y)| x.conj() * y).sum();
                assert!((via - brute).norm() < 1e-4);
            }
        }
    }

    #[test]
    fn after_one_over_alpha_frames_the_average_is_exponential() {
        let mut csd = CsdMatrix::<1>::new(2, 1, 0.5);
        let one = [[Complex32::new(1.0, 0.0)], [Complex32::new(0.0, 0.0)]];
        let zero = [[Complex32::new(0.0, 0.0)], [Complex32::new(0.0, 0.0)]];
        csd.accumulate(&one);
        csd.accumulate(&zero); // cumulative mean: 1/2
        csd.accumulate(&zero); // exponential, alpha 1/2: 1/4
        assert!((csd.get(0, 0, 0).re - 0.25).abs() < 1e-7);
        csd.reset();
        assert_eq!((csd.frames(), csd.get(0, 0, 0)), (0, Complex32::new(0.0, 0.0)));
    }
}
