//! Hop/frame assembly: samples in (interleaved or one slice per channel, any block sizes), full
//! `frame_len x CHANNELS` frames out every `hop` samples. Fixed-size state, no allocation; knows
//! nothing of sample formats, levels or the estimator.

/// Why a [`Framer`] cannot be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FramerError {
    /// `frame_len` is 0 or longer than the framer's `MAX_FRAME` (expected max, got).
    FrameLen {
        /// Longest frame this framer type holds.
        max: usize,
        /// What was asked for.
        got: usize,
    },
    /// `hop` is 0.
    Hop,
}

impl core::fmt::Display for FramerError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::FrameLen { max, got } => write!(f, "frame_len {got} must be in 1..={max}"),
            Self::Hop => f.write_str("hop must be at least 1 sample"),
        }
    }
}

impl core::error::Error for FramerError {}

/// What one pushed multi-channel sample did (see [`Framer::push_sample`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pushed {
    /// The sample falls in the gap between frames (hop > frame_len) and was dropped.
    Skipped,
    /// The sample was stored; no frame is complete yet.
    Stored,
    /// The sample was stored and completed a frame: read it with [`Framer::frame`] before the next push.
    Frame,
}

/// Collects `CHANNELS` channels into frames of `frame_len <= MAX_FRAME` samples, one every `hop`
/// samples: hop < frame_len overlaps frames, hop > frame_len skips the samples in between.
/// Frame `k` holds samples `k * hop .. k * hop + frame_len` of the stream, whatever the block sizes.
#[derive(Clone)]
pub struct Framer<const CHANNELS: usize, const MAX_FRAME: usize> {
    buf: [[f32; MAX_FRAME]; CHANNELS],
    frame_len: usize,
    hop: usize,
    /// Samples of the current frame stored so far (per channel).
    filled: usize,
    /// Samples still to drop before the next frame starts.
    skip: usize,
    /// The buffer holds a complete frame that the next push must first advance past.
    ready: bool,
    /// Frames completed since construction (or the last reset).
    frames: usize,
}

impl<const CHANNELS: usize, const MAX_FRAME: usize> core::fmt::Debug
    for Framer<CHANNELS, MAX_FRAME>
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Framer")
            .field("channels", &CHANNELS)
            .field("frame_len", &self.frame_len)
            .field("hop", &self.hop)
            .field("filled", &self.filled)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl<const CHANNELS: usize, const MAX_FRAME: usize> Framer<CHANNELS, MAX_FRAME> {
    /// A framer of `frame_len` samples (1..=MAX_FRAME) every `hop` (>= 1) samples.
    pub fn new(frame_len: usize, hop: usize) -> Result<Self, FramerError> {
        if frame_len == 0 || frame_len > MAX_FRAME {
            return Err(FramerError::FrameLen { max: MAX_FRAME, got: frame_len });
        }
        if hop == 0 {
            return Err(FramerError::Hop);
        }
        Ok(Self::clamped(frame_len, hop))
    }

    /// Like [`Framer::new`] but never fails: `frame_len` is clamped to 1..=MAX_FRAME, `hop` to >= 1.
    pub fn clamped(frame_len: usize, hop: usize) -> Self {
        const { assert!(MAX_FRAME > 0, "a Framer needs MAX_FRAME >= 1") };
        Self {
            buf: [[0.0; MAX_FRAME]; CHANNELS],
            frame_len: frame_len.clamp(1, MAX_FRAME),
            hop: hop.max(1),
            filled: 0,
            skip: 0,
            ready: false,
            frames: 0,
        }
    }

    /// Samples per frame and channel.
    pub fn frame_len(&self) -> usize {
        self.frame_len
    }

    /// Samples from one frame's start to the next one's.
    pub fn hop(&self) -> usize {
        self.hop
    }

    /// Frames completed so far; frame `k` starts at stream sample `k * hop`.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Forgets the partial frame (after lost audio, so no frame spans a gap); the frame count and
    /// so the stream position restart at 0.
    pub fn reset(&mut self) {
        self.filled = 0;
        self.skip = 0;
        self.ready = false;
        self.frames = 0;
    }

    /// The last completed frame, one slice per channel (valid right after a push returned
    /// [`Pushed::Frame`] or called `on_frame`; otherwise a partial buffer).
    pub fn frame(&self) -> [&[f32]; CHANNELS] {
        core::array::from_fn(|c| &self.buf[c][..self.frame_len])
    }

    /// Feeds one sample per channel.
    pub fn push_sample(&mut self, sample: [f32; CHANNELS]) -> Pushed {
        self.advance_if_ready();
        if self.skip > 0 {
            self.skip -= 1;
            return Pushed::Skipped;
        }
        for (row, v) in self.buf.iter_mut().zip(sample) {
            row[self.filled] = v;
        }
        self.filled += 1;
        self.complete()
    }

    /// Feeds interleaved samples (`CHANNELS` per time step; a trailing partial step is ignored)
    /// and calls `on_frame` with every frame they complete.
    pub fn push_interleaved(
        &mut self,
        samples: &[f32],
        mut on_frame: impl FnMut([&[f32]; CHANNELS]),
    ) {
        for step in samples.chunks_exact(CHANNELS.max(1)) {
            let sample: [f32; CHANNELS] = core::array::from_fn(|c| step[c]);
            if self.push_sample(sample) == Pushed::Frame {
                on_frame(self.frame());
            }
        }
    }

    /// Feeds one slice per channel (the shortest slice's length is used: a longer channel's
    /// extra samples are dropped) and calls `on_frame` with every frame they complete.
    pub fn push_channels(
        &mut self,
        channels: [&[f32]; CHANNELS],
        mut on_frame: impl FnMut([&[f32]; CHANNELS]),
    ) {
        let len = channels.iter().map(|c| c.len()).min().unwrap_or(0);
        let mut at = 0;
        while at < len {
            self.advance_if_ready();
            if self.skip > 0 {
                let dropped = self.skip.min(len - at);
                self.skip -= dropped;
                at += dropped;
                continue;
            }
            let take = (self.frame_len - self.filled).min(len - at);
            for (row, ch) in self.buf.iter_mut().zip(&channels) {
                row[self.filled..self.filled + take].copy_from_slice(&ch[at..at + take]);
            }
            self.filled += take;
            at += take;
            if self.complete() == Pushed::Frame {
                on_frame(self.frame());
            }
        }
    }

    fn complete(&mut self) -> Pushed {
        if self.filled == self.frame_len {
            self.ready = true;
            self.frames += 1;
            Pushed::Frame
        } else {
            Pushed::Stored
        }
    }

    /// Moves past a completed frame: keeps its last `frame_len - hop` samples, or schedules the
    /// `hop - frame_len` samples to skip.
    fn advance_if_ready(&mut self) {
        if !self.ready {
            return;
        }
        self.ready = false;
        if self.hop >= self.frame_len {
            self.filled = 0;
            self.skip = self.hop - self.frame_len;
        } else {
            for row in &mut self.buf {
                row.copy_within(self.hop..self.frame_len, 0);
            }
            self.filled = self.frame_len - self.hop;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const RNG_SEED: u64 = 0x5EED_F4A3;

    /// Naive reference: frame k = channel[k * hop .. k * hop + n] of the whole signal.
    fn reference(signal: &[Vec<f32>; 2], n: usize, hop: usize) -> Vec<[Vec<f32>; 2]> {
        let len = signal[0].len();
        (0..)
            .map(|k| k * hop)
            .take_while(|s| s + n <= len)
            .map(|s| [signal[0][s..s + n].to_vec(), signal[1][s..s + n].to_vec()])
            .collect()
    }

    fn collect(frames: &mut Vec<[Vec<f32>; 2]>) -> impl FnMut([&[f32]; 2]) + '_ {
        |f| frames.push([f[0].to_vec(), f[1].to_vec()])
    }

    #[test]
    fn random_blocks_match_slice_windows() {
        let mut rng = ChaCha8Rng::seed_from_u64(RNG_SEED);
        for case in 0..200 {
            let n = rng.gen_range(1..=64);
            let hop = rng.gen_range(1..=2 * n);
            let len = rng.gen_range(0..600);
            let signal: [Vec<f32>; 2] =
                [(0..len).map(|i| i as f32).collect(), (0..len).map(|i| -(i as f32)).collect()];
            let want = reference(&signal, n, hop);
            let ctx = format!("seed {RNG_SEED:#x} case {case}: n {n} hop {hop} len {len}");

            let mut framer = Framer::<2, 64>::new(n, hop).expect("valid");
            let mut got = Vec::new();
            let mut at = 0;
            while at < len {
                let block = rng.gen_range(0..=3 * n).min(len - at);
                let (a, b) = (&signal[0][at..at + block], &signal[1][at..at + block]);
                framer.push_channels([a, b], collect(&mut got));
                at += block;
            }
            assert_eq!(got, want, "per-channel blocks, {ctx}");
            assert_eq!(framer.frames(), want.len(), "{ctx}");

            let interleaved: Vec<f32> =
                signal[0].iter().zip(&signal[1]).flat_map(|(&a, &b)| [a, b]).collect();
            let mut framer = Framer::<2, 64>::new(n, hop).expect("valid");
            let mut got = Vec::new();
            let mut at = 0;
            while at < interleaved.len() {
                // odd block sizes split a time step across pushes only at step boundaries here:
                // the framer ignores a trailing partial step, so blocks are whole steps.
                let block = 2 * rng.gen_range(0..=3 * n).min((interleaved.len() - at) / 2);
                framer.push_interleaved(&interleaved[at..at + block], collect(&mut got));
                at += block;
            }
            assert_eq!(got, want, "interleaved blocks, {ctx}");
        }
    }

    #[test]
    fn push_sample_reports_skips_and_frames() {
        let mut framer = Framer::<1, 8>::new(2, 3).expect("valid");
        let kinds: Vec<Pushed> = (0..7).map(|i| framer.push_sample([i as f32])).collect();
        use Pushed::*;
        assert_eq!(kinds, [Stored, Frame, Skipped, Stored, Frame, Skipped, Stored]);
        assert_eq!(framer.frames(), 2);
    }

    #[test]
    fn reset_drops_the_partial_frame() {
        let mut framer = Framer::<1, 8>::new(4, 2).expect("valid");
        let mut got = Vec::new();
        framer.push_channels([&[1.0, 2.0, 3.0]], |f| got.push(f[0].to_vec()));
        framer.reset();
        framer.push_channels([&[5.0, 6.0, 7.0, 8.0]], |f| got.push(f[0].to_vec()));
        assert_eq!(got, [vec![5.0, 6.0, 7.0, 8.0]]);
    }

    #[test]
    fn unequal_channels_use_the_shortest() {
        let mut framer = Framer::<2, 8>::new(2, 2).expect("valid");
        let mut got = Vec::new();
        framer.push_channels([&[1.0, 2.0, 3.0], &[4.0, 5.0]], |f| got.push(f[0].to_vec()));
        assert_eq!(got, [vec![1.0, 2.0]]);
    }

    #[test]
    fn bad_lengths_are_errors() {
        assert_eq!(Framer::<2, 8>::new(9, 1).err(), Some(FramerError::FrameLen { max: 8, got: 9 }));
        assert_eq!(Framer::<2, 8>::new(0, 1).err(), Some(FramerError::FrameLen { max: 8, got: 0 }));
        assert_eq!(Framer::<2, 8>::new(8, 0).err(), Some(FramerError::Hop));
    }
}
