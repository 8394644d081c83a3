//! Accuracy of every method x extraction (and the pipeline options) on the analytic two-mic scenes
//! of the test suite (broadband and tonal sources, exact image source, off-axis props, quiet and
//! loud independent mic noise), as
//! a markdown table for docs/results/dsp-bench.md:
//! `cargo run -p propsonar-dsp --example analytic_accuracy`.

#[path = "../tests/dsp/common/scene.rs"]
mod scene;

use propsonar_dsp::{
    DirectPath, Estimator, EstimatorConfig, Extraction, Geometry, Method, MicroFft, SpectralWindow,
    Steering, Weighting,
};
use scene::{render, SceneSpec, Source};

const DISTANCES_M: [f64; 9] = [0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0];
const N: usize = 2048;
const FRAMES: usize = 16;
const FS: f64 = 44_100.0;
/// The test suite's seed.
const SEED: u64 = 0x5EED_2026;

fn error_mm(
    config: &EstimatorConfig,
    source: Source,
    noise_db: f64,
    d: f64,
    seed: u64,
) -> (f32, bool) {
    let geometry = Geometry::paper_vehicle();
    let mut spec = SceneSpec::broadband(geometry.clone(), FS, d, N * FRAMES, seed);
    spec.source = source;
    spec.sensor_noise_db = noise_db;
    let mics = render(&spec);
    let Ok(mut est) = Estimator::<MicroFft, N>::new(config.clone(), &geometry) else {
        return (f32::NAN, false);
    };
    let mut last = None;
    for f in 0..FRAMES {
        last = est.process_frame(&mics[0][f * N..(f + 1) * N], &mics[1][f * N..(f + 1) * N]).ok();
    }
    last.map_or((f32::NAN, false), |e| ((e.distance_m - d as f32) * 1e3, e.detected))
}

fn main() {
    let base = EstimatorConfig::default();
    let rows: Vec<(&str, EstimatorConfig)> = vec![
        ("beam tracked (default)", base.clone()),
        ("beam paper", EstimatorConfig { extraction: Extraction::Paper, ..base.clone() }),
        ("channel tracked", EstimatorConfig { method: Method::Channel, ..base.clone() }),
        (
            "channel paper",
            EstimatorConfig {
                method: Method::Channel,
                extraction: Extraction::Paper,
                ..base.clone()
            },
        ),
        (
            "beam tracked, delay-and-sum",
            EstimatorConfig { steering: Steering::DelayAndSum, ..base.clone() },
        ),
        ("beam tracked, PHAT", EstimatorConfig { weighting: Weighting::Phat, ..base.clone() }),
        (
            "beam tracked, trace (paper)",
            EstimatorConfig { weighting: Weighting::Trace, ..base.clone() },
        ),
        (
            "beam tracked, SCOT, even part kept",
            EstimatorConfig { direct_path: DirectPath::Exclude, ..base.clone() },
        ),
        (
            "beam tracked, trace, even part kept",
            EstimatorConfig {
                weighting: Weighting::Trace,
                direct_path: DirectPath::Exclude,
                ..base.clone()
            },
        ),
        (
            "beam tracked, Hann band",
            EstimatorConfig { spectral_window: SpectralWindow::Hann, ..base.clone() },
        ),
    ];
    let broadband = Source::Broadband { top_hz: 0.45 * FS };
    let tonal = Source::Tonal { fundamental_hz: 317.0, floor_db: -20.0 };
    for (title, source, noise_db) in [
        ("broadband sources, -30 dB mic noise", broadband, -30.0),
        ("broadband sources, 0 dB mic noise", broadband, 0.0),
        (
            "tonal sources (317 Hz shaft harmonics, 99 % of the energy), -40 dB mic noise",
            tonal,
            -40.0,
        ),
        ("tonal sources, -10 dB mic noise", tonal, -10.0),
    ] {
        println!(
            "\nError in mm after {FRAMES} frames of {N} at {FS} Hz, {title} (* = not detected):\n"
        );
        print!("| config |");
        for d in DISTANCES_M {
            print!(" {d} m |");
        }
        println!("\n|---|{}", "---|".repeat(DISTANCES_M.len()));
        for (name, config) in &rows {
            print!("| {name} |");
            for (i, d) in DISTANCES_M.into_iter().enumerate() {
                let (err, detected) = error_mm(config, source, noise_db, d, SEED + i as u64);
                print!(" {err:+.1}{} |", if detected { "" } else { "*" });
            }
            println!();
        }
    }
}
