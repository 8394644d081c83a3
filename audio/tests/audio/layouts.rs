//! The reader against real writers: every layout hound writes (8/16/24/32-bit int, f32, 24 bits
//! in 4-byte containers, 1-3 channels, so both PCMWAVEFORMAT and WAVEFORMATEXTENSIBLE headers),
//! sox's layouts when sox is installed, and hand-built padded containers (issue 15).

use std::path::Path;
use std::process::Command;

use propsonar_audio::{read_wav, read_wav_bytes};

use crate::common::{chunk, fmt_extensible, fmt_pcm, riff, tone};

const FRAMES: usize = 600;
const RATE_HZ: u32 = 48_000;

/// Writes `tone` with hound in `spec` (`bytes` per container when given) and checks every sample.
fn check_hound(path: &Path, spec: hound::WavSpec, bytes: Option<u16>) {
    let bits = spec.bits_per_sample;
    let mut w = match bytes {
        None => hound::WavWriter::create(path, spec).expect("create"),
        Some(b) => {
            let file = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
            let ex = hound::WavSpecEx { spec, bytes_per_sample: b };
            hound::WavWriter::new_with_spec_ex(file, ex).expect("create ex")
        }
    };
    let full = (1i64 << (bits - 1)) as f64;
    for i in 0..FRAMES {
        for c in 0..usize::from(spec.channels) {
            match spec.sample_format {
                hound::SampleFormat::Float => w.write_sample(tone(c, i) as f32),
                hound::SampleFormat::Int => w.write_sample((tone(c, i) * full).round() as i32),
            }
            .expect("sample");
        }
    }
    w.finalize().expect("finalize");
    let ctx =
        format!("hound {bits}-bit {:?} x{} in {bytes:?} bytes", spec.sample_format, spec.channels);
    let wav = read_wav(path).unwrap_or_else(|e| panic!("{ctx}: {e}"));
    assert_eq!(
        (wav.sample_rate_hz, wav.channels.len(), wav.frames()),
        (RATE_HZ, usize::from(spec.channels), FRAMES),
        "{ctx}"
    );
    // half an LSB of the file, plus f32's own resolution (it matters for 32-bit integers)
    let lsb =
        if spec.sample_format == hound::SampleFormat::Float { 1e-7 } else { 0.5 / full + 1e-7 };
    for (c, ch) in wav.channels.iter().enumerate() {
        for (i, &v) in ch.iter().enumerate() {
            assert!(
                (f64::from(v) - tone(c, i)).abs() <= lsb,
                "{ctx}: ch {c} sample {i}: {v} vs {}",
                tone(c, i)
            );
        }
    }
}

#[test]
fn every_hound_layout_decodes_to_the_written_samples() {
    let dir = tempfile::tempdir().expect("tempdir");
    for channels in [1u16, 2, 3] {
        for (bits, format) in [
            (8, hound::SampleFormat::Int),
            (16, hound::SampleFormat::Int),
            (24, hound::SampleFormat::Int),
            (32, hound::SampleFormat::Int),
            (32, hound::SampleFormat::Float),
        ] {
            let spec = hound::WavSpec {
                channels,
                sample_rate: RATE_HZ,
                bits_per_sample: bits,
                sample_format: format,
            };
            check_hound(&dir.path().join(format!("h{bits}-{channels}.wav")), spec, None);
        }
        // hound's one padded layout: 24 valid bits in the low three bytes of a 4-byte container.
        let spec = hound::WavSpec {
            channels,
            sample_rate: RATE_HZ,
            bits_per_sample: 24,
            sample_format: hound::SampleFormat::Int,
        };
        check_hound(&dir.path().join(format!("h24in32-{channels}.wav")), spec, Some(4));
    }
}

/// Interleaved little-endian containers of the tone: `valid` bits, shifted left by `shift`.
fn containers(channels: usize, bytes: usize, valid: u32, shift: u32) -> Vec<u8> {
    let full = (1i64 << (valid - 1)) as f64;
    let mut data = Vec::new();
    for i in 0..FRAMES {
        for c in 0..channels {
            let v = ((tone(c, i) * full).round() as i64) << shift;
            data.extend_from_slice(&v.to_le_bytes()[..bytes]);
        }
    }
    data
}

fn assert_tone(wav: &propsonar_audio::Wav, valid: u32, ctx: &str) {
    let lsb = 0.5 / (1i64 << (valid - 1)) as f64 + 1e-9;
    assert_eq!(wav.frames(), FRAMES, "{ctx}");
    for (c, ch) in wav.channels.iter().enumerate() {
        let worst = ch
            .iter()
            .enumerate()
            .map(|(i, &v)| (f64::from(v) - tone(c, i)).abs())
            .fold(0.0, f64::max);
        assert!(worst <= lsb, "{ctx}: ch {c} off by {worst}");
    }
}

#[test]
fn extensible_16_bit_samples_in_32_bit_containers_decode_by_valid_bits() {
    let data = containers(2, 4, 16, 16);
    let bytes =
        riff(&[chunk(b"fmt ", &fmt_extensible(2, RATE_HZ, 32, 16, 1)), chunk(b"data", &data)]);
    let wav = read_wav_bytes(&bytes, "ext16in32.wav").expect("decodes");
    assert_tone(&wav, 16, "extensible 16 in 32");
}

#[test]
fn plain_pcm_with_a_wide_block_align_decodes_by_container_size() {
    // WAVE_FORMAT_PCM, 16 bits per sample, block_align 8 for 2 channels: 4-byte containers.
    let data = containers(2, 4, 16, 16);
    let bytes = riff(&[chunk(b"fmt ", &fmt_pcm(1, 2, RATE_HZ, 8, 16)), chunk(b"data", &data)]);
    let wav = read_wav_bytes(&bytes, "pcm16-align8.wav").expect("decodes");
    assert_tone(&wav, 16, "PCM 16 bits, block_align 8");
    // 20 valid bits in 3-byte containers, left-justified.
    let data = containers(2, 3, 20, 4);
    let bytes =
        riff(&[chunk(b"fmt ", &fmt_extensible(2, RATE_HZ, 24, 20, 1)), chunk(b"data", &data)]);
    assert_tone(
        &read_wav_bytes(&bytes, "ext20in24.wav").expect("decodes"),
        20,
        "extensible 20 in 24",
    );
}

#[test]
fn padded_containers_with_garbage_on_both_sides_are_refused() {
    // 16 valid bits in 32: low padding non-zero and high bits that are no sign extension.
    let mut data = containers(2, 4, 16, 8);
    data[3] = 0x40;
    let bytes =
        riff(&[chunk(b"fmt ", &fmt_extensible(2, RATE_HZ, 32, 16, 1)), chunk(b"data", &data)]);
    let err = read_wav_bytes(&bytes, "mixed.wav").expect_err("ambiguous justification");
    let msg = err.to_string();
    assert!(msg.contains("mixed.wav") && msg.contains("padding") && !msg.contains('\n'), "{msg}");
}

/// `sox` writes `layout` (its output options); our decode must match sox's own f32 conversion.
fn check_sox(dir: &Path, name: &str, layout: &[&str]) {
    let wav = dir.join(format!("{name}.wav"));
    let raw = dir.join(format!("{name}.f32"));
    let mut synth = vec!["-n", "-r", "48000"];
    synth.extend_from_slice(layout);
    let wav_s = wav.display().to_string();
    synth.extend_from_slice(&[
        wav_s.as_str(),
        "synth",
        "0.05",
        "sine",
        "440",
        "sine",
        "1000",
        "gain",
        "-3",
    ]);
    let ok = Command::new("sox").args(&synth).status().expect("run sox").success();
    assert!(ok, "sox {synth:?}");
    let raw_s = raw.display().to_string();
    let ok = Command::new("sox")
        .args([wav_s.as_str(), "-t", "raw", "-e", "floating-point", "-b", "32", raw_s.as_str()])
        .status()
        .expect("run sox")
        .success();
    assert!(ok, "sox to raw f32");
    let reference: Vec<f32> = std::fs::read(&raw)
        .expect("raw")
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let ours = read_wav(&wav).unwrap_or_else(|e| panic!("sox {name}: {e}"));
    let n_ch = ours.channels.len();
    assert_eq!(ours.frames() * n_ch, reference.len(), "sox {name}: sample count");
    for (k, &r) in reference.iter().enumerate() {
        let v = ours.channels[k % n_ch][k / n_ch];
        assert!((v - r).abs() <= 1e-6, "sox {name}: sample {k}: ours {v}, sox {r}");
    }
}

#[test]
fn every_sox_layout_decodes_like_sox_itself() {
    if Command::new("sox").arg("--version").output().is_err() {
        eprintln!("sox is not installed (apt-get install -y sox): skipping the sox layouts");
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    for channels in ["1", "2", "3"] {
        for (name, layout) in [
            ("u8", ["-e", "unsigned-integer", "-b", "8"]),
            ("s16", ["-e", "signed-integer", "-b", "16"]),
            ("s24", ["-e", "signed-integer", "-b", "24"]),
            ("s32", ["-e", "signed-integer", "-b", "32"]),
            ("f32", ["-e", "floating-point", "-b", "32"]),
        ] {
            let mut args = vec!["-c", channels];
            args.extend_from_slice(&layout);
            check_sox(dir.path(), &format!("{name}-{channels}"), &args);
        }
    }
}
