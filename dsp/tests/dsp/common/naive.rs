//! Naive O(n^2) DFTs in f64, the yardstick for both FFT backends (as RustFFT's own tests do).

use rustfft::num_complex::Complex64;

/// X[k] = sum x[t] e^{-j 2 pi k t / n}, k = 0..=n/2.
pub fn dft_real(x: &[f64]) -> Vec<Complex64> {
    let n = x.len();
    let table = unit_circle(n);
    (0..=n / 2)
        .map(|k| {
            x.iter()
                .enumerate()
                .fold(Complex64::default(), |acc, (t, &v)| acc + table[(k * t) % n].conj() * v)
        })
        .collect()
}

/// e^{+j 2 pi m / n} for m = 0..n (exact f64 per entry, so no accumulated error).
fn unit_circle(n: usize) -> Vec<Complex64> {
    (0..n)
        .map(|m| Complex64::from_polar(1.0, std::f64::consts::TAU * m as f64 / n as f64))
        .collect()
}

/// x[t] = 1/n sum_k X[k] e^{+j 2 pi k t / n} for the Hermitian extension of X[0..=n/2],
/// evaluated at t in `lags`.
pub fn idft_hermitian(x: &[Complex64], n: usize, lags: std::ops::Range<usize>) -> Vec<f64> {
    let table = unit_circle(n);
    lags.map(|t| {
        let mut sum = x[0].re + x[n / 2].re * if t % 2 == 0 { 1.0 } else { -1.0 };
        for (k, v) in x.iter().enumerate().take(n / 2).skip(1) {
            sum += 2.0 * (v * table[(k * t) % n]).re;
        }
        sum / n as f64
    })
    .collect()
}

/// Unpacks the `Fft` trait's packed layout into bins 0..=n/2.
pub fn unpack(buf: &[f32]) -> Vec<Complex64> {
    let n = buf.len();
    let mut out = vec![Complex64::default(); n / 2 + 1];
    out[0] = Complex64::new(f64::from(buf[0]), 0.0);
    out[n / 2] = Complex64::new(f64::from(buf[1]), 0.0);
    for k in 1..n / 2 {
        out[k] = Complex64::new(f64::from(buf[2 * k]), f64::from(buf[2 * k + 1]));
    }
    out
}

/// Packs bins 0..=n/2 into the `Fft` trait's layout (DC and Nyquist imaginary parts dropped).
pub fn pack(bins: &[Complex64], n: usize) -> Vec<f32> {
    let mut buf = vec![0.0f32; n];
    buf[0] = bins[0].re as f32;
    buf[1] = bins[n / 2].re as f32;
    for k in 1..n / 2 {
        buf[2 * k] = bins[k].re as f32;
        buf[2 * k + 1] = bins[k].im as f32;
    }
    buf
}
