//! Lossless live streams across network faults, with real processes on loopback: a Zenoh
//! router, a solver node (`wheelvib run` as a client of the router) and `wheelvib replay`
//! (a publisher with a recovery cache) publishing in real time through the router. The
//! router is killed (SIGKILL) and restarted at known points of the stream: the test watches
//! the replay's heartbeats (the number of its last chunk) over a direct link to the replay
//! that does not go through the router, and acts when a given chunk has been published.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::mpsc;
use std::time::Duration;

use crate::common::*;
use zenoh::Wait;

/// Seconds of data in the replayed recording (as in the field report: 20 s at 1 kHz).
const RECORDING_S: &str = "20";
/// Rows per chunk at the replay's default `--chunk-s 0.1`.
const CHUNK_ROWS: usize = 100;

/// The tests of this module run one at a time. Each is a set of real-time processes (a router,
/// a solver node, publishers) whose timing is what is tested; side by side on a 2-core CI
/// machine, in the unoptimised test profile, six of them starve each other's Zenoh
/// sessions of CPU for seconds at a time, which is a different test (an overloaded host,
/// see docs/live-streams.md, "Limits").
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn synth(dir: &Path) -> PathBuf {
    let input = dir.join("chair.csv");
    let o = run(
        &[
            "synth",
            "sine",
            "--duration-s",
            RECORDING_S,
            "--out",
            input.to_str().unwrap(),
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    input
}

fn start_router(dir: &Path, ep: &str) -> (Child, mpsc::Receiver<String>) {
    let (child, err) = spawn(&["router", "--listen", ep], dir);
    wait_line(&err, "listening");
    (child, err)
}

/// `wheelvib run` as a client of the router, exiting once its streams have ended.
fn start_solver(dir: &Path, ep: &str, extra_sinks: &str) -> (Child, mpsc::Receiver<String>) {
    let pipe = dir.join("solver.toml");
    std::fs::write(
        &pipe,
        format!(
            "exit_on_eos = true\n[source]\nkind = \"live\"\n[zenoh]\nmode = \"client\"\nlisten = []\n[sinks]\nparquet_dir = \"solved\"\nrrd = \"solved.rrd\"\n{extra_sinks}\n"
        ),
    )
    .unwrap();
    let (child, err) = spawn(&["run", pipe.to_str().unwrap(), "--connect", ep], dir);
    wait_line(&err, "ready");
    (child, err)
}

/// `wheelvib replay INPUT --trial T --chair C --connect EP --speed 1`, then `extra`.
fn spawn_replay(
    dir: &Path,
    input: &Path,
    (trial, chair): (&str, &str),
    connect: &str,
    extra: &[&str],
) -> (Child, mpsc::Receiver<String>) {
    let input = input.to_str().unwrap();
    let mut args = vec![
        "replay",
        input,
        "--trial",
        trial,
        "--chair",
        chair,
        "--connect",
        connect,
        "--speed",
        "1",
    ];
    args.extend_from_slice(extra);
    spawn(&args, dir)
}

/// A session with only the given endpoint (no listening, no scouting): a peer for a direct
/// link to another peer, a client of a router (a router does not relay between peers).
fn session_as(mode: &str, connect: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", &format!("\"{mode}\"")).unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{connect}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("scouting/gossip/enabled", "false").unwrap();
    zenoh::open(c).wait().unwrap()
}

fn session(connect: &str) -> zenoh::Session {
    session_as("peer", connect)
}

fn client(router: &str) -> zenoh::Session {
    session_as("client", router)
}

/// The replay's heartbeats, heard on a direct link to the replay (not through the router).
struct Heartbeats {
    _session: zenoh::Session,
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl Heartbeats {
    fn new(replay_ep: &str, key: &str) -> Self {
        let s = session(replay_ep);
        let sub = s
            .declare_subscriber(format!("{key}/@adv/pub/**"))
            .wait()
            .unwrap();
        Self { _session: s, sub }
    }

    /// Blocks until the replay has published chunk number `sn` (counting from 0).
    fn wait_for(&self, sn: u32) {
        loop {
            let s = self
                .sub
                .recv_timeout(Duration::from_secs(300))
                .unwrap()
                .expect("a heartbeat within 300 s");
            if wheelvib_net::recovery::decode_heartbeat(s.payload()).is_some_and(|n| n >= sn) {
                return;
            }
        }
    }
}

/// What an outage run left.
struct Outage {
    solver_log: String,
    replay_log: String,
    solved: PathBuf,
}

/// Router up, solver node, a real-time replay (`replay_args` added); the router is killed
/// once chunk `kill_at` has been published and restarted once chunk `restart_at` has been.
fn run_outage(
    dir: &Path,
    input: &Path,
    id: (&str, &str),
    replay_args: &[&str],
    kill_at: u32,
    restart_at: u32,
) -> Outage {
    run_outage_with(dir, id, kill_at, restart_at, |ep, replay_ep| {
        let mut cmd = bin();
        cmd.args([
            "replay",
            input.to_str().unwrap(),
            "--trial",
            id.0,
            "--chair",
            id.1,
            "--connect",
            ep,
            "--listen",
            replay_ep,
            "--speed",
            "1",
        ]);
        cmd.args(replay_args);
        cmd
    })
}

/// [`run_outage`] with any publisher: `publisher(router endpoint, its own listen endpoint)`
/// makes the command, which must publish `wheelvib/<trial>/<chair>/excitation` with a cache
/// and heartbeats, listening on the second endpoint.
fn run_outage_with(
    dir: &Path,
    id: (&str, &str),
    kill_at: u32,
    restart_at: u32,
    publisher: impl FnOnce(&str, &str) -> std::process::Command,
) -> Outage {
    let ep = endpoint(free_port());
    let replay_ep = endpoint(free_port());
    let (mut router, router_err) = start_router(dir, &ep);
    let (solver, solver_err) = start_solver(dir, &ep, "");
    let (replay, replay_err) = spawn_cmd(publisher(&ep, &replay_ep), dir);
    let key = format!("wheelvib/{}/{}/excitation", id.0, id.1);
    let beats = Heartbeats::new(&replay_ep, &key);
    beats.wait_for(kill_at);
    router.kill().unwrap();
    router.wait().unwrap();
    drop(router_err);
    beats.wait_for(restart_at);
    let (mut router, _router_err) = start_router(dir, &ep);
    let replay_log = wait_ok(replay, "replay", replay_err);
    let solver_log = wait_ok(solver, "solver node", solver_err);
    router.kill().unwrap();
    router.wait().unwrap();
    Outage {
        solver_log,
        replay_log,
        solved: dir.join("solved"),
    }
}

fn f64s(df: &polars::prelude::DataFrame, col: &str) -> Vec<f64> {
    df.column(col)
        .unwrap()
        .f64()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

fn alarm_kinds(out: &Path, trial: &str, chair: &str) -> Vec<(String, f64, f64, String)> {
    let dir = out
        .join("alarms")
        .join(format!("trial={trial}"))
        .join(format!("chair={chair}"));
    if !dir.exists() {
        return Vec::new();
    }
    let a = read_table(out, "alarms", trial, chair, None);
    let kinds = a.column("kind").unwrap().str().unwrap().clone();
    let msgs = a.column("message").unwrap().str().unwrap().clone();
    let t = f64s(&a, "t_s");
    let v = f64s(&a, "value");
    (0..a.height())
        .map(|i| {
            (
                kinds.get(i).unwrap().to_string(),
                t[i],
                v[i],
                msgs.get(i).unwrap().to_string(),
            )
        })
        .collect()
}

/// The field report's test: the router dies for about 3 s during a real-time replay and
/// comes back. Every sample arrives, the run equals `simulate` bit for bit, no `input_gap`.
#[test]
fn a_router_restart_mid_stream_loses_nothing() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    // Killed 2 s into the stream, restarted 3 s later (chunks are 0.1 s).
    let o = run_outage(dir.path(), &input, ("field", "c1"), &[], 20, 50);
    let sim = dir.path().join("sim");
    simulate_stream(&input, &sim, "field", "c1", &[]);
    let expect = read_table(&sim, "response", "field", "c1", None);
    let got = read_table(&o.solved, "response", "field", "c1", None);
    assert_bit_identical(&expect, &got, "solver node after a router restart");
    let alarms = alarm_kinds(&o.solved, "field", "c1");
    assert!(
        !alarms
            .iter()
            .any(|a| a.0 == "input_gap" || a.0 == "stream_incomplete"),
        "{alarms:#?}\n{}",
        o.solver_log
    );
    // The chunks missed while the router was down were recovered, and said so.
    let recovered: Vec<_> = alarms.iter().filter(|a| a.0 == "input_recovered").collect();
    assert!(!recovered.is_empty(), "{alarms:#?}\n{}", o.solver_log);
    assert!(
        recovered.iter().all(|a| a.1 >= 2.0 - 1e-9),
        "recovered data starts after the kill: {recovered:#?}"
    );
    let line = o
        .solver_log
        .lines()
        .find(|l| l.contains("recovered from the publisher's cache"))
        .unwrap_or_else(|| panic!("{}", o.solver_log));
    assert!(line.contains(" 0 chunk(s) lost"), "{line}");
    assert!(
        !line.starts_with("input field/c1: 0 chunk(s) recovered"),
        "{line}"
    );
    assert!(
        o.replay_log.contains("recovery cache of"),
        "{}",
        o.replay_log
    );
}

/// An outage longer than the publisher's cache (1 s here): exactly one `input_gap`, its
/// span the data that is missing, and every sample that did arrive is the recording's, in
/// order, with the part before the gap equal to `simulate` bit for bit.
#[test]
fn an_outage_longer_than_the_cache_is_one_gap_with_its_span() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    // Down from 2 s to at least 6 s: a 1 s cache cannot cover it.
    let o = run_outage(
        dir.path(),
        &input,
        ("field", "c2"),
        &["--cache-s", "1"],
        20,
        60,
    );
    let alarms = alarm_kinds(&o.solved, "field", "c2");
    let gaps: Vec<_> = alarms.iter().filter(|a| a.0 == "input_gap").collect();
    assert_eq!(gaps.len(), 1, "{alarms:#?}\n{}", o.solver_log);
    assert!(
        !alarms.iter().any(|a| a.0 == "stream_incomplete"),
        "{alarms:#?}"
    );
    let got = read_table(&o.solved, "response", "field", "c2", None);
    let t = f64s(&got, "t_s");
    let src = wheelvib_ingest::open(&input)
        .unwrap()
        .map(|c| c.unwrap())
        .collect::<Vec<_>>();
    let (mut t_file, mut front_file) = (Vec::new(), Vec::new());
    for c in &src {
        t_file.extend_from_slice(&c.t_s);
        if let wheelvib_wire::Road::FrontRear { front_m, .. } = &c.road {
            front_file.extend_from_slice(front_m);
        }
    }
    // One contiguous block of the recording is missing, nothing else.
    let first_missing = t.iter().zip(&t_file).position(|(a, b)| a != b).unwrap();
    let missing = t_file.len() - t.len();
    assert!(missing > 0);
    assert_eq!(&t[first_missing..], &t_file[first_missing + missing..]);
    assert_eq!(missing % CHUNK_ROWS, 0, "whole chunks are lost");
    // The alarm is at the first sample after the hole and spans it.
    let (_, at, span_s, msg) = gaps[0];
    assert_eq!(*at, t_file[first_missing + missing]);
    let expect_span = t_file[first_missing + missing] - t_file[first_missing - 1];
    assert!(
        (span_s - expect_span).abs() < 1e-9,
        "{span_s} vs {expect_span}"
    );
    assert!(
        msg.contains(&format!(
            "{} chunk(s) could not be recovered",
            missing / CHUNK_ROWS
        )),
        "{msg}"
    );
    // What arrived is the recording's data, bit for bit.
    let front = f64s(&got, "front_road_m");
    let mut front_expect = front_file[..first_missing].to_vec();
    front_expect.extend_from_slice(&front_file[first_missing + missing..]);
    assert!(
        front
            .iter()
            .zip(&front_expect)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    // Before the gap the solver saw exactly the recording.
    let sim = dir.path().join("sim");
    simulate_stream(&input, &sim, "field", "c2", &[]);
    let expect = read_table(&sim, "response", "field", "c2", None);
    assert_bit_identical(
        &expect.slice(0, first_missing),
        &got.slice(0, first_missing),
        "before the gap",
    );
    // The summary tells recovered and lost chunks apart.
    let line = o
        .solver_log
        .lines()
        .find(|l| l.contains("recovered from the publisher's cache"))
        .unwrap_or_else(|| panic!("{}", o.solver_log));
    assert!(
        line.contains(&format!(" {} chunk(s) lost for good", missing / CHUNK_ROWS)),
        "{line}"
    );
}

/// A plain publisher (`--cache-s 0`, as older versions and the plain Python example
/// publish) through the same outage: today's gap detection, one `input_gap`, no recovery.
#[test]
fn a_plain_publisher_through_a_router_restart_gets_a_gap() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    // No heartbeats without a cache: a second replay of the same key would be needed to
    // watch it, so the outage is timed by the solver node's results instead.
    let ep = endpoint(free_port());
    let (mut router, _router_err) = start_router(dir.path(), &ep);
    let (solver, solver_err) = start_solver(dir.path(), &ep, "");
    let watcher = client(&ep);
    let seen = watcher
        .declare_subscriber("wheelvib/plain/c1/excitation")
        .wait()
        .unwrap();
    let (replay, replay_err) = spawn_replay(
        dir.path(),
        &input,
        ("plain", "c1"),
        &ep,
        &["--cache-s", "0"],
    );
    // Chunks reach the watcher through the router: kill it once 2 s have been published.
    loop {
        let s = seen
            .recv_timeout(Duration::from_secs(300))
            .unwrap()
            .expect("excitation within 300 s");
        let c = wheelvib_wire::decode_excitation(&s.payload().to_bytes()).unwrap();
        if c.t_s.last().is_some_and(|t| *t >= 2.0) {
            break;
        }
    }
    router.kill().unwrap();
    router.wait().unwrap();
    drop(seen);
    drop(watcher);
    // Bring it back at once: the replay's and the solver's reconnection delays (1 s, then
    // 2 s, 4 s) make the outage.
    let (mut router, _router_err) = start_router(dir.path(), &ep);
    let replay_log = wait_ok(replay, "replay", replay_err);
    let solver_log = wait_ok(solver, "solver node", solver_err);
    router.kill().unwrap();
    router.wait().unwrap();
    assert!(!replay_log.contains("recovery cache"), "{replay_log}");
    let alarms = alarm_kinds(&dir.path().join("solved"), "plain", "c1");
    let kinds: Vec<&str> = alarms.iter().map(|a| a.0.as_str()).collect();
    let gaps = kinds.iter().filter(|k| **k == "input_gap").count();
    assert_eq!(gaps, 1, "{alarms:#?}\n{solver_log}");
    assert!(!kinds.contains(&"input_recovered"), "{alarms:#?}");
}

/// A publisher killed mid-stream: what arrived is kept, the stream ends `stream_incomplete`
/// (and is not mistaken for a recoverable hole).
#[test]
fn a_publisher_killed_mid_stream_still_ends_incomplete() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    let ep = endpoint(free_port());
    let replay_ep = endpoint(free_port());
    let (mut router, _router_err) = start_router(dir.path(), &ep);
    let (solver, solver_err) = start_solver(dir.path(), &ep, "zenoh_results = true");
    let watcher = client(&ep);
    let responses = watcher
        .declare_subscriber("wheelvib/killed/c1/response")
        .wait()
        .unwrap();
    let (mut replay, _replay_err) = spawn_replay(
        dir.path(),
        &input,
        ("killed", "c1"),
        &ep,
        &["--listen", &replay_ep],
    );
    let beats = Heartbeats::new(&replay_ep, "wheelvib/killed/c1/excitation");
    beats.wait_for(20);
    replay.kill().unwrap();
    replay.wait().unwrap();
    // Wait until the solver node has solved the first two 1 s windows, as its results show.
    loop {
        let s = responses
            .recv_timeout(Duration::from_secs(300))
            .unwrap()
            .expect("responses within 300 s");
        let r = wheelvib_wire::decode_response(&s.payload().to_bytes()).unwrap();
        if r.t_s().last().is_some_and(|t| *t >= 1.99) {
            break;
        }
    }
    drop(responses);
    drop(watcher);
    let st = std::process::Command::new("kill")
        .args(["-TERM", &solver.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let log = wait_ok(solver, "solver node", solver_err);
    router.kill().unwrap();
    router.wait().unwrap();
    assert!(log.contains("INCOMPLETE"), "{log}");
    let alarms = alarm_kinds(&dir.path().join("solved"), "killed", "c1");
    let kinds: Vec<&str> = alarms.iter().map(|a| a.0.as_str()).collect();
    assert_eq!(
        kinds.iter().filter(|k| **k == "stream_incomplete").count(),
        1,
        "{alarms:#?}"
    );
    assert!(!kinds.contains(&"input_gap"), "{alarms:#?}");
    let got = read_table(&dir.path().join("solved"), "response", "killed", "c1", None);
    assert!(
        got.height() >= 2000,
        "at least what was published before the kill"
    );
}

/// Rows `a..b` of a chunk.
fn slice(c: &wheelvib_wire::ExcitationChunk, a: usize, b: usize) -> wheelvib_wire::ExcitationChunk {
    wheelvib_wire::ExcitationChunk {
        t_s: c.t_s[a..b].to_vec(),
        road: c.road.slice(a..b),
        gps: c.gps.as_ref().map(|g| g.slice(a..b)),
    }
}

/// Peak resident memory of a live process (VmHWM, kB).
fn peak_rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

/// 64 chairs publishing in real time through a router that is killed for about 3 s and
/// restarted: every stream arrives complete with nothing lost, and the memory of the solver
/// node, the router and the publishers stays bounded (measured; printed with
/// `--nocapture`). The publishers are 64 cached replays in this process, one thread and
/// one Zenoh client session each; the router is killed when chair 0 has published 5 s and
/// restarted when it has published 8 s.
#[test]
fn memory_stays_bounded_with_64_chairs_through_a_restarted_router() {
    let _serial = one_at_a_time();
    const CHAIRS: usize = 64;
    let dir = tmp();
    let ep = endpoint(free_port());
    let (router, _router_err) = start_router(dir.path(), &ep);
    let router = std::sync::Arc::new(std::sync::Mutex::new(Some(router)));
    let pipe = dir.path().join("solver.toml");
    std::fs::write(
        &pipe,
        "[source]\nkind = \"live\"\n[zenoh]\nmode = \"client\"\nlisten = []\n[sinks]\nparquet_dir = \"solved\"\n",
    )
    .unwrap();
    let (solver, solver_err) = spawn(
        &["run", pipe.to_str().unwrap(), "--connect", &ep],
        dir.path(),
    );
    wait_line(&solver_err, "ready");
    let road = wheelvib_synth::synthesize(
        wheelvib_synth::SynthKind::Sine,
        &wheelvib_synth::SynthParams {
            duration_s: Some(20.0),
            ..Default::default()
        },
    )
    .unwrap();
    let chunks: Vec<wheelvib_wire::ExcitationChunk> = (0..road.len())
        .step_by(CHUNK_ROWS)
        .map(|a| slice(&road, a, (a + CHUNK_ROWS).min(road.len())))
        .collect();
    let chunks = std::sync::Arc::new(chunks);
    // One client session per chair, as each chair's own process would have. 64
    // publishers sharing one peer session lost routes or chunks after the restart on a
    // starved host (docs/live-streams.md, "Limits"); their own client sessions did not.
    let open_publisher = {
        let ep = ep.clone();
        move || {
            zenoh::open({
                let mut c = zenoh::Config::default();
                c.insert_json5("mode", "\"client\"").unwrap();
                c.insert_json5("connect/endpoints", &format!("[\"{ep}\"]"))
                    .unwrap();
                c.insert_json5("scouting/multicast/enabled", "false")
                    .unwrap();
                c.insert_json5(
                    "transport/link/tx/queue/congestion_control/block/wait_before_close",
                    &wheelvib_net::BOUNDED_BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
                )
                .unwrap();
                c
            })
            .wait()
            .unwrap()
        }
    };
    // Zenoh needs a multi-thread runtime; each chair's thread blocks on it.
    let rt = std::sync::Arc::new(
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap(),
    );
    // Every chair has started (its first chunks are through) before the router is killed:
    // a stream whose very first chunks are lost starts where it is first heard
    // (docs/live-streams.md, "Limits").
    let started = std::sync::Arc::new(std::sync::Barrier::new(CHAIRS));
    let threads: Vec<_> = (0..CHAIRS)
        .map(|k| {
            let (session, chunks, router, dir, ep, rt, started) = (
                open_publisher(),
                chunks.clone(),
                router.clone(),
                dir.path().to_path_buf(),
                ep.clone(),
                rt.clone(),
                started.clone(),
            );
            std::thread::spawn(move || {
                let id = wheelvib_wire::StreamId::new("fleet", &format!("c{k}")).unwrap();
                let opts = wheelvib_ingest::ReplayOptions {
                    speed: wheelvib_ingest::Speed::Realtime(1.0),
                    chunk_rows: CHUNK_ROWS,
                    wait_for_subscriber: Some(Duration::from_secs(600)),
                    wait_for_ack: Some(Duration::from_secs(600)),
                    cache: Some(wheelvib_net::CacheOptions::default()),
                    events: Vec::new(),
                };
                let items = chunks.iter().enumerate().map(move |(i, c)| {
                    if i == 10 {
                        started.wait();
                    }
                    if k == 0 && i == 50 {
                        let mut r = router.lock().unwrap();
                        if let Some(mut child) = r.take() {
                            child.kill().unwrap();
                            child.wait().unwrap();
                        }
                    }
                    if k == 0 && i == 80 {
                        *router.lock().unwrap() = Some(start_router(&dir, &ep).0);
                    }
                    Ok(c.clone())
                });
                rt.block_on(wheelvib_ingest::replay_chunks(
                    &session,
                    &id,
                    items,
                    opts,
                    |_| {},
                ))
                .unwrap_or_else(|e| panic!("replay of {id}: {e}"))
            })
        })
        .collect();
    for t in threads {
        let stats = t.join().unwrap();
        assert_eq!(stats.samples, road.len() as u64);
    }
    // Every stream's end was confirmed: measure, then stop the solver node.
    let solver_kb = peak_rss_kb(solver.id());
    let router_kb = peak_rss_kb(router.lock().unwrap().as_ref().unwrap().id());
    let publishers_kb = peak_rss_kb(std::process::id());
    let st = std::process::Command::new("kill")
        .args(["-TERM", &solver.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let log = wait_ok(solver, "solver node", solver_err);
    if let Some(mut r) = router.lock().unwrap().take() {
        r.kill().unwrap();
        r.wait().unwrap();
    }
    eprintln!(
        "64 chairs x 20 s through a restarted router: peak RSS solver node {} MB, router {} MB, publishers (this test process) {} MB",
        solver_kb / 1024,
        router_kb / 1024,
        publishers_kb / 1024
    );
    let complete = log
        .lines()
        .filter(|l| {
            l.starts_with("stream fleet/") && l.ends_with(&format!(": {} samples", road.len()))
        })
        .count();
    assert_eq!(complete, CHAIRS, "{log}");
    assert!(!log.contains("INCOMPLETE"), "{log}");
    assert!(
        !log.lines()
            .any(|l| l.contains("recovered from the publisher's cache")
                && !l.contains(" 0 chunk(s) lost for good")),
        "{log}"
    );
    // Bounded: far below what keeping every stream in memory would take, however long
    // the streams; the limits are stated in docs/live-streams.md.
    assert!(
        solver_kb < 1024 * 1024,
        "solver node peak RSS {solver_kb} kB"
    );
    assert!(router_kb < 256 * 1024, "router peak RSS {router_kb} kB");
}

/// True when `python3` imports every module.
fn python_has(modules: &[&str]) -> bool {
    let code = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    std::process::Command::new("python3")
        .args(["-c", &code])
        .status()
        .is_ok_and(|s| s.success())
}

/// The documented Python chair publisher (`docs/python/chair_publisher.py`: eclipse-zenoh's
/// `zenoh.ext.AdvancedPublisher` and pyarrow) feeding the real pipeline through a router
/// that is killed and restarted mid-stream: its chunks are recovered from its cache like
/// `wheelvib replay`'s, and the solver node's table equals `simulate` bit for bit. Skipped
/// (and said so) without the Python packages, unless `WHEELVIB_REQUIRE_PYTHON=1` (set by
/// `.ci/run`, which installs them) makes that a failure.
#[test]
fn the_python_chair_publisher_survives_a_router_restart() {
    let _serial = one_at_a_time();
    if !python_has(&["zenoh", "zenoh.ext", "pyarrow"]) {
        assert!(
            std::env::var_os("WHEELVIB_REQUIRE_PYTHON").is_none_or(|v| v != "1"),
            "WHEELVIB_REQUIRE_PYTHON=1 but python3 cannot import zenoh.ext and pyarrow \
             (python3 -m pip install eclipse-zenoh==1.10.2 pyarrow)"
        );
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED the_python_chair_publisher_survives_a_router_restart: python3 cannot \
             import zenoh.ext and pyarrow (WHEELVIB_REQUIRE_PYTHON=1 makes this a failure)"
        );
        return;
    }
    let dir = tmp();
    let input = synth(dir.path());
    let script = repo().join("docs/python/chair_publisher.py");
    let o = run_outage_with(dir.path(), ("py", "c1"), 20, 50, |ep, own_ep| {
        let mut cmd = std::process::Command::new("python3");
        cmd.arg(&script).arg(&input).args([
            "--trial",
            "py",
            "--chair",
            "c1",
            "--connect",
            ep,
            "--listen",
            own_ep,
            "--wait-s",
            "600",
        ]);
        cmd
    });
    assert!(o.replay_log.contains("end confirmed"), "{}", o.replay_log);
    let sim = dir.path().join("sim");
    simulate_stream(&input, &sim, "py", "c1", &[]);
    let expect = read_table(&sim, "response", "py", "c1", None);
    let got = read_table(&o.solved, "response", "py", "c1", None);
    assert_bit_identical(
        &expect,
        &got,
        "Python chair publisher through a router restart",
    );
    let alarms = alarm_kinds(&o.solved, "py", "c1");
    assert!(
        alarms.iter().any(|a| a.0 == "input_recovered"),
        "{alarms:#?}\n{}",
        o.solver_log
    );
    assert!(
        !alarms
            .iter()
            .any(|a| a.0 == "input_gap" || a.0 == "stream_incomplete"),
        "{alarms:#?}\n{}",
        o.solver_log
    );
}

/// The results path of the field report, started: a router, `wheelvib record` behind it
/// (the router is the recorder's only way in: its Wi-Fi), a solver node publishing its
/// results (`zenoh_results`; 1 s windows) that listens for the chair and connects to the
/// router, and a chair replaying 20 s in real time straight to the solver node.
struct ResultsChain {
    ep: String,
    router: Child,
    recorder: Child,
    recorder_err: mpsc::Receiver<String>,
    solver: Child,
    solver_err: mpsc::Receiver<String>,
    replay: Child,
    replay_err: mpsc::Receiver<String>,
    /// The solver node's response heartbeats, on a direct link to it.
    beats: Heartbeats,
}

impl ResultsChain {
    /// With `wheelvib record --out recorded --exit-on-eos` (and `recorder_args`).
    fn start(dir: &Path, input: &Path, extra_sinks: &str, recorder_args: &[&str]) -> Self {
        Self::start_with(dir, input, extra_sinks, |ep| {
            let mut cmd = bin();
            cmd.args([
                "record",
                "--connect",
                ep,
                "--mode",
                "client",
                "--out",
                "recorded",
                "--exit-on-eos",
            ]);
            cmd.args(recorder_args);
            cmd
        })
    }

    /// With any recorder: `recorder(router endpoint)` makes the command, which prints a
    /// line with `ready` once subscribed.
    fn start_with(
        dir: &Path,
        input: &Path,
        extra_sinks: &str,
        recorder: impl FnOnce(&str) -> std::process::Command,
    ) -> Self {
        let ep = endpoint(free_port());
        let solver_ep = endpoint(free_port());
        let replay_ep = endpoint(free_port());
        let (router, _router_err) = start_router(dir, &ep);
        let (recorder, recorder_err) = spawn_cmd(recorder(&ep), dir);
        wait_line(&recorder_err, "ready");
        let pipe = dir.join("solver.toml");
        std::fs::write(
            &pipe,
            format!(
                "exit_on_eos = true\n[source]\nkind = \"live\"\n[zenoh]\nmode = \"peer\"\n\
                 listen = [\"{solver_ep}\"]\nconnect = [\"{ep}\"]\n[sinks]\nparquet_dir = \"solved\"\n\
                 zenoh_results = true\n{extra_sinks}\n"
            ),
        )
        .unwrap();
        let (solver, solver_err) = spawn(&["run", pipe.to_str().unwrap()], dir);
        wait_line(&solver_err, "ready");
        let (replay, replay_err) = spawn_replay(
            dir,
            input,
            ("field", "c1"),
            &solver_ep,
            &["--listen", &replay_ep],
        );
        let beats = Heartbeats::new(&solver_ep, "wheelvib/field/c1/response");
        Self {
            ep,
            router,
            recorder,
            recorder_err,
            solver,
            solver_err,
            replay,
            replay_err,
            beats,
        }
    }
}

/// The recorder's exit status (`None`: it did not exit in time) and its stderr, once it has
/// ended; then the router is stopped.
fn recorder_result(
    mut recorder: Child,
    recorder_err: mpsc::Receiver<String>,
    mut router: Child,
) -> (Option<std::process::ExitStatus>, String) {
    let status = wait_bounded(&mut recorder, PROCESS_LIMIT);
    let log = rest(recorder_err);
    router.kill().unwrap();
    router.wait().unwrap();
    (status, log)
}

/// What a recorder outage run left.
struct RecorderOutage {
    recorder: Option<std::process::ExitStatus>,
    recorder_log: String,
    solved: PathBuf,
    recorded: PathBuf,
}

/// [`ResultsChain`] with the router killed once the solver node has published response
/// chunk `kill_at` and restarted at `restart_at`, as the recorder's Wi-Fi dropping and
/// coming back.
fn run_recorder_outage(
    dir: &Path,
    input: &Path,
    extra_sinks: &str,
    kill_at: u32,
    restart_at: u32,
) -> RecorderOutage {
    run_recorder_outage_with(
        ResultsChain::start(dir, input, extra_sinks, &[]),
        dir,
        kill_at,
        restart_at,
    )
}

/// [`run_recorder_outage`] on a chain already started (any recorder).
fn run_recorder_outage_with(
    chain: ResultsChain,
    dir: &Path,
    kill_at: u32,
    restart_at: u32,
) -> RecorderOutage {
    let ResultsChain {
        ep,
        mut router,
        recorder,
        recorder_err,
        solver,
        solver_err,
        replay,
        replay_err,
        beats,
    } = chain;
    beats.wait_for(kill_at);
    router.kill().unwrap();
    router.wait().unwrap();
    beats.wait_for(restart_at);
    let (router, _router_err) = start_router(dir, &ep);
    wait_ok(replay, "replay", replay_err);
    wait_ok(solver, "solver node", solver_err);
    let (recorder, recorder_log) = recorder_result(recorder, recorder_err, router);
    RecorderOutage {
        recorder,
        recorder_log,
        solved: dir.join("solved"),
        recorded: dir.join("recorded"),
    }
}

/// The recorder's link drops for about 4 s of a 20 s real-time stream and comes back: the
/// recorder recovers the results it missed from the solver node's cache, its response
/// table equals the solver node's bit for bit (all 20 001 rows), no `results_gap`, exit 0.
#[test]
fn a_recorder_behind_a_dropped_link_loses_no_results() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    let o = run_recorder_outage(dir.path(), &input, "", 4, 8);
    assert!(
        o.recorder.is_some_and(|s| s.success()),
        "recorder: {:?}\n{}",
        o.recorder,
        o.recorder_log
    );
    let solved = read_table(&o.solved, "response", "field", "c1", None);
    let recorded = read_table(&o.recorded, "response", "field", "c1", None);
    assert_eq!(solved.height(), 20_001);
    assert_bit_identical(&solved, &recorded, "recorder after its link dropped");
    let alarms = alarm_kinds(&o.recorded, "field", "c1");
    assert!(
        !alarms.iter().any(|a| a.0 == "results_gap"),
        "{alarms:#?}\n{}",
        o.recorder_log
    );
    assert!(
        o.recorder_log
            .contains("recovered from the solver node's cache"),
        "{}",
        o.recorder_log
    );
}

/// The same drop with a solver node that keeps only 1 s of results: what its cache no
/// longer held is a `results_gap` alarm in the recorder's table, spanning the missing
/// rows, and the recorder exits 1 saying the recording is incomplete.
#[test]
fn results_lost_beyond_the_cache_are_a_results_gap_and_exit_1() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    let o = run_recorder_outage(dir.path(), &input, "zenoh_results_cache_s = 1", 4, 9);
    assert_eq!(
        o.recorder.and_then(|s| s.code()),
        Some(1),
        "{}",
        o.recorder_log
    );
    assert!(o.recorder_log.contains("incomplete"), "{}", o.recorder_log);
    let recorded = read_table(&o.recorded, "response", "field", "c1", None);
    let solved = read_table(&o.solved, "response", "field", "c1", None);
    assert!(recorded.height() < solved.height());
    let alarms = alarm_kinds(&o.recorded, "field", "c1");
    let gaps: Vec<_> = alarms.iter().filter(|a| a.0 == "results_gap").collect();
    assert_eq!(gaps.len(), 1, "{alarms:#?}\n{}", o.recorder_log);
    // The gap spans exactly the rows the recorder does not have.
    let missing_s = (solved.height() - recorded.height()) as f64 * 1e-3;
    assert!(
        (gaps[0].2 - (missing_s + 1e-3)).abs() < 1e-6,
        "gap of {} s for {missing_s} s missing: {gaps:#?}",
        gaps[0].2
    );
}

/// A solver node killed mid-stream never sends its end-of-stream marker: `record
/// --exit-on-eos` does not wait for ever. `--eos-timeout-s` after the stream's last chunk it
/// closes the stream as `stream_incomplete`, keeps what arrived, and exits 1.
#[test]
fn a_lost_end_of_stream_closes_the_recording_as_incomplete() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    let mut chain = ResultsChain::start(dir.path(), &input, "", &["--eos-timeout-s", "2"]);
    chain.beats.wait_for(3);
    chain.solver.kill().unwrap();
    chain.solver.wait().unwrap();
    let _ = chain.replay.kill();
    let _ = chain.replay.wait();
    let (status, log) = recorder_result(chain.recorder, chain.recorder_err, chain.router);
    assert_eq!(status.and_then(|s| s.code()), Some(1), "{log}");
    assert!(log.contains("no end-of-stream marker"), "{log}");
    let recorded = dir.path().join("recorded");
    let alarms = alarm_kinds(&recorded, "field", "c1");
    assert!(
        alarms.iter().any(|a| a.0 == "stream_incomplete"),
        "{alarms:#?}\n{log}"
    );
    let rows = read_table(&recorded, "response", "field", "c1", None).height();
    assert!(rows >= 4000, "what arrived is kept: {rows} rows");
}

/// The documented Python results subscriber (`docs/python/results_subscriber.py`:
/// zenoh.ext's `AdvancedSubscriber` with recovery, and pyarrow) behind the same dropped
/// link as `wheelvib record`: it recovers the missed results from the solver node's cache
/// and its file holds the solver node's 20 001 rows, value for value. Skipped like the
/// chair publisher's test without the Python packages (a failure with
/// `WHEELVIB_REQUIRE_PYTHON=1`).
#[test]
fn the_python_results_subscriber_recovers_a_dropped_link() {
    let _serial = one_at_a_time();
    if !python_has(&["zenoh", "zenoh.ext", "pyarrow"]) {
        assert!(
            std::env::var_os("WHEELVIB_REQUIRE_PYTHON").is_none_or(|v| v != "1"),
            "WHEELVIB_REQUIRE_PYTHON=1 but python3 cannot import zenoh.ext and pyarrow"
        );
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED the_python_results_subscriber_recovers_a_dropped_link: python3 cannot \
             import zenoh.ext and pyarrow (WHEELVIB_REQUIRE_PYTHON=1 makes this a failure)"
        );
        return;
    }
    let dir = tmp();
    let input = synth(dir.path());
    let script = repo().join("docs/python/results_subscriber.py");
    let chain = ResultsChain::start_with(dir.path(), &input, "", |ep| {
        let mut cmd = std::process::Command::new("python3");
        cmd.arg(&script)
            .args(["--connect", ep, "--out", "py", "--exit-on-eos"]);
        cmd
    });
    let o = run_recorder_outage_with(chain, dir.path(), 4, 8);
    assert!(
        o.recorder.is_some_and(|s| s.success()),
        "Python subscriber: {:?}\n{}",
        o.recorder,
        o.recorder_log
    );
    let solved = read_table(&o.solved, "response", "field", "c1", None);
    let file = std::fs::File::open(dir.path().join("py/field_c1.parquet")).unwrap();
    use polars::prelude::SerReader as _;
    let got = polars::prelude::ParquetReader::new(file).finish().unwrap();
    assert_eq!(got.height(), 20_001, "{}", o.recorder_log);
    for col in ["t_s", "head_acc_m_s2", "abdomen_pelvis_strain"] {
        assert_eq!(f64s(&got, col), f64s(&solved, col), "{col}");
    }
}

/// One link of the chaos tests (a chair's Wi-Fi, the solver node's uplink, the recorder's):
/// a TCP forwarder on loopback that relays every connection to `target` until it is cut.
/// While cut, it closes what it relays and refuses new connections, as a dropped link does.
struct Link {
    port: u16,
    /// Cut or not, and the sockets of the connections it relays.
    state: std::sync::Arc<std::sync::Mutex<(bool, Vec<std::net::TcpStream>)>>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Link {
    fn to(target: u16) -> Self {
        use std::net::{Shutdown, TcpListener, TcpStream};
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let state = std::sync::Arc::new(std::sync::Mutex::new((false, Vec::new())));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (st, stopped) = (state.clone(), stop.clone());
        std::thread::spawn(move || {
            for conn in listener.incoming() {
                if stopped.load(std::sync::atomic::Ordering::SeqCst) {
                    return;
                }
                let Ok(down) = conn else { continue };
                let mut s = st.lock().unwrap();
                let up = if s.0 {
                    None
                } else {
                    TcpStream::connect(("127.0.0.1", target)).ok()
                };
                let Some(up) = up else {
                    let _ = down.shutdown(Shutdown::Both);
                    continue;
                };
                let _ = (down.set_nodelay(true), up.set_nodelay(true));
                s.1.push(down.try_clone().unwrap());
                s.1.push(up.try_clone().unwrap());
                drop(s);
                for (mut from, mut to) in [
                    (down.try_clone().unwrap(), up.try_clone().unwrap()),
                    (up, down),
                ] {
                    std::thread::spawn(move || {
                        let _ = std::io::copy(&mut from, &mut to);
                        let _ = from.shutdown(Shutdown::Both);
                        let _ = to.shutdown(Shutdown::Both);
                    });
                }
            }
        });
        Self { port, state, stop }
    }

    fn endpoint(&self) -> String {
        endpoint(self.port)
    }

    fn cut(&self) {
        let mut s = self.state.lock().unwrap();
        s.0 = true;
        for sock in s.1.drain(..) {
            let _ = sock.shutdown(std::net::Shutdown::Both);
        }
    }

    fn restore(&self) {
        self.state.lock().unwrap().0 = false;
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        self.cut();
        // Wakes the accept loop, which then sees `stop`.
        let _ = std::net::TcpStream::connect(("127.0.0.1", self.port));
    }
}

/// A small deterministic generator for the chaos schedules (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What a chaos event does.
#[derive(Debug, Clone, Copy)]
enum Fault {
    /// Cut link `i` (`0..chairs`: the chairs', then the solver node's, then the recorder's).
    Link(usize),
    /// Kill the router (SIGKILL) and start it again on the same port.
    RouterRestart,
}

/// A drop from `at_s` for `for_s` seconds after the chaos starts.
#[derive(Debug, Clone, Copy)]
struct Cut {
    at_s: f64,
    for_s: f64,
    fault: Fault,
}

/// A random schedule of drops of 0.2–5 s on random links over `span_s` seconds, one to
/// three under way at a time, with one router restart somewhere in the middle third.
fn chaos_schedule(seed: u64, links: usize, span_s: f64) -> Vec<Cut> {
    let mut rng = Rng(seed | 1);
    let mut out = Vec::new();
    let mut t = 0.0;
    loop {
        t += rng.uniform(0.5, 4.0);
        if t + 0.2 > span_s {
            break;
        }
        let n = 1 + (rng.next() % 3) as usize;
        for _ in 0..n {
            let link = (rng.next() % links as u64) as usize;
            out.push(Cut {
                at_s: t,
                for_s: rng.uniform(0.2, 5.0).min(span_s - t),
                fault: Fault::Link(link),
            });
        }
    }
    let at_s = rng.uniform(span_s / 3.0, 2.0 * span_s / 3.0);
    out.push(Cut {
        at_s,
        for_s: rng.uniform(0.2, 5.0),
        fault: Fault::RouterRestart,
    });
    out.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    out
}

/// The deployment of the chaos tests, every link through its own [`Link`]: a router, a
/// solver node (`run`, publishing its results with a cache), a recorder (`record
/// --exit-on-eos`) and one real-time `replay` per recording.
struct Deployment {
    router_ep: String,
    router: Child,
    links: Vec<Link>,
    recorder: Child,
    recorder_err: mpsc::Receiver<String>,
    solver: Child,
    solver_err: mpsc::Receiver<String>,
    replays: Vec<(Child, mpsc::Receiver<String>)>,
}

impl Deployment {
    /// Starts everything and returns once every stream's first results have passed the
    /// router (so the recorder and the solver node heard each stream from its start).
    fn start(dir: &Path, inputs: &[PathBuf], extra_sinks: &str) -> Self {
        let router_port = free_port();
        let router_ep = endpoint(router_port);
        let (router, _router_err) = start_router(dir, &router_ep);
        // Links 0..n: the chairs'; n: the solver node's; n + 1: the recorder's.
        let links: Vec<Link> = (0..inputs.len() + 2)
            .map(|_| Link::to(router_port))
            .collect();
        let n = inputs.len();
        let (recorder, recorder_err) = spawn(
            &[
                "record",
                "--connect",
                &links[n + 1].endpoint(),
                "--mode",
                "client",
                "--out",
                "recorded",
                "--exit-on-eos",
            ],
            dir,
        );
        wait_line(&recorder_err, "ready");
        let pipe = dir.join("solver.toml");
        std::fs::write(
            &pipe,
            format!(
                "exit_on_eos = true\nexpect_streams = {n}\n[source]\nkind = \"live\"\n[zenoh]\n\
                 mode = \"client\"\nlisten = []\n[sinks]\nparquet_dir = \"solved\"\n\
                 zenoh_results = true\n{extra_sinks}\n"
            ),
        )
        .unwrap();
        let (solver, solver_err) = spawn(
            &[
                "run",
                pipe.to_str().unwrap(),
                "--connect",
                &links[n].endpoint(),
            ],
            dir,
        );
        wait_line(&solver_err, "ready");
        // The test's own watch on the router (not through any link).
        let watch = client(&router_ep);
        let responses = watch
            .declare_subscriber("wheelvib/chaos/*/response")
            .wait()
            .unwrap();
        let replays = inputs
            .iter()
            .enumerate()
            .map(|(i, input)| {
                spawn_replay(
                    dir,
                    input,
                    ("chaos", &format!("c{i}")),
                    &links[i].endpoint(),
                    // The chair keeps its cache until the solver node confirms the end:
                    // on a loaded machine the recovery after the last drops can take
                    // longer than the default 30 s.
                    &["--wait-s", "600"],
                )
            })
            .collect();
        let mut seen = std::collections::BTreeSet::new();
        while seen.len() < n {
            let s = responses
                .recv_timeout(Duration::from_secs(300))
                .unwrap()
                .expect("every stream's first results within 300 s");
            seen.insert(s.key_expr().as_str().to_string());
        }
        Self {
            router_ep,
            router,
            links,
            recorder,
            recorder_err,
            solver,
            solver_err,
            replays,
        }
    }

    /// Carries out `schedule` in real time from now. Waiting for the next event is the
    /// stimulus's own clock, not a synchronisation: what is asserted does not depend on it.
    fn inflict(&mut self, dir: &Path, schedule: &[Cut]) {
        let start = std::time::Instant::now();
        // (when, what): cuts and restores in time order.
        let mut events: Vec<(f64, bool, Fault)> = schedule
            .iter()
            .flat_map(|d| [(d.at_s, true, d.fault), (d.at_s + d.for_s, false, d.fault)])
            .collect();
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        // A link cut by overlapping drops is restored when the last of them ends.
        let mut cuts = vec![0usize; self.links.len()];
        for (at_s, begin, fault) in events {
            let due = start + Duration::from_secs_f64(at_s);
            if let Some(wait) = due.checked_duration_since(std::time::Instant::now()) {
                std::thread::sleep(wait);
            }
            match (fault, begin) {
                (Fault::Link(i), true) => {
                    cuts[i] += 1;
                    self.links[i].cut();
                }
                (Fault::Link(i), false) => {
                    cuts[i] -= 1;
                    if cuts[i] == 0 {
                        self.links[i].restore();
                    }
                }
                (Fault::RouterRestart, true) => {
                    self.router.kill().unwrap();
                    self.router.wait().unwrap();
                }
                (Fault::RouterRestart, false) => {
                    let (router, _err) = start_router(dir, &self.router_ep);
                    self.router = router;
                }
            }
        }
    }

    /// Waits for every process to end; returns the recorder's exit status and stderr and
    /// the solver node's stderr.
    ///
    /// A replay that fails (no confirmation of its end, say) fails the test once every
    /// replay has ended, with the stderr of each failed one and of the solver node and the
    /// recorder (stopped with SIGTERM, so that they print what they hold).
    fn finish(mut self) -> (Option<std::process::ExitStatus>, String, String) {
        let mut failed = Vec::new();
        for (i, (mut child, err)) in std::mem::take(&mut self.replays).into_iter().enumerate() {
            let status = wait_bounded(&mut child, PROCESS_LIMIT);
            if !status.is_some_and(|s| s.success()) {
                failed.push(format!(
                    "replay c{i} ended with {status:?}; its stderr:\n{}",
                    rest(err)
                ));
            }
        }
        if !failed.is_empty() {
            let mut report = failed.join("\n");
            for (what, mut child, err) in [
                ("solver node", self.solver, self.solver_err),
                ("recorder", self.recorder, self.recorder_err),
            ] {
                let _ = std::process::Command::new("kill")
                    .args(["-TERM", &child.id().to_string()])
                    .status();
                let status = wait_bounded(&mut child, PROCESS_LIMIT);
                report.push_str(&format!(
                    "\n{what} (sent SIGTERM) ended with {status:?}; its stderr:\n{}",
                    rest(err)
                ));
            }
            let _ = self.router.kill();
            panic!("{report}");
        }
        let solver_log = wait_ok(self.solver, "solver node", self.solver_err);
        let (status, log) = recorder_result(self.recorder, self.recorder_err, self.router);
        drop(self.links);
        (status, log, solver_log)
    }
}

/// A chair's response table at the recorder and at the solver node.
fn chaos_tables(
    dir: &Path,
    chair: &str,
) -> (polars::prelude::DataFrame, polars::prelude::DataFrame) {
    let table = |out: &str| read_table(&dir.join(out), "response", "chaos", chair, None);
    (table("recorded"), table("solved"))
}

/// `chairs` random ISO 8608 roads of `duration_s` seconds (each its own seed).
fn chaos_inputs(dir: &Path, chairs: usize, duration_s: &str) -> Vec<PathBuf> {
    // Written side by side (each `synth` is one process on its own).
    std::thread::scope(|scope| {
        let jobs: Vec<_> = (0..chairs)
            .map(|i| {
                scope.spawn(move || {
                    let input = dir.join(format!("c{i}.csv"));
                    let seed = (100 + i).to_string();
                    let o = run(
                        &[
                            "synth",
                            "iso8608",
                            "--class",
                            "B",
                            "--seed",
                            &seed,
                            "--duration-s",
                            duration_s,
                            "--out",
                            input.to_str().unwrap(),
                        ],
                        dir,
                    );
                    assert!(o.status.success(), "{}", stderr(&o));
                    input
                })
            })
            .collect();
        jobs.into_iter().map(|j| j.join().unwrap()).collect()
    })
}

/// `simulate` of every chaos input as stream `chaos/c<i>`, into `dir/sim` (one archive run
/// on both cores).
fn chaos_simulate(dir: &Path, inputs: &[PathBuf]) -> PathBuf {
    let mut manifest = String::from("file,trial,chair\n");
    for (i, input) in inputs.iter().enumerate() {
        manifest.push_str(&format!("{},chaos,c{i}\n", input.display()));
    }
    std::fs::write(dir.join("chaos.csv"), manifest).unwrap();
    simulate_ok(
        &[
            "--manifest",
            "chaos.csv",
            "--out",
            "sim",
            "--jobs",
            "2",
            "-q",
        ],
        dir,
    );
    dir.join("sim")
}

/// The acceptance test of lossless live results: 8 chairs replaying in real time, a router,
/// a solver node publishing its results and a recorder, every link through its own
/// forwarder. For 2 minutes (118 s of 122 s recordings), random drops of 0.2–5 s hit random
/// links (up to three at a time), and the router is killed and restarted once. At the end, the recorder's response
/// table of every chair equals `simulate` of its recording bit for bit, and neither the
/// recorder nor the solver node reports a gap. The schedule is fixed by its seed
/// (`WHEELVIB_CHAOS_SEED` picks another); what is asserted does not depend on timing.
#[test]
fn chaos_on_every_link_loses_nothing_end_to_end() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let chairs = 8;
    let inputs = chaos_inputs(dir.path(), chairs, "122");
    let seed = std::env::var("WHEELVIB_CHAOS_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(27);
    let schedule = chaos_schedule(seed, chairs + 2, 118.0);
    assert!(schedule.len() >= 40, "a busy schedule: {schedule:#?}");
    let mut d = Deployment::start(dir.path(), &inputs, "");
    d.inflict(dir.path(), &schedule);
    let (status, log, solver_log) = d.finish();
    let context = format!(
        "seed {seed}, schedule {schedule:#?}\nrecorder:\n{log}\nsolver node:\n{solver_log}"
    );
    assert!(
        status.is_some_and(|s| s.success()),
        "recorder: {status:?}\n{context}"
    );
    let sim = chaos_simulate(dir.path(), &inputs);
    for i in 0..chairs {
        let chair = format!("c{i}");
        let expected = read_table(&sim, "response", "chaos", &chair, None);
        let (recorded, solved) = chaos_tables(dir.path(), &chair);
        assert_eq!(expected.height(), 122_001);
        assert_bit_identical(
            &expected,
            &solved,
            &format!("solver node, {chair}; {context}"),
        );
        assert_bit_identical(
            &expected,
            &recorded,
            &format!("recorder, {chair}; {context}"),
        );
        for (what, out) in [("recorder", "recorded"), ("solver node", "solved")] {
            let gaps: Vec<_> = alarm_kinds(&dir.path().join(out), "chaos", &chair)
                .into_iter()
                .filter(|a| a.0.ends_with("_gap") || a.0 == "stream_incomplete")
                .collect();
            assert!(gaps.is_empty(), "{what}, {chair}: {gaps:#?}\n{context}");
        }
    }
    assert!(
        log.contains("recovered from the solver node's cache"),
        "{context}"
    );
}

/// The same deployment with a solver node keeping only 1 s of results, and one drop of
/// the recorder's link longer than that: every stream gets exactly one `results_gap`, whose
/// span is the rows the recorder lacks, the recorder exits 1, and the solver node's own
/// tables are whole.
#[test]
fn chaos_one_drop_beyond_the_results_cache_is_one_gap_per_stream() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let chairs = 8;
    let inputs = chaos_inputs(dir.path(), chairs, "20");
    let mut d = Deployment::start(dir.path(), &inputs, "zenoh_results_cache_s = 1");
    let schedule = [Cut {
        at_s: 4.0,
        for_s: 5.0,
        fault: Fault::Link(chairs + 1),
    }];
    d.inflict(dir.path(), &schedule);
    let (status, log, solver_log) = d.finish();
    let context = format!("recorder:\n{log}\nsolver node:\n{solver_log}");
    assert_eq!(status.and_then(|s| s.code()), Some(1), "{context}");
    for i in 0..chairs {
        let chair = format!("c{i}");
        let (recorded, solved) = chaos_tables(dir.path(), &chair);
        assert_eq!(solved.height(), 20_001, "{context}");
        let gaps: Vec<_> = alarm_kinds(&dir.path().join("recorded"), "chaos", &chair)
            .into_iter()
            .filter(|a| a.0 == "results_gap")
            .collect();
        assert_eq!(gaps.len(), 1, "{chair}: {gaps:#?}\n{context}");
        let missing = solved.height() - recorded.height();
        assert!(
            missing > 1000,
            "{chair}: a 5 s drop loses more than 1 s: {missing}"
        );
        // The gap's span (from the last row before it to the first after) is the missing
        // rows plus one period.
        let span_s = gaps[0].2;
        assert!(
            ((span_s / 1e-3).round() as usize).abs_diff(missing + 1) == 0,
            "{chair}: gap of {span_s} s for {missing} missing rows\n{context}"
        );
    }
}

/// A subscriber that stops reading (a hung process, a laptop asleep: its link stays open)
/// must not stall the router for anyone else. A publisher pushes 64 KiB samples with
/// blocking congestion control to a recorder, which is then frozen (SIGSTOP): the router's
/// queue to it fills and the router's receive thread for the publisher waits for room. The
/// router must drop the frozen recorder once its lease runs out, and go on forwarding: a
/// probe between two other sessions gets through, and the publisher's samples flow again.
/// zenoh-transport 1.10.2 deadlocked here for the blocked push's whole `wait_before_close`
/// (24 h on the router then): closing the link drained its queue under the locks that push
/// held (vendor/README.md).
#[test]
fn a_frozen_subscriber_does_not_stall_the_router() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let router_ep = endpoint(free_port());
    let (mut router, _router_err) = start_router(dir.path(), &router_ep);
    let (mut recorder, recorder_err) = spawn(
        &[
            "record",
            "--connect",
            &router_ep,
            "--mode",
            "client",
            "--prefix",
            "wheelvib/stall/*",
            "--out",
            "recorded",
        ],
        dir.path(),
    );
    wait_line(&recorder_err, "ready");
    // The publisher: its own puts may wait as long as they need (as wheelvib's sessions).
    let publisher_session = {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"client\"").unwrap();
        c.insert_json5("listen/endpoints", "[]").unwrap();
        c.insert_json5("connect/endpoints", &format!("[\"{router_ep}\"]"))
            .unwrap();
        c.insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        c.insert_json5(
            "transport/link/tx/queue/congestion_control/block/wait_before_close",
            &wheelvib_net::BLOCK_WAIT_BEFORE_CLOSE_US.to_string(),
        )
        .unwrap();
        zenoh::open(c).wait().unwrap()
    };
    let key = "wheelvib/stall/c1/response";
    let publisher = publisher_session
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .unwrap();
    wait_matching(&publisher, Some(Duration::from_secs(60)));
    // Another session's view of the recorder: matched until the router drops it.
    let (probe_tx, probe_rx) = (client(&router_ep), client(&router_ep));
    let watch = probe_tx.declare_publisher(key).wait().unwrap();
    wait_matching(&watch, Some(Duration::from_secs(60)));
    let dropped = watch.matching_listener().wait().unwrap();
    let pid = recorder.id().to_string();
    let signal = move |sig: &str| {
        let _ = std::process::Command::new("kill")
            .args([sig, &pid])
            .status();
    };
    signal("-STOP");
    // Whatever happens below, the recorder does not outlive the test stopped.
    struct Resume<F: Fn(&str)>(F);
    impl<F: Fn(&str)> Drop for Resume<F> {
        fn drop(&mut self) {
            (self.0)("-CONT");
            (self.0)("-KILL");
        }
    }
    let resume = Resume(signal);
    let puts = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let pump = {
        let (puts, stop) = (puts.clone(), stop.clone());
        std::thread::spawn(move || {
            let payload = vec![0x5au8; 64 << 10];
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                if publisher.put(payload.clone()).wait().is_err() {
                    break;
                }
                puts.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            }
        })
    };
    // The router drops the frozen recorder (its lease runs out).
    loop {
        let status = dropped
            .recv_timeout(Duration::from_secs(120))
            .unwrap()
            .unwrap_or_else(|| {
                panic!(
                    "the router still had the frozen recorder after 120 s ({} puts)",
                    puts.load(std::sync::atomic::Ordering::SeqCst)
                )
            });
        if !status.matching() {
            break;
        }
    }
    // And forwards: a probe between two other sessions gets through...
    let probes = probe_rx
        .declare_subscriber("wheelvib/stall/probe")
        .wait()
        .unwrap();
    let probe_pub = probe_tx
        .declare_publisher("wheelvib/stall/probe")
        .wait()
        .unwrap();
    wait_matching(&probe_pub, Some(Duration::from_secs(60)));
    probe_pub.put(vec![1u8]).wait().unwrap();
    let got = probes
        .recv_timeout(Duration::from_secs(60))
        .unwrap()
        .expect("a probe through the router within 60 s");
    assert_eq!(got.payload().to_bytes().first(), Some(&1));
    // ... and the publisher's samples flow again (nobody subscribes any more).
    let count = || puts.load(std::sync::atomic::Ordering::SeqCst);
    let before = count();
    let until = std::time::Instant::now() + Duration::from_secs(60);
    while count() == before {
        assert!(
            std::time::Instant::now() < until,
            "the publisher stayed blocked after the router dropped the recorder"
        );
        std::thread::yield_now();
    }
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    pump.join().unwrap();
    drop(resume);
    let _ = recorder.wait();
    router.kill().unwrap();
    router.wait().unwrap();
}

/// The recorder's link drops before the stream ends and comes back only after the solver
/// node has finished it: the node (exiting at the end of its streams) keeps the stream's
/// results cache until the recorder confirms their end, so the recorder still recovers the
/// tail and the end-of-stream batch. Its table equals the node's bit for bit, no gap, both
/// exit 0, and the node notes nothing unconfirmed.
#[test]
fn a_recorder_cut_off_at_the_end_still_gets_the_tail() {
    let _serial = one_at_a_time();
    let dir = tmp();
    let input = synth(dir.path());
    let router_port = free_port();
    let router_ep = endpoint(router_port);
    let (router, _router_err) = start_router(dir.path(), &router_ep);
    let link = Link::to(router_port);
    let (recorder, recorder_err) = spawn(
        &[
            "record",
            "--connect",
            &link.endpoint(),
            "--mode",
            "client",
            "--out",
            "recorded",
            "--exit-on-eos",
            "--eos-timeout-s",
            "30",
        ],
        dir.path(),
    );
    wait_line(&recorder_err, "ready");
    let (solver, solver_err) = start_solver(
        dir.path(),
        &router_ep,
        "zenoh_results = true\nzenoh_results_linger_s = 600",
    );
    let watch = client(&router_ep);
    let responses = watch
        .declare_subscriber("wheelvib/field/c1/response")
        .wait()
        .unwrap();
    let (replay, replay_err) = spawn_replay(dir.path(), &input, ("field", "c1"), &router_ep, &[]);
    // The stream is under way at the recorder too: cut its link.
    responses
        .recv_timeout(Duration::from_secs(120))
        .unwrap()
        .expect("the first results within 120 s");
    link.cut();
    // The stream ends (the node confirmed the chair's end), and its last results go out
    // while the recorder cannot hear them.
    wait_ok(replay, "replay", replay_err);
    loop {
        let s = responses
            .recv_timeout(Duration::from_secs(120))
            .unwrap()
            .expect("the end-of-stream batch within 120 s");
        if wheelvib_wire::decode_response(&s.payload().to_bytes()).is_ok_and(|c| c.is_empty()) {
            break;
        }
    }
    link.restore();
    let solver_log = wait_ok(solver, "solver node", solver_err);
    let (status, recorder_log) = recorder_result(recorder, recorder_err, router);
    let context = format!("recorder:\n{recorder_log}\nsolver node:\n{solver_log}");
    assert!(status.is_some_and(|s| s.success()), "{status:?}\n{context}");
    let solved = read_table(&dir.path().join("solved"), "response", "field", "c1", None);
    let recorded = read_table(
        &dir.path().join("recorded"),
        "response",
        "field",
        "c1",
        None,
    );
    assert_eq!(solved.height(), 20_001);
    assert_bit_identical(&solved, &recorded, "recorder cut off at the end");
    let alarms = alarm_kinds(&dir.path().join("recorded"), "field", "c1");
    assert!(
        !alarms
            .iter()
            .any(|a| a.0 == "results_gap" || a.0 == "stream_incomplete"),
        "{alarms:#?}\n{context}"
    );
    assert!(!solver_log.contains("no recorder confirmed"), "{context}");
}
