//! What can go wrong reading or writing audio; every `Display` is one line naming the file.

use std::path::PathBuf;

/// An audio read or write failure.
#[derive(Debug, thiserror::Error)]
pub enum WavError {
    /// The file does not exist or cannot be opened (or created).
    #[error("cannot open {}: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bytes are not a WAV file this reader can decode, or are cut short.
    #[error("{}: not a readable WAV file ({reason})", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, in one line.
        reason: String,
    },
    /// A well-formed file in a sample encoding this crate does not decode (e.g. 64-bit float).
    #[error("{}: unsupported sample format ({what})", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// The encoding, e.g. "64-bit float".
        what: String,
    },
    /// Reading failed for another reason than the end of the data.
    #[error("{}: read error: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Channels passed to a writer are empty, too many or of different lengths.
    #[error("cannot write {}: {reason}", path.display())]
    Shape {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The encoder failed (disk full, file too large for WAV).
    #[error("cannot write {}: {reason}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The encoder's message.
        reason: String,
    },
    /// A sound card could not be listed, opened or read (feature `cpal`).
    #[error("sound card: {reason}")]
    Device {
        /// What went wrong, in one line.
        reason: String,
    },
}
