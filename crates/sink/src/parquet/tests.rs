#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::fs::File;

use std::sync::Arc;

use polars::prelude::{
    ChunkAgg, DataFrame, DataType, Field, LazyFrame, ParquetReader, PlRefPath, ScanArgsParquet,
    Schema, SerReader, SortMultipleOptions,
};
use wheelvib_exposure::alarm::AlarmLevel;

use super::*;
use crate::MemorySink;
use crate::testutil::{alarm, chunk, exposure_rows, stream_info, window};

fn all_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn parquet_files(dir: &Path) -> Vec<PathBuf> {
    all_files(dir)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect()
}

fn metadata(path: &Path) -> HashMap<String, String> {
    let mut r = ParquetReader::new(File::open(path).unwrap());
    let md = r.get_metadata().unwrap();
    md.key_value_metadata
        .clone()
        .unwrap_or_default()
        .into_iter()
        .map(|kv| (kv.key, kv.value.unwrap_or_default()))
        .collect()
}

fn scan(dir: &Path, table: &str) -> DataFrame {
    let hive_schema = Arc::new(Schema::from_iter([
        Field::new("trial".into(), DataType::String),
        Field::new("chair".into(), DataType::String),
    ]));
    let mut args = ScanArgsParquet::default();
    args.hive_options.enabled = Some(true);
    args.hive_options.schema = Some(hive_schema);
    let path = PlRefPath::new(dir.join(table).to_str().unwrap());
    LazyFrame::scan_parquet(path, args)
        .unwrap()
        .collect()
        .unwrap()
}

/// Feeds both a Parquet sink and a memory sink the same data.
fn write_stream(
    sink: &mut ParquetSink,
    mem: &mut MemorySink,
    trial: &str,
    chair: &str,
    sizes: &[usize],
    complete: bool,
) {
    let info = stream_info(trial, chair);
    sink.begin_stream(&info).unwrap();
    mem.begin_stream(&info).unwrap();
    let mut start = 0;
    for (k, n) in sizes.iter().enumerate() {
        let c = chunk(&info.schema, start, *n, k as u64);
        sink.response(&info.id, &c).unwrap();
        mem.response(&info.id, &c).unwrap();
        start += n;
    }
    for k in 0..3 {
        sink.window(&info.id, &window(k)).unwrap();
        mem.window(&info.id, &window(k)).unwrap();
    }
    for a in [
        alarm(0.5, AlarmLevel::Warning),
        alarm(0.75, AlarmLevel::Critical),
    ] {
        sink.alarm(&info.id, &a).unwrap();
        mem.alarm(&info.id, &a).unwrap();
    }
    sink.exposure(&info.id, &exposure_rows()).unwrap();
    mem.exposure(&info.id, &exposure_rows()).unwrap();
    sink.end_stream(&info.id, complete).unwrap();
    mem.end_stream(&info.id, complete).unwrap();
}

#[test]
fn round_trip_is_bit_for_bit_through_polars_hive_scan() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        row_group_rows: 512,
        part_max_rows: 1000,
        overwrite: true,
        ..ParquetOptions::default()
    };
    let mut sink = ParquetSink::new(dir.path(), opts);
    let mut mem = MemorySink::new();
    write_stream(&mut sink, &mut mem, "trialA", "c-1", &[700, 1, 1299], true);
    let report = sink.finish().unwrap();
    assert_eq!(report.response_rows, 2000);

    // Two full parts of 1000 rows; row groups of at most 512 rows.
    let resp_dir = ParquetSink::stream_dir(
        dir.path(),
        "response",
        &crate::testutil::sid("trialA", "c-1"),
    );
    let parts = parquet_files(&resp_dir);
    assert_eq!(parts.len(), 2, "{parts:?}");
    for p in &parts {
        let mut r = ParquetReader::new(File::open(p).unwrap());
        let md = r.get_metadata().unwrap();
        assert_eq!(md.num_rows, 1000);
        assert!(md.row_groups.iter().all(|g| g.num_rows() <= 512));
    }

    let rec = mem.recorded();
    let stream = rec.stream(&crate::testutil::sid("trialA", "c-1")).unwrap();
    let df = scan(dir.path(), "response")
        .sort(["t_s"], SortMultipleOptions::default())
        .unwrap();
    assert_eq!(df.height(), 2000);
    for name in &stream.info.schema.columns {
        let want = stream.column(name).unwrap();
        let got: Vec<f64> = df
            .column(name)
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect();
        assert_eq!(want.len(), got.len());
        for (i, (w, g)) in want.iter().zip(&got).enumerate() {
            assert_eq!(w.to_bits(), g.to_bits(), "{name} row {i}: {w:e} != {g:e}");
        }
    }
    // The hive path supplies trial and chair.
    let trial = df.column("trial").unwrap().str().unwrap();
    assert!(trial.iter().map(|x| x.unwrap()).all(|t| t == "trialA"));
    let chair = df.column("chair").unwrap().str().unwrap();
    assert!(chair.iter().map(|x| x.unwrap()).all(|t| t == "c-1"));

    // windows
    let w = scan(dir.path(), "windows");
    assert_eq!(w.height(), 3);
    let win: Vec<u64> = w
        .column("window")
        .unwrap()
        .u64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    assert_eq!(win, vec![0, 1, 2]);
    let rel = w
        .column("back_pelvis_peak_rel_m")
        .unwrap()
        .f64()
        .unwrap()
        .get(1)
        .unwrap();
    assert_eq!(rel.to_bits(), window(1).link_peak_rel_m[2].to_bits());
    let f = w
        .column("rear_tire_road_dominant_freq_hz")
        .unwrap()
        .f64()
        .unwrap()
        .get(2)
        .unwrap();
    assert_eq!(f.to_bits(), window(2).link_dominant_freq_hz[12].to_bits());
    assert!(w.column("abdomen_pelvis_peak_strain").is_ok());
    assert!(w.column("head_back_peak_t_s").is_ok());

    // alarms
    let a = scan(dir.path(), "alarms");
    assert_eq!(
        a.get_column_names()
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>(),
        [
            "t_s",
            "kind",
            "level",
            "value",
            "threshold",
            "message",
            "trial",
            "chair"
        ]
    );
    let levels: Vec<&str> = a
        .column("level")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|x| x.unwrap())
        .collect();
    assert_eq!(levels, ["warning", "critical"]);
    let msg = a
        .column("message")
        .unwrap()
        .str()
        .unwrap()
        .get(0)
        .unwrap()
        .to_string();
    assert_eq!(msg, stream.alarms[0].message);

    // exposure
    let e = scan(dir.path(), "exposure");
    assert_eq!(e.height(), 2);
    let aw = e.column("aw_m_s2").unwrap().f64().unwrap().sum().unwrap();
    assert_eq!(aw, exposure_rows()[0].aw_m_s2 * 2.0);
    let loc: Vec<&str> = e
        .column("location")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|x| x.unwrap())
        .collect();
    assert_eq!(loc, ["seat", "head"]);
}

#[test]
fn file_metadata_holds_units_params_version_and_end_marker() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        row_group_rows: 100,
        part_max_rows: 150,
        overwrite: true,
        ..ParquetOptions::default()
    };
    let mut sink = ParquetSink::new(dir.path(), opts);
    let mut mem = MemorySink::new();
    write_stream(&mut sink, &mut mem, "t", "0", &[200], true);
    sink.finish().unwrap();
    let id = crate::testutil::sid("t", "0");
    let parts = parquet_files(&ParquetSink::stream_dir(dir.path(), "response", &id));
    assert_eq!(parts.len(), 2);
    let m0 = metadata(&parts[0]);
    let m1 = metadata(&parts[1]);
    assert_eq!(m0["wheelvib.version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(m0["wheelvib.params_toml"], "[masses]\nhead = 5.5\n");
    assert_eq!(m0["wheelvib.dt_s"].parse::<f64>().unwrap(), 0.001);
    assert_eq!(m0["wheelvib.source"], "test.csv");
    assert_eq!(m0["wheelvib.table"], "response");
    assert_eq!(m0["wheelvib.rows"], "150");
    assert_eq!(m0["wheelvib.stream_end"], "continued");
    assert_eq!(m0["wheelvib.complete"], "false");
    assert_eq!(m1["wheelvib.part"], "1");
    assert_eq!(m1["wheelvib.rows"], "50");
    assert_eq!(m1["wheelvib.stream_end"], "complete");
    assert_eq!(m1["wheelvib.complete"], "true");
    let units: serde_json::Value = serde_json::from_str(&m0["wheelvib.units"]).unwrap();
    assert_eq!(units["t_s"], "s");
    assert_eq!(units["pelvis_acc_m_s2"], "m/s^2");
    assert_eq!(units["abdomen_pelvis_strain"], "1");
    let wm = metadata(&parquet_files(&ParquetSink::stream_dir(dir.path(), "windows", &id))[0]);
    let wu: serde_json::Value = serde_json::from_str(&wm["wheelvib.units"]).unwrap();
    assert_eq!(wu["head_back_dominant_freq_hz"], "Hz");
}

#[test]
fn many_streams_get_separate_files_and_incomplete_streams_are_kept_and_marked() {
    let dir = tempfile::tempdir().unwrap();
    let mut sink = ParquetSink::new(dir.path(), ParquetOptions::default());
    let mut mem = MemorySink::new();
    // Interleave three streams.
    let ids = [("t1", "a"), ("t1", "b"), ("t2", "a")];
    for (t, c) in ids {
        let info = stream_info(t, c);
        sink.begin_stream(&info).unwrap();
        mem.begin_stream(&info).unwrap();
    }
    for round in 0..3 {
        for (k, (t, c)) in ids.iter().enumerate() {
            let info = stream_info(t, c);
            let ch = chunk(&info.schema, round * 10, 10, k as u64);
            sink.response(&info.id, &ch).unwrap();
        }
    }
    sink.end_stream(&crate::testutil::sid("t1", "a"), true)
        .unwrap();
    sink.end_stream(&crate::testutil::sid("t1", "b"), false)
        .unwrap();
    // t2/a never ends: finish closes it as incomplete.
    let report = sink.finish().unwrap();
    assert_eq!(report.streams, 3);
    assert_eq!(report.files.len(), 15, "five tables x three streams");
    for (t, c) in ids {
        let id = crate::testutil::sid(t, c);
        // No stream here has segments: no `segments` table.
        assert!(!ParquetSink::stream_dir(dir.path(), "segments", &id).exists());
        for table in TABLES.into_iter().filter(|t| *t != "segments") {
            let files = parquet_files(&ParquetSink::stream_dir(dir.path(), table, &id));
            assert_eq!(files.len(), 1, "{table} {id}");
            let m = metadata(&files[0]);
            let want = if (t, c) == ("t1", "a") {
                "true"
            } else {
                "false"
            };
            assert_eq!(m["wheelvib.complete"], want, "{table} {id}");
        }
    }
    let df = scan(dir.path(), "response");
    assert_eq!(df.height(), 90);
    // The empty alarms part says "no alarms" and still has the columns.
    let a = scan(dir.path(), "alarms");
    assert_eq!(a.height(), 0);
    assert!(a.column("threshold").is_ok());
    assert!(
        all_files(dir.path())
            .iter()
            .all(|p| !p.to_string_lossy().ends_with(".inprogress"))
    );
}

#[test]
fn a_crash_mid_write_leaves_nothing_that_looks_like_a_parquet_file() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        row_group_rows: 64,
        part_max_rows: 1 << 20,
        overwrite: true,
        ..ParquetOptions::default()
    };
    let mut sink = ParquetSink::new(dir.path(), opts);
    let info = stream_info("crash", "0");
    sink.begin_stream(&info).unwrap();
    sink.response(&info.id, &chunk(&info.schema, 0, 1000, 0))
        .unwrap();
    sink.alarm(&info.id, &alarm(0.1, AlarmLevel::Warning))
        .unwrap();
    // The process dies: no end_stream, no finish, not even a destructor.
    std::mem::forget(sink);
    let files = all_files(dir.path());
    assert!(!files.is_empty(), "row groups were written to temporaries");
    assert!(parquet_files(dir.path()).is_empty(), "{files:?}");
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with('.') && name.ends_with(".inprogress"),
            "{name}"
        );
    }
    // A later run of the same stream cleans the temporaries up and writes complete files.
    let mut again = ParquetSink::new(dir.path(), ParquetOptions::default());
    again.begin_stream(&info).unwrap();
    again.end_stream(&info.id, true).unwrap();
    // Parts are made durable in the background; `finish` waits for them.
    again.finish().unwrap();
    assert_eq!(parquet_files(dir.path()).len(), 5);
    assert!(
        all_files(dir.path())
            .iter()
            .all(|p| !p.to_string_lossy().ends_with(".inprogress"))
    );
}

#[test]
fn rerun_replaces_parts_of_the_previous_run_or_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        row_group_rows: 10,
        part_max_rows: 10,
        overwrite: true,
        ..ParquetOptions::default()
    };
    let mut a = ParquetSink::new(dir.path(), opts.clone());
    let mut mem = MemorySink::new();
    write_stream(&mut a, &mut mem, "t", "c", &[35], true);
    // `end_stream` returns before the parts are in place; `finish` waits for them.
    a.finish().unwrap();
    let id = crate::testutil::sid("t", "c");
    assert_eq!(
        parquet_files(&ParquetSink::stream_dir(dir.path(), "response", &id)).len(),
        4
    );
    let mut b = ParquetSink::new(dir.path(), opts.clone());
    let mut mem = MemorySink::new();
    write_stream(&mut b, &mut mem, "t", "c", &[12], true);
    // As above: the new parts land (and the old ones go) by the time `finish` returns.
    b.finish().unwrap();
    assert_eq!(
        parquet_files(&ParquetSink::stream_dir(dir.path(), "response", &id)).len(),
        2
    );
    assert_eq!(scan(dir.path(), "response").height(), 12);
    let mut c = ParquetSink::new(
        dir.path(),
        ParquetOptions {
            overwrite: false,
            ..opts
        },
    );
    let err = c
        .begin_stream(&stream_info("t", "c"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("refusing to overwrite") && err.contains("chair=c/part-0"),
        "{err}"
    );
}

#[test]
fn unwritable_folder_fails_at_begin_stream_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("not_a_folder");
    fs::write(&blocker, b"x").unwrap();
    let out = blocker.join("out");
    let mut sink = ParquetSink::new(&out, ParquetOptions::default());
    let err = sink.begin_stream(&stream_info("t", "c")).unwrap_err();
    assert!(matches!(err, SinkError::Io { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains(&out.display().to_string()), "{msg}");
}

#[test]
fn calls_for_unknown_streams_and_bad_chunks_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mut sink = ParquetSink::new(dir.path(), ParquetOptions::default());
    let info = stream_info("t", "c");
    let c = chunk(&info.schema, 0, 3, 0);
    assert!(matches!(
        sink.response(&info.id, &c),
        Err(SinkError::UnknownStream { .. })
    ));
    sink.begin_stream(&info).unwrap();
    assert!(matches!(
        sink.begin_stream(&info),
        Err(SinkError::DuplicateStream { .. })
    ));
    let mut bad = c.clone();
    bad.columns[3].pop();
    assert!(matches!(
        sink.response(&info.id, &bad),
        Err(SinkError::BadChunk { .. })
    ));
    sink.finish().unwrap();
    assert!(matches!(
        sink.begin_stream(&info),
        Err(SinkError::Finished { .. })
    ));
}

/// A stream that starts again at once in the same sink (a second replay of the same chair):
/// the second run's parts replace the first's, whole. (The first run's parts may still be
/// on their way to disk when the second begins; `Table::begin` waits for them rather than
/// removing their `.inprogress` files. The repetitions give that overlap a chance; the test
/// cannot force it.)
#[test]
fn stream_restarted_at_once_replaces_the_first_run_whole() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        row_group_rows: 10,
        part_max_rows: 10,
        overwrite: true,
        ..ParquetOptions::default()
    };
    let id = crate::testutil::sid("t", "c");
    for _ in 0..5 {
        let mut sink = ParquetSink::new(dir.path(), opts.clone());
        let mut mem = MemorySink::new();
        write_stream(&mut sink, &mut mem, "t", "c", &[35], true);
        write_stream(&mut sink, &mut mem, "t", "c", &[12], true);
        sink.finish().unwrap();
        assert_eq!(
            parquet_files(&ParquetSink::stream_dir(dir.path(), "response", &id)).len(),
            2
        );
        assert_eq!(scan(dir.path(), "response").height(), 12);
    }
}

/// Only the selected tables get folders; every file says what was selected; compression per
/// table as chosen.
#[test]
fn selected_tables_only_and_the_selection_in_the_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        tables: "windows,exposure".parse().unwrap(),
        table_compression: ParquetCompression::Lz4,
        ..ParquetOptions::default()
    };
    let mut sink = ParquetSink::new(dir.path(), opts);
    let mut mem = MemorySink::new();
    write_stream(&mut sink, &mut mem, "t", "c", &[100, 50], true);
    sink.finish().unwrap();
    let files = parquet_files(dir.path());
    let tables: Vec<String> = files
        .iter()
        .map(|p| metadata(p)["wheelvib.table"].clone())
        .collect();
    assert_eq!(tables, ["exposure", "windows"], "{files:?}");
    assert!(!dir.path().join("response").exists() && !dir.path().join("alarms").exists());
    for f in &files {
        let m = metadata(f);
        assert_eq!(m["wheelvib.tables"], "windows,exposure");
        assert_eq!(m["wheelvib.compression"], "lz4");
        assert!(!m.contains_key("wheelvib.response_decimation"));
    }
    assert_eq!(scan(dir.path(), "windows").height(), 3);
    // The default: all six, response uncompressed, the others zstd level 1.
    let dir = tempfile::tempdir().unwrap();
    let mut sink = ParquetSink::new(dir.path(), ParquetOptions::default());
    write_stream(&mut sink, &mut MemorySink::new(), "t", "c", &[10], true);
    sink.finish().unwrap();
    for f in parquet_files(dir.path()) {
        let m = metadata(&f);
        assert_eq!(
            m["wheelvib.tables"],
            "response,windows,alarms,exposure,spectra,segments"
        );
        let want = if m["wheelvib.table"] == "response" {
            assert_eq!(m["wheelvib.response_decimation"], "none");
            "none"
        } else {
            "zstd(1)"
        };
        assert_eq!(m["wheelvib.compression"], want, "{}", f.display());
    }
}

/// A decimated response table: one row per bucket counted over the whole stream, whatever
/// the chunks; in peak mode every column's largest magnitude survives.
#[test]
fn decimated_response_keeps_the_peaks_and_says_how() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        response_decimation: Some(Decimation {
            hz: 100.0,
            mode: DecimationMode::Peak,
        }),
        row_group_rows: 7,
        ..ParquetOptions::default()
    };
    let mut sink = ParquetSink::new(dir.path(), opts);
    let mut mem = MemorySink::new();
    // 1005 rows at 1 kHz in chunks that do not line up with the 10-sample buckets.
    write_stream(&mut sink, &mut mem, "t", "c", &[333, 4, 668], true);
    sink.finish().unwrap();
    let df = scan(dir.path(), "response");
    assert_eq!(df.height(), 101);
    let recorded = mem.recorded();
    let rec = recorded.stream(&crate::testutil::sid("t", "c")).unwrap();
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    for (j, name) in names
        .iter()
        .enumerate()
        .filter(|(_, n)| *n != "trial" && *n != "chair")
    {
        let want = rec.column(name).unwrap();
        let got: Vec<f64> = df
            .column(name)
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect();
        if j == 0 {
            let starts: Vec<f64> = want.iter().step_by(10).copied().collect();
            assert_eq!(got, starts, "t_s: each bucket's first time");
            continue;
        }
        let peak = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert_eq!(peak(&got).to_bits(), peak(&want).to_bits(), "{name}");
        for (b, g) in got.iter().enumerate() {
            let seg = &want[b * 10..(b * 10 + 10).min(want.len())];
            assert!(seg.contains(g) && g.abs() == peak(seg), "{name} bucket {b}");
        }
    }
    let m = metadata(&parquet_files(&dir.path().join("response"))[0]);
    assert_eq!(m["wheelvib.response_decimation"], "peak");
    assert_eq!(m["wheelvib.response_stride"], "10");
    assert_eq!(m["wheelvib.response_hz"], "100.0");
    assert_eq!(m["wheelvib.response_dt_s"], "0.01");
    assert_eq!(m["wheelvib.dt_s"], "0.001");
}

/// An aborted stream leaves nothing of its run: the previous run's complete parts stay
/// as they were; a stream that had already rolled to a second part leaves its tables
/// empty rather than a mixture of two runs.
#[test]
fn an_aborted_stream_leaves_the_previous_run_or_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ParquetOptions {
        row_group_rows: 10,
        part_max_rows: 1000,
        ..ParquetOptions::default()
    };
    let id = crate::testutil::sid("t", "c");
    let info = stream_info("t", "c");
    // Nothing before: nothing after, not even the folders.
    let mut sink = ParquetSink::new(dir.path(), opts.clone());
    sink.begin_stream(&info).unwrap();
    sink.response(&id, &chunk(&info.schema, 0, 50, 0)).unwrap();
    sink.abort_stream(&id).unwrap();
    sink.finish().unwrap();
    assert!(
        all_files(dir.path()).is_empty(),
        "{:?}",
        all_files(dir.path())
    );
    assert!(!ParquetSink::stream_dir(dir.path(), "response", &id).exists());
    // A complete earlier run survives an aborted later one.
    let mut first = ParquetSink::new(dir.path(), opts.clone());
    write_stream(&mut first, &mut MemorySink::new(), "t", "c", &[30], true);
    first.finish().unwrap();
    let before: Vec<(PathBuf, Vec<u8>)> = parquet_files(dir.path())
        .into_iter()
        .map(|p| {
            let b = fs::read(&p).unwrap();
            (p, b)
        })
        .collect();
    let mut sink = ParquetSink::new(dir.path(), opts.clone());
    sink.begin_stream(&info).unwrap();
    sink.response(&id, &chunk(&info.schema, 0, 500, 1)).unwrap();
    sink.abort_stream(&id).unwrap();
    sink.finish().unwrap();
    let after: Vec<(PathBuf, Vec<u8>)> = all_files(dir.path())
        .into_iter()
        .map(|p| {
            let b = fs::read(&p).unwrap();
            (p, b)
        })
        .collect();
    assert!(before == after, "the earlier run's files changed");
    let parts = stream_parts(dir.path(), "response", &id).unwrap();
    assert_eq!(parts.len(), 1);
    assert_eq!(parts[0].get("wheelvib.complete"), Some("true"));
    // Rolled past a part of its own, then aborted: that table is emptied.
    let small = ParquetOptions {
        part_max_rows: 20,
        ..opts
    };
    let mut sink = ParquetSink::new(dir.path(), small);
    sink.begin_stream(&info).unwrap();
    sink.response(&id, &chunk(&info.schema, 0, 45, 2)).unwrap();
    sink.abort_stream(&id).unwrap();
    sink.finish().unwrap();
    assert!(
        stream_parts(dir.path(), "response", &id)
            .unwrap()
            .is_empty()
    );
    assert!(!ParquetSink::stream_dir(dir.path(), "response", &id).exists());
    assert_eq!(
        stream_parts(dir.path(), "windows", &id).unwrap().len(),
        1,
        "untouched"
    );
    assert!(
        all_files(dir.path())
            .iter()
            .all(|p| !p.to_string_lossy().ends_with(".inprogress"))
    );
}
