//! Hostile and broken headers (issue 15): a tiny file claiming 32767 channels, data chunks past
//! the end, odd chunk padding, missing or misplaced fmt chunks, bad block_align: each a typed,
//! one-line error naming the file, with no allocation sized from the header.

use propsonar_audio::{read_wav_bytes, AudioStream, WavError, MAX_CHANNELS, READ_BUDGET_BYTES};

use crate::common::{chunk, fmt_extensible, fmt_pcm, riff};

fn one_line_error(bytes: &[u8], name: &str, needle: &str) -> WavError {
    let err = read_wav_bytes(bytes, name).expect_err(needle);
    let msg = err.to_string();
    assert!(
        msg.contains(name) && msg.contains(needle) && !msg.contains('\n'),
        "'{msg}' should name '{needle}'"
    );
    err
}

#[test]
fn a_108_byte_file_claiming_32767_channels_is_refused_before_any_allocation() {
    let mut fmt = fmt_pcm(1, 32_767, 44_100, 65_534 / 2 * 2, 16);
    fmt[12..14].copy_from_slice(&65_534u16.to_le_bytes());
    let mut bytes = riff(&[chunk(b"fmt ", &fmt), chunk(b"data", &[0u8; 64])]);
    bytes.truncate(108);
    assert!(bytes.len() <= 108);
    let err = one_line_error(&bytes, "wide.wav", "32767 channels");
    assert!(matches!(err, WavError::Unsupported { .. }), "{err:?}");
}

#[test]
fn blocks_stay_within_the_byte_budget_whatever_is_asked() {
    let data = vec![0u8; 4 * MAX_CHANNELS * 5000];
    let bytes = riff(&[
        chunk(b"fmt ", &fmt_pcm(3, MAX_CHANNELS as u16, 48_000, 4 * MAX_CHANNELS as u16, 32)),
        chunk(b"data", &data),
    ]);
    let mut stream =
        AudioStream::wav(&bytes[..], "budget.wav", Some(bytes.len() as u64)).expect("valid");
    let mut block = Vec::new();
    let n = stream.read_block(&mut block, usize::MAX).expect("block");
    assert_eq!(n, READ_BUDGET_BYTES / (4 * MAX_CHANNELS));
    assert!(block.iter().all(|c| c.capacity() <= n.max(READ_BUDGET_BYTES / 4)));
}

#[test]
fn a_data_chunk_past_the_end_of_the_file_is_a_format_error_at_open() {
    let mut bytes =
        riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 16)), chunk(b"data", &[0u8; 400])]);
    let at = bytes.len() - 400 - 4;
    bytes[at..at + 4].copy_from_slice(&0x7FFF_0000u32.to_le_bytes());
    let err = one_line_error(&bytes, "long.wav", "data chunk claims 2147418112 bytes");
    assert!(matches!(err, WavError::Format { .. }));
}

#[test]
fn odd_chunks_are_padded_and_a_missing_pad_or_chunk_is_an_error() {
    let samples: Vec<u8> =
        [1000i16, -1000, 2000, -2000].iter().flat_map(|v| v.to_le_bytes()).collect();
    // A 3-byte LIST chunk (plus its pad byte) between fmt and data.
    let bytes = riff(&[
        chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 16)),
        chunk(b"LIST", b"abc"),
        chunk(b"data", &samples),
    ]);
    let wav = read_wav_bytes(&bytes, "odd.wav").expect("padded chunk skipped");
    assert_eq!(
        wav.channels,
        vec![vec![1000.0 / 32768.0, 2000.0 / 32768.0], vec![-1000.0 / 32768.0, -2000.0 / 32768.0]]
    );
    // The same chunk without its pad byte: the data chunk's id is read one byte late.
    let mut unpadded = riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 16))]);
    unpadded.extend_from_slice(b"LIST\x03\x00\x00\x00abc");
    unpadded.extend_from_slice(&chunk(b"data", &samples));
    assert!(read_wav_bytes(&unpadded, "unpadded.wav").is_err());
    // A chunk that claims more than the file holds.
    let mut big = riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 16))]);
    big.extend_from_slice(b"LIST\xff\xff\xff\x00");
    one_line_error(&big, "big.wav", "chunk 'LIST'");
}

#[test]
fn missing_or_misplaced_fmt_and_bad_fields_are_clear_errors() {
    let data = chunk(b"data", &[0u8; 16]);
    one_line_error(
        &riff(std::slice::from_ref(&data)),
        "nofmt.wav",
        "no fmt chunk before the data chunk",
    );
    one_line_error(&riff(&[chunk(b"LIST", b"xy")]), "empty.wav", "no fmt chunk");
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 16))]),
        "nodata.wav",
        "no data chunk",
    );
    one_line_error(b"RIFF\x04\x00\x00\x00WAVX", "notwave.wav", "no RIFF/WAVE header");
    one_line_error(b"RIF", "short.wav", "RIFF header");
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(1, 0, 48_000, 4, 16)), data.clone()]),
        "zero.wav",
        "0 channels",
    );
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 0, 4, 16)), data.clone()]),
        "rate.wav",
        "sample rate 0 Hz",
    );
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 5, 16)), data.clone()]),
        "align.wav",
        "block_align 5",
    );
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 24)), data.clone()]),
        "fit.wav",
        "24-bit samples do not fit",
    );
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 16)[..14]), data.clone()]),
        "tiny.wav",
        "fmt chunk of 14 bytes",
    );
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(2, 2, 48_000, 4, 16)), data.clone()]),
        "adpcm.wav",
        "format tag 0x0002",
    );
    one_line_error(
        &riff(&[chunk(b"fmt ", &fmt_pcm(3, 2, 48_000, 16, 64)), data.clone()]),
        "f64.wav",
        "64-bit float",
    );
    let mut ext = fmt_extensible(2, 48_000, 32, 16, 1);
    ext[14..16].copy_from_slice(&24u16.to_le_bytes());
    one_line_error(&riff(&[chunk(b"fmt ", &ext), data]), "ext.wav", "container of 24 bits");
}

#[test]
fn a_pipe_with_an_unknown_data_size_reads_to_the_end() {
    let samples: Vec<u8> = (0..10i16).flat_map(|v| (v * 100).to_le_bytes()).collect();
    let mut bytes =
        riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, 48_000, 4, 16)), chunk(b"data", &samples)]);
    let at = bytes.len() - samples.len() - 4;
    bytes[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    bytes.push(0x55); // a trailing partial frame is dropped
    let mut stream = AudioStream::wav(&bytes[..], "pipe", None).expect("streaming header");
    assert_eq!(stream.frames(), 0, "length unknown");
    let mut block = Vec::new();
    assert_eq!(stream.read_block(&mut block, 100).expect("block"), 5);
    assert_eq!(block[1][4], 900.0 / 32768.0);
    assert_eq!(stream.read_block(&mut block, 100).expect("end"), 0);
}
