//! The beam cross-spectrum of one bin, C = h^T R conj(q), normalised by the weighting: the general
//! form for any pair of beams h (looks at the wall) and q (looks at the propellers), and the
//! closed form the estimator runs for the default differential beams.
//!
//! Differential beams (`Steering::Differential`) are h = c (a2(v), -a1(v)) and q = -c (a2(u),
//! -a1(u)) with a_m(dir) the steering phasors of the wall direction u and propeller direction v
//! and c = conj(g) / (|g|^2 + eps^2), g = a2(v) a1(u) - a1(v) a2(u). Multiplied out,
//!
//!   C  = |c|^2 (-P S11 - Q S22 + U S12 + V conj(S12)),
//!   Pw = |c|^2 (S11 + S22 - 2 Re(Wv S12)),   Pq = |c|^2 (S11 + S22 - 2 Re(Wu S12)),
//!
//! with the unit phasors P = a2(v) conj(a2(u)), Q = a1(v) conj(a1(u)), U = P Wu, V = Q conj(Wu),
//! Wv = a2(v) conj(a1(v)), Wu = a2(u) conj(a1(u)), and |g|^2 = 2 - 2 Re(Wv conj(Wu)). |c|^2
//! cancels in the SCOT and PHAT weightings: the compensation only matters for `Trace`. Four
//! phasor steps and a handful of products per bin instead of the general form's ~25 complex
//! products and a division (weigh_beam was a third of `propsonar estimate`).

use num_complex::Complex32;

use crate::config::Weighting;

/// The averaged 2x2 cross-spectral density of one bin: S11, S22 (real) and S12 = E[X1 conj(X2)].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BinCsd {
    pub s11: f32,
    pub s22: f32,
    pub s12: Complex32,
}

/// The weighted beam cross-spectrum for beams `h` and `q` (the reference implementation: any
/// steering). `None` where the weighting's denominator vanishes.
#[inline]
pub(crate) fn general(
    h: [Complex32; 2],
    q: [Complex32; 2],
    r: BinCsd,
    weighting: Weighting,
) -> Option<Complex32> {
    let [h1, h2] = h;
    let [q1, q2] = q;
    let BinCsd { s11, s22, s12 } = r;
    let c = h1 * q1.conj() * s11
        + h2 * q2.conj() * s22
        + h1 * q2.conj() * s12
        + h2 * q1.conj() * s12.conj();
    let den = match weighting {
        Weighting::Trace => s11 + s22,
        Weighting::Phat => libm::sqrtf(c.norm_sqr()),
        Weighting::Scot => {
            let pw = h1.norm_sqr() * s11 + h2.norm_sqr() * s22 + 2.0 * (h1 * h2.conj() * s12).re;
            let pp = q1.norm_sqr() * s11 + q2.norm_sqr() * s22 + 2.0 * (q1 * q2.conj() * s12).re;
            libm::sqrtf((pw * pp).max(0.0))
        }
    };
    (den > f32::MIN_POSITIVE).then(|| c / den)
}

/// The unit phasors of one bin the differential closed form needs (see the module comment).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct DifferentialPhasors {
    /// a2(v) conj(a2(u))
    pub p: Complex32,
    /// a1(v) conj(a1(u))
    pub q: Complex32,
    /// a2(v) conj(a1(v))
    pub wv: Complex32,
    /// a2(u) conj(a1(u))
    pub wu: Complex32,
}

/// The weighted differential-beam cross-spectrum in closed form (`eps2` = the compensation's
/// regularisation eps^2). Equal to [`general`] with the differential h and q. Inlined into the
/// per-bin loop (a call per bin was a tenth of `propsonar estimate`).
#[inline(always)]
pub(crate) fn differential(
    ph: DifferentialPhasors,
    r: BinCsd,
    weighting: Weighting,
    eps2: f32,
) -> Option<Complex32> {
    let BinCsd { s11, s22, s12 } = r;
    let u = ph.p * ph.wu;
    let v = ph.q * ph.wu.conj();
    // C / |c|^2
    let c = -(ph.p * s11) - ph.q * s22 + u * s12 + v * s12.conj();
    match weighting {
        Weighting::Scot => {
            let trace = s11 + s22;
            let pw = trace - 2.0 * (ph.wv * s12).re;
            let pp = trace - 2.0 * (ph.wu * s12).re;
            let den = libm::sqrtf((pw * pp).max(0.0));
            (den > f32::MIN_POSITIVE).then(|| c / den)
        }
        Weighting::Phat => {
            let den = libm::sqrtf(c.norm_sqr());
            (den > f32::MIN_POSITIVE).then(|| c / den)
        }
        Weighting::Trace => {
            let g2 = (2.0 - 2.0 * (ph.wv * ph.wu.conj()).re).max(0.0);
            let c_gain = g2 / ((g2 + eps2) * (g2 + eps2));
            let den = s11 + s22;
            (den > f32::MIN_POSITIVE).then(|| c * (c_gain / den))
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;

    /// A small deterministic generator (no dependency): uniform in [-1, 1).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f32 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
    }

    fn cis(phase: f32) -> Complex32 {
        Complex32::new(libm::cosf(phase), libm::sinf(phase))
    }

    /// The differential beams exactly as the general form takes them.
    fn differential_beams(
        a_u: [Complex32; 2],
        a_v: [Complex32; 2],
        eps2: f32,
    ) -> ([Complex32; 2], [Complex32; 2]) {
        let g_wall = a_v[1] * a_u[0] - a_v[0] * a_u[1];
        let c_wall = g_wall.conj() / (g_wall.norm_sqr() + eps2);
        let g_prop = -g_wall;
        let c_prop = g_prop.conj() / (g_prop.norm_sqr() + eps2);
        ([a_v[1] * c_wall, -a_v[0] * c_wall], [a_u[1] * c_prop, -a_u[0] * c_prop])
    }

    #[test]
    fn closed_form_equals_the_general_form_for_every_weighting() {
        let mut rng = Lcg(7);
        let mut worst = 0.0f32;
        for _ in 0..2000 {
            // Steering phases of up to a few radians (15 mm at up to 10 kHz is ~2.7 rad).
            let a_u = [cis(3.0 * rng.next()), cis(3.0 * rng.next())];
            let a_v = [cis(3.0 * rng.next()), cis(3.0 * rng.next())];
            // A valid (positive semi-definite) CSD: |S12|^2 <= S11 S22.
            let (s11, s22) = (0.01 + rng.next().abs(), 0.01 + rng.next().abs());
            let rho = 0.99 * rng.next().abs();
            let s12 = cis(3.0 * rng.next()) * (rho * libm::sqrtf(s11 * s22));
            let r = BinCsd { s11, s22, s12 };
            let eps2 = 0.05 * rng.next().abs();
            let ph = DifferentialPhasors {
                p: a_v[1] * a_u[1].conj(),
                q: a_v[0] * a_u[0].conj(),
                wv: a_v[1] * a_v[0].conj(),
                wu: a_u[1] * a_u[0].conj(),
            };
            let (h, q) = differential_beams(a_u, a_v, eps2);
            for weighting in [Weighting::Scot, Weighting::Phat, Weighting::Trace] {
                let want = general(h, q, r, weighting);
                let got = differential(ph, r, weighting, eps2);
                match (want, got) {
                    (Some(w), Some(g)) => {
                        let err = (w - g).norm() / w.norm().max(1e-3);
                        worst = worst.max(err);
                        assert!(err < 2e-3, "{weighting:?}: general {w} vs closed form {g}");
                    }
                    (None, None) => {}
                    (w, g) => panic!("{weighting:?}: general {w:?} vs closed form {g:?}"),
                }
            }
        }
        assert!(worst > 0.0, "the comparison compared something");
    }
}
