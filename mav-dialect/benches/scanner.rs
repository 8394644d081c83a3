//! Scanner throughput in ns/byte (criterion reports time per 64 KiB; divide by 65 536, or read
//! its bytes/s line): random bytes, all 0xFE (the worst case: every offset a known-id candidate),
//! and a stream of valid frames. `cargo bench -p propsonar-dialect --bench scanner`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use propsonar_dialect::propsonar::{MavState, HEARTBEAT_DATA};
use propsonar_dialect::{
    encode, sensor_heartbeat, DialectCrcExtras, MavHeader, MavMessage, MavlinkVersion, ScanPolicy,
    Scanner, MAX_FRAME_LEN,
};

/// Bytes per benchmark iteration.
const STREAM_LEN: usize = 64 * 1024;
/// Bytes handed to the scanner per push (a socket read).
const CHUNK_LEN: usize = 4096;
const SEED: u64 = 0x5CA7_BE7C;

fn random_stream() -> Vec<u8> {
    let mut state = SEED;
    (0..STREAM_LEN)
        .map(|_| {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        })
        .collect()
}

fn valid_stream() -> Vec<u8> {
    let mut stream = Vec::with_capacity(STREAM_LEN + MAX_FRAME_LEN);
    let mut sequence = 0u8;
    while stream.len() < STREAM_LEN {
        let message = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: u32::from(sequence),
            ..sensor_heartbeat(MavState::MAV_STATE_ACTIVE)
        });
        let header = MavHeader { system_id: 1, component_id: 158, sequence };
        let mut buf = [0u8; MAX_FRAME_LEN];
        let len = encode(MavlinkVersion::V2, header, &message, &mut buf).expect("encode");
        stream.extend_from_slice(&buf[..len]);
        sequence = sequence.wrapping_add(1);
    }
    stream
}

/// Scans `stream` to the end; returns the frames found (so the work is not optimised away).
fn scan(scanner: &mut Scanner, stream: &[u8]) -> usize {
    let extras = DialectCrcExtras::<MavMessage>::new();
    let mut frames = 0;
    for chunk in stream.chunks(CHUNK_LEN) {
        let mut rest = chunk;
        while !rest.is_empty() {
            let taken = scanner.push(rest);
            rest = &rest[taken..];
            while scanner.poll(&extras, false).is_some() {
                frames += 1;
            }
        }
    }
    while scanner.poll(&extras, true).is_some() {
        frames += 1;
    }
    frames
}

fn bench_scanner(c: &mut Criterion) {
    let streams = [
        ("random", random_stream()),
        ("all-0xFE", vec![0xFE; STREAM_LEN]),
        ("valid", valid_stream()),
    ];
    let mut group = c.benchmark_group("scanner");
    for (name, stream) in &streams {
        group.throughput(Throughput::Bytes(stream.len() as u64));
        for (policy_name, policy) in
            [("router", ScanPolicy::ROUTER), ("decoder", ScanPolicy::DECODER)]
        {
            let mut scanner = Box::new(Scanner::new(policy));
            group.bench_function(BenchmarkId::new(*name, policy_name), |b| {
                b.iter(|| scan(&mut scanner, stream))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_scanner);
criterion_main!(benches);
