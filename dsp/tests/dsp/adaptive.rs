//! Adaptive averaging (`propsonar_dsp::adaptive`): off, it is exactly the plain estimator; on, a
//! still wall is measured from the long average and a step is followed as fast as the short one.

use crate::common::scene::{render, SceneSpec};
use crate::common::SEED;
use propsonar_dsp::{
    AdaptiveEstimator, Averaging, ConfigError, Estimate, Estimator, EstimatorConfig, Geometry,
    MicroFft,
};

const N: usize = 2048;
const FS: f64 = 44_100.0;

fn scene(d: f64, frames: usize, seed: u64, sensor_noise_db: f64) -> [Vec<f32>; 2] {
    let mut spec = SceneSpec::broadband(Geometry::paper_vehicle(), FS, d, N * frames, seed);
    spec.sensor_noise_db = sensor_noise_db;
    render(&spec)
}

fn frames(mics: &[Vec<f32>; 2]) -> impl Iterator<Item = (&[f32], &[f32])> {
    mics[0].chunks_exact(N).zip(mics[1].chunks_exact(N))
}

fn adaptive(long: usize) -> AdaptiveEstimator<MicroFft, N> {
    let config = EstimatorConfig { adaptive_csd_frames: long, ..EstimatorConfig::default() };
    AdaptiveEstimator::new(config, &Geometry::paper_vehicle()).expect("config")
}

#[test]
fn off_it_is_exactly_the_plain_estimator() {
    let geometry = Geometry::paper_vehicle();
    let mut plain =
        Estimator::<MicroFft, N>::new(EstimatorConfig::default(), &geometry).expect("config");
    let mut wrapped = adaptive(0);
    for (d, seed) in [(0.4, SEED), (1.2, SEED + 1)] {
        let mics = scene(d, 20, seed, -10.0);
        for (k, (f, r)) in frames(&mics).enumerate() {
            let want = plain.process_frame(f, r).expect("frame");
            let got = wrapped.process_frame(f, r).expect("frame");
            assert_eq!(want, got, "wall {d} m, frame {k} (seed {seed:#x})");
            assert_eq!(plain.delay_series(), wrapped.output().delay_series());
        }
    }
    assert_eq!(wrapped.restarts(), 0);
}

#[test]
fn a_step_restarts_the_long_average_and_is_followed_like_the_short_one() {
    let geometry = Geometry::paper_vehicle();
    let mut plain =
        Estimator::<MicroFft, N>::new(EstimatorConfig::default(), &geometry).expect("config");
    let mut wrapped = adaptive(48);
    let near = scene(0.4, 40, SEED, -10.0);
    for (f, r) in frames(&near) {
        plain.process_frame(f, r).expect("frame");
        wrapped.process_frame(f, r).expect("frame");
    }
    assert_eq!(wrapped.restarts(), 0, "a still wall restarted the long average");
    let far = scene(1.2, 30, SEED + 2, -10.0);
    let (mut p, mut a): (Vec<Estimate>, Vec<Estimate>) = (Vec::new(), Vec::new());
    for (f, r) in frames(&far) {
        p.push(plain.process_frame(f, r).expect("frame"));
        a.push(wrapped.process_frame(f, r).expect("frame"));
    }
    let settled = |v: &[Estimate]| v.iter().rposition(|e| (e.distance_m - 1.2).abs() > 0.01);
    let (sp, sa) = (settled(&p), settled(&a));
    println!("plain settles after frame {sp:?}, adaptive after {sa:?}");
    assert!(wrapped.restarts() >= 1, "the step did not restart the long average");
    assert!(sa.is_some_and(|s| s + 1 < a.len()), "adaptive never settled: {:?}", a.last());
    assert!(sa <= sp.map(|s| s + 1), "adaptive settles later than the plain estimator");
}

#[test]
fn a_long_average_measures_a_still_wall_in_loud_mic_noise_better() {
    // +6 dB white mic noise: the short average's estimates scatter, the long one's much less.
    let geometry = Geometry::paper_vehicle();
    let mut plain =
        Estimator::<MicroFft, N>::new(EstimatorConfig::default(), &geometry).expect("config");
    let mut wrapped = adaptive(48);
    let mics = scene(0.6, 80, SEED + 3, 6.0);
    let (mut p, mut a) = (0usize, 0usize);
    for (k, (f, r)) in frames(&mics).enumerate() {
        let ep = plain.process_frame(f, r).expect("frame");
        let ea = wrapped.process_frame(f, r).expect("frame");
        if k >= 40 {
            p += usize::from((ep.distance_m - 0.6).abs() <= 0.02);
            a += usize::from((ea.distance_m - 0.6).abs() <= 0.02);
        }
    }
    println!("within 20 mm of 40: plain {p}, adaptive {a}, restarts {}", wrapped.restarts());
    assert!(a >= p, "adaptive ({a}) worse than plain ({p})");
    assert!(a >= 36, "adaptive only {a} of 40 within 20 mm");
}

#[test]
fn bad_adaptive_lengths_are_refused() {
    let geometry = Geometry::paper_vehicle();
    for (long, averaging) in
        [(6, Averaging::Exponential), (65, Averaging::Exponential), (32, Averaging::Boxcar)]
    {
        let config =
            EstimatorConfig { adaptive_csd_frames: long, averaging, ..EstimatorConfig::default() };
        let err = AdaptiveEstimator::<MicroFft, N>::new(config, &geometry).err();
        assert!(
            matches!(err, Some(ConfigError::AdaptiveCsdFrames { got, .. }) if got == long),
            "{long} {averaging:?}: {err:?}"
        );
    }
}
