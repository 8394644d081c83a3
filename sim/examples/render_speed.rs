//! How fast the simulator renders: 4 recorded propellers, pink self-noise, wall moving, 10 ms blocks.
//! `cargo run --release -p propsonar-sim --example render_speed [seconds]`

use std::time::Instant;

use propsonar_sim::scene::PropellerSound;
use propsonar_sim::{Motion, NoiseColor, Scene, SimError, Simulator};

fn main() -> Result<(), SimError> {
    let seconds: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(100.0);
    let scene =
        Scene::paper_vehicle(&PropellerSound::Recorded).with_self_noise(NoiseColor::Pink, 20.0);
    let t0 = Instant::now();
    let mut sim = Simulator::new(scene, 1)?;
    let setup = t0.elapsed();
    let motion = Motion::Sine { centre_m: 1.0, amplitude_m: 0.5, period_s: 10.0 };
    let block = 441;
    let mut out = vec![vec![0f32; block]; sim.channels()];
    let blocks = (seconds * sim.sample_rate_hz() / block as f64) as usize;
    let t1 = Instant::now();
    for _ in 0..blocks {
        sim.render_block(&mut out, |t| motion.distance_m(t))?;
    }
    let render = t1.elapsed().as_secs_f64();
    println!(
        "{} paths, setup {:.2} s, rendered {seconds} s of audio in {render:.2} s ({:.0}x real time)",
        sim.path_count(),
        setup.as_secs_f64(),
        seconds / render
    );
    Ok(())
}
