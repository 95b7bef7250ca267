//! `wheelvib validate --reference`: the model against ISO 5982's seated human, through the
//! binary; the calibrated occupant `params/occupant_iso5982.toml` wherever `--params` works.

use crate::common::*;

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn occupant() -> String {
    repo()
        .join("params/occupant_iso5982.toml")
        .to_str()
        .unwrap()
        .to_string()
}

/// The JSON carries both curves over the valid band, the peaks and the curve mode's fit
/// shape; the reference equals Annex C at 4 and 5 Hz; the model curve is the head's
/// transmissibility of the seat-driven model, which `model --json` gives for the full model
/// as head over seat (the seat separates the occupant from the road, so the two agree).
#[test]
fn validate_reference_json_plot_and_fit() {
    let dir = tmp();
    let png = dir.path().join("iso.png");
    let v = run_json(
        &[
            "validate",
            "--reference",
            "iso5982-seat-to-head",
            "--fit",
            "pelvis_seat.k_n_m,pelvis_seat.c_n_s_m",
            "--json",
            "--plot",
            png.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(png.exists());
    assert_eq!(v["mode"], "reference");
    assert_eq!(v["reference"]["f_min_hz"].as_f64(), Some(0.5));
    assert_eq!(v["reference"]["f_max_hz"].as_f64(), Some(20.0));
    assert!(
        v["reference"]["conditions"]
            .as_str()
            .unwrap()
            .contains("49-93 kg")
    );
    let f = floats(&v["freq_hz"]);
    let r = floats(&v["reference_ratio"]);
    assert_eq!(floats(&v["measured_ratio"]), r);
    assert_eq!(f.len(), 196);
    assert!((f[0] - 0.5).abs() < 1e-12 && (f[195] - 20.0).abs() < 1e-12);
    for (at, want) in [(4.0, 1.47), (5.0, 1.47), (10.0, 0.96), (20.0, 0.50)] {
        let i = f.iter().position(|x| (x - at).abs() < 1e-9).unwrap();
        assert!((r[i] - want).abs() <= 0.01, "{at} Hz: {}", r[i]);
    }
    // The model curve against the full model's head / seat from `model --json`.
    let m = floats(&v["model_ratio"]);
    let full = run_json(
        &[
            "model",
            "--json",
            "--f-min-hz",
            "0.5",
            "--f-max-hz",
            "20",
            "--df-hz",
            "0.1",
        ],
        dir.path(),
    );
    let t = &full["transmissibility"];
    let (head, seat) = (floats(&t["head"]), floats(&t["seat"]));
    assert_eq!(head.len(), m.len());
    for i in 0..m.len() {
        let want = head[i] / seat[i];
        assert!(
            (m[i] - want).abs() < 1e-9 * want,
            "{}: {} vs {want}",
            f[i],
            m[i]
        );
    }
    let gof = v["goodness_of_fit"]["fit_percent"].as_f64().unwrap();
    assert!(gof < 0.0, "the paper's set is far from ISO 5982: {gof}");
    let peak = &v["peaks"]["reference"];
    assert!((peak["freq_hz"].as_f64().unwrap() - 4.48).abs() < 0.02);
    assert!((peak["value"].as_f64().unwrap() - 1.50).abs() < 0.01);
    let model_peak = v["peaks"]["model"]["freq_hz"].as_f64().unwrap();
    assert!(
        model_peak < 3.0,
        "the paper's resonance is low: {model_peak}"
    );
    // The fit: the curve mode's JSON shape, and a better fit than the start.
    let fit = &v["fit"];
    assert_eq!(fit["values"][0]["spec"], "pelvis_seat.k_n_m");
    assert!(fit["values"][0]["fitted"].as_f64().unwrap() > 25500.0);
    assert!(fit["goodness_of_fit"]["fit_percent"].as_f64().unwrap() > gof + 100.0);
    assert_eq!(floats(&fit["fitted_ratio"]).len(), f.len());
    assert!(v["peaks"]["fitted"]["freq_hz"].as_f64().is_some());
}

/// A bad reference name, a fit spec naming an unknown link or one outside the seat-driven
/// occupant, and an input file next to --reference: exit 2, naming the valid choices.
#[test]
fn validate_reference_refuses_bad_requests_with_exit_2() {
    let dir = tmp();
    let o = run(&["validate", "--reference", "iso5982"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("iso5982-seat-to-head"),
        "{}",
        stderr(&o)
    );
    for (spec, names) in [
        ("nolink.k_n_m", ["pelvis_seat", "head_back"]),
        ("front_tire_road.k_n_m", ["pelvis_seat", "back_torso"]),
        ("suspension.mass_kg", ["pelvis", "head"]),
    ] {
        let o = run(
            &[
                "validate",
                "--reference",
                "iso5982-seat-to-head",
                "--fit",
                spec,
            ],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(2), "{spec}: {}", stderr(&o));
        for n in names {
            assert!(stderr(&o).contains(n), "{spec}: {}", stderr(&o));
        }
    }
    let o = run(
        &[
            "validate",
            "curve.csv",
            "--reference",
            "iso5982-seat-to-head",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(&["validate", "--help"], dir.path());
    assert!(stdout(&o).contains("--reference"), "{}", stdout(&o));
}

/// The calibrated occupant reaches at least 90 % against ISO 5982 over 0.5-20 Hz, and
/// `model` and `paper` print the comparison line for the loaded set.
#[test]
fn the_calibrated_occupant_matches_iso5982() {
    let dir = tmp();
    let occ = occupant();
    let v = run_json(
        &[
            "validate",
            "--reference",
            "iso5982-seat-to-head",
            "--params",
            &occ,
            "--json",
        ],
        dir.path(),
    );
    let gof = v["goodness_of_fit"]["fit_percent"].as_f64().unwrap();
    assert!(gof >= 90.0, "calibrated set: {gof} %");
    let p = v["peaks"]["model"]["freq_hz"].as_f64().unwrap();
    assert!((4.0..5.0).contains(&p), "peak at {p} Hz");
    for cmd in [vec!["model"], vec!["paper", "--no-png"]] {
        let mut args = cmd.clone();
        args.extend(["--params", occ.as_str()]);
        let o = run(&args, dir.path());
        assert!(o.status.success(), "{cmd:?}: {}", stderr(&o));
        let line = stdout(&o)
            .lines()
            .find(|l| l.contains("ISO 5982 seat-to-head"))
            .unwrap_or_else(|| panic!("{cmd:?}: no ISO 5982 line"))
            .to_string();
        assert!(line.contains("goodness of fit 97.0 %"), "{line}");
    }
    let m = run_json(&["model", "--json", "--params", &occ], dir.path());
    assert!(m["iso5982_seat_to_head"]["fit_percent"].as_f64().unwrap() >= 90.0);
    let m = run_json(&["model", "--json"], dir.path());
    assert!(m["iso5982_seat_to_head"]["fit_percent"].as_f64().unwrap() < 0.0);
}

/// The calibrated occupant loads and runs in simulate and cushions.
#[test]
fn the_calibrated_occupant_runs_in_simulate_and_cushions() {
    let dir = tmp();
    let occ = occupant();
    let input = dataset("door_threshold_2cm.csv");
    let input = input.to_str().unwrap();
    simulate_ok(&[input, "--params", &occ, "--out", "out"], dir.path());
    let rows = read_table(
        &dir.path().join("out"),
        "exposure",
        "door_threshold_2cm",
        "0",
        None,
    );
    assert!(rows.height() > 0);
    let o = run(
        &[
            "cushions",
            input,
            "--params",
            &occ,
            "--preset",
            "paper_foam,soft_foam",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
}
