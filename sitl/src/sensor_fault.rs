//! Sensor faults as a wrapper around any [`WallSensor`]: stall windows (no reading at all) and
//! seeded outliers (a confident, wrong reading), on the virtual world and `propsonar sitl` alike.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::sensor::{SensorFrame, SensorReading, SensorWrapper, WallSensor};

/// Outliers fall uniformly in this range (m): inside the controller's working range, so only
/// the plausibility and rate checks can catch them.
const OUTLIER_RANGE_M: std::ops::Range<f64> = 0.05..1.0;
/// Quality of an outlier reading (0..=100): confident.
const OUTLIER_QUALITY: u8 = 95;

/// What to break in a sensor's readings, in its frame time (s).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SensorFaultPlan {
    /// No reading leaves the sensor in these windows `(start_s, duration_s)`.
    pub stalls_s: Vec<(f64, f64)>,
    /// Probability that a reading is replaced by a confident, wrong one.
    pub outlier_probability: f64,
}

impl SensorFaultPlan {
    /// True when `t_s` falls in a stall window.
    pub fn stalled(&self, t_s: f64) -> bool {
        self.stalls_s.iter().any(|&(a, d)| t_s >= a && t_s < a + d)
    }
}

/// `inner` with [`SensorFaultPlan`]'s faults; the outliers come from `seed`.
#[derive(Debug)]
pub struct FaultySensor {
    pub inner: Box<dyn WallSensor>,
    plan: SensorFaultPlan,
    rng: ChaCha8Rng,
}

impl FaultySensor {
    pub fn new(inner: Box<dyn WallSensor>, plan: SensorFaultPlan, seed: u64) -> Self {
        FaultySensor { inner, plan, rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl SensorWrapper for FaultySensor {
    fn inner(&self) -> &dyn WallSensor {
        self.inner.as_ref()
    }

    fn measure_wrapped(&mut self, frame: &SensorFrame<'_>) -> Option<SensorReading> {
        // the sensor runs (and keeps its delay series) even while its output is stalled
        let reading = self.inner.measure(frame)?;
        if self.plan.stalled(frame.t1.as_secs_f64()) {
            return None;
        }
        if self.rng.gen::<f64>() < self.plan.outlier_probability {
            return Some(SensorReading {
                distance_m: self.rng.gen_range(OUTLIER_RANGE_M),
                quality: OUTLIER_QUALITY,
                delay_s: None,
                ..reading
            });
        }
        Some(reading)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensor::RangefinderSensor;
    use propsonar_time::Instant;

    fn readings(plan: SensorFaultPlan, seed: u64) -> Vec<Option<SensorReading>> {
        let mut s = FaultySensor::new(Box::new(RangefinderSensor::new(3)), plan, seed);
        (0..200)
            .map(|i| {
                let t = f64::from(i) * 0.05;
                let at = Instant::from_secs_f64;
                let track = |_: f64| 0.5;
                s.measure(&SensorFrame {
                    t0: at(t),
                    t1: at(t + 0.05),
                    track: &track,
                    speed_m_s: 0.0,
                })
            })
            .collect()
    }

    #[test]
    fn a_stall_window_silences_the_sensor_and_nothing_else() {
        let plan = SensorFaultPlan { stalls_s: vec![(2.0, 1.0)], ..Default::default() };
        let r = readings(plan, 1);
        let clean = readings(SensorFaultPlan::default(), 1);
        for (i, (got, want)) in r.iter().zip(&clean).enumerate() {
            let t1 = f64::from(i as u32) * 0.05 + 0.05;
            if (2.0..3.0).contains(&t1) {
                assert_eq!(*got, None, "t = {t1}");
            } else {
                assert_eq!(got, want, "t = {t1}");
            }
        }
    }

    #[test]
    fn outliers_are_seeded_confident_and_in_range() {
        let plan = SensorFaultPlan { outlier_probability: 0.2, ..Default::default() };
        let r = readings(plan.clone(), 9);
        assert_eq!(r, readings(plan.clone(), 9), "same seed, same outliers");
        let outliers: Vec<_> =
            r.iter().flatten().filter(|x| x.quality == OUTLIER_QUALITY).collect();
        assert!((20..60).contains(&outliers.len()), "seed 9: {} of 200", outliers.len());
        assert!(outliers.iter().all(|x| OUTLIER_RANGE_M.contains(&x.distance_m)));
        assert_ne!(r, readings(plan, 10));
    }
}
