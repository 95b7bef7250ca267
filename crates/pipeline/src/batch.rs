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

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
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

/// File extensions taken as recordings when a folder is given.
pub const RECORDING_EXTENSIONS: [&str; 3] = ["csv", "parquet", "pq"];

/// Metadata keys of every output file written by `simulate`.
pub mod keys {
    /// `blake3:<hex>` of the input file's bytes.
    pub const INPUT_FINGERPRINT: &str = "wheelvib.input_fingerprint";
    /// Size of the input file in bytes.
    pub const INPUT_BYTES: &str = "wheelvib.input_bytes";
    /// `blake3:<hex>` of [`RUN_SETTINGS`] and the model parameters.
    pub const PARAMS_HASH: &str = "wheelvib.params_hash";
    /// The settings hashed, as TOML (see [`super::RunSettings`]).
    pub const RUN_SETTINGS: &str = "wheelvib.run_settings";
    /// The recording's start time (from a manifest or `--start-utc`).
    pub const START_UTC: &str = "wheelvib.start_utc";
}

/// The reason [`up_to_date`] gives for a recording with no outputs yet.
pub const NEW: &str = "new";

/// One recording to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// Its stream.
    pub id: StreamId,
    /// When it started (RFC 3339 or `YYYY-MM-DD`), for `wheelvib exposure`'s days.
    pub start_utc: Option<String>,
}

fn inputs_error(message: String) -> PipelineError {
    PipelineError::Inputs(message)
}

fn is_recording(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| RECORDING_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

fn hidden(p: &Path) -> bool {
    p.file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with('.'))
}

/// Every recording below a folder, sorted, hidden files and folders skipped.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PipelineError> {
    let rd = std::fs::read_dir(dir).map_err(|source| wheelvib_ingest::IngestError::Io {
        path: dir.into(),
        source,
    })?;
    let mut entries: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if hidden(&p) {
            continue;
        }
        if p.is_dir() {
            walk(&p, out)?;
        } else if is_recording(&p) {
            out.push(p);
        }
    }
    Ok(())
}

/// The recordings the inputs name, in order, each once: a file as given; a folder: every
/// `.csv`, `.parquet` and `.pq` file below it (sorted, hidden entries skipped); a pattern
/// with `*`, `?` or `[` that is not an existing path: its matches (sorted). A folder or
/// pattern with no recording, or a file that does not exist, is an error naming it.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, PipelineError> {
    let mut out: Vec<PathBuf> = Vec::new();
    for input in inputs {
        let before = out.len();
        let text = input.to_string_lossy();
        if input.is_dir() {
            walk(input, &mut out)?;
        } else if input.exists() {
            out.push(input.clone());
            continue;
        } else if text.contains(['*', '?', '[']) {
            let paths = glob::glob(&text).map_err(|e| {
                inputs_error(format!("input pattern {text:?}: {} (at {})", e.msg, e.pos))
            })?;
            let mut found: Vec<PathBuf> = Vec::new();
            for p in paths {
                let p = p.map_err(|e| inputs_error(format!("input pattern {text:?}: {e}")))?;
                if p.is_dir() {
                    walk(&p, &mut found)?;
                } else if is_recording(&p) && !hidden(&p) {
                    found.push(p);
                }
            }
            found.sort();
            out.extend(found);
        } else {
            return Err(wheelvib_ingest::IngestError::Io {
                path: input.clone(),
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            }
            .into());
        }
        if out.len() == before {
            return Err(inputs_error(format!(
                "{}: no recording ({}) found",
                input.display(),
                RECORDING_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
            )));
        }
    }
    // Each file once, at its first place.
    let mut seen = std::collections::BTreeSet::new();
    out.retain(|p| seen.insert(canonical(p)));
    Ok(out)
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// The stream of a recording named `<trial>_<chair>.<ext>`: the stem split at its last
/// `_`, both parts made of `A-Z a-z 0-9 _ -`.
pub fn name_from_stem(path: &Path) -> Result<StreamId, PipelineError> {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let bad = |why: String| {
        inputs_error(format!(
            "{}: cannot name its stream from the file name: {why}; name the files \
             <trial>_<chair>.<ext> (e.g. 2026-03-01_am_c07.parquet) or list them in a \
             --manifest CSV (file,trial,chair[,start_utc])",
            path.display()
        ))
    };
    let (trial, chair) = stem
        .rsplit_once('_')
        .ok_or_else(|| bad(format!("{stem:?} has no `_` between trial and chair")))?;
    StreamId::new(trial, chair).map_err(|e| bad(e.to_string()))
}

/// One manifest row.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestRow {
    /// The recording (relative paths are relative to the manifest's folder).
    pub path: PathBuf,
    /// Its stream.
    pub id: StreamId,
    /// Its start, if given.
    pub start_utc: Option<String>,
    /// 1-based data row.
    pub row: u64,
}

/// Reads a manifest: a CSV with a header row naming `file`, `trial`, `chair` and optionally
/// `start_utc` (in any order; other columns are refused). `check_start` vets every
/// non-empty `start_utc` (the caller's date rules). Errors name the manifest, the row and
/// the column.
pub fn read_manifest(
    path: &Path,
    check_start: impl Fn(&str) -> Result<(), String>,
) -> Result<Vec<ManifestRow>, PipelineError> {
    let bad = |row: Option<u64>, column: &str, message: String| PipelineError::Manifest {
        path: path.to_path_buf(),
        row: row.map_or_else(
            || "header".to_string(),
            |r| format!("row {r} (line {})", r + 1),
        ),
        column: column.to_string(),
        message,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .map_err(|e| bad(None, "-", e.to_string()))?;
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| bad(None, "-", e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    const COLUMNS: [&str; 4] = ["file", "trial", "chair", "start_utc"];
    for h in &header {
        if !COLUMNS.contains(&h.as_str()) {
            return Err(bad(
                None,
                h,
                format!("unknown column (the columns are {})", COLUMNS.join(", ")),
            ));
        }
    }
    let at = |name: &str| header.iter().position(|h| h == name);
    let (Some(f), Some(t), Some(c)) = (at("file"), at("trial"), at("chair")) else {
        let missing: Vec<&str> = COLUMNS[..3]
            .iter()
            .copied()
            .filter(|n| at(n).is_none())
            .collect();
        return Err(bad(
            None,
            missing.first().copied().unwrap_or("-"),
            format!("missing column(s) {}", missing.join(", ")),
        ));
    };
    let s = at("start_utc");
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let mut rows = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let row = i as u64 + 1;
        let rec = rec.map_err(|e| bad(Some(row), "-", e.to_string()))?;
        let get = |k: usize| rec.get(k).unwrap_or("").to_string();
        let file = get(f);
        if file.is_empty() {
            return Err(bad(Some(row), "file", "empty".into()));
        }
        let id = StreamId::new(&get(t), &get(c)).map_err(|e| {
            let column = if e.what == "trial" { "trial" } else { "chair" };
            bad(Some(row), column, e.to_string())
        })?;
        let start_utc = match s.map(get) {
            Some(v) if !v.is_empty() => {
                check_start(&v).map_err(|m| bad(Some(row), "start_utc", m))?;
                Some(v)
            }
            _ => None,
        };
        let p = PathBuf::from(&file);
        let path = if p.is_relative() { base.join(p) } else { p };
        rows.push(ManifestRow {
            path,
            id,
            start_utc,
            row,
        });
    }
    if rows.is_empty() {
        return Err(bad(None, "-", "no data rows".into()));
    }
    Ok(rows)
}

/// The recordings of a manifest, or of those of its rows whose files `selected` names
/// (none selected: every row). A selected file the manifest does not list is an error.
pub fn from_manifest(
    rows: Vec<ManifestRow>,
    manifest: &Path,
    selected: Option<Vec<PathBuf>>,
) -> Result<Vec<Recording>, PipelineError> {
    let to_rec = |r: ManifestRow| Recording {
        path: r.path,
        id: r.id,
        start_utc: r.start_utc,
    };
    let Some(selected) = selected else {
        return Ok(rows.into_iter().map(to_rec).collect());
    };
    let mut by_path: BTreeMap<PathBuf, ManifestRow> = BTreeMap::new();
    for r in rows {
        by_path.entry(canonical(&r.path)).or_insert(r);
    }
    selected
        .into_iter()
        .map(|p| {
            by_path.remove(&canonical(&p)).map(to_rec).ok_or_else(|| {
                inputs_error(format!(
                    "{} is not listed in the manifest {}",
                    p.display(),
                    manifest.display()
                ))
            })
        })
        .collect()
}

/// Refuses two recordings of one stream (they would write the same folders).
pub fn check_unique(recordings: &[Recording]) -> Result<(), PipelineError> {
    let mut seen: BTreeMap<&StreamId, &Path> = BTreeMap::new();
    for r in recordings {
        if let Some(first) = seen.insert(&r.id, &r.path) {
            return Err(inputs_error(format!(
                "{} and {} are both stream {} (trial {}, chair {}): each recording needs its own trial and chair",
                first.display(),
                r.path.display(),
                r.id,
                r.id.trial,
                r.id.chair
            )));
        }
    }
    Ok(())
}

/// A file's fingerprint: `blake3:<hex>` of its bytes, and its size.
pub fn fingerprint(path: &Path) -> Result<(String, u64), PipelineError> {
    let io = |source| wheelvib_ingest::IngestError::Io {
        path: path.into(),
        source,
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut hasher = blake3::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut bytes = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        bytes += n as u64;
    }
    Ok((format!("blake3:{}", hasher.finalize().to_hex()), bytes))
}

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
            drive: p.source.drive.clone(),
            rest_s: p.source.rest_s,
            resample_hz: p.source.resample_hz,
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
/// [`NEW`] when none of its selected tables has a part yet.
pub fn up_to_date(
    out_dir: &Path,
    id: &StreamId,
    opts: &ParquetOptions,
    stamp: &Stamp,
) -> Result<Option<String>, PipelineError> {
    let any = opts
        .tables
        .iter()
        .map(|t| stream_parts(out_dir, t.as_str(), id).map(|p| !p.is_empty()))
        .collect::<Result<Vec<bool>, _>>()?;
    if !any.contains(&true) {
        return Ok(Some(NEW.into()));
    }
    for table in opts.tables.iter() {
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

    let one = |index: usize| -> RecordingReport {
        let rec = &recordings[index];
        let started = Instant::now();
        let bytes = sizes[index];
        let report = |outcome, reason, cleared| RecordingReport {
            index,
            outcome,
            reason,
            seconds: started.elapsed().as_secs_f64(),
            cleared,
        };
        let stamp = (|| {
            let (fingerprint, size) = fingerprint(&rec.path)?;
            let (run_settings, params_hash) =
                RunSettings::of(p, rec.start_utc.as_deref()).text_and_hash(&params_toml)?;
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
            Err(e) => return report(Outcome::Failed(e), None, Vec::new()),
        };
        let reason = if skippable {
            match up_to_date(&out_dir, &rec.id, &parquet, &stamp) {
                Ok(None) => {
                    progress.bytes_done.fetch_add(bytes, Ordering::Relaxed);
                    return report(Outcome::UpToDate, None, Vec::new());
                }
                Ok(Some(why)) => Some(why),
                Err(e) => return report(Outcome::Failed(e), None, Vec::new()),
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
            Err(e) => return report(Outcome::Failed(e), reason, Vec::new()),
        }
        let opts = StreamOptions {
            input,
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
        // Every file of the recording is in place (or it failed) before it counts as done.
        let finished = fan.finish();
        progress
            .bytes_done
            .fetch_add(bytes.saturating_sub(bytes_seen), Ordering::Relaxed);
        let outcome = match (result, finished) {
            (Err(PipelineError::Interrupted), _) => Outcome::Interrupted,
            (Err(e), finished) => Outcome::Failed(crate::simulate::sink_stopped(e, finished)),
            (Ok(_), Err(e)) => Outcome::Failed(e.into()),
            (Ok(done), Ok(_)) => Outcome::Done(done),
        };
        let cleared = match &outcome {
            Outcome::Done(_) => match clear_stale(&out_dir, &rec.id, &parquet, &stamp) {
                Ok(c) => c,
                Err(e) => return report(Outcome::Failed(e), reason, Vec::new()),
            },
            _ => Vec::new(),
        };
        report(outcome, reason, cleared)
    };

    std::thread::scope(|scope| {
        for w in 0..jobs {
            let (next, stop, slots, one) = (&next, &stop, &slots, &one);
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
                        let r = one(i);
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
                        on_report(&recordings[i], &r);
                        if let Ok(mut slot) = slots[i].lock() {
                            *slot = Some(r);
                        }
                    }
                });
            if spawned.is_err() {
                // Fewer threads: the others take the work.
                continue;
            }
        }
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
            })
        })
        .collect())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn touch(p: &Path) {
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d).unwrap();
        }
        std::fs::write(p, "t_s,front_m,rear_m\n0,0,0\n0.001,0,0\n").unwrap();
    }

    #[test]
    fn inputs_expand_folders_and_patterns_in_order_each_once() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path();
        for f in [
            "a/t1_c1.csv",
            "a/t1_c2.parquet",
            "a/sub/t2_c1.pq",
            "a/.hidden.csv",
            "a/notes.txt",
            "b/t3_c1.csv",
        ] {
            touch(&root.join(f));
        }
        touch(&root.join("a/.cache/t9_c9.csv"));
        let got = expand_inputs(&[
            root.join("a"),
            PathBuf::from(format!("{}/b/*.csv", root.display())),
            root.join("a/t1_c1.csv"),
        ])
        .unwrap();
        let rel: Vec<String> = got
            .iter()
            .map(|p| p.strip_prefix(root).unwrap().display().to_string())
            .collect();
        assert_eq!(
            rel,
            [
                "a/sub/t2_c1.pq",
                "a/t1_c1.csv",
                "a/t1_c2.parquet",
                "b/t3_c1.csv"
            ]
        );
        let e = expand_inputs(&[root.join("b/*.parquet")]).unwrap_err();
        assert!(e.to_string().contains("no recording"), "{e}");
        let e = expand_inputs(&[root.join("missing.csv")]).unwrap_err();
        assert!(
            e.is_bad_input() && e.to_string().contains("missing.csv"),
            "{e}"
        );
    }

    #[test]
    fn stems_name_streams_or_say_why_not() {
        let id = name_from_stem(Path::new("x/2026-03-01_am_c07.parquet")).unwrap();
        assert_eq!(
            (id.trial.as_str(), id.chair.as_str()),
            ("2026-03-01_am", "c07")
        );
        let e = name_from_stem(Path::new("x/kerb.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("kerb.csv") && e.contains("--manifest"), "{e}");
        let e = name_from_stem(Path::new("x/a b_c.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("a b"), "{e}");
        let recs: Vec<Recording> = ["a/t_1.csv", "b/t_1.csv"]
            .iter()
            .map(|p| Recording {
                path: p.into(),
                id: name_from_stem(Path::new(p)).unwrap(),
                start_utc: None,
            })
            .collect();
        let e = check_unique(&recs).unwrap_err().to_string();
        assert!(e.contains("a/t_1.csv") && e.contains("b/t_1.csv"), "{e}");
    }

    #[test]
    fn manifests_name_rows_and_columns_in_errors() {
        let d = tempfile::tempdir().unwrap();
        let m = d.path().join("m.csv");
        let ok = |s: &str| {
            if s.starts_with("2026") {
                Ok(())
            } else {
                Err(format!("{s:?} is not a date"))
            }
        };
        std::fs::write(&m, "# archive\nchair,file,trial,start_utc\nc1, r/one.csv ,day1,2026-03-01T08:00:00Z\nc2,/abs/two.parquet,day1,\n").unwrap();
        let rows = read_manifest(&m, ok).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].path, d.path().join("r/one.csv"));
        assert_eq!(rows[0].start_utc.as_deref(), Some("2026-03-01T08:00:00Z"));
        assert_eq!(rows[1].path, PathBuf::from("/abs/two.parquet"));
        assert_eq!(
            (rows[1].id.chair.as_str(), rows[1].start_utc.as_deref()),
            ("c2", None)
        );
        for (body, needles) in [
            ("file,trial\nx.csv,t\n", vec!["chair", "missing"]),
            (
                "file,trial,chair,notes\nx.csv,t,c,hi\n",
                vec!["notes", "unknown column"],
            ),
            (
                "file,trial,chair\nx.csv,t,c\ny.csv,bad/name,c\n",
                vec!["row 2", "trial", "bad/name"],
            ),
            (
                "file,trial,chair,start_utc\nx.csv,t,c,yesterday\n",
                vec!["row 1", "start_utc", "yesterday"],
            ),
            ("file,trial,chair\n,t,c\n", vec!["row 1", "file"]),
        ] {
            std::fs::write(&m, body).unwrap();
            let e = read_manifest(&m, ok).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            let e = e.to_string();
            assert!(e.contains("m.csv"), "{e}");
            for n in needles {
                assert!(e.contains(n), "{n:?} in {e}");
            }
        }
        // Selecting files: those listed, in the order given; an unlisted one is refused.
        std::fs::write(&m, "file,trial,chair\na.csv,t,1\nb.csv,t,2\n").unwrap();
        let rows = read_manifest(&m, ok).unwrap();
        let sel = from_manifest(rows.clone(), &m, Some(vec![d.path().join("b.csv")])).unwrap();
        assert_eq!(sel.len(), 1);
        assert_eq!(sel[0].id.chair, "2");
        let e = from_manifest(rows, &m, Some(vec![d.path().join("c.csv")])).unwrap_err();
        assert!(e.to_string().contains("not listed"), "{e}");
    }

    #[test]
    fn settings_hash_changes_with_what_decides_the_outputs() {
        let p = PipelineFile::from_toml_str("[source]\nkind = \"live\"\n", "t").unwrap();
        let h = |p: &PipelineFile, start: Option<&str>, params: &str| {
            RunSettings::of(p, start).text_and_hash(params).unwrap().1
        };
        let base = h(&p, None, "k = 1");
        assert_eq!(base, h(&p, None, "k = 1"), "deterministic");
        assert!(base.starts_with("blake3:"));
        assert_ne!(base, h(&p, None, "k = 2"));
        assert_ne!(base, h(&p, Some("2026-03-01"), "k = 1"));
        let mut q = p.clone();
        q.solver.window_s = 0.5;
        assert_ne!(base, h(&q, None, "k = 1"));
        let mut q = p.clone();
        q.alarms.strain_warning = 0.2;
        assert_ne!(base, h(&q, None, "k = 1"));
        // Output choices are not settings: they are compared per table.
        let mut q = p.clone();
        q.sinks.parquet_response_hz = Some(100.0);
        assert_eq!(base, h(&q, None, "k = 1"));
    }
}
