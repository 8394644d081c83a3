//! Where the shared propeller-noise recordings live: `<repo>/../shared/data/propeller-noise/`.
//!
//! The repository root is found at compile time (this crate's parent directory); the environment
//! variable `PROPSONAR_DATA_DIR` overrides it.

use std::path::PathBuf;

/// Environment variable that overrides [`propeller_noise_dir`].
pub const DATA_DIR_ENV: &str = "PROPSONAR_DATA_DIR";

/// The real recordings (MIT licence, LCAV crazyflie-audio) used as propeller sources: one motor per file.
pub const CRAZYFLIE_MOTOR_FILES: [&str; 4] = [
    "crazyflie-motor1-48k.wav",
    "crazyflie-motor2-48k.wav",
    "crazyflie-motor3-48k.wav",
    "crazyflie-motor4-48k.wav",
];

/// The repository root (the directory holding the workspace Cargo.toml).
pub fn repo_root() -> PathBuf {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    manifest.parent().map(PathBuf::from).unwrap_or(manifest)
}

/// Directory with the propeller-noise WAVs: `$PROPSONAR_DATA_DIR` if set, else
/// `<repo>/../shared/data/propeller-noise`.
pub fn propeller_noise_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os(DATA_DIR_ENV) {
        return PathBuf::from(dir);
    }
    repo_root().join("..").join("shared").join("data").join("propeller-noise")
}

/// Full path of one recording in [`propeller_noise_dir`].
pub fn propeller_noise_file(name: &str) -> PathBuf {
    propeller_noise_dir().join(name)
}
