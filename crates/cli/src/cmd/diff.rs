//! `wheelvib diff BASELINE_DIR NEW_DIR`: what differs between two output folders.

use std::fmt::Write;
use std::path::PathBuf;

use clap::Args;
use wheelvib_analytics::diff::{
    ColumnDiff, ColumnPattern, ColumnRule, DiffOptions, DiffReport, Presence, StreamDiff,
    TableDiff, Tolerance, Tolerances, diff_outputs_with_progress,
};

use crate::cmd::common::{Progress, classify, emit};

/// Arguments of `wheelvib diff`.
#[derive(Args, Debug)]
#[command(
    after_help = "Compares the Parquet tables response, windows, alarms, exposure and spectra of two \
folders written by `wheelvib simulate --out`, `wheelvib run` or `wheelvib record`, stream by stream \
(trial=<t>/chair=<c>). response, windows and spectra are compared row by row; alarms are matched by kind, level, \
location and time (within --time-tol-s); exposure rows by location. Reports streams, columns and rows \
present on one side only, the columns out of tolerance with the largest difference and where it is, alarms \
added, removed or changed, and exposure values with their relative change.\n\n\
Tolerance: a and b are equal when |b - a| <= max(ABS, REL * max(|a|, |b|)); null equals null only. \
Default exact. The solver is deterministic on one machine; AVX-512, AVX2 and portable builds agree to about \
1e-12 of each column's scale, so across machines use e.g. --abs-tol 1e-9 --rel-tol 1e-9.\n\n\
Exit status: 0 equal within tolerance, 1 different, 2 bad input (a folder that is not a wheelvib output, a \
file that is not a wheelvib part, a column that is a number on one side and text on the other, a bad rule). \
See docs/replay-tests.md."
)]
pub struct DiffArgs {
    /// The reference output folder.
    pub baseline: PathBuf,
    /// The output folder to check against it.
    pub new: PathBuf,
    /// Absolute tolerance of every numeric column (in its unit).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "ABS",
        allow_negative_numbers = true
    )]
    pub abs_tol: f64,
    /// Relative tolerance of every numeric column (of the larger magnitude).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "REL",
        allow_negative_numbers = true
    )]
    pub rel_tol: f64,
    /// Tolerance of the columns matching COLUMN (`*` wildcards, optional TABLE. prefix,
    /// e.g. `*_acc_m_s2=1e-9:1e-9` or `windows.t_end_s=0`); replaces --abs-tol/--rel-tol
    /// for them. Repeatable; REL defaults to 0.
    #[arg(long = "tol", value_name = "COLUMN=ABS[:REL]")]
    pub tol: Vec<String>,
    /// Largest time shift (s) between two alarms that still match.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "S",
        allow_negative_numbers = true
    )]
    pub time_tol_s: f64,
    /// Tables to compare (comma separated).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "response,windows,alarms,exposure,spectra"
    )]
    pub tables: Vec<String>,
    /// Leave a column out (`*` wildcards, optional TABLE. prefix). Repeatable.
    #[arg(long = "ignore-column", value_name = "COLUMN")]
    pub ignore_columns: Vec<String>,
    /// Columns present only in NEW (added by a newer wheelvib) are listed but do not make
    /// the folders different.
    #[arg(long)]
    pub allow_new_columns: bool,
    /// Print the whole report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// List every column and alarm that differs (default: the 12 largest of each).
    #[arg(long)]
    pub all: bool,
}

/// The comparison settings from the flags.
pub fn options(a: &DiffArgs) -> anyhow::Result<DiffOptions> {
    let default = Tolerance::new(a.abs_tol, a.rel_tol)
        .map_err(|e| crate::exit::bad_input(format!("--abs-tol/--rel-tol: {e}")))?;
    let columns = a
        .tol
        .iter()
        .map(|s| ColumnRule::parse(s))
        .collect::<Result<Vec<_>, _>>()
        .map_err(classify)?;
    let ignore_columns = a
        .ignore_columns
        .iter()
        .map(|s| ColumnPattern::parse(s))
        .collect::<Result<Vec<_>, _>>()
        .map_err(classify)?;
    Ok(DiffOptions {
        tolerances: Tolerances { default, columns },
        time_tol_s: a.time_tol_s,
        tables: a.tables.iter().map(|t| t.trim().to_string()).collect(),
        ignore_columns,
        allow_new_columns: a.allow_new_columns,
        ..DiffOptions::default()
    })
}

/// Runs `wheelvib diff`.
pub fn run(a: DiffArgs) -> anyhow::Result<()> {
    let opts = options(&a)?;
    let bar = Progress::samples(0, "comparing");
    let report = diff_outputs_with_progress(&a.baseline, &a.new, &opts, &mut |done, total| {
        bar.set_length(total);
        bar.set(done);
    });
    bar.finish();
    let report = report.map_err(classify)?;
    if a.json {
        emit(&(serde_json::to_string_pretty(&report)? + "\n"))?;
    } else {
        emit(&render(&report, a.all))?;
    }
    if report.equal {
        Ok(())
    } else {
        Err(anyhow::Error::new(crate::exit::Differs(format!(
            "{} and {} differ",
            a.baseline.display(),
            a.new.display()
        ))))
    }
}

/// Rows of each list shown without `--all`.
const SHOWN: usize = 12;

fn tol(t: &Tolerance) -> String {
    if *t == Tolerance::EXACT {
        "exact".into()
    } else {
        format!("abs {:e}, rel {:e}", t.abs, t.rel)
    }
}

/// The report as text (what `wheelvib diff` prints without `--json`).
pub fn render(r: &DiffReport, all: bool) -> String {
    let mut o = String::new();
    outln!(o, "BASELINE {}", r.baseline.display());
    outln!(o, "NEW      {}", r.new.display());
    let t = &r.options.tolerances;
    outp!(o, "tolerance {}", tol(&t.default));
    for c in &t.columns {
        let name = match &c.table {
            Some(tb) => format!("{tb}.{}", c.column),
            None => c.column.clone(),
        };
        outp!(o, "; {name}: {}", tol(&c.tolerance));
    }
    outln!(o, "; alarm times within {} s", r.options.time_tol_s);
    for td in &r.tables {
        outln!(o);
        table(&mut o, td, all);
    }
    if !r.stream_notes.is_empty() {
        outln!(o);
        outln!(o, "notes on the streams (not differences)");
        for n in &r.stream_notes {
            if let Some((a, b)) = &n.version {
                outln!(o, "  {}: wheelvib version {a} -> {b}", n.stream);
            }
            if let Some((a, b)) = &n.dt_s {
                outln!(o, "  {}: sample interval {a} s -> {b} s", n.stream);
            }
            if !n.params.is_empty() {
                outln!(
                    o,
                    "  {}: model parameters differ: {}",
                    n.stream,
                    n.params.join("; ")
                );
            }
            if !n.incomplete.is_empty() {
                outln!(
                    o,
                    "  {}: did not end normally (wheelvib.complete is not true) in {}",
                    n.stream,
                    n.incomplete.join(" and ")
                );
            }
        }
    }
    for n in &r.notes {
        outln!(o, "note: {n}");
    }
    outln!(o);
    outln!(
        o,
        "result: {}",
        if r.equal {
            "EQUAL within tolerance".to_string()
        } else {
            let differ: Vec<&str> = r
                .tables
                .iter()
                .filter(|t| !t.equal)
                .map(|t| t.table.as_str())
                .collect();
            format!("DIFFERENT ({})", differ.join(", "))
        }
    );
    o
}

fn table(o: &mut String, td: &TableDiff, all: bool) {
    let state = match (td.presence, td.equal) {
        (Presence::BaselineOnly, _) => "DIFFERENT: the table is missing in NEW",
        (Presence::NewOnly, _) => "DIFFERENT: the table is only in NEW",
        (Presence::Neither, _) => "absent on both sides",
        (Presence::Both, true) => "equal",
        (Presence::Both, false) => "DIFFERENT",
    };
    outln!(
        o,
        "{}: {} ({} stream(s) on both sides)",
        td.table,
        state,
        td.streams.len()
    );
    let list = |v: &[wheelvib_analytics::diff::StreamKey]| {
        v.iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    if !td.streams_only_in_baseline.is_empty() {
        outln!(
            o,
            "  streams missing in NEW: {}",
            list(&td.streams_only_in_baseline)
        );
    }
    if !td.streams_only_in_new.is_empty() {
        outln!(
            o,
            "  streams only in NEW: {}",
            list(&td.streams_only_in_new)
        );
    }
    for s in td.streams.iter().filter(|s| !s.equal || has_detail(s)) {
        stream(o, &td.table, s, all);
    }
}

/// Something worth showing for an equal stream (differences within tolerance, extra columns).
fn has_detail(s: &StreamDiff) -> bool {
    !s.columns.is_empty()
        || !s.columns_only_in_new.is_empty()
        || s.alarms.as_ref().is_some_and(|a| a.max_time_shift_s > 0.0)
        || s.exposure.as_ref().is_some_and(|e| !e.rows.is_empty())
}

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "null".into(), |v| format!("{v:.6e}"))
}

fn stream(o: &mut String, table: &str, s: &StreamDiff, all: bool) {
    let rows = if s.rows_baseline == s.rows_new {
        format!("{} rows", s.rows_baseline)
    } else {
        format!(
            "{} rows in BASELINE, {} in NEW",
            s.rows_baseline, s.rows_new
        )
    };
    outln!(
        o,
        "  {}: {}{rows}",
        s.stream,
        if s.equal {
            "equal within tolerance, "
        } else {
            ""
        }
    );
    if let Some(r) = &s.rows {
        let span = match (&r.key_column, r.from, r.to) {
            (Some(k), Some(a), Some(b)) => format!(" ({k} {a} to {b})"),
            _ => String::new(),
        };
        if r.missing_in_new > 0 {
            outln!(o, "    {} row(s) missing in NEW{span}", r.missing_in_new);
        }
        if r.extra_in_new > 0 {
            outln!(o, "    {} extra row(s) in NEW{span}", r.extra_in_new);
        }
    }
    if !s.columns_only_in_baseline.is_empty() {
        outln!(
            o,
            "    columns missing in NEW: {}",
            s.columns_only_in_baseline.join(", ")
        );
    }
    if !s.columns_only_in_new.is_empty() {
        outln!(
            o,
            "    columns only in NEW: {}",
            s.columns_only_in_new.join(", ")
        );
    }
    if !s.columns.is_empty() {
        columns(o, table, s, all);
    }
    if let Some(a) = &s.alarms {
        outln!(
            o,
            "    alarms: {} in BASELINE, {} in NEW: {} matched, {} added, {} removed, {} changed{}",
            a.baseline_count,
            a.new_count,
            a.matched,
            a.added.len(),
            a.removed.len(),
            a.changed.len(),
            if a.max_time_shift_s > 0.0 {
                format!(
                    " (matched times shifted by up to {:.6} s)",
                    a.max_time_shift_s
                )
            } else {
                String::new()
            }
        );
        let line = |sign: &str, x: &wheelvib_analytics::diff::AlarmItem| {
            format!(
                "    {sign} t_s {:<10} {:<8} {:<8} value {} threshold {}  {}",
                x.t_s.map_or_else(|| "null".into(), |t| format!("{t}")),
                x.kind,
                x.level,
                num(x.value),
                num(x.threshold),
                x.message
            )
        };
        let limit = if all { usize::MAX } else { SHOWN };
        for (sign, list) in [("+", &a.added), ("-", &a.removed)] {
            for x in list.iter().take(limit) {
                outln!(o, "{}", line(sign, x));
            }
            if list.len() > limit {
                outln!(
                    o,
                    "    {sign} ... {} more (--all lists them)",
                    list.len() - limit
                );
            }
        }
        for c in a.changed.iter().take(limit) {
            outln!(o, "{}", line("~", &c.baseline));
            outln!(
                o,
                "      now t_s {}, value {}, threshold {} ({} out of tolerance)",
                c.new.t_s.map_or_else(|| "null".into(), |t| format!("{t}")),
                num(c.new.value),
                num(c.new.threshold),
                c.columns.join(", ")
            );
        }
        if a.changed.len() > limit {
            outln!(
                o,
                "    ~ ... {} more (--all lists them)",
                a.changed.len() - limit
            );
        }
    }
    if let Some(e) = &s.exposure {
        for k in &e.rows_only_in_baseline {
            outln!(o, "    exposure row missing in NEW: {k}");
        }
        for k in &e.rows_only_in_new {
            outln!(o, "    exposure row only in NEW: {k}");
        }
        if !e.rows.is_empty() {
            let w = e.rows.iter().map(|r| r.key.len()).max().unwrap_or(3).max(3);
            outln!(
                o,
                "    {:<w$} {:<14} {:>15} {:>15} {:>11}",
                "row",
                "column",
                "baseline",
                "new",
                "change"
            );
            for r in &e.rows {
                for v in &r.values {
                    outln!(
                        o,
                        "    {:<w$} {:<14} {:>15} {:>15} {:>11}  {}",
                        r.key,
                        v.column,
                        num(v.baseline),
                        num(v.new),
                        v.rel_change
                            .map_or_else(|| "-".into(), |c| format!("{:+.4} %", 100.0 * c)),
                        if v.within_tolerance {
                            "within tolerance"
                        } else {
                            "OUT OF TOLERANCE"
                        }
                    );
                }
            }
        }
    }
}

fn columns(o: &mut String, table: &str, s: &StreamDiff, all: bool) {
    let out: Vec<&ColumnDiff> = s.columns.iter().filter(|c| c.out_of_tolerance()).collect();
    let within: Vec<&ColumnDiff> = s.columns.iter().filter(|c| !c.out_of_tolerance()).collect();
    let key = if table == "windows" { "window" } else { "t_s" };
    let shown: Vec<&ColumnDiff> = out
        .iter()
        .copied()
        .take(if all { usize::MAX } else { SHOWN })
        .collect();
    if let Some(c) = shown.first() {
        outln!(
            o,
            "    {} of {} columns out of tolerance; largest change: {}",
            out.len(),
            s.columns_compared,
            largest(c, key)
        );
        let w = shown
            .iter()
            .map(|c| c.column.len())
            .max()
            .unwrap_or(6)
            .max(6);
        outln!(
            o,
            "    {:<w$} {:>13} {:>12} {:>10} {:>14} {:>14} {:>9}",
            "column",
            "rows out",
            "largest diff",
            format!("at {key}"),
            "baseline",
            "new",
            "of scale"
        );
        for c in &shown {
            let at = c.max_abs_at.as_ref().or(c.first_out_of_tolerance.as_ref());
            outln!(
                o,
                "    {:<w$} {:>13} {:>12} {:>10} {:>14} {:>14} {:>9}{}",
                c.column,
                format!("{}/{}", c.rows_out_of_tolerance, c.rows_compared),
                c.max_abs_diff
                    .map_or_else(|| "-".into(), |d| format!("{d:.4e}")),
                at.map_or_else(|| "-".into(), where_),
                at.map_or_else(|| "-".into(), |a| short(&a.baseline)),
                at.map_or_else(|| "-".into(), |a| short(&a.new)),
                of_scale(c),
                if c.null_mismatches > 0 {
                    format!("  ({} null vs value)", c.null_mismatches)
                } else {
                    String::new()
                }
            );
        }
        if out.len() > shown.len() {
            outln!(
                o,
                "    ... {} more columns out of tolerance (--all lists them)",
                out.len() - shown.len()
            );
        }
    }
    if let Some(w) = within.iter().max_by(|a, b| a.rank().total_cmp(&b.rank())) {
        outln!(
            o,
            "    {} column(s) differ within tolerance (largest: {})",
            within.len(),
            largest(w, key)
        );
    }
}

/// `row N` or the key value of a place.
fn where_(a: &wheelvib_analytics::diff::At) -> String {
    a.key
        .map_or_else(|| format!("row {}", a.row), |k| format!("{k}"))
}

/// The largest difference relative to the column's largest |value|.
fn of_scale(c: &ColumnDiff) -> String {
    match (c.max_abs_diff, c.scale) {
        (Some(d), Some(s)) if s > 0.0 => format!("{:.3} %", 100.0 * d / s),
        _ => "-".into(),
    }
}

fn largest(c: &ColumnDiff, key: &str) -> String {
    match (&c.max_abs_diff, &c.max_abs_at) {
        (Some(d), Some(at)) => format!(
            "{} by {d:.4e} at {key} {} ({} -> {}, {} of the column's largest value)",
            c.column,
            where_(at).trim_start_matches("row "),
            short(&at.baseline),
            short(&at.new),
            of_scale(c)
        ),
        _ => match &c.first_out_of_tolerance {
            Some(at) => format!(
                "{} at {key} {}: {} -> {}",
                c.column,
                where_(at),
                at.baseline,
                at.new
            ),
            None => c.column.clone(),
        },
    }
}

fn short(v: &wheelvib_analytics::diff::Value) -> String {
    match v {
        wheelvib_analytics::diff::Value::Num(x) => format!("{x:.6e}"),
        other => other.to_string(),
    }
}
