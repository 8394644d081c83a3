//! Unit phasors e^{j(start + k step)} for k = 0, 1, ... by complex rotation, re-anchored from an
//! exact f64 sin/cos every few steps so the error stays at f32 rounding. Used for the
//! FFT twiddles, steering vectors and band-limited peak evaluation (no tables in the state).

use num_complex::Complex32;

/// Steps between exact re-anchors: the rotation error grows ~ steps x 1e-7, so 32 keeps it < 1e-5.
const REANCHOR_STEPS: u32 = 32;

/// Iterator-like generator of e^{j(start + k step)}.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Phasor {
    start_rad: f64,
    step_rad: f64,
    k: u32,
    current: Complex32,
    rotation: Complex32,
}

impl Phasor {
    pub(crate) fn new(start_rad: f64, step_rad: f64) -> Self {
        Self { start_rad, step_rad, k: 0, current: cis(start_rad), rotation: cis(step_rad) }
    }

    /// The phasor for the current k; then advances k.
    #[inline]
    pub(crate) fn next_value(&mut self) -> Complex32 {
        let out = self.current;
        self.k += 1;
        if self.k % REANCHOR_STEPS == 0 {
            self.current = cis(self.start_rad + self.step_rad * f64::from(self.k));
        } else {
            self.current *= self.rotation;
        }
        out
    }
}

/// e^{j phase}, evaluated in f64 (phase may be thousands of radians).
pub(crate) fn cis(phase_rad: f64) -> Complex32 {
    let (s, c) = libm::sincos(phase_rad);
    Complex32::new(c as f32, s as f32)
}
