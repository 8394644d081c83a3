//! Shared test helpers: a seeded analytic two-mic scene (exact image source, fractional delays)
//! (scene.rs), naive DFTs (naive.rs) and the f64 reference pipelines (reference.rs).

pub mod naive;
pub mod reference;
pub mod scene;

/// Seed of every random signal in these tests (printed by the failing assertions).
pub const SEED: u64 = 0x5EED_2026;
