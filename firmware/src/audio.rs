//! Audio framing: I2S slots from the DMA blocks -> per-mic f32 frames of the estimator's length
//! at the configured hop, with RMS level (dBFS) and clip counts per mic. Knows nothing of DMA or
//! of the estimator.

use propsonar_dsp::{Framer, Pushed};

/// I2S slot full scale: the mics send two's-complement samples left-justified in 32-bit slots.
const SLOT_FULL_SCALE: f32 = 2_147_483_648.0;
/// A sample at or above this magnitude (fraction of full scale, -0.009 dBFS) counts as clipped:
/// 24-bit mics top out at 0x7FFFFF00, just below full scale.
pub const CLIP_LEVEL: f32 = 0.999;
/// Longest frame the estimator accepts (propsonar-dsp: 512..=4096 samples, power of two).
pub const MAX_FRAME_LEN: usize = 2048;
/// Level reported for a silent frame (log of zero).
pub const SILENCE_DBFS: f32 = -150.0;

/// One I2S slot as a sample in [-1, 1).
pub fn slot_to_sample(slot: u32) -> f32 {
    slot as i32 as f32 / SLOT_FULL_SCALE
}

/// Levels of one assembled frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameLevels {
    /// RMS level per mic over the frame, dBFS (0 = front).
    pub rms_dbfs: [f32; 2],
    /// Clipped samples per mic in the new part of the frame (since the previous frame).
    pub clipped: [u32; 2],
}

/// Interleaved (front, rear) slots -> frames of `frame_len` samples per mic every `hop` samples
/// (the framing is propsonar-dsp's [`Framer`]), with each frame's levels and clip counts.
#[derive(Debug)]
pub struct FrameAssembler {
    framer: Framer<2, MAX_FRAME_LEN>,
    clipped: [u32; 2],
}

impl FrameAssembler {
    /// `frame_len` is clamped to 1..=MAX_FRAME_LEN and `hop` to at least 1.
    pub fn new(frame_len: usize, hop: usize) -> Self {
        FrameAssembler { framer: Framer::clamped(frame_len, hop), clipped: [0; 2] }
    }

    pub fn frame_len(&self) -> usize {
        self.framer.frame_len()
    }

    pub fn hop(&self) -> usize {
        self.framer.hop()
    }

    /// Forgets the partial frame (after lost audio, so no frame spans a gap).
    pub fn reset(&mut self) {
        self.framer.reset();
    }

    /// Feeds interleaved slots (an odd trailing slot is ignored); calls `on_frame` for every
    /// frame completed, with the front and rear samples and the frame's levels.
    pub fn push_slots(
        &mut self,
        slots: &[u32],
        mut on_frame: impl FnMut(&[f32], &[f32], FrameLevels),
    ) {
        let mut rest = slots;
        while rest.len() >= 2 {
            let (used, levels) = self.push_until_frame(rest);
            rest = rest.get(used..).unwrap_or_default();
            if let Some(levels) = levels {
                let [front, rear] = self.framer.frame();
                on_frame(front, rear, levels);
            }
        }
    }

    /// The per-sample loop: pushes slot pairs until a frame completes or the slots run out;
    /// returns the slots used and the completed frame's levels. Not inlined, so that the
    /// frame's consumer (the estimator) does not share its registers.
    #[inline(never)]
    fn push_until_frame(&mut self, slots: &[u32]) -> (usize, Option<FrameLevels>) {
        for (i, pair) in slots.chunks_exact(2).enumerate() {
            let (f, r) = (slot_to_sample(pair[0]), slot_to_sample(pair[1]));
            let pushed = self.framer.push_sample([f, r]);
            if pushed == Pushed::Skipped {
                continue;
            }
            self.clipped[0] += u32::from(f.abs() >= CLIP_LEVEL);
            self.clipped[1] += u32::from(r.abs() >= CLIP_LEVEL);
            if pushed == Pushed::Frame {
                let [front, rear] = self.framer.frame();
                let levels = FrameLevels {
                    rms_dbfs: [rms_dbfs(front), rms_dbfs(rear)],
                    clipped: core::mem::take(&mut self.clipped),
                };
                return (2 * (i + 1), Some(levels));
            }
        }
        (slots.len(), None)
    }
}

/// RMS level of `samples` in dB relative to full scale (a full-scale square wave is 0 dBFS).
pub fn rms_dbfs(samples: &[f32]) -> f32 {
    if samples.is_empty() {
        return SILENCE_DBFS;
    }
    let mean_sq = samples.iter().map(|&x| x * x).sum::<f32>() / samples.len() as f32;
    if mean_sq <= 0.0 {
        SILENCE_DBFS
    } else {
        (10.0 * libm::log10f(mean_sq)).max(SILENCE_DBFS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slot(x: f32) -> u32 {
        ((x * SLOT_FULL_SCALE) as i32) as u32
    }

    #[test]
    fn slots_convert_to_signed_fractions() {
        assert_eq!(slot_to_sample(0), 0.0);
        assert_eq!(slot_to_sample(0x8000_0000), -1.0);
        assert_eq!(slot_to_sample(0x4000_0000), 0.5);
        assert_eq!(slot_to_sample(0xC000_0000), -0.5);
        // A 24-bit sample of 1 LSB, left-justified.
        assert_eq!(slot_to_sample(0x0000_0100), 1.0 / 8_388_608.0);
    }

    #[test]
    fn frames_come_every_hop_with_the_right_samples() {
        let mut asm = FrameAssembler::new(8, 4);
        let slots: Vec<u32> =
            (0..20).flat_map(|i| [slot(i as f32 / 64.0), slot(-(i as f32) / 64.0)]).collect();
        let mut frames = Vec::new();
        asm.push_slots(&slots, |f, r, _| frames.push((f.to_vec(), r.to_vec())));
        // samples 0..8, 4..12, 8..16, 12..20
        assert_eq!(frames.len(), 4);
        for (k, (f, r)) in frames.iter().enumerate() {
            for (j, (&a, &b)) in f.iter().zip(r).enumerate() {
                let i = (4 * k + j) as f32;
                assert_eq!(a, i / 64.0);
                assert_eq!(b, -i / 64.0);
            }
        }
    }

    #[test]
    fn hop_longer_than_frame_skips_and_split_pushes_agree() {
        let slots: Vec<u32> = (0..40).flat_map(|i| [slot(i as f32 / 64.0), 0]).collect();
        let mut whole = Vec::new();
        FrameAssembler::new(4, 6).push_slots(&slots, |f, _, _| whole.push(f.to_vec()));
        // frames start at 0, 6, ..., 36 (36..40 is the last one that completes)
        assert_eq!(whole.len(), 7);
        for (k, f) in whole.iter().enumerate() {
            assert_eq!(f[0], (6 * k) as f32 / 64.0);
            assert_eq!(f[3], (6 * k + 3) as f32 / 64.0);
        }
        let mut split = Vec::new();
        let mut asm = FrameAssembler::new(4, 6);
        for chunk in slots.chunks(6) {
            asm.push_slots(chunk, |f, _, _| split.push(f.to_vec()));
        }
        assert_eq!(whole, split);
    }

    #[test]
    fn levels_and_clips_per_mic() {
        let mut asm = FrameAssembler::new(4, 4);
        // front: full-scale square wave (clips), rear: 0.1 amplitude square wave.
        let slots: Vec<u32> = (0..4)
            .flat_map(|i| {
                let s = if i % 2 == 0 { 1.0 } else { -1.0 };
                [if s > 0.0 { i32::MAX as u32 } else { i32::MIN as u32 }, slot(0.1 * s)]
            })
            .collect();
        let mut got = None;
        asm.push_slots(&slots, |_, _, l| got = Some(l));
        let l = got.expect("one frame");
        assert_eq!(l.clipped, [4, 0]);
        assert!(l.rms_dbfs[0].abs() < 0.01, "{}", l.rms_dbfs[0]);
        assert!((l.rms_dbfs[1] + 20.0).abs() < 0.01, "{}", l.rms_dbfs[1]);
        assert_eq!(rms_dbfs(&[0.0; 8]), SILENCE_DBFS);
    }
}
