//! Unit tests of the comparison on small hand-made outputs (the real pipeline's outputs are
//! compared in `tests/it/replay_tests.rs`).

use std::path::Path;

use polars::prelude::*;

use super::rules::glob_match;
use super::*;

/// Writes one part of one stream with wheelvib-style metadata.
fn part(dir: &Path, table: &str, chair: &str, idx: usize, df: &mut DataFrame, complete: bool) {
    let d = dir
        .join(table)
        .join("trial=t")
        .join(format!("chair={chair}"));
    std::fs::create_dir_all(&d).unwrap();
    let kv = vec![
        ("wheelvib.version".to_string(), "0.1.0".to_string()),
        ("wheelvib.table".to_string(), table.to_string()),
        ("wheelvib.dt_s".to_string(), "0.001".to_string()),
        (
            "wheelvib.complete".to_string(),
            if complete { "true" } else { "false" }.to_string(),
        ),
    ];
    let f = std::fs::File::create(d.join(format!("part-{idx:05}.parquet"))).unwrap();
    ParquetWriter::new(f)
        .with_key_value_metadata(Some(KeyValueMetadata::from_static(kv)))
        .finish(df)
        .unwrap();
}

fn response(n: usize, scale: f64) -> DataFrame {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.001).collect();
    let a: Vec<f64> = t.iter().map(|t| scale * (10.0 * t).sin()).collect();
    df!("t_s" => t, "seat_acc_m_s2" => a).unwrap()
}

fn alarms(rows: &[(f64, &str, &str, f64, &str)]) -> DataFrame {
    df!(
        "t_s" => rows.iter().map(|r| r.0).collect::<Vec<_>>(),
        "kind" => rows.iter().map(|r| r.1).collect::<Vec<_>>(),
        "level" => rows.iter().map(|r| r.2).collect::<Vec<_>>(),
        "value" => rows.iter().map(|r| r.3).collect::<Vec<_>>(),
        "threshold" => rows.iter().map(|_| 0.1).collect::<Vec<_>>(),
        "message" => rows.iter().map(|r| r.4).collect::<Vec<_>>(),
    )
    .unwrap()
}

fn exposure(aw_seat: f64) -> DataFrame {
    df!(
        "location" => ["seat", "head"],
        "duration_s" => [10.0, 10.0],
        "aw_m_s2" => [aw_seat, 0.5],
    )
    .unwrap()
}

/// A small output: response (1000 rows), windows, alarms, exposure of stream t/0.
fn output(dir: &Path, scale: f64, alarm_rows: &[(f64, &str, &str, f64, &str)], aw: f64) {
    part(dir, "response", "0", 0, &mut response(1000, scale), true);
    let mut w = df!(
        "window" => [0u64, 1],
        "t_start_s" => [0.0, 0.5],
        "t_end_s" => [0.5, 0.999],
        "abdomen_pelvis_peak_strain" => [0.01 * scale, 0.02 * scale],
    )
    .unwrap();
    part(dir, "windows", "0", 0, &mut w, true);
    part(dir, "alarms", "0", 0, &mut alarms(alarm_rows), true);
    part(dir, "exposure", "0", 0, &mut exposure(aw), true);
}

const A1: (f64, &str, &str, f64, &str) = (0.2, "strain", "warning", 0.11, "strain 0.11");

fn opts() -> DiffOptions {
    DiffOptions::default()
}

fn stream<'a>(r: &'a DiffReport, table: &str) -> &'a StreamDiff {
    let t = r.tables.iter().find(|t| t.table == table).unwrap();
    &t.streams[0]
}

#[test]
fn tolerance_is_math_isclose() {
    let t = Tolerance::new(1e-3, 0.0).unwrap();
    assert!(t.accepts(1.0, 1.001));
    assert!(!t.accepts(1.0, 1.0011));
    let r = Tolerance::new(0.0, 0.01).unwrap();
    assert!(r.accepts(100.0, 101.0));
    assert!(r.accepts(101.0, 100.0), "symmetric");
    assert!(!r.accepts(100.0, 101.1));
    assert!(
        !r.accepts(0.0, 1e-300),
        "relative alone never accepts against 0"
    );
    assert!(Tolerance::EXACT.accepts(0.0, -0.0));
    assert!(!Tolerance::EXACT.accepts(1.0, 1.0 + f64::EPSILON));
    assert!(Tolerance::EXACT.accepts(f64::INFINITY, f64::INFINITY));
    assert!(!r.accepts(f64::INFINITY, f64::NEG_INFINITY));
    assert!(Tolerance::new(-1.0, 0.0).is_err());
    assert!(Tolerance::new(0.0, f64::NAN).is_err());
}

#[test]
fn column_rules_parse_and_the_most_specific_wins() {
    let r = ColumnRule::parse("response.*_acc_m_s2=1e-6:1e-9").unwrap();
    assert_eq!(r.table.as_deref(), Some("response"));
    assert_eq!(r.column, "*_acc_m_s2");
    assert_eq!(
        r.tolerance,
        Tolerance {
            abs: 1e-6,
            rel: 1e-9
        }
    );
    assert_eq!(ColumnRule::parse("x=2").unwrap().tolerance.rel, 0.0);
    for bad in ["x", "x=abc", "=1", "x=1:-1", "x=inf"] {
        assert!(ColumnRule::parse(bad).is_err(), "{bad}");
    }
    let tols = Tolerances {
        default: Tolerance { abs: 9.0, rel: 0.0 },
        columns: vec![
            ColumnRule::parse("seat_acc_m_s2=1").unwrap(),
            ColumnRule::parse("*_acc_m_s2=2").unwrap(),
            ColumnRule::parse("*acc*=3").unwrap(),
            ColumnRule::parse("windows.t_s=4").unwrap(),
        ],
    };
    assert_eq!(tols.for_column("response", "seat_acc_m_s2").abs, 1.0);
    assert_eq!(
        tols.for_column("response", "head_acc_m_s2").abs,
        3.0,
        "last pattern wins"
    );
    assert_eq!(tols.for_column("windows", "t_s").abs, 4.0);
    assert_eq!(tols.for_column("response", "t_s").abs, 9.0);
    assert!(glob_match("a*b*c", "axxbyyc"));
    assert!(!glob_match("a*b*c", "axxc"));
    assert!(glob_match("*", ""));
    assert!(!glob_match("ab*ba", "aba"));
}

#[test]
fn a_folder_equals_itself_and_a_copy() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.0, &[A1], 0.3);
    for other in [a.path(), b.path()] {
        let r = diff_outputs(a.path(), other, &opts()).unwrap();
        assert!(r.equal, "{}", r.headline());
        // Six tables compared; the fixture writes every one but `spectra` and `segments`.
        assert_eq!(r.tables.len(), 6);
        assert!(
            r.tables
                .iter()
                .all(|t| t.streams.len()
                    == usize::from(t.table != "spectra" && t.table != "segments"))
        );
        assert!(r.stream_notes.is_empty());
    }
}

#[test]
fn changed_values_are_located_whatever_the_chunking() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.01, &[A1], 0.3);
    let mut calls = Vec::new();
    let reference = diff_outputs_with_progress(
        a.path(),
        b.path(),
        &DiffOptions {
            chunk_rows: 400,
            ..opts()
        },
        &mut |done, total| calls.push((done, total)),
    )
    .unwrap();
    assert!(!reference.equal);
    // Progress: response in chunks of 400 rows, then the 2 windows rows.
    assert_eq!(
        calls,
        vec![(400, 1002), (800, 1002), (1000, 1002), (1002, 1002)]
    );
    let s = stream(&reference, "response");
    assert_eq!(s.columns.len(), 1, "t_s did not move");
    let c = &s.columns[0];
    assert_eq!(c.column, "seat_acc_m_s2");
    // Independent: the largest |0.01 sin(10 t)| over the rows, and where.
    let (mut best, mut at) = (0.0f64, 0usize);
    for i in 0..1000 {
        let t = i as f64 * 0.001;
        let d = (1.01 * (10.0 * t).sin() - (10.0 * t).sin()).abs();
        if d > best {
            (best, at) = (d, i);
        }
    }
    assert_eq!(c.max_abs_diff, Some(best));
    let loc = c.max_abs_at.as_ref().unwrap();
    assert_eq!(loc.row, at as u64);
    assert_eq!(loc.key, Some(at as f64 * 0.001));
    assert_eq!(
        c.rows_out_of_tolerance, 999,
        "row 0 is sin(0) = 0 on both sides"
    );
    assert!((c.max_rel_diff.unwrap() - 0.01 / 1.01).abs() < 1e-12);
    for chunk_rows in [1, 7, 999, 1000, 5000] {
        let r = diff_outputs(
            a.path(),
            b.path(),
            &DiffOptions {
                chunk_rows,
                ..opts()
            },
        )
        .unwrap();
        assert_eq!(r.tables, reference.tables, "chunk_rows {chunk_rows}");
    }
    // A tolerance at exactly the largest difference accepts every row; just below does not.
    let at_max = DiffOptions {
        tolerances: Tolerances {
            default: Tolerance::EXACT,
            columns: vec![ColumnRule::parse(&format!("seat_acc_m_s2={best:e}")).unwrap()],
        },
        tables: vec!["response".into()],
        ..opts()
    };
    let r = diff_outputs(a.path(), b.path(), &at_max).unwrap();
    assert!(r.equal, "{}", r.headline());
    assert_eq!(
        stream(&r, "response").columns.len(),
        1,
        "still listed, within tolerance"
    );
    let mut below = at_max.clone();
    below.tolerances.columns[0].tolerance.abs = best * (1.0 - 1e-9);
    let r = diff_outputs(a.path(), b.path(), &below).unwrap();
    assert!(!r.equal);
    assert_eq!(stream(&r, "response").columns[0].rows_out_of_tolerance, 1);
}

#[test]
fn parts_are_read_in_order_as_one_stream() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.0, &[A1], 0.3);
    let d = b.path().join("response/trial=t/chair=0");
    std::fs::remove_dir_all(&d).unwrap();
    let full = response(1000, 1.0);
    part(b.path(), "response", "0", 0, &mut full.slice(0, 300), false);
    part(
        b.path(),
        "response",
        "0",
        1,
        &mut full.slice(300, 700),
        true,
    );
    let r = diff_outputs(
        a.path(),
        b.path(),
        &DiffOptions {
            chunk_rows: 256,
            ..opts()
        },
    )
    .unwrap();
    assert!(r.equal, "{}", r.headline());
}

#[test]
fn nulls_equal_nulls_and_differ_from_values() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let col = |v: Vec<Option<f64>>| {
        df!("t_s" => [0.0, 0.001, 0.002, 0.003], "measured_seat_acc_m_s2" => v).unwrap()
    };
    part(
        a.path(),
        "response",
        "0",
        0,
        &mut col(vec![None, Some(1.0), None, Some(f64::NAN)]),
        true,
    );
    part(
        b.path(),
        "response",
        "0",
        0,
        &mut col(vec![None, Some(1.0), None, None]),
        true,
    );
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    assert!(r.equal, "null = null, NaN = null: {}", r.headline());
    part(
        b.path(),
        "response",
        "0",
        0,
        &mut col(vec![None, Some(1.0), Some(2.0), None]),
        true,
    );
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    assert!(!r.equal);
    let c = &stream(&r, "response").columns[0];
    assert_eq!((c.null_mismatches, c.rows_out_of_tolerance), (1, 1));
    let at = c.first_out_of_tolerance.as_ref().unwrap();
    assert_eq!(
        (at.row, &at.baseline, &at.new),
        (2, &Value::Null, &Value::Num(2.0))
    );
    // An all-null column of Parquet's null type compares with a nullable float column.
    let nulls = Series::full_null("measured_seat_acc_m_s2".into(), 4, &DataType::Null);
    let mut df = df!("t_s" => [0.0, 0.001, 0.002, 0.003]).unwrap();
    df.with_column(nulls.into()).unwrap();
    part(a.path(), "response", "0", 0, &mut df, true);
    part(b.path(), "response", "0", 0, &mut col(vec![None; 4]), true);
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    assert!(r.equal, "{}", r.headline());
}

#[test]
fn columns_on_one_side_are_differences_and_new_ones_can_be_allowed() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.0, &[A1], 0.3);
    let mut wider = response(1000, 1.0);
    wider
        .with_column(Column::new(
            "measured_seat_acc_m_s2".into(),
            vec![1.0f64; 1000],
        ))
        .unwrap();
    part(b.path(), "response", "0", 0, &mut wider, true);
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    assert!(!r.equal);
    let s = stream(&r, "response");
    assert_eq!(s.columns_only_in_new, vec!["measured_seat_acc_m_s2"]);
    assert!(
        r.headline().contains("measured_seat_acc_m_s2"),
        "{}",
        r.headline()
    );
    let allow = DiffOptions {
        allow_new_columns: true,
        ..opts()
    };
    assert!(diff_outputs(a.path(), b.path(), &allow).unwrap().equal);
    // The other way round a column is missing: different even when new ones are allowed.
    let r = diff_outputs(b.path(), a.path(), &allow).unwrap();
    assert!(!r.equal);
    assert_eq!(
        stream(&r, "response").columns_only_in_baseline,
        vec!["measured_seat_acc_m_s2"]
    );
    // Ignoring the column makes them equal both ways.
    let ignore = DiffOptions {
        ignore_columns: vec![ColumnPattern::parse("response.measured_*").unwrap()],
        ..opts()
    };
    assert!(diff_outputs(b.path(), a.path(), &ignore).unwrap().equal);
}

#[test]
fn a_number_against_text_is_bad_input_naming_table_stream_and_column() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.0, &[A1], 0.3);
    let mut e = df!("location" => [1.0, 2.0], "aw_m_s2" => [0.3, 0.5]).unwrap();
    part(b.path(), "exposure", "0", 0, &mut e, true);
    let err = diff_outputs(a.path(), b.path(), &opts()).unwrap_err();
    assert!(err.is_bad_input());
    let msg = err.to_string();
    for needle in ["exposure", "trial=t/chair=0", "location", "text", "number"] {
        assert!(msg.contains(needle), "{needle}: {msg}");
    }
}

#[test]
fn missing_rows_are_counted_with_their_span() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.0, &[A1], 0.3);
    part(b.path(), "response", "0", 0, &mut response(600, 1.0), true);
    let r = diff_outputs(
        a.path(),
        b.path(),
        &DiffOptions {
            chunk_rows: 128,
            ..opts()
        },
    )
    .unwrap();
    assert!(!r.equal);
    let s = stream(&r, "response");
    assert!(s.columns.is_empty(), "the common rows are equal");
    let rows = s.rows.as_ref().unwrap();
    assert_eq!((rows.missing_in_new, rows.extra_in_new), (400, 0));
    assert_eq!((rows.from, rows.to), (Some(0.6), Some(0.999)));
    let r = diff_outputs(b.path(), a.path(), &opts()).unwrap();
    assert_eq!(
        stream(&r, "response").rows.as_ref().unwrap().extra_in_new,
        400
    );
}

#[test]
fn alarms_match_by_kind_level_location_and_time() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let base = [
        (0.2, "strain", "warning", 0.11, "strain"),
        (0.5, "vdv", "warning", 9.2, "seat: VDV"),
        (0.5, "vdv", "warning", 9.3, "head: VDV"),
        (0.9, "strain", "critical", 0.43, "strain"),
    ];
    output(a.path(), 1.0, &base, 0.3);
    // Shifted by 2 ms, the head alarm gone, a new warning at 0.7 s, the critical's value moved.
    let new = [
        (0.202, "strain", "warning", 0.11, "strain"),
        (0.502, "vdv", "warning", 9.2, "seat: VDV"),
        (0.7, "strain", "warning", 0.12, "strain"),
        (0.9, "strain", "critical", 0.44, "strain"),
    ];
    output(b.path(), 1.0, &new, 0.3);
    let with = |time_tol_s: f64| {
        let r = diff_outputs(
            a.path(),
            b.path(),
            &DiffOptions {
                time_tol_s,
                tables: vec!["alarms".into()],
                ..opts()
            },
        )
        .unwrap();
        stream(&r, "alarms").alarms.clone().unwrap()
    };
    let x = with(0.0021);
    assert_eq!((x.baseline_count, x.new_count, x.matched), (4, 4, 3));
    assert_eq!(x.added.len(), 1);
    assert_eq!(
        (x.added[0].t_s, x.added[0].level.as_str()),
        (Some(0.7), "warning")
    );
    assert_eq!(x.removed.len(), 1);
    assert_eq!(
        x.removed[0].location, "head",
        "a seat alarm never stands in for a head one"
    );
    assert_eq!(x.changed.len(), 1);
    assert_eq!(x.changed[0].columns, vec!["value"]);
    assert!((x.max_time_shift_s - 0.002).abs() < 1e-9);
    // Exact times: the two shifted alarms are removed and added instead.
    let x = with(0.0);
    assert_eq!((x.matched, x.added.len(), x.removed.len()), (1, 3, 3));
    // Within a value tolerance the critical alarm is not changed.
    let r = diff_outputs(
        a.path(),
        b.path(),
        &DiffOptions {
            time_tol_s: 0.0021,
            tolerances: Tolerances {
                default: Tolerance::EXACT,
                columns: vec![ColumnRule::parse("alarms.value=0.011").unwrap()],
            },
            tables: vec!["alarms".into()],
            ..opts()
        },
    )
    .unwrap();
    assert!(
        stream(&r, "alarms")
            .alarms
            .as_ref()
            .unwrap()
            .changed
            .is_empty()
    );
}

#[test]
fn exposure_rows_match_by_text_columns_with_relative_change() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.4);
    output(b.path(), 1.0, &[A1], 0.41);
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    let e = stream(&r, "exposure").exposure.clone().unwrap();
    assert_eq!(e.key_columns, vec!["location"]);
    assert_eq!(e.rows.len(), 1);
    assert_eq!(e.rows[0].key, "location=seat");
    let v = &e.rows[0].values[0];
    assert_eq!(v.column, "aw_m_s2");
    assert_eq!(v.rel_change, Some((0.41 - 0.4) / 0.4));
    assert!(!v.within_tolerance);
    // Rows reordered are still matched; a location on one side only is listed.
    let mut swapped = df!(
        "location" => ["head", "pelvis"],
        "duration_s" => [10.0, 10.0],
        "aw_m_s2" => [0.5, 0.1],
    )
    .unwrap();
    part(b.path(), "exposure", "0", 0, &mut swapped, true);
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    let e = stream(&r, "exposure").exposure.clone().unwrap();
    assert_eq!(e.rows_only_in_baseline, vec!["location=seat"]);
    assert_eq!(e.rows_only_in_new, vec!["location=pelvis"]);
    assert!(e.rows.is_empty(), "head is equal");
}

#[test]
fn streams_and_tables_on_one_side_are_reported() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.0, &[A1], 0.3);
    part(a.path(), "response", "1", 0, &mut response(10, 1.0), true);
    std::fs::remove_dir_all(b.path().join("windows")).unwrap();
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    assert!(!r.equal);
    let resp = r.tables.iter().find(|t| t.table == "response").unwrap();
    assert_eq!(
        resp.streams_only_in_baseline,
        vec![StreamKey {
            trial: "t".into(),
            chair: "1".into()
        }]
    );
    let win = r.tables.iter().find(|t| t.table == "windows").unwrap();
    assert_eq!(win.presence, Presence::BaselineOnly);
    assert!(
        r.headline().contains("windows: table missing in NEW"),
        "{}",
        r.headline()
    );
    // Limited to the tables both have and the stream both have, they are equal.
    std::fs::remove_dir_all(a.path().join("response/trial=t/chair=1")).unwrap();
    let only = DiffOptions {
        tables: vec!["response".into(), "alarms".into()],
        ..opts()
    };
    assert!(diff_outputs(a.path(), b.path(), &only).unwrap().equal);
}

#[test]
fn bad_folders_and_files_are_bad_input_and_named() {
    let good = tempfile::tempdir().unwrap();
    output(good.path(), 1.0, &[A1], 0.3);
    let check = |dir: &Path, needles: &[&str]| {
        let e = diff_outputs(good.path(), dir, &opts()).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        let msg = e.to_string();
        for n in needles {
            assert!(msg.contains(n), "{n:?} not in {msg:?}");
        }
        // Either side.
        let e = diff_outputs(dir, good.path(), &opts()).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
    };
    let t = tempfile::tempdir().unwrap();
    let missing = t.path().join("nope");
    check(&missing, &["nope", "no such folder"]);
    let empty = t.path().join("empty");
    std::fs::create_dir_all(empty.join("response")).unwrap();
    check(&empty, &["empty", "not a wheelvib output"]);
    // A Parquet file without wheelvib metadata.
    let plain = t.path().join("plain");
    std::fs::create_dir_all(plain.join("alarms/trial=t/chair=0")).unwrap();
    let f = std::fs::File::create(plain.join("alarms/trial=t/chair=0/part-00000.parquet")).unwrap();
    ParquetWriter::new(f).finish(&mut response(3, 1.0)).unwrap();
    check(&plain, &["part-00000.parquet", "wheelvib.table"]);
    // Not Parquet at all.
    let junk = t.path().join("junk");
    std::fs::create_dir_all(junk.join("exposure/trial=t/chair=0")).unwrap();
    std::fs::write(
        junk.join("exposure/trial=t/chair=0/part-00000.parquet"),
        "hello",
    )
    .unwrap();
    check(
        &junk,
        &["part-00000.parquet", "not a readable Parquet file"],
    );
    // A part of another table.
    let moved = t.path().join("moved");
    part(&moved, "windows", "0", 0, &mut exposure(0.3), true);
    std::fs::rename(moved.join("windows"), moved.join("exposure")).unwrap();
    check(
        &moved,
        &["part-00000.parquet", "table `windows`", "`exposure`"],
    );
    // Not hive-partitioned.
    let flat = t.path().join("flat");
    std::fs::create_dir_all(flat.join("response/demo")).unwrap();
    check(&flat, &["response/demo", "trial=<trial>"]);
    // Parts of one stream with different columns.
    let mixed = t.path().join("mixed");
    part(&mixed, "response", "0", 0, &mut response(3, 1.0), false);
    part(
        &mixed,
        "response",
        "0",
        1,
        &mut df!("t_s" => [1.0]).unwrap(),
        true,
    );
    check(&mixed, &["part-00001.parquet", "share a schema"]);
    // Hidden unfinished files are skipped, not errors.
    let d = good.path().join("response/trial=t/chair=0");
    std::fs::write(d.join(".part-00001.parquet.inprogress"), "partial").unwrap();
    assert!(
        diff_outputs(good.path(), good.path(), &opts())
            .unwrap()
            .equal
    );
}

#[test]
fn rules_naming_no_column_are_bad_input_unless_patterns() {
    let a = tempfile::tempdir().unwrap();
    output(a.path(), 1.0, &[A1], 0.3);
    let with = |spec: &str| DiffOptions {
        tolerances: Tolerances {
            default: Tolerance::EXACT,
            columns: vec![ColumnRule::parse(spec).unwrap()],
        },
        ..opts()
    };
    let e = diff_outputs(a.path(), a.path(), &with("seat_acc_ms2=1")).unwrap_err();
    assert!(
        e.is_bad_input() && e.to_string().contains("seat_acc_ms2"),
        "{e}"
    );
    let e = diff_outputs(a.path(), a.path(), &with("windows.seat_acc_m_s2=1")).unwrap_err();
    assert!(
        e.is_bad_input(),
        "the column is in response, not windows: {e}"
    );
    let r = diff_outputs(a.path(), a.path(), &with("measured_*=1")).unwrap();
    assert!(r.equal);
    assert!(
        r.notes.iter().any(|n| n.contains("measured_*")),
        "{:?}",
        r.notes
    );
    let bad_table = DiffOptions {
        tables: vec!["respons".into()],
        ..opts()
    };
    let e = diff_outputs(a.path(), a.path(), &bad_table).unwrap_err();
    assert!(e.is_bad_input() && e.to_string().contains("respons"), "{e}");
}

#[test]
fn incomplete_streams_and_versions_are_noted_not_differences() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    output(a.path(), 1.0, &[A1], 0.3);
    output(b.path(), 1.0, &[A1], 0.3);
    part(
        b.path(),
        "response",
        "0",
        0,
        &mut response(1000, 1.0),
        false,
    );
    let r = diff_outputs(a.path(), b.path(), &opts()).unwrap();
    assert!(r.equal);
    assert_eq!(r.stream_notes.len(), 1);
    assert_eq!(r.stream_notes[0].incomplete, vec!["new"]);
}
