//! The FFT behind a small trait so the estimator runs on microfft (always there, no_std) or on
//! rustfft/realfft (feature `std`). One format for both: in-place real transforms of a power-of-two
//! length with the spectrum "packed" (CMSIS `arm_rfft_fast_f32` layout).

mod micro;
#[cfg(feature = "std")]
mod rust;

pub use micro::MicroFft;
#[cfg(feature = "std")]
pub use rust::RustFft;

use crate::config::ConfigError;

/// A real FFT of one fixed length `N`.
///
/// Packed spectrum layout (`N` floats): `buf[0]` = DC (real), `buf[1]` = Nyquist (real),
/// `buf[2k]`, `buf[2k + 1]` = real and imaginary part of bin `k` for `0 < k < N / 2`.
pub trait Fft: Sized {
    /// Plans a transform of `len` samples (a power of two in 512..=4096).
    fn new(len: usize) -> Result<Self, ConfigError>;
    /// The planned length `N`.
    fn frame_len(&self) -> usize;
    /// Unscaled forward transform in place: `N` real samples in, packed spectrum out.
    /// `buf.len()` must equal `len()`; the estimator guarantees it.
    fn forward(&mut self, buf: &mut [f32]);
    /// Inverse of `forward` (scaled by 1/N): packed spectrum in, `N` real samples out.
    fn inverse(&mut self, buf: &mut [f32]);
}
