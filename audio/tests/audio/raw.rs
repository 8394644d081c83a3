//! Raw interleaved PCM (what `arecord -f S16_LE` pipes): s16le, s32le and f32le into channels.

use propsonar_audio::{AudioStream, RawFormat, WavError};

#[test]
fn raw_formats_decode_interleaved_samples() {
    let s16: Vec<u8> =
        [16384i16, -16384, 8192, -8192].iter().flat_map(|v| v.to_le_bytes()).collect();
    let s32: Vec<u8> = [1i32 << 30, -(1 << 30), 1 << 29, -(1 << 29)]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let f32le: Vec<u8> = [0.5f32, -0.5, 0.25, -0.25].iter().flat_map(|v| v.to_le_bytes()).collect();
    for (format, bytes) in
        [(RawFormat::S16Le, s16), (RawFormat::S32Le, s32), (RawFormat::F32Le, f32le)]
    {
        let mut stream = AudioStream::raw(&bytes[..], "<stdin>", format, 2, 48_000).expect("raw");
        assert_eq!((stream.channels(), stream.sample_rate_hz()), (2, 48_000));
        let mut block = Vec::new();
        assert_eq!(stream.read_block(&mut block, 1).expect("one frame"), 1);
        assert_eq!(block, vec![vec![0.5], vec![-0.5]], "{format:?}");
        assert_eq!(stream.read_block(&mut block, 10).expect("the rest"), 1);
        assert_eq!(block, vec![vec![0.25], vec![-0.25]], "{format:?}");
        assert_eq!(stream.read_block(&mut block, 10).expect("end"), 0);
    }
    assert_eq!("S16_LE".parse::<RawFormat>(), Ok(RawFormat::S16Le));
    assert!("mp3".parse::<RawFormat>().is_err());
}

#[test]
fn raw_streams_refuse_absurd_channel_counts_and_rates() {
    let empty: &[u8] = &[];
    assert!(matches!(
        AudioStream::raw(empty, "-", RawFormat::S16Le, 0, 48_000),
        Err(WavError::Unsupported { .. })
    ));
    assert!(matches!(
        AudioStream::raw(empty, "-", RawFormat::S16Le, 65, 48_000),
        Err(WavError::Unsupported { .. })
    ));
    assert!(matches!(
        AudioStream::raw(empty, "-", RawFormat::S16Le, 2, 0),
        Err(WavError::Format { .. })
    ));
}
