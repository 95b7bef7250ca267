//! What the Parquet sink writes: which tables, how each is compressed, and whether the
//! `response` table is decimated.

use std::fmt;
use std::str::FromStr;

use super::{ParquetCompression, TABLES};

/// One of the six tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum TableName {
    /// One row per sample (or per decimation bucket).
    Response,
    /// One row per solver window.
    Windows,
    /// One row per alarm.
    Alarms,
    /// One row per exposure location.
    Exposure,
    /// One row per channel, one-third-octave band and window (and per record).
    Spectra,
    /// One row per segment (events, automatic rest/shock/ride) and exposure location;
    /// written for the streams that have segments.
    Segments,
}

impl TableName {
    /// Every table, in the order they are written ([`TABLES`]).
    pub const ALL: [TableName; 6] = [
        TableName::Response,
        TableName::Windows,
        TableName::Alarms,
        TableName::Exposure,
        TableName::Spectra,
        TableName::Segments,
    ];

    /// The table's folder name.
    pub fn as_str(self) -> &'static str {
        TABLES[self as usize]
    }
}

impl fmt::Display for TableName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for TableName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        TableName::ALL
            .into_iter()
            .find(|t| t.as_str() == s.trim())
            .ok_or_else(|| format!("unknown table {s:?}: the tables are {}", TABLES.join(", ")))
    }
}

/// A set of tables (at least one for a sink to write anything).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TableSet([bool; 6]);

impl TableSet {
    /// All six tables (the default).
    pub const fn all() -> Self {
        Self([true; 6])
    }

    /// No table.
    pub const fn none() -> Self {
        Self([false; 6])
    }

    /// The set of the given tables.
    pub fn of(tables: impl IntoIterator<Item = TableName>) -> Self {
        let mut s = Self::none();
        for t in tables {
            s.0[t as usize] = true;
        }
        s
    }

    /// True when `t` is in the set.
    pub fn contains(&self, t: TableName) -> bool {
        self.0[t as usize]
    }

    /// True when no table is in the set.
    pub fn is_empty(&self) -> bool {
        !self.0.iter().any(|b| *b)
    }

    /// The tables of the set, in [`TABLES`] order.
    pub fn iter(&self) -> impl Iterator<Item = TableName> + '_ {
        TableName::ALL.into_iter().filter(|t| self.contains(*t))
    }
}

impl Default for TableSet {
    fn default() -> Self {
        Self::all()
    }
}

/// Comma-separated names in [`TABLES`] order (`response,windows,alarms,exposure`): the
/// value of the `wheelvib.tables` file metadata.
impl fmt::Display for TableSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.iter().map(TableName::as_str).collect();
        f.write_str(&names.join(","))
    }
}

/// A comma-separated list of table names (`all` for the four).
impl FromStr for TableSet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s.trim() == "all" {
            return Ok(Self::all());
        }
        let set = Self::of(
            s.split(',')
                .filter(|p| !p.trim().is_empty())
                .map(str::parse)
                .collect::<Result<Vec<TableName>, _>>()?,
        );
        if set.is_empty() {
            return Err(format!(
                "no table named in {s:?}: give one or more of {}",
                TABLES.join(", ")
            ));
        }
        Ok(set)
    }
}

impl ParquetCompression {
    /// The name written into `wheelvib.compression` (`none`, `zstd(1)`, `lz4`, `snappy`).
    pub fn label(self) -> String {
        match self {
            ParquetCompression::Lz4 => "lz4".into(),
            ParquetCompression::Zstd(level) => format!("zstd({})", level.clamp(1, 22)),
            ParquetCompression::Snappy => "snappy".into(),
            ParquetCompression::Uncompressed => "none".into(),
        }
    }
}

/// `none`, `zstd` (level 1), `zstd(N)`, `lz4` or `snappy`.
impl FromStr for ParquetCompression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let bad = || format!("unknown compression {s:?}: none, zstd, zstd(LEVEL 1-22) or lz4");
        match s {
            "none" | "uncompressed" => Ok(ParquetCompression::Uncompressed),
            "zstd" => Ok(ParquetCompression::Zstd(1)),
            "lz4" => Ok(ParquetCompression::Lz4),
            "snappy" => Ok(ParquetCompression::Snappy),
            _ => {
                let level = s
                    .strip_prefix("zstd(")
                    .and_then(|r| r.strip_suffix(')'))
                    .and_then(|l| l.parse::<i32>().ok())
                    .filter(|l| (1..=22).contains(l))
                    .ok_or_else(bad)?;
                Ok(ParquetCompression::Zstd(level))
            }
        }
    }
}

/// How the `response` table is decimated to a lower rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DecimationMode {
    /// Per bucket of samples, every column's value of largest magnitude (sign kept): the
    /// peaks of the full-rate signal survive exactly (the default).
    #[default]
    Peak,
    /// Per bucket, the bucket's first sample (every column at the same instant).
    Sample,
}

impl DecimationMode {
    /// `peak` or `sample`.
    pub fn as_str(self) -> &'static str {
        match self {
            DecimationMode::Peak => "peak",
            DecimationMode::Sample => "sample",
        }
    }
}

impl FromStr for DecimationMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "peak" => Ok(DecimationMode::Peak),
            "sample" => Ok(DecimationMode::Sample),
            other => Err(format!(
                "unknown decimation {other:?}: peak (every column's largest-magnitude value per bucket) or sample (the bucket's first sample)"
            )),
        }
    }
}

/// A lower rate for the `response` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decimation {
    /// Requested rate (Hz). A stream sampled every `dt_s` is written one row per bucket of
    /// `max(1, round(1 / (dt_s · hz)))` consecutive samples, buckets counted from the
    /// stream's first sample.
    pub hz: f64,
    /// What a bucket's row holds.
    pub mode: DecimationMode,
}

impl Decimation {
    /// Samples per bucket for a stream sampled every `dt_s`.
    pub fn stride(&self, dt_s: f64) -> usize {
        let n = (1.0 / (dt_s * self.hz)).round();
        if n.is_finite() && n >= 1.0 {
            n as usize
        } else {
            1
        }
    }
}

/// Turns full-rate response rows into one row per bucket of `stride` samples, whatever the
/// chunking: `t_s` is the bucket's first sample time, every other column the bucket's
/// value of largest magnitude ([`DecimationMode::Peak`], first one on ties) or its first
/// sample ([`DecimationMode::Sample`]). The last bucket of a stream may be shorter.
pub(crate) struct Decimator {
    stride: usize,
    mode: DecimationMode,
    /// Samples in the open bucket.
    filled: usize,
    /// The open bucket's row.
    row: Vec<f64>,
}

impl Decimator {
    pub(crate) fn new(stride: usize, mode: DecimationMode, columns: usize) -> Self {
        Self {
            stride: stride.max(1),
            mode,
            filled: 0,
            row: vec![0.0; columns],
        }
    }

    /// Feeds consecutive rows (column-major, column 0 is `t_s`); appends the rows of the
    /// buckets they complete to `out`.
    pub(crate) fn push(&mut self, cols: &[&[f64]], out: &mut [Vec<f64>]) {
        let n = cols.first().map_or(0, |c| c.len());
        let mut i = 0;
        while i < n {
            let take = (self.stride - self.filled).min(n - i);
            if self.filled == 0 {
                for (r, c) in self.row.iter_mut().zip(cols) {
                    *r = c[i];
                }
            }
            if self.mode == DecimationMode::Peak {
                for (r, c) in self.row.iter_mut().zip(cols).skip(1) {
                    let mut best = *r;
                    for &x in &c[i..i + take] {
                        if x.abs() > best.abs() {
                            best = x;
                        }
                    }
                    *r = best;
                }
            }
            self.filled += take;
            i += take;
            if self.filled == self.stride {
                self.emit(out);
            }
        }
    }

    /// Ends the stream: the open bucket, if any, becomes a row.
    pub(crate) fn flush(&mut self, out: &mut [Vec<f64>]) {
        if self.filled > 0 {
            self.emit(out);
        }
    }

    fn emit(&mut self, out: &mut [Vec<f64>]) {
        for (o, r) in out.iter_mut().zip(&self.row) {
            o.push(*r);
        }
        self.filled = 0;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print_in_table_order() {
        let s: TableSet = "alarms, windows,exposure".parse().unwrap();
        assert_eq!(s.to_string(), "windows,alarms,exposure");
        assert!(!s.contains(TableName::Response));
        assert_eq!("all".parse::<TableSet>().unwrap(), TableSet::all());
        assert!(
            "respons"
                .parse::<TableSet>()
                .unwrap_err()
                .contains("respons")
        );
        assert!(",".parse::<TableSet>().is_err());
        for c in ["none", "zstd", "zstd(3)", "lz4"] {
            let p: ParquetCompression = c.parse().unwrap();
            assert_eq!(p.label(), if c == "zstd" { "zstd(1)" } else { c }, "{c}");
        }
        assert!("zstd(30)".parse::<ParquetCompression>().is_err());
        assert!("gzip".parse::<ParquetCompression>().is_err());
    }

    /// Against a direct computation over the whole signal, fed in awkward pieces.
    #[test]
    fn buckets_do_not_depend_on_chunking_and_keep_every_peak() {
        let n = 1003;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 - 50.3).collect();
        for mode in [DecimationMode::Peak, DecimationMode::Sample] {
            let stride = 10;
            let mut want: Vec<Vec<f64>> = vec![Vec::new(), Vec::new()];
            for b in (0..n).step_by(stride) {
                let seg = &x[b..(b + stride).min(n)];
                want[0].push(t[b]);
                want[1].push(match mode {
                    DecimationMode::Sample => seg[0],
                    DecimationMode::Peak => seg
                        .iter()
                        .copied()
                        .fold(seg[0], |m, v| if v.abs() > m.abs() { v } else { m }),
                });
            }
            for piece in [1, 3, 10, 17, 1003] {
                let mut d = Decimator::new(stride, mode, 2);
                let mut got: Vec<Vec<f64>> = vec![Vec::new(), Vec::new()];
                let mut s = 0;
                while s < n {
                    let e = (s + piece).min(n);
                    d.push(&[&t[s..e], &x[s..e]], &mut got);
                    s = e;
                }
                d.flush(&mut got);
                assert_eq!(got, want, "{mode:?} in pieces of {piece}");
            }
            if mode == DecimationMode::Peak {
                let full = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let dec = want[1].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert_eq!(full, dec);
            }
        }
        let d = Decimation {
            hz: 100.0,
            mode: DecimationMode::Peak,
        };
        assert_eq!(d.stride(1e-3), 10);
        assert_eq!(d.stride(4e-3), 3); // 250 Hz to 100 Hz: round(2.5) = 3
        assert_eq!(d.stride(0.1), 1); // never below one sample
    }
}
