//! Long-term analytics through the real binary, checked against direct computations from
//! the Parquet rows that `simulate` wrote.

use crate::common::*;
use serde_json::Value;

fn col(df: &polars::prelude::DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

fn seat_row(out: &std::path::Path, trial: &str, column: &str) -> f64 {
    let df = read_table(out, "exposure", trial, "0", None);
    let loc: Vec<String> = df
        .column("location")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|x| x.unwrap().to_string())
        .collect();
    let i = loc.iter().position(|l| l == "seat").unwrap();
    col(&df, column)[i]
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    assert!(
        (a - b).abs() <= rel * b.abs().max(1e-300),
        "{what}: {a} vs {b}"
    );
}

#[test]
fn daily_exposure_equals_a_direct_computation_from_the_tables() {
    let dir = tmp();
    let out = dir.path().join("out");
    for (file, trial) in [
        ("iso8608_class_b.csv", "2026-03-01_am"),
        ("iso8608_class_c.csv", "2026-03-01_pm"),
        ("door_threshold_2cm.csv", "2026-03-02_am"),
    ] {
        simulate_ok(
            &[
                dataset(file).to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--trial",
                trial,
            ],
            dir.path(),
        );
    }
    let png = dir.path().join("daily.png");
    let v = run_json(
        &[
            "exposure",
            out.to_str().unwrap(),
            "--json",
            "--plot",
            png.to_str().unwrap(),
        ],
        dir.path(),
    );
    let days = v["days"].as_array().unwrap();
    assert_eq!(days.len(), 2, "{v}");
    let day1 = days.iter().find(|d| d["day"] == "2026-03-01").unwrap();
    let (a, b) = ("2026-03-01_am", "2026-03-01_pm");
    let a8 = (seat_row(&out, a, "a8_m_s2").powi(2) + seat_row(&out, b, "a8_m_s2").powi(2)).sqrt();
    let vdv = (seat_row(&out, a, "vdv_m_s1_75").powi(4) + seat_row(&out, b, "vdv_m_s1_75").powi(4))
        .powf(0.25);
    close(
        day1["a8_m_s2"].as_f64().unwrap(),
        a8,
        1e-12,
        "combined A(8)",
    );
    close(
        day1["vdv_m_s1_75"].as_f64().unwrap(),
        vdv,
        1e-12,
        "total VDV",
    );
    // Peak strain straight from the raw response rows.
    let raw_peak = [a, b]
        .iter()
        .flat_map(|t| {
            col(
                &read_table(&out, "response", t, "0", None),
                "abdomen_pelvis_strain",
            )
        })
        .fold(0.0f64, |m, s| m.max(s.abs()));
    close(
        day1["peak_strain"].as_f64().unwrap(),
        raw_peak,
        1e-12,
        "peak strain",
    );
    // A(8) of a record straight from the raw seat acceleration: Wk-weighted r.m.s. over T.
    let resp = read_table(&out, "response", a, "0", None);
    let acc = col(&resp, "seat_acc_m_s2");
    let aw = wheelvib_exposure::aw_batch(
        &wheelvib_exposure::weighted_batch(wheelvib_exposure::Weighting::Wk, 1000.0, &acc).unwrap(),
    );
    let t = acc.len() as f64 / 1000.0;
    close(
        seat_row(&out, a, "a8_m_s2"),
        aw * (t / 28800.0).sqrt(),
        1e-3,
        "A(8) from raw rows",
    );
    assert!(png.exists(), "the daily chart is written");
    // Table and CSV forms work too.
    let o = run(&["exposure", out.to_str().unwrap(), "--csv"], dir.path());
    assert!(
        o.status.success() && stdout(&o).lines().count() >= 3,
        "{}",
        stdout(&o)
    );
}

#[test]
fn cushion_metrics_equal_simulate_and_ranking_is_reproducible() {
    let dir = tmp();
    let input = dataset("door_threshold_2cm.csv");
    let out = dir.path().join("out");
    simulate_ok(
        &[input.to_str().unwrap(), "--out", out.to_str().unwrap()],
        dir.path(),
    );
    let cushions = |extra: &[&str]| -> Value {
        let mut args = vec!["cushions", input.to_str().unwrap(), "--json"];
        args.extend_from_slice(extra);
        run_json(&args, dir.path())
    };
    let v = cushions(&[]);
    let names = |v: &Value| -> Vec<String> {
        v["results"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["preset"]["name"].as_str().unwrap().to_string())
            .collect()
    };
    let ranked = names(&v);
    assert!(
        ranked.len() >= 4 && ranked.contains(&"paper_foam".to_string()),
        "{ranked:?}"
    );
    let again = cushions(&[
        "--preset",
        &ranked.iter().rev().cloned().collect::<Vec<_>>().join(","),
    ]);
    assert_eq!(
        ranked,
        names(&again),
        "ranking must not depend on the order presets are given"
    );
    let paper = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["preset"]["name"] == "paper_foam")
        .unwrap();
    let m = &paper["combined"];
    let trial = "door_threshold_2cm";
    close(
        m["seat_aw_m_s2"].as_f64().unwrap(),
        seat_row(&out, trial, "aw_m_s2"),
        1e-9,
        "seat a_w",
    );
    close(
        m["seat_vdv_m_s1_75"].as_f64().unwrap(),
        seat_row(&out, trial, "vdv_m_s1_75"),
        1e-9,
        "seat VDV",
    );
    let raw_peak = col(
        &read_table(&out, "response", trial, "0", None),
        "abdomen_pelvis_strain",
    )
    .iter()
    .fold(0.0f64, |m, s| m.max(s.abs()));
    close(
        m["peak_strain"].as_f64().unwrap(),
        raw_peak,
        1e-9,
        "peak strain",
    );
}

/// `cushions` ranks by SEAT by default (ISO 10326-1, lowest first) and, when the pelvis VDV
/// would put another preset first, says which on standard error; where SEAT is not known
/// (`--drive seat`) it ranks by pelvis VDV and says so; `--rank-by seat` there exits 2.
#[test]
fn cushions_rank_by_seat_and_say_when_the_body_would_differ() {
    let dir = tmp();
    let input = dataset("door_threshold_2cm.csv");
    let input = input.to_str().unwrap();
    let o = run(&["cushions", input, "--json"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["rank_by"], "seat");
    let results = v["results"].as_array().unwrap();
    let seat: Vec<f64> = results
        .iter()
        .map(|r| r["combined"]["seat_ratio"].as_f64().unwrap())
        .collect();
    assert!(seat.windows(2).all(|w| w[0] <= w[1]), "{seat:?}");
    let body_best = results
        .iter()
        .min_by(|a, b| {
            let k = |r: &Value| r["combined"]["pelvis_vdv_m_s1_75"].as_f64().unwrap();
            k(a).total_cmp(&k(b))
        })
        .unwrap()["preset"]["name"]
        .as_str()
        .unwrap()
        .to_string();
    let first = results[0]["preset"]["name"].as_str().unwrap();
    let err = stderr(&o);
    if body_best == first {
        assert!(!err.contains("by pelvis VDV"), "{err}");
    } else {
        assert!(
            err.contains(&format!("{body_best} comes first"))
                && err.contains("--rank-by pelvis_vdv"),
            "{err}"
        );
    }
    // A seat pad record: SEAT is not known, so the pelvis VDV ranks, with a note.
    let pad = dataset("field_seat_pad_class_c.csv");
    let pad = pad.to_str().unwrap();
    let o = run(
        &[
            "cushions",
            pad,
            "--drive",
            "seat",
            "--preset",
            "paper_foam,soft_foam",
            "--json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["rank_by"], "pelvis_vdv");
    assert!(stderr(&o).contains("SEAT is not known"), "{}", stderr(&o));
    let o = run(
        &["cushions", pad, "--drive", "seat", "--rank-by", "seat"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn validate_recovers_a_known_cushion_stiffness() {
    let dir = tmp();
    let p = run(&["model", "--print-params"], dir.path());
    let stiff = stdout(&p).replace("k_n_m = 25500.0", "k_n_m = 33150.0");
    assert!(stiff.contains("33150"));
    std::fs::write(dir.path().join("stiff.toml"), &stiff).unwrap();
    let v = run_json(&["model", "--json", "--params", "stiff.toml"], dir.path());
    let t = &v["transmissibility"];
    let mut csv = String::from("freq_hz,ratio\n");
    for ((f, p), s) in t["freq_hz"]
        .as_array()
        .unwrap()
        .iter()
        .zip(t["pelvis"].as_array().unwrap())
        .zip(t["seat"].as_array().unwrap())
    {
        let f = f.as_f64().unwrap();
        if (0.5..=11.0).contains(&f) {
            csv += &format!("{f},{}\n", p.as_f64().unwrap() / s.as_f64().unwrap());
        }
    }
    std::fs::write(dir.path().join("measured.csv"), csv).unwrap();
    let png = dir.path().join("overlay.png");
    let v = run_json(
        &[
            "validate",
            "measured.csv",
            "--fit",
            "pelvis_seat.k_n_m",
            "--json",
            "--plot",
            png.to_str().unwrap(),
        ],
        dir.path(),
    );
    let fitted = v["fit"]["values"][0]["fitted"].as_f64().unwrap();
    close(fitted, 33150.0, 0.01, "fitted pelvis_seat stiffness");
    assert!(
        v["goodness_of_fit"]["r_squared"].as_f64().unwrap() < 1.0,
        "the default model differs from the curve"
    );
    assert!(png.exists());
    // A bad measured file is bad input.
    std::fs::write(dir.path().join("bad.csv"), "freq_hz,ratio\n1,abc\n").unwrap();
    let o = run(&["validate", "bad.csv"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// The paper's experiment from raw data, through the binary: `synth field` records a
/// subject whose pelvis_seat link is k = 1.3x and c = 0.8x the paper's (a full road-driven
/// run, in g with gravity, bias, noise and jittered time stamps); `validate REC --drive seat
/// --measured pelvis --fit` finds k and c again within a few per cent, with the curve mode's
/// JSON shape, and plots the estimate with its coherence.
#[test]
fn validate_from_a_recording_recovers_the_pelvis_seat_link() {
    let dir = tmp();
    let p = run(&["model", "--print-params"], dir.path());
    let truth = stdout(&p).replace(
        "k_n_m = 25500.0\nc_n_s_m = 378.0",
        "k_n_m = 33150.0\nc_n_s_m = 302.4",
    );
    assert!(truth.contains("33150") && truth.contains("302.4"));
    std::fs::write(dir.path().join("truth.toml"), &truth).unwrap();
    let o = run(
        &[
            "synth",
            "field",
            "--params",
            "truth.toml",
            "--duration-s",
            "120",
            "--fs-hz",
            "500",
            "--seed",
            "7",
            "--out",
            "rec.csv",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let head = std::fs::read_to_string(dir.path().join("rec.csv")).unwrap();
    assert!(
        head.starts_with("t_s,seat_acc_g,pelvis_acc_g\n"),
        "{}",
        &head[..60]
    );
    let png = dir.path().join("h1.png");
    let v = run_json(
        &[
            "validate",
            "rec.csv",
            "--drive",
            "seat",
            "--measured",
            "pelvis",
            "--fit",
            "pelvis_seat.k_n_m,pelvis_seat.c_n_s_m",
            "--json",
            "--plot",
            png.to_str().unwrap(),
        ],
        dir.path(),
    );
    let values = v["fit"]["values"].as_array().unwrap();
    assert_eq!(values[0]["spec"], "pelvis_seat.k_n_m");
    assert_eq!(values[1]["spec"], "pelvis_seat.c_n_s_m");
    close(values[0]["fitted"].as_f64().unwrap(), 33150.0, 0.03, "k");
    close(values[1]["fitted"].as_f64().unwrap(), 302.4, 0.04, "c");
    let before = v["goodness_of_fit"]["fit_percent"].as_f64().unwrap();
    let after = v["fit"]["goodness_of_fit"]["fit_percent"].as_f64().unwrap();
    assert!(after > 90.0 && after > before, "{before} -> {after}");
    assert_eq!(v["num"], "pelvis");
    assert_eq!(v["den"], "seat");
    assert_eq!(v["estimator"]["segment_samples"], 8192);
    assert!(v["estimator"]["segments"].as_u64().unwrap() >= 8);
    let n = v["freq_hz"].as_array().unwrap().len();
    assert_eq!(v["coherence"].as_array().unwrap().len(), n);
    assert!(n > 50, "{n} coherent bins");
    assert!(png.exists());
}

/// Recording mode refuses, exit 2, what it cannot compare.
#[test]
fn validate_from_a_recording_refuses_bad_requests() {
    let dir = tmp();
    let rec = dataset("field_seat_pad_class_c.csv");
    let rec = rec.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["validate", rec, "--drive", "head", "--measured", "pelvis"],
            "head_acc_m_s2",
        ),
        (
            vec!["validate", rec, "--drive", "seat", "--measured", "head"],
            "no column for the measured mass `head`",
        ),
        (
            vec!["validate", rec, "--drive", "pelvis", "--measured", "seat"],
            "does not follow",
        ),
        (
            vec![
                "validate",
                rec,
                "--drive",
                "seat",
                "--f-min-hz",
                "600",
                "--f-max-hz",
                "700",
            ],
            "Nyquist",
        ),
    ] {
        let o = run(&args, dir.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}
