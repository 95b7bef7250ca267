//! One table of one stream: its column buffers, the part being written (row groups through
//! polars' Parquet layer into a hidden `.inprogress` file), rolling to a new part, and the
//! hand-over of finished parts to the [`Closer`](super::closer::Closer).

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use polars::error::PolarsError;
use polars_arrow::array::{Array, BooleanArray, PrimitiveArray, Utf8Array};
use polars_arrow::datatypes::{ArrowDataType, ArrowSchema, Field};
use polars_parquet::parquet::error::ParquetError;
use polars_parquet::write::{
    CompressedPage, CompressionOptions, DynIter, DynStreamingIterator, Encoding,
    FallibleStreamingIterator, FileWriter, KeyValue, Page, ParquetType, StatisticsOptions, Version,
    WriteOptions, array_to_columns, schema_to_metadata_key, to_parquet_schema,
};

use super::closer::{CloseJob, Closer, wait_until_closed};
use super::pages::PageCompressor;
use super::plain::{PlainPage, Uncompressed, f64_pages, null_f64_pages};
use super::{ParquetCompression, ParquetOptions, SINK, codec, units_json};
use crate::writeback::WritebackFile;
use crate::{SinkError, StreamInfo};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Kind {
    F64,
    U64,
    Str,
    /// Float64, every value null (a column the run does not solve).
    F64Null,
    /// Float64, null where a row has no value.
    OptF64,
    /// Boolean, null where a row has no value.
    Bool,
    /// UInt64, null where a row has no value.
    OptU64,
}

pub(super) fn col_f64(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::F64)
}
pub(super) fn col_u64(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::U64)
}
pub(super) fn col_str(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::Str)
}
pub(super) fn col_opt_f64(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::OptF64)
}
pub(super) fn col_opt_u64(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::OptU64)
}
pub(super) fn col_bool(name: &str) -> (String, Kind) {
    (name.to_string(), Kind::Bool)
}

pub(super) enum ColBuf {
    F64(Vec<f64>),
    U64(Vec<u64>),
    Str(Vec<String>),
    /// An all-null Float64 column: only its length.
    Null(usize),
    /// A nullable Float64 column.
    OptF64(Vec<Option<f64>>),
    /// A Boolean column, null where a row has no value.
    Bool(Vec<Option<bool>>),
    /// A nullable UInt64 column.
    OptU64(Vec<Option<u64>>),
}

impl ColBuf {
    pub(super) fn new(kind: Kind, cap: usize) -> Self {
        match kind {
            Kind::F64 => Self::F64(Vec::with_capacity(cap)),
            Kind::U64 => Self::U64(Vec::with_capacity(cap)),
            Kind::Str => Self::Str(Vec::with_capacity(cap)),
            Kind::F64Null => Self::Null(0),
            Kind::OptF64 => Self::OptF64(Vec::with_capacity(cap)),
            Kind::Bool => Self::Bool(Vec::with_capacity(cap)),
            Kind::OptU64 => Self::OptU64(Vec::with_capacity(cap)),
        }
    }
    pub(super) fn push_opt_f64(&mut self, v: Option<f64>) {
        match self {
            Self::OptF64(c) => c.push(v),
            Self::F64(c) => c.push(v.unwrap_or(f64::NAN)),
            Self::Null(n) => *n += 1,
            _ => {}
        }
    }
    pub(super) fn push_opt_u64(&mut self, v: Option<u64>) {
        if let Self::OptU64(c) = self {
            c.push(v);
        }
    }
    pub(super) fn push_bool(&mut self, v: Option<bool>) {
        if let Self::Bool(c) = self {
            c.push(v);
        }
    }
    // The column kinds are fixed per table by `begin_stream`, so a mismatch is a bug in this
    // file; it would show as a column shorter than the others, which polars rejects.
    pub(super) fn push_f64(&mut self, v: f64) {
        match self {
            Self::F64(c) => c.push(v),
            Self::Null(n) => *n += 1,
            _ => {}
        }
    }
    pub(super) fn push_u64(&mut self, v: u64) {
        if let Self::U64(c) = self {
            c.push(v);
        }
    }
    pub(super) fn push_str(&mut self, v: &str) {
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
            Self::OptF64(v) => PrimitiveArray::<f64>::from(v).boxed(),
            Self::Bool(v) => BooleanArray::from(v).boxed(),
            Self::OptU64(v) => PrimitiveArray::<u64>::from(v).boxed(),
        }
    }
}

pub(super) struct OpenPart {
    pub(super) tmp: PathBuf,
    pub(super) final_path: PathBuf,
    pub(super) writer: FileWriter<WritebackFile>,
    pub(super) rows: usize,
}

/// One table of one stream: a column buffer and the part being written.
pub(super) struct Table {
    pub(super) dir: PathBuf,
    pub(super) columns: Vec<(String, Kind)>,
    pub(super) schema: ArrowSchema,
    parquet_fields: Vec<ParquetType>,
    /// Per column: write options (statistics on or off) and encoding.
    col_opts: Vec<WriteOptions>,
    file_opts: WriteOptions,
    pub(super) buf: Vec<ColBuf>,
    pub(super) buffered: usize,
    /// Rows to reserve in each fresh column buffer.
    prealloc: usize,
    pub(super) row_group_rows: usize,
    pub(super) part_max_rows: usize,
    next_part: usize,
    pub(super) open: Option<OpenPart>,
    static_meta: Vec<(String, String)>,
    /// Makes finished parts durable and renames them into place.
    pub(super) closer: Arc<Closer>,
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

/// A column's pages made in `plain.rs`, compressed as polars' would be (or written as they
/// are, uncompressed).
fn plain_pages(
    pages: Vec<PlainPage>,
    compression: CompressionOptions,
) -> Result<DynStreamingIterator<'static, CompressedPage, PolarsError>, PolarsError> {
    if compression == CompressionOptions::Uncompressed {
        return Ok(DynStreamingIterator::new(Uncompressed::new(pages)));
    }
    let pages = pages.into_iter().map(|p| Ok(p.into_page()));
    compressed(DynIter::new(pages), compression)
}

fn part_name(i: usize) -> String {
    format!("part-{i:05}.parquet")
}

fn pl_err(path: &Path) -> impl Fn(polars::error::PolarsError) -> SinkError + '_ {
    move |e| SinkError::Parquet {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// One column chunk of a row group: its pages, compressed one at a time as the writer asks.
fn compressed(
    pages: DynIter<'static, Result<Page, PolarsError>>,
    compression: CompressionOptions,
) -> Result<DynStreamingIterator<'static, CompressedPage, PolarsError>, PolarsError> {
    let pages = DynIter::new(pages.map(|p| p.map_err(|e| ParquetError::OutOfSpec(e.to_string()))));
    let compressed = PageCompressor::new(pages, compression)
        .map_err(|e| PolarsError::ComputeError(e.to_string().into()));
    Ok(DynStreamingIterator::new(compressed))
}

impl Table {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn begin(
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
                Kind::F64 | Kind::F64Null | Kind::OptF64 => ArrowDataType::Float64,
                Kind::U64 | Kind::OptU64 => ArrowDataType::UInt64,
                Kind::Str => ArrowDataType::LargeUtf8,
                Kind::Bool => ArrowDataType::Boolean,
            };
            Field::new(
                n.as_str().into(),
                dt,
                matches!(k, Kind::F64Null | Kind::OptF64 | Kind::Bool | Kind::OptU64),
            )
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
        let final_path = self.dir.join(part_name(self.next_part));
        // `.part-NNNNN.parquet.inprogress`: what `begin` cleans up after a run that died.
        let tmp = wheelvib_fsio::temp_path(&final_path, "");
        let f = WritebackFile::create(&tmp).map_err(|e| SinkError::io(SINK, "create", &tmp, e))?;
        let writer = FileWriter::new_with_parquet_schema(
            f,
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

    pub(super) fn push_f64_rows(&mut self, cols: &[&[f64]]) -> Result<(), SinkError> {
        let n = cols.first().map_or(0, |c| c.len());
        let mut at = 0;
        while at < n {
            let take = (self.capacity() - self.buffered).min(n - at);
            for (b, c) in self.buf.iter_mut().zip(cols) {
                match b {
                    ColBuf::F64(v) => v.extend_from_slice(&c[at..at + take]),
                    ColBuf::Null(len) => *len += take,
                    ColBuf::OptF64(v) => {
                        v.extend(c[at..at + take].iter().map(|x| (!x.is_nan()).then_some(*x)))
                    }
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

    pub(super) fn push_row(&mut self, f: impl FnOnce(&mut [ColBuf])) -> Result<(), SinkError> {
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
            // An all-null Float64 column's pages are only its definition levels, made in
            // `plain.rs` without polars' 8 MiB zeroed buffer.
            let nulls = match &b {
                ColBuf::Null(n) => Some(*n),
                ColBuf::OptF64(v) if v.iter().all(Option::is_none) => Some(v.len()),
                _ => None,
            };
            if let Some(pages) = nulls.and_then(|n| null_f64_pages(n, type_, *opts)) {
                columns.push(plain_pages(pages, opts.compression));
                continue;
            }
            // A required Float64 column's pages borrow its values (`plain.rs`); the others,
            // and what that path hands back, go through polars with plain encoding:
            // polars' default would first estimate every column's cardinality to try a
            // dictionary, which never pays off for sampled signals.
            let array = match b {
                ColBuf::F64(v) => match f64_pages(v, type_, *opts) {
                    Ok(pages) => {
                        columns.push(plain_pages(pages, opts.compression));
                        continue;
                    }
                    Err(v) => PrimitiveArray::from_vec(v).boxed(),
                },
                b => b.into_array(),
            };
            let pages =
                array_to_columns(array, type_.clone(), *opts, &[Encoding::Plain]).map_err(&err)?;
            let compression = opts.compression;
            columns.extend(
                pages
                    .into_iter()
                    .map(move |pages| compressed(DynIter::new(pages), compression)),
            );
        }
        part.writer
            .write(height as u64, DynIter::new(columns.into_iter()))
            .map_err(&err)?;
        part.rows += height;
        Ok(())
    }

    /// Removes the part in progress, if any (a table dropped unclosed does the same).
    pub(super) fn discard_open(&mut self) {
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
        let file = writer
            .into_inner()
            .finish()
            .map_err(|e| SinkError::io(SINK, "write", &part.tmp, e))?;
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
    pub(super) fn abort(&mut self) -> Result<Vec<PathBuf>, SinkError> {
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

    pub(super) fn close(&mut self, complete: bool) -> Result<(), SinkError> {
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
