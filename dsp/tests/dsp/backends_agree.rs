//! microfft and rustfft backends agree within 1e-4 (relative) on the whole pipeline: delay series,
//! extraction signal and estimates, for both methods, every peak signal, with and without a
//! baseline, at N = 512 .. 4096.

use crate::common::scene::{render, SceneSpec};
use crate::common::SEED;
use propsonar_dsp::{
    DirectPath, Estimator, EstimatorConfig, Extraction, Geometry, Method, MicroFft, PeakSignal,
    RustFft,
};

const REL_TOLERANCE: f32 = 1e-4;

fn rel_err(a: &[f32], b: &[f32]) -> f32 {
    let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(f32::MIN_POSITIVE);
    a.iter().zip(b).fold(0.0f32, |m, (x, y)| m.max((x - y).abs())) / scale
}

#[test]
fn backends_agree_on_the_whole_pipeline() {
    let geometry = Geometry::paper_vehicle();
    for (i, n) in [512usize, 1024, 2048, 4096].into_iter().enumerate() {
        let frames = 6;
        let mics = render(&SceneSpec::broadband(
            geometry.clone(),
            44_100.0,
            0.35,
            n * frames,
            SEED + i as u64,
        ));
        let base = EstimatorConfig::with_frame(44_100.0, n);
        let configs = [
            base.clone(),
            EstimatorConfig { peak_signal: PeakSignal::Envelope, ..base.clone() },
            EstimatorConfig { direct_path: DirectPath::RemoveEven, ..base.clone() },
            EstimatorConfig { extraction: Extraction::Paper, ..base.clone() },
            EstimatorConfig { method: Method::Channel, ..base.clone() },
            EstimatorConfig { method: Method::Channel, peak_signal: PeakSignal::Real, ..base },
        ];
        for config in configs {
            let mut micro = Estimator::<MicroFft>::new(config.clone(), &geometry).expect("config");
            let mut rust = Estimator::<RustFft>::new(config.clone(), &geometry).expect("config");
            for f in 0..frames {
                if f == 3 {
                    // from here on with a baseline (taken from a mirrored copy of the series)
                    let series = micro.delay_series().to_vec();
                    micro.set_baseline(&series).expect("baseline");
                    rust.set_baseline(&series).expect("baseline");
                }
                let (front, rear) = (&mics[0][f * n..(f + 1) * n], &mics[1][f * n..(f + 1) * n]);
                let a = micro.process_frame(front, rear).expect("frame");
                let b = rust.process_frame(front, rear).expect("frame");
                let ctx = format!("n={n} frame {f} {config:?} (seed {SEED:#x})");
                assert!(
                    rel_err(micro.delay_series(), rust.delay_series()) <= REL_TOLERANCE,
                    "{ctx}"
                );
                assert!(
                    rel_err(micro.extraction_signal(), rust.extraction_signal()) <= REL_TOLERANCE,
                    "{ctx}"
                );
                assert!(
                    (a.distance_m - b.distance_m).abs() <= REL_TOLERANCE * b.distance_m,
                    "{ctx}"
                );
                assert!((a.delay_s - b.delay_s).abs() <= REL_TOLERANCE * b.delay_s, "{ctx}");
                assert!(a.quality.abs_diff(b.quality) <= 1, "{ctx}: {a:?} vs {b:?}");
                assert_eq!(a.detected, b.detected, "{ctx}");
            }
        }
    }
}
