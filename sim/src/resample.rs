//! Sample-rate conversion of recordings by windowed-sinc interpolation (band-limited to the lower rate).

use crate::fractional_delay::{dot, KernelTable, CUTOFF, TAPS};

/// Resamples `input` from `rate_in_hz` to `rate_out_hz`. When down-sampling the kernel's cut-off
/// is scaled by the rate ratio so nothing aliases; samples outside the input are taken as zero.
pub fn resample(input: &[f32], rate_in_hz: f64, rate_out_hz: f64) -> Vec<f32> {
    if (rate_in_hz - rate_out_hz).abs() < 1e-9 || input.is_empty() {
        return input.to_vec();
    }
    let ratio = rate_in_hz / rate_out_hz;
    // Down-sampling by `ratio` > 1 needs a narrower low-pass; stretch the kernel instead of
    // narrowing a fixed-length one: evaluate at input rate with cut-off CUTOFF / ratio.
    if ratio > 1.0 {
        return resample_down(input, ratio);
    }
    let table = KernelTable::new(CUTOFF);
    let padded = pad(input);
    let n_out = ((input.len() as f64) / ratio).floor() as usize;
    (0..n_out)
        .map(|i| {
            let pos = i as f64 * ratio;
            let (first, kernel) = table.locate(pos);
            let start = (first + PAD as i64) as usize;
            dot(kernel, &padded[start..start + TAPS])
        })
        .collect()
}

const PAD: usize = 4 * TAPS;

fn pad(input: &[f32]) -> Vec<f32> {
    let mut v = vec![0f32; input.len() + 2 * PAD];
    v[PAD..PAD + input.len()].copy_from_slice(input);
    v
}

fn resample_down(input: &[f32], ratio: f64) -> Vec<f32> {
    use crate::fractional_delay::{windowed_sinc, KAISER_BETA};
    // Kernel spans TAPS output samples = TAPS * ratio input samples.
    let half_in = (TAPS as f64 * ratio / 2.0).ceil() as i64;
    let taps_in = (2 * half_in) as usize;
    let cutoff = CUTOFF / ratio;
    let padded = {
        let mut v = vec![0f32; input.len() + 2 * taps_in];
        v[taps_in..taps_in + input.len()].copy_from_slice(input);
        v
    };
    let n_out = ((input.len() as f64) / ratio).floor() as usize;
    // Phase table at 256 fractional positions, nearest phase (error < 1/512 input sample).
    const PH: usize = 256;
    let table: Vec<Vec<f32>> = (0..PH)
        .map(|p| {
            let frac = p as f64 / PH as f64;
            let row: Vec<f64> = (0..taps_in)
                .map(|j| {
                    let k = j as f64 - (half_in as f64 - 1.0);
                    windowed_sinc(k - frac, cutoff, taps_in, KAISER_BETA)
                })
                .collect();
            let sum: f64 = row.iter().sum();
            row.into_iter().map(|v| (v / sum) as f32).collect()
        })
        .collect();
    (0..n_out)
        .map(|i| {
            let pos = i as f64 * ratio;
            let mut i0 = pos.floor() as i64;
            let mut p = ((pos - i0 as f64) * PH as f64).round() as usize;
            if p >= PH {
                p = 0;
                i0 += 1;
            }
            let start = (i0 - (half_in - 1) + taps_in as i64) as usize;
            table[p].iter().zip(&padded[start..start + taps_in]).map(|(k, s)| k * s).sum()
        })
        .collect()
}
