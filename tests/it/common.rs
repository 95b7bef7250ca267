//! Helpers for the integration tests: run the real binary (`simulate` among its commands),
//! free loopback ports, read Parquet back with polars.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;

use polars::prelude::*;

/// The `wheelvib` binary under test.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_wheelvib"));
    c.env("NO_COLOR", "1");
    c
}

/// Runs the binary to completion.
pub fn run(args: &[&str], cwd: &Path) -> Output {
    bin()
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("spawn wheelvib")
}

/// Runs `wheelvib simulate ARGS` in `cwd` to completion.
pub fn simulate(args: &[&str], cwd: &Path) -> Output {
    let mut all = vec!["simulate"];
    all.extend_from_slice(args);
    run(&all, cwd)
}

/// Runs `wheelvib simulate ARGS` in `cwd` and asserts it succeeded (showing its stdout and
/// stderr otherwise).
pub fn simulate_ok(args: &[&str], cwd: &Path) -> Output {
    let o = simulate(args, cwd);
    assert!(
        o.status.success(),
        "simulate {args:?} failed ({}):\n{}\n{}",
        o.status,
        stdout(&o),
        stderr(&o)
    );
    o
}

/// Simulates one recording as the stream `trial`/`chair` into the folder `out`:
/// `wheelvib simulate INPUT --out OUT --trial TRIAL --chair CHAIR EXTRA...` in the folder
/// holding `out`, asserting it succeeded.
pub fn simulate_stream(
    input: &Path,
    out: &Path,
    trial: &str,
    chair: &str,
    extra: &[&str],
) -> Output {
    let mut args = vec![
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--trial",
        trial,
        "--chair",
        chair,
    ];
    args.extend_from_slice(extra);
    simulate_ok(&args, out.parent().unwrap())
}

/// Runs `wheelvib`, asserts it succeeded (showing its stderr otherwise) and parses its
/// stdout as JSON.
pub fn run_json(args: &[&str], cwd: &Path) -> serde_json::Value {
    let o = run(args, cwd);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("stdout is JSON")
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("repo root")
}

/// A bundled dataset.
pub fn dataset(name: &str) -> PathBuf {
    repo().join("datasets").join(name)
}

/// A loopback TCP port that was free a moment ago.
pub fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr").port()
}

/// `tcp/127.0.0.1:<port>`
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// Every file below `dir` (recursively).
pub fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_below(&p));
        } else {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// Reads one table of one stream (all parts, sorted by `sort_by` when given).
pub fn read_table(
    out: &Path,
    table: &str,
    trial: &str,
    chair: &str,
    sort_by: Option<&str>,
) -> DataFrame {
    let dir = out
        .join(table)
        .join(format!("trial={trial}"))
        .join(format!("chair={chair}"));
    let mut parts: Vec<PathBuf> = files_below(&dir)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    parts.sort();
    assert!(!parts.is_empty(), "no parquet parts in {}", dir.display());
    let mut df: Option<DataFrame> = None;
    for p in parts {
        let f = std::fs::File::open(&p).expect("open part");
        let part = ParquetReader::new(f).finish().expect("read part");
        df = Some(match df {
            None => part,
            Some(mut d) => {
                d.vstack_mut(&part).expect("vstack");
                d
            }
        });
    }
    let df = df.expect("at least one part");
    match sort_by {
        Some(c) => df.sort([c], SortMultipleOptions::default()).expect("sort"),
        None => df,
    }
}

/// Asserts two tables hold the same columns with bit-identical f64 values.
pub fn assert_bit_identical(a: &DataFrame, b: &DataFrame, what: &str) {
    assert_eq!(a.height(), b.height(), "{what}: row counts differ");
    let names_a: Vec<String> = a.get_column_names().iter().map(|s| s.to_string()).collect();
    let names_b: Vec<String> = b.get_column_names().iter().map(|s| s.to_string()).collect();
    assert_eq!(names_a, names_b, "{what}: columns differ");
    for name in &names_a {
        let ca = a.column(name).expect("col");
        let cb = b.column(name).expect("col");
        if let (Ok(fa), Ok(fb)) = (ca.f64(), cb.f64()) {
            // Nulls (columns a run does not solve) must sit in the same rows.
            for (i, (x, y)) in fa.iter().zip(fb.iter()).enumerate() {
                let same = match (x, y) {
                    (Some(x), Some(y)) => x.to_bits() == y.to_bits(),
                    (None, None) => true,
                    _ => false,
                };
                assert!(same, "{what}: column {name} row {i}: {x:?} != {y:?}");
            }
        } else {
            // Nulls compare equal (a seat-only column is null on the other rows).
            assert!(ca.equals_missing(cb), "{what}: column {name} differs");
        }
    }
}

/// A fresh temporary folder.
pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("tempdir")
}

/// The longest a test waits for a process to exit (generous: the machine may be loaded by
/// other builds).
pub const PROCESS_LIMIT: std::time::Duration = std::time::Duration::from_secs(900);

/// Waits for `child` to exit, at most `limit`: past it the child is killed (SIGKILL) and
/// `None` is returned. A watchdog thread waits on a channel, so nothing sleeps or polls.
pub fn wait_bounded(
    child: &mut std::process::Child,
    limit: std::time::Duration,
) -> Option<std::process::ExitStatus> {
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let pid = child.id().to_string();
    let watchdog = std::thread::spawn(move || {
        if let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = done_rx.recv_timeout(limit) {
            let _ = Command::new("kill").args(["-KILL", &pid]).status();
            return true;
        }
        false
    });
    let st = child.wait().expect("wait for child");
    let _ = done_tx.send(());
    let killed = watchdog.join().unwrap_or(false);
    (!killed).then_some(st)
}

/// Starts `wheelvib args` in `cwd`; its stderr lines arrive on the channel.
pub fn spawn<S: AsRef<std::ffi::OsStr>>(args: &[S], cwd: &Path) -> (Child, mpsc::Receiver<String>) {
    let mut cmd = bin();
    cmd.args(args);
    spawn_cmd(cmd, cwd)
}

/// Starts any command in `cwd` with its stderr lines on a channel. The lines are read to
/// the end even when nobody listens any more, so the process never blocks on a full pipe.
pub fn spawn_cmd(mut cmd: Command, cwd: &Path) -> (Child, mpsc::Receiver<String>) {
    let mut child = cmd
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let err = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    // WHEELVIB_TEST_LOGS=DIR keeps every child's stderr in DIR/<pid>.log (its command line
    // first): with RUST_LOG set, zenoh's own log of each process of a failing test.
    let mut copy = std::env::var_os("WHEELVIB_TEST_LOGS").map(|dir| {
        let path = Path::new(&dir).join(format!("{}.log", child.id()));
        let mut f = std::fs::File::create(&path)
            .unwrap_or_else(|e| panic!("WHEELVIB_TEST_LOGS: {}: {e}", path.display()));
        let _ = writeln!(f, "{cmd:?}");
        f
    });
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            if let Some(f) = copy.as_mut() {
                let _ = writeln!(f, "{line}");
            }
            let _ = tx.send(line);
        }
    });
    (child, rx)
}

/// Waits for a stderr line containing `needle` (at most 300 s for each line); returns every
/// line seen up to it.
pub fn wait_line(rx: &mpsc::Receiver<String>, needle: &str) -> Vec<String> {
    let mut seen = Vec::new();
    loop {
        match rx.recv_timeout(std::time::Duration::from_secs(300)) {
            Ok(l) => {
                let hit = l.contains(needle);
                seen.push(l);
                if hit {
                    return seen;
                }
            }
            Err(e) => panic!("no line with {needle:?} ({e}); saw: {seen:#?}"),
        }
    }
}

/// Every line still on the channel, until the process closes its stderr.
pub fn rest(rx: mpsc::Receiver<String>) -> String {
    rx.iter().collect::<Vec<_>>().join("\n")
}

/// Waits (bounded) for the process to exit 0 and returns its stderr (the lines not yet
/// read from `log`); panics with that stderr otherwise.
pub fn wait_ok(mut child: Child, what: &str, log: mpsc::Receiver<String>) -> String {
    let st = wait_bounded(&mut child, PROCESS_LIMIT);
    let log = rest(log);
    match st {
        Some(st) => assert!(st.success(), "{what} exited with {st}; its stderr:\n{log}"),
        None => panic!(
            "{what} did not exit within {} s (killed); its stderr:\n{log}",
            PROCESS_LIMIT.as_secs()
        ),
    }
    log
}

/// Blocks until `publisher` matches a subscriber (a matching listener: no sleeps). With
/// `within`, each wait for a change of the matching status is bounded by it (a panic
/// names the bound); without, it waits as long as the session lives.
pub fn wait_matching(
    publisher: &zenoh::pubsub::Publisher<'_>,
    within: Option<std::time::Duration>,
) {
    use zenoh::Wait;
    let listener = publisher.matching_listener().wait().unwrap();
    if publisher.matching_status().wait().unwrap().matching() {
        return;
    }
    loop {
        let status = match within {
            Some(d) => listener
                .recv_timeout(d)
                .unwrap()
                .unwrap_or_else(|| panic!("no subscriber within {d:?}")),
            None => listener.recv().expect("no subscriber ever matched"),
        };
        if status.matching() {
            return;
        }
    }
}
