//! Recorded-file readers: every bad-input case names file, row and column; round trips.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use wheelvib_ingest::*;
use wheelvib_synth::{RoadClass, SynthKind, SynthParams, synthesize};
use wheelvib_wire::{ExcitationChunk, Road};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Validates, expecting an error whose message contains every needle; returns the error.
fn bad(dir: &Path, name: &str, text: &str, needles: &[&str]) -> IngestError {
    let p = write(dir, name, text);
    let err = validate(&p).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains(&p.display().to_string()),
        "message names the file: {msg}"
    );
    for n in needles {
        assert!(msg.contains(n), "{msg:?} should contain {n:?}");
    }
    assert!(err.is_bad_input(), "{msg}");
    // The reader refuses the same way (at open or while iterating).
    let via_reader = open(&p).and_then(|r| r.collect::<Result<Vec<_>, _>>().map(|_| ()));
    assert_eq!(via_reader.unwrap_err().to_string(), msg);
    err
}

#[test]
fn csv_bad_inputs() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let e = bad(d, "empty.csv", "", &["empty recording"]);
    assert!(matches!(e, IngestError::Empty { .. }));
    assert!(matches!(
        bad(d, "hdr.csv", "t_s,road_m\n", &["no data rows"]),
        IngestError::Empty { .. }
    ));
    assert!(matches!(
        bad(d, "one.csv", "t_s,road_m\n0,0\n", &["only 1 data row"]),
        IngestError::TooShort { .. }
    ));
    let e = bad(
        d,
        "nocol.csv",
        "t_s,front_m\n0,0\n0.001,0\n",
        &["missing column `rear_m`", "found: t_s, front_m"],
    );
    assert!(matches!(e, IngestError::MissingColumn { .. }));
    bad(
        d,
        "not.csv",
        "time,road_m\n0,0\n",
        &["missing column `t_s`"],
    );
    bad(
        d,
        "noroad.csv",
        "t_s,speed_m_s\n0,1\n",
        &["missing column `road_m (or front_m and rear_m)`"],
    );
    bad(
        d,
        "amb.csv",
        "t_s,road_m,front_m,rear_m\n0,0,0,0\n",
        &["ambiguous"],
    );
    let e = bad(
        d,
        "nan.csv",
        "t_s,road_m\n0,0\n0.001,NaN\n0.002,0\n",
        &["row 2 (line 3)", "column `road_m`", "non-finite"],
    );
    assert!(matches!(
        e,
        IngestError::NonFinite {
            row: 2,
            line: Some(3),
            ..
        }
    ));
    bad(
        d,
        "inf.csv",
        "t_s,road_m\n0,0\n0.001,0\n0.002,-inf\n",
        &["row 3 (line 4)", "column `road_m`", "non-finite"],
    );
    let e = bad(
        d,
        "txt.csv",
        "t_s,front_m,rear_m\n0,0,0\n0.001,0,abc\n",
        &["row 2 (line 3)", "column `rear_m`", "not a number: \"abc\""],
    );
    assert!(matches!(e, IngestError::NonNumeric { .. }));
    let e = bad(
        d,
        "miss.csv",
        "t_s,road_m\n0,0\n0.001,\n",
        &["row 2 (line 3)", "column `road_m`", "missing value"],
    );
    assert!(matches!(e, IngestError::MissingValue { .. }));
    let e = bad(
        d,
        "trunc.csv",
        "t_s,road_m,speed_m_s\n0,0,1\n0.001,0,1\n0.002,0\n",
        &[
            "row 3 (line 4)",
            "truncated row",
            "column `speed_m_s` missing",
        ],
    );
    assert!(matches!(
        e,
        IngestError::TruncatedRow {
            found: 2,
            expected: 3,
            ..
        }
    ));
    let e = bad(
        d,
        "mono.csv",
        "t_s,road_m\n0,0\n0.001,0\n0.001,0\n",
        &["row 3 (line 4)", "column `t_s`", "not strictly increasing"],
    );
    assert!(matches!(e, IngestError::NonMonotonicTime { .. }));
    bad(
        d,
        "back.csv",
        "t_s,road_m\n0,0\n0.001,0\n0.0005,0\n",
        &["row 3", "not strictly increasing"],
    );
    let e = bad(
        d,
        "uni.csv",
        "t_s,road_m\n0,0\n0.001,0\n0.002,0\n0.0035,0\n",
        &["row 4 (line 5)", "column `t_s`", "non-uniform"],
    );
    assert!(matches!(e, IngestError::NonUniformTime { row: 4, .. }));
    let e = bad(
        d,
        "gap.csv",
        "t_s,road_m\n0,0\n0.001,0\n0.002,0\n0.005,0\n",
        &[
            "row 4 (line 5)",
            "column `t_s`",
            "gap of 2 missing sample(s)",
        ],
    );
    assert!(matches!(
        e,
        IngestError::Gap {
            missing_samples: 2,
            ..
        }
    ));
    bad(d, "dup.csv", "t_s,road_m,t_s\n0,0,0\n", &["appears twice"]);
}

#[test]
fn uniformity_tolerance_is_1e_6_relative() {
    let d = tempfile::tempdir().unwrap();
    let ok = write(d.path(), "ok.csv", "t_s,road_m\n0,0\n1,0\n2.0000009,0\n");
    validate(&ok).unwrap();
    let p = write(d.path(), "ko.csv", "t_s,road_m\n0,0\n1,0\n2.0000011,0\n");
    assert!(matches!(
        validate(&p),
        Err(IngestError::NonUniformTime { .. })
    ));
}

#[test]
fn gaps_allowed_on_request_and_reported() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "gap.csv",
        "t_s,road_m\n0,0\n0.001,0\n0.002,0\n0.005,0\n0.006,0\n",
    );
    let s = validate_with(
        &p,
        ReadOptions {
            allow_gaps: true,
            ..ReadOptions::default()
        },
    )
    .unwrap();
    assert_eq!(s.rows, 5);
    assert_eq!(
        s.gaps,
        vec![GapInfo {
            row: 4,
            t_before_s: 0.002,
            t_after_s: 0.005,
            missing_samples: 2
        }]
    );
}

#[test]
fn unknown_columns_are_noted_and_ignored() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "x.csv",
        "t_s,comment,road_m,speed_m_s\n0,hello,0.5,1\n0.001,,0.25,1\n",
    );
    let s = validate(&p).unwrap();
    assert_eq!(s.ignored_columns, vec!["comment".to_string()]);
    assert_eq!(
        s.ignored_note().unwrap(),
        "ignoring unknown column(s): comment"
    );
    assert_eq!(s.layout, Layout::RoadSpeed { speed: true });
    let chunks: Vec<_> = open(&p).unwrap().collect::<Result<_, _>>().unwrap();
    assert_eq!(
        chunks,
        vec![ExcitationChunk {
            gps: None,
            t_s: vec![0.0, 0.001],
            road: Road::RoadSpeed {
                road_m: vec![0.5, 0.25],
                speed_m_s: Some(vec![1.0, 1.0])
            }
        }]
    );
}

fn read_all(p: &Path, chunk_rows: usize) -> ExcitationChunk {
    let r = open_with(
        p,
        ReadOptions {
            chunk_rows,
            ..ReadOptions::default()
        },
    )
    .unwrap();
    let mut t_s = Vec::new();
    let mut a = Vec::new();
    let mut b = Vec::new();
    let mut layout = None;
    for c in r {
        let c = c.unwrap();
        assert!(c.len() <= chunk_rows);
        t_s.extend(c.t_s);
        match c.road {
            Road::FrontRear { front_m, rear_m } => {
                a.extend(front_m);
                b.extend(rear_m);
                layout = Some(0);
            }
            Road::RoadSpeed { road_m, speed_m_s } => {
                a.extend(road_m);
                b.extend(speed_m_s.unwrap_or_default());
                layout = Some(1);
            }
            Road::Acceleration { .. } => panic!("the road reader gives roads"),
        }
    }
    let road = if layout == Some(0) {
        Road::FrontRear {
            front_m: a,
            rear_m: b,
        }
    } else {
        Road::RoadSpeed {
            speed_m_s: (!b.is_empty()).then_some(b),
            road_m: a,
        }
    };
    ExcitationChunk {
        t_s,
        road,
        gps: None,
    }
}

#[test]
fn csv_and_parquet_round_trips_are_bit_exact() {
    let d = tempfile::tempdir().unwrap();
    let p = SynthParams {
        duration_s: Some(2.0),
        seed: 3,
        ..Default::default()
    };
    for (kind, name) in [
        (SynthKind::Sine, "sine"),
        (SynthKind::Iso8608(RoadClass::B), "iso"),
    ] {
        let orig = synthesize(kind, &p).unwrap();
        for ext in ["csv", "parquet"] {
            let path = d.path().join(format!("{name}.{ext}"));
            write_recording(&path, &orig).unwrap();
            let s = validate(&path).unwrap();
            assert_eq!(s.rows, orig.len() as u64);
            assert!((s.dt_s - 1e-3).abs() < 1e-12);
            assert_eq!(s.t_end_s, 2.0);
            for chunk_rows in [7, 1000] {
                assert_eq!(
                    read_all(&path, chunk_rows),
                    orig,
                    "{name}.{ext} chunk {chunk_rows}"
                );
            }
            let r = open(&path).unwrap();
            assert_eq!(
                r.meta().rows,
                (ext == "parquet").then_some(orig.len() as u64)
            );
        }
    }
    // Write is atomic: no temporary files left behind.
    let names: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 4, "{names:?}");
}

#[test]
fn parquet_bad_inputs() {
    use polars::prelude::*;
    let d = tempfile::tempdir().unwrap();
    let write_pq = |name: &str, mut df: DataFrame| {
        let p = d.path().join(name);
        ParquetWriter::new(std::fs::File::create(&p).unwrap())
            .finish(&mut df)
            .unwrap();
        p
    };
    let p = write_pq(
        "nan.parquet",
        df!("t_s" => [0.0, 0.001, 0.002], "road_m" => [0.0, f64::NAN, 0.0]).unwrap(),
    );
    let msg = validate(&p).unwrap_err().to_string();
    assert!(
        msg.contains("nan.parquet") && msg.contains("row 2") && msg.contains("column `road_m`"),
        "{msg}"
    );
    let p = write_pq("null.parquet", df!("t_s" => [0.0, 0.001, 0.002], "front_m" => [0.0, 0.0, 0.0], "rear_m" => [Some(0.0), Some(0.0), None]).unwrap());
    let msg = validate(&p).unwrap_err().to_string();
    assert!(
        msg.contains("row 3") && msg.contains("column `rear_m`") && msg.contains("missing value"),
        "{msg}"
    );
    let p = write_pq(
        "str.parquet",
        df!("t_s" => [0.0, 0.001], "road_m" => ["a", "b"]).unwrap(),
    );
    let msg = validate(&p).unwrap_err().to_string();
    assert!(
        msg.contains("column `road_m`") && msg.contains("not a number"),
        "{msg}"
    );
    let p = write_pq(
        "mono.parquet",
        df!("t_s" => [0.0, 0.001, 0.001], "road_m" => [0.0, 0.0, 0.0]).unwrap(),
    );
    let msg = validate(&p).unwrap_err().to_string();
    assert!(
        msg.contains("row 3") && msg.contains("column `t_s`"),
        "{msg}"
    );
    let p = write_pq("miss.parquet", df!("t_s" => [0.0, 0.001]).unwrap());
    assert!(matches!(
        validate(&p),
        Err(IngestError::MissingColumn { .. })
    ));
    let p = write_pq(
        "ints.parquet",
        df!("t_s" => [0i64, 1, 2], "road_m" => [0i32, 1, 2]).unwrap(),
    );
    assert_eq!(validate(&p).unwrap().rows, 3, "integer columns are numbers");
    let p = write(d.path(), "zero.parquet", "");
    assert!(matches!(validate(&p), Err(IngestError::Empty { .. })));
    let p = write(d.path(), "junk.parquet", "this is not parquet");
    assert!(matches!(validate(&p), Err(IngestError::Parquet { .. })));
    let p = write(d.path(), "x.txt", "t_s\n");
    assert!(matches!(
        validate(&p),
        Err(IngestError::UnsupportedFormat { .. })
    ));
    assert!(matches!(
        validate(&d.path().join("absent.csv")),
        Err(IngestError::Io { .. })
    ));
}

#[test]
fn parquet_streams_across_blocks() {
    // More rows than one Parquet block: the block boundary must be invisible.
    let d = tempfile::tempdir().unwrap();
    // t_s, front_m and rear_m: three columns.
    let n = reader::parquet_block_rows(3) + 1234;
    let p = SynthParams {
        duration_s: Some((n - 1) as f64 / 1000.0),
        ..Default::default()
    };
    let orig = synthesize(SynthKind::Sine, &p).unwrap();
    assert_eq!(orig.len(), n);
    let path = d.path().join("long.parquet");
    write_recording(&path, &orig).unwrap();
    assert_eq!(read_all(&path, 1000), orig);
}

#[test]
fn parquet_with_small_row_groups_and_pages_is_read_exactly() {
    // Another writer's layout: row groups and pages far smaller than a block, so that block
    // ends fall inside row groups and inside pages; snappy instead of zstd.
    use polars::prelude::{ParquetCompression, ParquetWriter, df};
    let d = tempfile::tempdir().unwrap();
    let n = reader::parquet_block_rows(3) + 50_001;
    let t_s: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let front_m: Vec<f64> = t_s.iter().map(|t| 0.01 * (3.1 * t).sin()).collect();
    let rear_m: Vec<f64> = t_s.iter().map(|t| 0.01 * (5.3 * t).cos()).collect();
    let mut frame = df!("t_s" => &t_s, "front_m" => &front_m, "rear_m" => &rear_m).unwrap();
    let path = d.path().join("small_pages.parquet");
    ParquetWriter::new(std::fs::File::create(&path).unwrap())
        .with_row_group_size(Some(7_001))
        .with_data_page_size(Some(20_000))
        .with_compression(ParquetCompression::Snappy)
        .finish(&mut frame)
        .unwrap();
    let want = ExcitationChunk {
        gps: None,
        t_s,
        road: Road::FrontRear { front_m, rear_m },
    };
    assert_eq!(read_all(&path, 1000), want);
}
