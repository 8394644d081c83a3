//! microfft backend (no_std, no tables of our own): microfft's in-place real FFT forward, and the
//! inverse real FFT built from its N/2-point complex inverse with the standard even/odd packing.

use microfft::Complex32;

use super::Fft;
use crate::config::ConfigError;
use crate::phasor::Phasor;

/// The microfft backend. Holds nothing but the length: microfft's twiddles are static tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MicroFft {
    len: usize,
}

macro_rules! by_len {
    ($len:expr, $buf:expr, $( $n:literal => $f:path ),+ ) => {
        match $len {
            $( $n => {
                if let Ok(array) = <&mut [_; $n]>::try_from($buf) {
                    let _ = $f(array);
                }
            } )+
            _ => {}
        }
    };
}

impl Fft for MicroFft {
    fn new(len: usize) -> Result<Self, ConfigError> {
        match len {
            512 | 1024 | 2048 | 4096 => Ok(Self { len }),
            _ => Err(ConfigError::FftLen { got: len }),
        }
    }

    fn frame_len(&self) -> usize {
        self.len
    }

    fn forward(&mut self, buf: &mut [f32]) {
        // microfft's output is already the packed layout: it views the buffer as N/2 complex values
        // and stores the Nyquist value in the imaginary part of the DC bin.
        use microfft::real::*;
        by_len!(self.len, buf,
            512 => rfft_512, 1024 => rfft_1024, 2048 => rfft_2048, 4096 => rfft_4096);
    }

    fn inverse(&mut self, buf: &mut [f32]) {
        if buf.len() != self.len {
            return;
        }
        let n = self.len;
        let half = n / 2;
        let spectrum: &mut [Complex32] = bytemuck::cast_slice_mut(buf);
        pack_for_half_length_inverse(spectrum, n);
        use microfft::inverse::*;
        by_len!(half, spectrum,
            256 => ifft_256, 512 => ifft_512, 1024 => ifft_1024, 2048 => ifft_2048);
        // z[m] = x[2m] + j x[2m + 1]: the buffer now holds x in order.
    }
}

/// Turns the packed spectrum X of a real length-`n` signal x into Z = E + jO, whose `n/2`-point
/// inverse DFT is z[m] = x[2m] + j x[2m+1]. E and O are the half-length spectra of the even and
/// odd samples: E[k] = (X[k] + X*[n/2-k]) / 2, O[k] = (X[k] - X*[n/2-k]) / 2 * e^{+j 2 pi k / n}.
fn pack_for_half_length_inverse(spectrum: &mut [Complex32], n: usize) {
    let half = n / 2;
    let dc = spectrum[0].re;
    let nyquist = spectrum[0].im;
    spectrum[0] = Complex32::new(0.5 * (dc + nyquist), 0.5 * (dc - nyquist));
    let mut twiddle = Phasor::new(0.0, core::f64::consts::TAU / n as f64);
    let _ = twiddle.next_value(); // k = 0 done above
    for k in 1..=half / 2 {
        let m = half - k;
        let tk = twiddle.next_value();
        // e^{j 2 pi m / n} = e^{j pi} e^{-j 2 pi k / n} = -conj(tk)
        let tm = -tk.conj();
        let xk = spectrum[k];
        let xm = spectrum[m];
        let even_k = (xk + xm.conj()) * 0.5;
        let odd_k = (xk - xm.conj()) * 0.5 * tk;
        let even_m = (xm + xk.conj()) * 0.5;
        let odd_m = (xm - xk.conj()) * 0.5 * tm;
        let j = Complex32::new(0.0, 1.0);
        spectrum[k] = even_k + j * odd_k;
        spectrum[m] = even_m + j * odd_m;
    }
}
