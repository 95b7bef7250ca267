//! `wheelvib simulate`: the solver and sinks on one recorded file, without Zenoh.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::Args;
use wheelvib_pipeline::config::InitialStateConfig;
use wheelvib_pipeline::runtime::default_trial;
use wheelvib_pipeline::stage::StageConfig;
use wheelvib_sink::{FanOut, OnError, ParquetOptions, ParquetSink, RerunOptions, RerunSink};
use wheelvib_wire::StreamId;

use crate::cmd::common::{Progress, load_alarm_config, pipeline_error};

/// Arguments of `wheelvib simulate`.
#[derive(Args, Debug)]
#[command(
    after_help = "Writes DIR/response, DIR/windows, DIR/alarms and DIR/exposure as hive-partitioned \
Parquet (DIR/<table>/trial=<T>/chair=<C>/part-00000.parquet). The input is validated completely \
before anything is written; on bad input the exit code is 2 and nothing is written."
)]
pub struct SimulateArgs {
    /// Recorded road excitation (CSV or Parquet): `t_s` plus `front_m`/`rear_m` or `road_m` [+ `speed_m_s`].
    pub input: PathBuf,
    /// Output folder for the Parquet tables.
    #[arg(long)]
    pub out: PathBuf,
    /// Model parameter file (TOML); default: the paper's values.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Window length in seconds (one `windows` row per window; the response does not depend on it).
    #[arg(long, default_value_t = 1.0)]
    pub window_s: f64,
    /// Also write a Rerun recording (.rrd) to this file.
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Trial name (default: the input file's stem).
    #[arg(long)]
    pub trial: Option<String>,
    /// Chair name.
    #[arg(long, default_value = "0")]
    pub chair: String,
    /// Start at rest at zero instead of static equilibrium on the first road sample.
    #[arg(long)]
    pub at_rest: bool,
    /// Alarm thresholds (a TOML file with the keys of a pipeline file's `[alarms]` table).
    #[arg(long)]
    pub alarms: Option<PathBuf>,
    /// Masses that get ISO 2631-1 exposure metrics.
    #[arg(long, value_delimiter = ',', default_value = "seat,head,pelvis")]
    pub locations: Vec<String>,
    /// Masses whose running VDV and projected A(8) raise alarms (EU values apply at the seat).
    #[arg(long, value_delimiter = ',', default_value = "seat")]
    pub alarm_locations: Vec<String>,
    /// Dashboard rate for the .rrd scalars (Hz); Parquet is always full rate.
    #[arg(long, default_value_t = 100.0)]
    pub rerun_hz: f64,
}

/// Runs `wheelvib simulate`.
pub fn run(a: SimulateArgs) -> anyhow::Result<()> {
    if !(a.window_s.is_finite() && a.window_s > 0.0) {
        return Err(crate::exit::bad_input(format!(
            "--window-s must be a positive number, got {}",
            a.window_s
        )));
    }
    let trial = a.trial.clone().unwrap_or_else(|| default_trial(&a.input));
    let id = StreamId::new(&trial, &a.chair).map_err(crate::exit::bad_input)?;
    let model =
        Arc::new(wheelvib_pipeline::load_model(a.params.as_deref()).map_err(pipeline_error)?);
    let alarms = load_alarm_config(a.alarms.as_deref())?;
    let stage = StageConfig {
        window_s: a.window_s,
        initial_state: if a.at_rest {
            InitialStateConfig::Rest
        } else {
            InitialStateConfig::Equilibrium
        },
        locations: a.locations.clone(),
        alarm_locations: a.alarm_locations.clone(),
        alarms,
    };
    // Validate before creating any output.
    let summary = wheelvib_ingest::validate(&a.input).map_err(|e| pipeline_error(e.into()))?;
    for note in &summary.ignored_columns {
        eprintln!(
            "note: {}: column {note:?} is not used and was ignored",
            a.input.display()
        );
    }
    let mut fan = FanOut::new();
    fan.add(
        Box::new(ParquetSink::new(&a.out, ParquetOptions::default())),
        OnError::Stop,
    );
    if let Some(rrd) = &a.rrd {
        let opts = RerunOptions {
            decimate_to_hz: a.rerun_hz,
            alarms,
            ..RerunOptions::default()
        };
        fan.add(
            Box::new(RerunSink::to_file(rrd, opts).context("cannot create the Rerun sink")?),
            OnError::Stop,
        );
    }
    let progress = Progress::samples(summary.rows, "solving");
    let done = wheelvib_pipeline::simulate(&a.input, &id, model, stage, &mut fan, |n, _| {
        progress.set(n)
    })
    .map_err(pipeline_error)?;
    progress.finish();
    eprintln!(
        "simulated {} samples in {} windows of {} ({id}); {} alarm(s); Parquet in {}{}",
        done.samples,
        done.windows,
        a.input.display(),
        done.alarms,
        a.out.display(),
        a.rrd
            .as_ref()
            .map(|r| format!(", Rerun in {}", r.display()))
            .unwrap_or_default()
    );
    Ok(())
}
