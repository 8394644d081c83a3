//! Beam and channel pipelines (both FFT backends) against the straightforward f64 reference in
//! tests/common/reference.rs, frame by frame, for every steering, weighting, window and averaging.

use crate::common::reference::ReferencePipeline;
use crate::common::scene::{render, SceneSpec};
use crate::common::SEED;
use propsonar_dsp::{
    Averaging, Estimator, EstimatorConfig, Fft, Geometry, Method, MicroFft, RustFft,
    SpectralWindow, Steering, Weighting,
};

const N: usize = 1024;
/// A Teensy 4 audio clock: 600 MHz / 13600.
const TEENSY_AUDIO_RATE_HZ: f64 = 44_117.647;
const FRAMES: usize = 10;
/// f32 pipeline vs f64: relative to the series' peak.
const REL_TOLERANCE: f64 = 2e-4;

fn configs() -> Vec<EstimatorConfig> {
    let base = EstimatorConfig { csd_frames: 4, ..EstimatorConfig::with_frame(48_000.0, N) };
    let mut out = vec![
        base.clone(),
        EstimatorConfig { averaging: Averaging::Boxcar, ..base.clone() },
        EstimatorConfig {
            steering: Steering::DelayAndSum,
            weighting: Weighting::Phat,
            ..base.clone()
        },
        EstimatorConfig {
            weighting: Weighting::Scot,
            spectral_window: SpectralWindow::Hann,
            propeller_direction: Geometry::paper_vehicle().propeller_direction(),
            ..base.clone()
        },
        EstimatorConfig { spectral_window: SpectralWindow::Rectangular, ..base.clone() },
        EstimatorConfig { method: Method::Channel, ..base.clone() },
        EstimatorConfig { method: Method::Channel, averaging: Averaging::Boxcar, ..base },
    ];
    out.push(EstimatorConfig { sample_rate_hz: TEENSY_AUDIO_RATE_HZ as f32, ..out[0].clone() });
    out
}

fn check<F: Fft>(backend: &str, fast: &Estimator<F, N>, expected: &[f64], f: usize) {
    let config = fast.config().clone();
    let scale = expected.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let err = fast
        .delay_series()
        .iter()
        .zip(expected)
        .fold(0.0f64, |a, (&g, e)| a.max((f64::from(g) - e).abs()));
    assert!(
        err <= REL_TOLERANCE * scale,
        "{backend} frame {f}: error {err:.3e} vs peak {scale:.3e} for {config:?} (seed {SEED:#x})"
    );
}

/// One reference run per config, compared with both backends frame by frame.
#[test]
fn both_backends_match_f64_reference_for_every_option() {
    let geometry = Geometry::paper_vehicle();
    let mics = render(&SceneSpec::broadband(geometry.clone(), 48_000.0, 0.4, N * FRAMES, SEED));
    for config in configs() {
        let mut micro = Estimator::<MicroFft, N>::new(config.clone(), &geometry).expect("config");
        let mut rust = Estimator::<RustFft, N>::new(config.clone(), &geometry).expect("config");
        let mut reference = ReferencePipeline::new(config.clone(), geometry.clone());
        for f in 0..FRAMES {
            let (front, rear) = (&mics[0][f * N..(f + 1) * N], &mics[1][f * N..(f + 1) * N]);
            micro.process_frame(front, rear).expect("frame");
            rust.process_frame(front, rear).expect("frame");
            let expected = reference.process(front, rear);
            check("microfft", &micro, &expected, f);
            check("rustfft", &rust, &expected, f);
        }
    }
}
