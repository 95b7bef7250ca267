//! Parquet output: the four hive-partitioned tables of `docs/outputs.md`.
//!
//! Layout: `DIR/<table>/trial=<trial>/chair=<chair>/part-NNNNN.parquet` for the tables
//! `response`, `windows`, `alarms` and `exposure`. Each part is written through polars'
//! Parquet layer (plain encoding; the response table uncompressed by default, the others
//! zstd level 1 — see [`ParquetCompression`]; one row group per
//! `row_group_rows` rows; min/max statistics on every column except the response table's
//! signal columns, which keep only null counts — `t_s` keeps min/max) into a hidden temporary
//! file `.part-NNNNN.parquet.inprogress` in the same folder, then footer-written, fsynced and
//! renamed: a `*.parquet` file is always complete. The fsync and rename run on background
//! threads, so `end_stream` returns before the stream's parts are in place and `finish`
//! returns once every part is. A killed process leaves only hidden
//! `.inprogress` files, which neither a `**/*.parquet` glob nor polars/pyarrow directory
//! scans pick up.
//!
//! Every table of a stream gets at least one part, even with zero rows: an empty `alarms`
//! part says "no alarms", and the last part of each table carries the stream's end marker.
//!
//! File key-value metadata (all values strings):
//! `wheelvib.version`, `wheelvib.table`, `wheelvib.trial`, `wheelvib.chair`,
//! `wheelvib.source`, `wheelvib.dt_s`, `wheelvib.params_toml`, `wheelvib.units` (JSON object
//! column → unit), `wheelvib.part` (index), `wheelvib.rows` (rows in this part),
//! `wheelvib.stream_end` (`complete` | `incomplete` | `continued`) and `wheelvib.complete`
//! (`true` only on the last part of a stream that ended normally); what was selected:
//! `wheelvib.tables` (the tables this run writes), `wheelvib.compression` (this file's
//! codec) and, in the `response` table, `wheelvib.response_decimation` (`none`, `peak` or
//! `sample`, with `wheelvib.response_hz`, `wheelvib.response_stride` and
//! `wheelvib.response_dt_s` when decimated); then the stream's own keys
//! ([`StreamInfo::metadata`]).
//!
//! [`ParquetOptions::tables`] picks the tables written (the others get no folder), and
//! [`ParquetOptions::response_decimation`] writes the response table at a lower rate
//! ([`Decimation`]).

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};

use polars::error::PolarsError;
use polars_arrow::array::{Array, PrimitiveArray, Utf8Array};
use polars_arrow::datatypes::{ArrowDataType, ArrowSchema, Field};
use polars_parquet::parquet::error::ParquetError;
use polars_parquet::write::{
    CompressionOptions, Compressor, DynIter, DynStreamingIterator, Encoding,
    FallibleStreamingIterator, FileWriter, KeyValue, ParquetType, StatisticsOptions, Version,
    WriteOptions, ZstdLevel, array_to_columns, schema_to_metadata_key, to_parquet_schema,
};
use wheelvib_exposure::alarm::{Alarm, ExposureRow};
use wheelvib_solver::response::{ResponseChunk, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::guard::Guard;
use crate::units::units_json;
use crate::{Sink, SinkError, SinkReport, StreamInfo};

mod select;
mod status;

use select::Decimator;
pub use select::{Decimation, DecimationMode, TableName, TableSet};
pub use status::{PartInfo, stream_parts};

const SINK: &str = "parquet";
const GUARD: Guard = Guard(SINK);

/// Table names, in the order they are written.
pub const TABLES: [&str; 4] = ["response", "windows", "alarms", "exposure"];

/// How the Parquet sink batches and rolls files.
#[derive(Debug, Clone, PartialEq)]
pub struct ParquetOptions {
    /// Rows per row group (each row group is written as it fills). At least 1.
    pub row_group_rows: usize,
    /// Roll to a new part file after this many rows. At least 1.
    pub part_max_rows: usize,
    /// Replace the parts a previous run left for the same stream (default). When false,
    /// `begin_stream` fails if the stream's folder already holds parts.
    pub overwrite: bool,
    /// Page compression of the `response` table. Default: none — see
    /// [`ParquetCompression`].
    pub response_compression: ParquetCompression,
    /// Page compression of the `windows`, `alarms` and `exposure` tables. Default: zstd
    /// level 1.
    pub table_compression: ParquetCompression,
    /// The tables written (default: all four). A table not in the set gets no folder.
    pub tables: TableSet,
    /// Write the `response` table at a lower rate (default: every sample).
    pub response_decimation: Option<Decimation>,
}

/// Page compression of the Parquet files.
///
/// Simulated responses are full-precision doubles whose low bits are noise: zstd barely
/// shrinks the response table while it costs more per row than the solver, the exposure
/// metrics and Zenoh together (figures in docs/performance.md). So the response table is
/// written uncompressed by default; choose zstd when disk matters more than throughput.
/// (Only on artificially smooth, repetitive data does zstd pay: see the `parquet_throughput`
/// example.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ParquetCompression {
    /// LZ4 (raw).
    Lz4,
    /// zstd at the given level (1–22); level 1 is the default.
    Zstd(i32),
    /// Snappy.
    Snappy,
    /// None (the default for the response table).
    #[default]
    Uncompressed,
}

fn codec(c: ParquetCompression) -> CompressionOptions {
    match c {
        ParquetCompression::Lz4 => CompressionOptions::Lz4Raw,
        ParquetCompression::Zstd(level) => {
            CompressionOptions::Zstd(ZstdLevel::try_new(level.clamp(1, 22)).ok())
        }
        ParquetCompression::Snappy => CompressionOptions::Snappy,
        ParquetCompression::Uncompressed => CompressionOptions::Uncompressed,
    }
}

impl Default for ParquetOptions {
    fn default() -> Self {
        Self {
            row_group_rows: 16_384,
            part_max_rows: 16_777_216,
            overwrite: true,
            response_compression: ParquetCompression::default(),
            table_compression: ParquetCompression::Zstd(1),
            tables: TableSet::all(),
            response_decimation: None,
        }
    }
}

/// Writes the four tables of every stream, each stream into its own hive folder.
pub struct ParquetSink {
    out_dir: PathBuf,
    opts: ParquetOptions,
    streams: BTreeMap<StreamId, StreamFiles>,
    files: Vec<PathBuf>,
    streams_begun: usize,
    response_rows: u64,
    finished: bool,
    closer: Arc<Closer>,
    /// Streams already closed (their parts may still be on their way to the disk).
    closed: std::collections::BTreeSet<StreamId>,
}

impl ParquetSink {
    /// A sink writing below `out_dir` (created on the first `begin_stream`).
    pub fn new(out_dir: &Path, opts: ParquetOptions) -> Self {
        let opts = ParquetOptions {
            row_group_rows: opts.row_group_rows.max(1),
            part_max_rows: opts.part_max_rows.max(1),
            ..opts
        };
        Self {
            out_dir: out_dir.to_path_buf(),
            opts,
            streams: BTreeMap::new(),
            files: Vec::new(),
            streams_begun: 0,
            response_rows: 0,
            finished: false,
            closer: Arc::new(Closer::new()),
            closed: std::collections::BTreeSet::new(),
        }
    }

    /// The folder holding one table of one stream.
    pub fn stream_dir(out_dir: &Path, table: &str, id: &StreamId) -> PathBuf {
        out_dir
            .join(table)
            .join(format!("trial={}", id.trial))
            .join(format!("chair={}", id.chair))
    }

    /// Final part files written so far.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    fn stream(&mut self, id: &StreamId) -> Result<&mut StreamFiles, SinkError> {
        GUARD.live(self.finished)?;
        GUARD.open(id, self.streams.get_mut(id))
    }

    fn close_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError> {
        let mut s = GUARD.open(id, self.streams.remove(id))?;
        let mut first_err = None;
        if let Err(e) = s.flush_decimated() {
            first_err.get_or_insert(e);
        }
        for t in s.tables_mut() {
            match t.close(complete) {
                Ok(()) => {}
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
        self.closed.insert(id.clone());
        if let Err(e) = self.collect_closed(false) {
            first_err.get_or_insert(e);
        }
        first_err.map_or(Ok(()), Err)
    }

    /// Moves the parts made durable so far into `files` (with `wait`, every queued one);
    /// returns the first failure among them.
    fn collect_closed(&mut self, wait: bool) -> Result<(), SinkError> {
        let mut first_err = None;
        for r in self.closer.take(wait) {
            match r {
                Ok(p) => self.files.push(p),
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
        first_err.map_or(Ok(()), Err)
    }
}

impl Sink for ParquetSink {
    fn name(&self) -> &str {
        SINK
    }

    fn begin_stream(&mut self, info: &StreamInfo) -> Result<(), SinkError> {
        GUARD.live(self.finished)?;
        GUARD.begin(&info.id, self.streams.contains_key(&info.id))?;
        if self.closed.contains(&info.id) {
            // Its earlier parts must be in place before its folders are scanned again.
            self.collect_closed(true)?;
        }
        let schema = &info.schema;
        // Columns a run does not solve (an acceleration-driven run: the road side of the
        // drive mass) are all-null columns.
        let solved_or_null = |name: String, solved: bool| {
            if solved {
                (name, Kind::F64)
            } else {
                (name, Kind::F64Null)
            }
        };
        let mut window_cols = vec![col_u64("window"), col_f64("t_start_s"), col_f64("t_end_s")];
        for (j, l) in schema.link_names.iter().enumerate() {
            let solved = schema.is_solved(schema.col_link(j));
            window_cols.push(solved_or_null(format!("{l}_peak_rel_m"), solved));
            window_cols.push(solved_or_null(format!("{l}_peak_t_s"), solved));
            window_cols.push(solved_or_null(format!("{l}_dominant_freq_hz"), solved));
        }
        window_cols.push(solved_or_null(
            "abdomen_pelvis_peak_strain".into(),
            schema.is_solved(schema.col_strain()),
        ));
        for m in &schema.measured {
            let model_solved = schema
                .mass_index(m)
                .is_some_and(|i| schema.is_solved(schema.col_acc(i)));
            window_cols.push(col_f64(&format!("{m}_measured_rms_m_s2")));
            window_cols.push(solved_or_null(format!("{m}_model_rms_m_s2"), model_solved));
            window_cols.push(solved_or_null(format!("{m}_rms_error"), model_solved));
        }
        let alarm_cols = vec![
            col_f64("t_s"),
            col_str("kind"),
            col_str("level"),
            col_f64("value"),
            col_f64("threshold"),
            col_str("message"),
        ];
        let exposure_cols = vec![
            col_str("location"),
            col_f64("duration_s"),
            col_f64("aw_m_s2"),
            col_f64("mtvv_m_s2"),
            col_f64("vdv_m_s1_75"),
            col_f64("crest_factor"),
            col_f64("a8_m_s2"),
            col_str("source"),
        ];
        let response_cols = schema
            .columns
            .iter()
            .enumerate()
            .map(|(i, c)| solved_or_null(c.clone(), schema.is_solved(i)))
            .collect();
        let opts = &self.opts;
        let decimation = opts.response_decimation.map(|d| (d, d.stride(info.dt_s)));
        let mk = |table: TableName,
                  cols: Vec<(String, Kind)>|
         -> Result<Option<Table>, SinkError> {
            if !opts.tables.contains(table) {
                return Ok(None);
            }
            let compression = if table == TableName::Response {
                opts.response_compression
            } else {
                opts.table_compression
            };
            let mut selected = vec![
                ("wheelvib.tables".to_string(), opts.tables.to_string()),
                ("wheelvib.compression".to_string(), compression.label()),
            ];
            if table == TableName::Response {
                match decimation {
                    None => selected.push(("wheelvib.response_decimation".into(), "none".into())),
                    Some((d, stride)) => selected.extend([
                        (
                            "wheelvib.response_decimation".into(),
                            d.mode.as_str().into(),
                        ),
                        ("wheelvib.response_hz".into(), format!("{:?}", d.hz)),
                        ("wheelvib.response_stride".into(), stride.to_string()),
                        (
                            "wheelvib.response_dt_s".into(),
                            format!("{:?}", stride as f64 * info.dt_s),
                        ),
                    ]),
                }
            }
            Table::begin(
                Self::stream_dir(&self.out_dir, table.as_str(), &info.id),
                table.as_str(),
                cols,
                info,
                selected,
                compression,
                opts,
                self.closer.clone(),
            )
            .map(Some)
        };
        let n_columns = schema.columns.len();
        let files = StreamFiles {
            response: mk(TableName::Response, response_cols)?,
            windows: mk(TableName::Windows, window_cols)?,
            alarms: mk(TableName::Alarms, alarm_cols)?,
            exposure: mk(TableName::Exposure, exposure_cols)?,
            decimator: decimation.map(|(d, stride)| Decimator::new(stride, d.mode, n_columns)),
            n_links: schema.n_links(),
            n_measured: schema.measured.len(),
            n_columns,
        };
        self.streams.insert(info.id.clone(), files);
        self.streams_begun += 1;
        Ok(())
    }

    fn response(&mut self, id: &StreamId, chunk: &ResponseChunk) -> Result<(), SinkError> {
        let s = self.stream(id)?;
        let n = chunk.len();
        if chunk.columns.len() != s.n_columns || chunk.columns.iter().any(|c| c.len() != n) {
            return Err(SinkError::BadChunk {
                sink: SINK,
                id: id.clone(),
                message: format!(
                    "response chunk has {} columns of lengths {:?}, the stream's schema has {}",
                    chunk.columns.len(),
                    chunk.columns.iter().map(Vec::len).collect::<Vec<_>>(),
                    s.n_columns
                ),
            });
        }
        let Some(table) = s.response.as_mut() else {
            return Ok(());
        };
        let cols: Vec<&[f64]> = chunk.columns.iter().map(Vec::as_slice).collect();
        match s.decimator.as_mut() {
            None => table.push_f64_rows(&cols)?,
            Some(d) => {
                let mut rows = vec![Vec::new(); cols.len()];
                d.push(&cols, &mut rows);
                if rows.first().is_some_and(|r| !r.is_empty()) {
                    let rows: Vec<&[f64]> = rows.iter().map(Vec::as_slice).collect();
                    table.push_f64_rows(&rows)?;
                }
            }
        }
        self.response_rows += n as u64;
        Ok(())
    }

    fn window(&mut self, id: &StreamId, w: &WindowSummary) -> Result<(), SinkError> {
        let s = self.stream(id)?;
        let n = s.n_links;
        let n_measured = s.n_measured;
        if w.link_peak_rel_m.len() != n
            || w.link_peak_t_s.len() != n
            || w.link_dominant_freq_hz.len() != n
            || w.measured.len() != n_measured
        {
            return Err(SinkError::BadChunk {
                sink: SINK,
                id: id.clone(),
                message: format!(
                    "window {} has per-link vectors of the wrong length (want {n})",
                    w.window
                ),
            });
        }
        let Some(table) = s.windows.as_mut() else {
            return Ok(());
        };
        table.push_row(|b| {
            b[0].push_u64(w.window);
            b[1].push_f64(w.t_start_s);
            b[2].push_f64(w.t_end_s);
            for j in 0..n {
                b[3 + 3 * j].push_f64(w.link_peak_rel_m[j]);
                b[4 + 3 * j].push_f64(w.link_peak_t_s[j]);
                b[5 + 3 * j].push_f64(w.link_dominant_freq_hz[j]);
            }
            b[3 + 3 * n].push_f64(w.abdomen_pelvis_peak_strain);
            for (k, m) in w.measured.iter().enumerate() {
                b[4 + 3 * n + 3 * k].push_f64(m.measured_rms_m_s2);
                b[5 + 3 * n + 3 * k].push_f64(m.model_rms_m_s2);
                b[6 + 3 * n + 3 * k].push_f64(m.rms_error);
            }
        })
    }

    fn alarm(&mut self, id: &StreamId, a: &Alarm) -> Result<(), SinkError> {
        let Some(table) = self.stream(id)?.alarms.as_mut() else {
            return Ok(());
        };
        table.push_row(|b| {
            b[0].push_f64(a.t_s);
            b[1].push_str(&a.kind);
            b[2].push_str(a.level.as_str());
            b[3].push_f64(a.value);
            b[4].push_f64(a.threshold);
            b[5].push_str(&a.message);
        })
    }

    fn exposure(&mut self, id: &StreamId, rows: &[ExposureRow]) -> Result<(), SinkError> {
        let Some(t) = self.stream(id)?.exposure.as_mut() else {
            return Ok(());
        };
        for r in rows {
            t.push_row(|b| {
                b[0].push_str(&r.location);
                b[1].push_f64(r.duration_s);
                b[2].push_f64(r.aw_m_s2);
                b[3].push_f64(r.mtvv_m_s2);
                b[4].push_f64(r.vdv_m_s1_75);
                b[5].push_f64(r.crest_factor);
                b[6].push_f64(r.a8_m_s2);
                b[7].push_str(r.source.as_str());
            })?;
        }
        Ok(())
    }

    fn end_stream(&mut self, id: &StreamId, complete: bool) -> Result<(), SinkError> {
        GUARD.live(self.finished)?;
        self.close_stream(id, complete)
    }

    /// Nothing of this run of the stream becomes visible: the open parts' temporaries are
    /// removed, and the parts a previous run left stay as they were. Only when the stream
    /// had already rolled to a second part (so a finished part of this run replaced one of
    /// the previous run) are all of its parts in that table removed, so that no folder
    /// mixes two runs. An empty stream folder is removed.
    fn abort_stream(&mut self, id: &StreamId) -> Result<(), SinkError> {
        GUARD.live(self.finished)?;
        let mut s = GUARD.open(id, self.streams.remove(id))?;
        let mut first_err = None;
        let mut rolled = Vec::new();
        for t in s.tables_mut() {
            match t.abort() {
                Ok(parts) => rolled.extend(parts),
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
        if !rolled.is_empty() {
            // Those parts are on their way to disk: let them land, then remove them.
            if let Err(e) = self.collect_closed(true) {
                first_err.get_or_insert(e);
            }
            self.files.retain(|f| !rolled.contains(f));
            for p in &rolled {
                if let Err(e) = fs::remove_file(p)
                    && e.kind() != std::io::ErrorKind::NotFound
                {
                    first_err.get_or_insert(SinkError::io(SINK, "remove aborted part", p, e));
                }
            }
        }
        for t in s.tables_mut() {
            // Fails (and is meant to) when the folder still holds parts of an earlier run.
            let _ = fs::remove_dir(&t.dir);
        }
        first_err.map_or(Ok(()), Err)
    }

    fn finish(&mut self) -> Result<SinkReport, SinkError> {
        if !self.finished {
            let ids: Vec<StreamId> = self.streams.keys().cloned().collect();
            let mut first_err = None;
            for id in ids {
                if let Err(e) = self.close_stream(&id, false) {
                    first_err.get_or_insert(e);
                }
            }
            self.finished = true;
            if let Err(e) = self.collect_closed(true) {
                first_err.get_or_insert(e);
            }
            self.files.sort();
            if let Some(e) = first_err {
                return Err(e);
            }
        }
        Ok(SinkReport {
            sink: SINK.into(),
            streams: self.streams_begun,
            response_rows: self.response_rows,
            files: self.files.clone(),
            ..SinkReport::default()
        })
    }
}

impl ParquetSink {
    /// Removes every part still in progress (the sink failed, or is dropped unfinished):
    /// the tables are complete or absent. Parts already handed over for their fsync and
    /// rename land first; a part whose fsync or rename failed was removed then.
    fn abort(&mut self) {
        for (_, mut s) in std::mem::take(&mut self.streams) {
            for t in s.tables_mut() {
                t.discard_open();
            }
        }
        let _ = self.closer.take(true);
        self.finished = true;
    }
}

impl Drop for ParquetSink {
    fn drop(&mut self) {
        if !self.finished {
            self.abort();
        }
    }
}

/// A finished part waiting for fsync and rename.
struct CloseJob {
    file: File,
    tmp: PathBuf,
    final_path: PathBuf,
    dir: PathBuf,
}

#[derive(Default)]
struct CloserState {
    pending: usize,
    done: Vec<Result<PathBuf, SinkError>>,
}

/// Makes finished parts durable off the writing thread: fsync, rename into place, fsync
/// the folder. A stream's end does not stall every other stream's writing for its four
/// fsyncs, and the fsyncs of streams ending together overlap. A part is still only ever
/// visible under its final name once complete on disk.
struct Closer {
    tx: Option<std::sync::mpsc::Sender<CloseJob>>,
    state: Arc<(Mutex<CloserState>, Condvar)>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

/// Threads making parts durable (they mostly wait on the disk).
const CLOSER_THREADS: usize = 4;

/// Folders in which parts are still being made durable by this process (any sink), with
/// how many: a table must not clean up its folder (removing `.inprogress` files of "a run
/// that died") while one of them is only waiting for its fsync and rename.
static CLOSING: std::sync::LazyLock<(Mutex<BTreeMap<PathBuf, usize>>, Condvar)> =
    std::sync::LazyLock::new(|| (Mutex::new(BTreeMap::new()), Condvar::new()));

/// Counts a part of `dir` handed to a closer thread.
fn closing_started(dir: &Path) {
    if let Ok(mut m) = CLOSING.0.lock() {
        *m.entry(dir.to_path_buf()).or_default() += 1;
    }
}

/// Counts a part of `dir` made durable (or failed).
fn closing_done(dir: &Path) {
    if let Ok(mut m) = CLOSING.0.lock()
        && let Some(n) = m.get_mut(dir)
    {
        *n -= 1;
        if *n == 0 {
            m.remove(dir);
        }
    }
    CLOSING.1.notify_all();
}

/// Waits until no part of `dir` is being made durable by this process.
fn wait_until_closed(dir: &Path) {
    let Ok(mut m) = CLOSING.0.lock() else {
        return;
    };
    while m.contains_key(dir) {
        m = match CLOSING.1.wait(m) {
            Ok(g) => g,
            Err(_) => return,
        };
    }
}

impl Closer {
    fn new() -> Self {
        let (tx, rx) = std::sync::mpsc::channel::<CloseJob>();
        let rx = Arc::new(Mutex::new(rx));
        let state = Arc::new((Mutex::new(CloserState::default()), Condvar::new()));
        let threads = (0..CLOSER_THREADS)
            .filter_map(|i| {
                let (rx, state) = (rx.clone(), state.clone());
                std::thread::Builder::new()
                    .name(format!("wheelvib-parquet-close-{i}"))
                    .spawn(move || {
                        loop {
                            let job = match rx.lock() {
                                Ok(guard) => guard.recv(),
                                Err(_) => return,
                            };
                            let Ok(job) = job else { return };
                            let dir = job.dir.clone();
                            let result = Self::make_durable(job);
                            closing_done(&dir);
                            let (lock, cvar) = &*state;
                            if let Ok(mut st) = lock.lock() {
                                st.pending = st.pending.saturating_sub(1);
                                st.done.push(result);
                            }
                            cvar.notify_all();
                        }
                    })
                    .ok()
            })
            .collect();
        Self {
            tx: Some(tx),
            state,
            threads,
        }
    }

    fn make_durable(job: CloseJob) -> Result<PathBuf, SinkError> {
        // A part that cannot be made durable is removed: complete or absent.
        let fail = |op, e| {
            let _ = fs::remove_file(&job.tmp);
            SinkError::io(SINK, op, &job.tmp, e)
        };
        job.file.sync_all().map_err(|e| fail("fsync", e))?;
        drop(job.file);
        fs::rename(&job.tmp, &job.final_path).map_err(|e| fail("rename", e))?;
        File::open(&job.dir)
            .and_then(|d| d.sync_all())
            .map_err(|e| SinkError::io(SINK, "fsync folder", &job.dir, e))?;
        Ok(job.final_path)
    }

    /// Queues a part; without worker threads (spawn failed) it is made durable here.
    fn submit(&self, job: CloseJob) -> Result<(), SinkError> {
        let (lock, _) = &*self.state;
        match (&self.tx, self.threads.is_empty()) {
            (Some(tx), false) => {
                if let Ok(mut st) = lock.lock() {
                    st.pending += 1;
                }
                closing_started(&job.dir);
                tx.send(job).map_err(|e| {
                    if let Ok(mut st) = lock.lock() {
                        st.pending = st.pending.saturating_sub(1);
                    }
                    closing_done(&e.0.dir);
                    SinkError::io(
                        SINK,
                        "hand over for fsync",
                        &e.0.tmp,
                        std::io::Error::other("closer stopped"),
                    )
                })
            }
            _ => {
                let r = Self::make_durable(job);
                if let Ok(mut st) = lock.lock() {
                    st.done.push(r);
                }
                Ok(())
            }
        }
    }

    /// Results so far; with `wait`, after every queued part is done.
    fn take(&self, wait: bool) -> Vec<Result<PathBuf, SinkError>> {
        let (lock, cvar) = &*self.state;
        let Ok(mut st) = lock.lock() else {
            return Vec::new();
        };
        while wait && st.pending > 0 {
            st = match cvar.wait(st) {
                Ok(g) => g,
                Err(_) => return Vec::new(),
            };
        }
        std::mem::take(&mut st.done)
    }
}

impl Drop for Closer {
    fn drop(&mut self) {
        self.tx = None;
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

struct StreamFiles {
    response: Option<Table>,
    windows: Option<Table>,
    alarms: Option<Table>,
    exposure: Option<Table>,
    /// Decimates the response rows, when the response table is written at a lower rate.
    decimator: Option<Decimator>,
    n_links: usize,
    n_measured: usize,
    n_columns: usize,
}

impl StreamFiles {
    /// The tables written, in [`TABLES`] order.
    fn tables_mut(&mut self) -> impl Iterator<Item = &mut Table> {
        [
            self.response.as_mut(),
            self.windows.as_mut(),
            self.alarms.as_mut(),
            self.exposure.as_mut(),
        ]
        .into_iter()
        .flatten()
    }

    /// The last, partial decimation bucket into the response table.
    fn flush_decimated(&mut self) -> Result<(), SinkError> {
        if let (Some(d), Some(t)) = (self.decimator.as_mut(), self.response.as_mut()) {
            let mut rows = vec![Vec::new(); self.n_columns];
            d.flush(&mut rows);
            if rows.first().is_some_and(|r| !r.is_empty()) {
                let rows: Vec<&[f64]> = rows.iter().map(Vec::as_slice).collect();
                t.push_f64_rows(&rows)?;
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    F64,
    U64,
    Str,
    /// Float64, every value null (a column the run does not solve).
    F64Null,
}

fn col_f64(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::F64)
}
fn col_u64(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::U64)
}
fn col_str(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::Str)
}

enum ColBuf {
    F64(Vec<f64>),
    U64(Vec<u64>),
    Str(Vec<String>),
    /// An all-null Float64 column: only its length.
    Null(usize),
}

impl ColBuf {
    fn new(kind: Kind, cap: usize) -> Self {
        match kind {
            Kind::F64 => Self::F64(Vec::with_capacity(cap)),
            Kind::U64 => Self::U64(Vec::with_capacity(cap)),
            Kind::Str => Self::Str(Vec::with_capacity(cap)),
            Kind::F64Null => Self::Null(0),
        }
    }
    // The column kinds are fixed per table by `begin_stream`, so a mismatch is a bug in this
    // file; it would show as a column shorter than the others, which polars rejects.
    fn push_f64(&mut self, v: f64) {
        match self {
            Self::F64(c) => c.push(v),
            Self::Null(n) => *n += 1,
            _ => {}
        }
    }
    fn push_u64(&mut self, v: u64) {
        if let Self::U64(c) = self {
            c.push(v);
        }
    }
    fn push_str(&mut self, v: &str) {
        if let Self::Str(c) = self {
            c.push(v.to_string());
        }
    }
    fn into_array(self) -> Box<dyn Array> {
        match self {
            Self::F64(v) => PrimitiveArray::from_vec(v).boxed(),
            Self::U64(v) => PrimitiveArray::from_vec(v).boxed(),
            Self::Str(v) => Utf8Array::<i64>::from_slice(v).boxed(),
            Self::Null(n) => PrimitiveArray::<f64>::new_null(ArrowDataType::Float64, n).boxed(),
        }
    }
}

struct OpenPart {
    tmp: PathBuf,
    final_path: PathBuf,
    writer: FileWriter<WritebackFile>,
    rows: usize,
}

/// Streaming-write hygiene for a file written once, front to back (Linux): starts the
/// writeback of the range `[from, to)` just written, then waits for the writeback of the
/// range before it (`[prev, from)`) and drops those pages from the page cache. The file
/// reaches the disk as it grows instead of all at the fsync, the writer is held to the
/// disk's pace (back-pressure, not a growing pile of dirty pages), and the machine's page
/// cache is not flooded with output nobody reads back; recycled pages are also much
/// cheaper to write into than fresh ones. Errors only mean less of this; the fsync before
/// the rename still guarantees the file. Elsewhere a no-op.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn stream_out(f: &File, prev: u64, from: u64, to: u64) {
    use std::os::fd::AsRawFd;
    let fd = f.as_raw_fd();
    let off = |x: u64| libc::off64_t::try_from(x).unwrap_or(libc::off64_t::MAX);
    // SAFETY: both calls only read their integer arguments; the descriptor is owned by
    // `f`, which outlives them. Failures are ignored on purpose (see above).
    unsafe {
        let _ = libc::sync_file_range(fd, off(from), off(to - from), libc::SYNC_FILE_RANGE_WRITE);
        if from > prev {
            let _ = libc::sync_file_range(
                fd,
                off(prev),
                off(from - prev),
                libc::SYNC_FILE_RANGE_WAIT_BEFORE
                    | libc::SYNC_FILE_RANGE_WRITE
                    | libc::SYNC_FILE_RANGE_WAIT_AFTER,
            );
            let _ = libc::posix_fadvise(fd, off(prev), off(from - prev), libc::POSIX_FADV_DONTNEED);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn stream_out(_f: &File, _prev: u64, _from: u64, _to: u64) {}

/// A buffered file that streams its data out every [`WRITEBACK_BYTES`] ([`stream_out`])
/// instead of leaving it all to the fsync at the end of the part, which would stall the
/// run when many streams end together (docs/performance.md).
struct WritebackFile {
    inner: BufWriter<File>,
    /// Bytes written so far, and where the last two writeback ranges started.
    written: u64,
    range_start: u64,
    prev_start: u64,
}

/// Bytes written between writeback starts.
const WRITEBACK_BYTES: u64 = 8 << 20;

impl WritebackFile {
    fn new(f: File) -> Self {
        Self {
            // Smaller than a column page (16 384 rows x 8 B), so pages go straight to the
            // file without a copy through the buffer; the footer and small writes are buffered.
            inner: BufWriter::with_capacity(64 << 10, f),
            written: 0,
            range_start: 0,
            prev_start: 0,
        }
    }
}

impl Write for WritebackFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.written += n as u64;
        if self.written - self.range_start >= WRITEBACK_BYTES {
            self.inner.flush()?;
            stream_out(
                self.inner.get_ref(),
                self.prev_start,
                self.range_start,
                self.written,
            );
            self.prev_start = self.range_start;
            self.range_start = self.written;
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// One table of one stream: a column buffer and the part being written.
struct Table {
    dir: PathBuf,
    columns: Vec<(String, Kind)>,
    schema: ArrowSchema,
    parquet_fields: Vec<ParquetType>,
    /// Per column: write options (statistics on or off) and encoding.
    col_opts: Vec<WriteOptions>,
    file_opts: WriteOptions,
    buf: Vec<ColBuf>,
    buffered: usize,
    /// Rows to reserve in each fresh column buffer.
    prealloc: usize,
    row_group_rows: usize,
    part_max_rows: usize,
    next_part: usize,
    open: Option<OpenPart>,
    static_meta: Vec<(String, String)>,
    /// Makes finished parts durable and renames them into place.
    closer: Arc<Closer>,
    /// Parts a previous run left (indices), removed when this stream closes if not replaced.
    stale: Vec<PathBuf>,
    /// Final paths of this run's parts handed to the closer so far.
    submitted: Vec<PathBuf>,
}

impl Drop for Table {
    fn drop(&mut self) {
        self.discard_open();
    }
}

fn part_name(i: usize) -> String {
    format!("part-{i:05}.parquet")
}

fn tmp_name(i: usize) -> String {
    format!(".part-{i:05}.parquet.inprogress")
}

fn pl_err(path: &Path) -> impl Fn(polars::error::PolarsError) -> SinkError + '_ {
    move |e| SinkError::Parquet {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl Table {
    #[allow(clippy::too_many_arguments)]
    fn begin(
        dir: PathBuf,
        table: &'static str,
        columns: Vec<(String, Kind)>,
        info: &StreamInfo,
        selected: Vec<(String, String)>,
        compression: ParquetCompression,
        opts: &ParquetOptions,
        closer: Arc<Closer>,
    ) -> Result<Self, SinkError> {
        fs::create_dir_all(&dir).map_err(|e| SinkError::io(SINK, "create folder", &dir, e))?;
        // Parts of this folder still on their way to disk (an earlier run of this stream in
        // this process) are not leftovers of a dead run: let them land first.
        wait_until_closed(&dir);
        let mut stale = Vec::new();
        let entries =
            fs::read_dir(&dir).map_err(|e| SinkError::io(SINK, "list folder", &dir, e))?;
        for entry in entries {
            let entry = entry.map_err(|e| SinkError::io(SINK, "list folder", &dir, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(".part-") && name.ends_with(".inprogress") {
                // Left by a run that died; this run owns the stream now.
                let p = entry.path();
                fs::remove_file(&p)
                    .map_err(|e| SinkError::io(SINK, "remove stale temporary", &p, e))?;
            } else if name.starts_with("part-") && name.ends_with(".parquet") {
                if !opts.overwrite {
                    return Err(SinkError::io(
                        SINK,
                        "refusing to overwrite (ParquetOptions::overwrite is off)",
                        entry.path(),
                        std::io::Error::from(std::io::ErrorKind::AlreadyExists),
                    ));
                }
                stale.push(entry.path());
            }
        }
        let schema = ArrowSchema::from_iter(columns.iter().map(|(n, k)| {
            let dt = match k {
                Kind::F64 | Kind::F64Null => ArrowDataType::Float64,
                Kind::U64 => ArrowDataType::UInt64,
                Kind::Str => ArrowDataType::LargeUtf8,
            };
            Field::new(n.as_str().into(), dt, *k == Kind::F64Null)
        }));
        let parquet_fields = to_parquet_schema(&schema)
            .map_err(pl_err(&dir))?
            .fields()
            .to_vec();
        let file_opts = WriteOptions {
            statistics: StatisticsOptions::default(),
            version: Version::V1,
            compression: codec(compression),
            data_page_size: None,
        };
        // Min/max statistics let readers skip row groups by value. In the response table
        // only `t_s` gets them (time-range queries); on the 49 signal columns they would
        // cost a pass over every value for no query anyone runs on them.
        let col_opts = columns
            .iter()
            .map(|(n, _)| {
                if table != "response" || n == "t_s" {
                    file_opts
                } else {
                    // Null counts only (free: the columns are required); a file has
                    // statistics on every column or on none.
                    WriteOptions {
                        statistics: StatisticsOptions {
                            null_count: true,
                            ..StatisticsOptions::empty()
                        },
                        ..file_opts
                    }
                }
            })
            .collect();
        let static_meta: Vec<(String, String)> = vec![
            (
                "wheelvib.version".to_string(),
                env!("CARGO_PKG_VERSION").to_string(),
            ),
            ("wheelvib.table".to_string(), table.to_string()),
            ("wheelvib.trial".to_string(), info.id.trial.clone()),
            ("wheelvib.chair".to_string(), info.id.chair.clone()),
            ("wheelvib.source".to_string(), info.source.clone()),
            // `{:?}` prints the shortest text that parses back to the same f64.
            ("wheelvib.dt_s".to_string(), format!("{:?}", info.dt_s)),
            ("wheelvib.params_toml".to_string(), info.params_toml.clone()),
            (
                "wheelvib.units".to_string(),
                units_json(columns.iter().map(|(n, _)| n.as_str())),
            ),
        ]
        .into_iter()
        .chain(selected)
        .chain(info.metadata.iter().cloned())
        .collect();
        let cap = opts.row_group_rows.min(opts.part_max_rows).min(1 << 20);
        let prealloc = if table == "response" { cap } else { 0 };
        let buf = columns
            .iter()
            .map(|(_, k)| ColBuf::new(*k, prealloc))
            .collect();
        let mut t = Self {
            dir,
            columns,
            schema,
            parquet_fields,
            col_opts,
            file_opts,
            buf,
            buffered: 0,
            prealloc,
            row_group_rows: opts.row_group_rows,
            part_max_rows: opts.part_max_rows,
            next_part: 0,
            open: None,
            static_meta,
            closer,
            stale,
            submitted: Vec::new(),
        };
        // Open the first part now so an unwritable folder fails the run at its start.
        t.open_part()?;
        Ok(t)
    }

    fn open_part(&mut self) -> Result<(), SinkError> {
        let tmp = self.dir.join(tmp_name(self.next_part));
        let final_path = self.dir.join(part_name(self.next_part));
        let f = File::create(&tmp).map_err(|e| SinkError::io(SINK, "create", &tmp, e))?;
        let writer = FileWriter::new_with_parquet_schema(
            WritebackFile::new(f),
            self.schema.clone(),
            polars_parquet::write::SchemaDescriptor::new(
                "root".into(),
                self.parquet_fields.clone(),
            ),
            self.file_opts,
        );
        self.open = Some(OpenPart {
            tmp,
            final_path,
            writer,
            rows: 0,
        });
        self.next_part += 1;
        Ok(())
    }

    /// Rows the buffer may hold before it is written as a row group.
    fn capacity(&self) -> usize {
        let in_part = self.open.as_ref().map_or(0, |p| p.rows);
        let room = if in_part >= self.part_max_rows {
            self.part_max_rows
        } else {
            self.part_max_rows - in_part
        };
        self.row_group_rows.min(room)
    }

    fn push_f64_rows(&mut self, cols: &[&[f64]]) -> Result<(), SinkError> {
        let n = cols.first().map_or(0, |c| c.len());
        let mut at = 0;
        while at < n {
            let take = (self.capacity() - self.buffered).min(n - at);
            for (b, c) in self.buf.iter_mut().zip(cols) {
                match b {
                    ColBuf::F64(v) => v.extend_from_slice(&c[at..at + take]),
                    ColBuf::Null(len) => *len += take,
                    _ => {}
                }
            }
            self.buffered += take;
            at += take;
            if self.buffered >= self.capacity() {
                self.flush_row_group()?;
            }
        }
        Ok(())
    }

    fn push_row(&mut self, f: impl FnOnce(&mut [ColBuf])) -> Result<(), SinkError> {
        f(&mut self.buf);
        self.buffered += 1;
        if self.buffered >= self.capacity() {
            self.flush_row_group()?;
        }
        Ok(())
    }

    /// Writes the buffered rows as one row group, rolling to a new part first if the open
    /// one is full.
    fn flush_row_group(&mut self) -> Result<(), SinkError> {
        if self.buffered == 0 {
            return Ok(());
        }
        if self
            .open
            .as_ref()
            .is_some_and(|p| p.rows >= self.part_max_rows)
        {
            self.close_part("continued")?;
        }
        if self.open.is_none() {
            self.open_part()?;
        }
        let height = self.buffered;
        let bufs = std::mem::take(&mut self.buf);
        self.buf = self
            .columns
            .iter()
            .map(|(_, k)| ColBuf::new(*k, self.prealloc))
            .collect();
        self.buffered = 0;
        let Some(part) = self.open.as_mut() else {
            return Ok(());
        };
        let err = pl_err(&part.tmp);
        let mut columns = Vec::with_capacity(bufs.len());
        for ((b, type_), opts) in bufs
            .into_iter()
            .zip(&self.parquet_fields)
            .zip(&self.col_opts)
        {
            // Plain encoding: polars' default would first estimate every column's
            // cardinality to try a dictionary, which never pays off for sampled signals.
            let pages = array_to_columns(b.into_array(), type_.clone(), *opts, &[Encoding::Plain])
                .map_err(&err)?;
            let compression = opts.compression;
            columns.extend(pages.into_iter().map(move |pages| {
                let pages = DynIter::new(
                    pages.map(|p| p.map_err(|e| ParquetError::OutOfSpec(e.to_string()))),
                );
                let compressed = Compressor::new(pages, compression, Vec::new())
                    .map_err(|e| PolarsError::ComputeError(e.to_string().into()));
                Ok(DynStreamingIterator::new(compressed))
            }));
        }
        part.writer
            .write(height as u64, DynIter::new(columns.into_iter()))
            .map_err(&err)?;
        part.rows += height;
        Ok(())
    }

    /// Removes the part in progress, if any (a table dropped unclosed does the same).
    fn discard_open(&mut self) {
        if let Some(part) = self.open.take() {
            drop(part.writer);
            let _ = fs::remove_file(&part.tmp);
        }
    }

    /// Ends the open part: footer with metadata, flush, fsync, rename into place. A part
    /// that cannot be ended is removed.
    fn close_part(&mut self, stream_end: &str) -> Result<(), SinkError> {
        let Some(part) = self.open.take() else {
            return Ok(());
        };
        let tmp = part.tmp.clone();
        self.end_part(part, stream_end).inspect_err(|_| {
            let _ = fs::remove_file(&tmp);
        })
    }

    fn end_part(&mut self, part: OpenPart, stream_end: &str) -> Result<(), SinkError> {
        let mut meta = self.static_meta.clone();
        meta.push(("wheelvib.part".into(), (self.next_part - 1).to_string()));
        meta.push(("wheelvib.rows".into(), part.rows.to_string()));
        meta.push(("wheelvib.stream_end".into(), stream_end.to_string()));
        meta.push((
            "wheelvib.complete".into(),
            (stream_end == "complete").to_string(),
        ));
        // The Arrow schema first, as polars and pyarrow expect it, then ours.
        let mut kv = vec![schema_to_metadata_key(&self.schema)];
        kv.extend(meta.into_iter().map(|(key, value)| KeyValue {
            key,
            value: Some(value),
        }));
        let mut writer = part.writer;
        writer.end(Some(kv)).map_err(pl_err(&part.tmp))?;
        let mut f = writer.into_inner();
        f.flush()
            .map_err(|e| SinkError::io(SINK, "write", &part.tmp, e))?;
        let file = f.inner.into_inner().map_err(|e| {
            SinkError::io(
                SINK,
                "write",
                &part.tmp,
                std::io::Error::other(e.to_string()),
            )
        })?;
        self.stale.retain(|p| p != &part.final_path);
        self.submitted.push(part.final_path.clone());
        self.closer.submit(CloseJob {
            file,
            tmp: part.tmp,
            final_path: part.final_path,
            dir: self.dir.clone(),
        })
    }

    /// Drops the open part and removes its temporary. Returns nothing when no part of this
    /// run was handed over yet; otherwise those parts and the previous run's leftovers,
    /// for the caller to remove once they have landed.
    fn abort(&mut self) -> Result<Vec<PathBuf>, SinkError> {
        let mut result = Ok(());
        if let Some(part) = self.open.take() {
            let tmp = part.tmp.clone();
            drop(part);
            if let Err(e) = fs::remove_file(&tmp)
                && e.kind() != std::io::ErrorKind::NotFound
            {
                result = Err(SinkError::io(SINK, "remove temporary", &tmp, e));
            }
        }
        self.buf.clear();
        self.buffered = 0;
        let mut parts = std::mem::take(&mut self.submitted);
        if parts.is_empty() {
            self.stale.clear();
        } else {
            parts.append(&mut self.stale);
        }
        result.map(|()| parts)
    }

    fn close(&mut self, complete: bool) -> Result<(), SinkError> {
        self.flush_row_group()?;
        if self.open.is_none() && self.next_part == 0 {
            self.open_part()?;
        }
        self.close_part(if complete { "complete" } else { "incomplete" })?;
        for p in std::mem::take(&mut self.stale) {
            fs::remove_file(&p)
                .map_err(|e| SinkError::io(SINK, "remove part of an earlier run", &p, e))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
