//! Comparison rules: tolerances per column (`[table.]column=abs[:rel]`, glob patterns) and
//! the columns left out.

use serde::Serialize;

use super::{DiffError, TABLES};

/// An absolute and a relative tolerance (see the module docs for the rule).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Tolerance {
    /// Absolute tolerance, in the column's unit.
    pub abs: f64,
    /// Relative tolerance (of the larger magnitude).
    pub rel: f64,
}

impl Tolerance {
    /// Exact comparison.
    pub const EXACT: Tolerance = Tolerance { abs: 0.0, rel: 0.0 };

    /// A checked tolerance: both values finite and not negative.
    pub fn new(abs: f64, rel: f64) -> Result<Self, String> {
        for (name, v) in [("absolute", abs), ("relative", rel)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "the {name} tolerance must be a finite number >= 0, got {v}"
                ));
            }
        }
        Ok(Self { abs, rel })
    }

    /// True when `a` and `b` (both numbers, not NaN) are equal within this tolerance. An
    /// infinity equals only itself.
    pub fn accepts(&self, a: f64, b: f64) -> bool {
        a == b
            || (a.is_finite()
                && b.is_finite()
                && (b - a).abs() <= self.abs.max(self.rel * a.abs().max(b.abs())))
    }
}

/// A per-column tolerance: `[TABLE.]COLUMN=ABS[:REL]`, `*` matching any run of characters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColumnRule {
    /// The table it is limited to, if any.
    pub table: Option<String>,
    /// Column name or pattern.
    pub column: String,
    /// The tolerance of the columns it matches.
    pub tolerance: Tolerance,
}

impl ColumnRule {
    /// Parses `[TABLE.]COLUMN=ABS[:REL]` (REL defaults to 0).
    pub fn parse(spec: &str) -> Result<Self, DiffError> {
        let bad = |reason: String| DiffError::BadRule {
            what: "--tol".into(),
            spec: spec.into(),
            reason,
        };
        let (name, tol) = spec
            .split_once('=')
            .ok_or_else(|| bad("expected COLUMN=ABS[:REL], e.g. seat_acc_m_s2=1e-9:1e-9".into()))?;
        let (abs, rel) = match tol.split_once(':') {
            Some((a, r)) => (a, r),
            None => (tol, "0"),
        };
        let num = |s: &str, what: &str| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| bad(format!("{what} tolerance {s:?} is not a number")))
        };
        let tolerance =
            Tolerance::new(num(abs, "absolute")?, num(rel, "relative")?).map_err(bad)?;
        let (table, column) = split_table(name.trim());
        if column.is_empty() {
            return Err(bad("no column name before `=`".into()));
        }
        Ok(Self {
            table,
            column,
            tolerance,
        })
    }

    pub(super) fn matches(&self, table: &str, column: &str) -> bool {
        self.table.as_deref().is_none_or(|t| t == table) && glob_match(&self.column, column)
    }

    fn specificity(&self) -> u8 {
        u8::from(!self.column.contains('*')) * 2 + u8::from(self.table.is_some())
    }
}

/// `TABLE.COLUMN` → (Some(TABLE), COLUMN) when TABLE is one of [`TABLES`]; else (None, all).
fn split_table(name: &str) -> (Option<String>, String) {
    match name.split_once('.') {
        Some((t, c)) if TABLES.contains(&t) => (Some(t.to_string()), c.to_string()),
        _ => (None, name.to_string()),
    }
}

/// A column to leave out: `[TABLE.]COLUMN`, `*` wildcards allowed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColumnPattern {
    /// The table it is limited to, if any.
    pub table: Option<String>,
    /// Column name or pattern.
    pub column: String,
}

impl ColumnPattern {
    /// Parses `[TABLE.]COLUMN`.
    pub fn parse(spec: &str) -> Result<Self, DiffError> {
        let (table, column) = split_table(spec.trim());
        if column.is_empty() {
            return Err(DiffError::BadRule {
                what: "--ignore-column".into(),
                spec: spec.into(),
                reason: "empty column name".into(),
            });
        }
        Ok(Self { table, column })
    }

    pub(super) fn matches(&self, table: &str, column: &str) -> bool {
        self.table.as_deref().is_none_or(|t| t == table) && glob_match(&self.column, column)
    }
}

/// `*` matches any run of characters (including none); everything else literally.
pub(super) fn glob_match(pattern: &str, s: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == s;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !s.starts_with(first) || s.len() < first.len() + last.len() || !s.ends_with(last) {
        return false;
    }
    let mut rest = &s[first.len()..s.len() - last.len()];
    for mid in &parts[1..parts.len() - 1] {
        match rest.find(mid) {
            Some(i) => rest = &rest[i + mid.len()..],
            None => return false,
        }
    }
    true
}

/// The default tolerance and the per-column rules.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Tolerances {
    /// For columns no rule matches.
    pub default: Tolerance,
    /// Per-column rules.
    pub columns: Vec<ColumnRule>,
}

impl Tolerances {
    /// The tolerance of `column` in `table` (see the module docs for which rule wins).
    pub fn for_column(&self, table: &str, column: &str) -> Tolerance {
        let mut best: Option<&ColumnRule> = None;
        for r in self.columns.iter().filter(|r| r.matches(table, column)) {
            if best.is_none_or(|b| r.specificity() >= b.specificity()) {
                best = Some(r);
            }
        }
        best.map_or(self.default, |r| r.tolerance)
    }
}
