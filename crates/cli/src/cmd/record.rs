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
(and optionally a .rrd). The windows and exposure tables stay with the solver node."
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
    let stats = Arc::new(RunStats::default());
    let rt = crate::cmd::common::runtime()?;
    let summary = rt
        .block_on(wheelvib_pipeline::record::record(
            &zenoh,
            &a.prefix,
            &sinks,
            a.exit_on_eos,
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
    Ok(())
}
