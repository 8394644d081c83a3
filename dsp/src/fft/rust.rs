//! rustfft/realfft backend (feature `std`): planned real-to-complex and complex-to-real transforms
//! with owned scratch, converted to and from the packed layout of the `Fft` trait.

extern crate std;

use std::sync::Arc;
use std::vec::Vec;

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;

use super::Fft;
use crate::config::ConfigError;

/// The rustfft/realfft backend (host only).
pub struct RustFft {
    len: usize,
    forward: Arc<dyn RealToComplex<f32>>,
    inverse: Arc<dyn ComplexToReal<f32>>,
    spectrum: Vec<Complex<f32>>,
    scratch: Vec<Complex<f32>>,
}

impl core::fmt::Debug for RustFft {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RustFft").field("len", &self.len).finish()
    }
}

impl Fft for RustFft {
    fn new(len: usize) -> Result<Self, ConfigError> {
        if !(512..=4096).contains(&len) || !len.is_power_of_two() {
            return Err(ConfigError::FftLen { got: len });
        }
        let mut planner = RealFftPlanner::<f32>::new();
        let forward = planner.plan_fft_forward(len);
        let inverse = planner.plan_fft_inverse(len);
        let scratch_len = forward.get_scratch_len().max(inverse.get_scratch_len());
        Ok(Self {
            len,
            spectrum: forward.make_output_vec(),
            scratch: std::vec![Complex::default(); scratch_len],
            forward,
            inverse,
        })
    }

    fn frame_len(&self) -> usize {
        self.len
    }

    fn forward(&mut self, buf: &mut [f32]) {
        if buf.len() != self.len {
            return;
        }
        // Lengths match the plan, so realfft cannot fail here.
        let _ = self.forward.process_with_scratch(buf, &mut self.spectrum, &mut self.scratch);
        let half = self.len / 2;
        buf[0] = self.spectrum[0].re;
        buf[1] = self.spectrum[half].re;
        for (pair, s) in buf[2..].chunks_exact_mut(2).zip(&self.spectrum[1..half]) {
            pair[0] = s.re;
            pair[1] = s.im;
        }
    }

    fn inverse(&mut self, buf: &mut [f32]) {
        if buf.len() != self.len {
            return;
        }
        let half = self.len / 2;
        // The 1/N scale is applied to the spectrum instead of the output: N is a power of two,
        // so scaling is exact and commutes with every rounding of the transform (bit-identical
        // to scaling after it), and it rides on this copy instead of another pass.
        let scale = 1.0 / self.len as f32;
        self.spectrum[0] = Complex::new(buf[0] * scale, 0.0);
        self.spectrum[half] = Complex::new(buf[1] * scale, 0.0);
        for (s, pair) in self.spectrum[1..half].iter_mut().zip(buf[2..].chunks_exact(2)) {
            *s = Complex::new(pair[0] * scale, pair[1] * scale);
        }
        let _ = self.inverse.process_with_scratch(&mut self.spectrum, buf, &mut self.scratch);
    }
}
