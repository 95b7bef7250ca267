#![allow(clippy::unwrap_used, clippy::expect_used)]

use wheelvib_exposure::AlarmConfig;
use wheelvib_wire::AccelChannel;

use super::*;

fn cfg(drive: DriveConfig, window_s: f64) -> StageConfig {
    StageConfig {
        window_s,
        initial_state: InitialStateConfig::Equilibrium,
        locations: vec!["seat".into(), "head".into(), "pelvis".into()],
        alarm_locations: vec!["seat".into()],
        alarms: AlarmConfig::default(),
        drive,
        metrics: Default::default(),
        segments: Default::default(),
    }
}

/// A seat-pad and a pelvis channel with gravity and a bias, 1 kHz, `n` samples.
fn channels(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let seat = t
        .iter()
        .map(|t| 9.81 + 0.03 + 0.8 * (11.0 * t).sin() + 0.3 * (57.0 * t).cos())
        .collect();
    let pelvis = t
        .iter()
        .map(|t| 9.79 + 0.6 * (11.0 * t - 0.2).sin())
        .collect();
    (t, seat, pelvis)
}

fn chunk(t: &[f64], seat: &[f64], pelvis: &[f64]) -> ExcitationChunk {
    ExcitationChunk {
        gps: None,
        t_s: t.to_vec(),
        road: Road::Acceleration {
            channels: vec![
                AccelChannel {
                    mass: "seat".into(),
                    acc_m_s2: seat.to_vec(),
                },
                AccelChannel {
                    mass: "pelvis".into(),
                    acc_m_s2: pelvis.to_vec(),
                },
            ],
        },
    }
}

/// The offsets a file's validation pass gives the two channels: their record means.
fn known_record_mean(seat: &[f64], pelvis: &[f64]) -> OffsetConfig {
    OffsetConfig::Known {
        method: Box::new(OffsetConfig::RecordMean),
        values: vec![
            ("seat".into(), wheelvib_ingest::record_mean(seat).unwrap()),
            (
                "pelvis".into(),
                wheelvib_ingest::record_mean(pelvis).unwrap(),
            ),
        ],
    }
}

fn run(cfg: StageConfig, chunk_len: usize, n: usize) -> Vec<Output> {
    let (t, seat, pelvis) = channels(n);
    let mut p = StreamProcessor::new(Arc::new(Model::paper()), cfg).unwrap();
    let mut out = Vec::new();
    let mut s = 0;
    while s < n {
        let e = (s + chunk_len).min(n);
        out.extend(
            p.push(&chunk(&t[s..e], &seat[s..e], &pelvis[s..e]))
                .unwrap(),
        );
        s = e;
    }
    out.extend(p.finish().unwrap());
    out
}

fn response_columns(outs: &[Output]) -> Vec<Vec<f64>> {
    let mut cols: Vec<Vec<f64>> = Vec::new();
    for o in outs {
        if let Output::Response(c) = o {
            cols.resize_with(c.columns.len(), Vec::new);
            for (a, b) in cols.iter_mut().zip(&c.columns) {
                a.extend_from_slice(b);
            }
        }
    }
    cols
}

fn bits(cols: &[Vec<f64>]) -> Vec<Vec<u64>> {
    cols.iter()
        .map(|c| c.iter().map(|v| v.to_bits()).collect())
        .collect()
}

/// An alarm that reaches a driven stream before its first chunk (a gap inside the first
/// chunk is announced before it) comes out once, before that chunk's windows, whatever
/// the offset method: known offsets (a file's validation pass) used to keep it held for
/// ever, so `simulate` lost the `input_gap` of a gap in a recording's first seconds.
#[test]
fn an_alarm_before_the_first_chunk_is_never_lost() {
    let n = 2500;
    let (t, seat, pelvis) = channels(n);
    let known = known_record_mean(&seat, &pelvis);
    let rest = OffsetConfig::Rest {
        from_s: 0.0,
        to_s: 0.5,
    };
    for offset in [known, OffsetConfig::RecordMean, rest] {
        let what = format!("{offset:?}");
        let drive = DriveConfig::Mass {
            mass: "seat".into(),
            offset,
        };
        let mut p = StreamProcessor::new(Arc::new(Model::paper()), cfg(drive, 1.0)).unwrap();
        let gap = Alarm {
            t_s: 0.2,
            kind: "input_gap".into(),
            level: wheelvib_exposure::alarm::AlarmLevel::Warning,
            value: 0.1,
            threshold: 0.0015,
            message: "gap".into(),
        };
        let mut out = p.alarm_in(gap);
        for s in (0..n).step_by(1000) {
            let e = (s + 1000).min(n);
            out.extend(
                p.push(&chunk(&t[s..e], &seat[s..e], &pelvis[s..e]))
                    .unwrap(),
            );
        }
        out.extend(p.finish().unwrap());
        let alarms: Vec<usize> = out
            .iter()
            .enumerate()
            .filter(|(_, o)| matches!(o, Output::Alarm(a) if a.kind == "input_gap"))
            .map(|(i, _)| i)
            .collect();
        assert_eq!(alarms.len(), 1, "{what}: the gap alarm came out {alarms:?}");
        let first_window = out.iter().position(|o| matches!(o, Output::Window(_)));
        assert!(
            first_window.is_some_and(|w| alarms[0] < w),
            "{what}: the alarm must precede the windows"
        );
    }
}

/// A stream held for its record mean (the live path) gives exactly what the known
/// offsets of a file's validation pass give (`simulate`), however it is chunked; and the
/// window length does not change the response.
#[test]
fn held_record_mean_equals_known_offsets_bit_for_bit() {
    let n = 4321;
    let (_, seat, pelvis) = channels(n);
    let known = known_record_mean(&seat, &pelvis);
    let mass = |offset| DriveConfig::Mass {
        mass: "seat".into(),
        offset,
    };
    let reference = run(cfg(mass(known), 1.0), 4321, n);
    let held = run(cfg(mass(OffsetConfig::RecordMean), 1.0), 97, n);
    // NaN (unsolved columns) never equals itself: compare the printed outputs.
    assert_eq!(reference.len(), held.len());
    for (a, b) in reference.iter().zip(&held) {
        assert!(format!("{a:?}") == format!("{b:?}"), "held stream differs");
    }
    let other_windows = run(cfg(mass(OffsetConfig::RecordMean), 0.37), 500, n);
    assert!(bits(&response_columns(&reference)) == bits(&response_columns(&other_windows)));
    // The measured channel sits next to the model, offset removed, and the windows
    // compare them.
    let Some(Output::Response(c)) = reference.first() else {
        panic!("no response first")
    };
    let k = c.schema.col_measured(0);
    assert_eq!(c.schema.columns[k], "measured_pelvis_acc_m_s2");
    let mean_p = wheelvib_ingest::record_mean(&pelvis).unwrap();
    assert_eq!(c.columns[k][5], pelvis[5] - mean_p);
    let w = reference
        .iter()
        .find_map(|o| match o {
            Output::Window(w) => Some(w.clone()),
            _ => None,
        })
        .unwrap();
    assert_eq!(w.measured.len(), 1);
    assert!(w.measured[0].measured_rms_m_s2 > 0.1 && w.measured[0].rms_error.is_finite());
    // Exposure: the seat row is the measured drive signal; the pelvis has both.
    // The exposure rows, then the whole record's spectra, end the stream.
    let Some(Output::Spectrum(spectra)) = reference.last() else {
        panic!("no record spectrum last")
    };
    assert!(spectra.iter().all(|r| r.window.is_none()));
    let Some(Output::Exposure(rows)) = reference.iter().rev().nth(1) else {
        panic!("no exposure before the record spectrum")
    };
    let src: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| (r.location.as_str(), r.source.as_str()))
        .collect();
    assert_eq!(
        src,
        [
            ("seat", "measured"),
            ("head", "model"),
            ("pelvis", "model"),
            ("pelvis", "measured")
        ]
    );
}

/// A rest interval: the stream is held until its end, then flows; the offsets are the
/// interval's means.
#[test]
fn rest_interval_releases_the_stream_at_its_end() {
    let n = 3000;
    let (t, seat, pelvis) = channels(n);
    let rest = OffsetConfig::Rest {
        from_s: 0.0,
        to_s: 0.5,
    };
    let mut p = StreamProcessor::new(
        Arc::new(Model::paper()),
        cfg(
            DriveConfig::Mass {
                mass: "seat".into(),
                offset: rest,
            },
            0.25,
        ),
    )
    .unwrap();
    assert!(
        p.push(&chunk(&t[..400], &seat[..400], &pelvis[..400]))
            .unwrap()
            .is_empty()
    );
    assert!(p.holding());
    let out = p
        .push(&chunk(&t[400..800], &seat[400..800], &pelvis[400..800]))
        .unwrap();
    assert!(!p.holding());
    assert!(out.iter().any(|o| matches!(o, Output::Response(_))));
    let meta = p.input_metadata();
    let offsets = meta
        .iter()
        .find(|(k, _)| k == "wheelvib.offsets_m_s2")
        .map(|(_, v)| v.clone())
        .unwrap();
    let want = wheelvib_ingest::record_mean(&seat[..501]).unwrap();
    assert!(offsets.contains(&format!("\"seat\":{want:?}")), "{offsets}");
    assert!(meta.contains(&("wheelvib.offset_rest_s".into(), "0.0:0.5".into())));
}

#[test]
fn wrong_inputs_are_refused_by_name() {
    let model = Arc::new(Model::paper());
    let seat = |offset| DriveConfig::Mass {
        mass: "seat".into(),
        offset,
    };
    // A drive mass that cannot carry the occupant.
    let e = StreamProcessor::new(
        model.clone(),
        cfg(
            DriveConfig::Mass {
                mass: "front_tire".into(),
                offset: OffsetConfig::RecordMean,
            },
            1.0,
        ),
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("bypass"), "{e}");
    // A location the pelvis-driven model does not solve.
    let e = StreamProcessor::new(
        model.clone(),
        cfg(
            DriveConfig::Mass {
                mass: "pelvis".into(),
                offset: OffsetConfig::RecordMean,
            },
            1.0,
        ),
    )
    .err()
    .unwrap();
    assert!(matches!(e, PipelineError::UnsolvedLocation { .. }), "{e}");
    // No drive channel; a road chunk into a driven stage; accelerations into a road
    // stage; a channel of no mass.
    let (t, s, pl) = channels(10);
    let only_pelvis = ExcitationChunk {
        gps: None,
        t_s: t.clone(),
        road: Road::Acceleration {
            channels: vec![AccelChannel {
                mass: "pelvis".into(),
                acc_m_s2: pl.clone(),
            }],
        },
    };
    let mut p =
        StreamProcessor::new(model.clone(), cfg(seat(OffsetConfig::RecordMean), 1.0)).unwrap();
    let e = p.push(&only_pelvis).unwrap_err();
    assert!(e.to_string().contains("seat_acc_m_s2"), "{e}");
    let road = ExcitationChunk {
        gps: None,
        t_s: t.clone(),
        road: Road::FrontRear {
            front_m: s.clone(),
            rear_m: s.clone(),
        },
    };
    let mut p =
        StreamProcessor::new(model.clone(), cfg(seat(OffsetConfig::RecordMean), 1.0)).unwrap();
    assert!(matches!(
        p.push(&road),
        Err(PipelineError::RoadWithDrive { .. })
    ));
    let mut p = StreamProcessor::new(model.clone(), cfg(DriveConfig::Road, 1.0)).unwrap();
    let e = p.push(&chunk(&t, &s, &pl)).unwrap_err();
    assert!(e.to_string().contains("--drive"), "{e}");
    let wheel = ExcitationChunk {
        gps: None,
        t_s: t,
        road: Road::Acceleration {
            channels: vec![
                AccelChannel {
                    mass: "seat".into(),
                    acc_m_s2: s,
                },
                AccelChannel {
                    mass: "wheel".into(),
                    acc_m_s2: pl,
                },
            ],
        },
    };
    let mut p = StreamProcessor::new(model, cfg(seat(OffsetConfig::RecordMean), 1.0)).unwrap();
    let e = p.push(&wheel).unwrap_err();
    assert!(e.to_string().contains("wheel_acc_m_s2"), "{e}");
}

/// Too slow for even a band-limited Wk weighting (10 Hz: its band would end at 4 Hz):
/// refused with the limit.
#[test]
fn a_rate_below_the_limit_is_refused() {
    let t: Vec<f64> = (0..50).map(|i| i as f64 / 10.0).collect();
    let v = vec![9.81; 50];
    let mut p = StreamProcessor::new(
        Arc::new(Model::paper()),
        cfg(
            DriveConfig::Mass {
                mass: "seat".into(),
                offset: OffsetConfig::Known {
                    method: Box::new(OffsetConfig::RecordMean),
                    values: vec![("seat".into(), 9.81), ("pelvis".into(), 9.81)],
                },
            },
            1.0,
        ),
    )
    .unwrap();
    let e = p.push(&chunk(&t, &v, &v)).unwrap_err();
    assert!(matches!(e, PipelineError::RateTooLow { min_fs_hz, .. } if min_fs_hz == 20.0));
    assert!(
        e.to_string().contains("10 Hz") && e.to_string().contains("8 Hz"),
        "{e}"
    );
    assert!(!e.to_string().contains("--resample-hz"), "{e}");
}

/// A recording's kind against the drive: road under road, acceleration under a mass, and
/// the two mismatches refused with the error naming what is missing or extra.
#[test]
fn a_recording_kind_must_match_the_drive() {
    let accel = RecordingKind::Acceleration {
        columns: vec!["seat_acc_m_s2".into()],
    };
    let drive = DriveConfig::Mass {
        mass: "seat".into(),
        offset: OffsetConfig::RecordMean,
    };
    assert_eq!(
        DriveConfig::Road
            .for_recording(&RecordingKind::Road)
            .unwrap(),
        None
    );
    assert_eq!(
        drive.for_recording(&accel).unwrap(),
        Some((&"seat".to_string(), &OffsetConfig::RecordMean))
    );
    assert!(matches!(
        drive.for_recording(&RecordingKind::Road),
        Err(PipelineError::RoadWithDrive { drive }) if drive == "seat"
    ));
    assert!(matches!(
        DriveConfig::Road.for_recording(&accel),
        Err(PipelineError::AccelerationWithoutDrive { columns }) if columns == ["seat_acc_m_s2"]
    ));
}

/// A three-axis seat sensor's horizontal channel raises the EU a8 alarm on `k·a_w` (the
/// Directive's basis): with a threshold between `a_wx` and `1.4·a_wx` the seat_x alarm
/// fires with the default k = 1.4 and not with k = 1; its row folds into the seat's.
#[test]
fn horizontal_channels_raise_the_directives_alarm_on_k_aw() {
    let n = 6000;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
    let z: Vec<f64> = t.iter().map(|t| 9.81 + 0.05 * (TAU_2 * t).sin()).collect();
    let x: Vec<f64> = t.iter().map(|t| 0.8 * (TAU_2 * 1.5 * t).sin()).collect();
    let chunk = ExcitationChunk {
        gps: None,
        t_s: t.clone(),
        road: Road::Acceleration {
            channels: vec![
                AccelChannel {
                    mass: "seat".into(),
                    acc_m_s2: z,
                },
                AccelChannel {
                    mass: "seat_x".into(),
                    acc_m_s2: x,
                },
            ],
        },
    };
    let stage = |k_x: f64, a8_action: f64| {
        let mut c = cfg(
            DriveConfig::Mass {
                mass: "seat".into(),
                offset: OffsetConfig::RecordMean,
            },
            1.0,
        );
        c.metrics.axes.x.k = k_x;
        c.alarms.daily_exposure_s = 8.0 * 3600.0;
        c.alarms.a8_action_m_s2 = a8_action;
        c.alarms.a8_limit_m_s2 = 1e4;
        c.alarms.vdv_action_m_s1_75 = 1e3;
        c.alarms.vdv_limit_m_s1_75 = 2e3;
        let mut p = StreamProcessor::new(Arc::new(Model::paper()), c).unwrap();
        let mut out = p.push(&chunk).unwrap();
        out.extend(p.finish().unwrap());
        out
    };
    let alarms = |out: &[Output]| -> Vec<String> {
        out.iter()
            .filter_map(|o| match o {
                Output::Alarm(a) if a.kind == "a8" => Some(a.message.clone()),
                _ => None,
            })
            .collect()
    };
    let rows = |out: &[Output]| -> Vec<ExposureRow> {
        out.iter()
            .find_map(|o| match o {
                Output::Exposure(r) => Some(r.clone()),
                _ => None,
            })
            .unwrap()
    };
    let probe = stage(1.4, 1e3);
    let seat = rows(&probe)
        .into_iter()
        .find(|r| r.location == "seat")
        .unwrap();
    let aw_x = seat.aw_x_m_s2.unwrap();
    assert!(aw_x > 0.1, "{seat:?}");
    assert_eq!(seat.a8_basis_axis, Axis::X, "1.4 a_wx beats a_wz: {seat:?}");
    let threshold = 1.2 * aw_x;
    let with_k = alarms(&stage(1.4, threshold));
    assert!(
        with_k.iter().any(|m| m.starts_with("seat_x:")),
        "k = 1.4: {with_k:?}"
    );
    let without = alarms(&stage(1.0, threshold));
    assert!(
        !without.iter().any(|m| m.starts_with("seat_x:")),
        "k = 1: {without:?}"
    );
}

const TAU_2: f64 = std::f64::consts::TAU * 2.0;

/// Road-driven and seat-driven streams with the solver computing only what the stage reads:
/// every output but the response chunks is the full computation's, bit for bit (Debug
/// text), and the response keeps every column the stage reads; the others are NaN.
#[test]
fn stage_columns_only_changes_nothing_but_the_unread_columns() {
    let n = 3_500;
    let road = |columns_only: bool| {
        let mut c = cfg(DriveConfig::Road, 0.5);
        c.segments.auto = Some((
            Default::default(),
            vec![AutoLabel::Rest, AutoLabel::Shock, AutoLabel::Ride],
        ));
        let mut p = StreamProcessor::new(Arc::new(Model::paper()), c).unwrap();
        if columns_only {
            p.stage_columns_only();
        }
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|t| 0.01 * (7.0 * t).sin()).collect();
        let mut out = p
            .push(&ExcitationChunk {
                gps: None,
                t_s: t,
                road: Road::FrontRear {
                    front_m: y.clone(),
                    rear_m: y,
                },
            })
            .unwrap();
        out.extend(p.finish().unwrap());
        out
    };
    let seat = |columns_only: bool| {
        let (t, seat, pelvis) = channels(n);
        let drive = DriveConfig::Mass {
            mass: "seat".into(),
            offset: known_record_mean(&seat, &pelvis),
        };
        let mut c = cfg(drive, 0.5);
        c.locations = vec!["pelvis".into(), "head".into()];
        c.alarm_locations = vec!["pelvis".into()];
        let mut p = StreamProcessor::new(Arc::new(Model::paper()), c).unwrap();
        if columns_only {
            p.stage_columns_only();
        }
        let mut out = p.push(&chunk(&t, &seat, &pelvis)).unwrap();
        out.extend(p.finish().unwrap());
        out
    };
    for (what, full, only) in [
        ("road", road(false), road(true)),
        ("seat-driven", seat(false), seat(true)),
    ] {
        assert_eq!(full.len(), only.len(), "{what}");
        let mut nan_columns = 0;
        for (a, b) in full.iter().zip(&only) {
            match (a, b) {
                (Output::Response(a), Output::Response(b)) => {
                    for (c, name) in a.schema.columns.iter().enumerate() {
                        let (x, y) = (a.column(c), b.column(c));
                        let same = x.iter().zip(y).all(|(u, v)| u.to_bits() == v.to_bits());
                        let nan = y.iter().all(|v| v.is_nan());
                        assert!(same || nan, "{what}: column {name} differs");
                        if !same {
                            nan_columns += 1;
                        }
                    }
                    for loc in ["pelvis", "head"] {
                        let i = a.schema.mass_index(loc).unwrap();
                        assert_eq!(a.acc_m_s2(i), b.acc_m_s2(i), "{what}: {loc} acceleration");
                    }
                }
                _ => assert_eq!(format!("{a:?}"), format!("{b:?}"), "{what}"),
            }
        }
        assert!(nan_columns > 0, "{what}: some column was skipped");
    }
}
