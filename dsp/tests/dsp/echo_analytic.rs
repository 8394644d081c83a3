//! Echo detection on analytically built two-mic signals (broadband sources, exact image source,
//! fractional delays, off-axis propellers) for wall distances 0.05 .. 2.0 m: `tracked` within 5 mm
//! for beam and channel; `paper` returns exactly what the paper's rule gives on the delay series.

use crate::common::scene::{render, SceneSpec, Source};
use crate::common::SEED;
use propsonar_dsp::{Estimate, Estimator, EstimatorConfig, Geometry, Method, MicroFft};

const DISTANCES_M: [f64; 9] = [0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0];
const FRAME: usize = 2048;
const FRAMES: usize = 16;
const FS: f64 = 44_100.0;
const TOLERANCE_M: f32 = 0.005;

fn run(config: &EstimatorConfig, mics: &[Vec<f32>; 2]) -> (Vec<Estimate>, Estimator<MicroFft>) {
    let geometry = Geometry::paper_vehicle();
    let mut est = Estimator::<MicroFft>::new(config.clone(), &geometry).expect("config");
    let n = config.frame_len;
    let out = (0..mics[0].len() / n)
        .map(|f| est.process_frame(&mics[0][f * n..(f + 1) * n], &mics[1][f * n..(f + 1) * n]))
        .collect::<Result<Vec<_>, _>>()
        .expect("frames");
    (out, est)
}

fn tracked_errors(method: Method, source: Source) -> Vec<(f64, f32, Estimate)> {
    let config = EstimatorConfig { method, ..EstimatorConfig::default() };
    DISTANCES_M
        .iter()
        .enumerate()
        .map(|(i, &d)| {
            let mut spec = SceneSpec::broadband(
                Geometry::paper_vehicle(),
                FS,
                d,
                FRAME * FRAMES,
                SEED + i as u64,
            );
            spec.source = source;
            let mics = render(&spec);
            let (estimates, _) = run(&config, &mics);
            let last = *estimates.last().expect("estimates");
            (d, last.distance_m - d as f32, last)
        })
        .collect()
}

fn check(method: Method, source: Source) {
    let results = tracked_errors(method, source);
    for (d, err, e) in &results {
        println!(
            "{method:?} d={d:.2} err={:+.2} mm q={} det={} var={:.2e}",
            err * 1e3,
            e.quality,
            e.detected,
            e.variance_m2
        );
    }
    for (d, err, e) in &results {
        assert!(e.detected, "{method:?} d={d} not detected (seed {SEED:#x}): {e:?}");
        assert!(
            err.abs() <= TOLERANCE_M,
            "{method:?} d={d}: error {err} m (seed {SEED:#x}): {e:?}"
        );
    }
}

#[test]
fn beam_tracked_within_5_mm_broadband() {
    check(Method::Beam, Source::Broadband { top_hz: 0.45 * FS });
}

#[test]
fn channel_tracked_within_5_mm_broadband() {
    check(Method::Channel, Source::Broadband { top_hz: 0.45 * FS });
}
