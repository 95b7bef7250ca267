//! Acceleration recordings: what resampling costs next to parsing the CSV.
//!
//! - `road_validate_2col`: the road reader on a 60 s, 1 kHz file with two data columns
//!   (`road_m`, `speed_m_s`, full precision): the CSV parse and checks alone.
//! - `accel_validate_2ch`: `validate_accel` on a 60 s, 1 kHz jittered file with two channels
//!   (full precision): the time scan, the parse, the checks, the resampling and the means.
//! - `resample_same_rate_2ch`, `resample_down_5k_to_500_2ch`: the resampler alone on samples
//!   in memory (per source sample).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wheelvib_ingest::resample::{GridPlan, Resampler};
use wheelvib_ingest::{AccelReadOptions, validate, validate_accel, write_columns, write_recording};
use wheelvib_synth::{RoadClass, SynthKind, SynthParams, synthesize};

fn jittered(n: usize, fs: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut s = 7u64;
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let t: Vec<f64> = (0..n).map(|i| (i as f64 + 0.1 * rnd()) / fs).collect();
    let a: Vec<f64> = t
        .iter()
        .map(|t| 1.0 + 0.1 * (2.0 * std::f64::consts::PI * 2.7 * t).sin())
        .collect();
    let b: Vec<f64> = t
        .iter()
        .map(|t| 0.98 + 0.2 * (2.0 * std::f64::consts::PI * 3.1 * t).cos())
        .collect();
    (t, a, b)
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let road = dir.path().join("road.csv");
    let chunk = synthesize(
        SynthKind::Iso8608(RoadClass::B),
        &SynthParams {
            duration_s: Some(60.0),
            seed: 1,
            ..SynthParams::default()
        },
    )
    .unwrap();
    write_recording(&road, &chunk).unwrap();
    let n = chunk.len();
    let (t, a, b) = jittered(n, 1000.0);
    let accel = dir.path().join("accel.csv");
    write_columns(
        &accel,
        &[("t_s", &t), ("seat_acc_g", &a), ("pelvis_acc_g", &b)],
    )
    .unwrap();

    let mut g = c.benchmark_group("accel");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(10);
    g.bench_function("road_validate_2col", |bch| {
        bch.iter(|| validate(&road).unwrap().rows)
    });
    let opts = AccelReadOptions::default();
    g.bench_function("accel_validate_2ch", |bch| {
        bch.iter(|| validate_accel(&accel, &opts).unwrap().rows)
    });
    g.bench_function("resample_same_rate_2ch", |bch| {
        bch.iter(|| {
            let mut r = Resampler::new(GridPlan::new(1e-3, 1e-3), 2);
            for i in 0..n {
                r.push(i as u64 + 1, t[i], &[a[i], b[i]]);
                if r.ready() >= 8192 {
                    r.take(8192);
                }
            }
            r.finish();
            r.produced()
        })
    });
    let (t5, a5, b5) = jittered(n, 5000.0);
    g.bench_function("resample_down_5k_to_500_2ch", |bch| {
        bch.iter(|| {
            let mut r = Resampler::new(GridPlan::new(2e-4, 2e-3), 2);
            for i in 0..n {
                r.push(i as u64 + 1, t5[i], &[a5[i], b5[i]]);
                if r.ready() >= 8192 {
                    r.take(8192);
                }
            }
            r.finish();
            r.produced()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
