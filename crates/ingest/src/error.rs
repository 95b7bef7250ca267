//! Errors of the ingest adapters.

use std::path::PathBuf;

/// Where a bad value sits in a file: `<file>: row <r> (line <l>)`.
fn at(row: &u64, line: &Option<u64>) -> String {
    match line {
        Some(l) => format!("row {row} (line {l})"),
        None => format!("row {row}"),
    }
}

/// `row <r> (line <l>)`, or `header` when there is no row.
fn at_opt(row: &Option<u64>, line: &Option<u64>) -> String {
    match row {
        Some(r) => at(r, line),
        None => "header".into(),
    }
}

/// Why a recording could not be read, or a live stream could not be served.
///
/// File errors name the file, the 1-based data row (and, for CSV, the 1-based line of the
/// file, the header being line 1) and the column.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// The file has no header or no data rows.
    #[error("{}: empty recording: {what}", path.display())]
    Empty {
        /// File.
        path: PathBuf,
        /// `no header row`, `no data rows`, ...
        what: &'static str,
    },
    /// Only one data row: no sampling interval.
    #[error("{}: only {rows} data row(s); at least 2 are needed to define the sampling interval", path.display())]
    TooShort {
        /// File.
        path: PathBuf,
        /// Data rows found.
        rows: u64,
    },
    /// The file extension is neither `.csv` nor `.parquet`.
    #[error("{}: unsupported recording format (use .csv or .parquet)", path.display())]
    UnsupportedFormat {
        /// File.
        path: PathBuf,
    },
    /// A required column is absent.
    #[error("{}: missing column `{column}` (found: {})", path.display(), found.join(", "))]
    MissingColumn {
        /// File.
        path: PathBuf,
        /// The required column (or the alternatives).
        column: String,
        /// The columns present.
        found: Vec<String>,
    },
    /// Both `road_m` and `front_m`/`rear_m` are present.
    #[error("{}: ambiguous road columns: give either `road_m` or both `front_m` and `rear_m`, not both", path.display())]
    AmbiguousRoad {
        /// File.
        path: PathBuf,
    },
    /// Road columns and acceleration columns in one file.
    #[error("{}: road column `{road_column}` and acceleration column `{acc_column}` in one file: a recording carries either a road or accelerations", path.display())]
    MixedColumns {
        /// File.
        path: PathBuf,
        /// A road column present.
        road_column: String,
        /// An acceleration column present.
        acc_column: String,
    },
    /// An acceleration recording where a road is expected.
    #[error("{}: an acceleration recording ({}), not a road: drive the model at a measured mass (`--drive MASS`, or `drive = \"MASS\"` in the pipeline's [source])", path.display(), columns.join(", "))]
    AccelerationRecording {
        /// File.
        path: PathBuf,
        /// Its acceleration columns.
        columns: Vec<String>,
    },
    /// An acceleration column names no mass of the model.
    #[error("{}: column `{column}`: `{mass}` is not a mass of the model (masses: {})", path.display(), known.join(", "))]
    UnknownMass {
        /// File.
        path: PathBuf,
        /// The column.
        column: String,
        /// The mass it names.
        mass: String,
        /// The model's masses.
        known: Vec<String>,
    },
    /// Two acceleration columns for one mass (in g and in m/s²).
    #[error("{}: two acceleration columns for mass `{mass}`: `{first}` and `{second}` (keep one)", path.display())]
    DuplicateChannel {
        /// File.
        path: PathBuf,
        /// The mass.
        mass: String,
        /// The first column.
        first: String,
        /// The second column.
        second: String,
    },
    /// The drive mass has no acceleration column.
    #[error("{}: no column for the drive mass `{mass}`: expected `{mass}_acc_m_s2` or `{mass}_acc_g` (found: {})", path.display(), found.join(", "))]
    MissingDriveColumn {
        /// File.
        path: PathBuf,
        /// The drive mass.
        mass: String,
        /// The columns present.
        found: Vec<String>,
    },
    /// A sampling rate under the minimum the model needs.
    #[error("{}, column `t_s`: {what} {rate_hz:.6} Hz is below the minimum {min_hz:.6} Hz: {reason}", path.display())]
    RateTooLow {
        /// File.
        path: PathBuf,
        /// `sampling rate (median)` or `resampling rate`.
        what: &'static str,
        /// The rate (Hz).
        rate_hz: f64,
        /// The minimum (Hz).
        min_hz: f64,
        /// Why (the caller's words).
        reason: String,
    },
    /// The rest interval is not inside the record.
    #[error("{}: rest interval {start_s}:{end_s} s lies outside the record ({first_t_s} to {last_t_s} s)", path.display())]
    RestOutside {
        /// File.
        path: PathBuf,
        /// Interval start (s).
        start_s: f64,
        /// Interval end (s).
        end_s: f64,
        /// First time of the record (s).
        first_t_s: f64,
        /// Last time of the record (s).
        last_t_s: f64,
    },
    /// The rest interval holds no resampled sample (e.g. it falls in a gap).
    #[error("{}: rest interval {start_s}:{end_s} s holds no samples", path.display())]
    RestEmpty {
        /// File.
        path: PathBuf,
        /// Interval start (s).
        start_s: f64,
        /// Interval end (s).
        end_s: f64,
    },
    /// A recording map refused: the map file, the key, the value and why.
    #[error("{}: {key} = {value}: {message}", map.display())]
    Map {
        /// The map file.
        map: PathBuf,
        /// The key (`time.unit`, `sensors.<name>.columns`, ...; `-` for a syntax error).
        key: String,
        /// The value as written.
        value: String,
        /// Why.
        message: String,
    },
    /// A logger file the reader cannot take as it is written (dialect, time or encoding),
    /// naming the file, the row and the column.
    #[error("{}: {}{}: {message}", path.display(), at_opt(row, line), column.as_ref().map(|c| format!(", column `{c}`")).unwrap_or_default())]
    Logger {
        /// File.
        path: PathBuf,
        /// 1-based data row, if the problem is in one.
        row: Option<u64>,
        /// File line.
        line: Option<u64>,
        /// Column.
        column: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// An events file (`--events`) that cannot be taken as written, naming the file, the
    /// row and the column.
    #[error("{}: {}{}: {message}", path.display(), row.map_or_else(|| "header".to_string(), |r| format!("row {r}")), column.as_ref().map(|c| format!(", column `{c}`")).unwrap_or_default())]
    Events {
        /// The events file.
        path: PathBuf,
        /// 1-based data row, if the problem is in one.
        row: Option<u64>,
        /// Column.
        column: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// An invalid reading option.
    #[error("invalid {name} {value}: {reason}")]
    BadReadOption {
        /// The option.
        name: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
    /// The file changed between two passes over it.
    #[error("{}: the file changed while it was read: {rows} data rows, {expected} at the first pass", path.display())]
    Changed {
        /// File.
        path: PathBuf,
        /// Rows read now.
        rows: u64,
        /// Rows at the first pass.
        expected: u64,
    },
    /// A column name appears twice.
    #[error("{}: column `{column}` appears twice in the header", path.display())]
    DuplicateColumn {
        /// File.
        path: PathBuf,
        /// Column name.
        column: String,
    },
    /// A required value is empty (or null in Parquet).
    #[error("{}: {}, column `{column}`: missing value", path.display(), at(row, line))]
    MissingValue {
        /// File.
        path: PathBuf,
        /// 1-based data row.
        row: u64,
        /// 1-based file line (CSV only).
        line: Option<u64>,
        /// Column name.
        column: String,
    },
    /// A value is not a number.
    #[error("{}: {}, column `{column}`: not a number: {value:?}", path.display(), at(row, line))]
    NonNumeric {
        /// File.
        path: PathBuf,
        /// 1-based data row.
        row: u64,
        /// 1-based file line (CSV only).
        line: Option<u64>,
        /// Column name.
        column: String,
        /// The text found (or the Parquet type).
        value: String,
    },
    /// NaN or infinity.
    #[error("{}: {}, column `{column}`: non-finite value {value}", path.display(), at(row, line))]
    NonFinite {
        /// File.
        path: PathBuf,
        /// 1-based data row.
        row: u64,
        /// 1-based file line (CSV only).
        line: Option<u64>,
        /// Column name.
        column: String,
        /// The value as written.
        value: String,
    },
    /// A CSV row has fewer (or more) fields than the header.
    #[error("{}: {}: truncated row: {found} field(s), the header has {expected}{}", path.display(), at(row, line), column.as_ref().map(|c| format!(" (column `{c}` missing)")).unwrap_or_default())]
    TruncatedRow {
        /// File.
        path: PathBuf,
        /// 1-based data row.
        row: u64,
        /// 1-based file line.
        line: Option<u64>,
        /// Fields found.
        found: usize,
        /// Fields in the header.
        expected: usize,
        /// First column without a value, when fields are missing.
        column: Option<String>,
    },
    /// `t_s` does not increase.
    #[error("{}: {}, column `t_s`: time not strictly increasing: {t_s} after {prev_t_s}", path.display(), at(row, line))]
    NonMonotonicTime {
        /// File.
        path: PathBuf,
        /// 1-based data row.
        row: u64,
        /// 1-based file line (CSV only).
        line: Option<u64>,
        /// Previous time.
        prev_t_s: f64,
        /// This row's time.
        t_s: f64,
    },
    /// A time step differs from the sampling interval by more than 1e-6 relative and is not
    /// a whole multiple of it.
    #[error("{}: {}, column `t_s`: non-uniform sampling: step {step_s} s, expected {dt_s} s (within 1e-6 relative)", path.display(), at(row, line))]
    NonUniformTime {
        /// File.
        path: PathBuf,
        /// 1-based data row (first offending).
        row: u64,
        /// 1-based file line (CSV only).
        line: Option<u64>,
        /// Sampling interval (the first step).
        dt_s: f64,
        /// The offending step.
        step_s: f64,
    },
    /// A step of a whole multiple (≥ 2) of the sampling interval: samples are missing.
    #[error("{}: {}, column `t_s`: gap of {missing_samples} missing sample(s) between t = {t_before_s} s and {t_after_s} s (pass allow_gaps to accept)", path.display(), at(row, line))]
    Gap {
        /// File.
        path: PathBuf,
        /// 1-based data row after the gap.
        row: u64,
        /// 1-based file line (CSV only).
        line: Option<u64>,
        /// Last time before the gap.
        t_before_s: f64,
        /// First time after the gap.
        t_after_s: f64,
        /// Samples missing.
        missing_samples: u64,
    },
    /// Reading the file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// The CSV parser failed (other than a truncated row).
    #[error("{}: CSV: {source}", path.display())]
    Csv {
        /// File.
        path: PathBuf,
        /// Cause.
        #[source]
        source: csv::Error,
    },
    /// The Parquet reader or writer failed.
    #[error("{}: Parquet: {source}", path.display())]
    Parquet {
        /// File.
        path: PathBuf,
        /// Cause.
        #[source]
        source: polars::error::PolarsError,
    },
    /// The shared Zenoh layer: bad settings (TLS, plaintext, access control) or a session
    /// that would not open.
    #[cfg(feature = "live")]
    #[error(transparent)]
    Net(#[from] wheelvib_net::NetError),
    /// A Zenoh operation failed.
    #[cfg(feature = "live")]
    #[error("Zenoh {what} failed: {source}")]
    Zenoh {
        /// The operation.
        what: &'static str,
        /// Cause.
        #[source]
        source: zenoh::Error,
    },
    /// No subscriber appeared in time.
    #[error("no subscriber matched `{key}` within {waited_s} s")]
    NoSubscriber {
        /// Key expression.
        key: String,
        /// Time waited.
        waited_s: f64,
    },
    /// No subscriber confirmed the end of stream in time.
    #[error(
        "no subscriber confirmed the end of stream on `{key}` within {waited_s} s: the data may not all have been delivered"
    )]
    NoAck {
        /// Liveliness key waited for.
        key: String,
        /// Time waited.
        waited_s: f64,
    },
    /// Encoding a chunk failed.
    #[error(transparent)]
    Wire(#[from] wheelvib_wire::WireError),
    /// Writing or reading the temporary spool file of a replay failed (e.g. the temporary
    /// folder is full); the recording itself is fine.
    #[error("temporary spool file (in {}): {source}", std::env::temp_dir().display())]
    Spool {
        /// Cause.
        #[source]
        source: std::io::Error,
    },
}

impl IngestError {
    /// True when the error is the input's fault (bad file, bad setting), i.e. exit code 2.
    pub fn is_bad_input(&self) -> bool {
        match self {
            #[cfg(feature = "live")]
            IngestError::Zenoh { .. } => false,
            #[cfg(feature = "live")]
            IngestError::Net(e) => e.is_bad_input(),
            IngestError::NoSubscriber { .. }
            | IngestError::NoAck { .. }
            | IngestError::Wire(_)
            | IngestError::Spool { .. } => false,
            IngestError::Io { source, .. } => source.kind() == std::io::ErrorKind::NotFound,
            _ => true,
        }
    }
}
