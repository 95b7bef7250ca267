//! Streaming readers for recorded road-excitation files (CSV and Parquet).
//!
//! A [`RecordingReader`] yields [`ExcitationChunk`]s of `chunk_rows` rows and validates
//! every row as it goes: missing columns, empty or non-numeric values, NaN/infinity,
//! truncated rows, non-monotonic or non-uniform time and gaps are errors naming the file,
//! the 1-based data row (plus the file line for CSV) and the column.
//!
//! Because nothing may be half-written on error (docs/interfaces.md), commands call
//! [`validate`] first: a constant-memory streaming pass over the whole file that returns a
//! [`RecordingSummary`], and only then open the file again with [`open`] to process it.
//!
//! Memory: CSV is parsed record by record into a reused `csv::ByteRecord`; Parquet is read
//! in blocks of [`parquet_block_rows`] rows with polars' `ParquetReader::with_slice`
//! (memory-mapped file, only the row groups overlapping the block decoded, the footer
//! parsed once). Neither ever holds more than one block plus one chunk.
//!
//! The parts: `csv` and `parquet` (the two file sources, each reading `t_s` and a list of
//! data columns), `number` (CSV numbers), `time` (checks of the time column). Acceleration
//! recordings use the same sources through [`crate::accel`].

mod csv;
pub mod mapped;
mod number;
mod parquet;
mod time;

use std::path::{Path, PathBuf};

use wheelvib_wire::{ExcitationChunk, ROAD_COLUMNS, Road, parse_acc_column};

pub(crate) use self::csv::Columns;
use self::csv::CsvSource;
use self::mapped::MappedSource;
use self::parquet::ParquetSource;
use self::time::TimeChecker;
pub(crate) use self::time::{IncreasingTime, TimeRule};
use crate::IngestError;

/// Relative tolerance of the uniform-sampling check.
pub const UNIFORM_REL_TOL: f64 = 1e-6;
/// Decoded values per Parquet read, bytes (all the columns read, together).
pub const PARQUET_BLOCK_BYTES: usize = 16 << 20;
/// Fewest rows per Parquet read.
pub const PARQUET_MIN_BLOCK_ROWS: usize = 65_536;

/// Rows decoded per Parquet read of `columns` columns (the time column included):
/// [`PARQUET_BLOCK_BYTES`] of `f64` values, at least [`PARQUET_MIN_BLOCK_ROWS`] (699 050
/// rows for time, road and speed).
///
/// polars decodes whole data pages (about 1 MiB each as polars writes them): a block that
/// starts or ends inside a page decodes that page again for the next block. With 64 Ki-row
/// blocks most pages were decompressed twice; with blocks of this size a recording of up to
/// 11 minutes at 1 kHz is decoded once, and a longer one wastes at most a page per column
/// per block (docs/performance.md).
pub fn parquet_block_rows(columns: usize) -> usize {
    (PARQUET_BLOCK_BYTES / (8 * columns.max(1))).max(PARQUET_MIN_BLOCK_ROWS)
}
/// Default rows per chunk.
pub const DEFAULT_CHUNK_ROWS: usize = 1000;
/// Rows per chunk when a whole recording is read in one pass (validation, the replay spool,
/// `simulate` and `validate` of acceleration records): large enough that per-chunk costs
/// vanish, small enough to stay in the cache.
pub const READ_CHUNK_ROWS: usize = 8192;

/// Which road columns a recording has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `front_m` and `rear_m`.
    FrontRear,
    /// `road_m`, with or without `speed_m_s`.
    RoadSpeed {
        /// True when `speed_m_s` is present.
        speed: bool,
    },
}

impl Layout {
    /// The data columns after `t_s`, in chunk order.
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            Layout::FrontRear => &["front_m", "rear_m"],
            Layout::RoadSpeed { speed: true } => &["road_m", "speed_m_s"],
            Layout::RoadSpeed { speed: false } => &["road_m"],
        }
    }

    /// The road of a chunk of this layout from its data columns in [`Layout::columns`]
    /// order (`b` is ignored when the layout has one data column).
    pub fn road(self, a: Vec<f64>, b: Vec<f64>) -> Road {
        match self {
            Layout::FrontRear => Road::FrontRear {
                front_m: a,
                rear_m: b,
            },
            Layout::RoadSpeed { speed } => Road::RoadSpeed {
                road_m: a,
                speed_m_s: speed.then_some(b),
            },
        }
    }
}

/// Reading options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReadOptions {
    /// Rows per chunk (at least 2).
    pub chunk_rows: usize,
    /// Accept gaps (time steps of a whole multiple ≥ 2 of the sampling interval) and only
    /// report them in the summary. Off by default: a gap is an error for file input.
    pub allow_gaps: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            chunk_rows: DEFAULT_CHUNK_ROWS,
            allow_gaps: false,
        }
    }
}

/// A span of missing samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapInfo {
    /// 1-based data row after the gap.
    pub row: u64,
    /// Last time before the gap (s).
    pub t_before_s: f64,
    /// First time after the gap (s).
    pub t_after_s: f64,
    /// Number of missing samples.
    pub missing_samples: u64,
}

/// What [`validate`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingSummary {
    /// Data rows.
    pub rows: u64,
    /// Sampling interval (s).
    pub dt_s: f64,
    /// First time (s).
    pub t0_s: f64,
    /// Last time (s).
    pub t_end_s: f64,
    /// Road columns.
    pub layout: Layout,
    /// Columns present but not used (ignored, with a note).
    pub ignored_columns: Vec<String>,
    /// Gaps (only non-empty with [`ReadOptions::allow_gaps`]).
    pub gaps: Vec<GapInfo>,
}

impl RecordingSummary {
    /// A one-line note about ignored columns, if any.
    pub fn ignored_note(&self) -> Option<String> {
        (!self.ignored_columns.is_empty()).then(|| {
            format!(
                "ignoring unknown column(s): {}",
                self.ignored_columns.join(", ")
            )
        })
    }
}

/// What is known about a recording once opened.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingMeta {
    /// The file.
    pub path: PathBuf,
    /// Road columns.
    pub layout: Layout,
    /// Columns present but not used.
    pub ignored_columns: Vec<String>,
    /// Sampling interval from the first two rows (s).
    pub dt_s: f64,
    /// First time (s).
    pub t0_s: f64,
    /// Number of data rows, when the format records it (Parquet).
    pub rows: Option<u64>,
}

/// Validates a whole recording with default options (gaps are errors). Constant memory.
pub fn validate(path: &Path) -> Result<RecordingSummary, IngestError> {
    validate_with(
        path,
        ReadOptions {
            chunk_rows: READ_CHUNK_ROWS,
            ..ReadOptions::default()
        },
    )
}

/// Validates a whole recording with the given options. Constant memory.
pub fn validate_with(path: &Path, opts: ReadOptions) -> Result<RecordingSummary, IngestError> {
    let mut reader = open_with(path, opts)?;
    for chunk in reader.by_ref() {
        chunk?;
    }
    Ok(reader.summary())
}

/// Opens a recording with default options, choosing CSV or Parquet by extension.
pub fn open(path: &Path) -> Result<RecordingReader, IngestError> {
    open_with(path, ReadOptions::default())
}

/// Opens a recording, choosing CSV (`.csv`) or Parquet (`.parquet`, `.pq`) by extension.
/// Reads the header and the first chunk (so `meta().dt_s` is known).
pub fn open_with(path: &Path, opts: ReadOptions) -> Result<RecordingReader, IngestError> {
    let source = Source::open(path)?;
    let header = source.header().to_vec();
    let rows = source.rows();
    let (layout, ignored) = resolve_columns(path, &header)?;
    let columns = Columns::find(&header, layout.columns());
    let mut reader = RecordingReader {
        path: path.into(),
        source,
        columns,
        layout,
        ignored,
        opts: ReadOptions {
            chunk_rows: opts.chunk_rows.max(2),
            ..opts
        },
        time: TimeChecker::new(opts.allow_gaps),
        pending: None,
        done: false,
        rows_hint: rows,
    };
    let first = reader.read_chunk()?;
    match reader.time.rows {
        0 => {
            return Err(IngestError::Empty {
                path: path.into(),
                what: "no data rows",
            });
        }
        1 => {
            return Err(IngestError::TooShort {
                path: path.into(),
                rows: 1,
            });
        }
        _ => {}
    }
    reader.pending = first;
    Ok(reader)
}

/// What a recording's columns say it carries (from its header alone, see [`detect`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RecordingKind {
    /// Road heights (`front_m`/`rear_m` or `road_m`): read with [`open`].
    Road,
    /// Accelerations measured at masses (`<mass>_acc_m_s2` / `<mass>_acc_g`, these column
    /// names in file order): read with [`crate::accel::open_accel`].
    Acceleration {
        /// The acceleration columns.
        columns: Vec<String>,
    },
}

/// Reads only the header of a recording and says what it carries. Refuses a header without
/// `t_s`, with a column twice, or with both road and acceleration columns; a header with
/// neither is [`RecordingKind::Road`] (whose reader then names the missing columns).
pub fn detect(path: &Path) -> Result<RecordingKind, IngestError> {
    detect_with_road(path).map(|(kind, _)| kind)
}

/// [`detect`], with the header's road columns (`front_m`, `rear_m`, `road_m`, in file
/// order; empty for an acceleration recording or a header with neither).
pub(crate) fn detect_with_road(path: &Path) -> Result<(RecordingKind, Vec<String>), IngestError> {
    let source = Source::open(path)?;
    check_header(path, source.header())?;
    let pick = |keep: fn(&str) -> bool| -> Vec<String> {
        source
            .header()
            .iter()
            .filter(|h| keep(h))
            .cloned()
            .collect()
    };
    let columns = pick(|h| parse_acc_column(h).is_some());
    let road = pick(is_road_column);
    Ok(if columns.is_empty() {
        (RecordingKind::Road, road)
    } else {
        (RecordingKind::Acceleration { columns }, road)
    })
}

/// A road height column: `front_m`, `rear_m` or `road_m`.
fn is_road_column(h: &str) -> bool {
    ROAD_COLUMNS[..3].contains(&h)
}

/// [`detect`], for a file read through a recording map (`None`: [`detect`]): a mapped file
/// is an acceleration recording whose columns are the map's canonical channels. Checks the
/// map against the file's header (every column it names must be there).
pub fn detect_with(
    path: &Path,
    map: Option<&crate::map::RecordingMap>,
) -> Result<RecordingKind, IngestError> {
    let Some(map) = map else {
        return detect(path);
    };
    let source = Source::open_mapped(path, map, &[])?;
    Ok(RecordingKind::Acceleration {
        columns: source.header()[1..].to_vec(),
    })
}

/// The checks every recording's header passes: no column twice, `t_s` present, not both
/// road and acceleration columns.
pub(crate) fn check_header(path: &Path, header: &[String]) -> Result<(), IngestError> {
    for (i, h) in header.iter().enumerate() {
        if header[..i].contains(h) {
            return Err(IngestError::DuplicateColumn {
                path: path.into(),
                column: h.clone(),
            });
        }
    }
    if !header.iter().any(|h| h == "t_s") {
        return Err(IngestError::MissingColumn {
            path: path.into(),
            column: "t_s".into(),
            found: header.to_vec(),
        });
    }
    let acc = header.iter().find(|h| parse_acc_column(h).is_some());
    let road = header.iter().find(|h| is_road_column(h));
    if let (Some(acc), Some(road)) = (acc, road) {
        return Err(IngestError::MixedColumns {
            path: path.into(),
            road_column: road.clone(),
            acc_column: acc.clone(),
        });
    }
    Ok(())
}

fn resolve_columns(path: &Path, header: &[String]) -> Result<(Layout, Vec<String>), IngestError> {
    check_header(path, header)?;
    let has = |n: &str| header.iter().any(|h| h == n);
    let missing = |c: &str| IngestError::MissingColumn {
        path: path.into(),
        column: c.into(),
        found: header.to_vec(),
    };
    let acc: Vec<String> = header
        .iter()
        .filter(|h| parse_acc_column(h).is_some())
        .cloned()
        .collect();
    if !acc.is_empty() {
        return Err(IngestError::AccelerationRecording {
            path: path.into(),
            columns: acc,
        });
    }
    let layout = match (has("front_m"), has("rear_m"), has("road_m")) {
        (true, true, false) => Layout::FrontRear,
        (false, false, true) => Layout::RoadSpeed {
            speed: has("speed_m_s"),
        },
        (_, _, true) => return Err(IngestError::AmbiguousRoad { path: path.into() }),
        (true, false, false) => return Err(missing("rear_m")),
        (false, true, false) => return Err(missing("front_m")),
        (false, false, false) => return Err(missing("road_m (or front_m and rear_m)")),
    };
    let used: Vec<&str> = std::iter::once("t_s")
        .chain(layout.columns().iter().copied())
        .collect();
    let ignored = header
        .iter()
        .filter(|h| !used.contains(&h.as_str()))
        .cloned()
        .collect();
    Ok((layout, ignored))
}

/// A recording file: CSV or Parquet, chosen by extension.
#[allow(clippy::large_enum_variant)] // one per reader, never moved in bulk
pub(crate) enum Source {
    /// `.csv`
    Csv(CsvSource),
    /// `.parquet`, `.pq`
    Parquet(ParquetSource),
    /// A logger's text file read through a recording map.
    Mapped(MappedSource),
}

impl Source {
    /// Opens a recording, choosing CSV (`.csv`) or Parquet (`.parquet`, `.pq`) by extension,
    /// and reads its header.
    pub fn open(path: &Path) -> Result<Self, IngestError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("csv") => Ok(Source::Csv(CsvSource::open(path)?)),
            Some("parquet" | "pq") => Ok(Source::Parquet(ParquetSource::open(path)?)),
            _ => Err(IngestError::UnsupportedFormat { path: path.into() }),
        }
    }

    /// Opens `path` through a recording map (any text file; a Parquet file is refused),
    /// with the sensors' rotations from a scan.
    pub fn open_mapped(
        path: &Path,
        map: &crate::map::RecordingMap,
        frames: &[mapped::SensorFrame],
    ) -> Result<Self, IngestError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if matches!(ext.as_deref(), Some("parquet" | "pq")) {
            return Err(crate::map::map_error(
                &map.path,
                "-",
                path.display().to_string(),
                "a recording map reads text files (CSV and the like); a Parquet file is read \
                 by its column names: t_s and <mass>_acc_m_s2 / <mass>_acc_g",
            ));
        }
        Ok(Source::Mapped(MappedSource::open(path, map, frames)?))
    }

    /// Column names.
    pub fn header(&self) -> &[String] {
        match self {
            Source::Csv(s) => &s.header,
            Source::Parquet(s) => &s.header,
            Source::Mapped(s) => &s.header,
        }
    }

    /// Data rows, when the format records them (Parquet).
    pub fn rows(&self) -> Option<u64> {
        match self {
            Source::Csv(_) | Source::Mapped(_) => None,
            Source::Parquet(s) => Some(s.total_rows as u64),
        }
    }

    /// Reads up to `n` more rows of `columns` (see the sources' `read`).
    pub fn read(
        &mut self,
        path: &Path,
        columns: &Columns,
        n: usize,
        time: &mut impl TimeRule,
        t: &mut Vec<f64>,
        data: &mut [Vec<f64>],
    ) -> Result<(), IngestError> {
        match self {
            Source::Csv(s) => s.read(path, columns, n, time, t, data),
            Source::Parquet(s) => s.read(path, columns, n, time, t, data),
            Source::Mapped(s) => s.read(path, columns, n, time, t, data),
        }
    }
}

/// A validated, streaming reader of one recording: an iterator of chunks.
pub struct RecordingReader {
    path: PathBuf,
    source: Source,
    columns: Columns,
    layout: Layout,
    ignored: Vec<String>,
    opts: ReadOptions,
    time: TimeChecker,
    pending: Option<ExcitationChunk>,
    done: bool,
    rows_hint: Option<u64>,
}

impl std::fmt::Debug for RecordingReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingReader")
            .field("path", &self.path)
            .field("layout", &self.layout)
            .finish()
    }
}

impl RecordingReader {
    /// What is known so far about the recording.
    pub fn meta(&self) -> RecordingMeta {
        RecordingMeta {
            path: self.path.clone(),
            layout: self.layout,
            ignored_columns: self.ignored.clone(),
            dt_s: self.time.dt_s,
            t0_s: self.time.t0_s,
            rows: self.rows_hint,
        }
    }

    /// Changes the rows per chunk for the chunks still to come (at least 2; the first chunk
    /// was read at open with the options given there).
    pub fn set_chunk_rows(&mut self, chunk_rows: usize) {
        self.opts.chunk_rows = chunk_rows.max(2);
    }

    /// Rows per chunk.
    pub fn chunk_rows(&self) -> usize {
        self.opts.chunk_rows
    }

    /// Summary of the rows read so far (complete once the iterator is exhausted).
    pub fn summary(&self) -> RecordingSummary {
        RecordingSummary {
            rows: self.time.rows,
            dt_s: self.time.dt_s,
            t0_s: self.time.t0_s,
            t_end_s: self.time.prev_t_s,
            layout: self.layout,
            ignored_columns: self.ignored.clone(),
            gaps: self.time.gaps.clone(),
        }
    }

    fn read_chunk(&mut self) -> Result<Option<ExcitationChunk>, IngestError> {
        let n = self.opts.chunk_rows;
        let ncols = self.layout.columns().len();
        let mut t = Vec::with_capacity(n);
        let mut data = [
            Vec::with_capacity(n),
            Vec::with_capacity(if ncols == 2 { n } else { 0 }),
        ];
        self.source.read(
            &self.path,
            &self.columns,
            n,
            &mut self.time,
            &mut t,
            &mut data[..ncols],
        )?;
        if t.is_empty() {
            return Ok(None);
        }
        let [a, b] = data;
        Ok(Some(ExcitationChunk {
            gps: None,
            t_s: t,
            road: self.layout.road(a, b),
        }))
    }
}

impl Iterator for RecordingReader {
    type Item = Result<ExcitationChunk, IngestError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(c) = self.pending.take() {
            return Some(Ok(c));
        }
        if self.done {
            return None;
        }
        match self.read_chunk() {
            Ok(Some(c)) => Some(Ok(c)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}
