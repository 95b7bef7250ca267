//! Sink faults with real processes: a viewer that is not there, one that takes no data,
//! one that goes away mid-stream, and a write failure. Each run ends within its documented
//! bound with one message per failure, complete files for the outputs that did not fail,
//! and no `.inprogress` file left behind.
//!
//! The "viewers" are plain TCP listeners on loopback (Rerun's gRPC client connects to any),
//! so the tests need no Rerun viewer installed.

use std::io::Read;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::sync::mpsc;
use std::time::Duration;

use crate::common::*;

/// The default pipeline with absolute input paths and `extra` lines added to `[sinks]`.
fn pipeline(dir: &Path, sinks: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("pipelines/replay.toml")).unwrap();
    let text: String = text
        .replace(
            "../datasets/",
            &format!("{}/", repo().join("datasets").display()),
        )
        .lines()
        .filter(|l| !l.starts_with("on_error"))
        .map(|l| format!("{l}\n"))
        .collect();
    let text = text.replace("[sinks]\n", &format!("[sinks]\n{sinks}\n"));
    let p = dir.join("pipeline.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Waits for `child` to exit, at most `limit` (then kills it and fails).
fn exit_within(child: Child, limit: Duration, what: &str) -> ExitStatus {
    let pid = child.id();
    let (tx, rx) = mpsc::channel();
    let mut child = child;
    std::thread::spawn(move || {
        let _ = tx.send(child.wait());
    });
    match rx.recv_timeout(limit) {
        Ok(status) => status.unwrap(),
        Err(_) => {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!("{what}: still running after {limit:?}");
        }
    }
}

/// Every stderr line until the process closed it.
fn lines(rx: mpsc::Receiver<String>) -> Vec<String> {
    rx.iter().collect()
}

/// No hidden `.inprogress` file anywhere below `dir`.
fn assert_no_debris(dir: &Path) {
    let debris: Vec<_> = files_below(dir)
        .into_iter()
        .filter(|f| f.to_string_lossy().contains(".inprogress"))
        .collect();
    assert!(debris.is_empty(), "left behind: {debris:?}");
}

/// The four Parquet tables of the default stream, each with its parts in place.
fn assert_tables(out: &Path) {
    for table in ["response", "windows", "alarms", "exposure"] {
        read_table(out, table, "demo", "0", None);
    }
}

/// A free loopback port with nothing listening on it.
fn dead_port() -> u16 {
    free_port()
}

fn url(port: u16) -> String {
    format!("rerun+http://127.0.0.1:{port}/proxy")
}

/// The `wheelvib: error:` line.
fn error_line(lines: &[String]) -> String {
    let errs: Vec<&String> = lines
        .iter()
        .filter(|l| l.starts_with("wheelvib: error:"))
        .collect();
    assert_eq!(errs.len(), 1, "one error line: {lines:#?}");
    errs[0].clone()
}

#[test]
fn no_viewer_listening_ends_within_the_timeout_under_both_policies() {
    for policy in ["stop", "drop"] {
        let dir = tmp();
        let viewer = url(dead_port());
        let p = pipeline(
            dir.path(),
            &format!("on_error = \"{policy}\"\nrerun_timeout_s = 2"),
        );
        let (child, err) = spawn(
            &["run", p.to_str().unwrap(), "--rerun-connect", &viewer],
            dir.path(),
        );
        // 2 s to connect, then the run's own work: far below this bound.
        let status = exit_within(child, Duration::from_secs(90), policy);
        let lines = lines(err);
        let all = lines.join("\n");
        let out = dir.path().join("out");
        assert_no_debris(dir.path());
        assert_tables(&out.join("parquet"));
        assert!(out.join("wheelvib.rrd").exists(), "{all}");
        if policy == "stop" {
            assert_eq!(status.code(), Some(1), "{all}");
            let line = error_line(&lines);
            assert_eq!(line.matches(&viewer).count(), 1, "{line}");
            assert!(line.contains("no viewer answered within 2 s"), "{line}");
            assert!(
                line.contains("the other outputs are complete (Parquet in out/parquet"),
                "{line}"
            );
        } else {
            assert!(status.success(), "{all}");
            let warn: Vec<&String> = lines.iter().filter(|l| l.contains("was dropped")).collect();
            assert_eq!(warn.len(), 1, "{all}");
            assert_eq!(warn[0].matches(&viewer).count(), 1, "{}", warn[0]);
            assert!(
                warn[0].contains("no viewer answered within 2 s"),
                "{}",
                warn[0]
            );
            assert!(
                warn[0].contains("the other outputs are complete"),
                "{}",
                warn[0]
            );
            // The run went on without the viewer: every sample is in the table.
            let resp = read_table(&out.join("parquet"), "response", "demo", "0", None);
            assert_eq!(resp.height(), 20_001);
            assert!(all.contains("done:"), "{all}");
        }
    }
}

/// A "viewer" that accepts connections and never reads from them.
fn stalled_viewer() -> (u16, std::thread::JoinHandle<()>) {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    let h = std::thread::spawn(move || {
        let mut held = Vec::new();
        // Holds the first connections open (the test process ends them).
        for c in l.incoming().take(4) {
            held.push(c);
        }
        std::thread::park();
    });
    (port, h)
}

#[test]
fn sigterm_while_the_viewer_takes_no_data_ends_at_once_with_complete_files() {
    let dir = tmp();
    let (port, _viewer) = stalled_viewer();
    let viewer = url(port);
    // A long timeout keeps the sink waiting on the viewer: only the signal can end it.
    let p = pipeline(dir.path(), "on_error = \"stop\"\nrerun_timeout_s = 600");
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("window_s = 1.0", "window_s = 0.1");
    std::fs::write(&p, text).unwrap();
    let (child, err) = spawn(
        &["run", p.to_str().unwrap(), "--rerun-connect", &viewer],
        dir.path(),
    );
    let mut seen = wait_line(&err, "note: waiting for the Rerun viewer");
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let status = exit_within(child, Duration::from_secs(10), "after SIGTERM");
    seen.extend(lines(err));
    let all = seen.join("\n");
    assert!(status.success(), "exit {status}: {all}");
    assert!(all.contains("wheelvib: stopping"), "{all}");
    assert!(!all.contains("wheelvib: error"), "{all}");
    let out = dir.path().join("out");
    assert_no_debris(dir.path());
    assert_tables(&out.join("parquet"));
    assert!(out.join("wheelvib.rrd").exists(), "{all}");
}

/// A "viewer" that takes the first bytes of the first connection, then goes away.
fn vanishing_viewer() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = l.local_addr().unwrap().port();
    std::thread::spawn(move || {
        if let Some(Ok(mut c)) = l.incoming().next() {
            let mut got = 0;
            let mut buf = [0u8; 8192];
            while got < 16 * 1024 {
                match c.read(&mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(n) => got += n,
                }
            }
            // Dropping the socket (and the listener) is the viewer going away.
        }
    });
    port
}

#[test]
fn a_viewer_that_goes_away_mid_stream_gives_one_cause_and_complete_files() {
    let dir = tmp();
    let viewer = url(vanishing_viewer());
    let p = pipeline(dir.path(), "on_error = \"stop\"\nrerun_timeout_s = 30");
    let (child, err) = spawn(
        &["run", p.to_str().unwrap(), "--rerun-connect", &viewer],
        dir.path(),
    );
    let status = exit_within(child, Duration::from_secs(120), "viewer gone");
    let lines = lines(err);
    assert_eq!(status.code(), Some(1), "{lines:#?}");
    let line = error_line(&lines);
    assert_eq!(line.matches(&viewer).count(), 1, "{line}");
    assert_eq!(
        line.matches("the connection to the viewer failed").count(),
        1,
        "{line}"
    );
    // Each part of the chain once: no segment repeats.
    let parts: Vec<&str> = line.split(": ").collect();
    for (i, a) in parts.iter().enumerate() {
        assert!(!parts[i + 1..].contains(a), "{a:?} twice in {line}");
    }
    assert!(line.contains("the other outputs are complete"), "{line}");
    let out = dir.path().join("out");
    assert_no_debris(dir.path());
    assert_tables(&out.join("parquet"));
    assert!(out.join("wheelvib.rrd").exists());
}

/// Runs `wheelvib args` under a file-size limit (`ulimit -f`, in 512- or 1024-byte blocks
/// depending on the shell): writes past it fail with EFBIG, as on a full disk.
fn run_limited(blocks: u32, args: &[&str], dir: &Path) -> std::process::Output {
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!(
        "trap '' XFSZ; ulimit -f {blocks} && exec '{}' {}",
        env!("CARGO_BIN_EXE_wheelvib"),
        quoted.join(" ")
    );
    Command::new("sh")
        .args(["-c", &script])
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .output()
        .unwrap()
}

#[test]
fn a_write_failure_leaves_no_inprogress_file_and_exits_1() {
    let input = dataset("route_threshold_pavement_curb.csv");
    let input = input.to_str().unwrap();
    // 6000 blocks: 3 or 6 MB. The response part (about 8 MB) cannot be written; the other
    // tables and the 1.8 MB .rrd can.
    let dir = tmp();
    let o = run_limited(
        6000,
        &[
            "simulate",
            input,
            "--out",
            "out",
            "--rrd",
            "out/x.rrd",
            "--trial",
            "demo",
        ],
        dir.path(),
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_no_debris(dir.path());
    let line = error_line(&err.lines().map(str::to_string).collect::<Vec<_>>());
    assert!(line.contains("sink \"parquet\" failed"), "{line}");
    assert_eq!(line.matches("File too large").count(), 1, "{line}");
    assert!(line.contains("response/trial=demo/chair=0"), "{line}");
    assert!(
        line.contains("the other outputs are complete (out/x.rrd"),
        "{line}"
    );
    assert!(dir.path().join("out/x.rrd").exists());
    // The failed sink's tables are absent, not half-written.
    assert!(
        !files_below(&dir.path().join("out"))
            .iter()
            .any(|f| f.extension().is_some_and(|e| e == "parquet")),
        "{:?}",
        files_below(dir.path())
    );

    // `run` with both outputs failing: each says why, nothing is left.
    let dir = tmp();
    let p = pipeline(dir.path(), "on_error = \"stop\"");
    let o = run_limited(1000, &["run", p.to_str().unwrap()], dir.path());
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_no_debris(dir.path());
    let line = error_line(&err.lines().map(str::to_string).collect::<Vec<_>>());
    assert!(line.contains("sink \"parquet\" failed"), "{line}");
    assert!(
        line.contains("the other outputs failed too and were removed"),
        "{line}"
    );
    assert!(line.contains(".wheelvib.rrd.inprogress"), "{line}");
    assert!(!dir.path().join("out/wheelvib.rrd").exists());
}
