//! Analytically built two-mic (and, through `render_array`, M-mic) signals: independent noise per propeller, direct path and the wall's
//! image source (plane x = d), each with its exact fractional delay r / c and 1 / r spreading,
//! synthesised in the frequency domain of one long periodic block (so delays are exact, no
//! interpolation filter), plus independent white sensor noise.

use propsonar_dsp::Geometry;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rustfft::{num_complex::Complex64, FftPlanner};

/// What each propeller emits.
#[derive(Clone, Copy, Debug)]
pub enum Source {
    /// White noise up to `top_hz`.
    Broadband { top_hz: f64 },
    /// Harmonics of `fundamental_hz` (1/k amplitudes, random phases, each prop detuned by 1.3 %)
    /// on a white floor whose total power is `floor_db` below the tones' (the MIT recordings:
    /// 80-99 % of the energy in the tones, i.e. -7 .. -20 dB).
    Tonal { fundamental_hz: f64, floor_db: f64 },
}

#[derive(Clone, Debug)]
pub struct SceneSpec {
    pub geometry: Geometry,
    pub sample_rate_hz: f64,
    /// None: free field (no wall).
    pub wall_distance_m: Option<f64>,
    pub reflection: f64,
    pub source: Source,
    /// Sensor noise power relative to the mean mic signal power (dB, e.g. -30).
    pub sensor_noise_db: f64,
    pub len: usize,
    pub seed: u64,
}

impl SceneSpec {
    pub fn broadband(geometry: Geometry, fs: f64, d: f64, len: usize, seed: u64) -> Self {
        Self {
            geometry,
            sample_rate_hz: fs,
            wall_distance_m: Some(d),
            reflection: 1.0,
            source: Source::Broadband { top_hz: 0.45 * fs },
            sensor_noise_db: -30.0,
            len,
            seed,
        }
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn to64(p: [f32; 3]) -> [f64; 3] {
    [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]
}

/// Renders `spec.len` samples per mic: [front, rear].
pub fn render(spec: &SceneSpec) -> [Vec<f32>; 2] {
    let mics: Vec<[f64; 3]> = spec.geometry.mics.iter().map(|m| to64(*m)).collect();
    let wall = spec.wall_distance_m.map(|d| ([1.0, 0.0, 0.0], d));
    let [front, rear]: [Vec<f32>; 2] =
        render_array(spec, &mics, wall).try_into().expect("two mics in, two channels out");
    [front, rear]
}

/// Renders `spec.len` samples for each of `mics` (f64 body positions, the geometry's mics are
/// ignored) with the wall `(unit normal, distance)` from the origin instead of the plane x = d.
pub fn render_array(
    spec: &SceneSpec,
    mic_positions: &[[f64; 3]],
    wall: Option<([f64; 3], f64)>,
) -> Vec<Vec<f32>> {
    let l = spec.len;
    let fs = spec.sample_rate_hz;
    let c = f64::from(spec.geometry.sound_speed_m_s);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut mics = vec![vec![Complex64::default(); l]; mic_positions.len()];
    for (p_index, prop) in spec.geometry.propellers.iter().enumerate() {
        let p = to64(*prop);
        // this propeller's emission spectrum, bins 1..l/2
        let mut s = vec![Complex64::default(); l / 2 + 1];
        match spec.source {
            Source::Broadband { top_hz } => {
                for (k, v) in s.iter_mut().enumerate().skip(1) {
                    if (k as f64) * fs / l as f64 <= top_hz {
                        let re: f64 = StandardNormal.sample(&mut rng);
                        let im: f64 = StandardNormal.sample(&mut rng);
                        *v = Complex64::new(re, im);
                    }
                }
            }
            Source::Tonal { fundamental_hz, floor_db } => {
                // harmonics first, then a white floor whose total power is floor_db below theirs
                let f0 = fundamental_hz * (1.0 + 0.013 * p_index as f64);
                let mut tone_power = 0.0;
                let mut h = 1;
                while f0 * h as f64 <= 0.45 * fs {
                    let k = (f0 * h as f64 * l as f64 / fs).round() as usize;
                    let phase: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                    let amplitude = 1.0 / h as f64;
                    s[k] += Complex64::from_polar(amplitude, phase);
                    tone_power += amplitude * amplitude;
                    h += 1;
                }
                let bins = (l / 2 - 1) as f64;
                let floor = (tone_power * 10f64.powf(floor_db / 10.0) / (2.0 * bins)).sqrt();
                for v in s.iter_mut().skip(1).take(l / 2 - 1) {
                    let re: f64 = StandardNormal.sample(&mut rng);
                    let im: f64 = StandardNormal.sample(&mut rng);
                    *v += Complex64::new(re, im) * floor;
                }
            }
        }
        for (m, &r) in mic_positions.iter().enumerate() {
            let direct_m = dist(r, p);
            let mut paths = vec![(direct_m, 1.0 / direct_m)];
            if let Some((n, d)) = wall {
                // The plane x = d keeps the two-mic scenes' exact arithmetic (bit-identical audio).
                let image = if n == [1.0, 0.0, 0.0] {
                    [2.0 * d - p[0], p[1], p[2]]
                } else {
                    let k = 2.0 * (d - (n[0] * p[0] + n[1] * p[1] + n[2] * p[2]));
                    [p[0] + k * n[0], p[1] + k * n[1], p[2] + k * n[2]]
                };
                let echo_m = dist(r, image);
                paths.push((echo_m, spec.reflection / echo_m));
            }
            for (k, sv) in s.iter().enumerate().skip(1).take(l / 2 - 1) {
                let omega = std::f64::consts::TAU * k as f64 * fs / l as f64;
                let mut h = Complex64::default();
                for &(r_m, gain) in &paths {
                    h += Complex64::from_polar(gain, -omega * r_m / c);
                }
                mics[m][k] += sv * h;
            }
        }
    }
    let mut planner = FftPlanner::<f64>::new();
    let ifft = planner.plan_fft_inverse(l);
    let mut out = vec![Vec::new(); mic_positions.len()];
    let mut signals = Vec::new();
    for mic in mics.iter_mut() {
        for k in 1..l / 2 {
            mic[l - k] = mic[k].conj();
        }
        ifft.process(mic);
        signals.push(mic.iter().map(|z| z.re).collect::<Vec<f64>>());
    }
    let power: f64 = signals.iter().flat_map(|s| s.iter()).map(|x| x * x).sum::<f64>()
        / (signals.len() * l) as f64;
    let noise_std = (power * 10f64.powf(spec.sensor_noise_db / 10.0)).sqrt();
    let peak = signals.iter().flat_map(|s| s.iter()).fold(0.0f64, |a, x| a.max(x.abs()));
    let scale = 0.5 / (peak + 3.0 * noise_std);
    for (m, sig) in signals.iter().enumerate() {
        out[m] = sig
            .iter()
            .map(|x| {
                let n: f64 = StandardNormal.sample(&mut rng);
                ((x + noise_std * n) * scale) as f32
            })
            .collect();
    }
    out
}
