use std::fs::File;
use std::path::Path;

use polars::prelude::*;
use wheelvib_exposure::{ExposureMeter, Weighting};
use wheelvib_model::Model;
use wheelvib_solver::{InitialState, Solver};

use super::*;

fn write(
    dir: &Path,
    table: &str,
    trial: &str,
    chair: &str,
    mut df: DataFrame,
    meta: Option<(&str, &str)>,
) {
    let d = dir
        .join(table)
        .join(format!("trial={trial}"))
        .join(format!("chair={chair}"));
    std::fs::create_dir_all(&d).unwrap();
    let kv = meta.map(|(k, v)| KeyValueMetadata::from_static(vec![(k.to_string(), v.to_string())]));
    ParquetWriter::new(File::create(d.join("part-00000.parquet")).unwrap())
        .with_key_value_metadata(kv)
        .finish(&mut df)
        .unwrap();
}

fn exposure(rows: &[(&str, f64, f64, f64)]) -> DataFrame {
    // (location, duration_s, a8_m_s2, vdv_m_s1_75); aw from a8 and duration.
    let loc: Vec<&str> = rows.iter().map(|r| r.0).collect();
    let dur: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let a8: Vec<f64> = rows.iter().map(|r| r.2).collect();
    let vdv: Vec<f64> = rows.iter().map(|r| r.3).collect();
    let aw: Vec<f64> = rows.iter().map(|r| r.2 / (r.1 / 28_800.0).sqrt()).collect();
    df!(
        "location" => loc,
        "duration_s" => dur,
        "aw_m_s2" => aw.clone(),
        "mtvv_m_s2" => aw.clone(),
        "vdv_m_s1_75" => vdv,
        "crest_factor" => vec![3.0; rows.len()],
        "a8_m_s2" => a8,
    )
    .unwrap()
}

fn windows(peaks: &[f64], window_s: f64) -> DataFrame {
    let n = peaks.len();
    df!(
        "window" => (0..n as u64).collect::<Vec<u64>>(),
        "t_start_s" => (0..n).map(|i| i as f64 * window_s).collect::<Vec<f64>>(),
        "t_end_s" => (0..n).map(|i| (i + 1) as f64 * window_s).collect::<Vec<f64>>(),
        "pelvis_seat_peak_rel_m" => vec![0.001; n],
        "pelvis_seat_peak_t_s" => vec![0.5; n],
        "abdomen_pelvis_peak_strain" => peaks.to_vec(),
    )
    .unwrap()
}

fn alarms(rows: &[(f64, &str, &str, &str)]) -> DataFrame {
    df!(
        "t_s" => rows.iter().map(|r| r.0).collect::<Vec<f64>>(),
        "kind" => rows.iter().map(|r| r.1).collect::<Vec<&str>>(),
        "level" => rows.iter().map(|r| r.2).collect::<Vec<&str>>(),
        "value" => vec![1.0; rows.len()],
        "threshold" => vec![1.0; rows.len()],
        "message" => rows.iter().map(|r| r.3).collect::<Vec<&str>>(),
    )
    .unwrap()
}

/// Two chairs, two days, hand-computed expectations.
#[test]
fn report_matches_a_hand_computation() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // Chair A, 2026-03-01: two trials; head rows must be ignored (location = seat).
    write(
        dir,
        "exposure",
        "2026-03-01_am",
        "A",
        exposure(&[("seat", 3600.0, 0.3, 5.0), ("head", 3600.0, 9.0, 99.0)]),
        None,
    );
    write(
        dir,
        "exposure",
        "2026-03-01_pm",
        "A",
        exposure(&[("seat", 7200.0, 0.4, 6.0)]),
        None,
    );
    // Chair A, 2026-03-02: above both limits.
    write(
        dir,
        "exposure",
        "2026-03-02_am",
        "A",
        exposure(&[("seat", 3600.0, 1.2, 22.0)]),
        None,
    );
    // Chair B: a YYYYMMDD name, a flag-dated trial, a metadata-dated trial and an undated one.
    write(
        dir,
        "exposure",
        "20260301-x",
        "B",
        exposure(&[("seat", 600.0, 0.2, 3.0)]),
        None,
    );
    write(
        dir,
        "exposure",
        "t9",
        "B",
        exposure(&[("seat", 600.0, 0.3, 4.0)]),
        None,
    );
    write(
        dir,
        "exposure",
        "meta",
        "B",
        exposure(&[("seat", 600.0, 0.1, 2.0)]),
        Some(("wheelvib.start_utc", "2026-03-02T07:00:00Z")),
    );
    write(
        dir,
        "exposure",
        "free",
        "B",
        exposure(&[("seat", 60.0, 0.05, 1.0)]),
        None,
    );

    for (t, c, peaks) in [
        ("2026-03-01_am", "A", vec![0.01, 0.05]),
        ("2026-03-01_pm", "A", vec![0.07, 0.02]),
        ("2026-03-02_am", "A", vec![0.2, 0.45, 0.1]),
        ("20260301-x", "B", vec![0.03]),
        ("t9", "B", vec![0.04]),
        ("meta", "B", vec![0.02]),
        ("free", "B", vec![0.01]),
    ] {
        let w = if t == "2026-03-02_am" { 1200.0 } else { 300.0 };
        write(dir, "windows", t, c, windows(&peaks, w), None);
    }
    // 2026-03-02_am ends at 3600 s.
    write(
        dir,
        "alarms",
        "2026-03-02_am",
        "A",
        alarms(&[
            (
                10.0,
                "strain",
                "critical",
                "abdomen-pelvis strain 0.45 exceeds ...",
            ),
            (
                10.0,
                "strain",
                "warning",
                "abdomen-pelvis strain 0.45 exceeds ...",
            ),
            (50.0, "a8", "warning", "head: projected A(8) ..."),
            (100.0, "vdv", "warning", "seat: running VDV ..."),
            (2000.0, "vdv", "critical", "seat: running VDV ..."),
            (400.0, "a8", "warning", "seat: projected A(8) ..."),
            (
                900.0,
                "a8",
                "warning",
                "seat: projected A(8) ... (again after clearing)",
            ),
        ]),
        None,
    );
    // An empty alarms part means "no alarms".
    write(dir, "alarms", "2026-03-01_am", "A", alarms(&[]), None);
    // A hidden in-progress file must be ignored.
    let hidden = dir.join("exposure/trial=free/chair=B/.part-00001.parquet.inprogress");
    std::fs::write(hidden, b"garbage").unwrap();

    let mut opts = ReportOptions::default();
    opts.day_of
        .trial_dates
        .insert("t9".into(), Date::parse("2026-03-02", "t").unwrap());
    let r = exposure_report(dir, &opts).unwrap();
    assert!(r.missing_tables.is_empty());
    assert_eq!(r.undated_trials, vec!["free".to_string()]);

    let day = |chair: &str, d: Option<&str>| {
        r.days
            .iter()
            .find(|x| x.chair == chair && x.day.map(|d| d.to_string()).as_deref() == d)
            .unwrap_or_else(|| panic!("no day {chair} {d:?}"))
    };
    let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-12 * b.abs().max(1.0), "{a} vs {b}");

    let a1 = day("A", Some("2026-03-01"));
    close(a1.a8_m_s2, (0.3f64 * 0.3 + 0.4 * 0.4).sqrt());
    close(a1.vdv_m_s1_75, (5f64.powi(4) + 6f64.powi(4)).powf(0.25));
    close(a1.duration_s, 10_800.0);
    assert_eq!(a1.trials, vec!["2026-03-01_am", "2026-03-01_pm"]);
    assert_eq!(a1.peak_strain, Some(0.07));
    assert_eq!(a1.a8_status, Status::Below);
    assert_eq!(a1.vdv_status, Status::Below);
    assert!(a1.alarms.is_empty());
    assert_eq!(a1.time_above, Some(TimeAbove::default()));

    let a2 = day("A", Some("2026-03-02"));
    close(a2.a8_m_s2, 1.2);
    close(a2.vdv_m_s1_75, 22.0);
    assert_eq!(a2.a8_status, Status::AboveLimit);
    assert_eq!(a2.vdv_status, Status::AboveLimit);
    assert_eq!(a2.peak_strain, Some(0.45));
    let ta = a2.time_above.unwrap();
    close(ta.vdv_action_s, 3600.0 - 100.0);
    close(ta.vdv_limit_s, 3600.0 - 2000.0);
    close(ta.a8_action_s, 3600.0 - 400.0); // the head alarm at 50 s is another location
    close(ta.a8_limit_s, 0.0);
    assert_eq!(a2.alarms.get("strain.critical"), Some(&1));
    assert_eq!(a2.alarms.get("strain.warning"), Some(&1));
    assert_eq!(a2.alarms.get("a8.warning"), Some(&3));
    assert_eq!(a2.alarms.get("vdv.warning"), Some(&1));
    assert_eq!(a2.alarms.get("vdv.critical"), Some(&1));

    let b1 = day("B", Some("2026-03-01"));
    close(b1.a8_m_s2, 0.2);
    let b2 = day("B", Some("2026-03-02"));
    assert_eq!(b2.trials, vec!["meta", "t9"]);
    close(b2.a8_m_s2, (0.3f64 * 0.3 + 0.1 * 0.1).sqrt());
    close(b2.vdv_m_s1_75, (4f64.powi(4) + 2f64.powi(4)).powf(0.25));
    assert_eq!(b2.peak_strain, Some(0.04));
    let bu = day("B", None);
    assert_eq!(bu.trials, vec!["free"]);
    assert_eq!(r.days.last().map(|d| d.day), Some(None), "undated last");

    let src = |t: &str| r.trials.iter().find(|x| x.trial == t).unwrap().date_source;
    assert_eq!(src("t9"), DateSource::Flag);
    assert_eq!(src("meta"), DateSource::Metadata);
    assert_eq!(src("20260301-x"), DateSource::TrialName);
    assert_eq!(src("free"), DateSource::Undated);

    let ta = r.trends.iter().find(|t| t.chair == "A").unwrap();
    close(ta.a8_slope_m_s2_per_day.unwrap(), 1.2 - 0.5);
    assert_eq!(
        (ta.days, ta.days_above_a8_action, ta.days_above_a8_limit),
        (2, 1, 1)
    );
    let tb = r.trends.iter().find(|t| t.chair == "B").unwrap();
    assert_eq!(tb.days, 2, "undated days are left out of the trend");
    close(tb.a8_slope_m_s2_per_day.unwrap(), (0.1f64).hypot(0.3) - 0.2);

    // Another location; an absent one is a clear error.
    let head = exposure_report(
        dir,
        &ReportOptions {
            location: "head".into(),
            ..opts.clone()
        },
    )
    .unwrap();
    assert_eq!(head.days.len(), 1);
    let e = exposure_report(
        dir,
        &ReportOptions {
            location: "pelvis".into(),
            ..opts
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("head, seat"), "{e}");

    let csv = r.days_csv();
    assert!(
        csv.starts_with("chair,day,trials,duration_s,a8_m_s2,vdv_m_s1_75,a8_status"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 1 + r.days.len());
    assert!(csv.contains("above_limit"));
}

#[test]
fn missing_tables() {
    let tmp = tempfile::tempdir().unwrap();
    let e = exposure_report(tmp.path(), &ReportOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            AnalyticsError::MissingTable {
                table: "exposure",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.is_bad_input());
    write(
        tmp.path(),
        "exposure",
        "2026-01-01",
        "0",
        exposure(&[("seat", 100.0, 0.1, 1.0)]),
        None,
    );
    let r = exposure_report(tmp.path(), &ReportOptions::default()).unwrap();
    assert_eq!(r.missing_tables, vec!["windows", "alarms"]);
    assert_eq!(r.days[0].time_above, None);
    assert_eq!(r.days[0].peak_strain, None);
    assert_eq!(
        r.trends[0].a8_slope_m_s2_per_day, None,
        "one day has no slope"
    );
}

/// The report equals a direct computation from raw response rows: two records of one chair
/// on one day are solved, their `exposure` and `windows` rows made as the pipeline makes them
/// (Wk meter per sample, window summaries), and the report's daily A(8), VDV and peak strain
/// are compared with the batch definitions applied to the raw seat acceleration and strain.
#[test]
fn report_equals_direct_computation_from_response_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let model = Model::paper();
    let seat = model.mass_index("seat").unwrap();
    let fs_hz = 400.0;
    let mut sum_a8_sq = 0.0;
    let mut sum_dose4 = 0.0;
    let mut peak: f64 = 0.0;
    for (trial, f_hz, amp_m, n) in [
        ("2026-05-04_1", 3.0, 0.004, 1600usize),
        ("2026-05-04_2", 6.5, 0.002, 1000),
    ] {
        let t: Vec<f64> = (0..n).map(|i| i as f64 / fs_hz).collect();
        let road: Vec<f64> = t
            .iter()
            .map(|t| amp_m * (std::f64::consts::TAU * f_hz * t).sin())
            .collect();
        // The pipeline's way: windows of 1 s, a meter fed window by window.
        let mut solver = Solver::new(&model, 1.0 / fs_hz, InitialState::StaticEquilibrium).unwrap();
        let mut meter = ExposureMeter::new("seat", Weighting::Wk, fs_hz).unwrap();
        let mut peaks = Vec::new();
        let mut raw_acc = Vec::new();
        let mut raw_strain = Vec::new();
        for s in (0..n).step_by(400) {
            let e = (s + 400).min(n);
            let (chunk, summary) = solver.process(&t[s..e], &road[s..e], &road[s..e]).unwrap();
            meter.push(chunk.acc_m_s2(seat));
            peaks.push(summary.abdomen_pelvis_peak_strain);
            raw_acc.extend_from_slice(chunk.acc_m_s2(seat));
            raw_strain.extend_from_slice(chunk.strain());
        }
        let row = meter.row();
        write(
            dir,
            "exposure",
            trial,
            "c1",
            exposure(&[("seat", row.duration_s, row.a8_m_s2, row.vdv_m_s1_75)]),
            None,
        );
        write(dir, "windows", trial, "c1", windows(&peaks, 1.0), None);
        // Direct: batch definitions on the raw response rows.
        let aw_t = wheelvib_exposure::weighted_batch(Weighting::Wk, fs_hz, &raw_acc).unwrap();
        let aw = wheelvib_exposure::aw_batch(&aw_t);
        let dur = n as f64 / fs_hz;
        sum_a8_sq += aw * aw * dur / 28_800.0;
        sum_dose4 += wheelvib_exposure::vdv_batch(&aw_t, fs_hz).powi(4);
        peak = raw_strain.iter().fold(peak, |m, s| m.max(s.abs()));
    }
    let r = exposure_report(dir, &ReportOptions::default()).unwrap();
    assert_eq!(r.days.len(), 1);
    let d = &r.days[0];
    let rel = |a: f64, b: f64, what: &str| assert!((a - b).abs() <= 1e-9 * b, "{what}: {a} vs {b}");
    rel(d.a8_m_s2, sum_a8_sq.sqrt(), "A(8)");
    rel(d.vdv_m_s1_75, sum_dose4.powf(0.25), "VDV");
    rel(d.peak_strain.unwrap(), peak, "peak strain");
    rel(d.duration_s, 6.5, "duration");
    assert!(d.a8_m_s2 > 0.0 && peak > 0.0);
}

#[test]
fn slope() {
    assert_eq!(ls_slope(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]), Some(2.0));
    assert_eq!(ls_slope(&[1.0], &[1.0]), None);
    assert_eq!(ls_slope(&[1.0, 1.0], &[1.0, 2.0]), None);
}

/// Two chairs of one trial recorded on different days (a manifest's `start_utc` per
/// recording): each goes to its own day; a chair without a start time takes the trial's.
#[test]
fn each_stream_takes_its_own_start_time() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    for (chair, start) in [
        ("c1", Some("2026-03-01T23:30:00Z")),
        ("c2", Some("2026-03-02T00:10:00Z")),
        ("c3", None),
    ] {
        write(
            dir,
            "exposure",
            "field",
            chair,
            exposure(&[("seat", 600.0, 0.2, 3.0)]),
            start.map(|s| ("wheelvib.start_utc", s)),
        );
    }
    let r = exposure_report(dir, &ReportOptions::default()).unwrap();
    let day = |c: &str| {
        let t = r.trials.iter().find(|t| t.chair == c).unwrap();
        (t.day.map(|d| d.to_string()), t.date_source)
    };
    assert_eq!(day("c1"), (Some("2026-03-01".into()), DateSource::Metadata));
    assert_eq!(day("c2"), (Some("2026-03-02".into()), DateSource::Metadata));
    assert_eq!(day("c3"), (Some("2026-03-01".into()), DateSource::Metadata));
    assert!(r.undated_trials.is_empty());
}

/// Outputs written without the `exposure` table: the error says which tables were written
/// and what the report needs.
#[test]
fn a_folder_written_without_exposure_says_so() {
    let d = tempfile::tempdir().unwrap();
    write(
        d.path(),
        "windows",
        "t",
        "c",
        windows(&[0.1], 1.0),
        Some(("wheelvib.tables", "response,windows")),
    );
    let e = exposure_report(d.path(), &ReportOptions::default()).unwrap_err();
    assert!(
        matches!(e, AnalyticsError::ExposureNotWritten { .. }),
        "{e}"
    );
    assert!(e.is_bad_input());
    let msg = e.to_string();
    assert!(
        msg.contains("response,windows") && msg.contains("--tables"),
        "{msg}"
    );
}
