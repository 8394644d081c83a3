//! The simulator against closed-form propagation: one image source's delay and amplitude at each
//! mic (static), and a vehicle moving at constant speed (retarded-time delays), both compared
//! sample by sample with a direct evaluation of the windowed-sinc interpolator.

use propsonar_sim::fractional_delay::{windowed_sinc, CUTOFF, KAISER_BETA, TAPS};
use propsonar_sim::{Mic, Motion, Reflection, Scene, SignalModel, Simulator, Source};

const FS: f64 = 44_100.0;
const C: f64 = 343.0;

/// Band-limited unit impulse centred at `centre` (samples), evaluated at integer sample `n`,
/// normalised like the simulator's kernels (unit DC gain).
fn kernel_at(n: f64, centre: f64) -> f64 {
    let x = n - centre;
    if x.abs() >= TAPS as f64 / 2.0 {
        return 0.0;
    }
    let frac = centre - centre.floor();
    let norm: f64 = (0..TAPS)
        .map(|j| {
            windowed_sinc(j as f64 - (TAPS as f64 / 2.0 - 1.0) - frac, CUTOFF, TAPS, KAISER_BETA)
        })
        .sum();
    windowed_sinc(x, CUTOFF, TAPS, KAISER_BETA) / norm
}

fn scene(mics: &[[f64; 3]], source: [f64; 3], impulses: Vec<f64>, wall: f64) -> Scene {
    Scene {
        sample_rate_hz: FS,
        sound_speed_m_s: C,
        mics: mics
            .iter()
            .map(|&position_m| Mic { position_m, gain_db: 0.0, timing_offset_s: 0.0 })
            .collect(),
        sources: vec![Source {
            position_m: source,
            signal: SignalModel::Impulses(impulses),
            level: 1.0,
        }],
        wall: Some(Reflection::Constant(wall)),
        planes: vec![],
        image_order: 1,
        ambient: vec![],
        self_noise: None,
        actuator: None,
        output_rms: None,
        reference_wall_distance_m: 1.0,
        wall_distance_range_m: (0.01, 10.0),
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[test]
fn static_image_source_delay_and_amplitude_at_each_mic() {
    let mics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]];
    let prop = [-0.3575, 0.16, 0.02];
    let d = 0.437;
    let reflection = 0.8;
    let t_emit = 0.0213;
    let mut sim = Simulator::new(scene(&mics, prop, vec![t_emit], reflection), 7).expect("scene");
    let out = sim.render(&Motion::Constant(d), 0.05).expect("render");
    let image = [2.0 * d - prop[0], prop[1], prop[2]];
    let k_emit = (t_emit * FS).round();
    let mut peak = 0.0f64;
    let mut worst = 0.0f64;
    for (m, mic) in mics.iter().enumerate() {
        let (r_direct, r_image) = (dist(prop, *mic), dist(image, *mic));
        for (n, &y) in out[m].iter().enumerate() {
            let n = n as f64;
            let expected = kernel_at(n, k_emit + r_direct / C * FS) / r_direct
                + reflection * kernel_at(n, k_emit + r_image / C * FS) / r_image;
            peak = peak.max(expected.abs());
            worst = worst.max((f64::from(y) - expected).abs());
        }
    }
    // Error budget: phase quantisation (1/2048 sample) of a kernel with slope <= 3 per sample.
    assert!(
        peak > 1.5,
        "direct path amplitude 1/r = 2.5 (times the sampled kernel) expected, got {peak}"
    );
    assert!(worst < 3e-3 * peak, "max error {worst} vs peak {peak}");
}

#[test]
fn moving_vehicle_delays_follow_retarded_time() {
    // One mic and one source on the axis; the vehicle approaches the wall at v.
    let mic = [0.0075, 0.0, 0.0];
    let a = -0.3575;
    let (d0, v) = (1.2, 3.0);
    let emissions = [0.010, 0.030, 0.055];
    let mut sim =
        Simulator::new(scene(&[mic], [a, 0.0, 0.0], emissions.to_vec(), 1.0), 1).expect("scene");
    let motion = Motion::Ramp { from_m: d0, to_m: d0 - v * 0.1, duration_s: 0.1 };
    let out = sim.render(&motion, 0.08).expect("render");
    let m = mic[0];
    let mut peak = 0.0f64;
    let mut worst = 0.0f64;
    for (n, &y) in out[0].iter().enumerate() {
        let t = n as f64 / FS;
        // Direct: source and mic move together through still air: t - t_e = (m - a) / (c - v).
        let te_direct = t - (m - a) / (C - v);
        // Echo: c (t - t_e) = 2 d0 - a - m - v (t_e + t)  =>  t_e = ((c + v) t - 2 d0 + a + m) / (c - v).
        let te_echo = ((C + v) * t - 2.0 * d0 + a + m) / (C - v);
        let mut expected = 0.0;
        for &te in &emissions {
            let k = (te * FS).round();
            expected += kernel_at(te_direct * FS, k) / (C * (t - te_direct));
            expected += kernel_at(te_echo * FS, k) / (C * (t - te_echo));
        }
        peak = peak.max(expected.abs());
        worst = worst.max((f64::from(y) - expected).abs());
    }
    assert!(peak > 2.0);
    assert!(worst < 3e-3 * peak, "max error {worst} vs peak {peak}");
}

#[test]
fn static_delay_differs_from_moving_one() {
    // The same emission rendered static vs moving must differ by the closed-form shift (guards
    // against a renderer that ignores motion).
    let mic = [0.0075, 0.0, 0.0];
    let render = |motion: Motion| {
        let mut sim =
            Simulator::new(scene(&[mic], [-0.3575, 0.0, 0.0], vec![0.03], 1.0), 1).expect("scene");
        sim.render(&motion, 0.05).expect("render")
    };
    let still = render(Motion::Constant(1.11));
    let moving = render(Motion::Ramp { from_m: 1.2, to_m: 0.9, duration_s: 0.1 });
    let echo_peak = |x: &[f32]| {
        let from = (0.03 * FS) as usize + 100;
        (from..x.len()).max_by(|&i, &j| x[i].abs().total_cmp(&x[j].abs())).unwrap_or(0)
    };
    assert_ne!(echo_peak(&still[0]), echo_peak(&moving[0]));
}
