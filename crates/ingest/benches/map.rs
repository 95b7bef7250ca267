//! Recording maps: what reading a logger's own layout costs next to today's layout.
//!
//! One hour at 1 kHz of a three-axis seat sensor (3.6 M rows), written twice from the same
//! known signal (`wheelvib_ingest::layouts`): in the frame-IMU layout (its own header, time
//! in s, 6 decimals) and in the `t_s` + `seat_acc_m_s2`/`seat_x_…`/`seat_y_…` layout with the
//! same digits. Each is validated (time scan, data pass with the quality scan) and read
//! again, as `simulate` does:
//!
//! - `canonical_validate_read_1h`: today's layout.
//! - `map_declared_axis_1h`: the frame-IMU file through a map with `orientation = "z"`.
//! - `map_gravity_1h`: the same with `orientation = "gravity"` (the scan pass also reads the
//!   axes, for the mean).
//! - `inspect_1h`: `wheelvib inspect` of the frame-IMU file (guessing the map).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wheelvib_ingest::inspect::{InspectOptions, inspect};
use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout};
use wheelvib_ingest::{AccelReadOptions, RecordingMap, open_accel_timed, validate_accel};

const ROWS: usize = 3_600_000;

fn read_twice(path: &Path, opts: &AccelReadOptions) -> u64 {
    let s = validate_accel(path, opts).unwrap();
    let mut n = 0;
    for c in open_accel_timed(path, opts, &s.source).unwrap() {
        n += c.unwrap().t_s.len() as u64;
    }
    n
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let sig = KnownSignal::new(1000.0, ROWS);
    let imu = dir.path().join("imu.csv");
    write_layout(&imu, Layout::FrameImu, &sig).unwrap();
    // The same rows in today's layout: the device-frame values the IMU file holds, named.
    let canonical = dir.path().join("canonical.csv");
    let text = std::fs::read_to_string(&imu).unwrap();
    let mut out = String::with_capacity(text.len());
    out.push_str("t_s,seat_x_acc_m_s2,seat_y_acc_m_s2,seat_acc_m_s2\n");
    for line in text.lines().skip(1) {
        let _ = writeln!(out, "{line}");
    }
    std::fs::write(&canonical, out).unwrap();
    let map_text = |orientation: &str| {
        Layout::FrameImu.example_map().replace(
            "orientation = \"gravity\"",
            &format!("orientation = \"{orientation}\""),
        )
    };
    let opts = |map: Option<String>| AccelReadOptions {
        drive: Some("seat".into()),
        map: map.map(|t| Arc::new(RecordingMap::parse(Path::new("m.toml"), &t).unwrap())),
        ..AccelReadOptions::default()
    };
    let mut g = c.benchmark_group("map");
    g.throughput(Throughput::Elements(ROWS as u64));
    g.sample_size(10);
    let o = opts(None);
    g.bench_function("canonical_validate_read_1h", |b| {
        b.iter(|| read_twice(&canonical, &o))
    });
    let o = opts(Some(map_text("z")));
    g.bench_function("map_declared_axis_1h", |b| b.iter(|| read_twice(&imu, &o)));
    let o = opts(Some(map_text("gravity")));
    g.bench_function("map_gravity_1h", |b| b.iter(|| read_twice(&imu, &o)));
    let io = InspectOptions::default();
    g.bench_function("inspect_1h", |b| {
        b.iter(|| inspect(&imu, &io).unwrap().sampling.rows)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
