//! Windowed-sinc fractional delay: a table of Kaiser-windowed sinc kernels over fractional phases.
//!
//! Every path in a scene is read through the same low-pass (cut-off [`CUTOFF`] of Nyquist), so all
//! paths share one magnitude response whatever their fractional delay.

/// Taps per kernel (even). 32 taps with a Kaiser window of [`KAISER_BETA`] keep the delay error far
/// below a microsecond and the stop band below -70 dB.
pub const TAPS: usize = 32;
/// Fractional phases in the table; the nearest phase is used, so the delay is quantised to
/// 1 / (2 * PHASES) of a sample (11 ns at 44.1 kHz, 4 um of path).
pub const PHASES: usize = 1024;
/// Kaiser window shape parameter (about 80 dB side-lobe attenuation).
pub const KAISER_BETA: f64 = 8.0;
/// Cut-off as a fraction of Nyquist, leaving the window's transition band below Nyquist.
pub const CUTOFF: f64 = 0.90;
/// Offset of tap 0 relative to the integer sample: taps cover `i0 - HALF + 1 ..= i0 + HALF`.
pub const HALF: usize = TAPS / 2;

/// Modified Bessel function of the first kind, order 0 (power series; converges for all x used here).
pub fn bessel_i0(x: f64) -> f64 {
    let mut sum = 1.0;
    let mut term = 1.0;
    let q = x * x / 4.0;
    for k in 1..64 {
        term *= q / (k * k) as f64;
        sum += term;
        if term < sum * 1e-17 {
            break;
        }
    }
    sum
}

/// Kaiser-windowed sinc with cut-off `cutoff` (fraction of Nyquist) at offset `x` samples from the
/// centre, for a kernel `taps` long; zero outside the window.
pub fn windowed_sinc(x: f64, cutoff: f64, taps: usize, beta: f64) -> f64 {
    let half = taps as f64 / 2.0;
    let r = x / half;
    if r.abs() >= 1.0 {
        return 0.0;
    }
    let w = bessel_i0(beta * (1.0 - r * r).sqrt()) / bessel_i0(beta);
    let arg = std::f64::consts::PI * cutoff * x;
    let sinc = if arg.abs() < 1e-12 { 1.0 } else { arg.sin() / arg };
    cutoff * sinc * w
}

/// The kernel table: row `p` interpolates at fraction `p / PHASES` past the integer sample.
#[derive(Debug, Clone)]
pub struct KernelTable {
    rows: Vec<[f32; TAPS]>,
}

impl KernelTable {
    /// Builds the table with cut-off `cutoff` (fraction of Nyquist); each row has unit DC gain.
    pub fn new(cutoff: f64) -> Self {
        let rows = (0..PHASES)
            .map(|p| {
                let frac = p as f64 / PHASES as f64;
                let mut row = [0f64; TAPS];
                for (j, r) in row.iter_mut().enumerate() {
                    let k = j as f64 - (HALF as f64 - 1.0);
                    *r = windowed_sinc(k - frac, cutoff, TAPS, KAISER_BETA);
                }
                let sum: f64 = row.iter().sum();
                row.map(|v| (v / sum) as f32)
            })
            .collect();
        Self { rows }
    }

    /// The table for [`CUTOFF`], built once per process.
    pub fn shared() -> &'static KernelTable {
        static TABLE: std::sync::OnceLock<KernelTable> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| KernelTable::new(CUTOFF))
    }

    /// Power gain for white noise, averaged over phases (the cut-off removes the top of the band).
    pub fn white_power_gain(&self) -> f64 {
        let sum: f64 = self.rows.iter().flatten().map(|&h| f64::from(h).powi(2)).sum();
        sum / PHASES as f64
    }

    /// Splits a fractional read position (in samples) into the first tap's index and the kernel.
    #[inline]
    pub fn locate(&self, position: f64) -> (i64, &[f32; TAPS]) {
        // floor() and round() are library calls without SSE4.1; these casts are exact here.
        let mut i0 = position as i64;
        if (i0 as f64) > position {
            i0 -= 1;
        }
        let mut p = ((position - i0 as f64) * PHASES as f64 + 0.5) as usize;
        if p >= PHASES {
            p = 0;
            i0 += 1;
        }
        (i0 - (HALF as i64 - 1), &self.rows[p])
    }
}

/// Dot product of a kernel with `TAPS` samples, with independent partial sums so it vectorises.
#[inline]
pub fn dot(kernel: &[f32; TAPS], samples: &[f32]) -> f32 {
    let samples: &[f32; TAPS] = match samples.get(..TAPS).and_then(|s| s.try_into().ok()) {
        Some(s) => s,
        None => return 0.0,
    };
    let mut acc = [0f32; 4];
    for i in (0..TAPS).step_by(4) {
        for j in 0..4 {
            acc[j] += kernel[i + j] * samples[i + j];
        }
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3])
}
