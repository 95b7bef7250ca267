//! Acceleration recordings: every bad-input case names file, row and column; resampling
//! against analytic signals; means; gaps; CSV = Parquet; the spool.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use wheelvib_ingest::*;
use wheelvib_wire::{Road, STANDARD_GRAVITY_M_S2, decode_excitation};

const MASSES: [&str; 11] = [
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
];

fn opts() -> AccelReadOptions {
    AccelReadOptions {
        masses: MASSES.iter().map(|m| (*m).to_string()).collect(),
        drive: Some("seat".into()),
        ..AccelReadOptions::default()
    }
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Validates, expecting an error whose message names the file and contains every needle;
/// the reader refuses the same way.
fn bad(dir: &Path, name: &str, text: &str, o: &AccelReadOptions, needles: &[&str]) -> IngestError {
    let p = write(dir, name, text);
    let err = validate_accel(&p, o).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains(&p.display().to_string()),
        "names the file: {msg}"
    );
    for n in needles {
        assert!(msg.contains(n), "{msg:?} should contain {n:?}");
    }
    assert!(err.is_bad_input(), "{msg}");
    if !matches!(err, IngestError::RestEmpty { .. }) {
        let via_reader =
            open_accel(&p, o).and_then(|r| r.collect::<Result<Vec<_>, _>>().map(|_| ()));
        assert_eq!(via_reader.unwrap_err().to_string(), msg);
    }
    err
}

#[test]
fn csv_bad_inputs() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let o = opts();
    bad(
        d,
        "nan.csv",
        "t_s,seat_acc_g\n0,1\n0.01,NaN\n0.02,1\n",
        &o,
        &["row 2 (line 3)", "column `seat_acc_g`", "non-finite"],
    );
    bad(
        d,
        "inf.csv",
        "t_s,seat_acc_m_s2,pelvis_acc_g\n0,9.8,1\n0.01,9.8,inf\n",
        &o,
        &["row 2 (line 3)", "column `pelvis_acc_g`", "non-finite"],
    );
    bad(
        d,
        "empty.csv",
        "t_s,seat_acc_g\n0,1\n0.01,\n0.02,1\n",
        &o,
        &["row 2 (line 3)", "column `seat_acc_g`", "missing value"],
    );
    bad(
        d,
        "text.csv",
        "t_s,seat_acc_g\n0,1\n0.01,1\n0.02,one\n",
        &o,
        &[
            "row 3 (line 4)",
            "column `seat_acc_g`",
            "not a number: \"one\"",
        ],
    );
    bad(
        d,
        "time.csv",
        "t_s,seat_acc_g\n0,1\n0.01,1\n0.005,1\n",
        &o,
        &["row 3 (line 4)", "column `t_s`", "not strictly increasing"],
    );
    bad(
        d,
        "same_t.csv",
        "t_s,seat_acc_g\n0,1\n0.01,1\n0.01,1\n",
        &o,
        &["row 3 (line 4)", "column `t_s`"],
    );
    let e = bad(
        d,
        "mixed.csv",
        "t_s,road_m,seat_acc_g\n0,0,1\n0.01,0,1\n",
        &o,
        &["road column `road_m`", "acceleration column `seat_acc_g`"],
    );
    assert!(matches!(e, IngestError::MixedColumns { .. }));
    // The road reader refuses the mixed file the same way.
    let p = d.join("mixed.csv");
    assert_eq!(validate(&p).unwrap_err().to_string(), e.to_string());
    let e = bad(
        d,
        "unknown.csv",
        "t_s,seat_acc_g,knee_acc_g\n0,1,1\n0.01,1,1\n",
        &o,
        &[
            "column `knee_acc_g`",
            "`knee` is not a mass",
            "head, back",
            "rear_tire",
        ],
    );
    assert!(matches!(e, IngestError::UnknownMass { .. }));
    let e = bad(
        d,
        "nodrive.csv",
        "t_s,pelvis_acc_g\n0,1\n0.01,1\n",
        &o,
        &[
            "drive mass `seat`",
            "`seat_acc_m_s2` or `seat_acc_g`",
            "found: t_s, pelvis_acc_g",
        ],
    );
    assert!(matches!(e, IngestError::MissingDriveColumn { .. }));
    let e = bad(
        d,
        "twice.csv",
        "t_s,seat_acc_g,seat_acc_m_s2\n0,1,9.8\n0.01,1,9.8\n",
        &o,
        &["mass `seat`", "`seat_acc_g`", "`seat_acc_m_s2`"],
    );
    assert!(matches!(e, IngestError::DuplicateChannel { .. }));
    bad(
        d,
        "road.csv",
        "t_s,road_m\n0,0\n0.01,0\n",
        &o,
        &[
            "missing column `<mass>_acc_m_s2 or <mass>_acc_g",
            "road recording",
        ],
    );
    bad(
        d,
        "one.csv",
        "t_s,seat_acc_g\n0,1\n",
        &o,
        &["only 1 data row"],
    );
    bad(d, "none.csv", "t_s,seat_acc_g\n", &o, &["no data rows"]);
    bad(
        d,
        "short.csv",
        "t_s,seat_acc_g,pelvis_acc_g\n0,1,1\n0.01,1\n",
        &o,
        &[
            "row 2 (line 3)",
            "truncated row",
            "column `pelvis_acc_g` missing",
        ],
    );
    // 50 Hz against a 100 Hz minimum: the limit and the reason appear.
    let mut text = String::from("t_s,seat_acc_g\n");
    for i in 0..100 {
        text.push_str(&format!("{},1\n", i as f64 * 0.02));
    }
    let slow = AccelReadOptions {
        min_rate: Some(MinRate {
            hz: 100.0,
            reason: "the weighting needs 80 Hz of bandwidth".into(),
        }),
        ..opts()
    };
    let e = bad(
        d,
        "slow.csv",
        &text,
        &slow,
        &[
            "column `t_s`",
            "50.000000 Hz",
            "minimum 100.000000 Hz",
            "80 Hz of bandwidth",
        ],
    );
    assert!(matches!(e, IngestError::RateTooLow { .. }));
    // Resampling down under the minimum is refused too.
    let mut text = String::from("t_s,seat_acc_g\n");
    for i in 0..100 {
        text.push_str(&format!("{},1\n", i as f64 * 0.001));
    }
    let down = AccelReadOptions {
        resample_hz: Some(50.0),
        ..slow.clone()
    };
    bad(
        d,
        "down.csv",
        &text,
        &down,
        &["resampling rate 50.000000 Hz"],
    );
    // Rest intervals: outside the record, or in a gap.
    let rest = AccelReadOptions {
        rest_s: Some((0.5, 2.0)),
        ..opts()
    };
    bad(
        d,
        "rest.csv",
        &text,
        &rest,
        &["rest interval 0.5:2 s", "outside the record"],
    );
    let mut gap = String::from("t_s,seat_acc_g\n");
    for i in 0..100 {
        let t = if i < 50 {
            i as f64 * 0.01
        } else {
            1.0 + i as f64 * 0.01
        };
        gap.push_str(&format!("{t},1\n"));
    }
    let in_gap = AccelReadOptions {
        rest_s: Some((0.7, 1.2)),
        ..opts()
    };
    bad(
        d,
        "gap.csv",
        &gap,
        &in_gap,
        &["rest interval 0.7:1.2 s holds no samples"],
    );
    let e = validate_accel(
        &d.join("gap.csv"),
        &AccelReadOptions {
            resample_hz: Some(-1.0),
            ..opts()
        },
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("resample_hz -1") && e.is_bad_input(),
        "{e}"
    );
}

/// An acceleration file given to the road reader says what it is and what to do.
#[test]
fn road_reader_refuses_an_acceleration_file() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "a.csv", "t_s,seat_acc_g\n0,1\n0.01,1\n");
    let e = validate(&p).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("acceleration recording (seat_acc_g)") && msg.contains("--drive"),
        "{msg}"
    );
    assert!(e.is_bad_input());
    assert_eq!(
        detect(&p).unwrap(),
        RecordingKind::Acceleration {
            columns: vec!["seat_acc_g".into()]
        }
    );
    let r = write(d.path(), "r.csv", "t_s,road_m\n0,0\n0.01,0\n");
    assert_eq!(detect(&r).unwrap(), RecordingKind::Road);
}

/// All grid samples and channels of a reader, concatenated.
fn read_all(mut r: AccelReader) -> (Vec<f64>, Vec<Vec<f64>>, AccelSummary) {
    let mut t = Vec::new();
    let mut x: Vec<Vec<f64>> = vec![Vec::new(); r.channels().len()];
    for c in r.by_ref() {
        let c = c.unwrap();
        t.extend_from_slice(&c.t_s);
        let Road::Acceleration { channels } = c.road else {
            panic!("not acceleration")
        };
        for (x, c) in x.iter_mut().zip(channels) {
            x.extend(c.acc_m_s2);
        }
    }
    (t, x, r.summary())
}

/// A uniform record in g passes unchanged (× 9.80665), the summary's means are
/// `record_mean` of the grid, bit for bit, and CSV and Parquet give the same chunks.
#[test]
fn uniform_record_in_g_passes_through() {
    let d = tempfile::tempdir().unwrap();
    let n = 3001;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let seat: Vec<f64> = t
        .iter()
        .map(|t| 1.0 + 0.1 * (2.0 * PI * 3.0 * t).sin())
        .collect();
    let pelvis: Vec<f64> = t
        .iter()
        .map(|t| 9.7 + 0.5 * (2.0 * PI * 5.0 * t).cos())
        .collect();
    let note = vec![1.0; n];
    let cols = [
        ("t_s", t.as_slice()),
        ("seat_acc_g", seat.as_slice()),
        ("note", note.as_slice()),
        ("pelvis_acc_m_s2", pelvis.as_slice()),
    ];
    let csv = d.path().join("u.csv");
    let pq = d.path().join("u.parquet");
    write_columns(&csv, &cols).unwrap();
    write_columns(&pq, &cols).unwrap();
    let o = AccelReadOptions {
        rest_s: Some((0.5, 1.0)),
        chunk_rows: 256,
        ..opts()
    };
    let s = validate_accel(&csv, &o).unwrap();
    assert_eq!(s.resampling, Resampling::Unchanged);
    assert_eq!(s.rows, n as u64);
    assert_eq!(s.dt_s, 1e-3);
    assert_eq!(s.source.median_period_s, 1e-3);
    assert!(s.source.jitter_rms_s < 1e-9);
    assert!(s.gaps.is_empty());
    assert_eq!(s.ignored_columns, vec!["note".to_string()]);
    assert_eq!(s.channels[0].info.mass, "seat");
    assert_eq!(
        s.channels[0].info.unit,
        wheelvib_wire::AccelUnit::StandardGravity
    );
    assert_eq!(s.channels[1].info.column, "pelvis_acc_m_s2");
    let (gt, gx, s2) = read_all(open_accel_timed(&csv, &o, &s.source).unwrap());
    assert_eq!(s2, s);
    let want_seat: Vec<f64> = seat.iter().map(|v| v * STANDARD_GRAVITY_M_S2).collect();
    assert_eq!(gx[0], want_seat);
    assert_eq!(gx[1], pelvis);
    for (a, b) in gt.iter().zip(&t) {
        assert!((a - b).abs() < 1e-15);
    }
    // The means are the one definition applied to the grid values, in order.
    assert_eq!(s.channels[0].mean_m_s2, record_mean(&gx[0]).unwrap());
    assert_eq!(s.channels[1].mean_m_s2, record_mean(&gx[1]).unwrap());
    let lo = gt.partition_point(|t| *t < 0.5);
    let hi = gt.partition_point(|t| *t <= 1.0);
    assert_eq!(s.rest_samples, (hi - lo) as u64);
    assert_eq!(s.channels[1].rest_mean_m_s2, record_mean(&gx[1][lo..hi]));
    // Parquet: the same grid, the same summary apart from the path.
    let (pt, px, ps) = read_all(open_accel(&pq, &o).unwrap());
    assert_eq!((pt, px), (gt, gx));
    assert_eq!(ps.channels, s.channels);
    // Another chunk size: the same values and means.
    let (_, x7, s7) = read_all(
        open_accel(
            &csv,
            &AccelReadOptions {
                chunk_rows: 7,
                ..o.clone()
            },
        )
        .unwrap(),
    );
    assert_eq!(x7[0], want_seat);
    assert_eq!(s7.channels, s.channels);
}

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

/// A phone-like record: 200 Hz nominal, timestamps jittered by ±1 ms (uniform), two tones.
/// The grid is the median period; the resampled values follow the analytic signal within
/// the first-order-hold error; the jitter statistics match what was injected.
#[test]
fn jittered_record_is_resampled_onto_the_median_grid() {
    let d = tempfile::tempdir().unwrap();
    let mut s = 7u64;
    let n = 20_000;
    let t: Vec<f64> = (0..n)
        .map(|i| i as f64 * 5e-3 + 2e-3 * lcg(&mut s))
        .collect();
    let f = |t: f64| 9.80665 + 0.8 * (2.0 * PI * 2.0 * t).sin() + 0.3 * (2.0 * PI * 7.0 * t).sin();
    let x: Vec<f64> = t.iter().map(|&t| f(t)).collect();
    let p = d.path().join("phone.csv");
    write_columns(&p, &[("t_s", &t), ("seat_acc_m_s2", &x)]).unwrap();
    let sum = validate_accel(&p, &opts()).unwrap();
    assert_eq!(sum.resampling, Resampling::Linear);
    assert!((sum.dt_s - 5e-3).abs() < 5e-6, "{}", sum.dt_s);
    // Periods are differences of two uniform jitters: a triangle of ±2 ms, rms 2/√6 ms.
    let want = 2e-3 / 6f64.sqrt();
    assert!(
        (sum.source.jitter_rms_s / want - 1.0).abs() < 0.05,
        "{} vs {want}",
        sum.source.jitter_rms_s
    );
    assert!(sum.source.min_period_s > 1e-3 && sum.source.max_period_s < 9e-3);
    assert!(sum.gaps.is_empty());
    let (gt, gx, _) = read_all(open_accel(&p, &opts()).unwrap());
    assert!(
        gt.windows(2)
            .all(|w| (w[1] - w[0] - sum.dt_s).abs() < 1e-12)
    );
    // First-order-hold error bound: h²/8 · max|f''| with h the longest period.
    let h = sum.source.max_period_s;
    let f2 = 0.8 * (2.0 * PI * 2.0f64).powi(2) + 0.3 * (2.0 * PI * 7.0f64).powi(2);
    let bound = h * h / 8.0 * f2;
    let worst = gt
        .iter()
        .zip(&gx[0])
        .map(|(t, x)| (x - f(*t)).abs())
        .fold(0.0, f64::max);
    assert!(worst <= bound * 1.0001, "{worst} > {bound}");
    assert!(worst > 0.0);
}

/// 5 kHz down to 500 Hz: a 400 Hz tone (above the new Nyquist frequency) is removed, not
/// aliased to 100 Hz; a 20 Hz tone keeps its amplitude and phase; the summary names the
/// method and its cut-off.
#[test]
fn downsampling_is_anti_aliased_without_delay() {
    let d = tempfile::tempdir().unwrap();
    let mut s = 3u64;
    let fs = 5000.0;
    let n = 50_000;
    let t: Vec<f64> = (0..n)
        .map(|i| (i as f64 + 0.05 * lcg(&mut s)) / fs)
        .collect();
    let keep = |t: f64| 1.0 + 0.2 * (2.0 * PI * 20.0 * t).sin();
    let x: Vec<f64> = t
        .iter()
        .map(|&t| keep(t) + 0.5 * (2.0 * PI * 400.0 * t).sin())
        .collect();
    let p = d.path().join("fast.parquet");
    write_columns(&p, &[("t_s", &t), ("seat_acc_g", &x)]).unwrap();
    let o = AccelReadOptions {
        resample_hz: Some(500.0),
        ..opts()
    };
    let sum = validate_accel(&p, &o).unwrap();
    assert_eq!(sum.dt_s, 1.0 / 500.0);
    let Resampling::AntiAliased {
        factor, cutoff_hz, ..
    } = sum.resampling
    else {
        panic!("{:?}", sum.resampling)
    };
    assert_eq!(factor, 10);
    assert!((cutoff_hz - 225.0).abs() < 1e-9);
    let (gt, gx, _) = read_all(open_accel_timed(&p, &o, &sum.source).unwrap());
    let edge = 40;
    let worst = gt
        .iter()
        .zip(&gx[0])
        .skip(edge)
        .take(gt.len() - 2 * edge)
        .map(|(t, x)| (x / STANDARD_GRAVITY_M_S2 - keep(*t)).abs())
        .fold(0.0, f64::max);
    // Residue of the 400 Hz tone after -70 dB, plus the pass band's 0.1 %.
    assert!(worst < 1e-3, "{worst}");
    let mean = sum.channels[0].mean_m_s2 / STANDARD_GRAVITY_M_S2;
    assert!((mean - 1.0).abs() < 1e-3, "{mean}");
}

/// A hole of 0.5 s in a 100 Hz record is a gap: reported with its row, nothing in it, the
/// grid restarting on the first sample after it.
#[test]
fn gaps_are_reported_not_interpolated() {
    let d = tempfile::tempdir().unwrap();
    let mut text = String::from("t_s,seat_acc_g\n");
    let mut times = Vec::new();
    for i in 0..300 {
        let t = if i < 100 {
            i as f64 * 0.01
        } else {
            1.5037 + (i - 100) as f64 * 0.01
        };
        times.push(t);
        text.push_str(&format!("{t},{}\n", 1.0 + t));
    }
    let p = write(d.path(), "g.csv", &text);
    let s = validate_accel(&p, &opts()).unwrap();
    assert_eq!(s.gaps.len(), 1, "{:?}", s.gaps);
    let g = s.gaps[0];
    assert_eq!(g.row, 101);
    assert!((g.t_before_s - 0.99).abs() < 1e-12);
    assert_eq!(g.t_after_s, 1.5037);
    assert!((s.gap_threshold_s - 0.03).abs() < 1e-12);
    let (gt, gx, _) = read_all(open_accel(&p, &opts()).unwrap());
    assert_eq!(gt.len(), 300);
    assert!(gt.iter().all(|t| *t < 1.0 || *t >= 1.5037));
    assert_eq!(gt[100], 1.5037);
    for (t, x) in gt.iter().zip(&gx[0]) {
        assert!((x / STANDARD_GRAVITY_M_S2 - (1.0 + t)).abs() < 1e-12);
    }
}

/// Replay's spool of an acceleration file: the grid's chunks, then an end marker with the
/// same channels.
#[test]
fn spool_carries_the_resampled_grid() {
    let d = tempfile::tempdir().unwrap();
    let mut s = 11u64;
    let t: Vec<f64> = (0..2500)
        .map(|i| i as f64 * 1e-3 + 2e-4 * lcg(&mut s))
        .collect();
    let seat: Vec<f64> = t.iter().map(|t| 1.0 + 0.05 * t).collect();
    let pelvis: Vec<f64> = t.iter().map(|t| 9.0 - 0.1 * t).collect();
    let p = d.path().join("s.csv");
    write_columns(
        &p,
        &[
            ("t_s", &t),
            ("pelvis_acc_m_s2", &pelvis),
            ("seat_acc_g", &seat),
        ],
    )
    .unwrap();
    let (gt, gx, _) = read_all(open_accel(&p, &opts()).unwrap());
    let spool = Spool::build_accel(open_accel(&p, &opts()).unwrap(), 100, |_| {}).unwrap();
    assert_eq!(spool.summary().rows, gt.len() as u64);
    let eos = decode_excitation(spool.end_marker()).unwrap();
    assert!(eos.is_empty());
    let Road::Acceleration { channels } = &eos.road else {
        panic!()
    };
    assert_eq!(
        channels.iter().map(|c| c.mass.as_str()).collect::<Vec<_>>(),
        ["pelvis", "seat"]
    );
    let (mut st, mut sx) = (Vec::new(), vec![Vec::new(), Vec::new()]);
    for c in spool.into_chunks() {
        let c = decode_excitation(&c.unwrap().payload).unwrap();
        assert!(c.len() <= 100);
        st.extend(c.t_s);
        let Road::Acceleration { channels } = c.road else {
            panic!()
        };
        for (x, c) in sx.iter_mut().zip(channels) {
            x.extend(c.acc_m_s2);
        }
    }
    assert_eq!(st, gt);
    assert_eq!(sx, gx);
}

// ---- Loggers' layouts through recording maps -------------------------------------------

mod layouts {
    use super::*;
    use std::sync::Arc;
    use wheelvib_ingest::layouts::{KnownSignal, Layout, write_layout};
    use wheelvib_ingest::quality::FindingKind;

    fn map_opts(map: RecordingMap) -> AccelReadOptions {
        AccelReadOptions {
            map: Some(Arc::new(map)),
            ..opts()
        }
    }

    /// Each channel's name and values.
    type Channels = Vec<(String, Vec<f64>)>;

    /// Every sample of a mapped read: times and channels.
    fn read_all_mapped(path: &Path, o: &AccelReadOptions) -> (AccelSummary, Vec<f64>, Channels) {
        let s = validate_accel(path, o).unwrap();
        let mut t = Vec::new();
        let mut ch: Channels = Vec::new();
        for c in open_accel_timed(path, o, &s.source).unwrap() {
            let c = c.unwrap();
            t.extend_from_slice(&c.t_s);
            let Road::Acceleration { channels } = c.road else {
                panic!("not acceleration")
            };
            if ch.is_empty() {
                ch = channels
                    .iter()
                    .map(|c| (c.mass.clone(), Vec::new()))
                    .collect();
            }
            for (dst, c) in ch.iter_mut().zip(channels) {
                dst.1.extend_from_slice(&c.acc_m_s2);
            }
        }
        (s, t, ch)
    }

    /// Each layout, written from a known signal, reads back through its documented map:
    /// time within 1 µs, every component within the printed precision (times the unit,
    /// through the rotation), the rotation within 0.1° of the one written.
    #[test]
    fn every_layout_reads_back_to_its_known_signal() {
        let d = tempfile::tempdir().unwrap();
        let sig = KnownSignal::new(500.0, 10_000);
        for layout in Layout::ALL {
            let path = d
                .path()
                .join(format!("{}.{}", layout.name(), layout.extension()));
            write_layout(&path, layout, &sig).unwrap();
            let map = RecordingMap::parse(Path::new("example.toml"), layout.example_map())
                .unwrap_or_else(|e| panic!("{}: {e}", layout.name()));
            let (s, t, ch) = read_all_mapped(&path, &map_opts(map));
            let what = layout.name();
            assert_eq!(t.len(), sig.samples, "{what}");
            let t0 = t[0];
            for (i, ti) in t.iter().enumerate() {
                assert!((ti - t0 - sig.t_s(i)).abs() < 1e-6, "{what}: row {i}: {ti}");
            }
            let (decimals, unit) = layout.precision();
            // Half a printed digit on each device axis, rotated (at most √3 of it), plus
            // rounding of the rotation itself.
            let tol = 0.5 * 10f64.powi(-(decimals as i32)) * unit * 3f64.sqrt() + 1e-9;
            let names: Vec<&str> = ch.iter().map(|c| c.0.as_str()).collect();
            let expect = if layout.triaxial() {
                vec!["seat", "seat_x", "seat_y"]
            } else {
                vec!["seat"]
            };
            assert_eq!(names, expect, "{what}");
            let g = if layout.has_gravity() {
                0.0
            } else {
                STANDARD_GRAVITY_M_S2
            };
            let mut worst = 0.0f64;
            for i in 0..sig.samples {
                let chair = sig.chair_m_s2(i);
                worst = worst.max((ch[0].1[i] - (chair[2] - g)).abs());
                if layout.triaxial() {
                    worst = worst.max((ch[1].1[i] - chair[0]).abs());
                    worst = worst.max((ch[2].1[i] - chair[1]).abs());
                }
            }
            // Gravity's direction comes from the record mean: its error adds
            // |a_horizontal| · angle error, far below the printed precision here (the
            // signal's sines fit whole periods into the record).
            assert!(worst <= 2.0 * tol, "{what}: worst {worst:e} > {tol:e}");
            for f in &s.source.frames {
                let err = f.chair_from_sensor.angle_deg(&layout.chair_from_sensor());
                assert!(err < 0.1, "{what}: rotation {err}° off");
                assert!(err < 1e-3, "{what}: rotation {err}° off (exact means)");
            }
            let expect_missing = !layout.has_gravity();
            assert_eq!(
                s.findings
                    .iter()
                    .any(|f| f.kind == FindingKind::GravityMissing),
                expect_missing,
                "{what}: {:?}",
                s.findings
            );
            assert!(
                s.findings
                    .iter()
                    .all(|f| f.kind == FindingKind::GravityMissing),
                "{what}: {:?}",
                s.findings
            );
        }
    }

    /// Absolute times keep their start: epoch milliseconds and date-times.
    #[test]
    fn absolute_layouts_report_their_start() {
        let d = tempfile::tempdir().unwrap();
        let sig = KnownSignal::new(500.0, 1000);
        for layout in [Layout::EpochMs, Layout::DateTimeLatin1, Layout::PhoneApp] {
            let path = d.path().join(format!("{}.csv", layout.name()));
            write_layout(&path, layout, &sig).unwrap();
            let map = RecordingMap::parse(Path::new("m.toml"), layout.example_map()).unwrap();
            let s = validate_accel(&path, &map_opts(map)).unwrap();
            assert_eq!(
                s.source.start_unix_ns,
                Some(sig.start_unix_ns),
                "{}",
                layout.name()
            );
        }
    }

    /// A z-down sensor declared z-up is not silently read upside down: a `wrong_axis`
    /// finding names the declared and the measured axis.
    #[test]
    fn a_wrongly_declared_axis_is_reported() {
        let d = tempfile::tempdir().unwrap();
        let mut text = String::from("t,ax,ay,az\n");
        for i in 0..5000 {
            let t = i as f64 / 500.0;
            let z = -(STANDARD_GRAVITY_M_S2 + 0.5 * (2.0 * PI * 3.0 * t).sin());
            text.push_str(&format!("{t},0.01,0.02,{z:.6}\n"));
        }
        let path = write(d.path(), "down.csv", &text);
        let map = "[time]\ncolumn = \"t\"\nunit = \"s\"\n[sensors.s]\nmass = \"seat\"\n\
                   columns = [\"ax\", \"ay\", \"az\"]\nunit = \"m/s2\"\norientation = \"z\"\n";
        let map = RecordingMap::parse(Path::new("m.toml"), map).unwrap();
        let s = validate_accel(&path, &map_opts(map)).unwrap();
        let f = s
            .findings
            .iter()
            .find(|f| f.kind == FindingKind::WrongAxis)
            .unwrap_or_else(|| panic!("{:?}", s.findings));
        assert!(f.value > 170.0, "{f:?}");
        assert!(f.message.contains("-z"), "{}", f.message);
    }

    /// `orientation = "gravity"` on a record whose app removed gravity is refused, naming
    /// the map, the key and what to do.
    #[test]
    fn gravity_orientation_without_gravity_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let sig = KnownSignal::new(500.0, 2000);
        let path = d.path().join("lin.csv");
        write_layout(&path, Layout::GravityRemoved, &sig).unwrap();
        let text = Layout::GravityRemoved
            .example_map()
            .replace("orientation = \"z\"", "orientation = \"gravity\"");
        let map = RecordingMap::parse(Path::new("lin.toml"), &text).unwrap();
        let e = validate_accel(&path, &map_opts(map))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("lin.toml")
                && e.contains("sensors.phone.orientation")
                && e.contains("declare"),
            "{e}"
        );
    }

    /// A `gravity` sensor read through validation: the rotation validation reports is the
    /// time scan's, bit for bit, so the read that follows gives the same samples as
    /// `open_accel` (scan, then read); the channel means it reports are the means of those
    /// rotated samples (the offsets' one definition). Also over a rest interval.
    #[test]
    fn gravity_rotation_and_means_agree_between_validation_and_reads() {
        let d = tempfile::tempdir().unwrap();
        let sig = KnownSignal::new(500.0, 6000);
        let mut checked = 0;
        for layout in Layout::ALL {
            if !layout.example_map().contains("orientation = \"gravity\"") {
                continue;
            }
            let path = d
                .path()
                .join(format!("{}.{}", layout.name(), layout.extension()));
            write_layout(&path, layout, &sig).unwrap();
            let map = RecordingMap::parse(Path::new("m.toml"), layout.example_map()).unwrap();
            for rest_s in [None, Some((1.0, 4.0))] {
                let what = format!("{} rest {rest_s:?}", layout.name());
                let mut o = map_opts(map.clone());
                o.rest_s = rest_s.map(|(a, b)| {
                    let t0 = scan_timing(&path, &o).unwrap().first_t_s;
                    (t0 + a, t0 + b)
                });
                let scanned = scan_timing(&path, &o).unwrap();
                assert!(!scanned.frames.is_empty(), "{what}");
                let (s, t, ch) = read_all_mapped(&path, &o);
                assert_eq!(s.source.frames, scanned.frames, "{what}");
                // The same samples as a read after the scan.
                let mut t2 = Vec::new();
                let mut ch2: Vec<Vec<f64>> = vec![Vec::new(); ch.len()];
                for c in open_accel(&path, &o).unwrap() {
                    let c = c.unwrap();
                    t2.extend_from_slice(&c.t_s);
                    let Road::Acceleration { channels } = c.road else {
                        panic!()
                    };
                    for (dst, c) in ch2.iter_mut().zip(channels) {
                        dst.extend_from_slice(&c.acc_m_s2);
                    }
                }
                assert_eq!(t, t2, "{what}");
                for ((name, a), b) in ch.iter().zip(&ch2) {
                    assert!(
                        a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                        "{what}: {name}"
                    );
                }
                // The reported means are those of the rotated samples.
                for (c, (name, v)) in s.channels.iter().zip(&ch) {
                    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
                    assert!(
                        (c.mean_m_s2 - mean(v)).abs() < 1e-9,
                        "{what}: {name}: {} vs {}",
                        c.mean_m_s2,
                        mean(v)
                    );
                    match rest_s {
                        None => assert_eq!(c.rest_mean_m_s2, None, "{what}"),
                        Some(_) => {
                            let (a, b) = o.rest_s.unwrap();
                            let rest: Vec<f64> = t
                                .iter()
                                .zip(v)
                                .filter(|(t, _)| **t >= a && **t <= b)
                                .map(|(_, x)| *x)
                                .collect();
                            let got = c.rest_mean_m_s2.unwrap();
                            assert!((got - mean(&rest)).abs() < 1e-9, "{what}: {name}: {got}");
                        }
                    }
                }
                checked += 1;
            }
        }
        assert!(checked >= 4, "only {checked} gravity cases");
    }

    /// A broadband signal sampled at 100 Hz without an anti-alias filter is flagged; the
    /// same signal low-pass filtered first is not.
    #[test]
    fn aliasing_is_flagged_only_without_a_filter() {
        let d = tempfile::tempdir().unwrap();
        // Broadband 1 kHz record: xorshift white noise around 1 g.
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let n = 60_000;
        let raw: Vec<f64> = (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                STANDARD_GRAVITY_M_S2 + ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect();
        // Windowed-sinc low-pass at 40 Hz (Blackman, 401 taps), for the filtered copy.
        let taps: Vec<f64> = (0..401)
            .map(|k| {
                let m = k as f64 - 200.0;
                let fc = 40.0 / 1000.0;
                let sinc = if m == 0.0 {
                    2.0 * fc
                } else {
                    (2.0 * PI * fc * m).sin() / (PI * m)
                };
                let w = 0.42 - 0.5 * (2.0 * PI * k as f64 / 400.0).cos()
                    + 0.08 * (4.0 * PI * k as f64 / 400.0).cos();
                sinc * w
            })
            .collect();
        let sum: f64 = taps.iter().sum();
        let filtered: Vec<f64> = (0..n)
            .map(|i| {
                taps.iter()
                    .enumerate()
                    .map(|(k, h)| h / sum * raw[(i + k).saturating_sub(200).min(n - 1)])
                    .sum()
            })
            .collect();
        for (name, src, expect) in [("raw", &raw, true), ("filtered", &filtered, false)] {
            let t: Vec<f64> = (0..n / 10).map(|i| i as f64 / 100.0).collect();
            let v: Vec<f64> = (0..n / 10).map(|i| src[10 * i]).collect();
            let path = d.path().join(format!("{name}.csv"));
            write_columns(&path, &[("t_s", &t), ("seat_acc_m_s2", &v)]).unwrap();
            let s = validate_accel(&path, &opts()).unwrap();
            let fired = s
                .findings
                .iter()
                .any(|f| f.kind == FindingKind::PossibleAliasing);
            assert_eq!(fired, expect, "{name}: {:?}", s.findings);
        }
    }

    /// The map is checked against the file: an unknown column names the map, the key, the
    /// value and the file's columns; a time unit that makes time run backwards names the
    /// time key.
    #[test]
    fn maps_are_checked_against_the_file() {
        let d = tempfile::tempdir().unwrap();
        let sig = KnownSignal::new(500.0, 200);
        let path = d.path().join("e.csv");
        write_layout(&path, Layout::EpochMs, &sig).unwrap();
        let text = Layout::EpochMs.example_map().replace("\"gFz\"", "\"gFq\"");
        let map = RecordingMap::parse(Path::new("m.toml"), &text).unwrap();
        let e = validate_accel(&path, &map_opts(map))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("m.toml")
                && e.contains("sensors.logger.columns")
                && e.contains("gFq")
                && e.contains("gFz"),
            "{e}"
        );
        // Times that decrease as the unit reads them.
        let mut text = String::from("t,az\n");
        for (i, t) in [5.0, 6.0, 4.0, 7.0].iter().enumerate() {
            text.push_str(&format!("{t},{}\n", 9.8 + i as f64 * 0.01));
        }
        let p = write(d.path(), "back.csv", &text);
        let map = "[time]\ncolumn = \"t\"\nunit = \"ms\"\n[sensors.s]\nmass = \"seat\"\n\
                   columns = [\"az\"]\nunit = \"m/s2\"\n";
        let map = RecordingMap::parse(Path::new("b.toml"), map).unwrap();
        let e = validate_accel(&p, &map_opts(map)).unwrap_err().to_string();
        assert!(
            e.contains("b.toml") && e.contains("time.unit") && e.contains("backwards"),
            "{e}"
        );
    }
}

/// docs/inputs.md shows each layout's map as the tests use it: the text there is the map
/// the reader is tested with, so the documentation cannot drift from the code.
#[test]
fn the_documented_maps_are_the_tested_ones() {
    use wheelvib_ingest::layouts::Layout;
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/inputs.md"))
            .unwrap();
    for layout in [
        Layout::FrameImu,
        Layout::PhoneApp,
        Layout::EpochMs,
        Layout::HeadlessFixedRate,
        Layout::GravityRemoved,
    ] {
        assert!(
            doc.contains(&format!("```toml\n{}```", layout.example_map())),
            "docs/inputs.md lacks the map of {}",
            layout.name()
        );
    }
}
