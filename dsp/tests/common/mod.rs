//! Shared test helpers: a seeded analytic two-mic scene (exact image source, fractional delays)
//! and small numeric utilities. Each integration test includes what it needs with `mod common;`.
#![allow(dead_code)]

pub mod scene;

/// Seed of every random signal in these tests (printed by the failing assertions).
pub const SEED: u64 = 0x5EED_2026;
