//! Ambient rejection: a sound whose direct path is not from the propellers (a fan, a voice across
//! the room) also reaches the wall, and its echo against its own direct sound is a cross term at
//! a lag of its own, from its own echo direction, which a line array takes for the propellers'
//! echo (docs/results/eval-findings.md). The array measures the ambient's direction (the look
//! direction outside the fan and away from the propellers whose propeller-nulling beam holds the
//! most band power) and both beams of the pair then null it, so that cross term, and with it the
//! ambient's echo at the delay its direction predicts, is masked.

use num_complex::Complex32;

use super::csd::CsdMatrix;
use super::geometry::{direction_from_angles, dot, normalise, sub, ArrayGeometry, MAX_MICS};
use super::steering::{self, PropellerTerms};
use crate::fft::Fft;

/// Candidate ambient directions: every 10 deg around the horizon (elevation 0).
pub const CANDIDATES: usize = 36;
/// Every this many band bins enter the ambient power (a direction over 10 deg candidates needs
/// far fewer than the band's ~450; the pair series then repeat every N / 4 lags, far beyond
/// the few lags read).
const BIN_STRIDE: usize = 4;

/// The measured ambient direction (unit vector) and its share of the band's power: the candidate
/// azimuth outside the fan (|azimuth| > `fan_half_rad`) and more than `exclude_rad` from every
/// propeller whose beam (unit response there, null at the propellers' look direction `a_v`)
/// holds the most power, each bin weighted by `weight` (1 / trace R, so no band dominates, times
/// the beam's scale). None when the geometry leaves no candidate.
///
/// The beam is h = s P a_x with P = I - a_v a_v^H / M' (M' = M + loading; steering::weights's
/// null-steering h, with its per-bin scale s = M'/det taken at one reference direction, folded
/// into `weight`), so its power a_x^H (P R P) a_x is a sum over mic pairs of
/// Re(Q_mn e^{j w (lead_n - lead_m)}), Q = P R P: one inverse FFT per pair of the weighted Q_mn
/// (into `buf`), read at each candidate's pair lag, instead of a beam over every bin per
/// candidate.
#[allow(clippy::too_many_arguments)]
pub(crate) fn strongest_other<F: Fft, const B: usize>(
    geometry: &ArrayGeometry,
    csd: &CsdMatrix<B>,
    a_v: &[[Complex32; MAX_MICS]],
    prop: &[PropellerTerms],
    weight: &[f32],
    k_lo: usize,
    sample_rate_hz: f32,
    loading: f32,
    fan_half_rad: f32,
    exclude_rad: f32,
    fft: &mut F,
    buf: &mut [f32],
) -> Option<([f32; 3], f32)> {
    let mics = geometry.mics.len();
    let n = buf.len();
    let centre = geometry.centre();
    let cos_exclude = libm::cosf(exclude_rad);
    let big = mics as f32 + loading;
    let mut power = [0.0f32; CANDIDATES];
    let mut leads = [[0.0f32; MAX_MICS]; CANDIDATES];
    let mut valid = [false; CANDIDATES];
    for c in 0..CANDIDATES {
        let az = -core::f32::consts::PI + c as f32 * core::f32::consts::TAU / CANDIDATES as f32;
        let x = direction_from_angles(az, 0.0);
        let near_prop =
            geometry.propellers.iter().any(|p| dot(normalise(sub(*p, centre)), x) > cos_exclude);
        valid[c] = libm::fabsf(az) > fan_half_rad && !near_prop;
        leads[c] = steering::plane_leads_s(geometry, x).map(|l| l * sample_rate_hz);
    }
    if !valid.iter().any(|v| *v) {
        return None;
    }
    let bins = csd.bins().min(a_v.len()).min(prop.len()).min(weight.len());
    // Q_mn = R_mn - (u_m conj(a_n) + a_m conj(u_n)) / M' + rho a_m conj(a_n), u = R a_v,
    // rho = a_v^H R a_v / M'^2.
    let q = |i: usize, m: usize, k: usize| {
        let (a, u) = (&a_v[i], &prop[i].r_av);
        let rho = prop[i].rvv / (big * big);
        csd.get(i, m, k) - (u[m] * a[k].conj() + a[m] * u[k].conj()) / big
            + a[m] * a[k].conj() * rho
    };
    let mut diagonal = 0.0f32;
    for i in (0..bins).step_by(BIN_STRIDE) {
        for m in 0..mics {
            diagonal += weight[i] * q(i, m, m).re;
        }
    }
    // In the inverse FFT's scale (2/N sum_k Re(...)).
    let diagonal = 2.0 * diagonal / n as f32;
    for m in 0..mics {
        for k in m + 1..mics {
            buf.fill(0.0);
            for i in (0..bins).step_by(BIN_STRIDE) {
                let v = q(i, m, k) * weight[i];
                if v.is_finite() {
                    buf[2 * (k_lo + i)] = v.re;
                    buf[2 * (k_lo + i) + 1] = v.im;
                }
            }
            fft.inverse(buf);
            for c in 0..CANDIDATES {
                if valid[c] {
                    power[c] += 2.0 * circular_at(buf, leads[c][k] - leads[c][m]);
                }
            }
        }
    }
    let mut best: Option<usize> = None;
    let mut total = 0.0f32;
    for c in 0..CANDIDATES {
        if valid[c] {
            power[c] += diagonal;
            total += power[c];
            if best.is_none_or(|b| power[c] > power[b]) {
                best = Some(c);
            }
        }
    }
    best.map(|c| {
        let az = -core::f32::consts::PI + c as f32 * core::f32::consts::TAU / CANDIDATES as f32;
        (direction_from_angles(az, 0.0), if total > 0.0 { power[c] / total } else { 0.0 })
    })
}

/// A circular sequence at fractional index `t` (four-point Lagrange).
fn circular_at(buf: &[f32], t: f32) -> f32 {
    let n = buf.len() as isize;
    let i = libm::floorf(t);
    let f = t - i;
    let w = [
        -f * (f - 1.0) * (f - 2.0) / 6.0,
        (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
        -(f + 1.0) * f * (f - 2.0) / 2.0,
        (f + 1.0) * f * (f - 1.0) / 6.0,
    ];
    let i = i as isize;
    (0..4).map(|j| w[j] * buf[(i - 1 + j as isize).rem_euclid(n) as usize]).sum()
}

/// The per-bin scale of the ambient beams' power, (M'/det)^2 of the null-steering beam looking
/// at the reference direction with steering vector `a_ref` (steering::weights).
pub(crate) fn bin_scale(a_ref: &[Complex32], a_v: &[Complex32], loading: f32) -> f32 {
    let big = a_ref.len() as f32 + loading;
    let g: Complex32 = a_ref.iter().zip(a_v).map(|(u, v)| u.conj() * v).sum();
    let det = big * big - g.norm_sqr();
    if det > f32::MIN_POSITIVE {
        let s = big / det;
        s * s
    } else {
        0.0
    }
}
