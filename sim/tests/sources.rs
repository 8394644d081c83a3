//! Source and noise models: self-noise SNR, recordings (loaded, resampled, distinct per propeller,
//! missing file = clear error), actuator noise that follows speed, resampling accuracy, presets.

use propsonar_sim::data::propeller_noise_file;
use propsonar_sim::geometry::{VehicleGeometry, PAPER_2D_WALL_DISTANCE_M};
use propsonar_sim::resample::resample;
use propsonar_sim::scene::PropellerSound;
use propsonar_sim::{ActuatorNoise, Motion, NoiseColor, Scene, SignalModel, SimError, Simulator};

fn power(x: &[f32]) -> f64 {
    x.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / x.len() as f64
}

#[test]
fn self_noise_has_the_requested_snr() {
    for (color, snr) in [(NoiseColor::White, 10.0), (NoiseColor::Pink, 0.0)] {
        let mut clean = Scene::paper_vehicle(&PropellerSound::White);
        clean.wall = None;
        let noisy = clean.clone().with_self_noise(color, snr);
        let a = Simulator::new(clean, 5)
            .expect("scene")
            .render(&Motion::Constant(1.0), 1.0)
            .expect("r");
        let b = Simulator::new(noisy, 5)
            .expect("scene")
            .render(&Motion::Constant(1.0), 1.0)
            .expect("r");
        for m in 0..2 {
            let noise: Vec<f32> = b[m].iter().zip(&a[m]).map(|(x, y)| x - y).collect();
            let measured = 10.0 * (power(&a[m]) / power(&noise)).log10();
            assert!((measured - snr).abs() < 0.5, "{color:?} mic {m}: {measured} dB vs {snr}");
        }
        assert!((power(&a[0]).sqrt() - 0.1).abs() < 0.01, "output level");
    }
}

#[test]
fn recorded_propellers_load_and_differ() {
    let scene = Scene::paper_vehicle(&PropellerSound::Recorded);
    let mut sim =
        Simulator::new(scene, 1).expect("the embedded recordings (sim/data/propeller-noise)");
    let out = sim.render(&Motion::Constant(0.5), 0.3).expect("render");
    assert!((power(&out[0]).sqrt() - 0.1).abs() < 0.03);
    // Each propeller alone: their signals must not be the same segment.
    let single = |i: usize| {
        let mut s = Scene::paper_vehicle(&PropellerSound::Recorded);
        s.wall = None;
        let src = s.sources[i].clone();
        s.sources = vec![propsonar_sim::Source { position_m: [-0.3575, 0.0, 0.0], ..src }];
        Simulator::new(s, 1).expect("scene").render(&Motion::Constant(1.0), 0.2).expect("r")
    };
    let (a, b) = (single(0), single(1));
    let corr: f64 = a[0].iter().zip(&b[0]).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum::<f64>()
        / (power(&a[0]) * power(&b[0])).sqrt()
        / a[0].len() as f64;
    assert!(corr.abs() < 0.5, "propellers 0 and 1 correlate {corr}");
}

#[test]
fn missing_recording_is_a_clear_error() {
    let mut scene = Scene::paper_vehicle(&PropellerSound::White);
    scene.sources[0].signal = SignalModel::Recording {
        path: propeller_noise_file("no-such-file.wav"),
        channel: 0,
        offset_s: 0.0,
    };
    match Simulator::new(scene, 1) {
        Err(e @ SimError::Recording { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("no-such-file.wav") && !msg.contains('\n'), "{msg}");
        }
        other => panic!("expected a recording error, got {other:?}"),
    }
}

#[test]
fn actuator_noise_follows_speed() {
    let mut scene =
        Scene::paper_vehicle(&PropellerSound::White).with_actuator(ActuatorNoise::arm_mount(0.0));
    for s in &mut scene.sources {
        s.signal = SignalModel::Silence;
    }
    scene.output_rms = None; // keep the props' nominal levels although they are silent
    let render = |motion: Motion| {
        Simulator::new(scene.clone(), 2).expect("scene").render(&motion, 0.5).expect("render")
    };
    let still = render(Motion::Constant(0.8));
    assert_eq!(power(&still[0]), 0.0);
    let slow = render(Motion::Ramp { from_m: 1.0, to_m: 0.875, duration_s: 0.5 }); // 0.25 m/s
    let fast = render(Motion::Ramp { from_m: 1.0, to_m: 0.75, duration_s: 0.5 }); // 0.5 m/s
    let tail = |x: &[f32]| power(&x[11_025..]);
    let ratio_db = 10.0 * (tail(&fast[0]) / tail(&slow[0])).log10();
    assert!((ratio_db - 6.02).abs() < 0.5, "doubling speed gave {ratio_db} dB");
}

#[test]
fn resampling_preserves_a_sine() {
    let f = 1000.0;
    let input: Vec<f32> = (0..48_000)
        .map(|n| (std::f64::consts::TAU * f * n as f64 / 48_000.0).sin() as f32)
        .collect();
    for rate_out in [44_100.0, 96_000.0] {
        let out = resample(&input, 48_000.0, rate_out);
        let worst = out[200..out.len() - 200]
            .iter()
            .enumerate()
            .map(|(i, &y)| {
                let t = (i + 200) as f64 / rate_out;
                (f64::from(y) - (std::f64::consts::TAU * f * t).sin()).abs()
            })
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "{rate_out}: {worst}");
    }
}

#[test]
fn presets_match_the_paper() {
    let v = VehicleGeometry::paper_vehicle();
    assert!((v.mics[0][0] - v.mics[1][0] - 0.015).abs() < 1e-12);
    assert!((v.mics[1][0] - v.propellers[0][0] - 0.350).abs() < 1e-12);
    assert_eq!(v.propellers.len(), 4);
    let p = VehicleGeometry::paper_2d();
    // Paper: mic at y = -0.1475 is 0.1475 m from the wall; P3 at y = -0.731314.
    assert!((PAPER_2D_WALL_DISTANCE_M - p.mics[0][0] - 0.1475).abs() < 1e-12);
    assert!((PAPER_2D_WALL_DISTANCE_M - p.propellers[1][0] - 0.731314).abs() < 1e-12);
    assert_eq!(Scene::paper_2d(true, false).sources.len(), 1);
    // DESIGN.md's lag formula at d = 0.3 m for a front prop: shorter than 2d/c.
    let lag = v.echo_lag_s(0, 0, 0.3);
    assert!(lag < 0.6 / 343.0 && lag > 0.5 / 343.0, "{lag}");
}
