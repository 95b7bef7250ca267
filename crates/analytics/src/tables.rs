//! Eager reads of one table of a results folder, stream by stream
//! (`DIR/<table>/trial=<t>/chair=<c>/part-*.parquet`): for the tables whose columns vary
//! between streams (the `segments` table's tag columns), read into plain values.

use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::AnalyticsError;

/// One stream's rows of a table.
#[derive(Debug, Clone)]
pub struct StreamTable {
    /// Trial.
    pub trial: String,
    /// Chair.
    pub chair: String,
    /// Its parts, in file-name order, stacked.
    pub frame: DataFrame,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> AnalyticsError + '_ {
    move |error| AnalyticsError::Io {
        path: path.to_path_buf(),
        error,
    }
}

fn pl(table: &'static str) -> impl Fn(PolarsError) -> AnalyticsError {
    move |error| AnalyticsError::Polars { table, error }
}

/// The visible entries of a folder named `<key>=<value>`, sorted, with their value.
fn partitions(dir: &Path, key: &str) -> Result<Vec<(String, PathBuf)>, AnalyticsError> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir))? {
        let e = e.map_err(io(dir))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(v) = name.strip_prefix(key).and_then(|r| r.strip_prefix('='))
            && e.path().is_dir()
        {
            out.push((v.to_string(), e.path()));
        }
    }
    out.sort();
    Ok(out)
}

/// Every stream's rows of `table` in `dir` (none when the table has no folder), streams in
/// (trial, chair) order; `keep` picks the streams read.
pub fn read_streams(
    dir: &Path,
    table: &'static str,
    keep: impl Fn(&str, &str) -> bool,
) -> Result<Vec<StreamTable>, AnalyticsError> {
    let root = dir.join(table);
    if !root.is_dir() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for (trial, tdir) in partitions(&root, "trial")? {
        for (chair, cdir) in partitions(&tdir, "chair")? {
            if !keep(&trial, &chair) {
                continue;
            }
            let parts = parts_in(&cdir);
            let mut frame: Option<DataFrame> = None;
            for p in &parts {
                let f = File::open(p).map_err(io(p))?;
                let df = ParquetReader::new(f).finish().map_err(pl(table))?;
                frame = Some(match frame {
                    None => df,
                    Some(mut acc) => {
                        acc.vstack_mut(&df).map_err(pl(table))?;
                        acc
                    }
                });
            }
            if let Some(frame) = frame {
                out.push(StreamTable {
                    trial: trial.clone(),
                    chair,
                    frame,
                });
            }
        }
    }
    Ok(out)
}

/// The Parquet parts of one folder, in name order (hidden in-progress files skipped; none
/// when it cannot be read).
pub fn parts_in(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut parts: Vec<PathBuf> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.extension().is_some_and(|x| x == "parquet")
                && !p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        })
        .collect();
    parts.sort();
    parts
}

/// A numeric column as `f64`s (null as NaN), or `None` when the frame lacks it.
pub fn f64s(df: &DataFrame, name: &str) -> Option<Vec<f64>> {
    let c = df.column(name).ok()?;
    let c = c.cast(&DataType::Float64).ok()?;
    let ca = c.f64().ok()?;
    Some(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// A numeric column as optional `f64`s, or `None` when the frame lacks it.
pub fn opt_f64s(df: &DataFrame, name: &str) -> Option<Vec<Option<f64>>> {
    let c = df.column(name).ok()?;
    let c = c.cast(&DataType::Float64).ok()?;
    let ca = c.f64().ok()?;
    Some(ca.iter().collect())
}

/// A text column (null as empty), or `None` when the frame lacks it.
pub fn strs(df: &DataFrame, name: &str) -> Option<Vec<String>> {
    let c = df.column(name).ok()?;
    let ca = c.str().ok()?;
    Some(
        ca.iter()
            .map(|v| v.unwrap_or_default().to_string())
            .collect(),
    )
}
