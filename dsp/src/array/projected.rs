//! The array's fast scan (issue 16, the 4-mic speed): the beam cross-spectrum made linear in the
//! look direction's steering vector, so every look of the fan and every wall-plane candidate is
//! scored from M delay series computed once per frame instead of a beam spectrum over every bin.
//!
//! The null-steering pair's wall-side beam (crate::array::steering) is, up to a per-bin scale,
//! the projection P a_u of the look's steering vector off the propellers' direction (and the
//! ambient's): P = I - B (B^H B + loading I)^-1 B^H with B = [a_v] or [a_v, a_x]. With the
//! propeller beam q fixed (a_v, or unit response at the propellers and a null at the ambient),
//! the cross-spectrum is C_u = (P a_u)^H R q = a_u^H y with y = P R q, and since a_u's entries
//! are e^{j w lead_m(u)}, the delay series of look u is
//!
//!   f(u, tau) = sum_m G_m(tau - lead_m(u)),  G_m = the inverse FFT of weight x y_m / trace R,
//!
//! M inverse FFTs per frame, then M interpolations (four-point Lagrange) per (look, lag). What
//! this drops against the exact pair: the propeller beam's null at each look u (q nulls three
//! directions across the fan instead), and the exact per-look scale M'/det(u), here
//! taken at the fan's centre for every look (a spectral weight). Delay-and-sum without the
//! ambient null is exact: C_u = a_u^H R a_v / M^2. The exact beams stay for
//! `ArrayEstimator::series_towards` (the eval's maps).

use num_complex::Complex32;

use super::csd::CsdMatrix;
#[cfg(doc)]
use super::geometry::ArrayGeometry;
use super::geometry::MAX_MICS;
use super::steering::{AmbientTerms, BeamForm};

/// Directions (azimuths, as fractions of the fan's half-width, elevation 0) at which the fast
/// scan's propeller beam has nulls. The exact pair's propeller beam nulls each look; one fixed
/// beam nulls the fan's sector instead, so that the echo a look hears is not also in the
/// propeller beam (with tonal propellers that echo's own correlation repeats over every lag).
/// Measured with `propsonar eval --quick --only array`: a wall turned 45 deg at 0.3 m comes out
/// 2.7 deg off with these three nulls, 29.5 deg with the centre's alone.
pub(crate) const NULL_FRACTIONS: [f32; NULLS] = [-0.5, 0.0, 0.5];
pub(crate) const NULLS: usize = 3;

/// The fixed propeller beam q of one bin: unit response at the propellers (a_v), nulls at the
/// `nulls` steering vectors ([`NULL_FRACTIONS`], or the one look of an array that does not
/// resolve directions) and at the ambient direction (a_x) when it is
/// nulled; the minimum-norm solution with the Gram matrix loaded by `loading`. Delay-and-sum
/// without the ambient null: q = a_v.
pub(crate) fn propeller_beam(
    form: BeamForm,
    a_v: &[Complex32],
    nulls: &[[Complex32; MAX_MICS]],
    a_x: Option<&[Complex32]>,
    loading: f32,
) -> [Complex32; MAX_MICS] {
    let mics = a_v.len();
    let mut q = [Complex32::new(0.0, 0.0); MAX_MICS];
    if form == BeamForm::DelayAndSum && a_x.is_none() {
        q[..mics].copy_from_slice(a_v);
        return q;
    }
    let mut cols: [&[Complex32]; SOLVE_MAX] = [a_v; SOLVE_MAX];
    for (c, n) in cols.iter_mut().skip(1).zip(nulls) {
        *c = &n[..mics];
    }
    let mut k = 1 + nulls.len().min(NULLS);
    if let Some(x) = a_x {
        cols[k] = x;
        k += 1;
    }
    let mut g = [[Complex32::new(0.0, 0.0); SOLVE_MAX]; SOLVE_MAX];
    for i in 0..k {
        for j in 0..k {
            g[i][j] = inner(cols[i], cols[j]);
        }
        g[i][i] += loading;
    }
    let mut rhs = [Complex32::new(0.0, 0.0); SOLVE_MAX];
    rhs[0] = Complex32::new(1.0, 0.0);
    let Some(c) = solve(g, rhs, k) else {
        return q;
    };
    for (i, col) in cols.iter().enumerate().take(k) {
        for m in 0..mics {
            q[m] += col[m] * c[i];
        }
    }
    q
}

/// Largest system [`solve`] takes: the propellers, the nulls and the ambient.
const SOLVE_MAX: usize = NULLS + 2;

/// a^H b.
#[inline]
fn inner(a: &[Complex32], b: &[Complex32]) -> Complex32 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// G c = rhs for a loaded (Hermitian positive definite) k x k Gram matrix, k <= SOLVE_MAX, by
/// elimination; None when a pivot vanishes.
#[allow(clippy::needless_range_loop)] // elimination on a small matrix, by index
fn solve(
    mut g: [[Complex32; SOLVE_MAX]; SOLVE_MAX],
    mut rhs: [Complex32; SOLVE_MAX],
    k: usize,
) -> Option<[Complex32; SOLVE_MAX]> {
    for p in 0..k {
        let piv = g[p][p];
        if piv.norm_sqr().is_nan() || piv.norm_sqr() <= f32::MIN_POSITIVE {
            return None;
        }
        for r in p + 1..k {
            let f = g[r][p] / piv;
            for c in p..k {
                let v = g[p][c];
                g[r][c] -= f * v;
            }
            let v = rhs[p];
            rhs[r] -= f * v;
        }
    }
    let mut x = [Complex32::new(0.0, 0.0); SOLVE_MAX];
    for p in (0..k).rev() {
        let mut v = rhs[p];
        for c in p + 1..k {
            v -= g[p][c] * x[c];
        }
        x[p] = v / g[p][p];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// y = P R q of one bin (module comment), before the bin's spectral weight: q from
/// [`propeller_beam`], P off a_v (and the ambient's a_x) with the loaded Gram matrix.
pub(crate) fn bin_vector<const B: usize>(
    csd: &CsdMatrix<B>,
    bin: usize,
    form: BeamForm,
    a_v: &[Complex32],
    q: &[Complex32],
    ambient: Option<&AmbientTerms>,
    loading: f32,
) -> [Complex32; MAX_MICS] {
    let mics = csd.mics();
    let big = mics as f32 + loading;
    let mut y = [Complex32::new(0.0, 0.0); MAX_MICS];
    csd.times(bin, q, &mut y[..mics]);
    match (form, ambient) {
        (BeamForm::DelayAndSum, None) => {}
        (BeamForm::NullSteering, None) => {
            // P r = r - a_v (a_v^H r) / M'.
            let c = inner(a_v, &y[..mics]) / big;
            for m in 0..mics {
                y[m] -= a_v[m] * c;
            }
        }
        (_, Some(amb)) => {
            // G = B^H B + loading = [[M', g], [conj g, M']], g = a_v^H a_x; y = r - B G^-1 B^H r.
            let g = amb.g_vx;
            let det = big * big - g.norm_sqr();
            if det <= f32::MIN_POSITIVE || !det.is_finite() {
                return [Complex32::new(0.0, 0.0); MAX_MICS];
            }
            let a_x = &amb.a_x[..mics];
            let (t_v, t_x) = (inner(a_v, &y[..mics]), inner(a_x, &y[..mics]));
            let c_v = (t_v * big - g * t_x) / det;
            let c_x = (t_x * big - g.conj() * t_v) / det;
            for m in 0..mics {
                y[m] -= a_v[m] * c_v + a_x[m] * c_x;
            }
        }
    }
    y
}

/// The spectral weight of the fast scan at one bin, besides the taper and 1 / trace R: the exact
/// wall-side beam's scale M'/det (its weights are M'/det x P a_u) at the fan's centre `a_c` for
/// null-steering, 1 / M^2 for delay-and-sum.
pub(crate) fn bin_scale(form: BeamForm, a_c: &[Complex32], a_v: &[Complex32], loading: f32) -> f32 {
    let mics = a_c.len() as f32;
    match form {
        BeamForm::DelayAndSum => 1.0 / (mics * mics),
        BeamForm::NullSteering => {
            let g: Complex32 = a_c.iter().zip(a_v).map(|(u, v)| u.conj() * v).sum();
            let big = mics + loading;
            let det = big * big - g.norm_sqr();
            if det > f32::MIN_POSITIVE {
                big / det
            } else {
                0.0
            }
        }
    }
}

/// The M per-mic delay series of one frame: `series[m][j]` is G_m at lag j - `pad` samples
/// (the inverse FFT is circular, so negative lags are its tail).
pub(crate) struct MicSeries<'a, const F: usize> {
    pub series: &'a [[f32; F]],
    pub len: usize,
    pub pad: usize,
    /// Per-mic plane-wave lead of a direction, in samples: r_m / c x fs (dotted with u).
    pub mics_samples: &'a [[f32; 3]],
    /// Each propeller from the array centre (m) and its distance |s| (m): [x, y, z, |s|].
    pub props: &'a [[f32; 4]],
    /// Samples per metre of path (fs / c).
    pub samples_per_m: f32,
}

/// Four-point Lagrange weights for the fractional offset `t` in [0, 1) (taps at -1, 0, 1, 2).
#[inline]
fn lagrange(t: f32) -> [f32; 4] {
    let (tm1, tm2, tp1) = (t - 1.0, t - 2.0, t + 1.0);
    [
        -t * tm1 * tm2 * (1.0 / 6.0),
        tp1 * tm1 * tm2 * 0.5,
        -tp1 * t * tm2 * 0.5,
        tp1 * t * tm1 * (1.0 / 6.0),
    ]
}

impl<const F: usize> MicSeries<'_, F> {
    /// Per-mic leads of the unit direction `u` in samples.
    #[inline]
    pub(crate) fn leads(&self, u: [f32; 3]) -> [f32; MAX_MICS] {
        let mut out = [0.0f32; MAX_MICS];
        for (o, r) in out.iter_mut().zip(self.mics_samples) {
            *o = r[0] * u[0] + r[1] * u[1] + r[2] * u[2];
        }
        out
    }

    /// (first tap index, weights) of G_m at fractional lag `x` samples, clamped to the buffer.
    #[inline]
    fn taps(&self, x: f32) -> (usize, [f32; 4]) {
        let pos = x + self.pad as f32;
        let max = (self.len - 4) as f32;
        let pos = if pos.is_finite() { pos.clamp(1.0, max) } else { 1.0 };
        // pos >= 1: truncation is the floor.
        let i = pos as usize;
        (i - 1, lagrange(pos - i as f32))
    }

    /// f(u, lag): the look's delay series at a fractional lag (samples).
    #[inline]
    pub(crate) fn response(&self, u: [f32; 3], lag: f32) -> f32 {
        let leads = self.leads(u);
        let mut sum = 0.0f32;
        for (s, lead) in self.series.iter().zip(&leads) {
            let (i, w) = self.taps(lag - lead);
            sum += w[0] * s[i] + w[1] * s[i + 1] + w[2] * s[i + 2] + w[3] * s[i + 3];
        }
        sum
    }

    /// The look's delay series at the whole lags lo..=hi into `out[lo..=hi]` (the rest of
    /// `out` is left alone).
    pub(crate) fn look_series(&self, u: [f32; 3], lo: usize, hi: usize, out: &mut [f32]) {
        let leads = self.leads(u);
        let out = &mut out[lo..=hi];
        out.fill(0.0);
        for (s, lead) in self.series.iter().zip(&leads) {
            let (i, w) = self.taps(lo as f32 - lead);
            if i + out.len() + 3 > self.len {
                // A lead beyond the buffer's margin (an array of metres): tap by tap, clamped.
                for (k, o) in out.iter_mut().enumerate() {
                    let (i, w) = self.taps((lo + k) as f32 - lead);
                    *o += w[0] * s[i] + w[1] * s[i + 1] + w[2] * s[i + 2] + w[3] * s[i + 3];
                }
                continue;
            }
            let taps = &s[i..i + out.len() + 3];
            for (k, o) in out.iter_mut().enumerate() {
                *o += w[0] * taps[k] + w[1] * taps[k + 1] + w[2] * taps[k + 2] + w[3] * taps[k + 3];
            }
        }
    }

    /// The wall plane's score: the sum over propellers, weighted as in
    /// [`ArrayGeometry::echo_of`] by 1 / (direct path x echo path), of the look at that
    /// propeller's image, at that image's lag (the image s + 2 (d - n.s) n of the propeller s).
    pub(crate) fn plane_score(&self, normal: [f32; 3], distance_m: f32) -> f32 {
        let mut sum = 0.0f32;
        for p in self.props {
            let k = 2.0 * (distance_m - (normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2]));
            let image = [p[0] + k * normal[0], p[1] + k * normal[1], p[2] + k * normal[2]];
            let echo_m =
                libm::sqrtf(image[0] * image[0] + image[1] * image[1] + image[2] * image[2])
                    .max(f32::MIN_POSITIVE);
            let inv = 1.0 / echo_m;
            let direction = [image[0] * inv, image[1] * inv, image[2] * inv];
            let lag = (echo_m - p[3]) * self.samples_per_m;
            sum += inv / p[3].max(f32::MIN_POSITIVE) * self.response(direction, lag);
        }
        sum
    }

    /// The distance along `normal` at which propeller `p`'s own echo lag is `lag` samples
    /// (ArrayGeometry::distance_for_propeller_m) and the weight of that propeller's echo there.
    #[inline]
    pub(crate) fn distance_for_propeller(
        &self,
        p: usize,
        normal: [f32; 3],
        lag: f32,
    ) -> (f32, f32) {
        let q = self.props[p];
        if lag.is_nan() || lag <= 0.0 {
            return (0.0, 0.0);
        }
        let ns = normal[0] * q[0] + normal[1] * q[1] + normal[2] * q[2];
        let path = q[3] + lag / self.samples_per_m;
        let disc = ns * ns + (path - q[3]) * (path + q[3]);
        let d = (0.5 * (ns + libm::sqrtf(disc.max(0.0)))).max(0.0);
        (d, 1.0 / (q[3] * path).max(f32::MIN_POSITIVE))
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;

    #[test]
    fn lagrange_reproduces_cubics_and_sums_to_one() {
        for t in [0.0f32, 0.1, 0.25, 0.5, 0.77, 0.999] {
            let w = lagrange(t);
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            // p(x) = 2 - x + 0.5 x^2 - 0.25 x^3 at the taps -1, 0, 1, 2.
            let p = |x: f32| 2.0 - x + 0.5 * x * x - 0.25 * x * x * x;
            let got: f32 = (0..4).map(|k| w[k] * p(k as f32 - 1.0)).sum();
            assert!((got - p(t)).abs() < 1e-5, "t {t}: {got} vs {}", p(t));
        }
    }
}
