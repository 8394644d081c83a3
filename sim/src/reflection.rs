//! Frequency-dependent reflection as a filter on the emitted signal: a first-order shelf going from
//! the low-frequency reflection coefficient to the high-frequency one around a corner frequency.

/// Running state of one reflection filter: R(f) = r_high + (r_low - r_high) * LP1(f).
#[derive(Debug, Clone)]
pub struct ShelfFilter {
    r_low: f64,
    r_high: f64,
    pole: f64,
    state: f64,
}

impl ShelfFilter {
    /// Amplitude reflection `r_low` well below `corner_hz`, `r_high` well above it.
    pub fn new(r_low: f64, r_high: f64, corner_hz: f64, sample_rate_hz: f64) -> Self {
        let pole = (-std::f64::consts::TAU * corner_hz / sample_rate_hz).exp();
        Self { r_low, r_high, pole, state: 0.0 }
    }

    /// Filters one sample.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        self.state = self.pole * self.state + (1.0 - self.pole) * x;
        self.r_high * x + (self.r_low - self.r_high) * self.state
    }
}
