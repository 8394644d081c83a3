//! Building and rendering the evaluation's scenes: the paper vehicle with a propeller sound and a
//! named condition, following a motion, plus the estimator configurations that are compared.

use propsonar_dsp::{EstimatorConfig, Extraction, Geometry, Method};
use propsonar_sim::scene::PropellerSound;
use propsonar_sim::{Motion, Scene, SimError, Simulator};

use super::conditions::{apply_noise_spec, condition_spec};

/// The propeller sounds of the distance test.
pub const SOURCES: [&str; 3] = ["white", "propeller", "recorded"];

/// The four (method, extraction) pairs of the distance test, labelled "beam/tracked" etc.
pub const METHODS: [(Method, Extraction); 4] = [
    (Method::Beam, Extraction::Tracked),
    (Method::Beam, Extraction::Paper),
    (Method::Channel, Extraction::Tracked),
    (Method::Channel, Extraction::Paper),
];

/// "beam/tracked" etc.
pub fn method_label(m: Method, x: Extraction) -> String {
    format!("{m}/{x}")
}

/// The sound for a source name of [`SOURCES`].
pub fn sound(name: &str) -> PropellerSound {
    match name {
        "white" => PropellerSound::White,
        "recorded" => PropellerSound::Recorded,
        _ => PropellerSound::Synthetic(Default::default()),
    }
}

/// The paper vehicle with `source` sound under condition `condition` (a name of
/// [`super::conditions::CONDITIONS`] or "clean").
pub fn scene(source: &str, condition: &str) -> Result<Scene, String> {
    let spec = condition_spec(condition).ok_or_else(|| format!("unknown condition {condition}"))?;
    apply_noise_spec(Scene::paper_vehicle(&sound(source)), spec)
}

/// Renders `duration_s` of `scene` along `motion`: (front, rear).
pub fn render(
    scene: Scene,
    seed: u64,
    motion: &Motion,
    duration_s: f64,
) -> Result<[Vec<f32>; 2], SimError> {
    let mut sim = Simulator::new(scene, seed)?;
    let mut out = sim.render(motion, duration_s)?;
    let rear = out.pop().unwrap_or_default();
    let front = out.pop().unwrap_or_default();
    Ok([front, rear])
}

/// The estimator config for the paper vehicle at 44.1 kHz with this method and extraction.
pub fn config(method: Method, extraction: Extraction) -> EstimatorConfig {
    EstimatorConfig { method, extraction, ..EstimatorConfig::default() }
}

/// The estimator's geometry of the paper vehicle.
pub fn geometry() -> Geometry {
    Geometry::paper_vehicle()
}

/// A seed from the indices of a job (fixed, so every run of the eval renders the same audio).
pub fn seed(parts: &[usize]) -> u64 {
    parts
        .iter()
        .fold(0x5eed_u64, |h, &p| h.wrapping_mul(0x100_0000_01b3).wrapping_add(p as u64 + 1))
}
