//! Both FFT backends against a naive O(n^2) DFT: forward, inverse and round trip at every
//! supported length, fixed seed; unsupported lengths are refused.

use crate::common::naive::{dft_real, idft_hermitian, pack, unpack};
use crate::common::SEED;
use propsonar_dsp::{ConfigError, Fft, MicroFft, RustFft};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::num_complex::Complex64;

const LENGTHS: [usize; 4] = [512, 1024, 2048, 4096];
/// f32 FFT error is ~1e-7 x log2(n) of the spectrum's largest value; the bound leaves margin.
const REL_TOLERANCE: f64 = 1e-5;

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, f64::max)
}

fn check_forward<F: Fft>(name: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    for n in LENGTHS {
        let x: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let reference = dft_real(&x.iter().map(|&v| f64::from(v)).collect::<Vec<_>>());
        let mut buf = x.clone();
        let mut fft = F::new(n).expect("supported length");
        assert_eq!(fft.frame_len(), n);
        fft.forward(&mut buf);
        let got = unpack(&buf);
        let scale = max_abs(reference.iter().map(|c| c.norm()));
        let err = max_abs(got.iter().zip(&reference).map(|(a, b)| (a - b).norm()));
        assert!(err <= REL_TOLERANCE * scale, "{name} forward n={n}: error {err} (seed {SEED:#x})");
    }
}

fn check_inverse<F: Fft>(name: &str) {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED + 1);
    for n in LENGTHS {
        let mut bins: Vec<Complex64> = (0..=n / 2)
            .map(|_| Complex64::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)))
            .collect();
        bins[0].im = 0.0;
        bins[n / 2].im = 0.0;
        let reference = idft_hermitian(&bins, n, 0..n);
        let mut buf = pack(&bins, n);
        let mut fft = F::new(n).expect("supported length");
        fft.inverse(&mut buf);
        let scale = max_abs(reference.iter().map(|v| v.abs()));
        let err = max_abs(buf.iter().zip(&reference).map(|(&a, b)| (f64::from(a) - b).abs()));
        assert!(err <= REL_TOLERANCE * scale, "{name} inverse n={n}: error {err} (seed {SEED:#x})");

        // round trip
        let x: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut buf = x.clone();
        fft.forward(&mut buf);
        fft.inverse(&mut buf);
        let err = max_abs(buf.iter().zip(&x).map(|(a, b)| f64::from(a - b).abs()));
        assert!(err <= 1e-5, "{name} round trip n={n}: error {err} (seed {SEED:#x})");
    }
}

#[test]
fn microfft_forward_matches_naive_dft() {
    check_forward::<MicroFft>("microfft");
}

#[test]
fn rustfft_forward_matches_naive_dft() {
    check_forward::<RustFft>("rustfft");
}

#[test]
fn microfft_inverse_matches_naive_idft() {
    check_inverse::<MicroFft>("microfft");
}

#[test]
fn rustfft_inverse_matches_naive_idft() {
    check_inverse::<RustFft>("rustfft");
}

#[test]
fn unsupported_lengths_are_refused() {
    for n in [0, 256, 1000, 8192] {
        assert_eq!(MicroFft::new(n).err(), Some(ConfigError::FftLen { got: n }));
        assert!(matches!(RustFft::new(n), Err(ConfigError::FftLen { got }) if got == n));
    }
}
