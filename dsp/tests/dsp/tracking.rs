//! Tracked extraction beyond a static wall: re-acquisition after a real jump, rejection of a
//! one-frame outlier, tonal (shaft-harmonic) propeller noise, and the free-field baseline hook.

use crate::common::scene::{render, SceneSpec, Source};
use crate::common::SEED;
use propsonar_dsp::{
    DirectPath, Estimate, Estimator, EstimatorConfig, Geometry, Method, MicroFft, Steering,
    Weighting,
};

const N: usize = 2048;
const FS: f64 = 44_100.0;

fn feed(est: &mut Estimator<MicroFft, N>, mics: &[Vec<f32>; 2]) -> Vec<Estimate> {
    (0..mics[0].len() / N)
        .map(|f| {
            est.process_frame(&mics[0][f * N..(f + 1) * N], &mics[1][f * N..(f + 1) * N])
                .expect("frame")
        })
        .collect()
}

fn scene(d: Option<f64>, frames: usize, seed: u64) -> [Vec<f32>; 2] {
    let mut spec = SceneSpec::broadband(Geometry::paper_vehicle(), FS, 1.0, N * frames, seed);
    spec.wall_distance_m = d;
    render(&spec)
}

#[test]
fn reacquires_after_a_real_jump_and_rejects_a_single_outlier() {
    let geometry = Geometry::paper_vehicle();
    let mut est =
        Estimator::<MicroFft, N>::new(EstimatorConfig::default(), &geometry).expect("config");
    let near = feed(&mut est, &scene(Some(0.4), 12, SEED));
    assert!((near[11].distance_m - 0.4).abs() < 0.005, "{:?}", near[11]);
    // one frame of a wall at 1.2 m: the average barely moves and the gate holds the track
    let outlier = scene(Some(1.2), 1, SEED + 1);
    let e = est.process_frame(&outlier[0], &outlier[1]).expect("frame");
    assert!((e.distance_m - 0.4).abs() < 0.01, "outlier frame moved the track: {e:?}");
    // the wall really jumps to 1.2 m: after the average turns over, the track follows
    let far = feed(&mut est, &scene(Some(1.2), 30, SEED + 2));
    let settled = far.last().expect("frames");
    assert!(settled.detected && (settled.distance_m - 1.2).abs() < 0.005, "{settled:?}");
    let first_far = far.iter().position(|e| e.detected && (e.distance_m - 1.2).abs() < 0.01);
    println!("re-acquired after {first_far:?} frames");
    assert!(first_far.is_some_and(|f| f <= 20), "re-acquisition took too long: {first_far:?}");
}

#[test]
fn tonal_propeller_noise_does_not_lock_onto_the_shaft_period() {
    // Shaft 317 Hz (3.15 ms) harmonics holding 99 % of the energy (the most tonal of the MIT
    // recordings), four props slightly detuned.
    let geometry = Geometry::paper_vehicle();
    for (i, d) in [0.3f64, 0.9].into_iter().enumerate() {
        for method in [Method::Beam, Method::Channel] {
            let config = EstimatorConfig { method, ..EstimatorConfig::default() };
            let mut est = Estimator::<MicroFft, N>::new(config, &geometry).expect("config");
            let mut spec =
                SceneSpec::broadband(geometry.clone(), FS, d, N * 16, SEED + 10 + i as u64);
            spec.source = Source::Tonal { fundamental_hz: 317.0, floor_db: -20.0 };
            spec.sensor_noise_db = -40.0;
            let e = *feed(&mut est, &render(&spec)).last().expect("frames");
            println!("tonal {method:?} d={d}: {e:?}");
            assert!(
                e.detected && (e.distance_m - d as f32).abs() < 0.005,
                "{method:?} d={d}: {e:?}"
            );
        }
    }
}

#[test]
fn free_field_baseline_removes_the_direct_path_pattern() {
    // Delay-and-sum steering barely separates the beams at 15 mm, so the direct path leaves a
    // strong zero-lag pattern; a free-field baseline recorded first removes it.
    let geometry = Geometry::paper_vehicle();
    // (the paper's trace weighting keeps that pattern strongest; SCOT and RemoveEven weaken it)
    let config = EstimatorConfig {
        steering: Steering::DelayAndSum,
        weighting: Weighting::Trace,
        direct_path: DirectPath::Exclude,
        ..EstimatorConfig::default()
    };
    let d = 0.06f32;
    let mut with = Estimator::<MicroFft, N>::new(config.clone(), &geometry).expect("config");
    feed(&mut with, &scene(None, 16, SEED + 20));
    with.capture_baseline();
    assert!(with.has_baseline());
    let mut without = Estimator::<MicroFft, N>::new(config, &geometry).expect("config");
    let wall = scene(Some(f64::from(d)), 16, SEED + 21);
    let a = *feed(&mut with, &wall).last().expect("frames");
    let b = *feed(&mut without, &wall).last().expect("frames");
    println!("with baseline {a:?}\nwithout {b:?}");
    assert!((a.distance_m - d).abs() < 0.005, "with baseline: {a:?}");
    assert!(a.quality >= b.quality, "baseline lowered quality: {a:?} vs {b:?}");
    // the leakage's tail pulls the raw peak towards zero lag; without it the bias is smaller
    assert!((a.distance_m - d).abs() <= (b.distance_m - d).abs(), "{a:?} vs {b:?}");
    // set_baseline from a series is equivalent for the search (mirrored negative lags)
    with.clear_baseline();
    assert!(!with.has_baseline());
}

#[test]
fn loud_mic_noise_gives_no_confident_false_lock() {
    // Independent white noise at the same power as the propeller signal in each mic: the default
    // must either find the wall or say it did not; the paper's trace weighting without removing
    // the even part locks onto the zero-lag lobe (kept as a regression check of that trap).
    let geometry = Geometry::paper_vehicle();
    for (i, d) in [0.3f64, 1.0].into_iter().enumerate() {
        let mut spec = SceneSpec::broadband(geometry.clone(), FS, d, N * 16, SEED + 30 + i as u64);
        spec.sensor_noise_db = 0.0;
        let mics = render(&spec);
        let mut est =
            Estimator::<MicroFft, N>::new(EstimatorConfig::default(), &geometry).expect("config");
        let e = *feed(&mut est, &mics).last().expect("frames");
        println!("0 dB mic noise d={d}: {e:?}");
        assert!(!e.detected || (e.distance_m - d as f32).abs() < 0.005, "d={d}: {e:?}");
        assert!((e.distance_m - d as f32).abs() < 0.005, "d={d}: {e:?}");
        if d > 0.5 {
            let paper_like = EstimatorConfig {
                weighting: Weighting::Trace,
                direct_path: DirectPath::Exclude,
                ..EstimatorConfig::default()
            };
            let mut est = Estimator::<MicroFft, N>::new(paper_like, &geometry).expect("config");
            let e = *feed(&mut est, &mics).last().expect("frames");
            assert!(e.distance_m < 0.2, "trace/exclude no longer falls into the trap: {e:?}");
        }
    }
}
