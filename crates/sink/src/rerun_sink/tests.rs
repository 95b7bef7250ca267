#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;

use rerun::log::{Chunk, LogMsg};
use wheelvib_exposure::alarm::AlarmLevel;

use super::*;
use crate::testutil::{alarm, chunk, exposure_rows, stream_info, window};

/// Entity path → (rows, timelines) over every chunk of an encoded recording.
fn decode(reader: impl std::io::BufRead) -> BTreeMap<String, (usize, BTreeSet<String>)> {
    let mut out: BTreeMap<String, (usize, BTreeSet<String>)> = BTreeMap::new();
    for msg in re_log_encoding::DecoderApp::decode_eager(reader).unwrap() {
        if let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() {
            let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
            let e = out.entry(chunk.entity_path().to_string()).or_default();
            e.0 += chunk.num_rows();
            e.1.extend(chunk.timelines().keys().map(|t| t.to_string()));
        }
    }
    out
}

fn feed(sink: &mut RerunSink, trial: &str, chair: &str) {
    let info = stream_info(trial, chair);
    sink.begin_stream(&info).unwrap();
    // 2000 samples at 1 kHz in uneven chunks.
    let mut start = 0;
    for n in [333, 667, 1000] {
        sink.response(&info.id, &chunk(&info.schema, start, n, 1))
            .unwrap();
        start += n;
    }
    sink.window(&info.id, &window(0)).unwrap();
    sink.alarm(&info.id, &alarm(0.5, AlarmLevel::Warning))
        .unwrap();
    sink.alarm(&info.id, &alarm(1.5, AlarmLevel::Critical))
        .unwrap();
    sink.exposure(&info.id, &exposure_rows()).unwrap();
    sink.end_stream(&info.id, true).unwrap();
}

#[test]
fn rrd_file_decodes_with_the_expected_entity_tree() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.rrd");
    let opts = RerunOptions {
        decimate_to_hz: 100.0,
        side_view_hz: 25.0,
        ..RerunOptions::default()
    };
    let mut sink = RerunSink::to_file(&path, opts).unwrap();
    assert!(!path.exists(), "the .rrd appears only when complete");
    feed(&mut sink, "trialA", "c1");
    feed(&mut sink, "trialA", "c2");
    let report = sink.finish().unwrap();
    assert_eq!(report.files, vec![path.clone()]);
    assert!(path.exists());
    let leftovers: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "{leftovers:?}");

    let entities = decode(BufReader::new(File::open(&path).unwrap()));
    for chair in ["c1", "c2"] {
        let b = format!("/trialA/{chair}");
        for p in [
            format!("{b}/model"),
            format!("{b}/road"),
            format!("{b}/body/disp_m"),
            format!("{b}/body/acc_m_s2"),
            format!("{b}/body/vel_m_s"),
            format!("{b}/links/rel_m"),
            format!("{b}/strain"),
            format!("{b}/windows/peak_rel_m"),
            format!("{b}/windows/peak_strain"),
            format!("{b}/exposure/seat/aw_m_s2"),
            format!("{b}/exposure/head/vdv_m_s1_75"),
            format!("{b}/alarms"),
            format!("{b}/side_view/masses"),
            format!("{b}/side_view/links"),
        ] {
            assert!(
                entities.contains_key(&p),
                "missing {p}; have {:?}",
                entities.keys().collect::<Vec<_>>()
            );
        }
        // 2000 samples at 1 kHz decimated to 100 Hz: every 10th sample, plus the static styling row.
        let (rows, timelines) = &entities[&format!("{b}/body/disp_m")];
        assert_eq!(*rows, 200 + 1);
        assert!(timelines.contains(TIMELINE));
        // Side view at 25 Hz: every 40th sample.
        let (rows, _) = &entities[&format!("{b}/side_view/links")];
        assert_eq!(*rows, 50);
        let (rows, _) = &entities[&format!("{b}/alarms")];
        assert_eq!(*rows, 2);
    }
    // Reproducible: no wall-clock timeline anywhere.
    for (p, (_, timelines)) in &entities {
        assert!(
            timelines.iter().all(|t| t == TIMELINE),
            "{p}: {timelines:?}"
        );
    }
}

/// Stream `t/0` fed in memory with decimation off and no side view, finished.
fn full_rate_memory_recording() -> RerunSink {
    let opts = RerunOptions {
        decimate_to_hz: 0.0,
        side_view: false,
        ..RerunOptions::default()
    };
    let mut sink = RerunSink::memory(opts).unwrap();
    feed(&mut sink, "t", "0");
    sink.finish().unwrap();
    sink
}

#[test]
fn memory_recording_decodes_and_full_rate_when_decimation_is_off() {
    let sink = full_rate_memory_recording();
    let entities = decode(sink.rrd_bytes().unwrap());
    assert_eq!(entities["/t/0/strain"].0, 2000 + 1);
    assert!(!entities.contains_key("/t/0/side_view/links"));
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
}

#[test]
fn grouped_series_carry_every_mass_in_model_order() {
    let sink = full_rate_memory_recording();
    let info = stream_info("t", "0");
    let schema = info.schema.clone();
    let expected = chunk(&schema, 0, 2000, 1);
    let component = Scalars::descriptor_scalars().component;
    let mut rows = 0;
    let bytes = sink.rrd_bytes().unwrap();
    for msg in re_log_encoding::DecoderApp::decode_eager(bytes).unwrap() {
        let LogMsg::ArrowMsg(_, arrow) = msg.unwrap() else {
            continue;
        };
        let c = Chunk::from_arrow_msg(&arrow).unwrap();
        if c.entity_path().to_string() != "/t/0/body/disp_m" || c.is_static() {
            continue;
        }
        let times = c.timelines()[&TIMELINE.into()].times_raw().to_vec();
        for (values, t_ns) in c.iter_slices::<f64>(component).zip(times) {
            // 1 kHz samples on the t_s timeline (ns): row index from the time.
            let r = (t_ns as f64 / 1e6).round() as usize;
            assert_eq!(values.len(), schema.n_masses());
            for (i, v) in values.iter().enumerate() {
                assert_eq!(
                    v.to_bits(),
                    expected.column(schema.col_disp(i))[r].to_bits()
                );
            }
            rows += 1;
        }
    }
    assert_eq!(rows, 2000);
}
