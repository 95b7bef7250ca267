//! `wheelvib diff` and `wheelvib replay-test` as users run them: outputs of the real
//! `simulate` / pipeline compared, the reports checked against the tables read back
//! independently with polars.

use std::path::{Path, PathBuf};

use crate::common::*;
use polars::prelude::*;
use serde_json::Value;

const DATASET: &str = "sine_2hz_5mm.csv";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `wheelvib diff A B [extra] --json`: exit code and report.
fn diff_json(a: &Path, b: &Path, extra: &[&str]) -> (i32, Value) {
    let mut args = vec!["diff", a.to_str().unwrap(), b.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = run(&args, a.parent().unwrap());
    let code = o.status.code().unwrap();
    assert!(code == 0 || code == 1, "diff exit {code}: {}", stderr(&o));
    (
        code,
        serde_json::from_slice(&o.stdout).expect("JSON report"),
    )
}

fn table<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["tables"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["table"] == name)
        .unwrap_or_else(|| panic!("no table {name}"))
}

fn stream<'a>(report: &'a Value, name: &str) -> &'a Value {
    &table(report, name)["streams"][0]
}

/// Model parameters with one link's stiffness scaled by `factor`.
fn params_with_k(dir: &Path, link: &str, factor: f64) -> PathBuf {
    let o = run(&["model", "--print-params"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut p: toml::Table = stdout(&o).parse().unwrap();
    let links = p.get_mut("link").unwrap().as_array_mut().unwrap();
    let l = links
        .iter_mut()
        .find(|l| l["name"].as_str() == Some(link))
        .unwrap();
    let k = l["k_n_m"].as_float().unwrap();
    l.as_table_mut()
        .unwrap()
        .insert("k_n_m".into(), toml::Value::Float(k * factor));
    write(dir, &format!("{link}_{factor}.toml"), &p.to_string())
}

/// Equal to the last bits or two: serde_json's float parser (without `float_roundtrip`) may
/// round the shortest decimal the report prints one ulp off.
fn close(json: &Value, x: f64) -> bool {
    let v = json.as_f64().unwrap();
    (v - x).abs() <= 2.0 * f64::EPSILON * x.abs()
}

fn col_f64(df: &DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

#[test]
fn a_folder_equals_itself_and_a_rerun_exit_0() {
    let dir = tmp();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    simulate_stream(&dataset(DATASET), &a, "demo", "0", &[]);
    simulate_stream(&dataset(DATASET), &b, "demo", "0", &[]);
    for other in [&a, &b] {
        let o = run(
            &["diff", a.to_str().unwrap(), other.to_str().unwrap()],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
        assert!(stdout(&o).contains("result: EQUAL"), "{}", stdout(&o));
        let (code, r) = diff_json(&a, other, &[]);
        assert_eq!(code, 0);
        assert_eq!(r["equal"], true);
        for t in ["response", "windows", "alarms", "exposure"] {
            assert_eq!(table(&r, t)["equal"], true, "{t}");
            assert_eq!(table(&r, t)["streams"].as_array().unwrap().len(), 1, "{t}");
        }
    }
}

/// One link 1 % stiffer: exit 1, and the report names every column that moved, with the
/// largest change as the tables themselves give it.
#[test]
fn one_percent_stiffer_link_is_different_exit_1_naming_the_columns_and_the_largest_change() {
    let dir = tmp();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let params = params_with_k(dir.path(), "pelvis_seat", 1.01);
    simulate_stream(&dataset(DATASET), &a, "demo", "0", &[]);
    simulate_stream(
        &dataset(DATASET),
        &b,
        "demo",
        "0",
        &["--params", params.to_str().unwrap()],
    );
    let o = run(
        &["diff", a.to_str().unwrap(), b.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("differ"), "{}", stderr(&o));
    let text = stdout(&o);

    let (code, r) = diff_json(&a, &b, &[]);
    assert_eq!(code, 1);
    assert_eq!(r["equal"], false);
    let s = stream(&r, "response");
    let cols: Vec<&str> = s["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["column"].as_str().unwrap())
        .collect();
    // Independently: the columns whose values moved, from the tables themselves.
    let ta = read_table(&a, "response", "demo", "0", None);
    let tb = read_table(&b, "response", "demo", "0", None);
    let mut moved = Vec::new();
    for name in ta.get_column_names() {
        let (x, y) = (col_f64(&ta, name), col_f64(&tb, name));
        if x.iter().zip(&y).any(|(p, q)| p.to_bits() != q.to_bits()) {
            moved.push(name.to_string());
        }
    }
    let mut listed: Vec<String> = cols.iter().map(|s| s.to_string()).collect();
    listed.sort();
    moved.sort();
    assert_eq!(listed, moved, "every moved column and only those");
    for still in ["t_s", "front_road_m", "rear_road_m"] {
        assert!(!cols.contains(&still), "{still} did not move");
    }
    assert!(cols.contains(&"pelvis_seat_rel_m") && cols.contains(&"seat_acc_m_s2"));
    // Every column's largest difference and its t_s, checked against the tables.
    let t = col_f64(&ta, "t_s");
    for c in s["columns"].as_array().unwrap() {
        let name = c["column"].as_str().unwrap();
        let (x, y) = (col_f64(&ta, name), col_f64(&tb, name));
        let (mut best, mut at) = (0.0f64, 0usize);
        for (i, (p, q)) in x.iter().zip(&y).enumerate() {
            if (q - p).abs() > best {
                (best, at) = ((q - p).abs(), i);
            }
        }
        assert!(
            close(&c["max_abs_diff"], best),
            "{name}: {} vs {best}",
            c["max_abs_diff"]
        );
        assert!(close(&c["max_abs_at"]["key"], t[at]), "{name}");
        assert!(close(&c["max_abs_at"]["baseline"], x[at]), "{name}");
        assert!(c["rows_out_of_tolerance"].as_u64().unwrap() > 0);
    }
    // The text names the largest change (the first column, largest relative to its scale).
    let first = &s["columns"][0];
    let largest = format!(
        "largest change: {} by {:.4e}",
        first["column"].as_str().unwrap(),
        first["max_abs_diff"].as_f64().unwrap()
    );
    assert!(text.contains(&largest), "{largest:?} not in\n{text}");
    for c in &cols[..5] {
        assert!(text.contains(c), "{c} not in the text report");
    }
    // Exposure: the seat's a_w with its relative change, as the tables give it.
    let ea = read_table(&a, "exposure", "demo", "0", None);
    let eb = read_table(&b, "exposure", "demo", "0", None);
    let (wa, wb) = (col_f64(&ea, "aw_m_s2")[0], col_f64(&eb, "aw_m_s2")[0]);
    let rows = stream(&r, "exposure")["exposure"]["rows"]
        .as_array()
        .unwrap();
    // Matched by the text columns: `location` (and `source`, where the outputs have it).
    let seat = rows
        .iter()
        .find(|x| x["key"].as_str().unwrap().starts_with("location=seat"))
        .unwrap();
    let aw = seat["values"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["column"] == "aw_m_s2")
        .unwrap();
    assert!(close(&aw["rel_change"], (wb - wa) / wa.abs()));
    assert!(
        text.contains(&format!("{:+.4} %", 100.0 * (wb - wa) / wa.abs())),
        "{text}"
    );
    // The reason is noted.
    let notes = r["stream_notes"][0]["params"].as_array().unwrap();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0]
            .as_str()
            .unwrap()
            .starts_with("link.pelvis_seat.k_n_m: 25500.0 -> 2575"),
        "{notes:?}"
    );
    // An absolute tolerance just above the largest difference of any response column
    // passes the table; just below, it does not.
    let worst = s["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["max_abs_diff"].as_f64().unwrap())
        .fold(0.0, f64::max);
    for (factor, want) in [(1.000_001, 0), (0.999_999, 1)] {
        let tol = format!("{:e}", worst * factor);
        let (code, _) = diff_json(&a, &b, &["--abs-tol", &tol, "--tables", "response"]);
        assert_eq!(code, want, "--abs-tol {tol}");
    }
}

/// The door threshold raises A(8) alarms at the default levels; a strain warning level of
/// 0.005 adds strain warnings. Those are listed as added, the A(8) alarms matched.
#[test]
fn alarms_added_by_a_lower_alarm_level_are_listed() {
    let dir = tmp();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let lower = write(
        dir.path(),
        "alarms.toml",
        "strain_warning = 0.005\nstrain_critical = 0.42\n",
    );
    let input = dataset("door_threshold_2cm.csv");
    simulate_stream(&input, &a, "demo", "0", &[]);
    simulate_stream(
        &input,
        &b,
        "demo",
        "0",
        &["--alarms", lower.to_str().unwrap()],
    );
    let (code, r) = diff_json(&a, &b, &[]);
    assert_eq!(code, 1);
    for t in ["response", "windows", "exposure"] {
        assert_eq!(
            table(&r, t)["equal"],
            true,
            "alarm levels change only alarms: {t}"
        );
    }
    let al = &stream(&r, "alarms")["alarms"];
    // Independently: the new table's strain alarms; the baseline has none.
    let aa = read_table(&a, "alarms", "demo", "0", None);
    let ab = read_table(&b, "alarms", "demo", "0", None);
    let kinds = |df: &DataFrame| -> Vec<String> {
        df.column("kind")
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .map(|k| k.unwrap_or_default().to_string())
            .collect()
    };
    assert!(aa.height() > 0 && !kinds(&aa).contains(&"strain".to_string()));
    let t_new = col_f64(&ab, "t_s");
    let strain_t: Vec<f64> = kinds(&ab)
        .iter()
        .zip(&t_new)
        .filter(|(k, _)| *k == "strain")
        .map(|(_, t)| *t)
        .collect();
    assert!(!strain_t.is_empty(), "the lower level raises strain alarms");
    assert_eq!(al["matched"].as_u64(), Some(aa.height() as u64));
    assert_eq!(al["removed"].as_array().unwrap().len(), 0);
    let added = al["added"].as_array().unwrap();
    assert_eq!(added.len(), strain_t.len());
    for (x, t) in added.iter().zip(&strain_t) {
        assert_eq!(
            (x["kind"].as_str(), x["level"].as_str()),
            (Some("strain"), Some("warning"))
        );
        assert!(close(&x["t_s"], *t));
        assert!(close(&x["threshold"], 0.005));
    }
    // The text lists them one per line.
    let o = run(
        &["diff", a.to_str().unwrap(), b.to_str().unwrap(), "--all"],
        dir.path(),
    );
    let text = stdout(&o);
    let plus = text
        .lines()
        .filter(|l| l.trim_start().starts_with("+ t_s"))
        .count();
    assert_eq!(plus, added.len(), "{text}");
    assert!(text.contains(&format!("{} added", added.len())), "{text}");
    // The other way round they are removed.
    let (_, r) = diff_json(&b, &a, &[]);
    let al = &stream(&r, "alarms")["alarms"];
    assert_eq!(al["removed"].as_array().unwrap().len(), added.len());
    assert_eq!(al["added"].as_array().unwrap().len(), 0);
}

#[test]
fn a_missing_stream_is_reported() {
    let dir = tmp();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    simulate_stream(&dataset(DATASET), &a, "demo", "0", &[]);
    simulate_stream(&dataset(DATASET), &a, "demo", "1", &[]);
    simulate_stream(&dataset(DATASET), &b, "demo", "0", &[]);
    let (code, r) = diff_json(&a, &b, &[]);
    assert_eq!(code, 1);
    for t in ["response", "windows", "alarms", "exposure"] {
        let only = &table(&r, t)["streams_only_in_baseline"];
        assert_eq!(
            only,
            &serde_json::json!([{"trial": "demo", "chair": "1"}]),
            "{t}"
        );
        assert_eq!(
            table(&r, t)["streams"][0]["equal"],
            true,
            "chair 0 is equal"
        );
    }
    let o = run(
        &["diff", a.to_str().unwrap(), b.to_str().unwrap()],
        dir.path(),
    );
    assert!(
        stdout(&o).contains("streams missing in NEW: trial=demo/chair=1"),
        "{}",
        stdout(&o)
    );
    let (_, r) = diff_json(&b, &a, &[]);
    assert_eq!(
        table(&r, "response")["streams_only_in_new"][0]["chair"],
        "1"
    );
}

#[test]
fn rows_missing_from_a_shorter_recording_are_counted_with_their_span() {
    let dir = tmp();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let text = std::fs::read_to_string(dataset(DATASET)).unwrap();
    let half: String = text.lines().take(5002).map(|l| format!("{l}\n")).collect();
    let short = write(dir.path(), "short.csv", &half);
    simulate_stream(&dataset(DATASET), &a, "demo", "0", &[]);
    simulate_stream(&short, &b, "demo", "0", &[]);
    let (code, r) = diff_json(&a, &b, &["--tables", "response"]);
    assert_eq!(code, 1);
    let s = stream(&r, "response");
    assert_eq!(s["rows_baseline"], 10001);
    assert_eq!(s["rows_new"], 5001);
    assert_eq!(s["rows"]["missing_in_new"], 5000);
    assert_eq!(s["rows"]["from"].as_f64(), Some(5.001));
    assert_eq!(s["rows"]["to"].as_f64(), Some(10.0));
    assert_eq!(
        s["columns"].as_array().unwrap().len(),
        0,
        "the first 5001 rows are the same"
    );
}

#[test]
fn bad_inputs_exit_2_naming_the_folder_or_table() {
    let dir = tmp();
    let good = dir.path().join("good");
    simulate_stream(&dataset(DATASET), &good, "demo", "0", &[]);
    let g = good.to_str().unwrap();
    let expect_2 = |args: &[&str], needles: &[&str]| {
        let o = run(args, dir.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        for n in needles {
            assert!(
                stderr(&o).contains(n),
                "{args:?}: {n:?} not in {}",
                stderr(&o)
            );
        }
        assert!(o.stdout.is_empty(), "no report on bad input");
    };
    expect_2(
        &["diff", g, "no_such_dir"],
        &["no_such_dir", "no such folder"],
    );
    let datasets = repo().join("datasets");
    expect_2(
        &["diff", datasets.to_str().unwrap(), g],
        &["datasets", "not a wheelvib output folder"],
    );
    // A Parquet file that wheelvib did not write, where a part should be.
    let alien = dir.path().join("alien");
    let d = alien.join("response/trial=demo/chair=0");
    std::fs::create_dir_all(&d).unwrap();
    let o = run(
        &[
            "synth",
            "sine",
            "--duration-s",
            "1",
            "--out",
            d.join("part-00000.parquet").to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    expect_2(
        &["diff", g, alien.to_str().unwrap()],
        &[
            "alien/response/trial=demo/chair=0/part-00000.parquet",
            "wheelvib.table",
        ],
    );
    // A part whose metadata names another table.
    let swapped = dir.path().join("swapped");
    std::fs::create_dir_all(&swapped).unwrap();
    copy_dir(&good.join("alarms"), &swapped.join("exposure"));
    expect_2(
        &["diff", g, swapped.to_str().unwrap()],
        &["swapped/exposure", "table `alarms`"],
    );
    expect_2(
        &["diff", g, g, "--tol", "seat_acc_m_s2"],
        &["--tol", "COLUMN=ABS"],
    );
    expect_2(
        &["diff", g, g, "--tol", "no_such_column=1"],
        &["no_such_column"],
    );
    expect_2(&["diff", g, g, "--tables", "respons"], &["respons"]);
    expect_2(&["diff", g, g, "--abs-tol", "-1"], &["tolerance"]);
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

const HINT: &str = "if the change is intended, regenerate the bundled baseline with \
`cargo run -- replay-test tests/replay/spec.toml --update` and commit it";

/// The bundled example: every case replayed over loopback Zenoh equals its baseline.
#[test]
fn bundled_replay_spec_passes() {
    let spec = repo().join("tests/replay/spec.toml");
    let dir = tmp();
    let o = run(&["replay-test", spec.to_str().unwrap()], dir.path());
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{}\n{HINT}", stderr(&o));
    let spec_text = std::fs::read_to_string(&spec).unwrap();
    let cases = spec_text.matches("[[case]]").count();
    assert!(cases >= 2);
    let pass = out.lines().filter(|l| l.starts_with("PASS")).count();
    assert_eq!(pass, cases, "one PASS line per case: {out}");
    assert!(
        out.contains(&format!("{cases} case(s): {cases} passed, 0 failed")),
        "{out}"
    );
}

/// `--update` writes a baseline that then passes and equals the bundled one; a changed
/// pipeline then fails, case by case, until it is updated again.
#[test]
fn replay_test_update_then_pass_then_fail_on_a_change() {
    let dir = tmp();
    let src = repo().join("tests/replay");
    let work = dir.path().join("replay");
    std::fs::create_dir_all(&work).unwrap();
    copy_dir(&src.join("recordings"), &work.join("recordings"));
    std::fs::copy(src.join("spec.toml"), work.join("spec.toml")).unwrap();
    std::fs::copy(src.join("pipeline.toml"), work.join("pipeline.toml")).unwrap();
    let spec = work.join("spec.toml");
    let s = spec.to_str().unwrap();

    // No baseline yet: bad input, naming the folder and the way out.
    let o = run(&["replay-test", s], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--update"), "{}", stderr(&o));

    let o = run(&["replay-test", s, "--update"], dir.path());
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    let created = stdout(&o)
        .lines()
        .filter(|l| l.starts_with("CREATED"))
        .count();
    assert!(created >= 2, "{}", stdout(&o));
    // The same pipeline on the same machine: equal to the bundled baseline, exactly.
    for e in std::fs::read_dir(src.join("baseline")).unwrap().flatten() {
        let (code, r) = diff_json(&e.path(), &work.join("baseline").join(e.file_name()), &[]);
        assert_eq!(code, 0, "{}\n{HINT}", r["tables"]);
    }
    let o = run(&["replay-test", s], dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    // Nothing left behind by the staging folder.
    let hidden: Vec<_> = std::fs::read_dir(work.join("baseline"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");

    // A lower strain warning level in the pipeline: every case fails, naming the alarms.
    let pipe = std::fs::read_to_string(work.join("pipeline.toml")).unwrap();
    let changed = pipe.replace("strain_warning = 0.10", "strain_warning = 0.01");
    assert_ne!(
        changed, pipe,
        "the bundled pipeline sets strain_warning = 0.10"
    );
    std::fs::write(work.join("pipeline.toml"), changed).unwrap();
    let o = run(&["replay-test", s, "--details"], dir.path());
    assert_eq!(o.status.code(), Some(1), "{}{}", stdout(&o), stderr(&o));
    let out = stdout(&o);
    let fails: Vec<&str> = out.lines().filter(|l| l.starts_with("FAIL")).collect();
    assert_eq!(fails.len(), created, "{out}");
    assert!(fails.iter().all(|l| l.contains("alarms +")), "{out}");
    assert!(out.contains("+ t_s"), "--details prints the alarms: {out}");
    // JSON: every case with its report.
    let o = run(&["replay-test", s, "--json"], dir.path());
    assert_eq!(o.status.code(), Some(1));
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["failed"].as_u64(), Some(created as u64));
    assert_eq!(j["cases"][0]["status"], "fail");
    assert_eq!(j["cases"][0]["report"]["equal"], false);
    // Update rewrites them; then they pass.
    let o = run(&["replay-test", s, "--update"], dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        stdout(&o)
            .lines()
            .filter(|l| l.starts_with("UPDATED"))
            .count(),
        created
    );
    let o = run(&["replay-test", s], dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
}

#[test]
fn replay_test_refuses_bad_specs_with_exit_2() {
    let dir = tmp();
    let src = repo().join("tests/replay");
    let spec = std::fs::read_to_string(src.join("spec.toml")).unwrap();
    let abs = |s: &str| {
        s.replace("pipeline = \"", &format!("pipeline = \"{}/", src.display()))
            .replace("baseline = \"", &format!("baseline = \"{}/", src.display()))
            .replace(
                "recording = \"",
                &format!("recording = \"{}/", src.display()),
            )
    };
    let cases: &[(&str, String, &[&str])] = &[
        (
            "unknown.toml",
            format!("{}\nbogus = 1\n", abs(&spec)),
            &["unknown.toml", "bogus"],
        ),
        (
            "norec.toml",
            abs(&spec.replacen(
                "recording = \"recordings/",
                "recording = \"recordings/no_such_",
                1,
            )),
            &["norec.toml", "no_such_"],
        ),
        (
            "badtol.toml",
            abs(&spec.replacen("abs = 1e-9", "abs = -1", 1)),
            &["badtol.toml", "tolerance"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = write(dir.path(), name, text);
        let o = run(&["replay-test", p.to_str().unwrap()], dir.path());
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        for n in *needles {
            assert!(
                stderr(&o).contains(n),
                "{name}: {n:?} not in {}",
                stderr(&o)
            );
        }
    }
    let p = write(dir.path(), "ok.toml", &abs(&spec));
    let o = run(
        &[
            "replay-test",
            p.to_str().unwrap(),
            "--out",
            src.join("baseline").to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is the baseline folder"),
        "{}",
        stderr(&o)
    );
    let o = run(
        &["replay-test", p.to_str().unwrap(), "--case", "nope"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nope"), "{}", stderr(&o));
}
