//! The recorded-frames fixture (fixtures/frames.bin): two-mic audio rendered on the host from
//! real propeller recordings with an exact wall echo (examples/make_fixture.rs). Read by the QEMU
//! harness and by the host run it is compared with.
//!
//! Layout, little-endian: b"PSFX", u32 version (1), u32 sample_rate_hz, u32 frame_len,
//! u32 frame_count, frame_count x f32 wall distance (m), then frame_count x frame_len interleaved
//! (front, rear) i16 samples.

const MAGIC: [u8; 4] = *b"PSFX";
const VERSION: u32 = 1;
const HEADER_BYTES: usize = 20;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixtureError {
    Magic,
    Version(u32),
    Length { expected: usize, got: usize },
}

/// A parsed fixture: views into the bytes.
#[derive(Debug, Clone, Copy)]
pub struct Fixture<'a> {
    pub sample_rate_hz: u32,
    pub frame_len: usize,
    pub frame_count: usize,
    distances: &'a [u8],
    samples: &'a [u8],
}

impl<'a> Fixture<'a> {
    pub fn parse(bytes: &'a [u8]) -> Result<Self, FixtureError> {
        if bytes.len() < HEADER_BYTES || bytes[..4] != MAGIC {
            return Err(FixtureError::Magic);
        }
        let word =
            |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        if word(4) != VERSION {
            return Err(FixtureError::Version(word(4)));
        }
        let (sample_rate_hz, frame_len, frame_count) =
            (word(8), word(12) as usize, word(16) as usize);
        let dist_bytes = 4 * frame_count;
        let sample_bytes = frame_count * frame_len * 2 * 2;
        let expected = HEADER_BYTES + dist_bytes + sample_bytes;
        if bytes.len() != expected {
            return Err(FixtureError::Length { expected, got: bytes.len() });
        }
        Ok(Fixture {
            sample_rate_hz,
            frame_len,
            frame_count,
            distances: &bytes[HEADER_BYTES..HEADER_BYTES + dist_bytes],
            samples: &bytes[HEADER_BYTES + dist_bytes..],
        })
    }

    /// True wall distance of frame `i` (m).
    pub fn wall_distance_m(&self, i: usize) -> f32 {
        let b = &self.distances[4 * i..4 * i + 4];
        f32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }

    /// Frame `i` as 32-bit I2S slots (16-bit samples left-justified, as the SAI delivers them),
    /// written into `slots` (length 2 * frame_len).
    pub fn frame_slots(&self, i: usize, slots: &mut [u32]) {
        let n = 2 * self.frame_len;
        let bytes = &self.samples[2 * n * i..2 * n * (i + 1)];
        for (s, b) in slots.iter_mut().zip(bytes.chunks_exact(2)) {
            *s = ((i16::from_le_bytes([b[0], b[1]]) as i32) << 16) as u32;
        }
    }
}

/// Writes a fixture (host tools); `frames` holds frame_count x frame_len interleaved samples.
#[cfg(any(test, feature = "std"))]
pub fn write(
    sample_rate_hz: u32,
    frame_len: usize,
    distances_m: &[f32],
    frames: &[i16],
) -> std::vec::Vec<u8> {
    let mut out =
        std::vec::Vec::with_capacity(HEADER_BYTES + 4 * distances_m.len() + 2 * frames.len());
    out.extend_from_slice(&MAGIC);
    for w in [VERSION, sample_rate_hz, frame_len as u32, distances_m.len() as u32] {
        out.extend_from_slice(&w.to_le_bytes());
    }
    for d in distances_m {
        out.extend_from_slice(&d.to_le_bytes());
    }
    for s in frames {
        out.extend_from_slice(&s.to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_rejections() {
        let frames: Vec<i16> = (0..2 * 4 * 3).map(|i| i as i16 * 1000 - 9000).collect();
        let bytes = write(48_000, 4, &[0.5, 1.0, 1.5], &frames);
        let fx = Fixture::parse(&bytes).expect("valid");
        assert_eq!((fx.sample_rate_hz, fx.frame_len, fx.frame_count), (48_000, 4, 3));
        assert_eq!(fx.wall_distance_m(2), 1.5);
        let mut slots = [0u32; 8];
        fx.frame_slots(1, &mut slots);
        assert_eq!(slots[0] as i32, i32::from(frames[8]) << 16);
        assert_eq!(slots[7] as i32, i32::from(frames[15]) << 16);
        assert_eq!(
            Fixture::parse(&bytes[..bytes.len() - 1]).err(),
            Some(FixtureError::Length { expected: bytes.len(), got: bytes.len() - 1 })
        );
        assert_eq!(Fixture::parse(b"nope").err(), Some(FixtureError::Magic));
    }
}
