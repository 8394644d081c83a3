//! The propeller-noise recordings the defaults use, embedded in the binary (sim/data/propeller-noise,
//! MIT licence, provenance in its README): an installed binary needs no data folder.
//! `PROPSONAR_DATA_DIR` makes the simulator read files of the same names from a folder instead.

use std::path::{Path, PathBuf};

use propsonar_audio::{read_wav, read_wav_bytes, Wav, WavError};

/// Environment variable naming a folder to read the recordings from instead of the embedded copies.
pub const DATA_DIR_ENV: &str = "PROPSONAR_DATA_DIR";

/// The real recordings (MIT licence, LCAV crazyflie-audio) used as propeller sources: one motor per file.
pub const CRAZYFLIE_MOTOR_FILES: [&str; 4] = [
    "crazyflie-motor1-48k.wav",
    "crazyflie-motor2-48k.wav",
    "crazyflie-motor3-48k.wav",
    "crazyflie-motor4-48k.wav",
];

/// The embedded copies of [`CRAZYFLIE_MOTOR_FILES`], in the same order.
const EMBEDDED: [&[u8]; 4] = [
    include_bytes!("../data/propeller-noise/crazyflie-motor1-48k.wav"),
    include_bytes!("../data/propeller-noise/crazyflie-motor2-48k.wav"),
    include_bytes!("../data/propeller-noise/crazyflie-motor3-48k.wav"),
    include_bytes!("../data/propeller-noise/crazyflie-motor4-48k.wav"),
];

/// The folder [`propeller_noise_file`] names embedded recordings under (not a real directory).
pub const EMBEDDED_DIR: &str = "<built-in>";

/// Where recording `name` comes from: `$PROPSONAR_DATA_DIR/name` when the variable is set, else
/// `<built-in>/name`, which [`load_recording`] serves from the binary.
pub fn propeller_noise_file(name: &str) -> PathBuf {
    match std::env::var_os(DATA_DIR_ENV) {
        Some(dir) => PathBuf::from(dir).join(name),
        None => Path::new(EMBEDDED_DIR).join(name),
    }
}

/// Decodes the recording at `path`: an embedded one for `<built-in>/<name>` of a shipped file,
/// otherwise the file on disk.
pub fn load_recording(path: &Path) -> Result<Wav, WavError> {
    let embedded = path
        .strip_prefix(EMBEDDED_DIR)
        .ok()
        .and_then(|name| CRAZYFLIE_MOTOR_FILES.iter().position(|f| Path::new(f) == name));
    match embedded {
        Some(i) => read_wav_bytes(EMBEDDED[i], &path.display().to_string()),
        None => read_wav(path),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_embedded_recording_decodes_like_its_file() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data").join("propeller-noise");
        for name in CRAZYFLIE_MOTOR_FILES {
            let embedded = load_recording(&Path::new(EMBEDDED_DIR).join(name)).expect(name);
            assert_eq!(embedded.sample_rate_hz, 48_000, "{name}");
            assert_eq!(embedded.frames(), 240_000, "{name}: 5 s at 48 kHz");
            assert_eq!(embedded, read_wav(dir.join(name)).expect(name), "{name}");
        }
    }

    #[test]
    fn an_unknown_built_in_name_is_looked_up_on_disk_and_fails() {
        let err =
            load_recording(&Path::new(EMBEDDED_DIR).join("nope.wav")).expect_err("no such file");
        assert!(err.to_string().contains("nope.wav"), "{err}");
    }
}
