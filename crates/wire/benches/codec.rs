//! Decode + validate cost per sample of the excitation codec (target < 50 ns/sample).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use wheelvib_wire::{ExcitationChunk, Road, decode_excitation, encode_excitation};

fn chunk(rows: usize) -> ExcitationChunk {
    let t_s: Vec<f64> = (0..rows).map(|i| i as f64 * 1e-3).collect();
    let road_m: Vec<f64> = t_s
        .iter()
        .map(|t| 0.005 * (4.0 * std::f64::consts::PI * t).sin())
        .collect();
    let speed = vec![1.0; rows];
    ExcitationChunk {
        gps: None,
        t_s,
        road: Road::RoadSpeed {
            road_m,
            speed_m_s: Some(speed),
        },
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("excitation");
    for rows in [100usize, 1000, 10_000] {
        let c = chunk(rows);
        let bytes = encode_excitation(&c).unwrap_or_default();
        g.throughput(Throughput::Elements(rows as u64));
        g.bench_function(format!("decode_validate_{rows}"), |b| {
            b.iter(|| {
                decode_excitation(black_box(&bytes))
                    .map(|c| c.len())
                    .unwrap_or(0)
            })
        });
        g.bench_function(format!("encode_{rows}"), |b| {
            b.iter(|| {
                encode_excitation(black_box(&c))
                    .map(|v| v.len())
                    .unwrap_or(0)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
