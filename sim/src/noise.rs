//! Seeded noise generators: white Gaussian and pink (1/f), both scaled to unit RMS.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Unit-variance white Gaussian noise from its own ChaCha8 stream.
#[derive(Debug, Clone)]
pub struct WhiteNoise {
    rng: ChaCha8Rng,
}

impl WhiteNoise {
    /// A generator for stream `stream` of seed `seed` (streams are independent).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng }
    }

    /// Next sample.
    #[inline]
    pub fn next_sample(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }
}

/// Paul Kellet's refined pink-noise filter (poles and gains from his 1999 music-dsp post, designed
/// at 44.1 kHz: within 0.05 dB of -3 dB/octave from 9 Hz to Nyquist).
const KELLET_POLES: [f64; 6] = [0.99886, 0.99332, 0.96900, 0.86650, 0.55000, -0.7616];
const KELLET_GAINS: [f64; 6] = [0.0555179, 0.0750759, 0.1538520, 0.3104856, 0.5329522, -0.0168980];
const KELLET_DIRECT: f64 = 0.5362;
const KELLET_DELAYED: f64 = 0.115926;

/// Unit-RMS pink noise: white Gaussian through [Kellet's filter](KELLET_POLES).
#[derive(Debug, Clone)]
pub struct PinkNoise {
    white: WhiteNoise,
    state: [f64; 6],
    delayed: f64,
    scale: f64,
}

impl PinkNoise {
    /// A generator for stream `stream` of seed `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        Self {
            white: WhiteNoise::new(seed, stream),
            state: [0.0; 6],
            delayed: 0.0,
            scale: 1.0 / kellet_rms(),
        }
    }

    /// Next sample.
    #[inline]
    pub fn next_sample(&mut self) -> f64 {
        let w = self.white.next_sample();
        let mut sum = w * KELLET_DIRECT + self.delayed;
        for ((s, a), g) in self.state.iter_mut().zip(KELLET_POLES).zip(KELLET_GAINS) {
            *s = a * *s + g * w;
            sum += *s;
        }
        self.delayed = w * KELLET_DELAYED;
        sum * self.scale
    }
}

/// RMS of Kellet's filter driven by unit white noise: the root of its impulse response's energy.
fn kellet_rms() -> f64 {
    static RMS: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *RMS.get_or_init(kellet_rms_uncached)
}

fn kellet_rms_uncached() -> f64 {
    let mut energy = 0.0;
    let mut powers = [1.0f64; 6];
    for n in 0..40_000 {
        let mut h: f64 = powers.iter().zip(KELLET_GAINS).map(|(p, g)| p * g).sum();
        if n == 0 {
            h += KELLET_DIRECT;
        } else if n == 1 {
            h += KELLET_DELAYED;
        }
        energy += h * h;
        for (p, a) in powers.iter_mut().zip(KELLET_POLES) {
            *p *= a;
        }
    }
    energy.sqrt()
}

/// White or pink, behind one type.
#[derive(Debug, Clone)]
pub enum ColoredNoise {
    /// White Gaussian.
    White(WhiteNoise),
    /// Pink (1/f).
    Pink(PinkNoise),
}

impl ColoredNoise {
    /// Next unit-RMS sample.
    #[inline]
    pub fn next_sample(&mut self) -> f64 {
        match self {
            Self::White(w) => w.next_sample(),
            Self::Pink(p) => p.next_sample(),
        }
    }
}
