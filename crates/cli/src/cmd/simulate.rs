//! `wheelvib simulate`: the solver and sinks on recorded files, without Zenoh — one file, or
//! an archive of them on every core.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use wheelvib_pipeline::config::Drive;

use clap::Args;
use indicatif::ProgressBar;
use wheelvib_pipeline::PipelineError;
use wheelvib_pipeline::batch::{
    BatchProgress, BatchSettings, NEW, NamePattern, Outcome, Recording, RecordingReport,
    check_unique, expand_inputs, from_manifest, name_from_stem, read_manifest, run_batch,
};
use wheelvib_pipeline::config::{InitialStateConfig, PipelineFile};
use wheelvib_pipeline::runtime::default_trial;
use wheelvib_sink::{DecimationMode, ParquetCompression, TableSet};
use wheelvib_wire::StreamId;

use crate::cmd::common::{classify, load_alarm_config, shutdown_signal_saying};

/// Arguments of `wheelvib simulate`.
#[derive(Args, Debug)]
#[command(
    after_help = "Writes DIR/response, DIR/windows, DIR/alarms and DIR/exposure as hive-partitioned \
Parquet (DIR/<table>/trial=<T>/chair=<C>/part-00000.parquet); --tables picks among them. One input \
file is validated completely before anything is written; on bad input the exit code is 2 and nothing \
is written.

Many recordings (several inputs, folders, quoted glob patterns, or --manifest): each recording is read \
once and runs on its own (--jobs at a time), with the same outputs as a simulate of it alone. Its trial \
and chair come from the manifest (file,trial,chair[,start_utc][,map]); without one, the trial is the \
file stem and the chair 0 (as for one file), or what --name-pattern matches in the stem \
(e.g. '{trial}_{chair}'). A recording whose outputs are complete and were made from the same input bytes \
with the same settings is skipped (--force runs it again). A bad recording is reported with its file, \
row and column, the others go on, and the exit code is 2 at the end; a fault part-way through a file \
leaves nothing of it written. Ctrl-C stops: recordings in progress are discarded (their earlier \
outputs stay as they were), finished ones are complete; exit code 130.

Acceleration recordings (field trials): `t_s` plus `<mass>_acc_m_s2` or `<mass>_acc_g` columns \
(vertical, up positive, gravity allowed). `--drive MASS` names the channel that drives the model: \
the masses it separates from the road (for `seat`: head ... pelvis) are solved relative to it; every \
other channel is a measured channel, written next to its prediction (`measured_<mass>_acc_m_s2`) and \
compared per window. Each channel's constant (gravity, sensor bias) is removed by subtracting its \
record mean, or its mean over `--rest-s A:B`. Irregular timestamps are resampled onto a uniform grid \
(the median period, or `--resample-hz`). A logger's own layout (its column names, time in ms, epoch or \
time of day, `;` and decimal commas, triaxial sensors in their own frame) is read through a recording \
map, `--map FILE` (`wheelvib inspect FILE --write-map MAP` writes one). See docs/inputs.md and docs/analytics.md (Reprocessing an \
archive)."
)]
pub struct SimulateArgs {
    /// Recordings (CSV or Parquet): files, folders (every .csv, .parquet and .pq below) or
    /// quoted glob patterns. Road recordings have `t_s` plus `front_m`/`rear_m` or `road_m`
    /// [+ `speed_m_s`]; acceleration recordings (with `--drive`) `<mass>_acc_m_s2` / `_acc_g`.
    pub inputs: Vec<PathBuf>,
    /// A CSV naming the recordings: columns `file`, `trial`, `chair` and optionally
    /// `start_utc` (RFC 3339 or YYYY-MM-DD: the day `wheelvib exposure` puts it on). Relative
    /// files are relative to the manifest. With inputs, only those files (which must be
    /// listed) are run.
    #[arg(long, value_name = "FILE")]
    pub manifest: Option<PathBuf>,
    /// Drive the model at this mass with its measured acceleration (`seat`, `suspension`, `pelvis`,
    /// `back`), or `road` (the default) for a road recording.
    #[arg(long, default_value = "road")]
    pub drive: String,
    /// Acceleration input: remove each channel's mean over this rest interval `A:B` (s) instead of
    /// the record's mean.
    #[arg(long, value_name = "A:B", value_parser = parse_rest)]
    pub rest_s: Option<(f64, f64)>,
    /// Acceleration input: resample onto this rate (Hz) instead of the median sampling period
    /// (anti-aliased when it lowers the rate).
    #[arg(long)]
    pub resample_hz: Option<f64>,
    /// Read the recordings through this recording map (TOML: time column and unit, CSV
    /// dialect, sensors with mass, columns, unit, orientation; docs/inputs.md). A
    /// manifest's `map` column overrides it per recording.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// An events file (CSV): `start_s,end_s,label` (seconds from the recording's first
    /// sample, whatever its time column holds) or `start_utc,end_utc,label` (RFC 3339 UTC,
    /// for a recording with absolute time); other columns are tags (`surface`, `speed`).
    /// Each event becomes a segment with rows in the `segments` table (its a_w, MTVV, VDV,
    /// crest factor and peak strain per exposure location). Events past the recording's
    /// ends are cut with a note; one wholly outside it, or a bad row, exits 2 naming the
    /// row. A manifest's `events` column overrides it per recording (docs/inputs.md).
    #[arg(long, value_name = "FILE")]
    pub events: Option<PathBuf>,
    /// Automatic segments written to the `segments` table, comma-separated: `rest` (the
    /// chair still: a low running r.m.s. of the weighted seat acceleration for a while),
    /// `shock` (a peak above a level, with its surroundings), `ride` (what lies between).
    /// The thresholds are the `[segments]` keys of a --metrics file (docs/outputs.md).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub segments: Vec<String>,
    /// Distance segments: cut each recording with GPS (a map's `[gps]`, or `lat_deg` /
    /// `lon_deg` columns) every M metres travelled along its fixes, a `distance` segment
    /// each (tags `from_m`, `to_m`), for mapping a route piece by piece
    /// (`exposure --geojson`).
    #[arg(long, value_name = "M")]
    pub segment_m: Option<f64>,
    /// Several inputs without a manifest: name each stream from its file stem with this
    /// template of `{trial}`, `{chair}` and literal text, e.g. '{trial}_{chair}' (default:
    /// the stem is the trial, the chair is 0).
    #[arg(long, value_name = "TEMPLATE")]
    pub name_pattern: Option<String>,
    /// Output folder for the Parquet tables.
    #[arg(long)]
    pub out: PathBuf,
    /// Parquet tables to write, comma-separated: response, windows, alarms, exposure, spectra (or `all`).
    /// `wheelvib exposure` needs `exposure`; `windows` adds peak strain and time above the
    /// values, `alarms` the alarm counts.
    #[arg(long, default_value = "all", value_name = "LIST", value_parser = parse_tables)]
    pub tables: TableSet,
    /// Write the response table at this rate (Hz) instead of every sample: one row per bucket
    /// of round(fs / HZ) samples (see --response-decimation).
    #[arg(long, value_name = "HZ")]
    pub response_hz: Option<f64>,
    /// What a decimated response row holds: `peak` (per bucket, every column's value of
    /// largest magnitude with its sign: no peak is lost) or `sample` (the bucket's first
    /// sample, every column at the same instant).
    #[arg(long, default_value = "peak", value_parser = parse_mode)]
    pub response_decimation: DecimationMode,
    /// Page compression of every table: none, zstd (level 1), zstd(N) or lz4. Default: the
    /// response table uncompressed, windows/alarms/exposure zstd level 1.
    #[arg(long, value_parser = parse_compression)]
    pub compression: Option<ParquetCompression>,
    /// Recordings processed at once (default: the number of cores). The outputs do not
    /// depend on it.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Run recordings whose outputs are already complete and current.
    #[arg(long)]
    pub force: bool,
    /// Start no further recording after the first that fails (those running finish).
    #[arg(long)]
    pub fail_fast: bool,
    /// No progress bar, no per-recording lines, no table: only failures and errors.
    #[arg(long, short)]
    pub quiet: bool,
    /// Model parameter file (TOML); default: the paper's values.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Window length in seconds (one `windows` row per window; the response does not depend on it).
    #[arg(long, default_value_t = 1.0)]
    pub window_s: f64,
    /// Also write a Rerun recording (.rrd) to this file (one input only; it is written on every
    /// run, so nothing is skipped).
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Trial name, for one input file (default: the input file's stem).
    #[arg(long)]
    pub trial: Option<String>,
    /// Chair name, for one input file (default `0`).
    #[arg(long)]
    pub chair: Option<String>,
    /// Start time of one input file (RFC 3339 or YYYY-MM-DD), written as `wheelvib.start_utc`
    /// for `wheelvib exposure`'s days.
    #[arg(long, value_name = "TIME")]
    pub start_utc: Option<String>,
    /// Start at rest at zero instead of static equilibrium on the first road sample.
    #[arg(long)]
    pub at_rest: bool,
    /// Alarm thresholds (a TOML file with the keys of a pipeline file's `[alarms]` table).
    #[arg(long)]
    pub alarms: Option<PathBuf>,
    /// Exposure metrics settings: a TOML file with a pipeline file's `[exposure]` axis keys
    /// (`x`, `y`, `z`, `[exposure.at.<mass>]`, `spectra`) and `[occupant]` (ISO 2631-5),
    /// e.g. `[occupant]\nsex = "male"\nage_years = 20\nyears = 20\ndays_per_year = 120`.
    /// Locations come from --locations and --alarm-locations.
    #[arg(long, value_name = "FILE")]
    pub metrics: Option<PathBuf>,
    /// Masses that get ISO 2631-1 exposure metrics.
    #[arg(long, value_delimiter = ',', default_value = "seat,head,pelvis")]
    pub locations: Vec<String>,
    /// Masses whose running VDV and projected A(8) raise alarms (EU values apply at the seat).
    #[arg(long, value_delimiter = ',', default_value = "seat")]
    pub alarm_locations: Vec<String>,
    /// Dashboard rate for the .rrd scalars (Hz); Parquet is full rate unless --response-hz.
    #[arg(long, default_value_t = 100.0)]
    pub rerun_hz: f64,
}

fn parse_tables(s: &str) -> Result<TableSet, String> {
    s.parse()
}
fn parse_mode(s: &str) -> Result<DecimationMode, String> {
    s.parse()
}
fn parse_compression(s: &str) -> Result<ParquetCompression, String> {
    s.parse()
}

/// The settings as a pipeline file's sections: `simulate` runs the stage and sinks that
/// `run` builds from the same sections.
fn pipeline(a: &SimulateArgs) -> anyhow::Result<PipelineFile> {
    let mut p = PipelineFile::from_toml_str(
        "[source]\nkind = \"replay\"\nfile = \"simulate\"\n",
        "simulate",
    )
    .map_err(classify)?;
    p.model.params = a.params.clone();
    p.solver.window_s = a.window_s;
    p.solver.initial_state = if a.at_rest {
        InitialStateConfig::Rest
    } else {
        InitialStateConfig::Equilibrium
    };
    p.exposure.locations = a.locations.clone();
    p.exposure.alarm_locations = a.alarm_locations.clone();
    p.alarms = load_alarm_config(a.alarms.as_deref())?;
    if let Some(path) = &a.metrics {
        crate::cmd::common::load_metrics(path, &mut p)?;
    }
    p.source.drive = a
        .drive
        .parse()
        .map_err(|e| crate::exit::bad_input(format!("--drive {:?}: {e}", a.drive)))?;
    if let (Some(m), "road") = (&a.map, a.drive.as_str()) {
        // A map names the sensors' masses: one sensor drives the model at its mass.
        let map = wheelvib_ingest::RecordingMap::load(m).map_err(crate::exit::bad_input)?;
        match map.sensors.as_slice() {
            [one] => p.source.drive = Drive::Mass(one.mass.clone()),
            many => {
                return Err(crate::exit::bad_input(format!(
                    "--map {}: its sensors are on {}: say which drives the model with --drive MASS",
                    m.display(),
                    many.iter()
                        .map(|s| s.mass.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        }
    }
    p.source.rest_s = a.rest_s.map(|(from, to)| [from, to]);
    p.source.resample_hz = a.resample_hz;
    p.source.map = a.map.clone();
    p.source.events = a.events.clone();
    if !a.segments.is_empty() {
        p.segments.detect = a.segments.clone();
    }
    if a.segment_m.is_some() {
        p.segments.segment_m = a.segment_m;
    }
    p.sinks.parquet_dir = Some(a.out.clone());
    p.sinks.rrd = a.rrd.clone();
    p.sinks.rerun_hz = a.rerun_hz;
    p.sinks.parquet_tables = a.tables;
    p.sinks.parquet_compression = a.compression;
    p.sinks.parquet_response_hz = a.response_hz;
    p.sinks.parquet_response_decimation = a.response_decimation;
    p.check_settings().map_err(classify)?;
    if p.source.drive.is_road() && (a.rest_s.is_some() || a.resample_hz.is_some()) {
        return Err(crate::exit::bad_input(
            "--rest-s and --resample-hz apply to acceleration recordings: add --drive MASS",
        ));
    }
    Ok(p)
}

fn check_start(s: &str) -> Result<(), String> {
    wheelvib_analytics::Date::parse(s, "start_utc")
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// True when the command line names exactly one file (not a folder, pattern or manifest).
fn single_file(a: &SimulateArgs) -> bool {
    a.manifest.is_none()
        && a.inputs.len() == 1
        && !a.inputs[0].is_dir()
        && (a.inputs[0].exists() || !a.inputs[0].to_string_lossy().contains(['*', '?', '[']))
}

/// The recordings the command line names.
fn recordings(a: &SimulateArgs, single: bool) -> anyhow::Result<Vec<Recording>> {
    let pattern = a
        .name_pattern
        .as_deref()
        .map(NamePattern::parse)
        .transpose()
        .map_err(classify)?;
    if single {
        let path = a.inputs[0].clone();
        // The same rule as a batch: the pattern's names, or the stem and chair 0; --trial
        // and --chair win.
        let named = match &pattern {
            Some(p) => Some(name_from_stem(&path, Some(p)).map_err(classify)?),
            None => None,
        };
        let trial = a.trial.clone().unwrap_or_else(|| {
            named
                .as_ref()
                .map_or_else(|| default_trial(&path), |n| n.trial.clone())
        });
        let chair = a.chair.clone().unwrap_or_else(|| {
            named
                .as_ref()
                .map_or_else(|| "0".into(), |n| n.chair.clone())
        });
        let id = StreamId::new(&trial, &chair).map_err(crate::exit::bad_input)?;
        if let Some(s) = &a.start_utc {
            check_start(s).map_err(|e| crate::exit::bad_input(format!("--start-utc: {e}")))?;
        }
        return Ok(vec![Recording {
            path,
            id,
            start_utc: a.start_utc.clone(),
            map: None,
            events: None,
        }]);
    }
    for (flag, given) in [
        ("--trial", a.trial.is_some()),
        ("--chair", a.chair.is_some()),
        ("--start-utc", a.start_utc.is_some()),
    ] {
        if given {
            return Err(crate::exit::bad_input(format!(
                "{flag} names one input file; for several, name the files <trial>_<chair>.<ext> \
                 or give a --manifest CSV (file,trial,chair[,start_utc][,map])"
            )));
        }
    }
    if a.manifest.is_none() && a.inputs.is_empty() {
        return Err(crate::exit::bad_input(
            "no input: give recording files, folders or patterns, or --manifest FILE",
        ));
    }
    let recs = match &a.manifest {
        Some(m) => {
            let rows = read_manifest(m, check_start).map_err(classify)?;
            let selected = if a.inputs.is_empty() {
                None
            } else {
                Some(expand_inputs(&a.inputs).map_err(classify)?)
            };
            from_manifest(rows, m, selected).map_err(classify)?
        }
        None => expand_inputs(&a.inputs)
            .map_err(classify)?
            .into_iter()
            .map(|path| {
                let id = name_from_stem(&path, pattern.as_ref())?;
                Ok(Recording {
                    path,
                    id,
                    start_utc: None,
                    map: None,
                    events: None,
                })
            })
            .collect::<Result<Vec<_>, PipelineError>>()
            .map_err(classify)?,
    };
    check_unique(&recs).map_err(classify)?;
    if a.rrd.is_some() && recs.len() > 1 {
        return Err(crate::exit::bad_input(format!(
            "--rrd takes one recording ({} given): a dashboard of an archive would hold every sample of it",
            recs.len()
        )));
    }
    Ok(recs)
}

/// Sets `cancel` on Ctrl-C or SIGTERM; a second signal exits at once (only hidden
/// temporaries can be left then).
fn watch_signals(cancel: Arc<AtomicBool>, quiet: bool) {
    let spawned = std::thread::Builder::new()
        .name("wheelvib-signals".into())
        .spawn(move || {
            let Ok(rt) = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            else {
                return;
            };
            rt.block_on(async {
                // Only the first signal reaches here: a second exits at once (130).
                let message = (!quiet).then_some(
                    "interrupted: no new recording starts, those in progress are discarded \
                     (their earlier outputs stay as they were); Ctrl-C again to quit at once",
                );
                shutdown_signal_saying(message).await;
                cancel.store(true, Ordering::SeqCst);
                // Keep the listener (and its second-signal exit) alive until the process ends.
                std::future::pending::<()>().await;
            });
        });
    // Without the watcher a signal ends the process the default way (hidden temporaries only).
    drop(spawned);
}

fn bar(total_bytes: u64, quiet: bool) -> ProgressBar {
    crate::cmd::common::progress_bar(
        Some(total_bytes.max(1)),
        "[{elapsed_precise}] {wide_bar} {msg}, eta {eta}",
        quiet,
    )
}

fn rate(samples: u64, secs: f64) -> String {
    let r = samples as f64 / secs.max(1e-9);
    if r >= 1e6 {
        format!("{:.2} M samples/s", r / 1e6)
    } else if r >= 1e3 {
        format!("{:.0} k samples/s", r / 1e3)
    } else {
        format!("{r:.0} samples/s")
    }
}

/// One line about a finished recording.
fn line(rec: &Recording, r: &RecordingReport) -> String {
    let what = match &r.outcome {
        Outcome::Done(d) => format!(
            "{} samples, {} windows, {} alarm(s) in {:.2} s{}",
            d.samples,
            d.windows,
            d.alarms,
            r.seconds,
            r.reason
                .as_deref()
                .filter(|w| *w != NEW)
                .map(|w| format!(" ({w})"))
                .unwrap_or_default()
        ),
        Outcome::UpToDate => "same input and settings".into(),
        Outcome::Failed(e) => format!("{e}"),
        Outcome::Interrupted | Outcome::NotStarted => String::new(),
    };
    format!(
        "{} {} ({}){}{}",
        r.outcome.status_word(),
        rec.path.display(),
        rec.id,
        if what.is_empty() { "" } else { ": " },
        what
    )
}

/// Runs `wheelvib simulate`.
pub fn run(a: SimulateArgs) -> anyhow::Result<()> {
    let single = single_file(&a);
    let p = pipeline(&a)?;
    let recs = recordings(&a, single)?;
    let jobs = match a.jobs {
        Some(0) => return Err(crate::exit::bad_input("--jobs must be at least 1")),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let settings = BatchSettings {
        pipeline: p,
        jobs,
        force: a.force,
        fail_fast: a.fail_fast,
        validate_first: single,
    };
    let cancel = Arc::new(AtomicBool::new(false));
    watch_signals(cancel.clone(), a.quiet);
    let progress = BatchProgress::default();
    let total_bytes: u64 = recs
        .iter()
        .map(|r| std::fs::metadata(&r.path).map_or(0, |m| m.len()))
        .sum();
    let bar = bar(total_bytes, a.quiet);
    let log_lines = !a.quiet && !single && bar.is_hidden();
    let n = recs.len();
    let started = Instant::now();
    let done_flag = AtomicBool::new(false);
    let printed = Mutex::new(0usize);
    let on_report = |rec: &Recording, r: &RecordingReport| {
        let failed = matches!(r.outcome, Outcome::Failed(_));
        if single || !(log_lines || failed) || a.quiet && !failed {
            return;
        }
        let k = printed.lock().map(|mut k| {
            *k += 1;
            *k
        });
        let text = format!("[{}/{n}] {}", k.unwrap_or(0), line(rec, r));
        if bar.is_hidden() {
            eprintln!("{text}");
        } else {
            bar.println(text);
        }
    };
    let result = std::thread::scope(|scope| {
        let ticker = scope.spawn(|| {
            while !done_flag.load(Ordering::Relaxed) {
                let secs = started.elapsed().as_secs_f64();
                let samples = progress.samples.load(Ordering::Relaxed);
                bar.set_length(progress.bytes_total.load(Ordering::Relaxed).max(1));
                bar.set_position(progress.bytes_done.load(Ordering::Relaxed));
                let skipped = progress.skipped.load(Ordering::Relaxed);
                let failed = progress.failed.load(Ordering::Relaxed);
                let mut notes = Vec::new();
                if skipped > 0 {
                    notes.push(format!("{skipped} up to date"));
                }
                if failed > 0 {
                    notes.push(format!("{failed} failed"));
                }
                bar.set_message(format!(
                    "{}/{n} recordings{}, {}",
                    progress.finished.load(Ordering::Relaxed),
                    if notes.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", notes.join(", "))
                    },
                    rate(samples, secs)
                ));
                std::thread::park_timeout(Duration::from_millis(200));
            }
        });
        let r = run_batch(&recs, &settings, &cancel, &progress, &on_report);
        done_flag.store(true, Ordering::Relaxed);
        // Wake the bar's thread now rather than at its next tick.
        ticker.thread().unpark();
        r
    });
    bar.finish_and_clear();
    let reports = result.map_err(classify)?;
    let secs = started.elapsed().as_secs_f64();
    if single {
        return finish_single(&a, &recs[0], reports);
    }
    if !a.quiet {
        crate::cmd::common::emit(&table(&recs, &reports))?;
    }
    summarize(&a, &recs, &reports, secs)
}

/// One input: the line `simulate` always printed, or the error itself.
fn finish_single(
    a: &SimulateArgs,
    rec: &Recording,
    reports: Vec<RecordingReport>,
) -> anyhow::Result<()> {
    let Some(r) = reports.into_iter().next() else {
        return Err(anyhow::anyhow!("no report"));
    };
    match r.outcome {
        Outcome::Done(done) => {
            if !a.quiet {
                eprintln!(
                    "simulated {} samples in {} windows of {} ({}); {} alarm(s); Parquet in {}{}",
                    done.samples,
                    done.windows,
                    rec.path.display(),
                    rec.id,
                    done.alarms,
                    a.out.display(),
                    a.rrd
                        .as_ref()
                        .map(|r| format!(", Rerun in {}", r.display()))
                        .unwrap_or_default()
                );
                // E.g. weighted metrics band-limited by a low sampling rate.
                for n in &r.notes {
                    eprintln!("note: {n}");
                }
            }
            Ok(())
        }
        Outcome::UpToDate => {
            if !a.quiet {
                eprintln!(
                    "up to date: {} ({}) in {}: made from the same input bytes with the same settings (--force runs it again)",
                    rec.path.display(),
                    rec.id,
                    a.out.display()
                );
            }
            Ok(())
        }
        Outcome::Failed(e) => Err(classify(e)),
        Outcome::Interrupted | Outcome::NotStarted => {
            Err(anyhow::Error::new(crate::exit::Interrupted(format!(
                "interrupted: nothing of {} was written",
                rec.path.display()
            ))))
        }
    }
}

/// The per-recording table (stdout).
fn table(recs: &[Recording], reports: &[RecordingReport]) -> String {
    let rows: Vec<[String; 8]> = reports
        .iter()
        .map(|r| {
            let rec = &recs[r.index];
            let (samples, windows, alarms) = match &r.outcome {
                Outcome::Done(d) => (
                    d.samples.to_string(),
                    d.windows.to_string(),
                    d.alarms.to_string(),
                ),
                _ => ("-".into(), "-".into(), "-".into()),
            };
            let mut note = match &r.outcome {
                // Its cause was printed on stderr when it failed.
                Outcome::Failed(_) => "(cause on stderr)".to_string(),
                _ => r.reason.clone().filter(|w| w != NEW).unwrap_or_default(),
            };
            if !r.cleared.is_empty() {
                let t: Vec<&str> = r.cleared.iter().map(|t| t.as_str()).collect();
                note = format!(
                    "{note}{}removed stale {}",
                    if note.is_empty() { "" } else { "; " },
                    t.join(", ")
                );
            }
            [
                r.outcome.status_word().to_string(),
                rec.id.trial.clone(),
                rec.id.chair.clone(),
                samples,
                windows,
                alarms,
                if matches!(r.outcome, Outcome::Done(_) | Outcome::Failed(_)) {
                    format!("{:.2}", r.seconds)
                } else {
                    "-".into()
                },
                format!(
                    "{}{}",
                    rec.path.display(),
                    if note.is_empty() {
                        String::new()
                    } else {
                        format!("  {note}")
                    }
                ),
            ]
        })
        .collect();
    let header = [
        "status", "trial", "chair", "samples", "windows", "alarms", "s", "file",
    ];
    let mut width = header.map(str::len);
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r.iter()).take(7) {
            *w = (*w).max(c.chars().count());
        }
    }
    let fmt = |cells: &[String]| -> String {
        let mut s = String::new();
        for (i, c) in cells.iter().enumerate() {
            if i == 7 {
                s.push_str(c);
            } else if (3..7).contains(&i) {
                s.push_str(&format!("{c:>w$}  ", w = width[i]));
            } else {
                s.push_str(&format!("{c:<w$}  ", w = width[i]));
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = fmt(&header.map(str::to_string));
    for r in &rows {
        out.push_str(&fmt(r));
    }
    out
}

/// The summary line, the failures, and the exit code.
fn summarize(
    a: &SimulateArgs,
    recs: &[Recording],
    reports: &[RecordingReport],
    secs: f64,
) -> anyhow::Result<()> {
    let count = |f: fn(&Outcome) -> bool| reports.iter().filter(|r| f(&r.outcome)).count();
    let done = count(|o| matches!(o, Outcome::Done(_)));
    let skipped = count(|o| matches!(o, Outcome::UpToDate));
    let failed = count(|o| matches!(o, Outcome::Failed(_)));
    let interrupted = count(|o| matches!(o, Outcome::Interrupted));
    let not_started = count(|o| matches!(o, Outcome::NotStarted));
    let samples: u64 = reports
        .iter()
        .map(|r| match &r.outcome {
            Outcome::Done(d) => d.samples,
            _ => 0,
        })
        .sum();
    if !a.quiet {
        eprintln!(
            "{} recording(s): {done} done, {skipped} up to date, {failed} failed{}{}; {samples} samples in {secs:.2} s ({}); Parquet in {}",
            recs.len(),
            if interrupted > 0 {
                format!(", {interrupted} interrupted")
            } else {
                String::new()
            },
            if not_started > 0 {
                format!(", {not_started} not started")
            } else {
                String::new()
            },
            rate(samples, secs),
            a.out.display()
        );
        for r in reports {
            for n in &r.notes {
                eprintln!("note: {}: {n}", recs[r.index].path.display());
            }
        }
    }
    if failed > 0 {
        let mut all_bad_input = true;
        let mut names = Vec::new();
        for r in reports {
            if let Outcome::Failed(e) = &r.outcome {
                all_bad_input &= e.is_bad_input();
                names.push(recs[r.index].path.display().to_string());
            }
        }
        let message = format!(
            "{failed} of {} recording(s) failed: {} (causes above); the other outputs are complete",
            recs.len(),
            names.join(", ")
        );
        return Err(if all_bad_input {
            crate::exit::bad_input(message)
        } else {
            anyhow::anyhow!(message)
        });
    }
    if interrupted + not_started > 0 {
        return Err(anyhow::Error::new(crate::exit::Interrupted(format!(
            "interrupted: {} recording(s) not done; the {done} done are complete, run again to resume",
            interrupted + not_started
        ))));
    }
    Ok(())
}

/// Parses `A:B` (seconds) for `--rest-s`.
pub fn parse_rest(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("expected A:B in seconds, got {s:?}"))?;
    let num = |x: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("{x:?} is not a number of seconds"))
    };
    let (a, b) = (num(a)?, num(b)?);
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(format!("the rest interval {a}:{b} must have A < B"));
    }
    Ok((a, b))
}
