//! Field-trial recordings through the real binary: accelerometer records (seat pad in g with
//! gravity, a measured pelvis channel, jittered timestamps) driving the model at the seat;
//! `run` (replayed in-process, and published by `wheelvib replay` to a live pipeline)
//! against `simulate` bit for bit; bad recordings refused with exit 2 and nothing written.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::common::*;

/// A synthetic seat-pad record: `t_s` jittered around 1 kHz, `seat_acc_g` (gravity and a
/// small bias in), `pelvis_acc_m_s2` (gravity in), `n` rows.
fn write_record(path: &Path, n: usize) {
    let mut s = String::from("t_s,seat_acc_g,pelvis_acc_m_s2\n");
    let mut lcg: u64 = 7;
    for i in 0..n {
        lcg = lcg
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let jitter = ((lcg >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 4e-5;
        let t = i as f64 * 1e-3 + if i == 0 { 0.0 } else { jitter };
        let a = 0.6 * (7.0 * t).sin() + 0.25 * (31.0 * t).sin() + 0.1 * (83.0 * t).cos();
        let seat_g = 1.002 + a / 9.80665;
        let pelvis = 9.80665 + 0.8 * a;
        writeln!(s, "{t:.6},{seat_g:.9},{pelvis:.9}").unwrap();
    }
    std::fs::write(path, s).unwrap();
}

fn pipeline(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("p.toml");
    std::fs::write(&p, body).unwrap();
    p
}

fn assert_tables_equal(a: &Path, b: &Path) {
    for table in ["response", "windows", "alarms", "exposure"] {
        let x = read_table(a, table, "field", "c1", None);
        let y = read_table(b, table, "field", "c1", None);
        assert_bit_identical(&x, &y, table);
    }
}

/// A seat-driven simulate: the occupant solved, the road side null, the measured pelvis
/// next to the modelled one, the offsets and the drive in the metadata.
#[test]
fn seat_driven_simulate_writes_the_occupant_and_the_measured_channel() {
    let dir = tmp();
    let rec = dir.path().join("rec.csv");
    write_record(&rec, 4000);
    let out = dir.path().join("sim");
    simulate_stream(&rec, &out, "field", "c1", &["--drive", "seat"]);
    let r = read_table(&out, "response", "field", "c1", None);
    assert_eq!(r.height(), 4000);
    for null in [
        "front_road_m",
        "seat_disp_m",
        "suspension_acc_m_s2",
        "seat_suspension_rel_m",
    ] {
        assert_eq!(r.column(null).unwrap().null_count(), 4000, "{null}");
    }
    for solved in [
        "head_acc_m_s2",
        "abdomen_pelvis_rel_m",
        "seat_acc_m_s2",
        "measured_pelvis_acc_m_s2",
        "abdomen_pelvis_strain",
    ] {
        assert_eq!(r.column(solved).unwrap().null_count(), 0, "{solved}");
    }
    // The model's seat acceleration is the measured one, gravity removed: mean ~ 0.
    let seat = r.column("seat_acc_m_s2").unwrap().f64().unwrap();
    let mean = seat.into_no_null_iter().sum::<f64>() / seat.len() as f64;
    assert!(mean.abs() < 1e-12, "{mean}");
    let w = read_table(&out, "windows", "field", "c1", None);
    let err = w.column("pelvis_rms_error").unwrap().f64().unwrap();
    assert!(err.into_no_null_iter().all(|e| e.is_finite() && e > 0.0));
    let e = read_table(&out, "exposure", "field", "c1", None);
    let src: Vec<String> = e
        .column("source")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect();
    assert_eq!(src, ["measured", "model", "model", "measured"]);
    // Metadata: drive and offsets.
    let part = out.join("response/trial=field/chair=c1/part-00000.parquet");
    let bytes = std::fs::read(&part).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("wheelvib.drive") && text.contains("wheelvib.offsets_m_s2"));
    assert!(text.contains("record_mean"));
}

/// The pipeline's replay source and a live stream published by `wheelvib replay` (held for
/// its record mean) give `simulate`'s tables bit for bit.
#[test]
fn run_and_live_equal_simulate_bit_for_bit() {
    let dir = tmp();
    let rec = dir.path().join("rec.csv");
    write_record(&rec, 3500);
    let sim = dir.path().join("sim");
    simulate_stream(
        &rec,
        &sim,
        "field",
        "c1",
        &["--drive", "seat", "--window-s", "0.5"],
    );
    let p = pipeline(
        dir.path(),
        &format!(
            r#"exit_on_eos = true
[source]
kind = "replay"
file = "{}"
trial = "field"
chair = "c1"
drive = "seat"
chunk_rows = 317
[zenoh]
listen = ["tcp/127.0.0.1:0"]
[solver]
window_s = 0.5
[sinks]
parquet_dir = "run"
"#,
            rec.display()
        ),
    );
    let o = run(&["run", p.to_str().unwrap()], dir.path());
    assert!(o.status.success(), "run failed: {}", stderr(&o));
    assert_tables_equal(&sim, &dir.path().join("run"));

    // Live: a separate publisher; the pipeline holds the stream until its end.
    let port = free_port();
    let ep = endpoint(port);
    let live = pipeline(
        dir.path(),
        &format!(
            r#"exit_on_eos = true
[source]
kind = "live"
drive = "seat"
[zenoh]
listen = ["{ep}"]
[solver]
window_s = 0.5
[sinks]
parquet_dir = "live"
"#
        ),
    );
    let mut solver = bin()
        .args(["run", live.to_str().unwrap()])
        .current_dir(dir.path())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let o = run(
        &[
            "replay",
            rec.to_str().unwrap(),
            "--trial",
            "field",
            "--chair",
            "c1",
            "--speed",
            "max",
            "--connect",
            &ep,
        ],
        dir.path(),
    );
    assert!(o.status.success(), "replay failed: {}", stderr(&o));
    let st = solver.wait().unwrap();
    assert!(st.success(), "live run failed");
    assert_tables_equal(&sim, &dir.path().join("live"));
}

/// Bad recordings: exit 2, the message names the file and what is wrong (row and column
/// where there is one), and nothing is written.
#[test]
fn bad_recordings_exit_2_and_write_nothing() {
    let dir = tmp();
    let good = dir.path().join("good.csv");
    write_record(&good, 600);
    let text = std::fs::read_to_string(&good).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let write = |name: &str, lines: &[String]| {
        let p = dir.path().join(name);
        std::fs::write(&p, lines.join("\n") + "\n").unwrap();
        p
    };
    let no_drive = {
        let l: Vec<String> = lines
            .iter()
            .map(|l| l.split(',').step_by(2).collect::<Vec<_>>().join(","))
            .collect();
        write("no_drive.csv", &l)
    };
    let unknown_mass = {
        let mut l = lines.clone();
        l[0] = "t_s,seat_acc_g,wheel_acc_m_s2".into();
        write("unknown.csv", &l)
    };
    let mixed = {
        let mut l: Vec<String> = lines.iter().map(|l| format!("{l},0.0")).collect();
        l[0] = "t_s,seat_acc_g,pelvis_acc_m_s2,road_m".into();
        write("mixed.csv", &l)
    };
    let nan = {
        let mut l = lines.clone();
        l[101] = "0.100000,NaN,9.8".into();
        write("nan.csv", &l)
    };
    let backwards = {
        let mut l = lines.clone();
        l[201] = "0.150000,1.0,9.8".into();
        write("backwards.csv", &l)
    };
    let slow = {
        let l: Vec<String> = std::iter::once(lines[0].clone())
            // 10 Hz: below the 20 Hz floor (100 Hz records are solved, band-limited).
            .chain((0..300).map(|i| format!("{:.3},1.0,9.8", i as f64 * 0.1)))
            .collect();
        write("slow.csv", &l)
    };
    lines.truncate(10);
    let cases: Vec<(PathBuf, &str, Vec<&str>)> = vec![
        (no_drive, "seat_acc", vec![]),
        (unknown_mass, "wheel_acc_m_s2", vec![]),
        (mixed, "road_m", vec![]),
        (nan, "row", vec![]),
        (backwards, "row", vec![]),
        (slow, "20.000000 Hz", vec![]),
        (good.clone(), "front_tire", vec!["--drive", "front_tire"]),
    ];
    for (input, needle, drive) in cases {
        let out = dir.path().join("out");
        let drive = if drive.is_empty() {
            vec!["--drive", "seat"]
        } else {
            drive
        };
        let mut args = vec![input.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(drive);
        let o = simulate(&args, dir.path());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", input.display());
        assert!(err.contains(needle), "{}: {err}", input.display());
        let file = input.file_name().unwrap().to_string_lossy().to_string();
        if needle != "front_tire" {
            assert!(err.contains(&file), "names the file: {err}");
        }
        assert!(
            files_below(&out).is_empty(),
            "{}: wrote {:?}",
            input.display(),
            files_below(&out)
        );
    }
    // An acceleration record without --drive says how to drive it.
    let o = simulate(&[good.to_str().unwrap(), "--out", "x"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--drive"), "{}", stderr(&o));
}

// ---- Loggers' own layouts: inspect, then simulate --map ---------------------------------

fn column_f64(df: &polars::prelude::DataFrame, name: &str) -> Vec<f64> {
    df.column(name)
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

/// Every layout a logger writes (wheelvib_ingest::layouts, from a known signal) goes in as
/// it is: `inspect --write-map` guesses a map that runs as it is, and `simulate --map`
/// gives the response of the same signal in the `t_s` + `seat_acc_m_s2` layout, to the
/// file's printed precision; a tilted three-axis sensor read with `orientation = "gravity"`
/// gives the untilted vertical record's response.
#[test]
fn every_logger_layout_goes_in_through_inspect_and_map() {
    use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout, write_vertical_reference};
    let d = tmp();
    let sig = KnownSignal::new(500.0, 6000);
    let reference = d.path().join("reference.csv");
    write_vertical_reference(&reference, &sig).unwrap();
    let ref_out = d.path().join("ref");
    simulate_stream(&reference, &ref_out, "field", "c1", &["--drive", "seat"]);
    let want = read_table(&ref_out, "response", "field", "c1", Some("t_s"));
    for layout in Layout::ALL {
        let name = layout.name();
        let file = d.path().join(format!("{name}.{}", layout.extension()));
        write_layout(&file, layout, &sig).unwrap();
        let map = d.path().join(format!("{name}.toml"));
        let mut args = vec![
            "inspect",
            file.to_str().unwrap(),
            "--write-map",
            map.to_str().unwrap(),
        ];
        if layout == Layout::HeadlessFixedRate {
            args.extend_from_slice(&["--rate-hz", "500"]);
        }
        let o = run(&args, d.path());
        assert!(o.status.success(), "{name}: inspect: {}", stderr(&o));
        let out = d.path().join(format!("out_{name}"));
        simulate_stream(
            &file,
            &out,
            "field",
            "c1",
            &["--drive", "seat", "--map", map.to_str().unwrap()],
        );
        let got = read_table(&out, "response", "field", "c1", Some("t_s"));
        assert_eq!(got.height(), want.height(), "{name}");
        let (decimals, unit) = layout.precision();
        let mut input_err = 0.5 * 10f64.powi(-(decimals as i32)) * unit * 3f64.sqrt();
        if layout.triaxial() && layout.has_gravity() {
            // `orientation = "gravity"` takes gravity's direction from the record mean,
            // which holds the horizontal signal's own mean m_h: an angle error of about
            // |m_h| / g, so a vertical error of up to max|a_h| · |m_h| / g.
            let n = sig.samples as f64;
            let (mut mx, mut my, mut peak_h) = (0.0, 0.0, 0.0f64);
            for i in 0..sig.samples {
                let c = sig.chair_m_s2(i);
                mx += c[0] / n;
                my += c[1] / n;
                peak_h = peak_h.max(c[0].hypot(c[1]));
            }
            input_err += peak_h * f64::hypot(mx, my) / 9.80665;
        }
        for col in ["head_acc_m_s2", "pelvis_acc_m_s2", "abdomen_pelvis_strain"] {
            let (a, b) = (column_f64(&got, col), column_f64(&want, col));
            let peak = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let worst = a
                .iter()
                .zip(&b)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            // The response is linear in the input: the input's rounding, amplified at most
            // by the model's peak gain (about 3 head/seat), bounds the difference.
            assert!(
                worst <= 20.0 * input_err * (peak / 1.0).max(1.0) + 1e-9,
                "{name}: {col}: worst {worst:e} (input precision {input_err:e}, peak {peak})"
            );
        }
        if layout.triaxial() {
            check_triaxial_row(name, &out, &got);
        }
        let o = run(
            &[
                "inspect",
                file.to_str().unwrap(),
                "--map",
                map.to_str().unwrap(),
                "--json",
            ],
            d.path(),
        );
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(
            (v["sampling"]["median_rate_hz"].as_f64().unwrap() - 500.0).abs() < 1e-6,
            "{name}: {v}"
        );
        if layout.triaxial() && layout.has_gravity() {
            let tilt = v["sensors"][0]["tilt_deg"].as_f64().unwrap();
            let written = layout
                .chair_from_sensor()
                .angle_deg(&wheelvib_ingest::quality::Rotation::identity());
            assert!(
                (tilt - written).abs() < 0.1,
                "{name}: tilt {tilt} vs {written}"
            );
        }
    }
}

/// A three-axis seat sensor's `exposure` row: its x and y are Wd-weighted (ISO 2631-1),
/// checked against a whole-record Wd of the written channel, and the combined columns
/// follow the ISO 2631-1 §6.5 / EU 2002/44/EC formulas from the per-axis ones.
fn check_triaxial_row(name: &str, out: &Path, response: &polars::prelude::DataFrame) {
    use wheelvib_exposure::{Weighting, aw_batch, weighted_batch};
    let exp = read_table(out, "exposure", "field", "c1", None);
    let strs = |c: &str| -> Vec<String> {
        exp.column(c)
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .map(|x| x.unwrap_or_default().to_string())
            .collect()
    };
    let (locs, sources) = (strs("location"), strs("source"));
    assert!(
        !locs.iter().any(|l| l.ends_with("_x") || l.ends_with("_y")),
        "{name}: horizontal channels are columns, not rows: {locs:?}"
    );
    let row = (0..locs.len())
        .find(|&i| locs[i] == "seat" && sources[i] == "measured")
        .unwrap();
    let opt = |c: &str| -> Option<f64> {
        exp.column(c)
            .unwrap()
            .cast(&polars::prelude::DataType::Float64)
            .unwrap()
            .f64()
            .unwrap()
            .get(row)
    };
    let fs = 500.0;
    for (axis, col) in [
        ("x", "measured_seat_x_acc_m_s2"),
        ("y", "measured_seat_y_acc_m_s2"),
    ] {
        let aw = opt(&format!("aw_{axis}_m_s2")).unwrap();
        let weighted = weighted_batch(Weighting::Wd, fs, &column_f64(response, col)).unwrap();
        let want = aw_batch(&weighted);
        assert!(
            (aw - want).abs() <= 1e-9 * want,
            "{name}: seat a_w{axis} {aw} vs Wd {want}"
        );
        let peak = weighted.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let crest = opt(&format!("crest_factor_{axis}")).unwrap();
        assert!(
            (crest - peak / want).abs() <= 1e-9 * crest,
            "{name}: seat crest factor {axis} {crest} vs {}",
            peak / want
        );
    }
    let (ax, ay, az) = (
        opt("aw_x_m_s2").unwrap(),
        opt("aw_y_m_s2").unwrap(),
        opt("aw_z_m_s2").unwrap(),
    );
    assert_eq!(Some(az), opt("aw_m_s2"), "{name}");
    assert_eq!(opt("crest_factor_z"), opt("crest_factor"), "{name}");
    let av = ((1.4 * ax).powi(2) + (1.4 * ay).powi(2) + az * az).sqrt();
    assert!(
        (opt("av_m_s2").unwrap() - av).abs() <= 1e-12 * av,
        "{name}: a_v"
    );
    let (vx, vy, vz) = (
        opt("vdv_x_m_s1_75").unwrap(),
        opt("vdv_y_m_s1_75").unwrap(),
        opt("vdv_z_m_s1_75").unwrap(),
    );
    let vt = ((1.4 * vx).powi(4) + (1.4 * vy).powi(4) + vz.powi(4)).powf(0.25);
    assert!(
        (opt("vdv_total_m_s1_75").unwrap() - vt).abs() <= 1e-12 * vt,
        "{name}: VDV total"
    );
    // The written signal is mostly vertical: the Directive's basis is z.
    assert_eq!(strs("a8_basis_axis")[row], "z", "{name}");
    let t = opt("duration_s").unwrap();
    let a8 = az * (t / 28_800.0).sqrt();
    assert!(
        (opt("a8_m_s2").unwrap() - a8).abs() <= 1e-12 * a8,
        "{name}: A(8)"
    );
    assert!(
        opt("msdv_m_s1_5").unwrap() > 0.0,
        "{name}: MSDV at the seat"
    );
}

/// A bad map exits 2, names the map file, the key and the value, and writes nothing.
#[test]
fn bad_maps_exit_2_name_key_and_value_and_write_nothing() {
    use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout};
    let d = tmp();
    let sig = KnownSignal::new(500.0, 500);
    let file = d.path().join("e.csv");
    write_layout(&file, Layout::EpochMs, &sig).unwrap();
    let good = Layout::EpochMs.example_map();
    let cases: [(String, &str, &str); 7] = [
        (
            good.replace("\"gFz\"]", "\"gFq\"]"),
            "sensors.logger.columns",
            "gFq",
        ),
        (
            good.replace("unit = \"g\"", "unit = \"furlong\""),
            "sensors.logger.unit",
            "furlong",
        ),
        (
            good.replace("mass = \"seat\"", "mass = \"elbow\""),
            "sensors.logger.mass",
            "elbow",
        ),
        (
            good.replace("orientation = \"z\"", "orientation = \"sideways\""),
            "sensors.logger.orientation",
            "sideways",
        ),
        (
            good.replace("\"gFy\", \"gFz\"", "\"gFy\", \"timestamp\""),
            "sensors.logger.columns",
            "timestamp",
        ),
        (
            good.replace("epoch_ms", "fortnights"),
            "time.unit",
            "fortnights",
        ),
        (
            good.replace(
                "orientation = \"z\"",
                "orientation = \"z\"\nforward = \"-z\"",
            ),
            "sensors.logger.forward",
            "-z",
        ),
    ];
    for (i, (text, key, value)) in cases.iter().enumerate() {
        let map = d.path().join(format!("bad{i}.toml"));
        std::fs::write(&map, text).unwrap();
        let out = d.path().join(format!("out{i}"));
        let o = simulate(
            &[
                file.to_str().unwrap(),
                "--map",
                map.to_str().unwrap(),
                "--drive",
                "seat",
                "--out",
                out.to_str().unwrap(),
            ],
            d.path(),
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "case {i}: {e}");
        assert!(
            e.contains(&format!("bad{i}.toml")) && e.contains(key) && e.contains(value),
            "case {i} ({key} = {value}): {e}"
        );
        assert!(!out.exists(), "case {i}: wrote {}", out.display());
    }
    // A time unit under which the time runs backwards (jittered deltas read as times).
    let deltas = d.path().join("deltas.csv");
    std::fs::write(&deltas, "dt_ms,az\n2.1,9.8\n1.9,9.81\n2.0,9.82\n2.0,9.83\n").unwrap();
    let map = d.path().join("backwards.toml");
    std::fs::write(
        &map,
        "[time]\ncolumn = \"dt_ms\"\nunit = \"ms\"\n[sensors.pad]\nmass = \"seat\"\n\
         columns = [\"az\"]\nunit = \"m/s2\"\n",
    )
    .unwrap();
    let out = d.path().join("out_backwards");
    let o = simulate(
        &[
            deltas.to_str().unwrap(),
            "--map",
            map.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        d.path(),
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("backwards.toml") && e.contains("time.unit") && e.contains("ms"),
        "{e}"
    );
    assert!(!out.exists());
}

/// An archive mixing layouts: a manifest's `map` column reads each recording through its
/// own map (empty: none), `[source] map` in a pipeline file does the same for a replay, and
/// each equals its single-file `simulate`.
#[test]
fn a_manifest_map_column_reads_each_recording_its_own_way() {
    use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout, write_vertical_reference};
    let d = tmp();
    let sig = KnownSignal::new(500.0, 2000);
    let phone = d.path().join("phone.csv");
    write_layout(&phone, Layout::PhoneApp, &sig).unwrap();
    std::fs::write(d.path().join("phone.toml"), Layout::PhoneApp.example_map()).unwrap();
    let plain = d.path().join("plain.csv");
    write_vertical_reference(&plain, &sig).unwrap();
    std::fs::write(
        d.path().join("manifest.csv"),
        "file,trial,chair,map\nphone.csv,ride,c1,phone.toml\nplain.csv,ride,c2,\n",
    )
    .unwrap();
    let out = d.path().join("batch");
    simulate_ok(
        &[
            "--manifest",
            d.path().join("manifest.csv").to_str().unwrap(),
            "--drive",
            "seat",
            "--out",
            out.to_str().unwrap(),
        ],
        d.path(),
    );
    let single = d.path().join("single");
    simulate_ok(
        &[
            phone.to_str().unwrap(),
            "--map",
            d.path().join("phone.toml").to_str().unwrap(),
            "--trial",
            "ride",
            "--chair",
            "c1",
            "--out",
            single.to_str().unwrap(),
        ],
        d.path(),
    );
    for table in ["response", "exposure"] {
        assert_bit_identical(
            &read_table(&out, table, "ride", "c1", None),
            &read_table(&single, table, "ride", "c1", None),
            table,
        );
    }
    let plain_resp = read_table(&out, "response", "ride", "c2", None);
    assert!(
        plain_resp
            .get_column_names()
            .iter()
            .all(|c| !c.as_str().contains("seat_x")),
        "the plain file has no horizontal channels"
    );
    // The same file replayed by a pipeline with `[source] map`.
    let p = pipeline(
        d.path(),
        &format!(
            "exit_on_eos = true\n[source]\nkind = \"replay\"\nfile = \"{}\"\nmap = \"{}\"\n\
             drive = \"seat\"\ntrial = \"ride\"\nchair = \"c1\"\nspeed = \"max\"\n[zenoh]\n\
             mode = \"peer\"\nlisten = [\"{}\"]\nmulticast_scouting = false\n[sinks]\n\
             parquet_dir = \"{}\"\n",
            phone.display(),
            d.path().join("phone.toml").display(),
            endpoint(free_port()),
            d.path().join("run").display()
        ),
    );
    let o = run(&["run", p.to_str().unwrap()], d.path());
    assert!(o.status.success(), "{}", stderr(&o));
    // The phone's GPS went over Zenoh with the excitation.
    let replayed = read_table(&d.path().join("run"), "response", "ride", "c1", Some("t_s"));
    let lat = replayed.column("lat_deg").unwrap();
    assert!(
        lat.null_count() > 0 && lat.null_count() < lat.len(),
        "{lat:?}"
    );
    assert_bit_identical(
        &read_table(&d.path().join("run"), "response", "ride", "c1", Some("t_s")),
        &read_table(&single, "response", "ride", "c1", Some("t_s")),
        "run with [source] map",
    );
}

/// ISO 8041-1:2017 Table 6's saw-tooth signal burst, sampled at `fs` for `duration_s`: six
/// bursts of `cycles` cycles at `omega_rad_s`, the first at `first_s`, one every `repeat_s`;
/// `None` is the continuous row (from t = 0). Figure 3's saw-tooth after `u` cycles: 0 at
/// u = 0, up to +1, down to −1 at the half cycle, back up to 0.
fn sawtooth_burst(
    fs: f64,
    omega_rad_s: f64,
    first_s: f64,
    repeat_s: f64,
    duration_s: f64,
    cycles: Option<u32>,
) -> Vec<f64> {
    let f_hz = omega_rad_s / std::f64::consts::TAU;
    let ramp = |u: f64| 2.0 * (u + 0.5).rem_euclid(1.0) - 1.0;
    (0..(duration_s * fs) as usize)
        .map(|k| {
            let t = k as f64 / fs;
            match cycles {
                None => ramp(f_hz * t),
                Some(c) => (0..6)
                    .map(|b| first_s + repeat_s * f64::from(b))
                    .find(|s| t >= *s && f_hz * (t - s) < f64::from(c))
                    .map_or(0.0, |s| ramp(f_hz * (t - s))),
            }
        })
        .collect()
}

/// ISO 8041-1:2017 5.9 through the binary: the saw-tooth signal burst of Table 6
/// (whole-body: 100 rad/s, 1 m/s² zero-to-peak, a rising ramp and a vertical fall from an
/// upward zero crossing; bursts of 1–16 cycles starting at 1 s and every 10 s, six in the
/// 60 s record; the continuous row from t = 0) on z and x of a seat record. The `exposure`
/// table's a_w, MTVV and VDV must be Table 8's printed Wk row on z and Wd row on x within
/// the printed tolerances: 10 % r.m.s. and MTVV (the linear 1 s column), 12 % VDV. They are
/// also checked within 1 % against the burst weighted by the exact analog weighting from
/// rest (frequency domain, zero-padded), which is how the table was computed. The printed
/// cells are from a public transcription of ISO 8041-1:2017 Tables 8 and 9 (docs/weightings.md).
#[test]
fn iso_8041_sawtooth_bursts_match_the_printed_table_8() {
    use wheelvib_exposure::reference::analog_weighted;
    use wheelvib_exposure::{Weighting, aw_batch, mtvv_batch, vdv_batch};
    // Table 8 (whole-body): r.m.s. (m/s²), VDV (m/s^1.75), MTVV linear (m/s²); `None` is
    // the continuous row.
    type Row = (Option<u32>, [f64; 3]);
    const WK: [Row; 6] = [
        (Some(1), [0.0299, 0.323, 0.0944]),
        (Some(2), [0.0411, 0.38, 0.13]),
        (Some(4), [0.0577, 0.455, 0.182]),
        (Some(8), [0.0814, 0.543, 0.257]),
        (Some(16), [0.115, 0.648, 0.363]),
        (None, [0.362, 1.15, 0.364]),
    ];
    const WD: [Row; 6] = [
        (Some(1), [0.00669, 0.0779, 0.0212]),
        (Some(2), [0.00906, 0.0852, 0.0286]),
        (Some(4), [0.0116, 0.0923, 0.0366]),
        (Some(8), [0.0148, 0.101, 0.0469]),
        (Some(16), [0.0197, 0.115, 0.0611]),
        (None, [0.059, 0.197, 0.0611]),
    ];
    let d = tmp();
    let fs = 2000.0;
    for (i, (cycles, _)) in WK.iter().enumerate() {
        let x = sawtooth_burst(fs, 100.0, 1.0, 10.0, 60.0, *cycles);
        let what = cycles.map_or("continuous".to_string(), |c| format!("{c} cycle(s)"));
        let rec = d.path().join(format!("burst{i}.csv"));
        let mut text = String::from("t_s,seat_acc_m_s2,seat_x_acc_m_s2\n");
        for (k, v) in x.iter().enumerate() {
            text.push_str(&format!("{:.6},{v:e},{v:e}\n", k as f64 / fs));
        }
        std::fs::write(&rec, text).unwrap();
        let out = d.path().join(format!("out{i}"));
        simulate_stream(&rec, &out, "field", "c1", &["--drive", "seat"]);
        let exp = read_table(&out, "exposure", "field", "c1", None);
        let get = |c: &str| column_f64(&exp, c)[0];
        for (w, axis, printed) in [(Weighting::Wk, "z", WK[i].1), (Weighting::Wd, "x", WD[i].1)] {
            let aw = analog_weighted(w, fs, &x);
            let checks = [
                (
                    "a_w",
                    printed[0],
                    aw_batch(&aw),
                    get(&format!("aw_{axis}_m_s2")),
                    0.10,
                ),
                (
                    "VDV",
                    printed[1],
                    vdv_batch(&aw, fs),
                    get(&format!("vdv_{axis}_m_s1_75")),
                    0.12,
                ),
                (
                    "MTVV",
                    printed[2],
                    mtvv_batch(&aw, fs),
                    get(&format!("mtvv_{axis}_m_s2")),
                    0.10,
                ),
            ];
            for (q, printed, analog, got, tol) in checks {
                let rel = (got - printed).abs() / printed;
                assert!(
                    rel <= tol,
                    "{what}, {axis} ({w:?}): {q} {got} vs printed {printed} ({:.2} %)",
                    100.0 * rel
                );
                let rel = (got - analog).abs() / analog;
                assert!(
                    rel <= 0.01,
                    "{what}, {axis} ({w:?}): {q} {got} vs analog {analog} ({:.3} %)",
                    100.0 * rel
                );
            }
        }
    }
}

/// ISO 8041-1:2017 5.9, low-frequency whole-body: the saw-tooth burst of Table 6 at
/// 2.5 rad/s (bursts starting at 40 s and every 400 s, six in the 2400 s record; the
/// continuous row from t = 0) as a seat record. The `exposure` table's `msdv_m_s1_5` must be
/// Table 9's printed Wf MSDV within its 10 %, and within 1 % of the burst weighted by the
/// exact analog Wf from rest.
#[test]
fn iso_8041_low_frequency_bursts_match_the_printed_msdv() {
    use wheelvib_exposure::Weighting;
    use wheelvib_exposure::reference::analog_weighted;
    // Table 9, Wf: MSDV (m/s^1.5); `None` is the continuous row.
    const WF_MSDV: [(Option<u32>, f64); 3] = [(Some(1), 0.9651), (Some(16), 2.797), (None, 8.622)];
    let d = tmp();
    let fs = 200.0;
    for (i, (cycles, printed)) in WF_MSDV.into_iter().enumerate() {
        let x = sawtooth_burst(fs, 2.5, 40.0, 400.0, 2400.0, cycles);
        let what = cycles.map_or("continuous".to_string(), |c| format!("{c} cycle(s)"));
        let rec = d.path().join(format!("lf{i}.csv"));
        let mut text = String::from("t_s,seat_acc_m_s2\n");
        for (k, v) in x.iter().enumerate() {
            text.push_str(&format!("{:.6},{v:e}\n", k as f64 / fs));
        }
        std::fs::write(&rec, text).unwrap();
        let out = d.path().join(format!("lf_out{i}"));
        simulate_stream(&rec, &out, "field", "c1", &["--drive", "seat"]);
        let exp = read_table(&out, "exposure", "field", "c1", None);
        let locations = exp.column("location").unwrap().str().unwrap().clone();
        let row = (0..exp.height())
            .find(|r| locations.get(*r) == Some("seat"))
            .expect("a seat row");
        let got = exp
            .column("msdv_m_s1_5")
            .unwrap()
            .f64()
            .unwrap()
            .get(row)
            .expect("the seat row's MSDV");
        let rel = (got - printed).abs() / printed;
        assert!(
            rel <= 0.10,
            "{what}: MSDV {got} vs printed {printed} ({:.2} %)",
            100.0 * rel
        );
        let wf = analog_weighted(Weighting::Wf, fs, &x);
        let analog = (wf.iter().map(|a| a * a).sum::<f64>() / fs).sqrt();
        let rel = (got - analog).abs() / analog;
        assert!(
            rel <= 0.01,
            "{what}: MSDV {got} vs analog {analog} ({:.3} %)",
            100.0 * rel
        );
    }
}

/// A three-axis logger's file with a gap in it runs through `simulate --map`: the stream
/// begins once its channels are known (not at the first item read, which a gap may be), so
/// the response table has the sensor's measured x and y columns and every sample.
#[test]
fn a_triaxial_recording_with_a_gap_keeps_its_measured_channels() {
    use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout};
    let d = tmp();
    let sig = KnownSignal::new(500.0, 2000);
    let whole = d.path().join("whole.csv");
    write_layout(&whole, Layout::FrameImu, &sig).unwrap();
    // Drop 50 data rows (0.1 s) in the middle: a gap.
    let text = std::fs::read_to_string(&whole).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let kept: Vec<&str> = lines[..1000]
        .iter()
        .chain(&lines[1050..])
        .copied()
        .collect();
    let file = d.path().join("gap.csv");
    std::fs::write(&file, kept.join("\n") + "\n").unwrap();
    let map = d.path().join("imu.toml");
    std::fs::write(&map, Layout::FrameImu.example_map()).unwrap();
    let out = d.path().join("out");
    simulate_stream(
        &file,
        &out,
        "field",
        "c1",
        &["--drive", "seat", "--map", map.to_str().unwrap()],
    );
    let response = read_table(&out, "response", "field", "c1", None);
    for c in ["measured_seat_x_acc_m_s2", "measured_seat_y_acc_m_s2"] {
        assert!(response.column(c).is_ok(), "{c} missing");
    }
    assert_eq!(response.height(), sig.samples - 50);
    // The gap lies in the first chunk read: its alarm must still reach the table, once,
    // at the first sample after the hole.
    let alarms = read_table(&out, "alarms", "field", "c1", None);
    let kinds = alarms.column("kind").unwrap().str().unwrap();
    let gaps: Vec<usize> = (0..alarms.height())
        .filter(|i| kinds.get(*i) == Some("input_gap"))
        .collect();
    assert_eq!(gaps.len(), 1, "input_gap alarms: {alarms}");
    let t = alarms
        .column("t_s")
        .unwrap()
        .f64()
        .unwrap()
        .get(gaps[0])
        .unwrap();
    let after_s = (1000 - 1 + 50) as f64 / 500.0;
    assert!(
        (t - after_s).abs() < 1e-6,
        "gap alarm at {t} s, expected {after_s} s"
    );
}

/// A phone app's GPS columns, named in the map's `[gps]`, reach the response table: each
/// row holds the last fix at or before it (to the file's printed 7 decimals), null before
/// the first fix (the app writes 0;0 then) and never a row without one (empty cells). A
/// latitude out of range exits 2 naming the row and column, and writes nothing.
#[test]
fn gps_columns_are_carried_into_the_response() {
    use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout};
    let d = tmp();
    let sig = KnownSignal::new(500.0, 3000);
    let file = d.path().join("phone.csv");
    write_layout(&file, Layout::PhoneApp, &sig).unwrap();
    let map = d.path().join("phone.toml");
    std::fs::write(&map, Layout::PhoneApp.example_map()).unwrap();
    let out = d.path().join("out");
    simulate_stream(
        &file,
        &out,
        "field",
        "c1",
        &["--drive", "seat", "--map", map.to_str().unwrap()],
    );
    let r = read_table(&out, "response", "field", "c1", Some("t_s"));
    assert_eq!(r.height(), sig.samples);
    let col = |name: &str| -> Vec<Option<f64>> {
        r.column(name).unwrap().f64().unwrap().iter().collect()
    };
    let (lat, lon, speed) = (col("lat_deg"), col("lon_deg"), col("gps_speed_m_s"));
    for i in 0..sig.samples {
        match sig.gps_held(i) {
            None => assert!(
                lat[i].is_none() && lon[i].is_none() && speed[i].is_none(),
                "row {i}"
            ),
            Some([la, lo, v]) => {
                assert!((lat[i].unwrap() - la).abs() <= 0.51e-7, "lat row {i}");
                assert!((lon[i].unwrap() - lo).abs() <= 0.51e-7, "lon row {i}");
                assert!((speed[i].unwrap() - v).abs() <= 0.51e-2, "speed row {i}");
            }
        }
    }
    assert!(lat[sig.samples - 1].is_some(), "the walk has fixes");
    // A latitude out of range: refused, naming where.
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // Line 1 is the header, so data row 1000 (0-based) is line 1002, a fix row.
    let row = 1000;
    assert!(sig.gps_fix(row).is_some());
    let fields: Vec<&str> = lines[row + 1].split(';').collect();
    let mut fields: Vec<String> = fields.iter().map(|s| s.to_string()).collect();
    fields[4] = "95,5".into();
    lines[row + 1] = fields.join(";");
    let bad = d.path().join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let bad_out = d.path().join("bad_out");
    let o = simulate(
        &[
            bad.to_str().unwrap(),
            "--map",
            map.to_str().unwrap(),
            "--out",
            bad_out.to_str().unwrap(),
        ],
        d.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains(&format!("row {}", row + 1)) && e.contains("Latitude") && e.contains("95.5"),
        "{e}"
    );
    assert!(!bad_out.exists(), "nothing written for a bad file");
}
