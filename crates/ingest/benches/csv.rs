//! Streaming CSV validation cost per sample (`validate` on a 60 s, 1 kHz road+speed file).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wheelvib_ingest::{validate, write_recording};
use wheelvib_synth::{RoadClass, SynthKind, SynthParams, synthesize};

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("road.csv");
    let p = SynthParams {
        duration_s: Some(60.0),
        seed: 1,
        ..SynthParams::default()
    };
    let chunk = synthesize(SynthKind::Iso8608(RoadClass::B), &p).unwrap();
    write_recording(&path, &chunk).unwrap();
    let mut g = c.benchmark_group("csv");
    g.throughput(Throughput::Elements(chunk.len() as u64));
    g.sample_size(10);
    g.bench_function("validate_60s_1khz", |b| {
        b.iter(|| validate(&path).unwrap().rows)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
