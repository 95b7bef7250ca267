//! `wheelvib replay-test SPEC.toml [--update]`: recordings replayed through a pipeline over
//! loopback Zenoh, each case's outputs compared with its baseline folder.

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::anyhow;
use clap::Args;
use serde::Serialize;
use wheelvib_analytics::diff::{DiffReport, TABLES, diff_outputs};
use wheelvib_pipeline::config::{OnErrorConfig, SourceKind};
use wheelvib_pipeline::replay_test::{Case, Spec};
use wheelvib_pipeline::runtime::{RunStats, run as run_pipeline};

use crate::cmd::common::{Progress, classify, emit, shutdown_signal_saying};
use crate::cmd::diff::render;
use crate::exit::{Differs, bad_input};

/// Arguments of `wheelvib replay-test`.
#[derive(Args, Debug)]
#[command(
    after_help = "SPEC.toml (paths relative to its folder; unknown keys are refused):\n\n\
  pipeline = \"pipeline.toml\"     # the pipeline file under test (model, solver, exposure, alarms)\n  \
  baseline = \"baseline\"          # one folder per case: baseline/<case>/<table>/trial=.../chair=...\n  \
  tables = [\"response\", \"windows\", \"alarms\", \"exposure\", \"spectra\"]   # optional\n  \
  ignore_columns = []            # optional, as diff --ignore-column\n  \
  allow_new_columns = false      # optional, as diff --allow-new-columns\n  \
  [tolerance]                    # optional; default exact\n  \
  abs = 1e-9\n  \
  rel = 1e-9\n  \
  time_s = 0.004                 # alarm time tolerance, as diff --time-tol-s\n  \
  columns = [\"windows.*_peak_t_s=0.004\"]   # as diff --tol, in order\n  \
  [[case]]\n  \
  name = \"door_threshold\"        # [A-Za-z0-9_-]; the baseline folder and the default trial\n  \
  recording = \"recordings/door.csv\"\n  \
  chair = \"0\"                    # optional (default 0); trial = \"...\" and pipeline = \"...\" too\n\n\
Each case replays its recording through the pipeline file over an in-process Zenoh peer on loopback \
(a free port, no multicast scouting, nothing else reached; replay speed max; only the Parquet sink), then \
compares the outputs with baseline/<case> as `wheelvib diff` does. One line per case: PASS, FAIL or ERROR. \
--update writes the baseline of every case that is missing or differs (cases equal within tolerance keep \
their files). Exit status: 0 every case passed (or was updated), 1 a case failed or could not run, 2 bad \
input (the spec, a pipeline file, a recording, a missing baseline). See docs/replay-tests.md."
)]
pub struct ReplayTestArgs {
    /// The replay-test spec (TOML).
    pub spec: PathBuf,
    /// Write the baseline of each case that is missing or differs from this run's outputs.
    #[arg(long)]
    pub update: bool,
    /// Keep this run's outputs in DIR/<case> (default: a temporary folder, removed at the end).
    #[arg(long, value_name = "DIR", conflicts_with = "update")]
    pub out: Option<PathBuf>,
    /// Run only these cases (repeatable).
    #[arg(long = "case", value_name = "NAME")]
    pub cases: Vec<String>,
    /// After a failing case's line, print its whole diff report.
    #[arg(long)]
    pub details: bool,
    /// Print one JSON object (every case with its diff report) instead of lines.
    #[arg(long)]
    pub json: bool,
}

/// The outcome of one case.
#[derive(Debug, Serialize)]
struct CaseResult {
    name: String,
    /// `pass`, `fail`, `error`, or with `--update`: `created`, `updated`, `unchanged`.
    status: &'static str,
    /// The one-line summary.
    summary: String,
    /// The comparison with the baseline, when there was one.
    report: Option<DiffReport>,
    /// Why the case could not run.
    error: Option<String>,
    /// The error is the input's fault (exit 2).
    #[serde(skip)]
    bad_input: bool,
}

/// Removes a previous output of a case, refusing folders that hold anything else.
fn clear_case_dir(dir: &Path) -> anyhow::Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    let rd = std::fs::read_dir(dir)
        .map_err(|e| bad_input(format!("cannot read {}: {e}", dir.display())))?;
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !TABLES.contains(&name.as_str()) && !name.starts_with('.') {
            return Err(bad_input(format!(
                "refusing to replace {}: it holds {name:?}, which is not a wheelvib table folder",
                dir.display()
            )));
        }
    }
    std::fs::remove_dir_all(dir).map_err(|e| anyhow!("cannot remove {}: {e}", dir.display()))
}

/// Replays one case's recording through its pipeline into `out_dir`.
fn run_case(
    rt: &tokio::runtime::Runtime,
    case: &Case,
    out_dir: &Path,
    interrupted: &Arc<AtomicBool>,
) -> anyhow::Result<()> {
    let mut p = case.pipeline.clone();
    p.source.kind = SourceKind::Replay;
    p.source.file = Some(case.recording.clone());
    p.source.trial = Some(case.trial.clone());
    p.source.chair = Some(case.chair.clone());
    p.source.speed = wheelvib_ingest::Speed::Max;
    // The process's own peer, talking only to itself: no TLS, no access control, no router.
    p.zenoh = wheelvib_net::ZenohSettings {
        mode: wheelvib_net::ZenohMode::Peer,
        listen: vec!["tcp/127.0.0.1:0".into()],
        connect: Vec::new(),
        multicast_scouting: false,
        ..wheelvib_net::ZenohSettings::default()
    };
    p.sinks.parquet_dir = Some(out_dir.to_path_buf());
    p.sinks.rrd = None;
    p.sinks.rerun_connect = None;
    p.sinks.zenoh_results = false;
    p.sinks.on_error = OnErrorConfig::Stop;
    p.exit_on_eos = true;
    p.expect_streams = None;
    let stats = Arc::new(RunStats::default());
    let done = Arc::new(AtomicBool::new(false));
    let ticker = {
        let (stats, done) = (stats.clone(), done.clone());
        let bar = Progress::samples(0, &case.name);
        rt.spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_millis(200));
            while !done.load(Ordering::Relaxed) {
                tick.tick().await;
                bar.set_length(stats.expected_samples.load(Ordering::Relaxed));
                bar.set(stats.samples_solved.load(Ordering::Relaxed));
            }
            bar.finish();
        })
    };
    let flag = interrupted.clone();
    let shutdown = async move {
        shutdown_signal_saying(Some(
            "stopping: this case's outputs are flushed, the cases after it are not run \
             (Ctrl-C again to exit at once)",
        ))
        .await;
        flag.store(true, Ordering::SeqCst);
    };
    let summary = rt
        .block_on(run_pipeline(p, stats, shutdown, |_| {}))
        .map_err(classify);
    done.store(true, Ordering::Relaxed);
    let _ = rt.block_on(ticker);
    let summary = summary?;
    if interrupted.load(Ordering::SeqCst) {
        return Err(anyhow!("interrupted"));
    }
    match summary.streams.as_slice() {
        [s] if s.complete => {
            for w in &summary.warnings {
                eprintln!("note: case {}: {w}", case.name);
            }
            Ok(())
        }
        [s] => Err(anyhow!(
            "stream {} ended without its end-of-stream marker after {} samples{}",
            s.id,
            s.samples,
            summary
                .warnings
                .first()
                .map(|w| format!(" ({w})"))
                .unwrap_or_default()
        )),
        other => Err(anyhow!(
            "expected one stream from the replay, the pipeline saw {}",
            other.len()
        )),
    }
}

/// Moves a case's new output into the baseline (the old one goes to `staging`, which is
/// removed at the end).
fn replace_baseline(base: &Path, new: &Path, staging: &Path) -> anyhow::Result<()> {
    if base.exists() {
        let old = staging.join(format!(
            ".old-{}",
            base.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        ));
        std::fs::rename(base, &old)
            .map_err(|e| anyhow!("cannot move {} aside: {e}", base.display()))?;
    }
    std::fs::rename(new, base)
        .map_err(|e| anyhow!("cannot move {} to {}: {e}", new.display(), base.display()))
}

fn error_result(name: &str, e: &anyhow::Error) -> CaseResult {
    let msg = format!("{e:#}").replace('\n', " ");
    CaseResult {
        name: name.to_string(),
        status: "error",
        summary: msg.clone(),
        report: None,
        error: Some(msg),
        bad_input: e.chain().any(|c| c.is::<crate::exit::BadInput>()),
    }
}

/// Runs `wheelvib replay-test`.
pub fn run(a: ReplayTestArgs) -> anyhow::Result<()> {
    let spec = Spec::load(&a.spec).map_err(classify)?;
    for name in &a.cases {
        if !spec.cases.iter().any(|c| &c.name == name) {
            let known: Vec<&str> = spec.cases.iter().map(|c| c.name.as_str()).collect();
            return Err(bad_input(format!(
                "--case {name}: no such case in {} (cases: {})",
                a.spec.display(),
                known.join(", ")
            )));
        }
    }
    let cases: Vec<&Case> = spec
        .cases
        .iter()
        .filter(|c| a.cases.is_empty() || a.cases.contains(&c.name))
        .collect();
    if !a.update {
        for c in &cases {
            let b = spec.baseline.join(&c.name);
            if !b.is_dir() {
                return Err(bad_input(format!(
                    "case {}: no baseline folder {} (run `wheelvib replay-test {} --update` to create it)",
                    c.name,
                    b.display(),
                    a.spec.display()
                )));
            }
        }
    }
    // Where this run's outputs go.
    let (root, _staging) = if a.update {
        std::fs::create_dir_all(&spec.baseline)
            .map_err(|e| anyhow!("cannot create {}: {e}", spec.baseline.display()))?;
        let t = tempfile::Builder::new()
            .prefix(".wheelvib-update-")
            .tempdir_in(&spec.baseline)
            .map_err(|e| {
                anyhow!(
                    "cannot create a staging folder in {}: {e}",
                    spec.baseline.display()
                )
            })?;
        (t.path().to_path_buf(), Some(t))
    } else if let Some(out) = &a.out {
        let same = |x: &Path, y: &Path| match (x.canonicalize(), y.canonicalize()) {
            (Ok(p), Ok(q)) => p == q,
            _ => false,
        };
        if same(out, &spec.baseline) {
            return Err(bad_input(format!(
                "--out {} is the baseline folder: the outputs would replace the baseline (use --update to rewrite it)",
                out.display()
            )));
        }
        std::fs::create_dir_all(out)
            .map_err(|e| anyhow!("cannot create {}: {e}", out.display()))?;
        (out.clone(), None)
    } else {
        let t = tempfile::Builder::new()
            .prefix("wheelvib-replay-test-")
            .tempdir()
            .map_err(|e| anyhow!("cannot create a temporary folder: {e}"))?;
        (t.path().to_path_buf(), Some(t))
    };
    if a.cases.is_empty()
        && let Ok(rd) = std::fs::read_dir(&spec.baseline)
    {
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if !n.starts_with('.') && e.path().is_dir() && !spec.cases.iter().any(|c| c.name == n) {
                eprintln!(
                    "note: {} is not a case of {} (left as it is)",
                    e.path().display(),
                    a.spec.display()
                );
            }
        }
    }
    let rt = crate::cmd::common::runtime()?;
    let interrupted = Arc::new(AtomicBool::new(false));
    let width = cases.iter().map(|c| c.name.len()).max().unwrap_or(0);
    let mut results: Vec<CaseResult> = Vec::new();
    for case in &cases {
        if interrupted.load(Ordering::SeqCst) {
            break;
        }
        let out_dir = root.join(&case.name);
        let base = spec.baseline.join(&case.name);
        let result = clear_case_dir(&out_dir)
            .and_then(|()| run_case(&rt, case, &out_dir, &interrupted))
            .and_then(|()| {
                let compared = if base.is_dir() {
                    Some(diff_outputs(&base, &out_dir, &spec.options).map_err(classify))
                } else {
                    None
                };
                match (a.update, compared) {
                    (false, Some(Ok(r))) => Ok(CaseResult {
                        name: case.name.clone(),
                        status: if r.equal { "pass" } else { "fail" },
                        summary: r.headline(),
                        report: Some(r),
                        error: None,
                        bad_input: false,
                    }),
                    (false, Some(Err(e))) => Err(e),
                    (false, None) => {
                        Err(bad_input(format!("no baseline folder {}", base.display())))
                    }
                    (true, Some(Ok(r))) if r.equal => Ok(CaseResult {
                        name: case.name.clone(),
                        status: "unchanged",
                        summary: format!("baseline kept: {}", r.headline()),
                        report: Some(r),
                        error: None,
                        bad_input: false,
                    }),
                    (true, compared) => {
                        let staging = root.as_path();
                        replace_baseline(&base, &out_dir, staging)?;
                        Ok(match compared {
                            None => CaseResult {
                                name: case.name.clone(),
                                status: "created",
                                summary: format!("baseline written to {}", base.display()),
                                report: None,
                                error: None,
                                bad_input: false,
                            },
                            Some(Ok(r)) => CaseResult {
                                name: case.name.clone(),
                                status: "updated",
                                summary: format!("baseline rewritten; it was {}", r.headline()),
                                report: Some(r),
                                error: None,
                                bad_input: false,
                            },
                            Some(Err(e)) => CaseResult {
                                name: case.name.clone(),
                                status: "updated",
                                summary: format!(
                                    "baseline rewritten; the old one could not be compared: {e:#}"
                                ),
                                report: None,
                                error: None,
                                bad_input: false,
                            },
                        })
                    }
                }
            });
        let r = result.unwrap_or_else(|e| error_result(&case.name, &e));
        if !a.json {
            let mut line = String::new();
            outp!(
                line,
                "{:<9} {:<width$}  {}\n",
                r.status.to_uppercase(),
                r.name,
                r.summary
            );
            if let (true, "fail", Some(rep)) = (a.details, r.status, &r.report) {
                for l in render(rep, false).lines() {
                    outln!(line, "    {l}");
                }
            }
            emit(&line)?;
        }
        results.push(r);
    }
    let count = |s: &str| results.iter().filter(|r| r.status == s).count();
    let (pass, fail, errors) = (count("pass"), count("fail"), count("error"));
    let (created, updated, unchanged) = (count("created"), count("updated"), count("unchanged"));
    let skipped = cases.len() - results.len();
    let summary = if a.update {
        format!(
            "{}: {} case(s): {created} created, {updated} updated, {unchanged} unchanged, {errors} error(s){}",
            a.spec.display(),
            cases.len(),
            if skipped > 0 {
                format!(", {skipped} not run (interrupted)")
            } else {
                String::new()
            }
        )
    } else {
        format!(
            "{}: {} case(s): {pass} passed, {fail} failed, {errors} error(s){}",
            a.spec.display(),
            cases.len(),
            if skipped > 0 {
                format!(", {skipped} not run (interrupted)")
            } else {
                String::new()
            }
        )
    };
    if a.json {
        #[derive(Serialize)]
        struct Out<'a> {
            spec: &'a Path,
            baseline: &'a Path,
            update: bool,
            passed: usize,
            failed: usize,
            errors: usize,
            cases: &'a [CaseResult],
        }
        let out = Out {
            spec: &a.spec,
            baseline: &spec.baseline,
            update: a.update,
            passed: pass + created + updated + unchanged,
            failed: fail,
            errors,
            cases: &results,
        };
        emit(&(serde_json::to_string_pretty(&out)? + "\n"))?;
    } else {
        emit(&format!("{summary}\n"))?;
    }
    if fail > 0 && !a.json {
        match &a.out {
            Some(out) => eprintln!(
                "the outputs are in {}: `wheelvib diff {} {}` shows a case's differences",
                out.display(),
                spec.baseline.join("<case>").display(),
                out.join("<case>").display()
            ),
            None if !a.details => eprintln!(
                "--details prints each failing case's report; --out DIR keeps the outputs for `wheelvib diff`"
            ),
            None => {}
        }
    }
    if results.iter().any(|r| r.bad_input) {
        return Err(bad_input(format!(
            "{errors} case(s) could not run because of their input"
        )));
    }
    if fail + errors + skipped > 0 {
        return Err(anyhow::Error::new(Differs(format!(
            "{} of {} replay-test case(s) did not pass",
            fail + errors + skipped,
            cases.len()
        ))));
    }
    Ok(())
}
