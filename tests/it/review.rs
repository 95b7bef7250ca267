//! Reviewing a trial by what happened: events files and automatic segments into the
//! `segments` table, `exposure --by`, `exposure --geojson`, and the HTML report opened in
//! headless Chromium.

use std::path::Path;

use crate::common::*;

#[path = "../../crates/html/tests/common/browser.rs"]
mod browser;

fn f64s(df: &polars::prelude::DataFrame, col: &str) -> Vec<f64> {
    df.column(col)
        .unwrap()
        .cast(&polars::prelude::DataType::Float64)
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect()
}

fn strs(df: &polars::prelude::DataFrame, col: &str) -> Vec<String> {
    df.column(col)
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect()
}

/// A phone app's record with GPS (`phone.csv`) and its map (`phone.toml`) in `d`.
fn phone_app_fixture(d: &Path, duration_s: &str) {
    let args = [
        "synth",
        "logger",
        "--layout",
        "phone-app",
        "--duration-s",
        duration_s,
        "--out",
        "phone.csv",
        "--map-out",
        "phone.toml",
    ];
    let o = run(&args, d);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The rows of one location of a stream's `segments` table: (label, start, end, energy,
/// a_w, duration).
fn segment_rows(out: &Path, trial: &str, location: &str) -> Vec<(String, f64, f64, f64, f64, f64)> {
    let df = read_table(out, "segments", trial, "0", None);
    let (label, loc) = (strs(&df, "label"), strs(&df, "location"));
    let (s, e, en, aw, d) = (
        f64s(&df, "start_s"),
        f64s(&df, "end_s"),
        f64s(&df, "energy_m2_s3"),
        f64s(&df, "aw_m_s2"),
        f64s(&df, "duration_s"),
    );
    (0..df.height())
        .filter(|&i| loc[i] == location)
        .map(|i| (label[i].clone(), s[i], e[i], en[i], aw[i], d[i]))
        .collect()
}

/// The exposure row of a location: (a_w, duration).
fn exposure_of(out: &Path, trial: &str, location: &str) -> (f64, f64) {
    let df = read_table(out, "exposure", trial, "0", None);
    let loc = strs(&df, "location");
    let (aw, d) = (f64s(&df, "aw_m_s2"), f64s(&df, "duration_s"));
    let i = loc.iter().position(|l| l == location).unwrap();
    (aw[i], d[i])
}

/// Events that tile a road recording: their energies add up to the whole record's a_w²·T
/// at every location, a segment over the whole record has the record's a_w, tags become
/// columns, overlapping events are fine, and an event past the end is cut with a note.
#[test]
fn events_tile_a_recording_and_their_energies_add_up() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(
        d.join("ev.csv"),
        "start_s,end_s,label,surface\n\
         0,2.5,approach,asphalt\n2.5,12,pavement,rough\n12,20.001,curb,asphalt\n\
         0,20.001,whole,\n1.5,3.5,door threshold,threshold\n15,30,past the end,asphalt\n",
    )
    .unwrap();
    let o = simulate_ok(
        &[
            dataset("route_threshold_pavement_curb.csv")
                .to_str()
                .unwrap(),
            "--out",
            "out",
            "--events",
            "ev.csv",
        ],
        d,
    );
    let err = stderr(&o);
    assert!(
        err.contains("row 6") && err.contains("past the recording's end: cut at 20.001 s"),
        "{err}"
    );
    let out = d.join("out");
    let trial = "route_threshold_pavement_curb";
    for location in ["seat", "pelvis", "head"] {
        let rows = segment_rows(&out, trial, location);
        assert_eq!(rows.len(), 6, "{location}: {rows:#?}");
        let (aw, duration_s) = exposure_of(&out, trial, location);
        let whole_energy = aw * aw * duration_s;
        let tiled: f64 = rows
            .iter()
            .filter(|r| ["approach", "pavement", "curb"].contains(&r.0.as_str()))
            .map(|r| r.3)
            .sum();
        assert!(
            (tiled - whole_energy).abs() <= 1e-12 * whole_energy,
            "{location}: sum of a_w^2 T over the tiling {tiled} against the record's {whole_energy}"
        );
        let whole = rows.iter().find(|r| r.0 == "whole").unwrap();
        assert_eq!(
            whole.4.to_bits(),
            aw.to_bits(),
            "{location}: the whole record's segment"
        );
        assert!((whole.5 - duration_s).abs() < 1e-9);
    }
    // Independently: one Wk filter over the whole record's seat acceleration (the response
    // table), its weighted samples sliced per segment (start_s <= i/fs < end_s).
    let response = read_table(&out, "response", trial, "0", None);
    let acc = f64s(&response, "seat_acc_m_s2");
    let fs_hz = 1000.0;
    let mut meter =
        wheelvib_exposure::ExposureMeter::new("seat", wheelvib_exposure::Weighting::Wk, fs_hz)
            .unwrap();
    let weighted: Vec<f64> = acc.iter().map(|&a| meter.push_one(a)).collect();
    for (label, start_s, end_s, _, aw, _) in segment_rows(&out, trial, "seat") {
        let a = ((start_s * fs_hz).round() as usize).min(weighted.len());
        let b = ((end_s * fs_hz).round() as usize).min(weighted.len());
        let y = &weighted[a..b];
        let want = (y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64).sqrt();
        assert!(
            (aw - want).abs() <= 1e-9 * want,
            "{label}: a_w {aw} against {want} from the whole record's filter"
        );
    }
    let df = read_table(&out, "segments", trial, "0", None);
    let surface = strs(&df, "surface");
    let label = strs(&df, "label");
    let k = label.iter().position(|l| l == "pavement").unwrap();
    assert_eq!(surface[k], "rough");
    let k = label.iter().position(|l| l == "whole").unwrap();
    assert_eq!(surface[k], "");
    // ISO 2631-5 per segment, on the seat rows only: the whole-record event has the
    // exposure row's Dz to the bit, the tiling events' doses add up (Σ Dz⁶ = Dz⁶), and each
    // row's Dzd scales its Dz by its own duration.
    let (dz, dzd, dur) = (
        f64s(&df, "dz_m_s2"),
        f64s(&df, "dzd_m_s2"),
        f64s(&df, "duration_s"),
    );
    let loc = strs(&df, "location");
    let ex = read_table(&out, "exposure", trial, "0", None);
    let ex_loc = strs(&ex, "location");
    let i = ex_loc.iter().position(|l| l == "seat").unwrap();
    let (ex_dz, ex_dzd) = (f64s(&ex, "dz_m_s2")[i], f64s(&ex, "dzd_m_s2")[i]);
    let daily_s = 8.0 * 3600.0;
    let seat: Vec<usize> = (0..df.height()).filter(|&i| loc[i] == "seat").collect();
    assert!((0..df.height()).all(|i| (loc[i] == "seat") != dz[i].is_nan()));
    let whole = seat
        .iter()
        .find(|&&i| label[i] == "whole")
        .copied()
        .unwrap();
    assert_eq!(dz[whole].to_bits(), ex_dz.to_bits(), "whole-record Dz");
    assert!((dzd[whole] - ex_dzd).abs() <= 1e-12 * ex_dzd);
    let tiled: f64 = seat
        .iter()
        .filter(|&&i| ["approach", "pavement", "curb"].contains(&label[i].as_str()))
        .map(|&i| dz[i].powi(6))
        .sum();
    assert!(
        (tiled - ex_dz.powi(6)).abs() <= 1e-12 * ex_dz.powi(6),
        "Σ Dz⁶ {tiled} against {}",
        ex_dz.powi(6)
    );
    for &i in &seat {
        let want = dz[i] * (daily_s / dur[i]).powf(1.0 / 6.0);
        assert!((dzd[i] - want).abs() <= 1e-12 * want, "{}: Dzd", label[i]);
    }
    // The curb (a 20 cm drop at 12 s) carries most of the dose.
    let curb = seat.iter().find(|&&i| label[i] == "curb").copied().unwrap();
    assert!(
        dz[curb].powi(6) > 0.5 * ex_dz.powi(6),
        "curb Dz {}",
        dz[curb]
    );
}

/// `--segments rest,shock,ride` on a field record: the automatic segments tile it, and
/// their energies add up to the exposure row's.
#[test]
fn automatic_segments_tile_a_field_record() {
    let dir = tmp();
    let d = dir.path();
    simulate_ok(
        &[
            dataset("field_seat_pad_class_c.csv").to_str().unwrap(),
            "--drive",
            "seat",
            "--out",
            "out",
            "--segments",
            "rest,shock,ride",
        ],
        d,
    );
    let out = d.join("out");
    let trial = "field_seat_pad_class_c";
    let rows = segment_rows(&out, trial, "pelvis");
    assert!(!rows.is_empty());
    assert_eq!(rows[0].1, 0.0);
    for w in rows.windows(2) {
        assert_eq!(w[0].2, w[1].1, "tiled: {rows:#?}");
    }
    assert!(
        rows.iter()
            .all(|r| ["rest", "shock", "ride"].contains(&r.0.as_str()))
    );
    let (aw, duration_s) = exposure_of(&out, trial, "pelvis");
    let sum: f64 = rows.iter().map(|r| r.3).sum();
    let whole = aw * aw * duration_s;
    assert!((sum - whole).abs() <= 1e-12 * whole, "{sum} vs {whole}");
    // Only the kinds asked for are written.
    simulate_ok(
        &[
            dataset("field_seat_pad_class_c.csv").to_str().unwrap(),
            "--drive",
            "seat",
            "--out",
            "ride_only",
            "--segments",
            "ride",
        ],
        d,
    );
    let rides = segment_rows(&d.join("ride_only"), trial, "pelvis");
    assert!(rides.iter().all(|r| r.0 == "ride"));
}

/// A bad events file exits 2 naming the file, row and column, and writes nothing; so do a
/// bad `--segments` kind and an event wholly outside the recording.
#[test]
fn bad_events_exit_2_naming_the_row_and_write_nothing() {
    let dir = tmp();
    let d = dir.path();
    let input = dataset("route_threshold_pavement_curb.csv");
    let cases: [(&str, &str); 5] = [
        (
            "start_s,end_s,label\n0,1,a\n2,x,b\n",
            "row 2, column `end_s`",
        ),
        (
            "start_s,end_s,label\n0,1,a\n3,2,b\n",
            "row 2, column `end_s`",
        ),
        ("start_s,end_s,label\n0,1,\n", "row 1, column `label`"),
        ("start_s,end_s,label\n0,1,a\n40,50,late\n", "row 2"),
        (
            "start_utc,end_utc,label\n2026-05-14T10:00:00Z,2026-05-14T10:00:01Z,a\n",
            "absolute",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let ev = d.join(format!("bad{k}.csv"));
        std::fs::write(&ev, text).unwrap();
        let out = d.join(format!("out{k}"));
        let o = simulate(
            &[
                input.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--events",
                ev.to_str().unwrap(),
            ],
            d,
        );
        assert_eq!(o.status.code(), Some(2), "{text:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains(&format!("bad{k}.csv")) && err.contains(want),
            "{text:?}: {err}"
        );
        assert!(files_below(&out).is_empty(), "{text:?}: nothing written");
    }
    let o = simulate(
        &[
            input.to_str().unwrap(),
            "--out",
            "out_kind",
            "--segments",
            "rest,bump",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("\"bump\""), "{}", stderr(&o));
}

/// `exposure --by surface` combines segments over recordings by energy and dose; an
/// unknown column exits 2 naming the ones there are.
#[test]
fn exposure_by_a_tag_aggregates_over_recordings() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(
        d.join("ev.csv"),
        "start_s,end_s,label,surface\n0,10,a,grass\n10,20,b,asphalt\n20,30,c,grass\n",
    )
    .unwrap();
    for (k, name) in ["iso8608_class_b.csv", "iso8608_class_c.csv"]
        .iter()
        .enumerate()
    {
        simulate_ok(
            &[
                dataset(name).to_str().unwrap(),
                "--out",
                "out",
                "--events",
                "ev.csv",
                "--trial",
                &format!("t{k}"),
            ],
            d,
        );
    }
    let v = run_json(&["exposure", "out", "--by", "surface", "--json"], d);
    let groups = v.as_array().unwrap();
    let grass = groups.iter().find(|g| g["group"] == "grass").unwrap();
    assert_eq!(grass["segments"], 4);
    assert_eq!(grass["recordings"], 2);
    // Independently, from the two streams' rows.
    let (mut e, mut t, mut v4) = (0.0, 0.0, 0.0);
    for trial in ["t0", "t1"] {
        let df = read_table(&d.join("out"), "segments", trial, "0", None);
        let (loc, surf) = (strs(&df, "location"), strs(&df, "surface"));
        let (en, dur, vdv) = (
            f64s(&df, "energy_m2_s3"),
            f64s(&df, "duration_s"),
            f64s(&df, "vdv_m_s1_75"),
        );
        for i in 0..df.height() {
            if loc[i] == "seat" && surf[i] == "grass" {
                e += en[i];
                t += dur[i];
                v4 += vdv[i].powi(4);
            }
        }
    }
    let aw = grass["aw_m_s2"].as_f64().unwrap();
    assert!((aw - (e / t).sqrt()).abs() < 1e-12, "{aw}");
    let vdv = grass["vdv_m_s1_75"].as_f64().unwrap();
    assert!((vdv - v4.powf(0.25)).abs() < 1e-12, "{vdv}");
    let o = run(&["exposure", "out", "--by", "speed"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("label, surface"), "{}", stderr(&o));
}

/// A phone app's record with GPS: `exposure --geojson` writes RFC 7946 LineStrings,
/// longitude first, inside the input's bounds, and the report draws the route.
#[test]
fn segments_with_gps_become_geojson_line_strings() {
    let dir = tmp();
    let d = dir.path();
    phone_app_fixture(d, "60");
    simulate_ok(
        &[
            "phone.csv",
            "--map",
            "phone.toml",
            "--out",
            "out",
            "--segments",
            "rest,shock,ride",
        ],
        d,
    );
    let o = run(&["exposure", "out", "--geojson", "route.geojson"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("route.geojson")).unwrap()).unwrap();
    assert_eq!(g["type"], "FeatureCollection");
    assert!(g.get("crs").is_none());
    // The input's fixes (rows without one write 0;0).
    let text = std::fs::read_to_string(d.join("phone.csv")).unwrap();
    let mut fixes = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(';').collect();
        if f[4].is_empty() || f[5].is_empty() {
            continue;
        }
        let (lat, lon) = (
            f[4].replace(',', ".").parse::<f64>().unwrap(),
            f[5].replace(',', ".").parse::<f64>().unwrap(),
        );
        if (lat, lon) != (0.0, 0.0) {
            fixes.push((lat, lon));
        }
    }
    let lo = |k: fn(&(f64, f64)) -> f64| fixes.iter().map(k).fold(f64::INFINITY, f64::min);
    let hi = |k: fn(&(f64, f64)) -> f64| fixes.iter().map(k).fold(f64::NEG_INFINITY, f64::max);
    let (lat_lo, lat_hi, lon_lo, lon_hi) = (lo(|p| p.0), hi(|p| p.0), lo(|p| p.1), hi(|p| p.1));
    let features = g["features"].as_array().unwrap();
    assert!(!features.is_empty());
    for f in features {
        assert_eq!(f["type"], "Feature");
        assert_eq!(f["geometry"]["type"], "LineString");
        let coords = f["geometry"]["coordinates"].as_array().unwrap();
        assert!(coords.len() >= 2);
        for c in coords {
            let (lon, lat) = (c[0].as_f64().unwrap(), c[1].as_f64().unwrap());
            assert!(
                (lon_lo - 1e-7..=lon_hi + 1e-7).contains(&lon)
                    && (lat_lo - 1e-7..=lat_hi + 1e-7).contains(&lat),
                "({lon}, {lat}) outside lon {lon_lo}..{lon_hi}, lat {lat_lo}..{lat_hi}"
            );
        }
        assert!(f["properties"]["aw_m_s2"].as_f64().unwrap() > 0.0);
    }
    let o = run(&["report", "out", "--html", "r.html"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(d.join("r.html")).unwrap();
    assert!(!html.contains("no GPS route"), "the route is drawn");
    // --segment-m 20: the 72 m walk in pieces of 20 m that tile the record.
    simulate_ok(
        &[
            "phone.csv",
            "--map",
            "phone.toml",
            "--out",
            "dist",
            "--segment-m",
            "20",
        ],
        d,
    );
    let df = read_table(&d.join("dist"), "segments", "phone", "0", None);
    let (loc, label) = (strs(&df, "location"), strs(&df, "label"));
    let (from, to) = (strs(&df, "from_m"), strs(&df, "to_m"));
    let (start, end, energy) = (
        f64s(&df, "start_s"),
        f64s(&df, "end_s"),
        f64s(&df, "energy_m2_s3"),
    );
    let seat: Vec<usize> = (0..df.height()).filter(|&i| loc[i] == "seat").collect();
    assert_eq!(seat.len(), 4, "{df}");
    assert!(seat.iter().all(|&i| label[i] == "distance"));
    let spans: Vec<(&str, &str)> = seat
        .iter()
        .map(|&i| (from[i].as_str(), to[i].as_str()))
        .collect();
    assert_eq!(
        spans,
        [("0", "20"), ("20", "40"), ("40", "60"), ("60", "80")]
    );
    assert_eq!(start[seat[0]], 0.0);
    for w in seat.windows(2) {
        assert_eq!(end[w[0]], start[w[1]]);
    }
    let (aw, duration_s) = exposure_of(&d.join("dist"), "phone", "seat");
    let sum: f64 = seat.iter().map(|&i| energy[i]).sum();
    assert!((sum - aw * aw * duration_s).abs() <= 1e-12 * sum, "{sum}");
}

/// GPS values off the globe exit 2 naming the row.
#[test]
fn gps_out_of_range_exits_2_naming_the_row() {
    let dir = tmp();
    let d = dir.path();
    phone_app_fixture(d, "10");
    let text = std::fs::read_to_string(d.join("phone.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    // Data row 2000: a latitude of 91°.
    let mut f: Vec<String> = lines[2000].split(';').map(str::to_string).collect();
    f[4] = "91,5".into();
    f[5] = "8,54".into();
    lines[2000] = f.join(";");
    std::fs::write(d.join("bad.csv"), lines.join("\n") + "\n").unwrap();
    let o = simulate(&["bad.csv", "--map", "phone.toml", "--out", "out"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("row 2000"), "{}", stderr(&o));
    assert!(files_below(&d.join("out")).is_empty());
}

/// `wheelvib report` on 20 recordings with segments and alarms: one self-contained page
/// (no script, no external reference), under 5 MB, that headless Chromium renders without
/// a console message, a missing file or a network request.
#[test]
fn the_report_of_twenty_recordings_renders_in_chromium() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(
        d.join("ev.csv"),
        "start_s,end_s,label,surface\n0,3,start,asphalt\n3,8,bumps,cobbles\n8,10.001,end,asphalt\n",
    )
    .unwrap();
    let mut manifest = String::from("file,trial,chair,events\n");
    for k in 0..20 {
        let f = format!("r{k}.csv");
        let o = run(
            &[
                "synth",
                "route",
                "--duration-s",
                "10",
                "--seed",
                &k.to_string(),
                "--out",
                &f,
            ],
            d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        manifest.push_str(&format!("{f},day{},c{k},ev.csv\n", k % 4));
    }
    std::fs::write(d.join("manifest.csv"), manifest).unwrap();
    simulate_ok(
        &[
            "--manifest",
            "manifest.csv",
            "--out",
            "out",
            "--segments",
            "shock",
            "-q",
        ],
        d,
    );
    let started = std::time::Instant::now();
    let o = run(&["report", "out", "--html", "report.html"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(d.join("report.html")).unwrap();
    eprintln!(
        "report of 20 recordings: {} bytes in {:?}",
        html.len(),
        started.elapsed()
    );
    assert!(html.len() < 5 << 20, "{} bytes", html.len());
    assert!(html.contains("day3") && html.contains("cobbles"));
    assert_eq!(browser::static_problems(&html), Vec::<String>::new());
    let shot = browser::run_chromium(&d.join("report.html"), d, 3000);
    assert!(
        shot.status.success(),
        "chromium: {}\n{}",
        shot.status,
        shot.stderr
    );
    assert_eq!(
        browser::problems(&shot),
        Vec::<String>::new(),
        "{}",
        shot.stderr
    );
    assert!(
        shot.png.len() > 50_000,
        "a screenshot of {} bytes",
        shot.png.len()
    );
    // One trial only; an unknown one exits 2.
    let o = run(
        &["report", "out", "--trial", "day1", "--html", "one.html"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let one = std::fs::read_to_string(d.join("one.html")).unwrap();
    assert!(one.contains("day1") && !one.contains("trial day2"));
    let o = run(
        &["report", "out", "--trial", "nope", "--html", "none.html"],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!d.join("none.html").exists());
}

/// A canonical CSV with `lat_deg`/`lon_deg` columns (`synth field --gps`) carries its
/// positions into the response table and the GeoJSON, and its model outputs are those of
/// the same record without the GPS columns, bit for bit.
#[test]
fn gps_columns_of_a_canonical_file_reach_the_outputs() {
    let dir = tmp();
    let d = dir.path();
    for (file, extra) in [("plain.csv", None), ("gps.csv", Some("--gps"))] {
        let mut args = vec!["synth", "field", "--duration-s", "12", "--out", file];
        args.extend(extra);
        let o = run(&args, d);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for (file, out) in [("plain.csv", "plain"), ("gps.csv", "gps")] {
        simulate_ok(
            &[
                file,
                "--drive",
                "seat",
                "--out",
                out,
                "--trial",
                "t",
                "--segments",
                "ride",
            ],
            d,
        );
    }
    let plain = read_table(&d.join("plain"), "response", "t", "0", None);
    let gps = read_table(&d.join("gps"), "response", "t", "0", None);
    for col in [
        "t_s",
        "seat_acc_m_s2",
        "pelvis_acc_m_s2",
        "measured_pelvis_acc_m_s2",
        "abdomen_pelvis_strain",
    ] {
        let (a, b) = (f64s(&plain, col), f64s(&gps, col));
        assert!(
            a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()) && a.len() == b.len(),
            "{col} differs with GPS columns"
        );
    }
    let lat = f64s(&gps, "lat_deg");
    assert!(
        lat.iter().all(|v| (52.5..52.6).contains(v)),
        "positions on every row"
    );
    let o = run(&["exposure", "gps", "--geojson", "route.geojson"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("route.geojson")).unwrap()).unwrap();
    let coords = g["features"][0]["geometry"]["coordinates"]
        .as_array()
        .unwrap();
    assert!(coords.len() >= 10, "{coords:?}");
    assert!(
        (13.37..13.39).contains(&coords[0][0].as_f64().unwrap()),
        "longitude first"
    );
}

/// `wheelvib replay --events`: the events ride with the stream to a live node, whose
/// `segments` table (and every other) then equals `simulate --events`, bit for bit; a bad
/// events file exits 2 naming its row before anything is published.
#[test]
fn replay_events_reach_the_live_node() {
    let dir = tmp();
    let d = dir.path();
    std::fs::write(
        d.join("ev.csv"),
        "start_s,end_s,label,surface\n0,2.5,approach,asphalt\n2.5,12,pavement,rough\n\
         12,20.001,curb,asphalt\n1.5,3.5,door threshold,threshold\n",
    )
    .unwrap();
    let rec = dataset("route_threshold_pavement_curb.csv");
    let sim = d.join("sim");
    let o = simulate_stream(&rec, &sim, "route", "c1", &["--events", "ev.csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ep = endpoint(free_port());
    std::fs::write(
        d.join("live.toml"),
        format!(
            "exit_on_eos = true\n[source]\nkind = \"live\"\n[zenoh]\nlisten = [\"{ep}\"]\n\
             [sinks]\nparquet_dir = \"live\"\n"
        ),
    )
    .unwrap();
    let mut node = bin()
        .args(["run", "live.toml"])
        .current_dir(d)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let replay = |events: &str| {
        run(
            &[
                "replay",
                rec.to_str().unwrap(),
                "--trial",
                "route",
                "--chair",
                "c1",
                "--speed",
                "max",
                "--connect",
                &ep,
                "--events",
                events,
            ],
            d,
        )
    };
    // A bad row: refused before anything is sent (the node still waits for its stream).
    std::fs::write(d.join("bad.csv"), "start_s,end_s,label\n0,2,a\n3,x,b\n").unwrap();
    let o = replay("bad.csv");
    let err = stderr(&o);
    let refused = o.status.code() == Some(2)
        && err.contains("bad.csv")
        && err.contains("row 2")
        && err.contains("end_s");
    if !refused {
        let _ = node.kill();
    }
    assert!(refused, "{err}");
    let o = replay("ev.csv");
    if !o.status.success() {
        let _ = node.kill();
    }
    assert!(o.status.success(), "replay failed: {}", stderr(&o));
    let st = node.wait().unwrap();
    assert!(st.success(), "live node failed");
    let live = d.join("live");
    for table in ["segments", "exposure", "windows", "response"] {
        let x = read_table(&sim, table, "route", "c1", None);
        let y = read_table(&live, table, "route", "c1", None);
        assert_bit_identical(&x, &y, table);
    }
    let seg = read_table(&live, "segments", "route", "c1", None);
    assert_eq!(seg.height(), 4 * 3, "4 events at 3 locations");
}

/// A Parquet field recording's `lat_deg`/`lon_deg` columns are read as a CSV's: the same
/// record written both ways gives the same tables bit for bit, distance segments included;
/// a latitude out of range exits 2 naming the row.
#[test]
fn parquet_gps_columns_are_read_as_csv_ones() {
    let dir = tmp();
    let d = dir.path();
    for out in ["f.csv", "f.parquet"] {
        let o = run(
            &[
                "synth",
                "field",
                "--gps",
                "--duration-s",
                "40",
                "--out",
                out,
            ],
            d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for (input, out) in [("f.csv", "csv"), ("f.parquet", "pq")] {
        let o = simulate_stream(
            &d.join(input),
            &d.join(out),
            "walk",
            "c1",
            &["--drive", "seat", "--segment-m", "10"],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(!stderr(&o).contains("lat_deg"), "{}", stderr(&o));
    }
    for table in ["response", "segments", "exposure", "windows"] {
        let x = read_table(&d.join("csv"), table, "walk", "c1", None);
        let y = read_table(&d.join("pq"), table, "walk", "c1", None);
        assert_bit_identical(&x, &y, table);
    }
    let seg = read_table(&d.join("pq"), "segments", "walk", "c1", None);
    assert!(strs(&seg, "label").iter().any(|l| l == "distance"));
    // A latitude of 95° on the first fix from row 1234 on.
    use polars::prelude::*;
    let mut df = ParquetReader::new(std::fs::File::open(d.join("f.parquet")).unwrap())
        .finish()
        .unwrap();
    let lat: Vec<Option<f64>> = df
        .column("lat_deg")
        .unwrap()
        .f64()
        .unwrap()
        .iter()
        .collect();
    let at = (1233..lat.len())
        .find(|&i| lat[i].is_some_and(|v| v.is_finite()))
        .unwrap();
    let lat: Vec<Option<f64>> = lat
        .into_iter()
        .enumerate()
        .map(|(i, v)| if i == at { Some(95.0) } else { v })
        .collect();
    df.with_column(Column::new("lat_deg".into(), lat)).unwrap();
    let mut f = std::fs::File::create(d.join("bad.parquet")).unwrap();
    ParquetWriter::new(&mut f).finish(&mut df).unwrap();
    let o = run(
        &["simulate", "bad.parquet", "--drive", "seat", "--out", "bad"],
        d,
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad.parquet")
            && err.contains(&format!("row {}", at + 1))
            && err.contains("lat_deg"),
        "{err}"
    );
}
