//! `wheelvib simulate` over an archive: many recordings, every core, only the tables asked
//! for, resumable, a bad file kept to itself. Everything is compared with single-file
//! `simulate` runs of the same recordings, bit for bit.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;

use crate::common::*;

const TABLES: [&str; 4] = ["response", "windows", "alarms", "exposure"];

fn synth(dir: &Path, args: &[&str], out: &Path) {
    let mut a = vec!["synth"];
    a.extend_from_slice(args);
    a.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = run(&a, dir);
    assert!(o.status.success(), "synth: {}", stderr(&o));
}

/// An archive of five recordings named `<trial>_<chair>`: CSV and Parquet, road heights
/// and road profiles with speed, different lengths.
fn archive(dir: &Path) -> PathBuf {
    let a = dir.join("archive");
    std::fs::create_dir_all(a.join("day2")).unwrap();
    synth(
        dir,
        &["sine", "--duration-s", "3.3"],
        &a.join("day1_c1.csv"),
    );
    synth(
        dir,
        &["sweep", "--duration-s", "4"],
        &a.join("day1_c2.parquet"),
    );
    synth(dir, &["threshold"], &a.join("day1_c3.csv"));
    synth(
        dir,
        &["iso8608", "--duration-s", "6", "--seed", "3"],
        &a.join("day2/day2_c1.parquet"),
    );
    synth(
        dir,
        &["curb", "--fs-hz", "500"],
        &a.join("day2/day2_c2.csv"),
    );
    a
}

fn recordings(archive: &Path) -> Vec<(PathBuf, &'static str, &'static str)> {
    vec![
        (archive.join("day1_c1.csv"), "day1", "c1"),
        (archive.join("day1_c2.parquet"), "day1", "c2"),
        (archive.join("day1_c3.csv"), "day1", "c3"),
        (archive.join("day2/day2_c1.parquet"), "day2", "c1"),
        (archive.join("day2/day2_c2.csv"), "day2", "c2"),
    ]
}

/// `simulate ARGS` over recordings of the archive, naming their streams from the
/// `<trial>_<chair>` file names the archive here has.
fn simulate_archive(args: &[&str], cwd: &Path) -> std::process::Output {
    let mut a = args.to_vec();
    a.extend_from_slice(&["--name-pattern", "{trial}_{chair}"]);
    simulate(&a, cwd)
}

fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "{}\n{}", stdout(o), stderr(o));
}

/// Status column of the per-recording table by trial/chair.
fn statuses(o: &std::process::Output) -> BTreeMap<String, String> {
    stdout(o)
        .lines()
        .skip(1)
        .filter_map(|l| {
            let (status, rest) = if let Some(r) = l.strip_prefix("up to date") {
                ("up to date", r)
            } else if let Some(r) = l.strip_prefix("not started") {
                ("not started", r)
            } else {
                let (s, r) = l.split_once(' ')?;
                (s, r)
            };
            let mut f = rest.split_whitespace();
            let (trial, chair) = (f.next()?, f.next()?);
            Some((format!("{trial}/{chair}"), status.to_string()))
        })
        .collect()
}

fn same_tables(a: &Path, b: &Path, trial: &str, chair: &str, tables: &[&str]) {
    for t in tables {
        let sort = match *t {
            "response" | "alarms" => Some("t_s"),
            "windows" => Some("window"),
            _ => None,
        };
        let x = read_table(a, t, trial, chair, sort);
        let y = read_table(b, t, trial, chair, sort);
        assert_bit_identical(&x, &y, &format!("{t} of {trial}/{chair}"));
    }
}

/// Every part file of a stream's table, with its bytes.
fn bytes_of(out: &Path, table: &str, trial: &str, chair: &str) -> Vec<(PathBuf, Vec<u8>)> {
    files_below(
        &out.join(table)
            .join(format!("trial={trial}"))
            .join(format!("chair={chair}")),
    )
    .into_iter()
    .map(|p| {
        let b = std::fs::read(&p).unwrap();
        (p, b)
    })
    .collect()
}

/// A batch gives each recording exactly what a `simulate` of it alone gives, whatever the
/// number of jobs; with a table selection, those tables (and no others).
#[test]
fn batch_equals_single_file_simulate_bit_for_bit_whatever_the_jobs() {
    let d = tmp();
    let arch = archive(d.path());
    let single = d.path().join("single");
    for (file, trial, chair) in recordings(&arch) {
        simulate_ok(
            &[
                file.to_str().unwrap(),
                "--out",
                single.to_str().unwrap(),
                "--trial",
                trial,
                "--chair",
                chair,
            ],
            d.path(),
        );
    }
    for jobs in ["1", "3"] {
        let out = d.path().join(format!("batch{jobs}"));
        let o = simulate_archive(
            &[
                arch.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--jobs",
                jobs,
            ],
            d.path(),
        );
        ok(&o);
        let st = statuses(&o);
        assert_eq!(st.len(), 5, "{}", stdout(&o));
        assert!(st.values().all(|s| s == "done"), "{st:?}");
        for (_, trial, chair) in recordings(&arch) {
            same_tables(&single, &out, trial, chair, &TABLES);
        }
    }
    // Only some tables: the same rows, and no folder for the others.
    let out = d.path().join("some");
    let pattern = format!("{}/**/*_c2.*", arch.display());
    ok(&simulate_archive(
        &[
            &pattern,
            "--out",
            out.to_str().unwrap(),
            "--tables",
            "windows,exposure,alarms",
            "--compression",
            "lz4",
        ],
        d.path(),
    ));
    assert!(!out.join("response").exists());
    for (trial, chair) in [("day1", "c2"), ("day2", "c2")] {
        same_tables(
            &single,
            &out,
            trial,
            chair,
            &["windows", "exposure", "alarms"],
        );
    }
    assert!(
        !out.join("windows/trial=day1/chair=c1").exists(),
        "the pattern picked c2 only"
    );
}

/// The second run skips everything; changing one input file re-runs exactly that
/// recording; changing a setting re-runs all of them; `--force` re-runs; a table choice
/// already written is up to date, a new compression re-runs.
#[test]
fn skipping_re_runs_exactly_the_affected_recordings() {
    let d = tmp();
    let arch = archive(d.path());
    let out = d.path().join("out");
    let base = [arch.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let run_with = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        let o = simulate_archive(&a, d.path());
        ok(&o);
        statuses(&o)
    };
    let all = |st: &BTreeMap<String, String>, want: &str| {
        assert_eq!(st.len(), 5, "{st:?}");
        assert!(st.values().all(|s| s == want), "want all {want}: {st:?}");
    };
    all(&run_with(&[]), "done");
    let before: Vec<_> = recordings(&arch)
        .iter()
        .flat_map(|(_, t, c)| TABLES.map(|tab| bytes_of(&out, tab, t, c)))
        .collect();
    all(&run_with(&[]), "up to date");
    // New contents for one file (same name, same size class): only it runs again.
    synth(
        d.path(),
        &["sweep", "--duration-s", "4", "--f-end-hz", "9"],
        &arch.join("day1_c2.parquet"),
    );
    let st = run_with(&[]);
    assert_eq!(st["day1/c2"], "done", "{st:?}");
    assert_eq!(
        st.values().filter(|s| *s == "up to date").count(),
        4,
        "{st:?}"
    );
    let after: Vec<_> = recordings(&arch)
        .iter()
        .flat_map(|(_, t, c)| TABLES.map(|tab| bytes_of(&out, tab, t, c)))
        .collect();
    for (i, (b, a)) in before.iter().zip(&after).enumerate() {
        let rec = i / 4;
        if rec == 1 {
            assert!(b != a, "day1/c2 {} was not rewritten", TABLES[i % 4]);
        } else {
            assert!(
                b == a,
                "recording {rec} table {} was touched",
                TABLES[i % 4]
            );
        }
    }
    // A changed setting concerns every recording.
    all(&run_with(&["--window-s", "0.5"]), "done");
    all(&run_with(&["--window-s", "0.5"]), "up to date");
    all(&run_with(&["--window-s", "0.5", "--force"]), "done");
    // Tables already written with these settings: up to date; another compression: not.
    all(
        &run_with(&["--window-s", "0.5", "--tables", "exposure"]),
        "up to date",
    );
    all(
        &run_with(&[
            "--window-s",
            "0.5",
            "--tables",
            "exposure",
            "--compression",
            "lz4",
        ]),
        "done",
    );
    // Moving the archive keeps it current: the fingerprint is the content.
    let moved = d.path().join("moved");
    std::fs::rename(&arch, &moved).unwrap();
    let o = simulate_archive(
        &[
            moved.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--window-s",
            "0.5",
            "--tables",
            "exposure",
            "--compression",
            "lz4",
        ],
        d.path(),
    );
    ok(&o);
    all(&statuses(&o), "up to date");
}

/// A run that leaves a table out removes that table's parts when they describe other
/// settings (so a folder never mixes two settings), and keeps them when they are current.
#[test]
fn tables_left_out_are_kept_when_current_and_removed_when_stale() {
    let d = tmp();
    let arch = archive(d.path());
    let input = arch.join("day1_c1.csv");
    let out = d.path().join("out");
    let args = |extra: &[&str]| {
        let mut a = vec![input.to_str().unwrap(), "--out", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let go = |extra: &[&str]| {
        let a = args(extra);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        simulate_ok(&a, d.path());
    };
    go(&["--trial", "t", "--chair", "c"]);
    go(&[
        "--trial", "t", "--chair", "c", "--tables", "windows", "--force",
    ]);
    assert!(
        !files_below(&out.join("response/trial=t/chair=c")).is_empty(),
        "current response kept"
    );
    go(&[
        "--trial",
        "t",
        "--chair",
        "c",
        "--tables",
        "windows",
        "--window-s",
        "0.25",
    ]);
    for t in ["response", "alarms", "exposure"] {
        assert!(
            files_below(&out.join(format!("{t}/trial=t/chair=c"))).is_empty(),
            "stale {t} removed"
        );
    }
    assert!(!files_below(&out.join("windows/trial=t/chair=c")).is_empty());
}

/// One corrupt file among good ones: every good file's outputs, exit 2 naming the bad file,
/// its row and column, and nothing at all of the bad one (it fails part-way, after its
/// outputs were begun).
#[test]
fn a_corrupt_file_among_good_ones_is_reported_and_the_others_complete() {
    let d = tmp();
    let arch = archive(d.path());
    // 3000 good rows, then a bad value: found after the stream has begun writing.
    let mut text = String::from("t_s,front_m,rear_m\n");
    for i in 0..5000 {
        let v = if i == 3000 {
            "oops".to_string()
        } else {
            format!("{}", (i as f64 * 0.01).sin() * 1e-3)
        };
        text.push_str(&format!("{},{v},0.0\n", i as f64 * 1e-3));
    }
    std::fs::write(arch.join("day1_bad.csv"), text).unwrap();
    // A Parquet file cut short.
    let good = std::fs::read(arch.join("day1_c2.parquet")).unwrap();
    std::fs::write(arch.join("day3_cut.parquet"), &good[..good.len() / 2]).unwrap();
    let out = d.path().join("out");
    let o = simulate_archive(
        &[
            arch.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "2",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}\n{}", stdout(&o), stderr(&o));
    let err = stderr(&o);
    for needle in [
        "day1_bad.csv",
        "row 3001",
        "front_m",
        "oops",
        "day3_cut.parquet",
    ] {
        assert!(err.contains(needle), "{needle:?} in {err}");
    }
    let last = err.lines().last().unwrap();
    assert!(
        last.contains("2 of 7")
            && last.contains("day1_bad.csv")
            && last.contains("day3_cut.parquet"),
        "{last}"
    );
    let st = statuses(&o);
    assert_eq!(st["day1/bad"], "FAILED");
    assert_eq!(st["day3/cut"], "FAILED");
    let single = d.path().join("single");
    for (file, trial, chair) in recordings(&arch) {
        simulate_ok(
            &[
                file.to_str().unwrap(),
                "--out",
                single.to_str().unwrap(),
                "--trial",
                trial,
                "--chair",
                chair,
            ],
            d.path(),
        );
        same_tables(&single, &out, trial, chair, &TABLES);
    }
    for t in TABLES {
        for s in ["trial=day1/chair=bad", "trial=day3"] {
            let p = out.join(t).join(s);
            assert!(!p.exists(), "{} exists: {:?}", p.display(), files_below(&p));
        }
    }
    // --fail-fast: one job, the bad file first: nothing after it starts.
    let out2 = d.path().join("out2");
    let o = simulate_archive(
        &[
            arch.join("day1_bad.csv").to_str().unwrap(),
            arch.join("day1_c1.csv").to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
            "--jobs",
            "1",
            "--fail-fast",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(statuses(&o)["day1/c1"], "not started");
    assert!(!out2.join("exposure/trial=day1/chair=c1").exists());
}

/// A manifest names trials, chairs and start times; `wheelvib exposure` puts each stream
/// on its day from them, and works with only the exposure table written.
#[test]
fn a_manifest_names_streams_and_their_days_for_the_exposure_report() {
    let d = tmp();
    let arch = archive(d.path());
    let m = arch.join("manifest.csv");
    std::fs::write(
        &m,
        "file,trial,chair,start_utc\n\
         day1_c1.csv,field,chairA,2026-03-01T08:00:00Z\n\
         day1_c3.csv,field,chairB,2026-03-02T09:30:00+01:00\n\
         day2/day2_c1.parquet,field2,chairA,2026-03-02\n",
    )
    .unwrap();
    let out = d.path().join("out");
    let o = simulate_ok(
        &[
            "--manifest",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--tables",
            "exposure",
        ],
        d.path(),
    );
    assert_eq!(statuses(&o).len(), 3);
    let r = run_json(&["exposure", out.to_str().unwrap(), "--json"], d.path());
    let days: Vec<(String, String)> = r["days"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| {
            (
                d["chair"].as_str().unwrap().into(),
                d["day"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(
        days,
        [
            ("chairA".to_string(), "2026-03-01".to_string()),
            ("chairA".into(), "2026-03-02".into()),
            ("chairB".into(), "2026-03-02".into())
        ]
    );
    let missing: Vec<&str> = r["missing_tables"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(missing, ["windows", "alarms"]);
    // Inputs with a manifest select its rows; an unlisted file and a bad row are refused.
    let o = simulate(
        &[
            arch.join("day2/day2_c2.csv").to_str().unwrap(),
            "--manifest",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not listed"), "{}", stderr(&o));
    std::fs::write(
        &m,
        "file,trial,chair,start_utc\nday1_c1.csv,field,chair A,\n",
    )
    .unwrap();
    let o = simulate(
        &[
            "--manifest",
            m.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("manifest.csv") && e.contains("row 1") && e.contains("chair"),
        "{e}"
    );
    // Without exposure the report says what it needs.
    let only = d.path().join("only_windows");
    simulate_ok(
        &[
            arch.join("day1_c1.csv").to_str().unwrap(),
            "--out",
            only.to_str().unwrap(),
            "--tables",
            "windows",
        ],
        d.path(),
    );
    let o = run(&["exposure", only.to_str().unwrap()], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--tables"), "{}", stderr(&o));
}

/// A decimated response table: one row per 10 samples, and every column's largest
/// magnitude is the full-rate one (the peak mode), next to the exact windows table.
#[test]
fn decimated_response_keeps_every_peak() {
    let d = tmp();
    let input = d.path().join("bump.csv");
    synth(d.path(), &["threshold"], &input);
    let full = d.path().join("full");
    let dec = d.path().join("dec");
    for (out, extra) in [(&full, vec![]), (&dec, vec!["--response-hz", "100"])] {
        let mut a = vec![input.to_str().unwrap(), "--out", out.to_str().unwrap()];
        a.extend(extra);
        simulate_ok(&a, d.path());
    }
    let f = read_table(&full, "response", "bump", "0", Some("t_s"));
    let g = read_table(&dec, "response", "bump", "0", Some("t_s"));
    assert_eq!(g.height(), f.height().div_ceil(10));
    for name in f.get_column_names() {
        let peak = |df: &polars::prelude::DataFrame| {
            df.column(name.as_str())
                .unwrap()
                .f64()
                .unwrap()
                .into_no_null_iter()
                .fold(0.0f64, |m, v| m.max(v.abs()))
        };
        if name.as_str() != "t_s" {
            assert_eq!(peak(&f).to_bits(), peak(&g).to_bits(), "{name}");
        }
    }
    same_tables(&full, &dec, "bump", "0", &["windows", "exposure", "alarms"]);
}

/// Ctrl-C part-way: the run stops with exit 130, every stream is complete in every table or
/// absent, and no temporary is left. (Where the signal lands is up to the machine; the
/// property holds wherever it does.)
#[test]
fn ctrl_c_leaves_only_complete_partitions() {
    let d = tmp();
    let arch = d.path().join("arch");
    std::fs::create_dir_all(&arch).unwrap();
    synth(
        d.path(),
        &["sine", "--duration-s", "1"],
        &arch.join("t_a.csv"),
    );
    synth(
        d.path(),
        &["iso8608", "--duration-s", "1800"],
        &arch.join("t_b.parquet"),
    );
    synth(
        d.path(),
        &["sine", "--duration-s", "1"],
        &arch.join("t_c.csv"),
    );
    let out = d.path().join("out");
    let mut child = bin()
        .args([
            "simulate",
            arch.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "1",
            "--tables",
            "windows,alarms,exposure",
            "--name-pattern",
            "{trial}_{chair}",
        ])
        .current_dir(d.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // The first (short) recording is done: the long one is under way.
    loop {
        let l = lines.next().expect("stderr closed").unwrap();
        if l.starts_with("[1/3] done") {
            break;
        }
    }
    let st = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    let status = child.wait().unwrap();
    let finished_all = rest.iter().any(|l| l.starts_with("[3/3]"));
    assert_eq!(
        status.code(),
        Some(if finished_all { 0 } else { 130 }),
        "{rest:#?}"
    );
    // One message, simulate's own: what an interrupted `simulate` does (not the streaming
    // commands' "flushing every output").
    let said = |what: &str| rest.iter().filter(|l| l.contains(what)).count();
    assert_eq!(said("flushing every output"), 0, "{rest:#?}");
    if !finished_all {
        assert_eq!(
            said("wheelvib: interrupted: no new recording starts"),
            1,
            "{rest:#?}"
        );
    }
    for c in ["a", "b", "c"] {
        let present: Vec<bool> = ["windows", "alarms", "exposure"]
            .iter()
            .map(|t| {
                let parts: Vec<PathBuf> =
                    files_below(&out.join(t).join("trial=t").join(format!("chair={c}")));
                assert!(parts.len() <= 1, "{parts:?}");
                !parts.is_empty()
            })
            .collect();
        assert!(
            present.iter().all(|p| *p) || present.iter().all(|p| !*p),
            "chair {c}: tables {present:?}"
        );
        if present[2] {
            let df = read_table(&out, "exposure", "t", c, None);
            assert!(df.height() > 0);
        }
    }
    assert!(
        files_below(&out)
            .iter()
            .all(|p| !p.to_string_lossy().ends_with(".inprogress")),
        "{:?}",
        files_below(&out)
    );
    assert!(
        !files_below(&out.join("exposure/trial=t/chair=a")).is_empty(),
        "a finished first"
    );
}

/// Without a manifest or a pattern a batch names each stream as a single file is named:
/// the stem as the trial, chair 0; `--name-pattern` names both the same way too.
#[test]
fn batch_and_single_file_name_streams_by_one_rule() {
    let d = tmp();
    let a = d.path().join("in");
    std::fs::create_dir_all(&a).unwrap();
    synth(
        d.path(),
        &["sine", "--duration-s", "1"],
        &a.join("kerb.csv"),
    );
    synth(
        d.path(),
        &["sine", "--duration-s", "1"],
        &a.join("ride_c7.csv"),
    );
    let out = d.path().join("batch");
    let o = simulate_ok(
        &[a.to_str().unwrap(), "--out", out.to_str().unwrap()],
        d.path(),
    );
    for (trial, chair) in [("kerb", "0"), ("ride_c7", "0")] {
        assert!(
            out.join(format!("exposure/trial={trial}/chair={chair}"))
                .is_dir(),
            "{trial}/{chair}: {}",
            stdout(&o)
        );
    }
    let single = d.path().join("single");
    simulate_ok(
        &[
            a.join("ride_c7.csv").to_str().unwrap(),
            "--out",
            single.to_str().unwrap(),
            "--name-pattern",
            "{trial}_{chair}",
        ],
        d.path(),
    );
    assert!(single.join("exposure/trial=ride/chair=c7").is_dir());
    // A file the pattern does not match is refused, naming the file, the pattern and the
    // way out.
    let o = simulate(
        &[
            a.to_str().unwrap(),
            "--out",
            d.path().join("p").to_str().unwrap(),
            "--name-pattern",
            "{trial}_{chair}",
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("kerb.csv") && e.contains("{trial}_{chair}") && e.contains("--manifest"),
        "{e}"
    );
}
