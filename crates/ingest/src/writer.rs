//! Writing recordings (used by `wheelvib synth`): CSV or Parquet by extension, `t_s` first,
//! written to a hidden temporary beside the target, fsynced and renamed
//! ([`wheelvib_fsio::write_atomic`]), so a file appears complete or not at all.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use polars::prelude::{Column, DataFrame, ParquetWriter};
use std::borrow::Cow;

use wheelvib_wire::ExcitationChunk;

use crate::IngestError;

fn columns(chunk: &ExcitationChunk) -> Vec<(Cow<'static, str>, &[f64])> {
    let mut cols = vec![(Cow::Borrowed("t_s"), chunk.t_s.as_slice())];
    cols.extend(chunk.road.columns());
    cols
}

/// Writes a recording as CSV (`.csv`) or Parquet (`.parquet`/`.pq`).
///
/// CSV values use Rust's shortest round-trip formatting, so reading the file back gives the
/// same `f64`s bit for bit.
pub fn write_recording(path: &Path, chunk: &ExcitationChunk) -> Result<(), IngestError> {
    let cols = columns(chunk);
    let named: Vec<(&str, &[f64])> = cols.iter().map(|(n, v)| (n.as_ref(), *v)).collect();
    write_columns(path, &named)
}

/// Writes named columns (all of the first column's length) as CSV (`.csv`) or Parquet
/// (`.parquet`/`.pq`), in the given order, complete or not at all (a temporary file beside
/// the target, renamed). CSV values use the shortest round-trip formatting.
pub fn write_columns(path: &Path, cols: &[(&str, &[f64])]) -> Result<(), IngestError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let io = |source| IngestError::Io {
        path: path.into(),
        source,
    };
    let parquet = match ext.as_deref() {
        Some("csv") => false,
        Some("parquet" | "pq") => true,
        _ => return Err(IngestError::UnsupportedFormat { path: path.into() }),
    };
    // The hidden `.<name>.inprogress` beside the target, removed on any error.
    wheelvib_fsio::write_atomic(path, "", |tmp| {
        if parquet {
            write_parquet(tmp.as_file_mut(), path, cols)
        } else {
            write_csv(tmp.as_file_mut(), cols).map_err(io)
        }
    })
    .map_err(|e| match e {
        wheelvib_fsio::WriteError::Write(e) => e,
        wheelvib_fsio::WriteError::Commit(e) => io(e.source),
    })
}

fn write_csv(file: &mut File, cols: &[(&str, &[f64])]) -> std::io::Result<()> {
    let rows = cols.first().map_or(0, |c| c.1.len());
    let mut w = BufWriter::with_capacity(1 << 16, file);
    let names: Vec<&str> = cols.iter().map(|c| c.0).collect();
    writeln!(w, "{}", names.join(","))?;
    for i in 0..rows {
        for (j, (_, v)) in cols.iter().enumerate() {
            if j > 0 {
                w.write_all(b",")?;
            }
            // `{:?}` is the shortest representation that round-trips (exponent when tiny);
            // NaN is no value: an empty cell (a GPS column between fixes).
            match v.get(i).copied() {
                Some(x) if !x.is_nan() => write!(w, "{x:?}")?,
                _ => {}
            }
        }
        w.write_all(b"\n")?;
    }
    w.flush()
}

fn write_parquet(file: &mut File, path: &Path, cols: &[(&str, &[f64])]) -> Result<(), IngestError> {
    let cols: Vec<Column> = cols
        .iter()
        .map(|(n, v)| Column::new((*n).into(), *v))
        .collect();
    let pq = |source| IngestError::Parquet {
        path: path.into(),
        source,
    };
    let mut df = DataFrame::new_infer_height(cols).map_err(pq)?;
    ParquetWriter::new(file).finish(&mut df).map_err(pq)?;
    Ok(())
}
