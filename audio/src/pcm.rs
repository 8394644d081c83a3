//! Sample layouts (integer or float, container size, valid bits) and their decoding from
//! interleaved little-endian bytes into one f32 vector per channel. No I/O.

/// Integer PCM or IEEE float.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleKind {
    /// Two's-complement integers (unsigned with offset 128 in 1-byte containers).
    Int,
    /// IEEE 754 single precision.
    Float,
}

/// How one sample is stored: `valid_bits` of `kind` in a container of `container_bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Integer or float.
    pub kind: SampleKind,
    /// Bytes per sample in the data (block_align / channels): 1..=4.
    pub container_bytes: usize,
    /// Significant bits (<= 8 x container_bytes).
    pub valid_bits: u16,
}

/// Where the valid bits sit in a container wider than them. The WAVE_FORMAT_EXTENSIBLE rule is
/// the most significant bits (zero padding below); hound writes 24 bits in 4 bytes in the least
/// significant ones. Found from the first block with a non-zero sample, then checked on every block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Justify {
    /// Not known yet (only zeros so far, or the container has no padding).
    #[default]
    Unknown,
    /// Valid bits at the top, padding bits zero.
    Left,
    /// Valid bits at the bottom, bits above them zero or a sign extension.
    Right,
}

impl Layout {
    /// 16-bit integers in 2 bytes.
    pub const PCM16: Layout = Layout { kind: SampleKind::Int, container_bytes: 2, valid_bits: 16 };
    /// 32-bit integers in 4 bytes.
    pub const PCM32: Layout = Layout { kind: SampleKind::Int, container_bytes: 4, valid_bits: 32 };
    /// 32-bit floats.
    pub const FLOAT32: Layout =
        Layout { kind: SampleKind::Float, container_bytes: 4, valid_bits: 32 };

    fn padding_bits(&self) -> u32 {
        (8 * self.container_bytes as u32).saturating_sub(u32::from(self.valid_bits))
    }
}

/// Decodes `frames` interleaved frames of `channels` samples from `bytes` (exactly
/// `frames x channels x container_bytes` long) into `block` (one vector per channel, resized to
/// `frames`). Fails with a one-line reason when padded containers break their justification.
pub fn decode(
    bytes: &[u8],
    layout: Layout,
    channels: usize,
    frames: usize,
    justify: &mut Justify,
    scratch: &mut Vec<i32>,
    block: &mut [Vec<f32>],
) -> Result<(), String> {
    let width = layout.container_bytes;
    let frame = channels * width;
    match (layout.kind, width, layout.valid_bits) {
        (SampleKind::Int, 2, 16) => {
            let sample = |b: [u8; 2]| f32::from(i16::from_le_bytes(b)) * (1.0 / 32768.0);
            match block {
                [front, rear] => deinterleave_stereo::<2, 4>(bytes, frames, front, rear, sample),
                _ => deinterleave(bytes, frame, frames, block, sample),
            }
        }
        (SampleKind::Float, 4, 32) => {
            deinterleave(bytes, frame, frames, block, |b: [u8; 4]| f32::from_le_bytes(b))
        }
        (SampleKind::Float, _, _) => {
            return Err(format!("{}-bit float in {width}-byte containers", layout.valid_bits))
        }
        (SampleKind::Int, _, valid) => {
            scratch.clear();
            scratch.extend(bytes.chunks_exact(width).map(container_value));
            let pad = layout.padding_bits();
            if pad > 0 {
                check_justification(scratch, valid, pad, justify)?;
            }
            let right = *justify == Justify::Right;
            let scale = 1.0 / (1u64 << (valid - 1)) as f64;
            for (c, out) in block.iter_mut().enumerate() {
                out.clear();
                out.extend(scratch.iter().skip(c).step_by(channels).take(frames).map(|&raw| {
                    let v = if pad == 0 {
                        raw
                    } else if right {
                        // sign-extend the low `valid` bits
                        (raw << (32 - u32::from(valid))) >> (32 - u32::from(valid))
                    } else {
                        raw >> pad
                    };
                    (f64::from(v) * scale) as f32
                }));
            }
        }
    }
    Ok(())
}

/// One container as a signed integer: 1 byte is unsigned with offset 128, wider ones are
/// sign-extended two's complement.
fn container_value(b: &[u8]) -> i32 {
    match b.len() {
        1 => i32::from(b[0]) - 128,
        2 => i32::from(i16::from_le_bytes([b[0], b[1]])),
        3 => (i32::from_le_bytes([0, b[0], b[1], b[2]])) >> 8,
        _ => i32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

/// Settles `justify` on the first block with a non-zero sample and checks every block against it.
fn check_justification(
    raws: &[i32],
    valid: u16,
    pad: u32,
    justify: &mut Justify,
) -> Result<(), String> {
    let low_mask = ((1i64 << pad) - 1) as i32;
    let left_ok = || raws.iter().all(|&r| r & low_mask == 0);
    let right_ok = || raws.iter().all(|&r| matches!(r >> valid, 0 | -1));
    if *justify == Justify::Unknown && raws.iter().any(|&r| r != 0) {
        *justify = if left_ok() {
            Justify::Left
        } else if right_ok() {
            Justify::Right
        } else {
            return Err(format!(
                "{valid}-bit samples in {}-bit containers use both the padding bits above and below them",
                u32::from(valid) + pad
            ));
        };
        return Ok(());
    }
    let holds = match justify {
        Justify::Unknown => true,
        Justify::Left => left_ok(),
        Justify::Right => right_ok(),
    };
    if holds {
        Ok(())
    } else {
        Err(format!(
            "{valid}-bit samples in {}-bit containers change justification mid-file",
            u32::from(valid) + pad
        ))
    }
}

/// Two channels of `W`-byte samples in `F = 2 W`-byte frames (what `estimate` reads): fixed-size
/// frames, so no index check per sample.
fn deinterleave_stereo<const W: usize, const F: usize>(
    bytes: &[u8],
    frames: usize,
    front: &mut Vec<f32>,
    rear: &mut Vec<f32>,
    sample: impl Fn([u8; W]) -> f32,
) {
    let bytes = bytes.get(..frames * F).unwrap_or(bytes);
    for (c, out) in [front, rear].into_iter().enumerate() {
        out.clear();
        let at = if c == 0 { 0 } else { W };
        out.extend(bytes.chunks_exact(F).map(|f| {
            let mut b = [0u8; W];
            if let Some(frame) = f.first_chunk::<F>() {
                b.copy_from_slice(&frame[at..at + W]);
            }
            sample(b)
        }));
    }
}

/// Channel by channel: each output is cleared and extended from an exact-size iterator (no
/// zero-fill first: resizing to zeros and overwriting was 3 % of `propsonar estimate`).
fn deinterleave<const WIDTH: usize>(
    bytes: &[u8],
    frame: usize,
    frames: usize,
    block: &mut [Vec<f32>],
    sample: impl Fn([u8; WIDTH]) -> f32,
) {
    // Exactly `frames` frames (an exact-size slice: extend writes without a check per sample).
    let bytes = bytes.get(..frames * frame).unwrap_or(bytes);
    for (c, out) in block.iter_mut().enumerate() {
        out.clear();
        let at = c * WIDTH;
        out.extend(bytes.chunks_exact(frame).map(|f| {
            let mut b = [0u8; WIDTH];
            b.copy_from_slice(&f[at..at + WIDTH]);
            sample(b)
        }));
    }
}
