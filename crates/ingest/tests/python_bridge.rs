//! docs/python/publish_accel.py, the example phone/logger bridge: its payloads decode to the
//! grid wheelvib's own reader makes of the same file, and over Zenoh they arrive complete,
//! in order, ended by the marker the subscriber confirms. Skipped with a note when python3
//! lacks pyarrow (or eclipse-zenoh, for the second test), unless `WHEELVIB_REQUIRE_PYTHON=1`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use wheelvib_ingest::*;
use wheelvib_net::{OrderConfig, ZenohSettings, open_session};
use wheelvib_wire::{ExcitationChunk, Road, decode_excitation};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// True when python3 imports every module; otherwise says so (or fails when required).
fn python_has(modules: &[&str], test: &str) -> bool {
    let code = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    let ok = std::process::Command::new("python3")
        .args(["-c", &code])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        let required = std::env::var_os("WHEELVIB_REQUIRE_PYTHON").is_some_and(|v| v == "1");
        assert!(
            !required,
            "WHEELVIB_REQUIRE_PYTHON=1 but python3 cannot `{code}`"
        );
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED {test}: python3 cannot `{code}`, so docs/python/publish_accel.py was not run"
        );
    }
    ok
}

/// Concatenates acceleration chunks: times and channels (mass, values).
fn concat(chunks: &[ExcitationChunk]) -> (Vec<f64>, Vec<(String, Vec<f64>)>) {
    let mut t = Vec::new();
    let mut cols: Vec<(String, Vec<f64>)> = Vec::new();
    for c in chunks {
        t.extend_from_slice(&c.t_s);
        let Road::Acceleration { channels } = &c.road else {
            panic!("not an acceleration chunk: {:?}", c.road)
        };
        if cols.is_empty() {
            cols = channels
                .iter()
                .map(|c| (c.mass.clone(), Vec::new()))
                .collect();
        }
        for (to, from) in cols.iter_mut().zip(channels) {
            assert_eq!(to.0, from.mass);
            to.1.extend_from_slice(&from.acc_m_s2);
        }
    }
    (t, cols)
}

fn bridge_dump(input: Option<&Path>, dir: &Path) -> Vec<ExcitationChunk> {
    let script = repo().join("docs/python/publish_accel.py");
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(&script).arg("--dump").arg(dir);
    if let Some(i) = input {
        cmd.arg("--input").arg(i);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| decode_excitation(&std::fs::read(f).unwrap()).unwrap())
        .collect()
}

/// The bridge's grid of the bundled field record equals wheelvib's reader's (same times,
/// values within rounding: the bridge sends g, the reader scales before interpolating).
#[test]
fn bridge_payloads_decode_to_the_readers_grid() {
    if !python_has(&["pyarrow"], "bridge_payloads_decode_to_the_readers_grid") {
        return;
    }
    let file = repo().join("datasets/field_seat_pad_class_c.csv");
    let dir = tempfile::tempdir().unwrap();
    let mut chunks = bridge_dump(Some(&file), dir.path());
    let eos = chunks.pop().unwrap();
    assert!(
        eos.is_empty(),
        "the last payload is the end-of-stream marker"
    );
    assert_eq!(eos.road, chunks[0].road.empty_like());
    assert!(chunks.iter().all(|c| c.len() == 100 || c.len() == 1));
    let (t, cols) = concat(&chunks);
    let reader = open_accel(&file, &AccelReadOptions::default()).unwrap();
    let read: Vec<ExcitationChunk> = reader.map(Result::unwrap).collect();
    let (rt, rcols) = concat(&read);
    assert_eq!(t, rt, "the same grid, bit for bit");
    assert_eq!(cols.len(), 2);
    for ((m, v), (rm, rv)) in cols.iter().zip(&rcols) {
        assert_eq!(m, rm);
        for (i, (a, b)) in v.iter().zip(rv).enumerate() {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{m} row {i}: {a} vs {b}");
        }
    }
}

/// Over Zenoh on loopback: the bridge (a separate process) publishes the simulated phone's
/// grid; the live subscriber receives every sample in order, then the end of stream, and the
/// bridge exits 0 once the subscriber's confirmation token reaches it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bridge_publishes_over_zenoh_and_is_confirmed() {
    if !python_has(
        &["pyarrow", "zenoh"],
        "bridge_publishes_over_zenoh_and_is_confirmed",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let expected = bridge_dump(None, dir.path());
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let session = open_session(&ZenohSettings {
        listen: vec![endpoint.clone()],
        ..ZenohSettings::default()
    })
    .await
    .unwrap();
    let (tx, mut rx) = tokio::sync::mpsc::channel(16);
    let handle = subscribe_excitation(
        &session,
        "wheelvib/*/*/excitation",
        tx,
        OrderConfig::default(),
    )
    .await
    .unwrap();
    let script = repo().join("docs/python/publish_accel.py");
    let child = std::process::Command::new("python3")
        .arg(&script)
        .args(["--connect", &endpoint, "--trial", "phone", "--chair", "7"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut got = Vec::new();
    loop {
        match tokio::time::timeout(Duration::from_secs(120), rx.recv())
            .await
            .expect("the bridge's stream within 120 s")
            .unwrap()
        {
            IngestEvent::Chunk { id, chunk } => {
                assert_eq!(id.to_string(), "phone/7");
                got.push(chunk);
            }
            IngestEvent::End { .. } => break,
            other => panic!("unexpected {other:?}"),
        }
    }
    let out = tokio::task::spawn_blocking(move || child.wait_with_output())
        .await
        .unwrap()
        .unwrap();
    assert!(
        out.status.success(),
        "bridge: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("end of stream confirmed"));
    let (t, cols) = concat(&got);
    let (et, ecols) = concat(&expected[..expected.len() - 1]);
    assert_eq!(t, et, "every sample, in order");
    assert_eq!(cols, ecols);
    let c = handle
        .stats()
        .stream(&wheelvib_wire::StreamId::new("phone", "7").unwrap())
        .unwrap();
    assert_eq!((c.gaps, c.malformed, c.ends), (0, 0, 1));
}

/// A stream's events written from Python as the wire format documents them (schema
/// metadata `wheelvib.events` on the first chunk) are read back as written.
#[test]
fn events_metadata_written_by_pyarrow_decodes() {
    if !python_has(&["pyarrow"], "events_metadata_written_by_pyarrow_decodes") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("chunk.arrow");
    let code = format!(
        r#"
import json, pyarrow as pa
b = pa.record_batch([pa.array([0.0, 0.001]), pa.array([0.0, 0.0])], names=["t_s", "road_m"])
events = [{{"label": "curb", "start_s": 12.0, "end_s": 20.001, "tags": [["surface", "asphalt"]]}}]
b = b.replace_schema_metadata({{"wheelvib.events": json.dumps(events)}})
sink = pa.BufferOutputStream()
with pa.ipc.new_stream(sink, b.schema) as w:
    w.write_batch(b)
open(r"{}", "wb").write(sink.getvalue().to_pybytes())
"#,
        out.display()
    );
    let o = std::process::Command::new("python3")
        .args(["-c", &code])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&out).unwrap();
    let (chunk, meta) = wheelvib_wire::decode_excitation_with_metadata(&bytes).unwrap();
    assert_eq!(chunk.t_s, vec![0.0, 0.001]);
    let (_, json) = meta
        .iter()
        .find(|(k, _)| k == wheelvib_wire::EVENTS_METADATA_KEY)
        .unwrap();
    let events: Vec<wheelvib_exposure::segment::Segment> = serde_json::from_str(json).unwrap();
    assert_eq!(
        events,
        vec![
            wheelvib_exposure::segment::Segment::new("curb", 12.0, 20.001)
                .with_tag("surface", "asphalt")
        ]
    );
}
