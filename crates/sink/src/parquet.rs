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
//! ([`StreamInfo::metadata`]), among them, for a band-limited run, [`crate::BAND_LIMIT_KEY`]
//! and [`crate::BAND_LIMIT_NOTE_KEY`]: then the `exposure` table has a `band_limit_hz`
//! column (absent at full band, so that full-band outputs are unchanged) and the sink's
//! report carries the note.
//!
//! [`ParquetOptions::tables`] picks the tables written (the others get no folder), and
//! [`ParquetOptions::response_decimation`] writes the response table at a lower rate
//! ([`Decimation`]).

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use polars_parquet::write::{CompressionOptions, ZstdLevel};
use wheelvib_exposure::alarm::{Alarm, ExposureRow, SpectrumRow};
use wheelvib_exposure::segment::SegmentRow;
use wheelvib_solver::response::{ResponseChunk, WindowSummary};
use wheelvib_wire::stream::StreamId;

use crate::guard::Guard;
use crate::units::units_json;
use crate::{Sink, SinkError, SinkReport, StreamInfo};

mod closer;
mod pages;
mod plain;
mod select;
mod status;
mod table;

use closer::Closer;
use select::Decimator;
pub use select::{Decimation, DecimationMode, TableName, TableSet};
pub use status::{PartInfo, stream_parts};
use table::{Kind, Table, col_bool, col_f64, col_opt_f64, col_opt_u64, col_str, col_u64};

const SINK: &str = "parquet";
const GUARD: Guard = Guard(SINK);

/// Table names, in the order they are written.
pub const TABLES: [&str; 6] = [
    "response", "windows", "alarms", "exposure", "spectra", "segments",
];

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
    /// Notes for the report: the streams whose weighted metrics are band-limited.
    notes: Vec<String>,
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
            notes: Vec::new(),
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
    fn reads_response(&self) -> bool {
        self.opts.tables.contains(TableName::Response)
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
        let mut exposure_cols = vec![
            col_str("location"),
            col_f64("duration_s"),
            col_f64("aw_m_s2"),
            col_f64("mtvv_m_s2"),
            col_f64("vdv_m_s1_75"),
            col_f64("crest_factor"),
            col_f64("a8_m_s2"),
            col_str("source"),
            // Triaxial (docs/outputs.md): per axis, the vector sum, the total VDV, the
            // Directive basis and the ISO 2631-1 §6.3.3 check.
            col_opt_f64("aw_x_m_s2"),
            col_opt_f64("aw_y_m_s2"),
            col_f64("aw_z_m_s2"),
            col_opt_f64("mtvv_x_m_s2"),
            col_opt_f64("mtvv_y_m_s2"),
            col_f64("mtvv_z_m_s2"),
            col_opt_f64("vdv_x_m_s1_75"),
            col_opt_f64("vdv_y_m_s1_75"),
            col_f64("vdv_z_m_s1_75"),
            col_opt_f64("crest_factor_x"),
            col_opt_f64("crest_factor_y"),
            col_f64("crest_factor_z"),
            col_f64("av_m_s2"),
            col_f64("vdv_total_m_s1_75"),
            col_str("a8_basis_axis"),
            col_bool("vdv_required"),
            // At the seat: motion sickness, SEAT and ISO 2631-5.
            col_opt_f64("msdv_m_s1_5"),
            col_opt_f64("seat_pct"),
            col_opt_f64("dz_m_s2"),
            col_opt_f64("dzd_m_s2"),
            col_opt_f64("sd_mpa"),
            col_opt_f64("r_factor"),
            col_opt_f64("p_injury"),
            col_bool("iso2631_5_applies"),
        ];
        // A band-limited run (an acceleration record below 250 Hz) says so on every
        // exposure row; a full-band run's table is as it always was.
        let band_limited = info
            .metadata
            .iter()
            .any(|(k, _)| k == crate::BAND_LIMIT_KEY);
        if band_limited {
            exposure_cols.push(col_f64("band_limit_hz"));
        }
        if let Some((_, note)) = info
            .metadata
            .iter()
            .find(|(k, _)| k == crate::BAND_LIMIT_NOTE_KEY)
        {
            let note = format!("{}/{}: {note}", info.id.trial, info.id.chair);
            if !self.notes.contains(&note) {
                self.notes.push(note);
            }
        }
        // GPS columns are null where there is no fix.
        let first_gps = schema.col_gps(0);
        let response_cols = schema
            .columns
            .iter()
            .enumerate()
            .map(|(i, c)| match i >= first_gps {
                true => col_opt_f64(c),
                false => solved_or_null(c.clone(), schema.is_solved(i)),
            })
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
            spectra: mk(
                TableName::Spectra,
                vec![
                    col_str("location"),
                    col_str("source"),
                    col_opt_u64("window"),
                    col_f64("t_start_s"),
                    col_f64("t_end_s"),
                    col_f64("band_hz"),
                    col_f64("centre_hz"),
                    col_f64("rms_m_s2"),
                ],
            )?,
            segments: match segment_tags(info) {
                None => None,
                Some(tags) => mk(TableName::Segments, segment_cols(&tags))?,
            },
            decimator: decimation.map(|(d, stride)| Decimator::new(stride, d.mode, n_columns)),
            n_links: schema.n_links(),
            n_measured: schema.measured.len(),
            n_columns,
            band_limited,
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
        const EXPOSURE_BAND_LIMIT_COL: usize = 32;
        // ISO 2631-1 §6.3.3 says so when the r.m.s. alone underestimates: so do we.
        for r in rows
            .iter()
            .filter(|r| r.vdv_required && r.location == "seat")
        {
            let note = format!(
                "{id} {} ({}): ISO 2631-1 §6.3.3: MTVV / a_w or VDV / (a_w T^¼) is above 1.5 \
                 or 1.75 on some axis, so the basic r.m.s. method underestimates this \
                 exposure: judge it by the VDV (`vdv_required` in the exposure table)",
                r.location,
                r.source.as_str()
            );
            if !self.notes.contains(&note) {
                self.notes.push(note);
            }
        }
        let s = self.stream(id)?;
        let band_limited = s.band_limited;
        let Some(t) = s.exposure.as_mut() else {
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
                b[8].push_opt_f64(r.aw_x_m_s2);
                b[9].push_opt_f64(r.aw_y_m_s2);
                b[10].push_f64(r.aw_m_s2);
                b[11].push_opt_f64(r.mtvv_x_m_s2);
                b[12].push_opt_f64(r.mtvv_y_m_s2);
                b[13].push_f64(r.mtvv_m_s2);
                b[14].push_opt_f64(r.vdv_x_m_s1_75);
                b[15].push_opt_f64(r.vdv_y_m_s1_75);
                b[16].push_f64(r.vdv_m_s1_75);
                b[17].push_opt_f64(r.crest_factor_x);
                b[18].push_opt_f64(r.crest_factor_y);
                b[19].push_f64(r.crest_factor);
                b[20].push_f64(r.av_m_s2);
                b[21].push_f64(r.vdv_total_m_s1_75);
                b[22].push_str(r.a8_basis_axis.as_str());
                b[23].push_bool(Some(r.vdv_required));
                b[24].push_opt_f64(r.msdv_m_s1_5);
                b[25].push_opt_f64(r.seat_pct);
                push_spinal(&mut b[26..32], r.spinal.as_ref());
                if band_limited {
                    // Every row of a band-limited stream has its band limit.
                    b[EXPOSURE_BAND_LIMIT_COL].push_f64(r.band_limit_hz.unwrap_or(f64::NAN));
                }
            })?;
        }
        Ok(())
    }

    fn segments(&mut self, id: &StreamId, rows: &[SegmentRow]) -> Result<(), SinkError> {
        let s = self.stream(id)?;
        let Some(t) = s.segments.as_mut() else {
            return Ok(());
        };
        let tags: Vec<String> = t.columns[SEGMENT_COLS.len()..]
            .iter()
            .map(|(name, _)| name.clone())
            .collect();
        for r in rows {
            t.push_row(|b| {
                b[0].push_str(&r.label);
                b[1].push_f64(r.start_s);
                b[2].push_f64(r.end_s);
                b[3].push_f64(r.duration_s);
                b[4].push_str(&r.location);
                b[5].push_u64(r.sample_count);
                b[6].push_f64(r.aw_m_s2);
                b[7].push_f64(r.mtvv_m_s2);
                b[8].push_f64(r.vdv_m_s1_75);
                b[9].push_f64(r.crest_factor);
                b[10].push_f64(r.peak_m_s2);
                b[11].push_f64(r.energy_m2_s3);
                b[12].push_opt_f64(r.peak_strain);
                b[13].push_bool(Some(r.cut_at_end));
                push_spinal(&mut b[14..20], r.spinal.as_ref());
                for (k, name) in tags.iter().enumerate() {
                    let v = r
                        .tags
                        .iter()
                        .find(|(n, _)| n == name)
                        .map_or("", |(_, v)| v.as_str());
                    b[SEGMENT_COLS.len() + k].push_str(v);
                }
            })?;
        }
        Ok(())
    }

    fn spectrum(&mut self, id: &StreamId, rows: &[SpectrumRow]) -> Result<(), SinkError> {
        let s = self.stream(id)?;
        let Some(t) = s.spectra.as_mut() else {
            return Ok(());
        };
        for r in rows {
            t.push_row(|b| {
                b[0].push_str(&r.location);
                b[1].push_str(r.source.as_str());
                b[2].push_opt_u64(r.window);
                b[3].push_f64(r.t_start_s);
                b[4].push_f64(r.t_end_s);
                b[5].push_f64(r.band_hz);
                b[6].push_f64(r.centre_hz);
                b[7].push_f64(r.rms_m_s2);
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
            notes: self.notes.clone(),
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

/// The six ISO 2631-5 columns (`dz_m_s2` … `iso2631_5_applies`) of an `exposure` or
/// `segments` row, null where the row has no dose.
fn push_spinal(b: &mut [table::ColBuf], sp: Option<&wheelvib_exposure::SpinalRow>) {
    b[0].push_opt_f64(sp.map(|s| s.dz_m_s2));
    b[1].push_opt_f64(sp.map(|s| s.dzd_m_s2));
    b[2].push_opt_f64(sp.and_then(|s| s.sd_mpa));
    b[3].push_opt_f64(sp.and_then(|s| s.r_factor));
    b[4].push_opt_f64(sp.and_then(|s| s.p_injury));
    b[5].push_bool(sp.map(|s| s.applies));
}

// The fixed columns of the `segments` table, before its tag columns.
use wheelvib_exposure::segment::SEGMENT_COLUMNS as SEGMENT_COLS;

/// The columns of the `segments` table with the stream's tag columns (text) after the
/// fixed ones.
fn segment_cols(tags: &[String]) -> Vec<(String, Kind)> {
    let mut cols: Vec<(String, Kind)> = SEGMENT_COLS
        .iter()
        .map(|&c| match c {
            "label" | "location" => col_str(c),
            "sample_count" => col_u64(c),
            "peak_strain" | "dz_m_s2" | "dzd_m_s2" | "sd_mpa" | "r_factor" | "p_injury" => {
                col_opt_f64(c)
            }
            "cut_at_end" | "iso2631_5_applies" => col_bool(c),
            _ => col_f64(c),
        })
        .collect();
    cols.extend(tags.iter().map(|t| col_str(t)));
    cols
}

/// The tag columns of a stream that has segments ([`crate::SEGMENTS_KEY`] in its
/// metadata: the tag names, comma-separated), or `None` for a stream without.
fn segment_tags(info: &StreamInfo) -> Option<Vec<String>> {
    info.metadata
        .iter()
        .find(|(k, _)| k == crate::SEGMENTS_KEY)
        .map(|(_, v)| {
            v.split(',')
                .filter(|t| !t.is_empty())
                .map(str::to_string)
                .collect()
        })
}

struct StreamFiles {
    response: Option<Table>,
    windows: Option<Table>,
    alarms: Option<Table>,
    exposure: Option<Table>,
    spectra: Option<Table>,
    segments: Option<Table>,
    /// Decimates the response rows, when the response table is written at a lower rate.
    decimator: Option<Decimator>,
    n_links: usize,
    n_measured: usize,
    n_columns: usize,
    /// The exposure table has the `band_limit_hz` column.
    band_limited: bool,
}

impl StreamFiles {
    /// The tables written, in [`TABLES`] order.
    fn tables_mut(&mut self) -> impl Iterator<Item = &mut Table> {
        [
            self.response.as_mut(),
            self.windows.as_mut(),
            self.alarms.as_mut(),
            self.exposure.as_mut(),
            self.spectra.as_mut(),
            self.segments.as_mut(),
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

#[cfg(test)]
mod tests;
