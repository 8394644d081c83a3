//! One frame step (window, 2 FFTs, CSD average, beam/channel spectrum, inverse FFT(s), tracked
//! extraction) for beam and channel at N = 1024 and 2048 on both FFT backends. Results with the
//! CPU model go to docs/results/dsp-bench.md: `cargo bench -p propsonar-dsp --bench frame_step`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use propsonar_dsp::{Estimator, EstimatorConfig, Fft, Geometry, Method, MicroFft, RustFft};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Frames cycled through, so each step sees new audio.
const FRAMES: usize = 8;
const SEED: u64 = 0x5EED_2026;

fn noise(n: usize) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    (0..2 * FRAMES).map(|_| (0..n).map(|_| rng.gen_range(-0.5..0.5)).collect()).collect()
}

fn bench_backend<F: Fft>(c: &mut Criterion, backend: &str) {
    let geometry = Geometry::paper_vehicle();
    let mut group = c.benchmark_group(format!("frame_step/{backend}"));
    for method in [Method::Beam, Method::Channel] {
        for n in [1024usize, 2048] {
            let config = EstimatorConfig { method, ..EstimatorConfig::with_frame(44_100.0, n) };
            let mut est = Box::new(Estimator::<F, 2048>::new(config, &geometry).expect("config"));
            let frames = noise(n);
            let mut i = 0;
            group.bench_function(BenchmarkId::new(method.as_str(), n), |b| {
                b.iter(|| {
                    let f = i % FRAMES;
                    i += 1;
                    est.process_frame(&frames[2 * f], &frames[2 * f + 1]).expect("frame")
                })
            });
        }
    }
    group.finish();
}

fn frame_step(c: &mut Criterion) {
    bench_backend::<MicroFft>(c, "microfft");
    bench_backend::<RustFft>(c, "rustfft");
}

criterion_group!(benches, frame_step);
criterion_main!(benches);
