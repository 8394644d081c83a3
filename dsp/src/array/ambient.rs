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
use super::steering::{self, BeamForm};
use crate::phasor::Phasor;

/// Candidate ambient directions: every 10 deg around the horizon (elevation 0).
pub const CANDIDATES: usize = 36;

/// The measured ambient direction (unit vector) and its share of the band's power: the candidate
/// azimuth outside the fan (|azimuth| > `fan_half_rad`) and more than `exclude_rad` from every
/// propeller, whose beam (unit response there, null at the propellers' look direction `a_v`)
/// holds the most power, each bin weighted by 1 / trace R (so no band dominates). None when the
/// geometry leaves no candidate.
#[allow(clippy::too_many_arguments)]
pub(crate) fn strongest_other<const B: usize>(
    geometry: &ArrayGeometry,
    csd: &CsdMatrix<B>,
    a_v: &[[Complex32; MAX_MICS]],
    k_lo: usize,
    bin_rad_s: f64,
    loading: f32,
    fan_half_rad: f32,
    exclude_rad: f32,
) -> Option<([f32; 3], f32)> {
    let mics = geometry.mics.len();
    let centre = geometry.centre();
    let cos_exclude = libm::cosf(exclude_rad);
    let mut best: Option<([f32; 3], f32)> = None;
    let mut total = 0.0f32;
    for c in 0..CANDIDATES {
        let az = -core::f32::consts::PI + c as f32 * core::f32::consts::TAU / CANDIDATES as f32;
        if libm::fabsf(az) <= fan_half_rad {
            continue;
        }
        let x = direction_from_angles(az, 0.0);
        let near_prop =
            geometry.propellers.iter().any(|p| dot(normalise(sub(*p, centre)), x) > cos_exclude);
        if near_prop {
            continue;
        }
        let leads = steering::plane_leads_s(geometry, x);
        let mut phasors: [Phasor; MAX_MICS] = core::array::from_fn(|m| {
            let step = bin_rad_s * f64::from(leads[m]);
            Phasor::new(step * k_lo as f64, step)
        });
        let mut a_x = [Complex32::new(0.0, 0.0); MAX_MICS];
        let mut power = 0.0f32;
        for (i, av) in a_v.iter().enumerate().take(csd.bins()) {
            for (a, p) in a_x.iter_mut().zip(phasors.iter_mut()).take(mics) {
                *a = p.next_value();
            }
            let (h, _) =
                steering::weights(BeamForm::NullSteering, &a_x[..mics], &av[..mics], loading);
            let trace: f32 = (0..mics).map(|m| csd.get(i, m, m).re).sum();
            if trace > f32::MIN_POSITIVE {
                power += csd.hermitian_form(i, &h[..mics]) / trace;
            }
        }
        total += power;
        if best.is_none_or(|b| power > b.1) {
            best = Some((x, power));
        }
    }
    best.map(|(x, p)| (x, if total > 0.0 { p / total } else { 0.0 }))
}
