//! Shared test helpers: a seeded analytic two-mic scene (exact image source, fractional delays)
//! (scene.rs), naive DFTs (naive.rs) and the f64 reference pipelines (reference.rs).

pub mod naive;
pub mod reference;
pub mod scene;

/// Seed of every random signal in these tests (printed by the failing assertions).
pub const SEED: u64 = 0x5EED_2026;

/// DESIGN.md's geometry file example (the paper's pair and two propellers).
#[cfg(feature = "serde")]
pub const DESIGN_GEOMETRY: &str = r#"
sound_speed_m_s = 343.0
mics = [[0.0075, 0.0, 0.0], [-0.0075, 0.0, 0.0]]   # ch0 = front (wall side), ch1 = rear
[[propeller]]
position = [-0.3575, -0.16, 0.0]
[[propeller]]
position = [-0.3575, 0.16, 0.0]
"#;
