//! Error statistics of the evaluation: median and p90 of |error|, share within a tolerance, and
//! the reach of a condition (largest distance up to which every tested distance passes).

/// Tolerance of the accuracy targets (issue 3): 20 mm.
pub const TOLERANCE_M: f64 = 0.020;
/// Share of estimates within [`TOLERANCE_M`] a distance needs to count as reached.
pub const REACH_SHARE: f64 = 0.90;
/// The reach is counted from this distance (issue 3: "every tested distance from 0.05 m").
pub const REACH_FROM_M: f64 = 0.05;

/// Summary of the absolute errors at one tested point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// Number of estimates.
    pub count: usize,
    /// Median |error| (m).
    pub median_m: f64,
    /// 90th percentile |error| (m).
    pub p90_m: f64,
    /// Share of estimates with |error| <= [`TOLERANCE_M`].
    pub within: f64,
}

/// Percentile `q` in [0, 1] of sorted values (nearest rank).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl ErrorStats {
    /// Statistics of `errors_m` (signed or not; absolute values are used).
    pub fn from_errors(errors_m: &[f64]) -> Self {
        let mut abs: Vec<f64> =
            errors_m.iter().map(|e| if e.is_finite() { e.abs() } else { f64::INFINITY }).collect();
        abs.sort_by(f64::total_cmp);
        let within = abs.iter().filter(|&&e| e <= TOLERANCE_M).count();
        Self {
            count: abs.len(),
            median_m: percentile(&abs, 0.5),
            p90_m: percentile(&abs, 0.9),
            within: if abs.is_empty() { 0.0 } else { within as f64 / abs.len() as f64 },
        }
    }
}

/// Reach from (distance, share within tolerance) points: the largest tested distance d such that
/// every tested distance in [REACH_FROM_M, d] has a share >= REACH_SHARE; 0 if the first fails.
pub fn reach_m(points: &[(f64, f64)]) -> f64 {
    let mut sorted: Vec<(f64, f64)> =
        points.iter().copied().filter(|p| p.0 >= REACH_FROM_M - 1e-9).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut reach = 0.0;
    for (d, share) in sorted {
        if share + 1e-12 < REACH_SHARE {
            break;
        }
        reach = d;
    }
    reach
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_share() {
        let e: Vec<f64> = (1..=10).map(|i| -(i as f64) * 0.005).collect(); // 5..50 mm
        let s = ErrorStats::from_errors(&e);
        assert_eq!(s.count, 10);
        assert!((s.median_m - 0.025).abs() < 1e-12);
        assert!((s.p90_m - 0.045).abs() < 1e-12);
        assert!((s.within - 0.4).abs() < 1e-12);
        assert!(ErrorStats::from_errors(&[f64::NAN]).within == 0.0);
    }

    #[test]
    fn reach_stops_at_the_first_failure_and_ignores_points_below_5_cm() {
        let pts = [(0.04, 0.0), (0.05, 1.0), (0.1, 0.95), (0.2, 0.9), (0.4, 0.5), (0.7, 1.0)];
        assert_eq!(reach_m(&pts), 0.2);
        assert_eq!(reach_m(&[(0.05, 0.89), (0.1, 1.0)]), 0.0);
        assert_eq!(reach_m(&[(0.1, 1.0), (0.05, 1.0)]), 0.1);
    }
}
