//! Renders fixtures/frames.bin: two-mic audio of the paper vehicle in front of a wall, driven by
//! the real Crazyflie motor recordings (one per propeller), with an exact image-source echo
//! (fractional delays applied as phase shifts in the frequency domain, 1/r spreading).
//!
//! cargo run --release --features std --example make_fixture -- [DATA_DIR] [OUT]
//! (defaults: ../sim/data/propeller-noise relative to firmware/ (the shipped copies), fixtures/frames.bin)

use std::f64::consts::PI;
use std::path::PathBuf;
use std::process::ExitCode;

use propsonar_dsp::geometry::Geometry;
use propsonar_firmware::fixture;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;

/// One recording per propeller (48 kHz mono, 5 s each; see the data README).
const RECORDINGS: [&str; 4] = [
    "crazyflie-motor1-48k.wav",
    "crazyflie-motor2-48k.wav",
    "crazyflie-motor3-48k.wav",
    "crazyflie-motor4-48k.wav",
];
const SAMPLE_RATE_HZ: u32 = 48_000;
const FRAME_LEN: usize = 2048;
/// Wall distances (m) and frames rendered at each: a step exercises the tracker.
const SEGMENTS: [(f64, usize); 2] = [(0.6, 10), (1.2, 10)];
/// Pressure reflection coefficient of the wall (a painted wall reflects most of the energy).
const WALL_REFLECTION: f64 = 0.8;
/// Samples rendered per segment before trimming (power of two, > frames + the longest delay).
const RENDER_LEN: usize = 1 << 16;
/// Where in each recording a segment starts (s): skips the spin-up, different per segment.
const SEGMENT_START_S: [f64; 2] = [0.5, 2.0];
/// Independent mic self-noise, RMS relative to full scale (-66 dBFS, an ICS-43434's floor
/// at the levels used here).
const SELF_NOISE_RMS: f64 = 5e-4;
/// Peak of the rendered fixture relative to full scale (headroom, no clipping).
const PEAK: f64 = 0.5;
const NOISE_SEED: u64 = 0x5EED_F1C5_0000_0001;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let data = PathBuf::from(args.next().unwrap_or_else(|| "../sim/data/propeller-noise".into()));
    let out = PathBuf::from(args.next().unwrap_or_else(|| "fixtures/frames.bin".into()));
    match run(&data, &out) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("make_fixture: {e}");
            ExitCode::from(2)
        }
    }
}

fn read_mono(path: &PathBuf) -> Result<Vec<f64>, String> {
    let mut reader =
        hound::WavReader::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let spec = reader.spec();
    if spec.sample_rate != SAMPLE_RATE_HZ || spec.channels != 1 || spec.bits_per_sample != 16 {
        return Err(format!("{}: expected 16-bit mono at {SAMPLE_RATE_HZ} Hz", path.display()));
    }
    reader
        .samples::<i16>()
        .map(|s| s.map(|v| f64::from(v) / 32768.0).map_err(|e| format!("{}: {e}", path.display())))
        .collect()
}

fn run(data: &std::path::Path, out: &std::path::Path) -> Result<(), String> {
    let geometry = Geometry::paper_vehicle();
    let c = f64::from(geometry.sound_speed_m_s);
    let sources: Vec<Vec<f64>> =
        RECORDINGS.iter().map(|name| read_mono(&data.join(name))).collect::<Result<_, _>>()?;
    let props: Vec<[f64; 3]> = geometry
        .propellers
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
        .collect();
    let mics: Vec<[f64; 3]> =
        geometry.mics.iter().map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]).collect();
    let mut planner = FftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(RENDER_LEN);
    let inv = planner.plan_fft_inverse(RENDER_LEN);

    let mut rendered: Vec<[f64; 2]> = Vec::new();
    let mut distances = Vec::new();
    for (seg, &(wall_m, frames)) in SEGMENTS.iter().enumerate() {
        let start = (SEGMENT_START_S[seg] * f64::from(SAMPLE_RATE_HZ)) as usize;
        let mut mic_out = vec![vec![Complex64::new(0.0, 0.0); RENDER_LEN]; 2];
        for (k, src) in sources.iter().enumerate() {
            let seg_src = src.get(start..start + RENDER_LEN).ok_or("recording too short")?;
            let mut spec: Vec<Complex64> =
                seg_src.iter().map(|&x| Complex64::new(x, 0.0)).collect();
            fwd.process(&mut spec);
            let p = props[k % props.len()];
            let image = [2.0 * wall_m - p[0], p[1], p[2]];
            for (m, mic) in mics.iter().enumerate() {
                for (path, gain) in [(dist(*mic, p), 1.0), (dist(*mic, image), WALL_REFLECTION)] {
                    let delay_samples = path / c * f64::from(SAMPLE_RATE_HZ);
                    let amp = gain / path;
                    for (bin, (o, s)) in mic_out[m].iter_mut().zip(&spec).enumerate() {
                        // Signed frequency of the bin; the Nyquist bin gets no phase (real output).
                        let f = if bin <= RENDER_LEN / 2 {
                            bin as f64
                        } else {
                            bin as f64 - RENDER_LEN as f64
                        };
                        let f = if bin == RENDER_LEN / 2 { 0.0 } else { f };
                        let phase = -2.0 * PI * f * delay_samples / RENDER_LEN as f64;
                        *o += s * Complex64::from_polar(amp, phase);
                    }
                }
            }
        }
        for m in &mut mic_out {
            inv.process(m);
        }
        // Trim the middle: far from the circular wrap of the longest delay.
        let n = frames * FRAME_LEN;
        let off = (RENDER_LEN - n) / 2;
        for i in 0..n {
            let s = RENDER_LEN as f64;
            rendered.push([mic_out[0][off + i].re / s, mic_out[1][off + i].re / s]);
        }
        distances.extend(std::iter::repeat_n(wall_m as f32, frames));
    }

    let peak = rendered.iter().flat_map(|p| p.iter()).fold(0.0f64, |a, &b| a.max(b.abs()));
    let scale = PEAK / peak;
    let mut rng = NOISE_SEED;
    let samples: Vec<i16> = rendered
        .iter()
        .flat_map(|p| [p[0], p[1]])
        .map(|x| {
            let v = x * scale + SELF_NOISE_RMS * gaussian(&mut rng);
            (v * 32767.0).round().clamp(-32768.0, 32767.0) as i16
        })
        .collect();
    let bytes = fixture::write(SAMPLE_RATE_HZ, FRAME_LEN, &distances, &samples);
    std::fs::write(out, &bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!(
        "wrote {} ({} frames of {FRAME_LEN} at {SAMPLE_RATE_HZ} Hz, {} bytes)",
        out.display(),
        distances.len(),
        bytes.len()
    );
    Ok(())
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Standard normal sample (sum of 12 uniforms minus 6) from a xorshift64* stream.
fn gaussian(state: &mut u64) -> f64 {
    let mut sum = 0.0;
    for _ in 0..12 {
        *state ^= *state >> 12;
        *state ^= *state << 25;
        *state ^= *state >> 27;
        let r = state.wrapping_mul(0x2545_F491_4F6C_DD1D);
        sum += (r >> 11) as f64 / (1u64 << 53) as f64;
    }
    sum - 6.0
}
