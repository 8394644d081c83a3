//! Wall distance over time: the vehicle moves along x (the array axis), the reflectors stay put.

/// A wall-distance track d(t) in metres (array centre to wall), t in seconds from the start.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// Hovering at a fixed distance.
    Constant(f64),
    /// From `from_m` to `to_m` at constant speed over `duration_s`, then holding `to_m`.
    Ramp {
        /// Start distance.
        from_m: f64,
        /// End distance.
        to_m: f64,
        /// Time taken.
        duration_s: f64,
    },
    /// A jump from `from_m` to `to_m` at `at_s` (the step test; physically impossible, on purpose).
    Step {
        /// Distance before the step.
        from_m: f64,
        /// Distance after it.
        to_m: f64,
        /// When it happens.
        at_s: f64,
    },
    /// `centre_m + amplitude_m * sin(2 pi t / period_s)`.
    Sine {
        /// Mean distance.
        centre_m: f64,
        /// Peak deviation.
        amplitude_m: f64,
        /// Period.
        period_s: f64,
    },
    /// Linear interpolation through (time_s, distance_m) points sorted by time; held outside.
    Piecewise(Vec<(f64, f64)>),
}

impl Motion {
    /// Wall distance at time `t_s`.
    pub fn distance_m(&self, t_s: f64) -> f64 {
        match self {
            Self::Constant(d) => *d,
            Self::Ramp { from_m, to_m, duration_s } => {
                let a = if *duration_s > 0.0 { (t_s / duration_s).clamp(0.0, 1.0) } else { 1.0 };
                from_m + (to_m - from_m) * a
            }
            Self::Step { from_m, to_m, at_s } => {
                if t_s < *at_s {
                    *from_m
                } else {
                    *to_m
                }
            }
            Self::Sine { centre_m, amplitude_m, period_s } => {
                centre_m + amplitude_m * (std::f64::consts::TAU * t_s / period_s.max(1e-9)).sin()
            }
            Self::Piecewise(points) => piecewise(points, t_s),
        }
    }
}

fn piecewise(points: &[(f64, f64)], t: f64) -> f64 {
    match points {
        [] => 0.0,
        [(_, d)] => *d,
        _ => {
            let i = points.partition_point(|p| p.0 <= t);
            if i == 0 {
                return points[0].1;
            }
            if i == points.len() {
                return points[points.len() - 1].1;
            }
            let (t0, d0) = points[i - 1];
            let (t1, d1) = points[i];
            if t1 <= t0 {
                d1
            } else {
                d0 + (d1 - d0) * (t - t0) / (t1 - t0)
            }
        }
    }
}
