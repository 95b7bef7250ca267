//! Throughput of Wk and Wf weighting, of the MSDV and ISO 2631-5 meters, of Wk plus all
//! metrics and of the full tracker (per sample; also with the two energy meters a road-driven
//! stream adds), and the cost of designing a filter.

#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use wheelvib_exposure::{
    AlarmConfig, EnergyMeter, ExposureMeter, ExposureTracker, Weighting, WeightingFilter,
    bench_signal, shock::SpinalDoseMeter,
};

const FS_HZ: f64 = 1000.0;
const N: usize = 100_000;

fn benches(c: &mut Criterion) {
    let x = bench_signal(N, FS_HZ);
    let t: Vec<f64> = (0..N).map(|i| i as f64 / FS_HZ).collect();
    let strain: Vec<f64> = x.iter().map(|a| 0.01 * a).collect();
    let mut g = c.benchmark_group("exposure");
    g.throughput(Throughput::Elements(N as u64));
    g.bench_function("wk_filter", |b| {
        let mut f = WeightingFilter::new(Weighting::Wk, FS_HZ).unwrap();
        let mut out = vec![0.0; N];
        b.iter(|| {
            f.process(black_box(&x), &mut out);
            black_box(out[N - 1])
        })
    });
    g.bench_function("wf_filter", |b| {
        let mut f = WeightingFilter::new(Weighting::Wf, FS_HZ).unwrap();
        let mut out = vec![0.0; N];
        b.iter(|| {
            f.process(black_box(&x), &mut out);
            black_box(out[N - 1])
        })
    });
    g.bench_function("wk_meter_all_metrics", |b| {
        let mut m = ExposureMeter::new("seat", Weighting::Wk, FS_HZ).unwrap();
        b.iter(|| {
            m.push(black_box(&x));
            black_box(m.row())
        })
    });
    g.bench_function("wf_energy_meter", |b| {
        let mut m = EnergyMeter::band_limited(Weighting::Wf, FS_HZ).unwrap();
        b.iter(|| {
            m.push(black_box(&x));
            black_box(m.msdv_m_s1_5())
        })
    });
    g.bench_function("spinal_dose_meter", |b| {
        let mut m = SpinalDoseMeter::new(FS_HZ).unwrap();
        let bumps: Vec<f64> = x.iter().map(|a| 20.0 * a).collect();
        b.iter(|| {
            m.push(black_box(&bumps));
            black_box(m.dz_m_s2())
        })
    });
    g.bench_function("tracker_3_locations_with_alarms", |b| {
        let cfg = AlarmConfig::default();
        let mut tr = ExposureTracker::new(&cfg, FS_HZ, &["seat", "head", "pelvis"]).unwrap();
        b.iter(|| {
            let alarms = tr.push(&t, &[&x, &x, &x], &strain).unwrap();
            black_box(alarms.len())
        })
    });
    // What a road-driven stream runs by default: three locations (the seat alarmed) and
    // two energy meters (MSDV's Wf on the seat, SEAT's frame meter): five filters in the
    // weighting lanes.
    g.bench_function("tracker_3_locations_2_energy_meters", |b| {
        let cfg = AlarmConfig::default();
        let energy = vec![
            EnergyMeter::band_limited(Weighting::Wf, FS_HZ).unwrap(),
            EnergyMeter::band_limited(Weighting::Wk, FS_HZ).unwrap(),
        ];
        let mut tr = ExposureTracker::band_limited(&cfg, FS_HZ, &["seat"], &["head", "pelvis"])
            .unwrap()
            .with_energy_meters(energy);
        b.iter(|| {
            let alarms = tr
                .push_with_energy(&t, &[&x, &x, &x], &[&x, &x], &strain)
                .unwrap();
            black_box(alarms.len())
        })
    });
    g.finish();
    let mut d = c.benchmark_group("design");
    for (w, fs_hz) in [
        (Weighting::Wk, FS_HZ),
        (Weighting::Wf, FS_HZ),
        (Weighting::Wk, 20_000.0),
    ] {
        d.bench_function(format!("{w}_at_{fs_hz}_hz"), |b| {
            b.iter(|| black_box(WeightingFilter::new(black_box(w), black_box(fs_hz)).unwrap()))
        });
    }
    d.finish();
}

criterion_group!(exposure, benches);
criterion_main!(exposure);
