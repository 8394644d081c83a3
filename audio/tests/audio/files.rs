//! WAV round trips (16/24-bit PCM, f32, several channels), block-by-block reading, WAV errors.

use propsonar_audio::{read_wav, write_wav, SampleFormat, WavError, WavStream};

#[test]
fn wav_round_trip_every_format_and_channel_count() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (format, tolerance) in [
        (SampleFormat::Pcm16, 1.0 / 65536.0),
        (SampleFormat::Pcm24, 1.0 / 16.7e6),
        (SampleFormat::Float32, 0.0),
    ] {
        for channels in [1usize, 2, 5] {
            let data: Vec<Vec<f32>> = (0..channels)
                .map(|c| (0..1000).map(|i| ((i * (c + 3)) as f32 * 0.01).sin() * 0.9).collect())
                .collect();
            let path = dir.path().join(format!("{format:?}-{channels}.wav"));
            write_wav(&path, 48_000, &data, format).expect("write");
            let back = read_wav(&path).expect("read");
            assert_eq!(back.sample_rate_hz, 48_000);
            assert_eq!(back.channels.len(), channels);
            for (a, b) in data.iter().zip(&back.channels) {
                assert_eq!(a.len(), b.len());
                let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
                assert!(worst <= tolerance as f32, "{format:?} {channels}: {worst}");
            }
        }
    }
}

#[test]
fn wav_errors_are_typed() {
    let dir = tempfile::tempdir().expect("tempdir");
    assert!(matches!(read_wav(dir.path().join("missing.wav")), Err(WavError::Open { .. })));
    let junk = dir.path().join("junk.wav");
    std::fs::write(&junk, b"this is not a RIFF file at all").expect("write");
    assert!(matches!(read_wav(&junk), Err(WavError::Format { .. })));
    let ragged = [vec![0f32; 3], vec![0f32; 4]];
    assert!(matches!(
        write_wav(dir.path().join("x.wav"), 8000, &ragged, SampleFormat::Pcm16),
        Err(WavError::Shape { .. })
    ));
}

#[test]
fn wav_stream_blocks_of_any_size_give_the_whole_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data: Vec<Vec<f32>> = (0..3)
        .map(|c| (0..2500).map(|i| ((i * (c + 2)) as f32 * 0.013).cos() * 0.8).collect())
        .collect();
    for format in [SampleFormat::Pcm16, SampleFormat::Pcm24, SampleFormat::Float32] {
        let path = dir.path().join(format!("{format:?}.wav"));
        write_wav(&path, 44_100, &data, format).expect("write");
        let whole = read_wav(&path).expect("read");
        for block_frames in [1usize, 7, 1000, 2500, 10_000] {
            let mut stream = WavStream::open(&path).expect("open");
            assert_eq!((stream.channels(), stream.frames()), (3, 2500));
            let mut got = vec![Vec::new(); 3];
            let mut block = Vec::new();
            loop {
                let n = stream.read_block(&mut block, block_frames).expect("block");
                if n == 0 {
                    break;
                }
                assert!(n <= block_frames);
                assert!(block.iter().all(|c| c.len() == n));
                got.iter_mut().zip(&block).for_each(|(g, b)| g.extend_from_slice(b));
            }
            assert_eq!(got, whole.channels, "{format:?} in blocks of {block_frames}");
        }
    }
}

#[test]
fn wav_stream_reports_a_truncated_data_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = vec![vec![0.25f32; 4000]; 2];
    // 16-bit (fast path) and 24-bit (general integer path) are decoded by different code.
    for format in [SampleFormat::Pcm16, SampleFormat::Pcm24] {
        let path = dir.path().join(format!("cut-{format:?}.wav"));
        write_wav(&path, 48_000, &data, format).expect("write");
        let bytes = std::fs::read(&path).expect("read bytes");
        std::fs::write(&path, &bytes[..bytes.len() - 3000]).expect("truncate");
        assert!(matches!(read_wav(&path), Err(WavError::Format { .. })), "{format:?}");
        // The data chunk's size is checked against the file's at open, before any sample.
        let err = WavStream::open(&path).expect_err("data chunk past the end of the file");
        let msg = err.to_string();
        assert!(matches!(err, WavError::Format { .. }), "{format:?}: {msg}");
        assert!(msg.contains("cut-") && msg.contains("data chunk claims"), "{msg}");
        // Read from a pipe (length unknown), the same bytes fail where the data runs out.
        let mut stream =
            propsonar_audio::AudioStream::wav(&bytes[..bytes.len() - 3000], "pipe", None)
                .expect("the header is intact");
        let mut block = Vec::new();
        let first = stream.read_block(&mut block, 1000).expect("the first block is whole");
        assert_eq!(first, 1000);
        let rest = (0..10).try_for_each(|_| stream.read_block(&mut block, 1000).map(|_| ()));
        assert!(matches!(rest, Err(WavError::Format { .. })), "{format:?}: {rest:?}");
    }
}

#[test]
fn wav_header_claiming_more_data_than_the_file_holds_is_a_format_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("liar.wav");
    write_wav(&path, 48_000, &[vec![0.5f32; 100], vec![0.5f32; 100]], SampleFormat::Pcm16)
        .expect("write");
    let mut bytes = std::fs::read(&path).expect("read bytes");
    // The data chunk's size field (canonical 44-byte header: "data" at 36, size at 40).
    assert_eq!(&bytes[36..40], b"data");
    bytes[40..44].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    std::fs::write(&path, &bytes).expect("write liar");
    assert!(matches!(read_wav(&path), Err(WavError::Format { .. })));
}
