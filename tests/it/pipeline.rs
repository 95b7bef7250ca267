//! Replay-based tests of the whole pipeline: recorded datasets over Zenoh (loopback,
//! multicast scouting off, free ports) through the real binary into the real sinks,
//! compared with `simulate` of the same file, bit for bit.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::common::*;
use zenoh::Wait;

const DATASET: &str = "sine_2hz_5mm.csv";

fn write_pipeline(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

fn wait_ok(mut child: Child, what: &str) {
    let st = child.wait().expect("wait");
    assert!(st.success(), "{what} exited with {st}");
}

fn signal(child: &Child, sig: &str) {
    let st = std::process::Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

fn zenoh_session(connect: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{connect}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zenoh::open(c).wait().unwrap()
}

/// All samples of a recording as (t_s, front_m, rear_m).
fn load_front_rear(path: &Path) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut t, mut f, mut r) = (vec![], vec![], vec![]);
    for c in wheelvib_ingest::open(path).unwrap() {
        let c = c.unwrap();
        t.extend_from_slice(&c.t_s);
        match c.road {
            wheelvib_wire::Road::FrontRear { front_m, rear_m } => {
                f.extend(front_m);
                r.extend(rear_m);
            }
            wheelvib_wire::Road::RoadSpeed { .. } | wheelvib_wire::Road::Acceleration { .. } => {
                panic!("test dataset must have front_m/rear_m")
            }
        }
    }
    (t, f, r)
}

fn chunk(t: &[f64], f: &[f64], r: &[f64]) -> Vec<u8> {
    wheelvib_wire::encode_excitation(&wheelvib_wire::ExcitationChunk {
        gps: None,
        t_s: t.to_vec(),
        road: wheelvib_wire::Road::FrontRear {
            front_m: f.to_vec(),
            rear_m: r.to_vec(),
        },
    })
    .unwrap()
}

/// Starts `wheelvib run` on a live pipeline file with `body`, listening on `ep`, and waits
/// until it has subscribed.
fn start_live(dir: &Path, ep: &str, body: &str) -> (Child, mpsc::Receiver<String>) {
    let pipe = write_pipeline(dir, "live.toml", body);
    let (child, err) = spawn(&["run", pipe.to_str().unwrap(), "--listen", ep], dir);
    wait_line(&err, "ready");
    (child, err)
}

/// A lossless publisher on `key` that has seen its subscriber.
fn publisher(session: &zenoh::Session, key: String) -> zenoh::pubsub::Publisher<'static> {
    let p = session
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .unwrap();
    wait_matching(&p, None);
    p
}

#[test]
fn replayed_run_equals_simulate_bit_for_bit_whatever_the_window() {
    let dir = tmp();
    let input = dataset(DATASET);
    let sim = dir.path().join("sim");
    simulate_stream(&input, &sim, "demo", "0", &[]);
    let pipe = write_pipeline(
        dir.path(),
        "p.toml",
        &format!(
            r#"exit_on_eos = true
[source]
kind = "replay"
file = "{}"
trial = "demo"
chair = "0"
chunk_rows = 333
[zenoh]
listen = ["tcp/127.0.0.1:0"]
[solver]
window_s = 0.137
[sinks]
parquet_dir = "run"
rrd = "run.rrd"
"#,
            input.display()
        ),
    );
    let o = run(&["run", pipe.to_str().unwrap()], dir.path());
    assert!(o.status.success(), "run failed: {}", stderr(&o));
    let run_dir = dir.path().join("run");
    for table in ["response", "alarms", "exposure"] {
        let a = read_table(&sim, table, "demo", "0", None);
        let b = read_table(&run_dir, table, "demo", "0", None);
        assert_bit_identical(&a, &b, table);
    }
    let w_sim = read_table(&sim, "windows", "demo", "0", None);
    let w_run = read_table(&run_dir, "windows", "demo", "0", None);
    let rows = read_table(&sim, "response", "demo", "0", None).height();
    assert_eq!(
        w_run.height(),
        rows.div_ceil(137),
        "one windows row per 0.137 s window"
    );
    assert!(w_sim.height() < w_run.height());
    assert!(dir.path().join("run.rrd").metadata().unwrap().len() > 1000);
    // Nothing half-written is left behind.
    for f in files_below(dir.path()) {
        assert!(
            !f.to_string_lossy().contains("inprogress"),
            "left over: {}",
            f.display()
        );
    }
}

/// A replayed run whose only sink is Parquet without the `response` table (so the solver
/// computes only what the stage reads) writes the tables `simulate` writes with every
/// column computed, bit for bit.
#[test]
fn a_run_without_the_response_table_equals_simulate() {
    let dir = tmp();
    let input = dataset(DATASET);
    let sim = dir.path().join("sim");
    simulate_stream(&input, &sim, "demo", "0", &[]);
    let pipe = write_pipeline(
        dir.path(),
        "p.toml",
        &format!(
            r#"exit_on_eos = true
[source]
kind = "replay"
file = "{}"
trial = "demo"
chair = "0"
[zenoh]
listen = ["tcp/127.0.0.1:0"]
[sinks]
parquet_dir = "run"
parquet_tables = ["windows", "exposure", "alarms", "spectra"]
"#,
            input.display()
        ),
    );
    let o = run(&["run", pipe.to_str().unwrap()], dir.path());
    assert!(o.status.success(), "run failed: {}", stderr(&o));
    let run_dir = dir.path().join("run");
    assert!(!run_dir.join("response").exists());
    for table in ["windows", "alarms", "exposure", "spectra"] {
        let a = read_table(&sim, table, "demo", "0", None);
        let b = read_table(&run_dir, table, "demo", "0", None);
        assert_bit_identical(&a, &b, table);
    }
}

#[test]
fn the_default_run_needs_no_server_and_writes_parquet_and_rrd() {
    let dir = tmp();
    let o = run(&["run"], dir.path());
    assert!(o.status.success(), "wheelvib run failed: {}", stderr(&o));
    let files = files_below(&dir.path().join("out"));
    assert!(
        files.iter().any(|f| f.ends_with("wheelvib.rrd")),
        "{files:?}"
    );
    assert!(
        files
            .iter()
            .any(|f| f.to_string_lossy().contains("response/trial=")),
        "{files:?}"
    );
    assert!(stderr(&o).contains("done:"), "{}", stderr(&o));
}

/// Two streams at once into one live run: each gets its own solver state and equals
/// `simulate` of its file. The test publishes both from one session, interleaved so that the
/// second stream ends while the first is still open (`--exit-on-eos` waits for every stream).
#[test]
fn two_live_streams_at_once() {
    let dir = tmp();
    let port = free_port();
    let ep = endpoint(port);
    let input = dataset(DATASET);
    let input2 = dataset("door_threshold_2cm.csv");
    let (run_child, run_err) = start_live(
        dir.path(),
        &ep,
        "exit_on_eos = true\n[source]\nkind = \"live\"\n[solver]\nwindow_s = 0.5\n[sinks]\nparquet_dir = \"live\"\n",
    );
    let session = zenoh_session(&ep);
    let pa = publisher(&session, "wheelvib/a/1/excitation".to_string());
    let pb = publisher(&session, "wheelvib/b/2/excitation".to_string());
    let chunks = |path: &Path| -> Vec<Vec<u8>> {
        wheelvib_ingest::open(path)
            .unwrap()
            .map(|c| wheelvib_wire::encode_excitation(&c.unwrap()).unwrap())
            .collect()
    };
    let (ca, cb) = (chunks(&input), chunks(&input2));
    let eos = chunk(&[], &[], &[]);
    pa.put(ca[0].clone()).wait().unwrap();
    for c in &cb {
        pb.put(c.clone()).wait().unwrap();
    }
    pb.put(eos.clone()).wait().unwrap();
    for c in &ca[1..] {
        pa.put(c.clone()).wait().unwrap();
    }
    pa.put(eos).wait().unwrap();
    wait_ok(run_child, "run");
    let log = rest(run_err);
    assert!(!log.contains("INCOMPLETE"), "{log}");
    for (file, trial, chair) in [(&input, "a", "1"), (&input2, "b", "2")] {
        let sim = dir.path().join(format!("sim_{trial}"));
        simulate_stream(file, &sim, trial, chair, &[]);
        let a = read_table(&sim, "response", trial, chair, None);
        let b = read_table(&dir.path().join("live"), "response", trial, chair, None);
        assert_bit_identical(&a, &b, &format!("stream {trial}/{chair}"));
    }
    drop(session);
}

/// One stream gets a malformed payload mid-stream, another is cut off (publisher gone, no
/// end-of-stream), a third is clean; then the run gets Ctrl-C. Every stream keeps exactly what
/// arrived, the clean and the disturbed ones equal `simulate`, and the alarms that reached a
/// Zenoh subscriber are the alarms table.
#[test]
fn malformed_payload_cut_stream_and_ctrl_c() {
    let dir = tmp();
    let port = free_port();
    let ep = endpoint(port);
    let input = dataset(DATASET);
    let (t, f, r) = load_front_rear(&input);
    let alarms_cfg = "[alarms]\nstrain_warning = 0.002\nstrain_critical = 0.004\n";
    let (run_child, run_err) = start_live(
        dir.path(),
        &ep,
        &format!(
            "[source]\nkind = \"live\"\n[solver]\nwindow_s = 0.1\n{alarms_cfg}[sinks]\nparquet_dir = \"live\"\nzenoh_results = true\n"
        ),
    );

    let session = zenoh_session(&ep);
    let responses = session
        .declare_subscriber("wheelvib/*/*/response")
        .wait()
        .unwrap();
    let alarms = session
        .declare_subscriber("wheelvib/*/*/alarm")
        .wait()
        .unwrap();
    let publish = |trial: &str, upto: usize, garbage_at: Option<usize>, eos: bool| {
        let p = publisher(&session, format!("wheelvib/{trial}/0/excitation"));
        let mut i = 0;
        let mut k = 0;
        while i < upto {
            let j = (i + 100).min(upto);
            if garbage_at == Some(k) {
                p.put(b"this is not arrow ipc".to_vec()).wait().unwrap();
            }
            p.put(chunk(&t[i..j], &f[i..j], &r[i..j])).wait().unwrap();
            i = j;
            k += 1;
        }
        if eos {
            p.put(chunk(&[], &[], &[])).wait().unwrap();
        }
    };
    let n = t.len();
    let cut = (n / 2) / 100 * 100;
    publish("clean", n, None, true);
    publish("garbled", n, Some(3), true);
    publish("cut", cut, None, false);
    // Wait until every published sample of every stream has come back as a response.
    let mut got = std::collections::BTreeMap::<String, usize>::new();
    let want = [("clean", n), ("garbled", n), ("cut", cut)];
    while want
        .iter()
        .any(|(s, w)| got.get(*s).copied().unwrap_or(0) < *w)
    {
        let s = responses
            .recv_timeout(Duration::from_secs(120))
            .unwrap()
            .expect("responses stopped");
        let key = s.key_expr().as_str().to_string();
        let c = wheelvib_wire::decode_response(&s.payload().to_bytes()).unwrap();
        *got.entry(key.split('/').nth(1).unwrap().to_string())
            .or_default() += c.len();
    }
    signal(&run_child, "-INT");
    wait_ok(run_child, "run after Ctrl-C");
    let log = rest(run_err);
    assert!(
        log.contains("cut/0: ") && log.contains("INCOMPLETE"),
        "{log}"
    );
    assert!(log.contains("1 malformed"), "{log}");

    let sim = dir.path().join("sim");
    simulate_stream(
        &input,
        &sim,
        "sim",
        "0",
        &[
            "--window-s",
            "0.1",
            "--alarms",
            write_pipeline(dir.path(), "a.toml", &alarms_cfg.replace("[alarms]\n", ""))
                .to_str()
                .unwrap(),
        ],
    );
    let expect = read_table(&sim, "response", "sim", "0", None);
    let live = dir.path().join("live");
    for trial in ["clean", "garbled"] {
        assert_bit_identical(
            &expect,
            &read_table(&live, "response", trial, "0", None),
            trial,
        );
    }
    let cut_df = read_table(&live, "response", "cut", "0", None);
    assert_bit_identical(
        &expect.slice(0, cut),
        &cut_df,
        "cut stream keeps what arrived",
    );

    // Alarms on Zenoh == alarms table.
    let mut zenoh_alarms = Vec::new();
    while let Ok(Some(s)) = alarms.try_recv() {
        let (id, a) = wheelvib_wire::decode_alarm(&s.payload().to_bytes()).unwrap();
        zenoh_alarms.push((id.trial, a.t_s.to_bits(), a.kind, a.threshold.to_bits()));
    }
    let mut table_alarms = Vec::new();
    for trial in ["clean", "garbled", "cut"] {
        let df = read_table(&live, "alarms", trial, "0", None);
        let ts: Vec<f64> = df
            .column("t_s")
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect();
        let kind: Vec<String> = df
            .column("kind")
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .map(|x| x.unwrap().to_string())
            .collect();
        let th: Vec<f64> = df
            .column("threshold")
            .unwrap()
            .f64()
            .unwrap()
            .into_no_null_iter()
            .collect();
        for i in 0..df.height() {
            table_alarms.push((
                trial.to_string(),
                ts[i].to_bits(),
                kind[i].clone(),
                th[i].to_bits(),
            ));
        }
    }
    zenoh_alarms.sort();
    table_alarms.sort();
    assert!(
        !table_alarms.is_empty(),
        "the low thresholds must raise alarms"
    );
    assert_eq!(zenoh_alarms, table_alarms);
}

/// Many hosts, on loopback: a router, a solver node, a sink-only recorder and a replay, as
/// four processes. The recorder's table equals the solver node's, which equals `simulate`.
#[test]
fn router_solver_node_and_recorder_as_separate_processes() {
    let dir = tmp();
    let port = free_port();
    let ep = endpoint(port);
    let input = dataset(DATASET);
    let (router, router_err) = spawn(&["router", "--listen", &ep], dir.path());
    wait_line(&router_err, "listening");
    let (recorder, rec_err) = spawn(
        &[
            "record",
            "--connect",
            &ep,
            "--mode",
            "client",
            "--out",
            "recorded",
            "--exit-on-eos",
        ],
        dir.path(),
    );
    wait_line(&rec_err, "ready");
    let pipe = write_pipeline(
        dir.path(),
        "solver.toml",
        "exit_on_eos = true\n[source]\nkind = \"live\"\n[zenoh]\nmode = \"client\"\nlisten = []\n[sinks]\nparquet_dir = \"solved\"\nzenoh_results = true\n",
    );
    let (solver, solver_err) = spawn(
        &["run", pipe.to_str().unwrap(), "--connect", &ep],
        dir.path(),
    );
    wait_line(&solver_err, "ready");
    let replay = spawn(
        &[
            "replay",
            input.to_str().unwrap(),
            "--trial",
            "field",
            "--chair",
            "c1",
            "--connect",
            &ep,
            "--speed",
            "max",
        ],
        dir.path(),
    );
    wait_ok(replay.0, "replay");
    wait_ok(solver, "solver node");
    wait_ok(recorder, "recorder");
    signal(&router, "-TERM");
    wait_ok(router, "router");
    let sim = dir.path().join("sim");
    simulate_stream(&input, &sim, "field", "c1", &[]);
    let expect = read_table(&sim, "response", "field", "c1", None);
    assert_bit_identical(
        &expect,
        &read_table(&dir.path().join("solved"), "response", "field", "c1", None),
        "solver node",
    );
    assert_bit_identical(
        &expect,
        &read_table(
            &dir.path().join("recorded"),
            "response",
            "field",
            "c1",
            None,
        ),
        "recorder",
    );
    let _ = (rest(rec_err), rest(solver_err));
}

/// `kill -9` in the middle of a stream: no Parquet file that looks complete is left, only
/// hidden `.inprogress` files that every `*.parquet` glob skips (and the next run removes).
#[test]
fn killed_mid_write_leaves_no_file_that_looks_complete() {
    let dir = tmp();
    let ep = endpoint(free_port());
    let input = dataset(DATASET);
    let (t, f, r) = load_front_rear(&input);
    let (mut run_child, _run_err) = start_live(
        dir.path(),
        &ep,
        "[source]\nkind = \"live\"\n[solver]\nwindow_s = 0.1\n[sinks]\nparquet_dir = \"live\"\nrrd = \"live.rrd\"\nzenoh_results = true\n",
    );
    let session = zenoh_session(&ep);
    let responses = session
        .declare_subscriber("wheelvib/k/0/response")
        .wait()
        .unwrap();
    let p = publisher(&session, "wheelvib/k/0/excitation".to_string());
    p.put(chunk(&t[..500], &f[..500], &r[..500]))
        .wait()
        .unwrap();
    let mut got = 0;
    while got < 500 {
        let s = responses
            .recv_timeout(Duration::from_secs(120))
            .unwrap()
            .expect("responses");
        got += wheelvib_wire::decode_response(&s.payload().to_bytes())
            .unwrap()
            .len();
    }
    run_child.kill().unwrap();
    run_child.wait().unwrap();
    let files = files_below(dir.path());
    assert!(
        !files
            .iter()
            .any(|f| f.extension().is_some_and(|e| e == "parquet" || e == "rrd")),
        "a killed run left files that look complete: {files:#?}"
    );
    assert!(
        files
            .iter()
            .any(|f| f.to_string_lossy().ends_with(".inprogress")),
        "{files:#?}"
    );
    drop(session);
}

/// A gap in live input: reported as an `input_gap` alarm, nothing filled in, the true times
/// kept, and the run finishes normally.
#[test]
fn a_gap_in_live_input_is_an_alarm_and_the_times_are_kept() {
    let dir = tmp();
    let ep = endpoint(free_port());
    let (t, f, r) = load_front_rear(&dataset(DATASET));
    let (run_child, run_err) = start_live(
        dir.path(),
        &ep,
        "exit_on_eos = true\n[source]\nkind = \"live\"\n[solver]\nwindow_s = 0.25\n[sinks]\nparquet_dir = \"live\"\n",
    );
    let session = zenoh_session(&ep);
    let p = publisher(&session, "wheelvib/gap/0/excitation".to_string());
    // 0..1000, then a 50-sample hole, then 1050..2000.
    let mut sent_t = Vec::new();
    for (a, b) in [(0, 500), (500, 1000), (1050, 1500), (1500, 2000)] {
        p.put(chunk(&t[a..b], &f[a..b], &r[a..b])).wait().unwrap();
        sent_t.extend_from_slice(&t[a..b]);
    }
    p.put(chunk(&[], &[], &[])).wait().unwrap();
    wait_ok(run_child, "run");
    let log = rest(run_err);
    assert!(!log.contains("INCOMPLETE"), "{log}");
    let live = dir.path().join("live");
    let resp = read_table(&live, "response", "gap", "0", None);
    let got_t: Vec<f64> = resp
        .column("t_s")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    assert_eq!(
        got_t, sent_t,
        "the true times are kept, nothing is filled in"
    );
    let alarms = read_table(&live, "alarms", "gap", "0", None);
    let kinds: Vec<String> = alarms
        .column("kind")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|x| x.unwrap().to_string())
        .collect();
    assert_eq!(
        kinds.iter().filter(|k| *k == "input_gap").count(),
        1,
        "{kinds:?}"
    );
    let at: Vec<f64> = alarms
        .column("t_s")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let i = kinds.iter().position(|k| k == "input_gap").unwrap();
    assert_eq!(
        at[i], t[1050],
        "the alarm is at the first sample after the gap"
    );
    drop(session);
}

/// `wheelvib replay` of an acceleration recording publishes the reader's resampled grid:
/// `<mass>_acc_m_s2` in m/s² as recorded (gravity included), every sample in order, then
/// the end-of-stream marker that the subscriber confirms. A bad acceleration file exits 2
/// before anything is published.
#[test]
fn replay_of_an_acceleration_file_publishes_its_resampled_grid() {
    let dir = tmp();
    let file = dataset("field_seat_pad_class_c.csv");
    let port = free_port();
    let ep = endpoint(port);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (got, stats) = rt.block_on(async {
        let session = wheelvib_net::open_session(&wheelvib_net::ZenohSettings {
            listen: vec![ep.clone()],
            ..wheelvib_net::ZenohSettings::default()
        })
        .await
        .unwrap();
        let (tx, mut rx) = tokio::sync::mpsc::channel(16);
        let handle = wheelvib_ingest::subscribe_excitation(
            &session,
            "wheelvib/*/*/excitation",
            tx,
            wheelvib_net::OrderConfig::default(),
        )
        .await
        .unwrap();
        let child = bin()
            .args([
                "replay",
                file.to_str().unwrap(),
                "--trial",
                "field",
                "--chair",
                "0",
                "--connect",
                &ep,
                "--speed",
                "max",
            ])
            .current_dir(dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut got = Vec::new();
        loop {
            match tokio::time::timeout(Duration::from_secs(120), rx.recv())
                .await
                .expect("the replay within 120 s")
                .unwrap()
            {
                wheelvib_ingest::IngestEvent::Chunk { chunk, .. } => got.push(chunk),
                wheelvib_ingest::IngestEvent::End { .. } => break,
                other => panic!("unexpected {other:?}"),
            }
        }
        let out = tokio::task::spawn_blocking(move || child.wait_with_output())
            .await
            .unwrap()
            .unwrap();
        let msg = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(out.status.success(), "replay: {msg}");
        assert!(
            msg.contains("acceleration recording: seat_acc_g, pelvis_acc_g"),
            "{msg}"
        );
        let stats = handle
            .stats()
            .stream(&wheelvib_wire::StreamId::new("field", "0").unwrap())
            .unwrap();
        (got, stats)
    });
    assert_eq!((stats.gaps, stats.malformed, stats.ends), (0, 0, 1));
    let want: Vec<wheelvib_wire::ExcitationChunk> =
        wheelvib_ingest::open_accel(&file, &wheelvib_ingest::AccelReadOptions::default())
            .unwrap()
            .map(Result::unwrap)
            .collect();
    let flat = |chunks: &[wheelvib_wire::ExcitationChunk]| {
        let mut t = Vec::new();
        let mut seat = Vec::new();
        for c in chunks {
            t.extend_from_slice(&c.t_s);
            let wheelvib_wire::Road::Acceleration { channels } = &c.road else {
                panic!("{:?}", c.road)
            };
            assert_eq!(channels[0].mass, "seat");
            assert_eq!(channels[1].mass, "pelvis");
            seat.extend_from_slice(&channels[0].acc_m_s2);
        }
        (t, seat)
    };
    let (t, seat) = flat(&got);
    assert_eq!(t.len(), 60_001);
    assert_eq!(
        (t, seat.clone()),
        flat(&want),
        "the reader's grid, bit for bit"
    );
    let mean = seat.iter().sum::<f64>() / seat.len() as f64;
    assert!(
        (mean / 9.80665 - 1.012).abs() < 0.005,
        "gravity and bias kept: {mean}"
    );

    // A bad acceleration file: exit 2, naming row and column, nothing published.
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "t_s,seat_acc_g\n0,1\n0.001,nan\n0.002,1\n").unwrap();
    let o = run(
        &[
            "replay",
            bad.to_str().unwrap(),
            "--trial",
            "t",
            "--chair",
            "0",
            "--connect",
            &endpoint(free_port()),
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("row 2 (line 3), column `seat_acc_g`"),
        "{}",
        stderr(&o)
    );
}

/// The bundled field pipeline runs the bundled field record: the seat pad drives the model,
/// the pelvis channel is written next to its prediction, and the exposure rows tell the
/// measured signals from the modelled ones.
#[test]
fn the_bundled_field_pipeline_runs_the_field_record() {
    let dir = tmp();
    let file = repo().join("pipelines/field.toml");
    let o = run(&["run", file.to_str().unwrap()], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("out/field/parquet");
    let resp = read_table(&out, "response", "field", "0", None);
    assert_eq!(resp.height(), 60_001);
    let measured: Vec<f64> = resp
        .column("measured_pelvis_acc_m_s2")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let model: Vec<f64> = resp
        .column("pelvis_acc_m_s2")
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect();
    // The subject's pelvis_seat link is not the paper's: close, not equal.
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let diff: Vec<f64> = measured.iter().zip(&model).map(|(a, b)| a - b).collect();
    let rel = rms(&diff) / rms(&measured);
    assert!(
        rel > 0.01 && rel < 0.6,
        "normalised r.m.s. difference {rel}"
    );
    let exposure = read_table(&out, "exposure", "field", "0", None);
    let sources: Vec<String> = exposure
        .column("source")
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|s| s.unwrap_or_default().to_string())
        .collect();
    assert!(sources.iter().any(|s| s == "measured"), "{sources:?}");
    assert!(sources.iter().any(|s| s == "model"), "{sources:?}");
}
