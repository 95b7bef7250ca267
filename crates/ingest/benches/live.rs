//! What the live subscriber spends per sample before the solver sees a chunk: decode the
//! payload (with its checks) and the stream's order and continuity checks
//! ([`StreamOrder::push`]), for 100- and 1000-row chunks arriving in order.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wheelvib_net::{OrderConfig, Ordered, StreamOrder};
use wheelvib_wire::{ExcitationChunk, Road, decode_excitation, encode_excitation};

fn payloads(rows: usize, chunks: usize) -> Vec<Vec<u8>> {
    (0..chunks)
        .map(|c| {
            let t_s: Vec<f64> = (0..rows).map(|i| (c * rows + i) as f64 * 1e-3).collect();
            let front_m: Vec<f64> = t_s.iter().map(|t| 0.005 * (12.566 * t).sin()).collect();
            let rear_m = front_m.clone();
            encode_excitation(&ExcitationChunk {
                gps: None,
                t_s,
                road: Road::FrontRear { front_m, rear_m },
            })
            .unwrap()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("live_ingest");
    for rows in [100usize, 1000] {
        let chunks = 100_000 / rows;
        let p = payloads(rows, chunks);
        g.throughput(Throughput::Elements((rows * chunks) as u64));
        g.bench_function(format!("decode_and_order_{rows}_row_chunks"), |b| {
            b.iter(|| {
                let mut order = StreamOrder::new(OrderConfig::default());
                let mut released = 0usize;
                for bytes in &p {
                    let chunk = decode_excitation(black_box(bytes)).unwrap();
                    for o in order.push(chunk) {
                        if let Ordered::Chunk(c) = o {
                            released += c.len();
                        }
                    }
                }
                assert_eq!(released, rows * chunks);
                released
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
