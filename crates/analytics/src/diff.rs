//! Comparison of two wheelvib output folders: what a replay test checks.
//!
//! [`diff_outputs`] compares a BASELINE folder with a NEW one, table by table (`response`,
//! `windows`, `alarms`, `exposure`) and stream by stream (`trial=<t>/chair=<c>`), and returns
//! a [`DiffReport`] that says what differs and by how much.
//!
//! # What is compared
//! - **Layout**: tables and streams present on one side only; columns present on one side
//!   only (after `ignore_columns`); row counts.
//! - **`response` and `windows`**: row by row in stream order (row *i* of BASELINE against
//!   row *i* of NEW; rows past the shorter side are reported as missing or extra, with the
//!   span of `t_s` / `window` they cover). Every column both sides have is compared: numbers
//!   within tolerance, text exactly. For each column that differs: the rows that differ, the
//!   rows out of tolerance, the largest absolute difference and where it is (row, `t_s` or
//!   `window`, both values), the largest relative difference, and the column's scale
//!   (largest |value| in BASELINE).
//! - **`alarms`**: matched, not aligned by row. Two alarms match when they have the same
//!   `kind`, `level`, location (the `<location>: ` prefix of `vdv` and `a8` messages) and any
//!   other text column except `message`, and their `t_s` differ by at most `time_tol_s`
//!   (greedy in time order within each group, which pairs as many as possible). Unmatched
//!   BASELINE alarms are *removed*, unmatched NEW alarms *added*; matched alarms whose
//!   numbers (`value`, `threshold`, ...) are out of tolerance are *changed*. `message` is not
//!   compared (it restates the numbers).
//! - **`exposure`**: rows matched by their text columns (`location`, and any other text
//!   column both sides have); every number is reported with its relative change when it
//!   differs at all, flagged when out of tolerance.
//! - **Streams**: notes, not differences: wheelvib version, sample interval, model
//!   parameters (the keys that differ) and streams that did not end normally.
//!
//! # Tolerance
//! Two numbers `a` (BASELINE) and `b` (NEW) are equal when `a == b`, or both are null or
//! NaN, or `|b − a| ≤ max(abs, rel · max(|a|, |b|))` (the rule of Python's `math.isclose`).
//! A null (or NaN) against a number always differs. The default is exact (`abs = rel = 0`).
//! Per-column rules ([`ColumnRule`], `COLUMN=ABS[:REL]`, `*` wildcards, an optional
//! `TABLE.` prefix) replace the default for the columns they match: a rule without `*`
//! beats a pattern, a table-qualified rule beats an unqualified one, and among equals the
//! last one given wins.
//!
//! # Good and bad input
//! Exit codes of `wheelvib diff`: equal → 0, different → 1, [`DiffError`] with
//! [`DiffError::is_bad_input`] → 2. Differences in *content or shape* (tables, streams,
//! columns or rows on one side only, values) make the outputs *different*: a newer wheelvib
//! that adds a column reports it, and `allow_new_columns` lets columns present only in NEW
//! pass. What cannot be compared is *bad input*, named: a folder that does not exist or
//! holds no wheelvib table, a file that is not Parquet or was not written by wheelvib (no
//! `wheelvib.table` metadata, or metadata naming another table), a table folder that is
//! not hive-partitioned as `trial=<t>/chair=<c>`, parts of one stream whose schemas differ,
//! a column that is a number on one side and text on the other, and a tolerance or ignore
//! rule that names a column no compared table has.
//!
//! # Memory
//! Each stream's parts are read through a lazy polars scan, `chunk_rows` rows at a time
//! (the slice is pushed into the scan, which skips the row groups before it), so memory
//! stays at a few chunks of the widest table whatever the length of the recording. Alarms
//! and exposure rows (a few per stream) are read whole.

mod keyed;
mod layout;
mod params;
mod report;
mod rows;
mod rules;
#[cfg(test)]
mod tests;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::Serialize;

pub use layout::TABLES;
pub use report::{
    AlarmChange, AlarmItem, AlarmsDiff, At, ColumnDiff, DiffReport, ExposureDiff, ExposureRowDiff,
    ExposureValue, Presence, RowsDiff, StreamDiff, StreamKey, StreamNotes, TableDiff, Value,
};
pub use rules::{ColumnPattern, ColumnRule, Tolerance, Tolerances};

/// Everything that stops a comparison.
#[derive(Debug, thiserror::Error)]
pub enum DiffError {
    /// A folder that is missing or holds no wheelvib table.
    #[error("{dir}: {reason}")]
    NotAnOutput {
        /// The folder.
        dir: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A file or folder inside an output that cannot be used.
    #[error("{path}: {reason}")]
    BadFile {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A column that cannot be compared (a number on one side, text on the other).
    #[error("table `{table}`, stream {stream}, column `{column}`: {reason}")]
    Schema {
        /// The table.
        table: String,
        /// `trial=<t>/chair=<c>`.
        stream: String,
        /// The column.
        column: String,
        /// What is wrong (names both sides' types).
        reason: String,
    },
    /// A tolerance or ignore rule that cannot be used.
    #[error("{what} {spec:?}: {reason}")]
    BadRule {
        /// `--tol`, `--ignore-column`, `--tables`, ...
        what: String,
        /// The rule as given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
    /// polars failed to read a table.
    #[error("reading {path}: {error}")]
    Polars {
        /// The stream folder being read.
        path: PathBuf,
        /// polars' error (in the message, not a `source()`).
        error: polars::error::PolarsError,
    },
    /// A file or folder could not be read.
    #[error("cannot read {path}: {error}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
}

impl DiffError {
    /// True when the user's input is at fault (exit 2): everything but polars failures on
    /// files that passed every check, and I/O errors other than missing or unreadable files.
    pub fn is_bad_input(&self) -> bool {
        match self {
            DiffError::NotAnOutput { .. }
            | DiffError::BadFile { .. }
            | DiffError::Schema { .. }
            | DiffError::BadRule { .. } => true,
            DiffError::Io { error, .. } => matches!(
                error.kind(),
                std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::PermissionDenied
                    | std::io::ErrorKind::InvalidData
            ),
            DiffError::Polars { .. } => false,
        }
    }
}

/// Settings of [`diff_outputs`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiffOptions {
    /// Tolerances of the numeric columns (default: exact).
    pub tolerances: Tolerances,
    /// Largest time shift (s) between two alarms that still match (default 0).
    pub time_tol_s: f64,
    /// Tables to compare (default: all four).
    pub tables: Vec<String>,
    /// Columns left out of the comparison.
    pub ignore_columns: Vec<ColumnPattern>,
    /// Columns present only in NEW are reported but do not make the outputs different.
    pub allow_new_columns: bool,
    /// Rows read per side at a time from `response` and `windows`.
    #[serde(skip)]
    pub chunk_rows: usize,
}

impl Default for DiffOptions {
    fn default() -> Self {
        Self {
            tolerances: Tolerances::default(),
            time_tol_s: 0.0,
            tables: TABLES.iter().map(|t| t.to_string()).collect(),
            ignore_columns: Vec::new(),
            allow_new_columns: false,
            chunk_rows: 65_536,
        }
    }
}

/// Compares the output folders `baseline` and `new` (see the module docs).
///
/// # Errors
/// [`DiffError`]: bad input (see [`DiffError::is_bad_input`]) or a read failure.
pub fn diff_outputs(
    baseline: &Path,
    new: &Path,
    opts: &DiffOptions,
) -> Result<DiffReport, DiffError> {
    diff_outputs_with_progress(baseline, new, opts, &mut |_, _| {})
}

/// [`diff_outputs`], calling `progress(rows_done, rows_total)` after each chunk of
/// `response` / `windows` rows compared (the total is known once the footers are read).
///
/// # Errors
/// As [`diff_outputs`].
pub fn diff_outputs_with_progress(
    baseline: &Path,
    new: &Path,
    opts: &DiffOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<DiffReport, DiffError> {
    for t in &opts.tables {
        if !TABLES.contains(&t.as_str()) {
            return Err(DiffError::BadRule {
                what: "--tables".into(),
                spec: t.clone(),
                reason: format!("not a table (tables: {})", TABLES.join(", ")),
            });
        }
    }
    if !(opts.time_tol_s.is_finite() && opts.time_tol_s >= 0.0) {
        return Err(DiffError::BadRule {
            what: "--time-tol-s".into(),
            spec: opts.time_tol_s.to_string(),
            reason: "must be a finite number >= 0".into(),
        });
    }
    let mut notes = Vec::new();
    let base = layout::Output::discover(baseline, &mut notes)?;
    let newo = layout::Output::discover(new, &mut notes)?;
    check_rules(&base, &newo, opts, &mut notes)?;

    let chunk_rows = opts.chunk_rows.max(1);
    let mut rows_total = 0u64;
    for table in ["response", "windows"] {
        if !opts.tables.iter().any(|t| t == table) {
            continue;
        }
        if let (Some(b), Some(n)) = (base.tables.get(table), newo.tables.get(table)) {
            for (k, bs) in b {
                if let Some(ns) = n.get(k) {
                    rows_total += bs.rows.min(ns.rows);
                }
            }
        }
    }
    let mut rows_done = 0u64;
    let mut on_rows = |n: u64| {
        rows_done += n;
        progress(rows_done, rows_total);
    };
    let mut tables = Vec::new();
    let mut stream_notes: Vec<StreamNotes> = Vec::new();
    let mut noted: BTreeSet<StreamKey> = BTreeSet::new();
    for table in TABLES
        .iter()
        .filter(|t| opts.tables.iter().any(|x| x == *t))
    {
        let (b, n) = (base.tables.get(*table), newo.tables.get(*table));
        let presence = match (b, n) {
            (Some(_), Some(_)) => Presence::Both,
            (Some(_), None) => Presence::BaselineOnly,
            (None, Some(_)) => Presence::NewOnly,
            (None, None) => Presence::Neither,
        };
        let mut td = TableDiff {
            table: table.to_string(),
            presence,
            equal: matches!(presence, Presence::Both | Presence::Neither),
            streams_only_in_baseline: Vec::new(),
            streams_only_in_new: Vec::new(),
            streams: Vec::new(),
        };
        if let (Some(b), Some(n)) = (b, n) {
            td.streams_only_in_baseline =
                b.keys().filter(|k| !n.contains_key(*k)).cloned().collect();
            td.streams_only_in_new = n.keys().filter(|k| !b.contains_key(*k)).cloned().collect();
            for (key, bs) in b {
                let Some(ns) = n.get(key) else { continue };
                if noted.insert(key.clone()) {
                    let sn = stream_note(key, bs, ns);
                    if !sn.is_empty() {
                        stream_notes.push(sn);
                    }
                }
                let sd = compare_stream(table, key, bs, ns, opts, chunk_rows, &mut on_rows)?;
                td.streams.push(sd);
            }
            td.equal = td.streams_only_in_baseline.is_empty()
                && td.streams_only_in_new.is_empty()
                && td.streams.iter().all(|s| s.equal);
        }
        tables.push(td);
    }
    let equal = tables.iter().all(|t| t.equal);
    Ok(DiffReport {
        baseline: baseline.to_path_buf(),
        new: new.to_path_buf(),
        equal,
        options: opts.clone(),
        tables,
        stream_notes,
        notes,
    })
}

/// Tolerance and ignore rules without `*` must name a column of a compared table.
fn check_rules(
    base: &layout::Output,
    new: &layout::Output,
    opts: &DiffOptions,
    notes: &mut Vec<String>,
) -> Result<(), DiffError> {
    let mut columns: BTreeSet<(&str, &str)> = BTreeSet::new();
    for o in [base, new] {
        for (table, streams) in &o.tables {
            if !opts.tables.iter().any(|t| t == table) {
                continue;
            }
            for s in streams.values() {
                for c in &s.schema {
                    columns.insert((table, c.name.as_str()));
                }
            }
        }
    }
    let hit = |table: &Option<String>, f: &dyn Fn(&str, &str) -> bool| {
        columns
            .iter()
            .any(|(t, c)| table.as_deref().is_none_or(|x| x == *t) && f(t, c))
    };
    let mut check =
        |what: &str, table: &Option<String>, column: &str, f: &dyn Fn(&str, &str) -> bool| {
            let spec = match table {
                Some(t) => format!("{t}.{column}"),
                None => column.to_string(),
            };
            if hit(table, f) {
                Ok(())
            } else if column.contains('*') {
                notes.push(format!("{what} {spec}: matches no column"));
                Ok(())
            } else {
                Err(DiffError::BadRule {
                    what: what.into(),
                    spec,
                    reason: format!(
                        "no compared table ({}) has this column",
                        opts.tables.join(", ")
                    ),
                })
            }
        };
    for r in &opts.tolerances.columns {
        check("--tol", &r.table, &r.column, &|t, c| r.matches(t, c))?;
    }
    for p in &opts.ignore_columns {
        check("--ignore-column", &p.table, &p.column, &|t, c| {
            p.matches(t, c)
        })?;
    }
    Ok(())
}

fn stream_note(key: &StreamKey, b: &layout::StreamParts, n: &layout::StreamParts) -> StreamNotes {
    let pair = |x: &Option<String>, y: &Option<String>| {
        (x != y).then(|| {
            (
                x.clone().unwrap_or_else(|| "-".into()),
                y.clone().unwrap_or_else(|| "-".into()),
            )
        })
    };
    let mut incomplete = Vec::new();
    if !b.meta.complete {
        incomplete.push("baseline".to_string());
    }
    if !n.meta.complete {
        incomplete.push("new".to_string());
    }
    StreamNotes {
        stream: key.clone(),
        version: pair(&b.meta.version, &n.meta.version),
        dt_s: pair(&b.meta.dt_s, &n.meta.dt_s),
        params: params::diff_params(b.meta.params_toml.as_deref(), n.meta.params_toml.as_deref()),
        incomplete,
    }
}

fn compare_stream(
    table: &str,
    key: &StreamKey,
    b: &layout::StreamParts,
    n: &layout::StreamParts,
    opts: &DiffOptions,
    chunk_rows: usize,
    on_rows: &mut dyn FnMut(u64),
) -> Result<StreamDiff, DiffError> {
    let ignored = |c: &str| opts.ignore_columns.iter().any(|p| p.matches(table, c));
    let bcols: Vec<&layout::Col> = b.schema.iter().filter(|c| !ignored(&c.name)).collect();
    let ncols: Vec<&layout::Col> = n.schema.iter().filter(|c| !ignored(&c.name)).collect();
    let only_b: Vec<String> = bcols
        .iter()
        .filter(|c| !ncols.iter().any(|x| x.name == c.name))
        .map(|c| c.name.clone())
        .collect();
    let only_n: Vec<String> = ncols
        .iter()
        .filter(|c| !bcols.iter().any(|x| x.name == c.name))
        .map(|c| c.name.clone())
        .collect();
    let mut common = Vec::new();
    for c in &bcols {
        let Some(nc) = ncols.iter().find(|x| x.name == c.name) else {
            continue;
        };
        let kind = layout::ColKind::common(c.kind, nc.kind).ok_or_else(|| DiffError::Schema {
            table: table.into(),
            stream: key.to_string(),
            column: c.name.clone(),
            reason: format!(
                "{} in BASELINE ({}), {} in NEW ({}): cannot be compared",
                c.kind.describe(),
                b.files[0].display(),
                nc.kind.describe(),
                n.files[0].display()
            ),
        })?;
        common.push(layout::Common {
            name: c.name.clone(),
            kind,
            tolerance: opts.tolerances.for_column(table, &c.name),
        });
    }
    let mut sd = StreamDiff {
        stream: key.clone(),
        equal: true,
        rows_baseline: b.rows,
        rows_new: n.rows,
        key_column: None,
        rows: None,
        columns_only_in_baseline: only_b,
        columns_only_in_new: only_n,
        columns_compared: common.len(),
        columns: Vec::new(),
        alarms: None,
        exposure: None,
    };
    match table {
        "alarms" => {
            let a = keyed::compare_alarms(&key.to_string(), b, n, &common, opts.time_tol_s)?;
            sd.rows = None;
            sd.alarms = Some(a);
        }
        "exposure" => {
            sd.exposure = Some(keyed::compare_exposure(b, n, &common)?);
        }
        _ => {
            let key_column = match table {
                "response" => Some("t_s"),
                "windows" => Some("window"),
                _ => None,
            }
            .filter(|k| common.iter().any(|c| c.name == *k));
            sd.key_column = key_column.map(str::to_string);
            let (cols, rows) = rows::compare_rows(b, n, &common, key_column, chunk_rows, on_rows)?;
            sd.columns = cols;
            sd.rows = rows;
        }
    }
    sd.equal = sd.columns_only_in_baseline.is_empty()
        && (opts.allow_new_columns || sd.columns_only_in_new.is_empty())
        && (table == "alarms" || table == "exposure" || b.rows == n.rows)
        && sd.columns.iter().all(|c| !c.out_of_tolerance())
        && sd
            .alarms
            .as_ref()
            .is_none_or(|a| a.added.is_empty() && a.removed.is_empty() && a.changed.is_empty())
        && sd.exposure.as_ref().is_none_or(|e| {
            e.rows_only_in_baseline.is_empty()
                && e.rows_only_in_new.is_empty()
                && e.rows
                    .iter()
                    .all(|r| r.values.iter().all(|v| v.within_tolerance))
        });
    Ok(sd)
}
