//! Streaming: the output is bit-identical whatever the block sizes, and deterministic per seed.

use propsonar_sim::propeller::PropellerParams;
use propsonar_sim::scene::PropellerSound;
use propsonar_sim::{ActuatorNoise, Motion, NoiseColor, Reflection, Scene, SignalModel, Simulator};

/// Everything switched on: synthetic props, pink self-noise, ambient source, floor, soft shelf
/// wall, second-order images, mic mismatch, actuator noise, moving vehicle.
fn busy_scene() -> Scene {
    let mut s = Scene::paper_vehicle(&PropellerSound::Synthetic(PropellerParams::default()))
        .with_self_noise(NoiseColor::Pink, 10.0)
        .with_ambient([-1.0, 1.5, -0.3], SignalModel::Pink, 0.0)
        .with_floor(1.0, Reflection::Constant(0.9))
        .with_wall_reflection(Reflection::Shelf { low: 0.9, high: 0.5, corner_hz: 2000.0 })
        .with_mic_mismatch(1.0, 3e-6)
        .with_actuator(ActuatorNoise::arm_mount(-6.0));
    s.image_order = 2;
    s
}

fn motion() -> Motion {
    Motion::Sine { centre_m: 0.6, amplitude_m: 0.3, period_s: 0.4 }
}

fn render_in_blocks(seed: u64, sizes: &[usize], total: usize) -> Vec<Vec<f32>> {
    let mut sim = Simulator::new(busy_scene(), seed).expect("scene");
    let m = motion();
    let mut out = vec![Vec::new(); sim.channels()];
    let mut done = 0;
    let mut i = 0;
    while done < total {
        let n = sizes[i % sizes.len()].min(total - done);
        let mut block = vec![vec![0f32; n]; sim.channels()];
        sim.render_block(&mut block, |t| m.distance_m(t)).expect("render");
        for (o, b) in out.iter_mut().zip(block) {
            o.extend(b);
        }
        done += n;
        i += 1;
    }
    out
}

#[test]
fn output_does_not_depend_on_block_size() {
    let total = 4410; // 0.1 s
    let reference = render_in_blocks(3, &[total], total);
    for sizes in [&[1usize][..], &[7, 1, 333], &[64], &[4096, 5], &[1000, 17, 2]] {
        let other = render_in_blocks(3, sizes, total);
        assert_eq!(reference, other, "block sizes {sizes:?}");
    }
    let energy: f64 = reference[0].iter().map(|&x| f64::from(x).powi(2)).sum();
    assert!(energy > 1.0, "scene rendered silence");
}

#[test]
fn seeded_and_deterministic() {
    let a = render_in_blocks(11, &[512], 4410);
    let b = render_in_blocks(11, &[512], 4410);
    let c = render_in_blocks(12, &[512], 4410);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn render_block_to_interpolates_towards_the_end_distance() {
    let mut sim = Simulator::new(Scene::paper_vehicle(&PropellerSound::White), 1).expect("scene");
    let mut block = vec![vec![0f32; 441]; 2];
    sim.render_block_to(&mut block, 0.5).expect("render");
    assert_eq!(sim.last_wall_distance_m(), Some(0.5));
    sim.render_block_to(&mut block, 0.6).expect("render");
    let last = sim.last_wall_distance_m().expect("rendered");
    assert!((last - 0.6).abs() < 1e-12, "{last}");
    assert!((sim.time_s() - 0.02).abs() < 1e-12);
}

#[test]
fn wrong_output_shape_is_an_error() {
    let mut sim = Simulator::new(Scene::paper_vehicle(&PropellerSound::White), 1).expect("scene");
    let mut three = vec![vec![0f32; 8]; 3];
    assert!(sim.render_block(&mut three, |_| 1.0).is_err());
    let mut ragged = vec![vec![0f32; 8], vec![0f32; 9]];
    assert!(sim.render_block(&mut ragged, |_| 1.0).is_err());
}
