#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::sync::Arc;

use rerun::external::re_log_types::{LogMsg, StoreKind};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, ViewBlueprint, ViewportBlueprint,
};
use rerun::log::Chunk;
use rerun::{Scalars, SeriesLines, SeriesPoints};
use wheelvib_exposure::alarm::AlarmLevel;

use super::stream::stride;
use super::*;
use crate::testutil::{alarm, chunk, exposure_rows, stream_info, window};

/// What a decoded recording holds.
#[derive(Default)]
struct Decoded {
    /// Data entity path → (rows, timelines), over every chunk of the recording store.
    entities: BTreeMap<String, (usize, BTreeSet<String>)>,
    /// Data chunks of the recording store.
    chunks: Vec<Chunk>,
    /// Blueprint store id → its chunks, in arrival order.
    blueprints: BTreeMap<String, Vec<Chunk>>,
    /// Blueprint activation commands: (store id, make_active, make_default).
    activations: Vec<(String, bool, bool)>,
}

impl Decoded {
    /// The chunks of the blueprint activated last.
    fn active_blueprint(&self) -> &[Chunk] {
        let (id, active, default) = self.activations.last().expect("an activation command");
        assert!(*active && *default, "made active and default");
        &self.blueprints[id]
    }
}

fn decode(reader: impl std::io::BufRead) -> Decoded {
    let mut out = Decoded::default();
    for msg in re_log_encoding::DecoderApp::decode_eager(reader).unwrap() {
        match msg.unwrap() {
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
                if store.kind() == StoreKind::Blueprint {
                    out.blueprints
                        .entry(format!("{store:?}"))
                        .or_default()
                        .push(chunk);
                } else {
                    let e = out
                        .entities
                        .entry(chunk.entity_path().to_string())
                        .or_default();
                    e.0 += chunk.num_rows();
                    e.1.extend(chunk.timelines().keys().map(|t| t.to_string()));
                    out.chunks.push(chunk);
                }
            }
            LogMsg::BlueprintActivationCommand(cmd) => out.activations.push((
                format!("{:?}", cmd.blueprint_id),
                cmd.make_active,
                cmd.make_default,
            )),
            LogMsg::SetStoreInfo(_) => {}
        }
    }
    out
}

/// Every string of `component` in `chunks`.
fn strings(chunks: &[Chunk], component: rerun::ComponentIdentifier) -> Vec<String> {
    chunks
        .iter()
        .flat_map(|c| {
            c.iter_slices::<String>(component)
                .flat_map(|s| s.into_iter().map(|x| x.to_string()))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Row-major values of `path`'s time rows (static rows skipped), with their times (s).
fn scalar_rows(d: &Decoded, path: &str) -> Vec<(f64, Vec<f64>)> {
    let component = Scalars::descriptor_scalars().component;
    let mut rows = Vec::new();
    for c in d
        .chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == path)
    {
        if c.is_static() {
            continue;
        }
        let times = c.timelines()[&TIMELINE.into()].times_raw().to_vec();
        for (values, t_ns) in c.iter_slices::<f64>(component).zip(times) {
            rows.push((t_ns as f64 * 1e-9, values.to_vec()));
        }
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows
}

/// Series names (static `SeriesLines` / `SeriesPoints`) of `path`.
fn series_names(d: &Decoded, path: &str) -> Vec<String> {
    let chunks: Vec<Chunk> = d
        .chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == path && c.is_static())
        .cloned()
        .collect();
    let mut names = strings(&chunks, SeriesLines::descriptor_names().component);
    names.extend(strings(&chunks, SeriesPoints::descriptor_names().component));
    names
}

fn feed(sink: &mut RerunSink, trial: &str, chair: &str) {
    let info = stream_info(trial, chair);
    sink.begin_stream(&info).unwrap();
    // 2000 samples at 1 kHz in uneven chunks, a window after each.
    let mut start = 0;
    for (k, n) in [333, 667, 1000].into_iter().enumerate() {
        sink.response(&info.id, &chunk(&info.schema, start, n, 1))
            .unwrap();
        start += n;
        let mut w = window(k as u64);
        w.t_end_s = (start - 1) as f64 * 0.001;
        sink.window(&info.id, &w).unwrap();
        let mut rows: Vec<RunningExposure> = exposure_rows()
            .into_iter()
            .map(|row| RunningExposure {
                t_s: w.t_end_s,
                running_rms_m_s2: 0.1 * (k + 1) as f64,
                projected_a8_m_s2: 0.2 * (k + 1) as f64,
                row,
            })
            .collect();
        rows[0].row.vdv_m_s1_75 = k as f64;
        sink.running_exposure(&info.id, &rows).unwrap();
        sink.spectrum(&info.id, &spectrum_rows(Some(k as u64), w.t_end_s))
            .unwrap();
    }
    sink.alarm(&info.id, &alarm(0.5, AlarmLevel::Warning))
        .unwrap();
    sink.alarm(&info.id, &alarm(1.5, AlarmLevel::Critical))
        .unwrap();
    sink.exposure(&info.id, &exposure_rows()).unwrap();
    sink.spectrum(&info.id, &spectrum_rows(None, 1.999))
        .unwrap();
    sink.end_stream(&info.id, true).unwrap();
}

/// The seat's spectrum over three bands, as the stage writes it.
fn spectrum_rows(window: Option<u64>, t_end_s: f64) -> Vec<wheelvib_exposure::SpectrumRow> {
    [(1.0, 0.2), (1.25, 0.3), (1.6, 0.1)]
        .into_iter()
        .map(|(f, rms_m_s2)| wheelvib_exposure::SpectrumRow {
            location: "seat".into(),
            source: wheelvib_exposure::ExposureSource::Model,
            window,
            t_start_s: 0.0,
            t_end_s,
            band_hz: f,
            centre_hz: f,
            rms_m_s2,
        })
        .collect()
}

fn file_recording(chairs: &[&str], opts: RerunOptions) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rrd");
    let mut sink = RerunSink::to_file(&path, opts).unwrap();
    assert!(!path.exists(), "the .rrd appears only when complete");
    for c in chairs {
        feed(&mut sink, "trialA", c);
    }
    let report = sink.finish().unwrap();
    assert_eq!(report.files, vec![path.clone()]);
    (dir, path)
}

#[test]
fn rrd_file_decodes_with_the_expected_entity_tree() {
    let opts = RerunOptions {
        decimate_to_hz: 100.0,
        side_view_hz: 25.0,
        ..RerunOptions::default()
    };
    let (dir, path) = file_recording(&["c1", "c2"], opts);
    let leftovers: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");

    let d = decode(BufReader::new(File::open(&path).unwrap()));
    for chair in ["c1", "c2"] {
        let b = format!("/trialA/{chair}");
        for p in [
            "model",
            "road",
            "body/disp_m/occupant",
            "body/disp_m/trunk",
            "body/disp_m/chair",
            "body/vel_m_s/occupant",
            "body/acc_m_s2/occupant",
            "body/acc_m_s2/chair",
            "links/rel_m/body",
            "links/rel_m/chair",
            "strain",
            "levels/strain",
            "levels/vdv_m_s1_75",
            "levels/a8_m_s2",
            "windows/peak_rel_m",
            "windows/peak_strain",
            "exposure/running_rms_m_s2",
            "exposure/vdv_m_s1_75",
            "exposure/a8_projected_m_s2",
            "exposure/crest_factor",
            "alarms",
            "side_view/masses",
            "side_view/links",
            "side_view/road",
            "side_view/labels",
            "side_view/legend",
        ] {
            let p = format!("{b}/{p}");
            assert!(
                d.entities.contains_key(&p),
                "missing {p}; have {:?}",
                d.entities.keys().collect::<Vec<_>>()
            );
        }
        // 2000 samples at 1 kHz decimated to 100 Hz: every 10th sample, plus the static style.
        let (rows, timelines) = &d.entities[&format!("{b}/body/disp_m/occupant")];
        assert_eq!(*rows, 200 + 1);
        assert!(timelines.contains(TIMELINE));
        assert_eq!(
            series_names(&d, &format!("{b}/body/acc_m_s2/occupant")),
            ["head", "torso", "pelvis", "seat"]
        );
        assert_eq!(
            series_names(&d, &format!("{b}/body/acc_m_s2/chair")),
            ["frame (suspension)", "front tire", "rear tire"]
        );
        // The strain keeps one sample per 10 too (the largest |strain| of each block).
        assert_eq!(scalar_rows(&d, &format!("{b}/strain")).len(), 200);
        // Side view at 25 Hz: every 40th sample, plus the static style.
        assert_eq!(d.entities[&format!("{b}/side_view/links")].0, 50 + 1);
        assert_eq!(d.entities[&format!("{b}/alarms")].0, 2);
        // The running exposure: one row per window (3), a series per location.
        for q in dashboard::EXPOSURE {
            let rows = scalar_rows(&d, &format!("{b}/exposure/{q}"));
            assert_eq!(rows.len(), 3, "{q}");
            assert!(rows.iter().all(|(_, v)| v.len() == 2), "{q}: seat, head");
        }
        let vdv = scalar_rows(&d, &format!("{b}/exposure/vdv_m_s1_75"));
        assert_eq!(
            vdv.iter().map(|(_, v)| v[0]).collect::<Vec<_>>(),
            [0.0, 1.0, 2.0]
        );
        assert_eq!(
            vdv.iter()
                .map(|(t, _)| (t * 1e3).round())
                .collect::<Vec<_>>(),
            [332.0, 999.0, 1999.0],
            "at each window's end"
        );
        assert_eq!(
            series_names(&d, &format!("{b}/exposure/vdv_m_s1_75")),
            ["seat", "head"]
        );
    }
    // Reproducible: no wall-clock timeline anywhere.
    for (p, (_, timelines)) in &d.entities {
        assert!(
            timelines.iter().all(|t| t == TIMELINE),
            "{p}: {timelines:?}"
        );
    }
}

#[test]
fn the_blueprint_names_every_view_of_every_chair_and_is_activated() {
    let (_dir, path) = file_recording(&["c1", "c2"], RerunOptions::default());
    let d = decode(BufReader::new(File::open(&path).unwrap()));
    assert!(!d.blueprints.is_empty(), "a blueprint store");
    // The first layout (one chair) went out before its data; the last one has both chairs.
    let bp = d.active_blueprint();
    let views = strings(bp, ViewBlueprint::descriptor_display_name().component);
    let containers = strings(bp, ContainerBlueprint::descriptor_display_name().component);
    for chair in ["c1", "c2"] {
        assert!(
            containers.contains(&format!("trialA/{chair}")),
            "a tab per chair: {containers:?}"
        );
    }
    assert!(containers.iter().any(|c| c.starts_with("Every chair (2)")));
    assert_eq!(containers.iter().filter(|c| *c == "overview").count(), 2);
    assert_eq!(containers.iter().filter(|c| *c == "specialist").count(), 2);
    let overview = [
        "Side view: motion vs road ×10 (max 0.15 m), links by load",
        "Abdomen–pelvis strain (1 = 100 %) · warning ±0.1, critical ±0.42",
        "Occupant: head, torso, pelvis, seat · absolute acceleration (m/s²)",
        "Chair: frame, front and rear tire · absolute acceleration (m/s²)",
        "Body links · relative displacement",
        "Running r.m.s. a_w",
        "Running VDV (m/s^1.75) · EU action 9.1, limit 21",
        "Projected A(8) over 8 h (m/s²) · EU action 0.5, limit 1.15",
        "Alarm log",
        "Model and source",
        "Every mass · velocity (m/s)",
        "Every link · relative displacement (m)",
        "Vector sum a_v so far",
        "ISO 2631-5 spinal dose Dz so far (m/s²) · seat · lines: Dz at which 8 h a day reaches Sd 0.5 / 0.8 MPa",
        "1/3-octave band r.m.s. of the window at the cursor",
        "1/3-octave band r.m.s. of the whole record",
    ];
    for title in overview {
        let n = views.iter().filter(|v| v.starts_with(title)).count();
        assert_eq!(n, 2, "{title:?} once per chair; views: {views:#?}");
    }
    // Automatic views and layout are off.
    let auto_views: Vec<bool> = bp
        .iter()
        .flat_map(|c| {
            c.iter_slices::<bool>(ViewportBlueprint::descriptor_auto_views().component)
                .flat_map(|b| b.iter().collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect();
    assert_eq!(auto_views, [false]);
    // Every view's contents name only paths of the recording.
    let queries = strings(
        bp,
        rerun::external::re_sdk_types::blueprint::archetypes::ViewContents::descriptor_query()
            .component,
    );
    for q in &queries {
        let exact = q.trim_end_matches("/**");
        assert!(
            d.entities
                .keys()
                .any(|e| e == exact || e.starts_with(&format!("{exact}/"))),
            "view contents {q:?} match nothing"
        );
    }
}

#[test]
fn the_levels_are_the_alarm_settings() {
    let alarms = AlarmConfig {
        strain_warning: 0.07,
        strain_critical: 0.33,
        vdv_action_m_s1_75: 8.5,
        vdv_limit_m_s1_75: 17.0,
        ..AlarmConfig::default()
    };
    let opts = RerunOptions {
        alarms,
        ..RerunOptions::default()
    };
    let (_dir, path) = file_recording(&["c1"], opts);
    let d = decode(BufReader::new(File::open(&path).unwrap()));
    let strain = scalar_rows(&d, "/trialA/c1/levels/strain");
    // At the first sample and at each window's end.
    assert_eq!(strain.len(), 4);
    assert!(strain.iter().all(|(_, v)| v == &[0.07, 0.33, -0.07, -0.33]));
    let vdv = scalar_rows(&d, "/trialA/c1/levels/vdv_m_s1_75");
    assert!(vdv.iter().all(|(_, v)| v == &[8.5, 17.0]));
    let views = strings(
        d.active_blueprint(),
        ViewBlueprint::descriptor_display_name().component,
    );
    assert!(
        views
            .iter()
            .any(|v| v.contains("warning ±0.07, critical ±0.33")),
        "{views:?}"
    );
}

#[test]
fn strain_decimation_keeps_the_peak_of_each_block() {
    let opts = RerunOptions {
        decimate_to_hz: 100.0,
        side_view: false,
        ..RerunOptions::default()
    };
    let mut sink = RerunSink::memory(opts).unwrap();
    let info = stream_info("t", "0");
    sink.begin_stream(&info).unwrap();
    let mut c = chunk(&info.schema, 0, 1000, 1);
    let col = info.schema.col_strain();
    c.columns[col].iter_mut().for_each(|v| *v = 0.01);
    // A one-sample spike between decimated samples (10, 20, ...): kept with its time.
    c.columns[col][15] = -0.3;
    sink.response(&info.id, &c).unwrap();
    sink.end_stream(&info.id, true).unwrap();
    sink.finish().unwrap();
    let d = decode(sink.rrd_bytes().unwrap());
    let rows = scalar_rows(&d, "/t/0/strain");
    assert_eq!(rows.len(), 100);
    let spike: Vec<_> = rows.iter().filter(|(_, v)| v[0] == -0.3).collect();
    assert_eq!(spike.len(), 1);
    assert!((spike[0].0 - 0.015).abs() < 1e-9);
    // Every other decimated disp row is on the 10-sample grid.
    let disp = scalar_rows(&d, "/t/0/body/disp_m/occupant");
    assert!(
        disp.iter()
            .all(|(t, _)| ((t * 1e3).round() as i64) % 10 == 0)
    );
}

/// A schema with measured channels appended after the strain, and a mass the recording
/// does not solve.
fn measured_info() -> StreamInfo {
    let mut schema = (*crate::testutil::schema()).clone();
    schema.columns.push("measured_seat_acc_m_s2".into());
    schema.columns.push("measured_front_tire_acc_m_s2".into());
    let mut info = stream_info("field", "7");
    info.schema = Arc::new(schema);
    info
}

#[test]
fn measured_channels_share_their_prediction_plot_and_all_nan_series_are_left_out() {
    let opts = RerunOptions {
        decimate_to_hz: 0.0,
        side_view: true,
        ..RerunOptions::default()
    };
    let mut sink = RerunSink::memory(opts).unwrap();
    let info = measured_info();
    sink.begin_stream(&info).unwrap();
    let mut c = chunk(&info.schema, 0, 500, 2);
    let s = &info.schema;
    let n = s.columns.len();
    c.columns[n - 2] = (0..500).map(|i| 0.5 + i as f64).collect();
    c.columns[n - 1] = (0..500).map(|i| -(i as f64)).collect();
    // head is not solved: its displacement, velocity and acceleration are NaN.
    let head = s.mass_index("head").unwrap();
    for col in [s.col_disp(head), s.col_vel(head), s.col_acc(head)] {
        c.columns[col].iter_mut().for_each(|v| *v = f64::NAN);
    }
    sink.response(&info.id, &c).unwrap();
    sink.end_stream(&info.id, true).unwrap();
    sink.finish().unwrap();
    let d = decode(sink.rrd_bytes().unwrap());

    let occ = "/field/7/body/acc_m_s2/occupant";
    assert_eq!(
        series_names(&d, occ),
        ["torso", "pelvis", "seat"],
        "no NaN head"
    );
    assert_eq!(
        series_names(&d, &format!("{occ}/measured")),
        ["seat measured"]
    );
    let measured = scalar_rows(&d, &format!("{occ}/measured"));
    assert_eq!(measured.len(), 500);
    assert_eq!(measured[3].1, [3.5]);
    assert_eq!(
        series_names(&d, "/field/7/body/acc_m_s2/chair/measured"),
        ["front tire measured"]
    );
    // Same colour as the prediction, drawn as points (the prediction as a line).
    let color_of = |path: &str, points: bool| -> Vec<u32> {
        let component = if points {
            SeriesPoints::descriptor_colors().component
        } else {
            SeriesLines::descriptor_colors().component
        };
        d.chunks
            .iter()
            .filter(|c| c.entity_path().to_string() == path && c.is_static())
            .flat_map(|c| {
                c.iter_slices::<u32>(component)
                    .flat_map(|s| s.to_vec())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let line = color_of(occ, false);
    let points = color_of(&format!("{occ}/measured"), true);
    assert_eq!(points.len(), 1);
    assert_eq!(points[0], line[2], "seat: same colour");
    assert!(
        color_of(&format!("{occ}/measured"), false).is_empty(),
        "not a line"
    );
    // The displacement plots leave the NaN head out too.
    assert_eq!(
        series_names(&d, "/field/7/body/disp_m/occupant"),
        ["torso", "pelvis", "seat"]
    );
}

#[test]
fn a_driven_streams_chair_view_shows_the_drive_and_measured_channels_per_window() {
    let title = |drive: Option<&str>| {
        let mut sink = RerunSink::memory(RerunOptions::default()).unwrap();
        let mut info = measured_info();
        if let Some(d) = drive {
            info.metadata.push(("wheelvib.drive".into(), d.into()));
        }
        sink.begin_stream(&info).unwrap();
        sink.end_stream(&info.id, true).unwrap();
        sink.finish().unwrap();
        let d = decode(sink.rrd_bytes().unwrap());
        strings(
            d.active_blueprint(),
            ViewBlueprint::descriptor_display_name().component,
        )
        .into_iter()
        .find(|v| v.starts_with("Chair:") || v.starts_with("Per window:"))
        .unwrap()
    };
    assert!(
        title(Some("seat"))
            .starts_with("Per window: r.m.s. (thin) and peak |a| of the seat (the drive)"),
        "{}",
        title(Some("seat"))
    );
    for road in [None, Some("road")] {
        assert_eq!(
            title(road),
            "Chair: frame, front and rear tire · absolute acceleration (m/s²)"
        );
    }
}

/// A seat-driven stream with a measured pelvis, GPS and segments: the per-window
/// comparison, the segment bands and bars, and the route on a map view.
#[test]
fn segments_measured_channels_and_a_route_get_their_views() {
    let schema = (*crate::testutil::schema())
        .clone()
        .with_measured(vec!["pelvis".into()])
        .with_gps(vec!["lat_deg".into(), "lon_deg".into()]);
    let schema = Arc::new(schema);
    let mut info = stream_info("t", "0");
    info.schema = schema.clone();
    info.metadata.push(("wheelvib.drive".into(), "seat".into()));
    info.metadata
        .push((crate::SEGMENTS_KEY.into(), "surface".into()));
    let mut sink = RerunSink::memory(RerunOptions::default()).unwrap();
    sink.begin_stream(&info).unwrap();
    let (lat, lon) = (schema.col_gps(0), schema.col_gps(1));
    for k in 0..3u64 {
        let mut c = chunk(&schema, k as usize * 1000, 1000, k);
        c.columns[lat] = vec![47.0 + 1e-4 * k as f64; 1000];
        c.columns[lon] = vec![8.5 + 1e-4 * k as f64; 1000];
        sink.response(&info.id, &c).unwrap();
        let mut w = window(k);
        w.t_end_s = (k as f64 + 1.0) - 0.001;
        w.measured = vec![wheelvib_solver::response::MeasuredWindow {
            measured_rms_m_s2: 0.3,
            model_rms_m_s2: 0.32,
            rms_error: 0.1,
        }];
        sink.window(&info.id, &w).unwrap();
        let rows: Vec<RunningExposure> = exposure_rows()
            .into_iter()
            .map(|row| RunningExposure {
                t_s: w.t_end_s,
                running_rms_m_s2: 0.1 * (k + 1) as f64,
                projected_a8_m_s2: 0.2,
                row,
            })
            .collect();
        sink.running_exposure(&info.id, &rows).unwrap();
    }
    sink.alarm(&info.id, &alarm(1.5, AlarmLevel::Warning))
        .unwrap();
    let seg = |label: &str, a: f64, b: f64| wheelvib_exposure::segment::SegmentRow {
        label: label.into(),
        start_s: a,
        end_s: b,
        duration_s: b - a,
        location: "seat".into(),
        tags: vec![("surface".into(), "grass".into())],
        sample_count: ((b - a) * 1000.0) as u64,
        aw_m_s2: 0.5,
        mtvv_m_s2: 0.8,
        vdv_m_s1_75: 1.0,
        crest_factor: 3.0,
        peak_m_s2: 1.5,
        energy_m2_s3: 0.25 * (b - a),
        peak_strain: Some(0.01),
        cut_at_end: false,
        spinal: None,
    };
    sink.segments(&info.id, &[seg("ride", 0.0, 1.5), seg("rest", 1.5, 3.0)])
        .unwrap();
    sink.end_stream(&info.id, true).unwrap();
    sink.finish().unwrap();
    let d = decode(sink.rrd_bytes().unwrap());
    for e in [
        "/t/0/windows/rms_m_s2/pelvis",
        "/t/0/windows/peak_m_s2/pelvis",
        "/t/0/windows/rms_m_s2/seat",
        "/t/0/segments/spans/ride/1",
        "/t/0/segments/spans/rest/1",
        "/t/0/segments/aw_m_s2/rest",
        "/t/0/segments/vdv_m_s1_75/ride",
        "/t/0/route/position",
        "/t/0/route/path",
        "/t/0/route/alarms",
    ] {
        assert!(
            d.entities.contains_key(e),
            "{e} missing: {:?}",
            d.entities.keys().collect::<Vec<_>>()
        );
    }
    let bp = d.active_blueprint();
    let views = strings(bp, ViewBlueprint::descriptor_display_name().component);
    assert!(
        views
            .iter()
            .any(|v| v.starts_with("Segments on the time axis")),
        "{views:?}"
    );
    assert!(
        views.iter().any(|v| v.starts_with("a_w per segment label")),
        "{views:?}"
    );
    assert!(views.iter().any(|v| v.starts_with("Route")), "{views:?}");
    let classes = strings(bp, ViewBlueprint::descriptor_class_identifier().component);
    assert!(classes.iter().any(|c| c == "Map"), "{classes:?}");
}

#[test]
fn memory_recording_is_full_rate_when_decimation_is_off() {
    let opts = RerunOptions {
        decimate_to_hz: 0.0,
        side_view: false,
        ..RerunOptions::default()
    };
    let mut sink = RerunSink::memory(opts).unwrap();
    feed(&mut sink, "t", "0");
    sink.finish().unwrap();
    let d = decode(sink.rrd_bytes().unwrap());
    assert_eq!(scalar_rows(&d, "/t/0/strain").len(), 2000);
    assert!(!d.entities.contains_key("/t/0/side_view/links"));
}

#[test]
fn unwritable_rrd_folder_is_an_error_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    fs::write(&blocker, b"x").unwrap();
    let path = blocker.join("run.rrd");
    let err = RerunSink::to_file(&path, RerunOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains(&blocker.display().to_string()), "{err}");
}

#[test]
fn link_names_split_into_masses_and_road() {
    let masses: Vec<String> = crate::testutil::MASSES
        .iter()
        .map(|s| s.to_string())
        .collect();
    use side_view::split_link;
    assert_eq!(
        split_link("suspension_front_tire", &masses),
        (Some(8), Some(9))
    );
    assert_eq!(split_link("front_tire_road", &masses), (Some(9), None));
    assert_eq!(split_link("head_back", &masses), (Some(0), Some(1)));
    assert_eq!(split_link("nonsense", &masses), (None, None));
    assert_eq!(stride(0.001, 100.0), 10);
    assert_eq!(stride(0.001, 0.0), 1);
    assert_eq!(stride(0.01, 1000.0), 1);
    assert_eq!(dashboard::link_group("pelvis_seat"), "body");
    assert_eq!(dashboard::link_group("seat_suspension"), "chair");
    assert_eq!(dashboard::link_group("rear_tire_road"), "chair");
}

#[test]
fn grouped_series_carry_every_mass_in_model_order() {
    let opts = RerunOptions {
        decimate_to_hz: 0.0,
        side_view: false,
        ..RerunOptions::default()
    };
    let mut sink = RerunSink::memory(opts).unwrap();
    feed(&mut sink, "t", "0");
    sink.finish().unwrap();
    let d = decode(sink.rrd_bytes().unwrap());
    let info = stream_info("t", "0");
    let schema = info.schema.clone();
    let expected = chunk(&schema, 0, 2000, 1);
    for group in ["occupant", "trunk", "chair"] {
        let members: Vec<usize> = (0..schema.n_masses())
            .filter(|&i| dashboard::mass_group(&schema.mass_names[i]) == group)
            .collect();
        let rows = scalar_rows(&d, &format!("/t/0/body/disp_m/{group}"));
        assert_eq!(rows.len(), 2000);
        for (t, values) in rows {
            // 1 kHz samples on the t_s timeline: row index from the time.
            let r = (t * 1e3).round() as usize;
            assert_eq!(values.len(), members.len());
            for (v, &i) in values.iter().zip(&members) {
                assert_eq!(
                    v.to_bits(),
                    expected.column(schema.col_disp(i))[r].to_bits()
                );
            }
        }
    }
}

/// The seat's Dz level lines are the Dz at which the day reaches Sd 0.5 and 0.8 MPa (the
/// occupant's mz from the row's Sd / Dzd), moving with the duration; a triaxial location's
/// Directive basis axis goes into the alarm log when first known and when it changes, and
/// not while it stays.
#[test]
fn dz_levels_follow_the_duration_and_basis_changes_are_logged() {
    use wheelvib_exposure::shock::{SD_GUIDANCE_MPA, dz_for_daily_sd_m_s2};
    use wheelvib_exposure::{Axis, SpinalRow};
    let opts = RerunOptions {
        side_view: false,
        ..RerunOptions::default()
    };
    let daily_s = opts.alarms.daily_exposure_s;
    let mut sink = RerunSink::memory(opts).unwrap();
    let info = stream_info("t", "0");
    sink.begin_stream(&info).unwrap();
    let female_mz = 0.025;
    let mut want = Vec::new();
    for (k, axis) in [Axis::Z, Axis::Z, Axis::X, Axis::X].into_iter().enumerate() {
        let t_s = (k + 1) as f64;
        let mut rows = exposure_rows();
        rows[0].duration_s = t_s;
        rows[0].aw_x_m_s2 = Some(0.3);
        rows[0].a8_basis_axis = axis;
        rows[0].spinal = Some(SpinalRow {
            dz_m_s2: 5.0,
            dzd_m_s2: 10.0,
            sd_mpa: Some(10.0 * female_mz),
            r_factor: Some(0.4),
            p_injury: None,
            applies: true,
        });
        want.push(SD_GUIDANCE_MPA.map(|sd| dz_for_daily_sd_m_s2(sd, female_mz, daily_s, t_s)));
        let rows: Vec<RunningExposure> = rows
            .into_iter()
            .map(|row| RunningExposure {
                t_s,
                running_rms_m_s2: 0.1,
                projected_a8_m_s2: 0.2,
                row,
            })
            .collect();
        sink.running_exposure(&info.id, &rows).unwrap();
    }
    sink.end_stream(&info.id, true).unwrap();
    sink.finish().unwrap();
    let d = decode(sink.rrd_bytes().unwrap());
    let levels = scalar_rows(&d, "/t/0/levels/dz_m_s2");
    assert_eq!(levels.len(), 4);
    for ((t, got), w) in levels.iter().zip(&want) {
        assert_eq!(got.as_slice(), w.as_slice(), "at {t} s");
    }
    assert!(want[3][0] > want[0][0], "the level rises with the duration");
    assert!(want[0][1] > want[0][0]);
    let alarms: Vec<Chunk> = d
        .chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == "/t/0/alarms")
        .cloned()
        .collect();
    let texts = strings(&alarms, rerun::TextLog::descriptor_text().component);
    let basis: Vec<&String> = texts.iter().filter(|t| t.contains("A(8) basis")).collect();
    assert_eq!(basis.len(), 2, "{texts:?}");
    assert!(
        basis[0].contains("seat: the A(8) basis is the z axis"),
        "{}",
        basis[0]
    );
    assert!(basis[1].contains("now the x axis (was z)"), "{}", basis[1]);
    // The head row is vertical only: no basis line.
    assert!(!texts.iter().any(|t| t.contains("head: the A(8)")));
}

/// The f64 bars of every time row of `component` at `path`, with their times (s).
fn bar_rows(
    d: &Decoded,
    path: &str,
    component: rerun::ComponentIdentifier,
) -> Vec<(f64, Vec<f64>)> {
    use rerun::external::re_sdk_types::datatypes::TensorBuffer;
    let mut rows = Vec::new();
    for c in d
        .chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == path && !c.is_static())
    {
        if c.components().get_array(component).is_none() {
            continue;
        }
        let times = c.timelines()[&TIMELINE.into()].times_raw().to_vec();
        for (tensors, t_ns) in c
            .iter_component::<rerun::components::TensorData>(component)
            .zip(times)
        {
            for t in tensors.iter() {
                let TensorBuffer::F64(v) = &t.0.buffer else {
                    panic!("{path}: not f64 bars");
                };
                rows.push((t_ns as f64 * 1e-9, v.to_vec()));
            }
        }
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows
}

/// Each window's spectrum is a bar chart at the window's end, and the record's one at the
/// record's end: band r.m.s. as bars at log10(centre), a width per bar; sent in batches, as
/// the series are, and every chart arrives whole.
#[test]
fn spectra_are_bar_charts_at_their_windows_ends() {
    let (_dir, path) = file_recording(&["c1"], RerunOptions::default());
    let d = decode(BufReader::new(File::open(&path).unwrap()));
    let values = rerun::BarChart::descriptor_values().component;
    let abscissa = rerun::BarChart::descriptor_abscissa().component;
    let widths = rerun::BarChart::descriptor_widths().component;
    let bars = [0.2, 0.3, 0.1];
    let x: Vec<f64> = [1.0f64, 1.25, 1.6].iter().map(|f| f.log10()).collect();
    let window = "/trialA/c1/spectra/window/seat";
    let got = bar_rows(&d, window, values);
    let ends = [0.332, 0.999, 1.999];
    assert_eq!(got.len(), 3, "{got:?}");
    for ((t, v), end) in got.iter().zip(ends) {
        assert!((t - end).abs() < 1e-9, "{t} vs {end}");
        assert_eq!(v, &bars);
    }
    for (_, a) in bar_rows(&d, window, abscissa) {
        assert_eq!(a, x);
    }
    let record = bar_rows(&d, "/trialA/c1/spectra/record/seat", values);
    assert_eq!(record.len(), 1);
    assert!((record[0].0 - 1.999).abs() < 1e-9);
    assert_eq!(record[0].1, bars);
    // Three widths on every time row of the window's chart.
    let mut width_rows = 0;
    for c in d
        .chunks
        .iter()
        .filter(|c| c.entity_path().to_string() == window)
    {
        for w in c.iter_slices::<f32>(widths) {
            assert_eq!(w.len(), 3);
            width_rows += 1;
        }
    }
    assert_eq!(width_rows, 3);
}
