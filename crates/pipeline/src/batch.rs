//! Many recordings through `simulate`: which files, their names, whether each must run, and
//! running them on several threads.
//!
//! * [`expand_inputs`]: files, folders (every `.csv`, `.parquet`, `.pq` below, hidden
//!   entries skipped) and glob patterns, in a stable order;
//! * [`read_manifest`]: a CSV `file,trial,chair[,start_utc]` naming each recording;
//!   [`name_from_stem`]: `<trial>_<chair>.<ext>` otherwise;
//! * [`fingerprint`] (blake3 of the file's bytes) and [`RunSettings`] (everything besides
//!   the input that decides the outputs, hashed): written into every output file's metadata,
//!   so that [`up_to_date`] can tell a recording whose outputs are complete and current;
//! * [`run_batch`]: recordings on `jobs` threads, each with its own sinks built by
//!   [`crate::runtime::build_sink_list`], each failure kept to its recording.
//!
//! The outputs of a recording do not depend on the number of jobs or on the other
//! recordings: each runs through its own stage and sinks, exactly as a single `simulate`.

use std::io::Read;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use serde::Serialize;
use wheelvib_exposure::AlarmConfig;
use wheelvib_sink::parquet::stream_parts;
use wheelvib_sink::{FanOut, ParquetOptions, ParquetSink, Sink, TableName};
use wheelvib_wire::StreamId;

use crate::config::{ExposureConfig, PipelineFile, SolverConfig};
use crate::runtime::{build_sink_list, stage_config};
use crate::{InputOptions, PipelineError, SimulateSummary, StreamOptions, load_model};

mod inputs;

pub use inputs::{
    ManifestRow, NEW, NamePattern, RECORDING_EXTENSIONS, Recording, check_unique, expand_inputs,
    fingerprint, from_manifest, keys, name_from_stem, read_manifest,
};

/// Everything besides the input file and the model parameters that decides a recording's
/// outputs. Written as TOML into `wheelvib.run_settings`; its hash with the parameters is
/// `wheelvib.params_hash`. The output choices (tables, compression, decimation) are not in
/// it: each file states its own, and they are compared table by table.
#[derive(Debug, Clone, Serialize)]
pub struct RunSettings {
    /// wheelvib's version (a new version may compute different numbers).
    pub wheelvib_version: String,
    /// `road` or the drive mass.
    pub drive: String,
    /// Acceleration input: the rest interval.
    pub rest_s: Option<[f64; 2]>,
    /// Acceleration input: the resampling rate.
    pub resample_hz: Option<f64>,
    /// A logger's file: `blake3:<hex>` of the recording map's text (absent without a map,
    /// so the settings of a run without one are what they were before maps existed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub map: Option<String>,
    /// An events file: `blake3:<hex>` of its bytes (absent without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub events: Option<String>,
    /// `[segments]` (absent when no automatic segment is asked for).
    #[serde(skip_serializing_if = "crate::config::SegmentsSection::is_off")]
    pub segments: crate::config::SegmentsSection,
    /// The recording's start.
    pub start_utc: Option<String>,
    /// `[solver]`.
    pub solver: SolverConfig,
    /// `[exposure]`.
    pub exposure: ExposureConfig,
    /// `[alarms]`.
    pub alarms: AlarmConfig,
}

impl RunSettings {
    /// The settings of a pipeline for one recording.
    pub fn of(p: &PipelineFile, start_utc: Option<&str>) -> Self {
        Self {
            wheelvib_version: env!("CARGO_PKG_VERSION").to_string(),
            drive: p.source.drive.to_string(),
            rest_s: p.source.rest_s,
            resample_hz: p.source.resample_hz,
            map: None,
            events: None,
            segments: p.segments.clone(),
            start_utc: start_utc.map(str::to_string),
            solver: p.solver.clone(),
            exposure: p.exposure.clone(),
            alarms: p.alarms,
        }
    }

    /// The TOML text and `blake3:<hex>` of it followed by the parameters' TOML.
    pub fn text_and_hash(&self, params_toml: &str) -> Result<(String, String), PipelineError> {
        let text = toml::to_string(self).map_err(|e| PipelineError::Internal(e.to_string()))?;
        let mut h = blake3::Hasher::new();
        h.update(text.as_bytes());
        h.update(b"\n[params]\n");
        h.update(params_toml.as_bytes());
        Ok((text, format!("blake3:{}", h.finalize().to_hex())))
    }
}

/// What a recording's outputs are stamped with.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamp {
    /// `wheelvib.input_fingerprint`.
    pub fingerprint: String,
    /// `wheelvib.input_bytes`.
    pub bytes: u64,
    /// `wheelvib.params_hash`.
    pub params_hash: String,
    /// `wheelvib.run_settings`.
    pub run_settings: String,
    /// `wheelvib.start_utc`.
    pub start_utc: Option<String>,
}

impl Stamp {
    /// The `(key, value)` pairs for the stream's metadata.
    pub fn metadata(&self) -> Vec<(String, String)> {
        let mut m = vec![
            (keys::INPUT_FINGERPRINT.into(), self.fingerprint.clone()),
            (keys::INPUT_BYTES.into(), self.bytes.to_string()),
            (keys::PARAMS_HASH.into(), self.params_hash.clone()),
            (keys::RUN_SETTINGS.into(), self.run_settings.clone()),
        ];
        if let Some(s) = &self.start_utc {
            m.push((keys::START_UTC.into(), s.clone()));
        }
        m
    }
}

/// The metadata a table's files must carry for the given output options, besides the stamp:
/// its compression and, for `response`, its decimation.
fn expected_selection(opts: &ParquetOptions, table: TableName) -> Vec<(&'static str, String)> {
    let mut want = vec![(
        "wheelvib.compression",
        if table == TableName::Response {
            opts.response_compression.label()
        } else {
            opts.table_compression.label()
        },
    )];
    if table == TableName::Response {
        match opts.response_decimation {
            None => want.push(("wheelvib.response_decimation", "none".into())),
            Some(d) => {
                want.push(("wheelvib.response_decimation", d.mode.as_str().into()));
                want.push(("wheelvib.response_hz", format!("{:?}", d.hz)));
            }
        }
    }
    want
}

/// Why a recording must run (or `None`: its outputs are complete and current):
/// [`NEW`] when none of its selected tables has a part yet. `segments`: the run gives the
/// recording segments (without, its `segments` table is not expected).
pub fn up_to_date(
    out_dir: &Path,
    id: &StreamId,
    opts: &ParquetOptions,
    stamp: &Stamp,
    segments: bool,
) -> Result<Option<String>, PipelineError> {
    // The `segments` table exists only for a stream with segments.
    let tables = || {
        opts.tables
            .iter()
            .filter(move |t| segments || *t != TableName::Segments)
    };
    let any = tables()
        .map(|t| stream_parts(out_dir, t.as_str(), id).map(|p| !p.is_empty()))
        .collect::<Result<Vec<bool>, _>>()?;
    if !any.contains(&true) {
        return Ok(Some(NEW.into()));
    }
    for table in tables() {
        let parts = stream_parts(out_dir, table.as_str(), id)?;
        let Some(last) = parts.last() else {
            return Ok(Some(format!("no {table} table")));
        };
        if last.get("wheelvib.complete") != Some("true") {
            return Ok(Some(format!("{table} table incomplete")));
        }
        for p in &parts {
            if p.get(keys::INPUT_FINGERPRINT) != Some(stamp.fingerprint.as_str()) {
                return Ok(Some("input changed".into()));
            }
            if p.get(keys::PARAMS_HASH) != Some(stamp.params_hash.as_str()) {
                return Ok(Some("settings or parameters changed".into()));
            }
            for (k, v) in expected_selection(opts, table) {
                if p.get(k) != Some(v.as_str()) {
                    return Ok(Some(format!("{table} table written with other {k}")));
                }
            }
        }
    }
    Ok(None)
}

/// Removes the parts of tables this run does not write whose stamp differs from this run's
/// (they describe another input or other settings); returns the tables cleared.
fn clear_stale(
    out_dir: &Path,
    id: &StreamId,
    opts: &ParquetOptions,
    stamp: &Stamp,
) -> Result<Vec<TableName>, PipelineError> {
    let mut cleared = Vec::new();
    for table in TableName::ALL
        .into_iter()
        .filter(|t| !opts.tables.contains(*t))
    {
        let parts = stream_parts(out_dir, table.as_str(), id)?;
        let current = parts.iter().all(|p| {
            p.get(keys::INPUT_FINGERPRINT) == Some(stamp.fingerprint.as_str())
                && p.get(keys::PARAMS_HASH) == Some(stamp.params_hash.as_str())
        });
        if parts.is_empty() || current {
            continue;
        }
        for p in &parts {
            std::fs::remove_file(&p.path).map_err(|source| wheelvib_sink::SinkError::Io {
                sink: "parquet",
                op: "remove stale part",
                path: p.path.clone(),
                source,
            })?;
        }
        let _ = std::fs::remove_dir(ParquetSink::stream_dir(out_dir, table.as_str(), id));
        cleared.push(table);
    }
    Ok(cleared)
}

/// A recording whose stream has ended, its sinks not yet finished (`run_batch`).
struct Streamed {
    index: usize,
    /// Seconds from its start to the end of its stream.
    stream_s: f64,
    /// The part of its size the progress has counted.
    bytes_seen: u64,
    reason: Option<String>,
    stamp: Stamp,
    fan: FanOut,
    result: Result<SimulateSummary, PipelineError>,
}

/// How `run_batch`'s first step left a recording.
enum Begun {
    /// Settled without a stream: up to date, or failed before it.
    Report(RecordingReport),
    /// Solved into its sinks; the sinks are still to be finished.
    Streamed(Box<Streamed>),
}

/// How a batch runs.
#[derive(Debug, Clone)]
pub struct BatchSettings {
    /// Model, solver, exposure, alarms, drive and sinks (`sinks.parquet_dir` is required),
    /// as a pipeline file holds them; `source.file`, `trial` and `chair` are ignored.
    pub pipeline: PipelineFile,
    /// Recordings processed at once (at least 1).
    pub jobs: usize,
    /// Run recordings whose outputs are complete and current too.
    pub force: bool,
    /// Start no recording after the first failure.
    pub fail_fast: bool,
    /// Read each road recording completely before anything is written (see
    /// [`StreamOptions::validate_first`]).
    pub validate_first: bool,
}

/// How one recording went.
#[derive(Debug)]
pub enum Outcome {
    /// Solved and written.
    Done(SimulateSummary),
    /// Its outputs were complete and current: not run.
    UpToDate,
    /// Failed; nothing of this run of it was written.
    Failed(PipelineError),
    /// Stopped by a signal; nothing of this run of it was written.
    Interrupted,
    /// Not started (a signal, or `fail_fast` after another recording failed).
    NotStarted,
}

impl Outcome {
    /// The word `wheelvib simulate`'s table prints for it (`done`, `up to date`, `FAILED`,
    /// `interrupted`, `not started`).
    pub fn status_word(&self) -> &'static str {
        match self {
            Outcome::Done(_) => "done",
            Outcome::UpToDate => "up to date",
            Outcome::Failed(_) => "FAILED",
            Outcome::Interrupted => "interrupted",
            Outcome::NotStarted => "not started",
        }
    }
}

/// One recording's result.
#[derive(Debug)]
pub struct RecordingReport {
    /// Its place in the list given to [`run_batch`].
    pub index: usize,
    /// What happened.
    pub outcome: Outcome,
    /// Why it ran (`None` for a forced run, or when it did not run).
    pub reason: Option<String>,
    /// Wall time spent on it (s).
    pub seconds: f64,
    /// Tables not written by this run that were removed because they described another
    /// input or other settings.
    pub cleared: Vec<TableName>,
    /// What the sinks said the user should know about a finished run (e.g. that its
    /// weighted metrics are band-limited, not ISO 8041-conforming).
    pub notes: Vec<String>,
}

/// Live counters of a batch, for a progress bar.
#[derive(Debug, Default)]
pub struct BatchProgress {
    /// Recordings finished (done, up to date or failed).
    pub finished: AtomicUsize,
    /// Of those, skipped as up to date.
    pub skipped: AtomicUsize,
    /// Of those, failed.
    pub failed: AtomicUsize,
    /// Samples solved so far (including recordings in progress).
    pub samples: AtomicU64,
    /// Input bytes of the recordings (the work ahead is measured in them).
    pub bytes_total: AtomicU64,
    /// Input bytes done, counting a recording in progress by its fraction of samples.
    pub bytes_done: AtomicU64,
}

/// Rows of a CSV file estimated from its size and its first lines (0 when unknown).
fn estimate_csv_rows(path: &Path, bytes: u64) -> u64 {
    let mut head = vec![0u8; 64 << 10];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    let lines = head[..n].iter().filter(|b| **b == b'\n').count() as u64;
    if lines < 2 {
        return 0;
    }
    bytes * (lines - 1) / n as u64
}

/// Runs `recordings` (already named and checked unique) on `settings.jobs` threads.
/// Fails as a whole only on settings every recording shares (model, stage, sinks): what
/// goes wrong with one recording is in its report. `on_report` is called from the worker
/// threads as each recording ends; `cancel` stops the batch (recordings in progress are
/// aborted, so nothing of them is written).
pub fn run_batch(
    recordings: &[Recording],
    settings: &BatchSettings,
    cancel: &AtomicBool,
    progress: &BatchProgress,
    on_report: &(dyn Fn(&Recording, &RecordingReport) + Sync),
) -> Result<Vec<RecordingReport>, PipelineError> {
    let p = &settings.pipeline;
    p.check_settings()?;
    let out_dir = p
        .sinks
        .parquet_dir
        .clone()
        .ok_or_else(|| PipelineError::Internal("simulate needs a Parquet folder".into()))?;
    let model = Arc::new(load_model(p.model.params.as_deref())?);
    let stage = stage_config(p);
    // Refuse bad settings before anything is written.
    crate::stage::StreamProcessor::new(model.clone(), stage.clone())?;
    let params_toml = model.params().to_toml_string()?;
    let parquet = p.sinks.parquet_options();
    let input = InputOptions {
        resample_hz: p.source.resample_hz,
        map: None,
        events: None,
    };
    // An .rrd (or a live viewer) is rebuilt by every run: nothing is skipped then.
    let skippable = !settings.force && p.sinks.rrd.is_none() && p.sinks.rerun_connect.is_none();
    let sizes: Vec<u64> = recordings
        .iter()
        .map(|r| std::fs::metadata(&r.path).map_or(0, |m| m.len()))
        .collect();
    progress
        .bytes_total
        .store(sizes.iter().sum(), Ordering::Relaxed);

    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let slots: Vec<std::sync::Mutex<Option<RecordingReport>>> = recordings
        .iter()
        .map(|_| std::sync::Mutex::new(None))
        .collect();
    let jobs = settings.jobs.clamp(1, recordings.len().max(1));

    // A recording runs in two steps: `begin` solves it into its sinks and ends the stream;
    // `complete` finishes the sinks (waiting until every file is durable and in place) and
    // reports it, on another thread, while the worker solves the next recording (below).
    let begin = |index: usize| -> Begun {
        let rec = &recordings[index];
        let started = Instant::now();
        let bytes = sizes[index];
        let report = |outcome, reason, cleared| RecordingReport {
            index,
            outcome,
            reason,
            seconds: started.elapsed().as_secs_f64(),
            cleared,
            notes: Vec::new(),
        };
        let map_path = rec.map.as_deref().or(p.source.map.as_deref());
        let map = match crate::map_for(map_path, &rec.path) {
            Ok(m) => m,
            Err(e) => return Begun::Report(report(Outcome::Failed(e), None, Vec::new())),
        };
        let events_path = rec.events.as_deref().or(p.source.events.as_deref());
        let events = match events_path.map(wheelvib_ingest::read_events).transpose() {
            Ok(e) => e.map(Arc::new),
            Err(e) => return Begun::Report(report(Outcome::Failed(e.into()), None, Vec::new())),
        };
        let stamp = (|| {
            let (fingerprint, size) = fingerprint(&rec.path)?;
            let mut settings = RunSettings::of(p, rec.start_utc.as_deref());
            if let Some(m) = map_path {
                settings.map = Some(inputs::fingerprint(m)?.0);
            }
            if let Some(e) = events_path {
                settings.events = Some(inputs::fingerprint(e)?.0);
            }
            let (run_settings, params_hash) = settings.text_and_hash(&params_toml)?;
            Ok::<_, PipelineError>(Stamp {
                fingerprint,
                bytes: size,
                params_hash,
                run_settings,
                start_utc: rec.start_utc.clone(),
            })
        })();
        let stamp = match stamp {
            Ok(s) => s,
            Err(e) => return Begun::Report(report(Outcome::Failed(e), None, Vec::new())),
        };
        let reason = if skippable {
            let segments = events_path.is_some() || !p.segments.detect.is_empty();
            match up_to_date(&out_dir, &rec.id, &parquet, &stamp, segments) {
                Ok(None) => {
                    progress.bytes_done.fetch_add(bytes, Ordering::Relaxed);
                    return Begun::Report(report(Outcome::UpToDate, None, Vec::new()));
                }
                Ok(Some(why)) => Some(why),
                Err(e) => return Begun::Report(report(Outcome::Failed(e), None, Vec::new())),
            }
        } else {
            None
        };
        let csv_rows = if rec
            .path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        {
            estimate_csv_rows(&rec.path, bytes)
        } else {
            0
        };
        let mut fan = FanOut::new();
        match build_sink_list(&p.sinks, &p.alarms, None) {
            Ok(list) => {
                for (s, policy) in list {
                    fan.add(s, policy);
                }
            }
            Err(e) => return Begun::Report(report(Outcome::Failed(e), reason, Vec::new())),
        }
        let opts = StreamOptions {
            input: InputOptions {
                map,
                events,
                ..input.clone()
            },
            validate_first: settings.validate_first,
            metadata: stamp.metadata(),
            cancel: Some(cancel),
        };
        let (mut samples_seen, mut bytes_seen) = (0u64, 0u64);
        let result = crate::simulate_stream(
            &rec.path,
            &rec.id,
            model.clone(),
            stage.clone(),
            &opts,
            &mut fan,
            |n, total| {
                progress
                    .samples
                    .fetch_add(n.saturating_sub(samples_seen), Ordering::Relaxed);
                samples_seen = n;
                let total = if total > 0 { total } else { csv_rows };
                if total > 0 {
                    let b = (bytes as f64 * (n as f64 / total as f64).min(1.0)) as u64;
                    progress
                        .bytes_done
                        .fetch_add(b.saturating_sub(bytes_seen), Ordering::Relaxed);
                    bytes_seen = bytes_seen.max(b);
                }
            },
        );
        Begun::Streamed(Box::new(Streamed {
            index,
            stream_s: started.elapsed().as_secs_f64(),
            bytes_seen,
            reason,
            stamp,
            fan,
            result,
        }))
    };
    let complete = |s: Box<Streamed>| -> RecordingReport {
        let Streamed {
            index,
            stream_s,
            bytes_seen,
            reason,
            stamp,
            mut fan,
            result,
        } = *s;
        let rec = &recordings[index];
        let started = Instant::now();
        let report = |outcome, reason, cleared| RecordingReport {
            index,
            outcome,
            reason,
            seconds: stream_s + started.elapsed().as_secs_f64(),
            cleared,
            notes: Vec::new(),
        };
        // Every file of the recording is in place (or it failed) before it counts as done.
        let finished = fan.finish();
        progress
            .bytes_done
            .fetch_add(sizes[index].saturating_sub(bytes_seen), Ordering::Relaxed);
        let mut notes = Vec::new();
        let outcome = match (result, finished) {
            (Err(PipelineError::Interrupted), _) => Outcome::Interrupted,
            (Err(e), finished) => Outcome::Failed(crate::simulate::sink_stopped(e, finished)),
            (Ok(_), Err(e)) => Outcome::Failed(e.into()),
            (Ok(done), Ok(sinks)) => {
                notes = done.notes.clone();
                notes.extend(crate::runtime::sink_notes(&sinks));
                Outcome::Done(done)
            }
        };
        let cleared = match &outcome {
            Outcome::Done(_) => match clear_stale(&out_dir, &rec.id, &parquet, &stamp) {
                Ok(c) => c,
                Err(e) => return report(Outcome::Failed(e), reason, Vec::new()),
            },
            _ => Vec::new(),
        };
        RecordingReport {
            notes,
            ..report(outcome, reason, cleared)
        }
    };

    // What a worker does with a recording's report: counts it, shows it, keeps it.
    let deliver = |r: RecordingReport| {
        match &r.outcome {
            Outcome::Failed(_) => {
                progress.failed.fetch_add(1, Ordering::Relaxed);
                progress.finished.fetch_add(1, Ordering::Relaxed);
                if settings.fail_fast {
                    stop.store(true, Ordering::Relaxed);
                }
            }
            Outcome::UpToDate => {
                progress.skipped.fetch_add(1, Ordering::Relaxed);
                progress.finished.fetch_add(1, Ordering::Relaxed);
            }
            Outcome::Done(_) => {
                progress.finished.fetch_add(1, Ordering::Relaxed);
            }
            Outcome::Interrupted | Outcome::NotStarted => {}
        }
        let i = r.index;
        on_report(&recordings[i], &r);
        if let Ok(mut slot) = slots[i].lock() {
            *slot = Some(r);
        }
    };

    std::thread::scope(|scope| {
        // Recordings whose streams have ended go to one thread that finishes their sinks
        // (mostly waiting for the disk) and reports them, while the workers solve the next
        // ones. A recording is reported as soon as its files are in place. With `fail_fast`
        // each is finished by its worker, so that no recording starts after a failure; the
        // channel holds at most one recording per worker.
        let (to_complete, completing) = std::sync::mpsc::sync_channel::<Box<Streamed>>(jobs);
        let (complete, deliver) = (&complete, &deliver);
        let completer = std::thread::Builder::new()
            .name("wheelvib-complete".into())
            .spawn_scoped(scope, move || {
                for s in completing {
                    deliver(complete(s));
                }
            });
        let to_complete = completer.is_ok().then_some(to_complete);
        // The first recordings, read while the workers start; a worker taking recording i
        // asks for i + jobs, the next one no worker has yet, so each is asked for once.
        for r in recordings.iter().take(jobs) {
            inputs::read_ahead(&r.path);
        }
        for w in 0..jobs {
            let (next, stop, begin) = (&next, &stop, &begin);
            let to_complete = to_complete.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("wheelvib-job-{w}"))
                .spawn_scoped(scope, move || {
                    loop {
                        if cancel.load(Ordering::Relaxed) || stop.load(Ordering::Relaxed) {
                            return;
                        }
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= recordings.len() {
                            return;
                        }
                        // The disk reads a recording ahead while this one is solved.
                        if let Some(after) = recordings.get(i + jobs) {
                            inputs::read_ahead(&after.path);
                        }
                        match begin(i) {
                            Begun::Report(r) => deliver(r),
                            Begun::Streamed(s) => match &to_complete {
                                Some(tx) if !settings.fail_fast => {
                                    // The completer only stops once every sender is gone.
                                    if let Err(back) = tx.send(s) {
                                        deliver(complete(back.0));
                                    }
                                }
                                _ => deliver(complete(s)),
                            },
                        }
                    }
                });
            if spawned.is_err() {
                // Fewer threads: the others take the work.
                continue;
            }
        }
        // The workers hold the senders that are left: the completer ends after them.
        drop(to_complete);
    });
    Ok(slots
        .into_iter()
        .enumerate()
        .map(|(index, s)| {
            s.into_inner().ok().flatten().unwrap_or(RecordingReport {
                index,
                outcome: Outcome::NotStarted,
                reason: None,
                seconds: 0.0,
                cleared: Vec::new(),
                notes: Vec::new(),
            })
        })
        .collect())
}

#[cfg(test)]
mod tests;
