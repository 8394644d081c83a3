//! Beams of the array steered at any direction: the steering phasors a_m(u) = e^{j w r_m . u / c}
//! (a plane wave from u reaches mic m, at r_m from the centre, earlier by r_m . u / c), and the
//! beam cross-spectrum C = w_h^H R w_q of a beam looking at the wall-side direction u with a beam
//! looking at the propellers (their matched near-field vector a_v, [`propeller_vector`]), as
//! delay-and-sum or null-steering pairs.
//!
//! Null-steering is the array form of the two-mic differential pair: w_h has unit response at u
//! and a null at v, w_q unit response at v and a null at u (the minimum-norm solution of the two
//! constraints, with the Gram matrix loaded by `loading`). With g = a_u^H a_v and M' = M + loading,
//! w_h = (M' a_u - conj(g) a_v) / det and w_q = (M' a_v - g a_u) / det, so
//!
//!   C det^2 = M'^2 Ruv - M' g (Ruu + Rvv) + g^2 conj(Ruv),  Ruv = a_u^H R a_v, ...
//!
//! which the scan evaluates per bin from Ruu (a Hermitian form), Ruv = a_u^H (R a_v) and Rvv.

use num_complex::Complex32;

use super::csd::CsdMatrix;
use super::geometry::{dot, ArrayGeometry, MAX_MICS};

/// How the two beams of the cross-spectrum are formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum BeamForm {
    /// w_h = a_u / M, w_q = a_v / M.
    DelayAndSum,
    /// Each beam nulls the other's look direction (module comment).
    #[default]
    NullSteering,
}

/// Per-mic plane-wave lead times r_m . u / c (s) of direction `u` (a unit vector).
pub fn plane_leads_s(geometry: &ArrayGeometry, u: [f32; 3]) -> [f32; MAX_MICS] {
    let mut out = [0.0f32; MAX_MICS];
    for (m, o) in out.iter_mut().enumerate().take(geometry.mics.len()) {
        *o = dot(geometry.relative_mic(m), u) / geometry.sound_speed_m_s;
    }
    out
}

/// Steering vector a_m = e^{j omega lead_m} at angular frequency `omega_rad_s`.
pub fn steering(leads_s: &[f32], omega_rad_s: f64, out: &mut [Complex32]) {
    for (o, &lead) in out.iter_mut().zip(leads_s) {
        *o = crate::phasor::cis(omega_rad_s * f64::from(lead));
    }
}

/// The propellers' matched vector at angular frequency `omega_rad_s`: the sum over propellers of
/// each one's near-field arrival phasors e^{j omega (|p - c| - |p - r_m|) / c} (mic m hears it
/// that much earlier than the centre), scaled to squared norm M like a steering vector. A beam
/// along one plane wave misses the propellers' spread (+-24 deg on the paper's vehicle), and its
/// phase errors, opposite for the left and right propellers, bias the wall's azimuth.
pub fn propeller_vector(geometry: &ArrayGeometry, omega_rad_s: f64, out: &mut [Complex32]) {
    let centre = geometry.centre();
    let c = f64::from(geometry.sound_speed_m_s);
    let dist = |a: [f32; 3], b: [f32; 3]| {
        let d = [0, 1, 2].map(|i| f64::from(a[i]) - f64::from(b[i]));
        libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    };
    out.fill(Complex32::new(0.0, 0.0));
    for p in &geometry.propellers {
        let to_centre = dist(*p, centre);
        for (o, mic) in out.iter_mut().zip(&geometry.mics) {
            *o += crate::phasor::cis(omega_rad_s * (to_centre - dist(*p, *mic)) / c);
        }
    }
    let norm2: f32 = out.iter().map(|v| v.norm_sqr()).sum();
    let scale = if norm2 > f32::MIN_POSITIVE { libm::sqrtf(out.len() as f32 / norm2) } else { 0.0 };
    for o in out.iter_mut() {
        *o *= scale;
    }
}

/// The two beams' weights (w_h, w_q) for steering vectors `a_u`, `a_v` (the reference form).
pub fn weights(
    form: BeamForm,
    a_u: &[Complex32],
    a_v: &[Complex32],
    loading: f32,
) -> ([Complex32; MAX_MICS], [Complex32; MAX_MICS]) {
    let mics = a_u.len().min(a_v.len()).min(MAX_MICS);
    let (mut h, mut q) =
        ([Complex32::new(0.0, 0.0); MAX_MICS], [Complex32::new(0.0, 0.0); MAX_MICS]);
    match form {
        BeamForm::DelayAndSum => {
            for m in 0..mics {
                h[m] = a_u[m] / mics as f32;
                q[m] = a_v[m] / mics as f32;
            }
        }
        BeamForm::NullSteering => {
            let g: Complex32 = a_u.iter().zip(a_v).map(|(u, v)| u.conj() * v).sum();
            let big = mics as f32 + loading;
            let det = big * big - g.norm_sqr();
            for m in 0..mics {
                h[m] = (a_u[m] * big - g.conj() * a_v[m]) / det;
                q[m] = (a_v[m] * big - g * a_u[m]) / det;
            }
        }
    }
    (h, q)
}

/// What the per-bin closed form needs about the propeller beam, computed once per bin and frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PropellerTerms {
    /// R a_v.
    pub r_av: [Complex32; MAX_MICS],
    /// a_v^H R a_v.
    pub rvv: f32,
    /// 1 / trace R (0 when silent): the beam spectra's per-bin whitening.
    pub inv_trace: f32,
}

impl PropellerTerms {
    pub(crate) fn new<const B: usize>(csd: &CsdMatrix<B>, bin: usize, a_v: &[Complex32]) -> Self {
        let mics = csd.mics();
        let mut r_av = [Complex32::new(0.0, 0.0); MAX_MICS];
        csd.times(bin, a_v, &mut r_av[..mics]);
        let rvv = a_v.iter().zip(&r_av).map(|(a, r)| (a.conj() * r).re).sum();
        let trace: f32 = (0..mics).map(|m| csd.get(bin, m, m).re).sum();
        let inv_trace = if trace > f32::MIN_POSITIVE { 1.0 / trace } else { 0.0 };
        Self { r_av, rvv, inv_trace }
    }
}

/// C = w_h^H R w_q of the [`weights`] pair, from the per-bin terms (the closed form of the
/// module comment divided by det^2, or R_uv / M^2 for delay-and-sum).
pub(crate) fn cross_phase_form<const B: usize>(
    form: BeamForm,
    csd: &CsdMatrix<B>,
    bin: usize,
    a_u: &[Complex32],
    a_v: &[Complex32],
    prop: &PropellerTerms,
    loading: f32,
) -> Complex32 {
    let ruv: Complex32 = a_u.iter().zip(&prop.r_av).map(|(a, r)| a.conj() * r).sum();
    match form {
        BeamForm::DelayAndSum => ruv / (a_u.len() * a_u.len()) as f32,
        BeamForm::NullSteering => {
            let ruu = csd.hermitian_form(bin, a_u);
            let g: Complex32 = a_u.iter().zip(a_v).map(|(u, v)| u.conj() * v).sum();
            let big = a_u.len() as f32 + loading;
            let det = big * big - g.norm_sqr();
            let c = ruv * (big * big) - g * (big * (ruu + prop.rvv)) + g * g * ruv.conj();
            if det > f32::MIN_POSITIVE {
                c / (det * det)
            } else {
                Complex32::new(0.0, 0.0)
            }
        }
    }
}

/// What the ambient null needs about the ambient direction x at one bin, once per frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AmbientTerms {
    /// Steering vector a_x.
    pub a_x: [Complex32; MAX_MICS],
    /// R a_x.
    pub r_ax: [Complex32; MAX_MICS],
    /// a_v^H R a_x and a_x^H R a_x.
    pub s_vx: Complex32,
    pub s_xx: f32,
    /// a_v^H a_x.
    pub g_vx: Complex32,
}

impl AmbientTerms {
    pub(crate) fn new<const B: usize>(
        csd: &CsdMatrix<B>,
        bin: usize,
        a_v: &[Complex32],
        a_x: &[Complex32],
    ) -> Self {
        let mics = csd.mics();
        let mut ax = [Complex32::new(0.0, 0.0); MAX_MICS];
        ax[..mics].copy_from_slice(&a_x[..mics]);
        let mut r_ax = [Complex32::new(0.0, 0.0); MAX_MICS];
        csd.times(bin, a_x, &mut r_ax[..mics]);
        let s_vx = inner(a_v, &r_ax[..mics]);
        let s_xx = inner(a_x, &r_ax[..mics]).re;
        Self { a_x: ax, r_ax, s_vx, s_xx, g_vx: inner(a_v, a_x) }
    }
}

/// a^H b.
#[inline]
fn inner(a: &[Complex32], b: &[Complex32]) -> Complex32 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// C = h^H R q for the pair that also nulls the ambient direction
/// x: with A = [a_u, a_v, a_x] and G = A^H A + loading I, h = A G^-1 e_u (unit response at u,
/// nulls at v and x) and q = A G^-1 e_v; C = c_h^H (A^H R A) c_q with c = columns of adj(G)
/// (G is Hermitian positive definite, so adj(G) = det(G) G^-1 with det > 0), divided by det^2.
#[inline]
pub(crate) fn cross_with_null<const B: usize>(
    csd: &CsdMatrix<B>,
    bin: usize,
    a_u: &[Complex32],
    a_v: &[Complex32],
    prop: &PropellerTerms,
    amb: &AmbientTerms,
    loading: f32,
) -> Complex32 {
    let mics = a_u.len();
    let mut r_au = [Complex32::new(0.0, 0.0); MAX_MICS];
    csd.times(bin, a_u, &mut r_au[..mics]);
    let a_x = &amb.a_x[..mics];
    // S = A^H R A (Hermitian), indices 0 = u, 1 = v, 2 = x.
    let s_uu = Complex32::new(inner(a_u, &r_au[..mics]).re, 0.0);
    let s_uv = inner(a_u, &prop.r_av[..mics]);
    let s_ux = inner(a_u, &amb.r_ax[..mics]);
    let s = [
        [s_uu, s_uv, s_ux],
        [s_uv.conj(), Complex32::new(prop.rvv, 0.0), amb.s_vx],
        [s_ux.conj(), amb.s_vx.conj(), Complex32::new(amb.s_xx, 0.0)],
    ];
    let big = Complex32::new(mics as f32 + loading, 0.0);
    let g_uv = inner(a_u, a_v);
    let g_ux = inner(a_u, a_x);
    let g = [[big, g_uv, g_ux], [g_uv.conj(), big, amb.g_vx], [g_ux.conj(), amb.g_vx.conj(), big]];
    // Columns 0 and 1 of adj(G): adj[i][j] = cofactor C_ji.
    let cof = |r: usize, c: usize| -> Complex32 {
        let rows: [usize; 2] = match r {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        };
        let cols: [usize; 2] = match c {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        };
        let minor =
            g[rows[0]][cols[0]] * g[rows[1]][cols[1]] - g[rows[0]][cols[1]] * g[rows[1]][cols[0]];
        if (r + c) % 2 == 0 {
            minor
        } else {
            -minor
        }
    };
    // det G = sum_j G_0j C_0j, real and > 0 (loaded Gram matrix).
    let det = (0..3).map(|j| g[0][j] * cof(0, j)).sum::<Complex32>().re;
    if det.is_nan() || det <= f32::MIN_POSITIVE {
        return Complex32::new(0.0, 0.0);
    }
    let c_h: [Complex32; 3] = core::array::from_fn(|i| cof(0, i));
    let c_q: [Complex32; 3] = core::array::from_fn(|i| cof(1, i));
    let mut sum = Complex32::new(0.0, 0.0);
    for i in 0..3 {
        let mut sq = Complex32::new(0.0, 0.0);
        for j in 0..3 {
            sq += s[i][j] * c_q[j];
        }
        sum += c_h[i].conj() * sq;
    }
    sum / (det * det)
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use crate::geometry::Geometry;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::vec::Vec;

    const SEED: u64 = 1616;

    fn random(rng: &mut ChaCha8Rng) -> Complex32 {
        Complex32::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0))
    }

    /// Naive DFT bin k of a real sequence.
    fn dft(x: &[f32], k: usize) -> Complex32 {
        let n = x.len() as f64;
        x.iter()
            .enumerate()
            .map(|(t, &v)| {
                let ph = -core::f64::consts::TAU * (k * t) as f64 / n;
                Complex32::new((v as f64 * ph.cos()) as f32, (v as f64 * ph.sin()) as f32)
            })
            .sum()
    }

    #[test]
    fn delay_and_sum_equals_the_time_domain_sum_of_shifted_channels() {
        // fs 1 kHz, leads of whole samples: mic m at r_m with r_m . u / c = n_m / fs.
        let (fs, n) = (1000.0f32, 128usize);
        let mut g = ArrayGeometry::from(&Geometry::paper_vehicle());
        let c = g.sound_speed_m_s;
        let u = [0.6f32, 0.8, 0.0];
        let shifts = [3i32, -1, 0, -2];
        g.mics.clear();
        for &s in &shifts {
            // Along u (r . u = s c / fs), then the centroid moves: recentre below.
            g.mics.push([0.6 * s as f32 * c / fs, 0.8 * s as f32 * c / fs, 0.0]).expect("4 <= 8");
        }
        let leads = plane_leads_s(&g, u);
        let mean_shift = shifts.iter().sum::<i32>() as f32 / 4.0;
        for (m, s) in shifts.iter().enumerate() {
            assert!((leads[m] * fs - (*s as f32 - mean_shift)).abs() < 1e-3);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(SEED);
        let x: Vec<Vec<f32>> =
            (0..4).map(|_| (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()).collect();
        // y[t] = (1/M) sum_m x_m[t - s_m] (circular), aligned to the centroid by the mean shift
        // (mean_shift = -0, so the leads are the whole shifts).
        assert_eq!(mean_shift, 0.0);
        let y: Vec<f32> = (0..n)
            .map(|t| {
                (0..4)
                    .map(|m| x[m][(t as i32 - shifts[m]).rem_euclid(n as i32) as usize])
                    .sum::<f32>()
                    / 4.0
            })
            .collect();
        for k in [1usize, 5, 17, 40, 63] {
            let omega = core::f64::consts::TAU * k as f64 * f64::from(fs) / n as f64;
            let mut a = [Complex32::new(0.0, 0.0); 4];
            steering(&leads[..4], omega, &mut a);
            let (h, _) = weights(BeamForm::DelayAndSum, &a, &a, 0.0);
            let beam: Complex32 = (0..4).map(|m| h[m].conj() * dft(&x[m], k)).sum();
            let want = dft(&y, k);
            assert!((beam - want).norm() < 1e-3 * want.norm().max(1.0), "seed {SEED} bin {k}");
        }
    }

    #[test]
    fn null_steering_has_unit_response_and_a_null_and_the_closed_form_matches() {
        let mut rng = ChaCha8Rng::seed_from_u64(SEED);
        for mics in [2usize, 3, 4, 8] {
            let mut csd = CsdMatrix::<1>::new(mics, 1, 0.05);
            for _ in 0..12 {
                let frame: Vec<[Complex32; 1]> = (0..mics).map(|_| [random(&mut rng)]).collect();
                csd.accumulate(&frame);
            }
            for _ in 0..50 {
                let a_u: Vec<Complex32> =
                    (0..mics).map(|_| crate::phasor::cis(rng.gen_range(-3.0..3.0))).collect();
                let a_v: Vec<Complex32> =
                    (0..mics).map(|_| crate::phasor::cis(rng.gen_range(-3.0..3.0))).collect();
                let (h, q) = weights(BeamForm::NullSteering, &a_u, &a_v, 0.0);
                let resp = |w: &[Complex32], a: &[Complex32]| -> Complex32 {
                    w.iter().zip(a).map(|(w, a)| w.conj() * a).sum()
                };
                if (mics as f32 * mics as f32 - resp(&a_u, &a_v).norm_sqr()).abs() > 0.5 {
                    assert!((resp(&h[..mics], &a_u) - 1.0).norm() < 1e-3);
                    assert!(resp(&h[..mics], &a_v).norm() < 1e-3);
                    assert!((resp(&q[..mics], &a_v) - 1.0).norm() < 1e-3);
                    assert!(resp(&q[..mics], &a_u).norm() < 1e-3);
                }
                for form in [BeamForm::DelayAndSum, BeamForm::NullSteering] {
                    let loading = 0.3;
                    let (h, q) = weights(form, &a_u, &a_v, loading);
                    let general = csd.quadratic(0, &h[..mics], &q[..mics]);
                    let prop = PropellerTerms::new(&csd, 0, &a_v);
                    let closed = cross_phase_form(form, &csd, 0, &a_u, &a_v, &prop, loading);
                    // The same value.
                    assert!(
                        (closed - general).norm() < 1e-3 * general.norm().max(1e-3),
                        "{form:?} M {mics}: {closed} vs {general}"
                    );
                }
            }
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)] // Gauss-Jordan on an augmented matrix, by index
    fn the_ambient_null_pair_has_its_constraints_and_matches_explicit_weights() {
        let mut rng = ChaCha8Rng::seed_from_u64(SEED + 1);
        for mics in [3usize, 4, 8] {
            let mut csd = CsdMatrix::<1>::new(mics, 1, 0.05);
            for _ in 0..16 {
                let frame: Vec<[Complex32; 1]> = (0..mics).map(|_| [random(&mut rng)]).collect();
                csd.accumulate(&frame);
            }
            for _ in 0..30 {
                let mut steer = || -> Vec<Complex32> {
                    (0..mics).map(|_| crate::phasor::cis(rng.gen_range(-3.0..3.0))).collect()
                };
                let (a_u, a_v, a_x) = (steer(), steer(), steer());
                let prop = PropellerTerms::new(&csd, 0, &a_v);
                let amb = AmbientTerms::new(&csd, 0, &a_v, &a_x);
                // Explicit: G = A^H A (+ loading), h = A G^-1 e_u, q = A G^-1 e_v, by Gaussian
                // elimination in f64 on [G | e_u e_v].
                let loading = 0.0f32;
                let cols = [&a_u, &a_v, &a_x];
                let mut m = [[num_complex::Complex64::new(0.0, 0.0); 5]; 3];
                for i in 0..3 {
                    for j in 0..3 {
                        let g: Complex32 =
                            cols[i].iter().zip(cols[j].iter()).map(|(a, b)| a.conj() * b).sum();
                        m[i][j] = num_complex::Complex64::new(f64::from(g.re), f64::from(g.im));
                    }
                    m[i][i] += f64::from(loading);
                }
                m[0][3] = num_complex::Complex64::new(1.0, 0.0);
                m[1][4] = num_complex::Complex64::new(1.0, 0.0);
                for p in 0..3 {
                    let piv = m[p][p];
                    for c in 0..5 {
                        m[p][c] /= piv;
                    }
                    for r in 0..3 {
                        if r != p {
                            let f = m[r][p];
                            for c in 0..5 {
                                let v = m[p][c];
                                m[r][c] -= f * v;
                            }
                        }
                    }
                }
                let combine = |k: usize| -> Vec<Complex32> {
                    (0..mics)
                        .map(|mi| {
                            let mut v = num_complex::Complex64::new(0.0, 0.0);
                            for (i, col) in cols.iter().enumerate() {
                                let a = col[mi];
                                v += num_complex::Complex64::new(f64::from(a.re), f64::from(a.im))
                                    * m[i][k];
                            }
                            Complex32::new(v.re as f32, v.im as f32)
                        })
                        .collect()
                };
                let (h, q) = (combine(3), combine(4));
                let resp = |w: &[Complex32], a: &[Complex32]| -> Complex32 {
                    w.iter().zip(a).map(|(w, a)| w.conj() * a).sum()
                };
                // Skip nearly dependent draws (the explicit inverse is then meaningless in f32).
                if h.iter().chain(&q).any(|v| v.norm() > 5.0) {
                    continue;
                }
                assert!((resp(&h, &a_u) - 1.0).norm() < 1e-3 && resp(&h, &a_v).norm() < 1e-3);
                assert!(resp(&h, &a_x).norm() < 1e-3 && resp(&q, &a_x).norm() < 1e-3);
                assert!((resp(&q, &a_v) - 1.0).norm() < 1e-3 && resp(&q, &a_u).norm() < 1e-3);
                let general = csd.quadratic(0, &h, &q);
                let closed = cross_with_null(&csd, 0, &a_u, &a_v, &prop, &amb, loading);
                assert!(
                    (closed - general).norm() < 2e-3 * general.norm().max(1e-3),
                    "seed {} M {mics}: {closed} vs {general}",
                    SEED + 1
                );
            }
        }
    }
}
