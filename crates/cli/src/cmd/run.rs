//! `wheelvib run`: the main job — a pipeline file (default: the bundled replay pipeline).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use clap::Args;
use wheelvib_pipeline::config::{PipelineFile, SourceKind};
use wheelvib_pipeline::runtime::{RunStats, run as run_pipeline};

use crate::cmd::common::{
    Progress, TlsArgs, check_zenoh, classify, report_refusals, shutdown_signal,
};

/// The bundled default pipeline, embedded so `wheelvib run` works from any folder.
const DEFAULT_PIPELINE: &str = include_str!("../../../../pipelines/replay.toml");

/// Arguments of `wheelvib run`.
#[derive(Args, Debug)]
#[command(
    after_help = "With no PIPELINE file, runs the bundled pipelines/replay.toml: a bundled \
dataset replayed over an embedded Zenoh peer on loopback, solved, and written to out/parquet \
(hive-partitioned Parquet) and out/wheelvib.rrd (open with `rerun out/wheelvib.rrd`, viewer 0.36). \
Ctrl-C or SIGTERM stops intake, flushes every sink and exits 0 within seconds; a second one \
exits at once (status 130). A live viewer (--rerun-connect) gets at most sinks.rerun_timeout_s \
(5 s) per wait; a failing output stops the run (exit 1) or, with sinks.on_error = \"drop\", \
is dropped."
)]
pub struct RunArgs {
    /// Pipeline file (TOML). Default: the bundled replay pipeline.
    pub pipeline: Option<PathBuf>,
    /// Zenoh endpoint to listen on (repeatable; replaces the file's list).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to, e.g. a router (repeatable; replaces the file's list).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Zenoh mode: peer, client or router.
    #[arg(long)]
    pub mode: Option<wheelvib_net::ZenohMode>,
    /// Parquet output folder (overrides the file).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Rerun .rrd output file (overrides the file).
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// An events file (CSV `start_s,end_s,label` or `start_utc,end_utc,label`, other
    /// columns tags): its events become segments with rows in the `segments` table
    /// (overrides `[source] events`). A replay pipeline resolves them against its file; a
    /// live one applies them to every stream from its first sample (docs/inputs.md).
    #[arg(long, value_name = "FILE")]
    pub events: Option<PathBuf>,
    /// Stream to a running Rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy).
    #[arg(long)]
    pub rerun_connect: Option<String>,
    /// Publish responses and alarms on Zenoh (wheelvib/<trial>/<chair>/response, .../alarm).
    #[arg(long)]
    pub zenoh_results: bool,
    /// Exit once every stream seen has ended and every sink has flushed.
    #[arg(long)]
    pub exit_on_eos: bool,
    /// Exit once this many streams have ended (a stream ending before another has started
    /// does not end the run).
    #[arg(long)]
    pub expect_streams: Option<usize>,
    #[command(flatten)]
    pub tls: TlsArgs,
}

fn load(a: &RunArgs) -> anyhow::Result<PipelineFile> {
    let mut p = match &a.pipeline {
        Some(path) => PipelineFile::load(path).map_err(classify)?,
        None => {
            let local = Path::new("pipelines/replay.toml");
            if local.exists() {
                PipelineFile::load(local).map_err(classify)?
            } else {
                let mut p =
                    PipelineFile::from_toml_str(DEFAULT_PIPELINE, "bundled pipelines/replay.toml")
                        .map_err(classify)?;
                p.resolve_inputs(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines"));
                p
            }
        }
    };
    if !a.listen.is_empty() {
        p.zenoh.listen = a.listen.clone();
    }
    if !a.connect.is_empty() {
        p.zenoh.connect = a.connect.clone();
    }
    if let Some(m) = &a.mode {
        p.zenoh.mode = *m;
    }
    a.tls.apply(&mut p.zenoh);
    // Before anything is read, bound or created.
    check_zenoh(&p.zenoh)?;
    if let Some(o) = &a.out {
        p.sinks.parquet_dir = Some(o.clone());
    }
    if let Some(r) = &a.rrd {
        p.sinks.rrd = Some(r.clone());
    }
    if let Some(e) = &a.events {
        p.source.events = Some(e.clone());
    }
    if let Some(u) = &a.rerun_connect {
        p.sinks.rerun_connect = Some(u.clone());
    }
    p.sinks.zenoh_results |= a.zenoh_results;
    p.exit_on_eos |= a.exit_on_eos;
    if a.expect_streams.is_some() {
        p.expect_streams = a.expect_streams;
    }
    Ok(p)
}

/// Runs `wheelvib run`.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let p = load(&a)?;
    let outputs = describe_outputs(&p);
    let replay = p.source.kind == SourceKind::Replay;
    let rt = crate::cmd::common::runtime()?;
    let stats = Arc::new(RunStats::default());
    let started = Instant::now();
    let ticker = {
        let stats = stats.clone();
        let bar = Progress::samples(0, if replay { "replaying" } else { "live" });
        rt.spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_millis(200));
            let mut noted: Option<String> = None;
            loop {
                tick.tick().await;
                // A live viewer that keeps a sink waiting: say so once per wait.
                let wait = wheelvib_sink::viewer_waits()
                    .into_iter()
                    .find(|w| w.waited >= Duration::from_secs(1));
                match wait {
                    Some(w) if noted.as_deref() != Some(w.url.as_str()) => {
                        bar.note(&format!(
                            "note: waiting for the Rerun viewer at {} ({}), up to sinks.rerun_timeout_s",
                            w.url, w.what
                        ));
                        noted = Some(w.url);
                    }
                    Some(_) => {}
                    None => noted = None,
                }
                let total = stats.expected_samples.load(Ordering::Relaxed);
                let solved = stats.samples_solved.load(Ordering::Relaxed);
                if replay && total > 0 {
                    bar.set_length(total);
                    bar.set(solved);
                } else {
                    let secs = started.elapsed().as_secs_f64().max(1e-9);
                    bar.message(format!(
                        "streams {} (ended {}), {:.0} samples/s, alarms {}",
                        stats.streams_seen.load(Ordering::Relaxed),
                        stats.streams_ended.load(Ordering::Relaxed),
                        solved as f64 / secs,
                        stats.alarms.load(Ordering::Relaxed)
                    ));
                    bar.set(solved);
                }
            }
        })
    };
    let summary = rt
        .block_on(run_pipeline(p, stats.clone(), shutdown_signal(), |keys| {
            eprintln!("ready: subscribed to {}", keys.join(", "));
        }))
        .map_err(classify);
    ticker.abort();
    report_refusals();
    let summary = summary?;
    let secs = started.elapsed().as_secs_f64();
    for s in &summary.streams {
        eprintln!(
            "stream {}: {} samples{}",
            s.id,
            s.samples,
            if s.complete {
                ""
            } else {
                " (INCOMPLETE: no end-of-stream marker arrived)"
            }
        );
    }
    for (id, c) in &summary.ingest {
        if c.duplicates + c.refused + c.reordered + c.gaps + c.malformed + c.recovered + c.lost > 0
        {
            eprintln!(
                "input {id}: {} chunk(s) received, {} duplicate(s) dropped, {} reordered, {} refused (too late), {} gap(s), {} malformed",
                c.received, c.duplicates, c.reordered, c.refused, c.gaps, c.malformed
            );
        }
        if c.recovered + c.lost + c.gaps > 0 {
            eprintln!(
                "input {id}: {} chunk(s) recovered from the publisher's cache (solved in order), {} chunk(s) lost for good, about {} sample(s) missing in {} gap(s)",
                c.recovered, c.lost, c.missing_samples, c.gaps
            );
        }
    }
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    let solved = stats.samples_solved.load(Ordering::Relaxed);
    eprintln!(
        "done: {} stream(s), {solved} samples in {secs:.2} s ({:.0} samples/s), {} alarm(s), {} malformed payload(s) skipped{outputs}",
        summary.streams.len(),
        solved as f64 / secs.max(1e-9),
        summary.alarms,
        summary.malformed,
    );
    Ok(())
}

fn describe_outputs(p: &PipelineFile) -> String {
    let mut s = String::new();
    if let Some(d) = &p.sinks.parquet_dir {
        s += &format!("; Parquet in {}", d.display());
    }
    if let Some(r) = &p.sinks.rrd {
        s += &format!(
            "; Rerun in {} (open with `rerun {}`)",
            r.display(),
            r.display()
        );
    }
    s
}
