//! Bit-exactness of the estimator: a hash of every bit of every estimate and delay series over
//! seeded scenes, for each method, extraction and peak signal, pinned to the value the code gave
//! before the speed work of issue 16. Any change to the arithmetic of the frame path (order of
//! operations, a different FFT packing, f64 -> f32) changes it; a deliberate change of the
//! estimator's maths must update the constants (and say so in the commit).

use crate::common::scene::{render, SceneSpec, Source};
use crate::common::SEED;
use propsonar_dsp::{
    Estimator, EstimatorConfig, Extraction, Fft, Geometry, Method, MicroFft, PeakSignal, RustFft,
};

const N: usize = 2048;
const FS: f64 = 44_100.0;

/// FNV-1a over 32-bit words.
fn fnv(hash: &mut u64, word: u32) {
    for b in word.to_le_bytes() {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x100_0000_01b3);
    }
}

fn scenes() -> Vec<[Vec<f32>; 2]> {
    let g = Geometry::paper_vehicle();
    let mut out = Vec::new();
    for (d, noise_db, tonal, seed) in
        [(0.4, -20.0, false, SEED), (1.2, -5.0, false, SEED + 1), (0.7, 0.0, true, SEED + 2)]
    {
        let mut spec = SceneSpec::broadband(g.clone(), FS, d, N * 12, seed);
        spec.sensor_noise_db = noise_db;
        if tonal {
            spec.source = Source::Tonal { fundamental_hz: 160.0, floor_db: -12.0 };
        }
        out.push(render(&spec));
    }
    out
}

fn configs() -> Vec<EstimatorConfig> {
    let mut v = Vec::new();
    for method in [Method::Beam, Method::Channel] {
        for extraction in [Extraction::Tracked, Extraction::Paper] {
            v.push(EstimatorConfig { method, extraction, ..EstimatorConfig::default() });
        }
        for peak_signal in [PeakSignal::Envelope, PeakSignal::Quadrature] {
            v.push(EstimatorConfig { method, peak_signal, ..EstimatorConfig::default() });
        }
    }
    v
}

fn hash_all<F: Fft>() -> u64 {
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let scenes = scenes();
    for config in configs() {
        // One estimator over all scenes in a row: the wall jumps between them.
        let mut est = Estimator::<F, N>::new(config, &Geometry::paper_vehicle()).expect("config");
        for mics in &scenes {
            for (f, r) in mics[0].chunks_exact(N).zip(mics[1].chunks_exact(N)) {
                let e = est.process_frame(f, r).expect("frame");
                for w in [e.distance_m, e.delay_s, e.variance_m2] {
                    fnv(&mut hash, w.to_bits());
                }
                fnv(&mut hash, u32::from(e.quality) | (u32::from(e.detected) << 8));
                for v in est.delay_series().iter().chain(est.extraction_signal()) {
                    fnv(&mut hash, v.to_bits());
                }
            }
        }
    }
    hash
}

#[test]
fn microfft_estimates_are_bit_identical_to_the_pinned_ones() {
    let got = hash_all::<MicroFft>();
    println!("microfft hash {got:#018x}");
    assert_eq!(got, MICROFFT_HASH, "the microfft frame path changed its arithmetic");
}

#[test]
fn rustfft_estimates_are_bit_identical_to_the_pinned_ones() {
    // rustfft picks its kernels at run time: the pinned value is that of its AVX/FMA kernels.
    if !(std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma")) {
        eprintln!("skipped: the pinned rustfft hash is for x86-64 with AVX and FMA");
        return;
    }
    let got = hash_all::<RustFft>();
    println!("rustfft hash {got:#018x}");
    assert_eq!(got, RUSTFFT_HASH, "the rustfft frame path changed its arithmetic");
}

const MICROFFT_HASH: u64 = 0x121d_723d_1a26_6f18;
const RUSTFFT_HASH: u64 = 0xc54e_9d90_74d0_fdd6;
