//! The command line as users meet it: help, exit codes, messages, and that bad input
//! writes nothing.

use crate::common::*;

#[test]
fn every_command_has_help() {
    let dir = tmp();
    for cmd in [
        "run",
        "simulate",
        "replay",
        "synth",
        "model",
        "paper",
        "bench",
        "record",
        "router",
        "diff",
        "replay-test",
    ] {
        let o = run(&[cmd, "--help"], dir.path());
        assert!(o.status.success(), "{cmd} --help failed: {}", stderr(&o));
        assert!(stdout(&o).contains("Usage"), "{cmd} --help: {}", stdout(&o));
    }
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Each bad recording: exit 2, the message names what it must, and `--out` stays absent.
#[test]
fn bad_recordings_exit_2_name_the_problem_and_write_nothing() {
    let dir = tmp();
    let cases: &[(&str, &str, &[&str])] = &[
        ("empty.csv", "", &["empty.csv"]),
        (
            "header_only.csv",
            "t_s,front_m,rear_m\n",
            &["header_only.csv"],
        ),
        (
            "missing.csv",
            "t_s,front_m\n0,0\n0.001,0\n",
            &["missing.csv", "rear_m"],
        ),
        (
            "nonnum.csv",
            "t_s,front_m,rear_m\n0,0,0\n0.001,abc,0\n0.002,0,0\n",
            &["nonnum.csv", "front_m", "3"],
        ),
        (
            "nan.csv",
            "t_s,front_m,rear_m\n0,0,0\n0.001,0,NaN\n0.002,0,0\n",
            &["nan.csv", "rear_m"],
        ),
        (
            "inf.csv",
            "t_s,front_m,rear_m\n0,0,0\n0.001,inf,0\n0.002,0,0\n",
            &["inf.csv", "front_m"],
        ),
        (
            "backwards.csv",
            "t_s,front_m,rear_m\n0,0,0\n0.002,0,0\n0.001,0,0\n",
            &["backwards.csv", "t_s"],
        ),
        (
            "uneven.csv",
            "t_s,front_m,rear_m\n0,0,0\n0.001,0,0\n0.0025,0,0\n0.0035,0,0\n",
            &["uneven.csv", "t_s"],
        ),
        (
            "truncated.csv",
            "t_s,front_m,rear_m\n0,0,0\n0.001,0\n0.002,0,0\n",
            &["truncated.csv"],
        ),
        ("nospeed.csv", "t_s,road_m\n0,0\n0.001,0\n", &["speed"]),
    ];
    for (name, text, needles) in cases {
        let input = write(dir.path(), name, text);
        let out = dir.path().join(format!("out_{name}"));
        let o = simulate(
            &[input.to_str().unwrap(), "--out", out.to_str().unwrap()],
            dir.path(),
        );
        let err = stderr(&o);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{name}: expected exit 2, got {:?}: {err}",
            o.status.code()
        );
        for n in *needles {
            assert!(
                err.contains(n),
                "{name}: message should mention {n:?}: {err}"
            );
        }
        assert!(
            err.lines().filter(|l| !l.trim().is_empty()).count() <= 3,
            "{name}: one-line cause: {err}"
        );
        assert!(!out.exists(), "{name}: {} was created", out.display());
    }
}

#[test]
fn a_missing_input_file_is_bad_input() {
    let dir = tmp();
    let out = dir.path().join("out");
    let o = simulate(
        &["no_such_file.csv", "--out", out.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no_such_file.csv"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn bad_parameter_files_exit_2_naming_the_key_or_value() {
    let dir = tmp();
    let good = run(&["model", "--print-params"], dir.path());
    assert!(good.status.success(), "{}", stderr(&good));
    let text = stdout(&good);
    assert!(
        text.contains("[[mass]]") && text.contains("[[link]]"),
        "{text}"
    );
    // The printed parameters parse back.
    let p = write(dir.path(), "good.toml", &text);
    let o = run(
        &["model", "--params", p.to_str().unwrap(), "--json"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));

    let unknown = write(
        dir.path(),
        "unknown.toml",
        &format!("{text}\n[extra]\nfoo = 1\n"),
    );
    let o = run(
        &["model", "--params", unknown.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("extra") && stderr(&o).contains("unknown.toml"),
        "{}",
        stderr(&o)
    );

    let negative = write(
        dir.path(),
        "neg.toml",
        &text.replacen("k_n_m = 53640.0", "k_n_m = -5.0", 1),
    );
    assert_ne!(
        text,
        std::fs::read_to_string(&negative).unwrap(),
        "replacement must apply"
    );
    let o = run(
        &["model", "--params", negative.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("head_back") && stderr(&o).contains("-5"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bad_arguments_exit_2() {
    let dir = tmp();
    let input = dataset("sine_2hz_5mm.csv");
    let out = dir.path().join("out");
    for args in [
        vec![
            "simulate",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--window-s",
            "-1",
        ],
        vec![
            "simulate",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--trial",
            "bad/name",
        ],
        vec![
            "simulate",
            input.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--locations",
            "elbow",
        ],
        vec!["simulate", input.to_str().unwrap()],
        vec!["model", "--f-min-hz", "5", "--f-max-hz", "1"],
        vec!["frobnicate"],
    ] {
        let o = run(&args, dir.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!out.exists(), "{args:?} wrote output");
    }
}

#[test]
fn model_json_contract() {
    let dir = tmp();
    let v = run_json(&["model", "--json"], dir.path());
    let eig = v["eigenvalues"].as_array().unwrap();
    assert_eq!(eig.len(), 22);
    for e in eig {
        assert!(e[0].as_f64().unwrap() < 0.0, "eigenvalue {e} is not damped");
    }
    let f = v["transmissibility"]["freq_hz"].as_array().unwrap();
    let f0 = f.first().unwrap().as_f64().unwrap();
    let f1 = f.last().unwrap().as_f64().unwrap();
    assert!(f0 <= 0.5 && f1 >= 11.0, "grid {f0}..{f1}");
    for m in [
        "head",
        "back",
        "torso",
        "thorax",
        "diaphragm",
        "abdomen",
        "pelvis",
        "seat",
        "suspension",
        "front_tire",
        "rear_tire",
    ] {
        let t = v["transmissibility"][m]
            .as_array()
            .unwrap_or_else(|| panic!("{m} missing"));
        assert_eq!(t.len(), f.len());
        // At the lowest frequency everything follows the road.
        assert!((t[0].as_f64().unwrap() - 1.0).abs() < 0.05, "{m}: {}", t[0]);
    }
}

#[test]
fn replay_and_run_refuse_bad_input_with_exit_2() {
    let dir = tmp();
    let bad = write(
        dir.path(),
        "bad.csv",
        "t_s,front_m,rear_m\n0,0,0\n0.001,NaN,0\n",
    );
    let o = run(
        &[
            "replay",
            bad.to_str().unwrap(),
            "--trial",
            "t",
            "--chair",
            "c",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("bad.csv") && stderr(&o).contains("front_m"),
        "{}",
        stderr(&o)
    );
    let o = run(
        &[
            "replay",
            bad.to_str().unwrap(),
            "--trial",
            "no/slash",
            "--chair",
            "c",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));

    let pipe = write(dir.path(), "p.toml", "[source]\nkind = \"live\"\n[sinkz]\n");
    let o = run(&["run", pipe.to_str().unwrap()], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("sinkz"), "{}", stderr(&o));
    let pipe = write(
        dir.path(),
        "r.toml",
        &format!(
            "[source]\nkind = \"replay\"\nfile = \"{}\"\n[sinks]\nparquet_dir = \"out\"\n",
            bad.display()
        ),
    );
    let o = run(&["run", pipe.to_str().unwrap()], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        !dir.path().join("out").exists(),
        "a refused replay wrote output"
    );
    // A bad speed is a configuration error naming the key and the value, never `max`.
    let good = write(
        dir.path(),
        "good.csv",
        "t_s,front_m,rear_m\n0,0,0\n0.001,0,0\n0.002,0,0\n",
    );
    let pipe = write(
        dir.path(),
        "s.toml",
        &format!(
            "[source]\nkind = \"replay\"\nfile = \"{}\"\nspeed = \"fast\"\n[sinks]\nparquet_dir = \"out\"\n",
            good.display()
        ),
    );
    let o = run(&["run", pipe.to_str().unwrap()], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("source.speed") && stderr(&o).contains("\"fast\""),
        "{}",
        stderr(&o)
    );
    assert!(
        !dir.path().join("out").exists(),
        "a refused run wrote output"
    );
}

/// `replay` reads the file once into a temporary spool and publishes from it; when no spool
/// can be made (here: the temporary folder does not exist) it says so and reads the file a
/// second time instead. Both publish every sample.
#[test]
fn replay_spools_and_falls_back_when_the_temporary_folder_fails() {
    let dir = tmp();
    let mut text = String::from("t_s,front_m,rear_m\n");
    for i in 0..2500 {
        text.push_str(&format!("{},{},0\n", i as f64 * 0.001, 1e-3 * i as f64));
    }
    let input = write(dir.path(), "ok.csv", &text);
    for tmpdir in [None, Some(dir.path().join("no-such-folder"))] {
        let mut cmd = bin();
        cmd.args([
            "replay",
            input.to_str().unwrap(),
            "--trial",
            "t",
            "--chair",
            "c",
            "--speed",
            "max",
            "--wait-s",
            "0",
            "--listen",
            &endpoint(free_port()),
        ])
        .current_dir(dir.path());
        if let Some(t) = &tmpdir {
            cmd.env("TMPDIR", t);
        }
        let o = cmd.output().unwrap();
        let err = stderr(&o);
        assert!(o.status.success(), "{err}");
        assert!(err.contains("read and checked 2500 samples"), "{err}");
        assert!(err.contains("3 chunks"), "{err}");
        assert_eq!(
            err.contains("temporary spool file"),
            tmpdir.is_some(),
            "fallback note only when the spool failed: {err}"
        );
    }
}

/// `wheelvib weighting`: the digital weighting at a rate against the analog ISO 8041-1
/// response, checked against values published in ISO 8041-1 Annex B (Tables B.5 and B.8,
/// as transcribed in github.com/jmrplens/phonometry, tests/reference_data/vibration.py),
/// not against the crate's own formula.
#[test]
fn weighting_command_compares_digital_and_analog_and_refuses_bad_input() {
    let dir = tmp();
    let floats = |v: &serde_json::Value, key: &str| -> Vec<f64> {
        v[key]
            .as_array()
            .unwrap_or_else(|| panic!("{key} is an array"))
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let band = |freqs: &[f64], f: f64| {
        freqs
            .iter()
            .position(|&g| (g / f - 1.0).abs() < 1e-3)
            .unwrap_or_else(|| panic!("no band at {f} Hz in {freqs:?}"))
    };

    // Wk at 1 kHz: 37 bands 0.1 ... 398 Hz (fs/2.5 = 400).
    let v = run_json(&["weighting", "wk", "--fs", "1000", "--json"], dir.path());
    assert_eq!(v["weighting"], "wk");
    assert_eq!(v["fs_hz"], 1000.0);
    let (freq, digital, analog) = (
        floats(&v, "freq_hz"),
        floats(&v, "digital"),
        floats(&v, "analog"),
    );
    assert_eq!(freq.len(), 37);
    assert!((freq[0] - 0.1).abs() < 1e-12 && (freq[36] - 398.107).abs() < 1e-2);
    assert_eq!((digital.len(), analog.len()), (37, 37));
    for (f, want) in [
        (1.0, 0.4825),
        (6.31, 1.054),
        (15.85, 0.7743),
        (0.1, 0.03121),
    ] {
        let i = band(&freq, f);
        // Annex B prints four significant figures.
        for got in [digital[i], analog[i]] {
            assert!(
                (got / want - 1.0).abs() < 1e-3,
                "Wk {f} Hz: {got} vs {want}"
            );
        }
    }
    let diff = floats(&v, "diff_db");
    let required = v["required"].as_array().unwrap();
    for i in 0..freq.len() {
        assert!((diff[i] - 20.0 * (digital[i] / analog[i]).log10()).abs() < 1e-9);
        if required[i].as_bool().unwrap() {
            assert!(diff[i].abs() <= 0.1, "{} Hz: {} dB", freq[i], diff[i]);
        }
    }
    assert!(v["worst_dense_diff_db"].as_f64().unwrap() <= 0.1);

    // Wf at 2 kHz, where the crate's earlier design was 33 % low.
    let v = run_json(&["weighting", "wf", "--fs", "2000", "--json"], dir.path());
    let (freq, digital) = (floats(&v, "freq_hz"), floats(&v, "digital"));
    for (f, want) in [(0.1585, 1.004), (0.1, 0.6951), (0.5012, 0.2225)] {
        let got = digital[band(&freq, f)];
        assert!(
            (20.0 * (got / want).log10()).abs() < 0.1 + 0.005,
            "Wf {f} Hz: {got} vs {want}"
        );
    }

    // The table: every band on a line, the requirement's summary at the end.
    let o = run(&["weighting", "wd", "--fs", "500"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("Wd at fs = 500 Hz"), "{text}");
    assert!(text.contains("(within)"), "{text}");
    // Up to fs/2.5 = 200 Hz: the 199.5 Hz band is the last.
    assert!(
        text.contains("199.52623") && !text.contains("251.18864"),
        "{text}"
    );

    // --plot: one complete PNG, no temporary file left.
    let png = dir.path().join("wk.png");
    let o = run(
        &[
            "weighting",
            "wk",
            "--fs",
            "250",
            "--plot",
            png.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..4], b"\x89PNG");
    assert!(
        files_below(dir.path())
            .iter()
            .all(|p| !p.to_string_lossy().contains("inprogress")),
        "{:?}",
        files_below(dir.path())
    );

    // Bad input: exit 2 with a message naming the value.
    for (args, needles) in [
        (vec!["weighting", "wz", "--fs", "1000"], vec!["wz"]),
        (vec!["weighting", "wk", "--fs", "200"], vec!["250", "200"]),
        (
            vec!["weighting", "wk", "--fs", "5e6"],
            vec!["5000000", "1000000"],
        ),
        (vec!["weighting", "wk", "--fs", "nan"], vec!["NaN"]),
        (
            vec!["weighting", "wk", "--fs", "1000", "--f-max-hz", "600"],
            vec!["600", "500"],
        ),
    ] {
        let o = run(&args, dir.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        for n in needles {
            assert!(err.contains(n), "{args:?}: {err:?} lacks {n:?}");
        }
    }
    let o = run(&["weighting", "--help"], dir.path());
    assert!(o.status.success() && stdout(&o).contains("ISO 8041-1"));
}

/// Each bad `[exposure]` or `[occupant]` setting (`simulate --metrics`, and the same tables
/// in a pipeline file for `run`): exit 2, the message names the key and the value, nothing
/// is written.
#[test]
fn bad_metrics_settings_exit_2_naming_key_and_value() {
    let dir = tmp();
    let rec = dir.path().join("sine.csv");
    let o = run(
        &[
            "synth",
            "sine",
            "--duration-s",
            "2",
            "--out",
            rec.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let cases = [
        (
            "[exposure]\nx = { weighting = \"wz\", k = 1.4 }\n",
            &["exposure.x.weighting", "\"wz\""][..],
        ),
        (
            "[exposure.at.seat]\ny = { weighting = \"wd\", k = 0 }\n",
            &["exposure.at.seat.y.k", "= 0"][..],
        ),
        (
            "[exposure]\nz = { weighting = \"wk\", k = -1.0 }\n",
            &["exposure.z.k", "-1"][..],
        ),
        (
            "[exposure.at.wheel]\nz = { weighting = \"wk\", k = 1 }\n",
            &["exposure.at.wheel", "wheel"][..],
        ),
        (
            "[occupant]\nsex = \"male\"\nage_years = -3\nyears = 20\n",
            &["occupant.age_years", "-3"][..],
        ),
        (
            "[occupant]\nsex = \"other\"\nage_years = 30\nyears = 5\n",
            &["occupant.sex", "other"][..],
        ),
        (
            "[occupant]\nsex = \"female\"\nage_years = 30\nyears = 0\n",
            &["occupant.years", "0"][..],
        ),
        (
            "[occupant]\nsex = \"female\"\nage_years = 30\nyears = 5\nweibull_alpha = 1.0\n",
            &["weibull_alpha", "weibull_beta"][..],
        ),
        (
            "[exposure]\nlocations = [\"seat\"]\n",
            &["exposure.locations", "--locations"][..],
        ),
        ("[alarms]\nvdv_action_m_s1_75 = 1\n", &["[alarms]"][..]),
    ];
    for (i, (text, needles)) in cases.iter().enumerate() {
        let m = write(dir.path(), &format!("m{i}.toml"), text);
        let out = dir.path().join(format!("out{i}"));
        let o = simulate(
            &[
                rec.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--metrics",
                m.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        for n in *needles {
            assert!(stderr(&o).contains(n), "{text}: no {n:?} in {}", stderr(&o));
        }
        assert!(!out.exists(), "{text}: wrote {}", out.display());
    }
    // The same tables in a pipeline file: `run` refuses it before starting.
    let p = write(
        dir.path(),
        "bad.toml",
        &format!(
            "[source]\nkind = \"replay\"\nfile = \"{}\"\n[exposure]\nx = {{ weighting = \"wd\", k = 0.0 }}\n",
            rec.display()
        ),
    );
    let o = run(&["run", p.to_str().unwrap()], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("exposure.x.k"), "{}", stderr(&o));
}

/// ARCHITECTURE.md's crate table lists, for each crate, exactly the wheelvib crates and the
/// third-party crates of its manifest's `[dependencies]`, and every workspace crate has a row.
#[test]
fn architecture_crate_table_matches_the_manifests() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let doc = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    let split = |cell: &str| -> std::collections::BTreeSet<String> {
        cell.split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty() && s != "—")
            .collect()
    };
    // Rows: | layer | `name` (`crates/dir`) | what | wheelvib crates | third-party |
    let mut rows = std::collections::BTreeMap::new();
    for line in doc.lines().filter(|l| l.contains("(`crates/")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').collect();
        assert_eq!(cells.len(), 5, "a crate row has five cells: {line}");
        let dir = cells[1]
            .split("(`crates/")
            .nth(1)
            .and_then(|s| s.split('`').next())
            .unwrap()
            .to_string();
        rows.insert(dir, (split(cells[3]), split(cells[4])));
    }
    let manifest: toml::Table =
        toml::from_str(&std::fs::read_to_string(root.join("Cargo.toml")).unwrap()).unwrap();
    let members = manifest["workspace"]["members"].as_array().unwrap();
    assert_eq!(rows.len(), members.len(), "one row per workspace member");
    for m in members {
        let dir = m.as_str().unwrap().trim_start_matches("crates/");
        let crate_toml: toml::Table = toml::from_str(
            &std::fs::read_to_string(root.join(m.as_str().unwrap()).join("Cargo.toml")).unwrap(),
        )
        .unwrap();
        let deps = crate_toml
            .get("dependencies")
            .and_then(|d| d.as_table())
            .map(|t| t.keys().cloned().collect::<Vec<_>>())
            .unwrap_or_default();
        let internal: std::collections::BTreeSet<String> = deps
            .iter()
            .filter_map(|d| d.strip_prefix("wheelvib-").map(str::to_string))
            .collect();
        let third: std::collections::BTreeSet<String> = deps
            .iter()
            .filter(|d| !d.starts_with("wheelvib-"))
            .cloned()
            .collect();
        let (doc_internal, doc_third) = rows
            .get(dir)
            .unwrap_or_else(|| panic!("ARCHITECTURE.md has no row for crates/{dir}"));
        assert_eq!(doc_internal, &internal, "crates/{dir}: wheelvib crates");
        assert_eq!(doc_third, &third, "crates/{dir}: third-party crates");
    }
}

/// The top-level modules of a crate's sources and which others each names in its code
/// (`crate::<module>`, outside comments and the `#[cfg(test)] mod tests` block).
fn module_imports(src: &std::path::Path) -> std::collections::BTreeMap<String, Vec<String>> {
    fn files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut all = Vec::new();
    files(src, &mut all);
    let mut edges: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    for path in all {
        let rel = path.strip_prefix(src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "lib" || top == "main" || rel.ends_with("tests.rs") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let code = text.split("#[cfg(test)]\nmod tests {").next().unwrap();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for part in line.split("crate::").skip(1) {
                let name: String = part
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                let list = edges.entry(top.clone()).or_default();
                if !name.is_empty() && name != top && !list.contains(&name) {
                    list.push(name);
                }
            }
        }
    }
    edges
}

/// No two modules of a crate import each other, directly or through others.
#[test]
fn no_import_cycle_between_modules_of_a_crate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut checked = 0;
    for e in std::fs::read_dir(root.join("crates")).unwrap() {
        let src = e.unwrap().path().join("src");
        if !src.is_dir() {
            continue;
        }
        let edges = module_imports(&src);
        // Depth-first search for a path back to the start.
        for start in edges.keys() {
            let mut stack = vec![(start.clone(), vec![start.clone()])];
            let mut seen = std::collections::BTreeSet::new();
            while let Some((m, path)) = stack.pop() {
                for next in edges.get(&m).into_iter().flatten() {
                    assert!(
                        next != start,
                        "{}: modules import each other: {} -> {next}",
                        src.display(),
                        path.join(" -> ")
                    );
                    if seen.insert(next.clone()) {
                        let mut p = path.clone();
                        p.push(next.clone());
                        stack.push((next.clone(), p));
                    }
                }
            }
        }
        checked += edges.len();
    }
    assert!(checked > 50, "only {checked} modules found");
}
