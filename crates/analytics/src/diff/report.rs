//! What a comparison found: per stream and table, the differing columns, rows, alarms and
//! exposure values ([`DiffReport`]), with its one-line summaries.

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde::Serialize;

use super::{DiffOptions, Tolerance};

/// Which side(s) have something.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Presence {
    /// Both.
    Both,
    /// BASELINE only.
    BaselineOnly,
    /// NEW only.
    NewOnly,
    /// Neither.
    Neither,
}

/// A stream: one chair in one trial.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub struct StreamKey {
    /// Trial name.
    pub trial: String,
    /// Chair name.
    pub chair: String,
}

impl std::fmt::Display for StreamKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "trial={}/chair={}", self.trial, self.chair)
    }
}

/// A value as read from a table.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Value {
    /// A number.
    Num(f64),
    /// Text.
    Text(String),
    /// Null (or NaN).
    Null,
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Num(v) => write!(f, "{v:e}"),
            Value::Text(s) => write!(f, "{s:?}"),
            Value::Null => f.write_str("null"),
        }
    }
}

/// A place in a table: the row, its key, both values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct At {
    /// Row index within the stream (0-based, over all parts).
    pub row: u64,
    /// The row's `t_s` (response) or `window` (windows) in BASELINE.
    pub key: Option<f64>,
    /// BASELINE's value.
    pub baseline: Value,
    /// NEW's value.
    pub new: Value,
}

/// One column of `response` or `windows` that differs (at all) between the sides.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColumnDiff {
    /// Column name.
    pub column: String,
    /// The tolerance applied.
    pub tolerance: Tolerance,
    /// Rows compared.
    pub rows_compared: u64,
    /// Rows whose values are not identical.
    pub rows_differing: u64,
    /// Rows out of tolerance (null against a value counts).
    pub rows_out_of_tolerance: u64,
    /// Rows with a null (or NaN) on one side only.
    pub null_mismatches: u64,
    /// Largest |NEW − BASELINE| over rows with numbers on both sides (text columns: none).
    pub max_abs_diff: Option<f64>,
    /// Where it is.
    pub max_abs_at: Option<At>,
    /// Largest |NEW − BASELINE| / max(|BASELINE|, |NEW|).
    pub max_rel_diff: Option<f64>,
    /// Largest |BASELINE value| of the column (its scale).
    pub scale: Option<f64>,
    /// The first row out of tolerance.
    pub first_out_of_tolerance: Option<At>,
}

impl ColumnDiff {
    /// True when some row is out of tolerance.
    pub fn out_of_tolerance(&self) -> bool {
        self.rows_out_of_tolerance > 0
    }

    /// The largest difference relative to the column's scale (∞ for a null mismatch or a
    /// text difference, 0 when within tolerance), for ranking columns of different units.
    pub fn rank(&self) -> f64 {
        if self.null_mismatches > 0 || self.max_abs_diff.is_none() {
            return f64::INFINITY;
        }
        let d = self.max_abs_diff.unwrap_or(0.0);
        match self.scale {
            Some(s) if s > 0.0 => d / s,
            _ if d > 0.0 => f64::INFINITY,
            _ => 0.0,
        }
    }
}

/// Rows present on one side only (past the end of the shorter side).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowsDiff {
    /// Rows of BASELINE that NEW lacks.
    pub missing_in_new: u64,
    /// Rows of NEW that BASELINE lacks.
    pub extra_in_new: u64,
    /// The key column of the span (`t_s` or `window`), if the table has one.
    pub key_column: Option<String>,
    /// Key of the first row of the span.
    pub from: Option<f64>,
    /// Key of the last row of the span.
    pub to: Option<f64>,
}

/// One alarm, as listed in a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlarmItem {
    /// Time (s).
    pub t_s: Option<f64>,
    /// `strain`, `vdv`, `a8`, ...
    pub kind: String,
    /// `warning` or `critical`.
    pub level: String,
    /// Location of VDV / A(8) alarms (the message prefix), else empty.
    pub location: String,
    /// `value` column.
    pub value: Option<f64>,
    /// `threshold` column.
    pub threshold: Option<f64>,
    /// `message` column.
    pub message: String,
}

/// A matched alarm pair whose numbers are out of tolerance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlarmChange {
    /// BASELINE's alarm.
    pub baseline: AlarmItem,
    /// NEW's alarm.
    pub new: AlarmItem,
    /// The columns out of tolerance.
    pub columns: Vec<String>,
}

/// The alarms of one stream.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlarmsDiff {
    /// Alarms in BASELINE.
    pub baseline_count: usize,
    /// Alarms in NEW.
    pub new_count: usize,
    /// Matched pairs.
    pub matched: usize,
    /// Largest |Δt_s| among matched pairs.
    pub max_time_shift_s: f64,
    /// In NEW only.
    pub added: Vec<AlarmItem>,
    /// In BASELINE only.
    pub removed: Vec<AlarmItem>,
    /// Matched, numbers out of tolerance.
    pub changed: Vec<AlarmChange>,
}

/// One number of one exposure row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExposureValue {
    /// Column (`aw_m_s2`, `vdv_m_s1_75`, ...).
    pub column: String,
    /// BASELINE's value.
    pub baseline: Option<f64>,
    /// NEW's value.
    pub new: Option<f64>,
    /// (NEW − BASELINE) / |BASELINE| (none when BASELINE is 0 or either is null).
    pub rel_change: Option<f64>,
    /// False when out of tolerance.
    pub within_tolerance: bool,
}

/// One exposure row matched on both sides, with the numbers that differ.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExposureRowDiff {
    /// The row's text columns (`location`, ...), `column=value` joined by `, `.
    pub key: String,
    /// Values that differ (at all).
    pub values: Vec<ExposureValue>,
}

/// The exposure rows of one stream.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExposureDiff {
    /// The text columns rows are matched by.
    pub key_columns: Vec<String>,
    /// Rows in BASELINE only (their keys).
    pub rows_only_in_baseline: Vec<String>,
    /// Rows in NEW only (their keys).
    pub rows_only_in_new: Vec<String>,
    /// Matched rows with at least one value that differs.
    pub rows: Vec<ExposureRowDiff>,
}

/// One stream of one table, on both sides.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamDiff {
    /// The stream.
    #[serde(flatten)]
    pub stream: StreamKey,
    /// Equal within tolerance.
    pub equal: bool,
    /// Rows in BASELINE.
    pub rows_baseline: u64,
    /// Rows in NEW.
    pub rows_new: u64,
    /// The column that says where a row is (`t_s` for response, `window` for windows).
    pub key_column: Option<String>,
    /// Rows on one side only (`response`, `windows`).
    pub rows: Option<RowsDiff>,
    /// Columns in BASELINE only.
    pub columns_only_in_baseline: Vec<String>,
    /// Columns in NEW only.
    pub columns_only_in_new: Vec<String>,
    /// Columns compared.
    pub columns_compared: usize,
    /// Columns that differ at all (`response`, `windows`), largest scaled change first.
    pub columns: Vec<ColumnDiff>,
    /// The alarm comparison (`alarms`).
    pub alarms: Option<AlarmsDiff>,
    /// The exposure comparison (`exposure`).
    pub exposure: Option<ExposureDiff>,
}

/// One table on both sides.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableDiff {
    /// `response`, `windows`, `alarms` or `exposure`.
    pub table: String,
    /// Which sides have it.
    pub presence: Presence,
    /// Equal within tolerance.
    pub equal: bool,
    /// Streams in BASELINE only.
    pub streams_only_in_baseline: Vec<StreamKey>,
    /// Streams in NEW only.
    pub streams_only_in_new: Vec<StreamKey>,
    /// Streams on both sides (every one, equal or not).
    pub streams: Vec<StreamDiff>,
}

/// Facts about a stream that explain differences without being one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamNotes {
    /// The stream.
    #[serde(flatten)]
    pub stream: StreamKey,
    /// `wheelvib.version` of BASELINE and NEW, when they differ.
    pub version: Option<(String, String)>,
    /// `wheelvib.dt_s`, when it differs.
    pub dt_s: Option<(String, String)>,
    /// Model parameters that differ: `path: baseline -> new`.
    pub params: Vec<String>,
    /// Sides on which the stream did not end normally (`wheelvib.complete` not `true`).
    pub incomplete: Vec<String>,
}

impl StreamNotes {
    pub(super) fn is_empty(&self) -> bool {
        self.version.is_none()
            && self.dt_s.is_none()
            && self.params.is_empty()
            && self.incomplete.is_empty()
    }
}

/// The comparison of two output folders.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiffReport {
    /// BASELINE folder.
    pub baseline: PathBuf,
    /// NEW folder.
    pub new: PathBuf,
    /// Equal within tolerance.
    pub equal: bool,
    /// The settings used.
    pub options: DiffOptions,
    /// Per table, in the order of [`TABLES`](crate::diff::TABLES) (only the tables compared).
    pub tables: Vec<TableDiff>,
    /// Per stream, when there is something to say.
    pub stream_notes: Vec<StreamNotes>,
    /// Other remarks (ignored folders, rules matching nothing).
    pub notes: Vec<String>,
}

impl DiffReport {
    /// One line: `equal` or what differs, with the largest change.
    pub fn headline(&self) -> String {
        if self.equal {
            let streams: BTreeSet<&StreamKey> = self
                .tables
                .iter()
                .flat_map(|t| t.streams.iter().map(|s| &s.stream))
                .collect();
            let tables = self
                .tables
                .iter()
                .filter(|t| t.presence == Presence::Both)
                .count();
            return format!(
                "equal within tolerance ({tables} table(s), {} stream(s))",
                streams.len()
            );
        }
        let mut parts = Vec::new();
        for t in &self.tables {
            if t.equal {
                continue;
            }
            match t.presence {
                Presence::BaselineOnly => {
                    parts.push(format!("{}: table missing in NEW", t.table));
                    continue;
                }
                Presence::NewOnly => {
                    parts.push(format!("{}: table only in NEW", t.table));
                    continue;
                }
                Presence::Neither | Presence::Both => {}
            }
            let mut bits = Vec::new();
            if !t.streams_only_in_baseline.is_empty() {
                bits.push(format!(
                    "{} stream(s) missing in NEW",
                    t.streams_only_in_baseline.len()
                ));
            }
            if !t.streams_only_in_new.is_empty() {
                bits.push(format!(
                    "{} stream(s) only in NEW",
                    t.streams_only_in_new.len()
                ));
            }
            for s in t.streams.iter().filter(|s| !s.equal) {
                bits.push(s.summary());
            }
            parts.push(format!("{}: {}", t.table, bits.join("; ")));
        }
        format!("different: {}", parts.join(" | "))
    }
}

impl StreamDiff {
    /// What differs in this stream, in a few words.
    pub fn summary(&self) -> String {
        let mut bits = Vec::new();
        if let Some(r) = &self.rows {
            if r.missing_in_new > 0 {
                bits.push(format!("{} row(s) missing in NEW", r.missing_in_new));
            }
            if r.extra_in_new > 0 {
                bits.push(format!("{} extra row(s) in NEW", r.extra_in_new));
            }
        }
        if !self.columns_only_in_baseline.is_empty() {
            bits.push(format!(
                "column(s) missing in NEW: {}",
                self.columns_only_in_baseline.join(", ")
            ));
        }
        if !self.columns_only_in_new.is_empty() {
            bits.push(format!(
                "column(s) only in NEW: {}",
                self.columns_only_in_new.join(", ")
            ));
        }
        let out: Vec<&ColumnDiff> = self
            .columns
            .iter()
            .filter(|c| c.out_of_tolerance())
            .collect();
        if let Some(c) = out.first() {
            let largest = match (&c.max_abs_diff, &c.max_abs_at) {
                (Some(d), Some(at)) if *d > 0.0 => format!(
                    "largest {} {:.3e}{}",
                    c.column,
                    d,
                    match (at.key, &self.key_column) {
                        (Some(k), Some(name)) => format!(" at {name} {k}"),
                        _ => format!(" at row {}", at.row),
                    }
                ),
                _ => match &c.first_out_of_tolerance {
                    Some(at) => format!(
                        "{} {} vs {} at row {}",
                        c.column, at.baseline, at.new, at.row
                    ),
                    None => c.column.clone(),
                },
            };
            bits.push(format!(
                "{} column(s) out of tolerance ({largest})",
                out.len()
            ));
        }
        if let Some(a) = &self.alarms
            && (!a.added.is_empty() || !a.removed.is_empty() || !a.changed.is_empty())
        {
            bits.push(format!(
                "alarms +{} -{} ~{}",
                a.added.len(),
                a.removed.len(),
                a.changed.len()
            ));
        }
        if let Some(e) = &self.exposure {
            if !e.rows_only_in_baseline.is_empty() {
                bits.push(format!(
                    "exposure row(s) missing in NEW: {}",
                    e.rows_only_in_baseline.join("; ")
                ));
            }
            if !e.rows_only_in_new.is_empty() {
                bits.push(format!(
                    "exposure row(s) only in NEW: {}",
                    e.rows_only_in_new.join("; ")
                ));
            }
            let worst = e
                .rows
                .iter()
                .flat_map(|r| r.values.iter().map(move |v| (r, v)))
                .filter(|(_, v)| !v.within_tolerance)
                .max_by(|a, b| {
                    let m = |v: &ExposureValue| v.rel_change.map_or(f64::INFINITY, f64::abs);
                    m(a.1).total_cmp(&m(b.1))
                });
            if let Some((r, v)) = worst {
                bits.push(format!(
                    "exposure {} {} {}",
                    r.key,
                    v.column,
                    v.rel_change
                        .map(|c| format!("{:+.3} %", 100.0 * c))
                        .unwrap_or_else(|| format!(
                            "{} -> {}",
                            opt_num(v.baseline),
                            opt_num(v.new)
                        ))
                ));
            }
        }
        format!("{}: {}", self.stream, bits.join(", "))
    }
}

fn opt_num(v: Option<f64>) -> String {
    v.map_or_else(|| "null".into(), |v| format!("{v:e}"))
}
