//! A VL53L0X-like optical time-of-flight rangefinder, the paper's ground truth and baseline
//! feedback: mounted 175 mm inboard of the mics, readings in whole millimetres at 30 Hz, noise
//! growing with range, occasional invalid readings, 1.2 m maximum range.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Sensor sits this far behind the microphone array (paper Sec. III-A: 175 mm inboard); readings
/// are corrected back to the array centre like the paper did.
pub const MOUNT_OFFSET_M: f64 = 0.175;
/// Default timing budget 33 ms (ST's VL53L0X API default is 33 ms) -> about 30 readings per second.
pub const READING_PERIOD_S: f64 = 0.033;
/// Default-mode maximum range (ST datasheet: 1.2 m indoors).
pub const MAX_RANGE_M: f64 = 1.2;
/// Repeatability floor and range-proportional part of the noise (datasheet: a few mm at short
/// range, accuracy within 3-4 % in default mode).
pub const NOISE_FLOOR_M: f64 = 0.001;
pub const NOISE_PER_M: f64 = 0.005;
/// Fraction of readings flagged invalid (range status != 0) and not reported.
pub const INVALID_FRACTION: f64 = 0.005;

/// The rangefinder model.
#[derive(Debug, Clone)]
pub struct Rangefinder {
    rng: ChaCha8Rng,
    next_reading_s: f64,
}

impl Rangefinder {
    pub fn new(seed: u64) -> Self {
        Rangefinder { rng: ChaCha8Rng::seed_from_u64(seed), next_reading_s: 0.0 }
    }

    /// When the next reading is due (s).
    pub fn next_reading_s(&self) -> f64 {
        self.next_reading_s
    }

    /// Takes the reading due at `now_s` for a true array-to-wall distance: `Some(distance_m)` at
    /// the array centre (mount offset corrected), `None` when invalid or out of range.
    pub fn read(&mut self, now_s: f64, wall_distance_m: f64) -> Option<f64> {
        self.next_reading_s = now_s + READING_PERIOD_S;
        let range_m = wall_distance_m + MOUNT_OFFSET_M;
        if !(0.0..=MAX_RANGE_M).contains(&range_m) || self.rng.gen::<f64>() < INVALID_FRACTION {
            return None;
        }
        let sigma = NOISE_FLOOR_M + NOISE_PER_M * range_m;
        let measured_mm =
            ((range_m + sigma * self.rng.sample::<f64, _>(StandardNormal)) * 1000.0).round();
        Some(measured_mm / 1000.0 - MOUNT_OFFSET_M)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_are_millimetre_quantised_unbiased_and_a_few_mm_noisy() {
        let mut r = Rangefinder::new(7);
        let xs: Vec<f64> =
            (0..3000).filter_map(|i| r.read(f64::from(i) * READING_PERIOD_S, 0.15)).collect();
        assert!(xs.len() > 2900, "{} valid", xs.len());
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let std = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((mean - 0.15).abs() < 0.0003, "mean {mean}");
        let expected = NOISE_FLOOR_M + NOISE_PER_M * (0.15 + MOUNT_OFFSET_M);
        assert!((std - expected).abs() < 0.0005, "std {std} vs {expected}");
        for x in &xs {
            let mm = (x + MOUNT_OFFSET_M) * 1000.0;
            assert!((mm - mm.round()).abs() < 1e-6);
        }
        assert_eq!(r.read(0.0, 1.5), None, "beyond 1.2 m");
    }
}
