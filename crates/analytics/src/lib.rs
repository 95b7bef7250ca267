//! Analytics over wheelvib results: long-term exposure, model validation, output comparison.
//!
//! - [`report`]: [`exposure_report`] reads the hive-partitioned Parquet tables that
//!   `wheelvib simulate` / `wheelvib run` write (`DIR/<table>/trial=<t>/chair=<c>/*.parquet`)
//!   with lazy polars scans (projection and aggregation pushed into the scan; the `response`
//!   table is never read) and builds, per chair per day, the combined A(8), the total VDV,
//!   time above the EU action and limit values, alarm counts and peak strain, plus a
//!   least-squares trend across days.
//! - [`diff`]: [`diff_outputs`] compares two output folders table by table and stream by
//!   stream, within tolerances, for replay tests (`wheelvib diff`, `wheelvib replay-test`).
//! - [`segments`]: the `segments` table read back and aggregated by label or tag
//!   (`wheelvib exposure --by`); [`review`]: a results folder gathered into the HTML trial
//!   review of `wheelvib-html` (`wheelvib report`); [`tables`]: eager per-stream reads.
//! - [`validate`]: goodness-of-fit of the model's acceleration ratio against a measured
//!   curve, and a bounded derivative-free fit of chosen parameters to it.
//!
//! ```
//! use wheelvib_analytics::validate::{goodness_of_fit, model_ratio};
//! let params = wheelvib_model::Params::paper();
//! let freqs = [1.0, 2.0, 4.0, 8.0];
//! let model = model_ratio(&params, &freqs, "pelvis", "seat").unwrap();
//! let gof = goodness_of_fit(&model, &model).unwrap();
//! assert_eq!(gof.fit_percent, 100.0);
//! assert_eq!(gof.r_squared, 1.0);
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod date;
pub mod diff;
pub mod report;
pub mod review;
pub mod segments;
pub mod tables;
pub mod validate;

use std::path::PathBuf;

pub use date::Date;
pub use diff::{DiffError, DiffOptions, DiffReport, diff_outputs, diff_outputs_with_progress};
pub use report::{DayRule, ExposureReport, ReportOptions, Thresholds, exposure_report};
pub use validate::{
    FitOptions, FitParam, FitResult, GoodnessOfFit, MeasuredCurve, ReferenceCurve, fit_parameters,
    fit_parameters_to, goodness_of_fit,
};

/// Everything that can go wrong in the analytics.
#[derive(Debug, thiserror::Error)]
pub enum AnalyticsError {
    /// A file or folder could not be read.
    #[error("cannot read {path}: {error}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why (in the message, not a `source()`, so a one-line report does not repeat it).
        error: std::io::Error,
    },
    /// The results folder has no Parquet files for a table the report needs.
    #[error(
        "{dir} has no `{table}` table (expected {dir}/{table}/trial=<t>/chair=<c>/*.parquet, as `wheelvib simulate --out` writes)"
    )]
    MissingTable {
        /// The results folder.
        dir: PathBuf,
        /// The table.
        table: &'static str,
    },
    /// The results folder has other tables but not the `exposure` table the report needs:
    /// they were written with a table selection that left it out.
    #[error(
        "{dir} has no `exposure` table: its outputs were written with the tables {tables}          (file metadata wheelvib.tables); the exposure report needs `exposure` (and reads          `windows` and `alarms` when present): run `wheelvib simulate` again with --tables          including exposure"
    )]
    ExposureNotWritten {
        /// The results folder.
        dir: PathBuf,
        /// The tables the outputs say were written.
        tables: String,
    },
    /// No `exposure` row has the requested location.
    #[error("no exposure rows at location {location:?} (locations present: {present})")]
    NoLocation {
        /// The location asked for.
        location: String,
        /// Locations in the table, comma separated.
        present: String,
    },
    /// polars failed to scan or aggregate a table.
    #[error("reading the `{table}` table: {error}")]
    Polars {
        /// The table.
        table: &'static str,
        /// polars' error (in the message, not a `source()`).
        error: polars::error::PolarsError,
    },
    /// A date that is not `YYYY-MM-DD` (optionally followed by a time).
    #[error("{what}: {value:?} is not a date of the form YYYY-MM-DD")]
    BadDate {
        /// Where the value came from.
        what: String,
        /// The offending text.
        value: String,
    },
    /// The model parameters are invalid.
    #[error(transparent)]
    Model(#[from] wheelvib_model::ModelError),
    /// The solver refused the road input.
    #[error(transparent)]
    Solver(#[from] wheelvib_solver::SolverError),
    /// The exposure meters could not be set up (e.g. sampling rate too low for Wk).
    #[error(transparent)]
    Exposure(#[from] wheelvib_exposure::ExposureError),
    /// A measured curve that cannot be used.
    #[error("measured curve {origin}: {reason}")]
    BadMeasured {
        /// File name.
        origin: String,
        /// What is wrong (names the row and column).
        reason: String,
    },
    /// A reference curve name that is not built in.
    #[error("unknown reference curve {name:?} (built in: {known})")]
    UnknownReference {
        /// The name asked for.
        name: String,
        /// The built-in names, comma separated.
        known: String,
    },
    /// `--by` names neither `label` nor a tag of the segments table.
    #[error("--by {by:?}: no such column in the segments table (group by one of: {known})")]
    UnknownGroup {
        /// The column asked for.
        by: String,
        /// `label` and the tags present, comma separated.
        known: String,
    },
    /// The review could not be rendered (a value the page cannot show).
    #[error(transparent)]
    Html(#[from] wheelvib_html::HtmlError),
    /// A parameter-to-fit specification that cannot be used.
    #[error("fit parameter {spec:?}: {reason}")]
    BadFitParam {
        /// The specification as given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
}

impl AnalyticsError {
    /// True when the user's input is at fault (the CLI exits 2: bad values, a missing or
    /// unreadable input file); false for other I/O and polars failures (exit 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            // A file the user named that is missing, unreadable or not text is their input.
            AnalyticsError::Io { error, .. } => matches!(
                error.kind(),
                std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::PermissionDenied
                    | std::io::ErrorKind::InvalidData
            ),
            AnalyticsError::Polars { .. } => false,
            AnalyticsError::MissingTable { .. }
            | AnalyticsError::ExposureNotWritten { .. }
            | AnalyticsError::NoLocation { .. }
            | AnalyticsError::BadDate { .. }
            | AnalyticsError::Model(_)
            | AnalyticsError::Solver(_)
            | AnalyticsError::Exposure(_)
            | AnalyticsError::BadMeasured { .. }
            | AnalyticsError::UnknownReference { .. }
            | AnalyticsError::BadFitParam { .. }
            | AnalyticsError::UnknownGroup { .. } => true,
            AnalyticsError::Html(e) => e.is_bad_input(),
        }
    }
}
