//! Hand-built WAV bytes: a RIFF header, a fmt chunk of any layout, extra chunks, a data chunk.

/// A 16-byte PCMWAVEFORMAT fmt body (tag, channels, rate, block_align, bits).
pub fn fmt_pcm(tag: u16, channels: u16, rate: u32, block_align: u16, bits: u16) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&tag.to_le_bytes());
    b.extend_from_slice(&channels.to_le_bytes());
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&rate.wrapping_mul(u32::from(block_align)).to_le_bytes());
    b.extend_from_slice(&block_align.to_le_bytes());
    b.extend_from_slice(&bits.to_le_bytes());
    b
}

/// A 40-byte WAVEFORMATEXTENSIBLE fmt body: `container_bits` per sample, `valid_bits` of them
/// significant, sub-format 1 (PCM) or 3 (float).
pub fn fmt_extensible(
    channels: u16,
    rate: u32,
    container_bits: u16,
    valid_bits: u16,
    sub: u16,
) -> Vec<u8> {
    let mut b = fmt_pcm(0xFFFE, channels, rate, channels * container_bits / 8, container_bits);
    b.extend_from_slice(&22u16.to_le_bytes());
    b.extend_from_slice(&valid_bits.to_le_bytes());
    b.extend_from_slice(&3u32.to_le_bytes()); // channel mask: FL | FR
    b.extend_from_slice(&sub.to_le_bytes());
    // the rest of KSDATAFORMAT_SUBTYPE_PCM's GUID
    b.extend_from_slice(&[
        0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71,
    ]);
    b
}

/// One chunk: id, size, body, and the pad byte an odd size needs.
pub fn chunk(id: &[u8; 4], body: &[u8]) -> Vec<u8> {
    let mut c = id.to_vec();
    c.extend_from_slice(&(body.len() as u32).to_le_bytes());
    c.extend_from_slice(body);
    if body.len() % 2 == 1 {
        c.push(0);
    }
    c
}

/// "RIFF" size "WAVE" followed by `chunks`.
pub fn riff(chunks: &[Vec<u8>]) -> Vec<u8> {
    let body: Vec<u8> = chunks.concat();
    let mut f = b"RIFF".to_vec();
    f.extend_from_slice(&(4 + body.len() as u32).to_le_bytes());
    f.extend_from_slice(b"WAVE");
    f.extend_from_slice(&body);
    f
}

/// Test tone: channel c, sample i, amplitude below 0.9.
pub fn tone(c: usize, i: usize) -> f64 {
    0.85 * ((i * (c + 2)) as f64 * 0.021).sin()
}
