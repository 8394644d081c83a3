//! No panic on any input of the right length (proptest): NaN and infinities are refused with a
//! typed error and leave the state untouched; zeros, full scale, DC and clipped square waves give
//! finite estimates, for every method, extraction, peak signal and averaging.

use propsonar_dsp::{
    Averaging, Estimator, EstimatorConfig, Extraction, FrameError, Geometry, Method, MicroFft,
    PeakSignal,
};
use proptest::prelude::*;

const N: usize = 512;

fn config(method: u8, extraction: bool, peak: u8, boxcar: bool) -> EstimatorConfig {
    EstimatorConfig {
        method: if method % 2 == 0 { Method::Beam } else { Method::Channel },
        extraction: if extraction { Extraction::Paper } else { Extraction::Tracked },
        peak_signal: [
            PeakSignal::Auto,
            PeakSignal::Real,
            PeakSignal::Quadrature,
            PeakSignal::Envelope,
        ][peak as usize % 4],
        averaging: if boxcar { Averaging::Boxcar } else { Averaging::Exponential },
        csd_frames: 3,
        ..EstimatorConfig::with_frame(48_000.0, N)
    }
}

/// Frames built from a few shapes that break naive DSP: silence, DC, full-scale square, noise.
fn frame(kind: u8, level: f32, values: &[f32]) -> Vec<f32> {
    match kind % 5 {
        0 => vec![0.0; N],
        1 => vec![level; N],
        2 => (0..N).map(|i| if (i / 7) % 2 == 0 { 1.0 } else { -1.0 }).collect(),
        3 => values.iter().map(|v| v * level).collect(),
        _ => values.iter().map(|v| v.signum()).collect(),
    }
}

fn check_finite(e: &propsonar_dsp::Estimate) {
    assert!(e.distance_m.is_finite() && e.distance_m >= 0.0, "{e:?}");
    assert!(e.delay_s.is_finite(), "{e:?}");
    assert!(e.variance_m2.is_finite() && e.variance_m2 >= 0.0, "{e:?}");
    assert!(e.quality <= 100, "{e:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn never_panics(
        method in 0u8..2, paper in any::<bool>(), peak in 0u8..4, boxcar in any::<bool>(),
        kinds in proptest::collection::vec((0u8..5, 0u8..5), 1..6),
        level in -1.0f32..=1.0,
        values in proptest::collection::vec(-1.0f32..=1.0, N),
        poison in proptest::option::of((0usize..N, 0u8..3, any::<bool>())),
    ) {
        let geometry = Geometry::paper_vehicle();
        let mut est = Estimator::<MicroFft, N>::new(config(method, paper, peak, boxcar), &geometry)
            .expect("valid config");
        for (front_kind, rear_kind) in kinds {
            let front = frame(front_kind, level, &values);
            let rear = frame(rear_kind, -level, &values);
            let e = est.process_frame(&front, &rear).expect("finite frame");
            check_finite(&e);
            prop_assert!(est.delay_series().iter().all(|v| v.is_finite()));
        }
        if let Some((index, what, rear_channel)) = poison {
            let before = est.frames_processed();
            let mut bad = values.clone();
            bad[index] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][what as usize];
            let (front, rear) = if rear_channel { (values.clone(), bad) } else { (bad, values.clone()) };
            let err = est.process_frame(&front, &rear).expect_err("non-finite refused");
            prop_assert_eq!(err, FrameError::NonFinite { channel: usize::from(rear_channel), index });
            prop_assert_eq!(est.frames_processed(), before);
            let e = est.process_frame(&values, &values).expect("finite frame");
            check_finite(&e);
        }
    }
}

#[test]
fn wrong_lengths_are_refused() {
    let mut est =
        Estimator::<MicroFft>::new(EstimatorConfig::default(), &Geometry::paper_vehicle())
            .expect("config");
    let ok = vec![0.0f32; 2048];
    let short = vec![0.0f32; 2047];
    assert_eq!(
        est.process_frame(&short, &ok),
        Err(FrameError::Length { channel: 0, expected: 2048, got: 2047 })
    );
    assert_eq!(
        est.process_frame(&ok, &[]),
        Err(FrameError::Length { channel: 1, expected: 2048, got: 0 })
    );
    assert_eq!(
        est.set_baseline(&short),
        Err(FrameError::Length { channel: 0, expected: 1024, got: 2047 })
    );
    assert_eq!(est.frames_processed(), 0);
}
