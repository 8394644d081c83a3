//! Synthetic propeller noise: a harmonic series of the shaft rate, strongest at the blade-pass
//! harmonics, over a broadband pink floor, with slow random wander of the shaft rate.

use crate::noise::{PinkNoise, WhiteNoise};

/// Parameters of [`crate::SignalModel::Propeller`].
#[derive(Debug, Clone, PartialEq)]
pub struct PropellerParams {
    /// Shaft rotation rate in Hz (a 205 mm prop hovers a 1.2 kg quad at ~5400 rpm = 90 Hz).
    pub shaft_rate_hz: f64,
    /// Number of blades; harmonics at multiples of `blades * shaft_rate_hz` are the strong ones.
    pub blades: u32,
    /// Highest harmonic frequency generated (Hz); also capped at 0.45 of the sample rate.
    pub max_harmonic_hz: f64,
    /// Amplitude roll-off of the blade-pass harmonics: amplitude of the m-th is `m^-rolloff`.
    pub rolloff: f64,
    /// Level of the shaft-rate harmonics between blade-pass lines, dB re the neighbouring line.
    pub shaft_harmonic_db: f64,
    /// Energy of the broadband floor relative to the total tonal energy, dB (recordings: -7..-20 dB).
    pub broadband_db: f64,
    /// Relative standard deviation of the slow shaft-rate wander (e.g. 0.005 = 0.5 %).
    pub rate_wander: f64,
    /// Bandwidth of the wander in Hz (how fast the rate drifts).
    pub wander_bandwidth_hz: f64,
}

impl Default for PropellerParams {
    fn default() -> Self {
        Self {
            shaft_rate_hz: 90.0,
            blades: 2,
            max_harmonic_hz: 12_000.0,
            rolloff: 0.8,
            shaft_harmonic_db: -12.0,
            broadband_db: -10.0,
            rate_wander: 0.005,
            wander_bandwidth_hz: 2.0,
        }
    }
}

/// Generator state for one synthetic propeller (unit RMS output).
#[derive(Debug, Clone)]
pub struct PropellerNoise {
    phase: f64,
    base_step: f64,
    rate_wander: f64,
    wander_pole: f64,
    wander_gain: f64,
    wander: f64,
    wander_noise: WhiteNoise,
    floor: PinkNoise,
    floor_gain: f64,
    /// Per harmonic k (1-based order in `orders`): amplitude * cos(phase) and amplitude * sin(phase).
    cos_amp: Vec<f64>,
    sin_amp: Vec<f64>,
}

impl PropellerNoise {
    /// A propeller with its own random harmonic phases and rate offset (`rate_jitter` relative,
    /// drawn once from the stream) at `sample_rate_hz`.
    pub fn new(
        params: &PropellerParams,
        sample_rate_hz: f64,
        seed: u64,
        stream: u64,
        rate_jitter: f64,
    ) -> Self {
        let mut rng = WhiteNoise::new(seed, stream.wrapping_mul(4).wrapping_add(1));
        let rate = params.shaft_rate_hz * (1.0 + rate_jitter * rng.next_sample().clamp(-2.0, 2.0));
        let max_hz = params.max_harmonic_hz.min(0.45 * sample_rate_hz);
        let n_harm = ((max_hz / rate).floor() as usize).max(1);
        let blades = params.blades.max(1) as usize;
        let shaft_gain = 10f64.powf(params.shaft_harmonic_db / 20.0);
        let mut cos_amp = Vec::with_capacity(n_harm);
        let mut sin_amp = Vec::with_capacity(n_harm);
        let mut tonal_energy = 0.0;
        for k in 1..=n_harm {
            let m = k as f64 / blades as f64;
            let amp = if k % blades == 0 {
                m.powf(-params.rolloff)
            } else {
                shaft_gain * m.max(0.5).powf(-params.rolloff)
            };
            // A wide Gaussian taken modulo 2 pi is as good as uniform for a phase.
            let theta = 10.0 * rng.next_sample();
            cos_amp.push(amp * theta.cos());
            sin_amp.push(amp * theta.sin());
            tonal_energy += amp * amp / 2.0;
        }
        let floor_ratio = 10f64.powf(params.broadband_db / 10.0);
        let total = tonal_energy * (1.0 + floor_ratio);
        let norm = 1.0 / total.sqrt();
        cos_amp.iter_mut().chain(sin_amp.iter_mut()).for_each(|a| *a *= norm);
        let wander_pole =
            (-std::f64::consts::TAU * params.wander_bandwidth_hz / sample_rate_hz).exp();
        Self {
            phase: 0.0,
            base_step: std::f64::consts::TAU * rate / sample_rate_hz,
            rate_wander: params.rate_wander,
            wander_pole,
            // One-pole low-pass of unit white noise has variance g^2 / (1 - a^2): scale to unit.
            wander_gain: (1.0 - wander_pole * wander_pole).sqrt(),
            wander: 0.0,
            wander_noise: WhiteNoise::new(seed, stream.wrapping_mul(4).wrapping_add(2)),
            floor: PinkNoise::new(seed, stream.wrapping_mul(4).wrapping_add(3)),
            floor_gain: (tonal_energy * floor_ratio).sqrt() * norm,
            cos_amp,
            sin_amp,
        }
    }

    /// Next sample.
    #[inline]
    pub fn next_sample(&mut self) -> f64 {
        self.wander =
            self.wander_pole * self.wander + self.wander_gain * self.wander_noise.next_sample();
        self.phase += self.base_step * (1.0 + self.rate_wander * self.wander);
        if self.phase > std::f64::consts::TAU {
            self.phase -= std::f64::consts::TAU;
        }
        let (s1, c1) = self.phase.sin_cos();
        let (mut s, mut c) = (s1, c1);
        let mut acc = 0.0;
        for (ca, sa) in self.cos_amp.iter().zip(&self.sin_amp) {
            // sin(k phi + theta) = sin(k phi) cos(theta) + cos(k phi) sin(theta)
            acc += s * ca + c * sa;
            let next_c = c * c1 - s * s1;
            s = s * c1 + c * s1;
            c = next_c;
        }
        acc + self.floor_gain * self.floor.next_sample()
    }
}
