//! The two-mic path stays bit-identical (issue 16: the array module must not move the firmware's
//! or the eval's numbers): every method's estimates and delay series on a fixed seeded signal,
//! hashed bit for bit, against the digest the code gave before the array module was added. The
//! signal is built in the time domain with whole-sample delays (no FFT in the test, so the digest
//! does not depend on the machine's SIMD), and the estimator runs on the pure-Rust MicroFft.

use propsonar_dsp::{Estimator, EstimatorConfig, Extraction, Method, MicroFft};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::SEED;

const FRAME: usize = 2048;
const FRAMES: usize = 12;
/// FNV-1a of every (method, extraction)'s estimates and last delay series, from the code before
/// the array module (commit 0956628).
const DIGEST: u64 = 0x2a38_8526_bb12_e0b2;

fn fnv(hash: &mut u64, word: u32) {
    for b in word.to_le_bytes() {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x100_0000_01b3);
    }
}

/// Front and rear: one noise source behind (rear hears it 1 sample earlier), its echo 120 samples
/// later at half amplitude (front first), and a little independent noise on each.
fn signals() -> (Vec<f32>, Vec<f32>) {
    let len = FRAME * FRAMES + 256;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let s: Vec<f32> = (0..len).map(|_| rng.gen_range(-1.0f32..1.0)).collect();
    let at = |t: usize, lag: usize| if t >= lag { s[t - lag] } else { 0.0 };
    let front = (0..len).map(|t| at(t, 1) + 0.5 * at(t, 120) + 0.01 * rng.gen_range(-1.0f32..1.0));
    let front: Vec<f32> = front.collect();
    let rear = (0..len).map(|t| at(t, 0) + 0.5 * at(t, 121) + 0.01 * rng.gen_range(-1.0f32..1.0));
    (front, rear.collect())
}

#[test]
fn the_two_mic_estimates_are_bit_identical_to_the_stored_digest() {
    let (front, rear) = signals();
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for method in [Method::Beam, Method::Channel] {
        for extraction in [Extraction::Tracked, Extraction::Paper] {
            let config = EstimatorConfig { method, extraction, ..EstimatorConfig::default() };
            let geometry = propsonar_dsp::Geometry::paper_vehicle();
            let mut est = Box::new(Estimator::<MicroFft>::new(config, &geometry).expect("default"));
            for f in 0..FRAMES {
                let r = f * FRAME..(f + 1) * FRAME;
                let e = est.process_frame(&front[r.clone()], &rear[r]).expect("frame");
                for w in [e.distance_m.to_bits(), e.delay_s.to_bits(), e.variance_m2.to_bits()] {
                    fnv(&mut hash, w);
                }
                fnv(&mut hash, u32::from(e.quality) | u32::from(e.detected) << 8);
            }
            for v in est.delay_series() {
                fnv(&mut hash, v.to_bits());
            }
        }
    }
    assert_eq!(hash, DIGEST, "seed {SEED}: the two-mic path moved (digest {hash:#x})");
}
