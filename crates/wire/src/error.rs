//! Errors of the wire codec.

use arrow_schema::ArrowError;

/// Why a payload could not be encoded or decoded. Decoding never panics: every malformed
/// payload ends here, so a subscriber can count it, log it and carry on.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// The payload is larger than the limit.
    #[error("payload of {bytes} bytes exceeds the limit of {limit} bytes")]
    TooLarge {
        /// Payload size.
        bytes: usize,
        /// The limit ([`crate::MAX_PAYLOAD_BYTES`] or [`crate::MAX_ALARM_BYTES`]).
        limit: usize,
    },
    /// The record batch claims more rows than allowed.
    #[error("record batch of {rows} rows exceeds the limit of {limit} rows")]
    TooManyRows {
        /// Claimed rows.
        rows: i64,
        /// [`crate::MAX_ROWS`].
        limit: usize,
    },
    /// The bytes are not a well-formed Arrow IPC stream.
    #[error("malformed Arrow IPC stream: {0}")]
    Framing(String),
    /// Arrow rejected the stream.
    #[error("invalid Arrow IPC payload: {0}")]
    Arrow(#[from] ArrowError),
    /// The stream does not hold exactly one record batch.
    #[error("expected exactly one record batch, found {found}")]
    BatchCount {
        /// Number of record batches found.
        found: usize,
    },
    /// A required column is absent.
    #[error("missing column `{column}`")]
    MissingColumn {
        /// Column name (or the alternatives).
        column: String,
    },
    /// Both road layouts are present, or neither is complete.
    #[error(
        "ambiguous road columns: give either `road_m` or both `front_m` and `rear_m`, not both"
    )]
    AmbiguousRoad,
    /// Road columns and acceleration columns in one payload.
    #[error(
        "payload mixes road column `{road_column}` with acceleration column `{acc_column}`: a stream carries either a road or accelerations"
    )]
    MixedExcitation {
        /// A road column present.
        road_column: String,
        /// An acceleration column present.
        acc_column: String,
    },
    /// Two acceleration columns for one mass (e.g. in g and in m/s²).
    #[error("two acceleration columns for mass `{mass}`: `{first}` and `{second}`")]
    DuplicateChannel {
        /// The mass.
        mass: String,
        /// The first column.
        first: String,
        /// The second column.
        second: String,
    },
    /// An acceleration chunk to encode has no channel.
    #[error("an acceleration chunk needs at least one channel")]
    NoChannels,
    /// A column has an unsupported type.
    #[error("column `{column}` has type {data_type}, expected Float64 (or Float32)")]
    WrongType {
        /// Column name.
        column: String,
        /// The type found.
        data_type: String,
    },
    /// A null value in a required column.
    #[error("null value in column `{column}` at row {row}")]
    Null {
        /// Column name.
        column: String,
        /// 0-based row in the batch.
        row: usize,
    },
    /// NaN or infinity in an excitation column.
    #[error("non-finite value {value} in column `{column}` at row {row}")]
    NonFinite {
        /// Column name.
        column: String,
        /// 0-based row in the batch.
        row: usize,
        /// The value.
        value: f64,
    },
    /// A GPS column holds a value outside its range (NaN, no fix, is allowed).
    #[error("GPS value {value} in column `{column}` at row {row} is outside {range}")]
    GpsOutOfRange {
        /// Column name.
        column: String,
        /// 0-based row in the batch.
        row: usize,
        /// The value.
        value: f64,
        /// The valid range.
        range: &'static str,
    },
    /// `t_s` is not strictly increasing inside the chunk.
    #[error("`t_s` not strictly increasing at row {row}: {t_s} after {prev_t_s}")]
    NonMonotonicTime {
        /// 0-based row in the batch.
        row: usize,
        /// Previous time.
        prev_t_s: f64,
        /// Offending time.
        t_s: f64,
    },
    /// Columns of a chunk to encode differ in length.
    #[error("column `{column}` has {len} rows, expected {expected}")]
    LengthMismatch {
        /// Column name.
        column: String,
        /// Its length.
        len: usize,
        /// Length of `t_s`.
        expected: usize,
    },
    /// Response columns do not follow the `response` table layout.
    #[error("response columns do not follow the response table layout: {0}")]
    ResponseLayout(String),
    /// Alarm JSON could not be parsed.
    #[error("invalid alarm JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// The alarm names an invalid stream.
    #[error(transparent)]
    InvalidName(#[from] crate::stream::InvalidName),
    /// The Arrow decoder panicked on this payload (caught; reported as malformed).
    #[error("malformed payload made the Arrow decoder fail: {0}")]
    DecoderPanic(String),
}
