//! `wheelvib record`: a sink-only node writing what solver nodes publish.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use clap::Args;
use wheelvib_net::ZenohSettings;
use wheelvib_pipeline::config::SinksConfig;
use wheelvib_pipeline::runtime::RunStats;

use crate::cmd::common::{TlsArgs, check_zenoh, classify, report_refusals, shutdown_signal};

/// Arguments of `wheelvib record`.
#[derive(Args, Debug)]
#[command(
    after_help = "Subscribes to <PREFIX>/response (Arrow IPC) and <PREFIX>/alarm (JSON), as \
published by `wheelvib run` with zenoh_results on, and writes the response and alarms tables \
(and optionally a .rrd). The windows and exposure tables stay with the solver node.\n\n\
Nothing is silently missing: what the recorder missed while its link was down is recovered \
from the solver node's cache (zenoh_results_cache_s, default 300 s), in order, before the rest \
is written. What the cache no longer held becomes a results_gap alarm in the alarms table; a \
stream with such a gap, or without its end-of-stream marker, makes the recorder exit 1 \
(unless --allow-gaps). See docs/live-streams.md."
)]
pub struct RecordArgs {
    /// Parquet output folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Rerun .rrd output file.
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Key prefix of the streams to record (`wheelvib/*/*` = all).
    #[arg(long, default_value = "wheelvib/*/*")]
    pub prefix: String,
    /// Zenoh endpoint to connect to, e.g. the router (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on (repeatable).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh mode: peer or client.
    #[arg(long, default_value = "peer")]
    pub mode: wheelvib_net::ZenohMode,
    /// Exit once every stream seen has ended.
    #[arg(long)]
    pub exit_on_eos: bool,
    /// How long a hole may stay open while the recorder waits, idle, for a solver node's
    /// cache to give the missed results back (s), counting only time in which that node is
    /// reachable and answering (a starved or cut-off recorder keeps asking; what the cache
    /// no longer holds is lost at once); 0 = no recovery (holes are gaps).
    #[arg(long, default_value_t = wheelvib_net::recovery::DEFAULT_RECOVERY_WINDOW.as_secs_f64())]
    pub recovery_window_s: f64,
    /// Exit 0 even when results were lost (results_gap alarms) or a stream did not end.
    #[arg(long)]
    pub allow_gaps: bool,
    /// Close a stream as incomplete (a stream_incomplete alarm) when its end-of-stream
    /// marker has not come this long after its last chunk (s); default: the solver node's
    /// default cache length, the longest the marker could still be recovered.
    #[arg(long, default_value_t = wheelvib_net::recovery::DEFAULT_CACHE_S)]
    pub eos_timeout_s: f64,
    #[command(flatten)]
    pub tls: TlsArgs,
}

/// Runs `wheelvib record`.
pub fn run(a: RecordArgs) -> anyhow::Result<()> {
    if a.out.is_none() && a.rrd.is_none() {
        return Err(crate::exit::bad_input(
            "give --out DIR and/or --rrd FILE: nothing to record into",
        ));
    }
    let mut zenoh = ZenohSettings {
        mode: a.mode,
        listen: a.listen.clone(),
        connect: a.connect.clone(),
        multicast_scouting: false,
        ..ZenohSettings::default()
    };
    a.tls.apply(&mut zenoh);
    check_zenoh(&zenoh)?;
    let sinks = SinksConfig {
        parquet_dir: a.out.clone(),
        rrd: a.rrd.clone(),
        ..SinksConfig::default()
    };
    if !(a.eos_timeout_s.is_finite() && a.eos_timeout_s > 0.0) {
        return Err(crate::exit::bad_input(format!(
            "--eos-timeout-s must be a positive number of seconds, got {}",
            a.eos_timeout_s
        )));
    }
    if !(a.recovery_window_s.is_finite() && a.recovery_window_s >= 0.0) {
        return Err(crate::exit::bad_input(format!(
            "--recovery-window-s must be a number of seconds of at least 0, got {}",
            a.recovery_window_s
        )));
    }
    let recovery = (a.recovery_window_s > 0.0).then(|| {
        wheelvib_net::recovery::RecoverySettings::new(
            std::time::Duration::from_secs_f64(a.recovery_window_s),
            wheelvib_net::recovery::DEFAULT_QUERY_TIMEOUT,
        )
    });
    let stats = Arc::new(RunStats::default());
    let rt = crate::cmd::common::runtime()?;
    let summary = rt
        .block_on(wheelvib_pipeline::record::record(
            &zenoh,
            &wheelvib_pipeline::record::RecordOptions {
                prefix: a.prefix.clone(),
                exit_on_eos: a.exit_on_eos,
                recovery,
                eos_timeout: std::time::Duration::from_secs_f64(a.eos_timeout_s),
            },
            &sinks,
            stats.clone(),
            shutdown_signal(),
            || {
                eprintln!(
                    "ready: recording {}/response and {}/alarm",
                    a.prefix, a.prefix
                );
            },
        ))
        .map_err(classify);
    report_refusals();
    let summary = summary?;
    for s in &summary.streams {
        eprintln!(
            "stream {}: {} samples{}",
            s.id,
            s.samples,
            if s.complete { "" } else { " (INCOMPLETE)" }
        );
        let f = &s.input;
        if f.recoveries + f.gaps > 0 {
            eprintln!(
                "input {}: {:.3} s of data recovered from the publisher's cache in {} run(s), {:.3} s lost in {} gap(s)",
                s.id, f.recovered_s, f.recoveries, f.lost_s, f.gaps
            );
        }
        if f.results_recovered + f.results_gaps > 0 {
            eprintln!(
                "results {}: {} chunk(s) recovered from the solver node's cache, {} results_gap(s) (see the alarms table)",
                s.id, f.results_recovered, f.results_gaps
            );
        }
    }
    for w in &summary.warnings {
        eprintln!("warning: {w}");
    }
    eprintln!(
        "recorded {} stream(s), {} samples, {} alarm(s), {} malformed payload(s) skipped",
        summary.streams.len(),
        stats.samples_solved.load(Ordering::Relaxed),
        summary.alarms,
        summary.malformed
    );
    let faulty: Vec<String> = summary
        .streams
        .iter()
        .filter(|s| !s.complete || s.input.results_gaps > 0)
        .map(|s| s.id.to_string())
        .collect();
    if !faulty.is_empty() && !a.allow_gaps {
        return Err(anyhow::anyhow!(
            "the recording of {} stream(s) is incomplete ({}): results were lost or a stream did not end; its tables say where (results_gap alarms, the incomplete mark). Pass --allow-gaps to exit 0 anyway",
            faulty.len(),
            faulty.join(", ")
        ));
    }
    Ok(())
}
