//! CSV numbers on the bundled datasets (`datasets/*.csv`): `fast-float2` (what the reader
//! uses) against `str::parse`, field by field and as whole reads of every file, in the same
//! run; then the library's own `validate` of every road file. docs/performance.md has the
//! figures, and those of the hand-written parser `fast-float2` replaced.
//!
//! `cargo bench --workspace --bench csv_float`

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wheelvib_ingest::{RecordingKind, detect, validate};

/// The bundled CSV recordings, sorted.
fn datasets() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "datasets missing in {}", dir.display());
    files
}

fn reader(path: &Path) -> csv::Reader<std::io::BufReader<std::fs::File>> {
    let file = std::fs::File::open(path).unwrap();
    csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .buffer_capacity(1 << 16)
        .from_reader(std::io::BufReader::with_capacity(1 << 16, file))
}

/// Every data field of every file, back to back in one buffer, with their ends.
struct Fields {
    bytes: Vec<u8>,
    ends: Vec<usize>,
}

impl Fields {
    fn of(files: &[PathBuf]) -> Self {
        let (mut bytes, mut ends) = (Vec::new(), Vec::new());
        for f in files {
            let mut rdr = reader(f);
            let mut rec = csv::ByteRecord::new();
            while rdr.read_byte_record(&mut rec).unwrap() {
                for field in rec.iter() {
                    bytes.extend_from_slice(field);
                    ends.push(bytes.len());
                }
            }
        }
        Self { bytes, ends }
    }

    fn sum(&self, parse: impl Fn(&[u8]) -> f64) -> f64 {
        let mut start = 0;
        let mut s = 0.0;
        for &end in &self.ends {
            s += parse(&self.bytes[start..end]);
            start = end;
        }
        s
    }
}

fn fast_float2(b: &[u8]) -> f64 {
    fast_float2::parse::<f64, _>(b.trim_ascii()).unwrap_or(f64::NAN)
}

fn std_parse(b: &[u8]) -> f64 {
    std::str::from_utf8(b.trim_ascii())
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::NAN)
}

/// Reads every file record by record (as the CSV source does) and parses every field.
fn read_all(files: &[PathBuf], parse: impl Fn(&[u8]) -> f64) -> f64 {
    let mut s = 0.0;
    let mut rec = csv::ByteRecord::new();
    for f in files {
        let mut rdr = reader(f);
        while rdr.read_byte_record(&mut rec).unwrap() {
            for field in rec.iter() {
                s += parse(field);
            }
        }
    }
    s
}

fn bench(c: &mut Criterion) {
    let files = datasets();
    let fields = Fields::of(&files);
    let n = fields.ends.len() as u64;
    // The parsers agree on every field (bit for bit) before anything is timed.
    for (i, &end) in fields.ends.iter().enumerate() {
        let start = if i == 0 { 0 } else { fields.ends[i - 1] };
        let b = &fields.bytes[start..end];
        let want = std_parse(b).to_bits();
        assert_eq!(fast_float2(b).to_bits(), want);
    }

    let mut g = c.benchmark_group("csv_field");
    g.throughput(Throughput::Elements(n));
    g.bench_function("fast_float2", |b| {
        b.iter(|| black_box(fields.sum(fast_float2)))
    });
    g.bench_function("str_parse", |b| b.iter(|| black_box(fields.sum(std_parse))));
    g.finish();

    let mut g = c.benchmark_group("csv_read");
    g.throughput(Throughput::Elements(n));
    g.sample_size(20);
    g.bench_function("fast_float2", |b| {
        b.iter(|| black_box(read_all(&files, fast_float2)))
    });
    g.bench_function("str_parse", |b| {
        b.iter(|| black_box(read_all(&files, std_parse)))
    });
    g.finish();

    let roads: Vec<&PathBuf> = files
        .iter()
        .filter(|f| detect(f).unwrap() == RecordingKind::Road)
        .collect();
    let rows: u64 = roads.iter().map(|f| validate(f).unwrap().rows).sum();
    let mut g = c.benchmark_group("csv_validate");
    g.throughput(Throughput::Elements(rows));
    g.sample_size(20);
    g.bench_function("road_datasets", |b| {
        b.iter(|| roads.iter().map(|f| validate(f).unwrap().rows).sum::<u64>())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
