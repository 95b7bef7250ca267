//! Parquet recordings: blocks of rows read with polars' `ParquetReader::with_slice`.

use std::fs::File;
use std::path::Path;

use polars::prelude::{
    DataType, FileMetadataRef, Float64Chunked, ParallelStrategy, ParquetReader, SerReader,
};

use super::csv::Columns;
use super::parquet_block_rows;
use super::time::TimeRule;
use crate::IngestError;

/// A Parquet file read block by block (memory-mapped, only the row groups overlapping a
/// block decoded, the footer parsed once).
pub(crate) struct ParquetSource {
    /// Column names.
    pub header: Vec<String>,
    metadata: FileMetadataRef,
    /// Rows in the file.
    pub total_rows: usize,
    offset: usize,
    /// Current block: `t_s` then the data columns (each one contiguous array without nulls,
    /// as decoded: read from where polars put them, not copied), and the read position.
    block: Vec<Float64Chunked>,
    block_pos: usize,
    /// File row (from 0) of the block's first row.
    block_start: usize,
    /// With [`ParquetSource::enable_gps`]: the GPS columns (`lat_deg`, `lon_deg` [,
    /// `gps_speed_m_s`]), their values in the current block (NaN for a null: no fix), and
    /// the fixes read since the last [`ParquetSource::drain_gps`].
    gps_cols: Vec<String>,
    gps_block: Vec<Vec<f64>>,
    gps_fixes: Vec<(f64, [f64; 3])>,
}

fn pq_err(path: &Path, source: polars::error::PolarsError) -> IngestError {
    IngestError::Parquet {
        path: path.into(),
        source,
    }
}

/// Column `name` of a block read from file row `offset` on, as Float64 (a column of any
/// other than a numeric type is refused, naming the block's first row).
fn float_column(
    df: &polars::prelude::DataFrame,
    name: &str,
    path: &Path,
    offset: usize,
) -> Result<polars::prelude::Series, IngestError> {
    let col = df.column(name).map_err(|e| pq_err(path, e))?;
    let series = col.as_materialized_series();
    let dtype = series.dtype().clone();
    if !dtype.is_primitive_numeric() {
        return Err(IngestError::NonNumeric {
            path: path.into(),
            row: offset as u64 + 1,
            line: None,
            column: name.to_string(),
            value: format!("column of type {dtype}"),
        });
    }
    series.cast(&DataType::Float64).map_err(|e| pq_err(path, e))
}

/// A block column's values: one array without nulls, as `load_block` keeps them.
fn values<'a>(ca: &'a Float64Chunked, path: &Path) -> Result<&'a [f64], IngestError> {
    ca.cont_slice().map_err(|e| pq_err(path, e))
}

impl ParquetSource {
    /// Opens the file and reads its schema and footer.
    pub(super) fn open(path: &Path) -> Result<Self, IngestError> {
        let file = File::open(path).map_err(|source| IngestError::Io {
            path: path.into(),
            source,
        })?;
        let len = file
            .metadata()
            .map_err(|source| IngestError::Io {
                path: path.into(),
                source,
            })?
            .len();
        if len == 0 {
            return Err(IngestError::Empty {
                path: path.into(),
                what: "zero-byte file",
            });
        }
        let mut reader = ParquetReader::new(file);
        let schema = reader.schema().map_err(|e| pq_err(path, e))?;
        let header: Vec<String> = schema.iter_names().map(|n| n.to_string()).collect();
        let metadata = reader.get_metadata().map_err(|e| pq_err(path, e))?.clone();
        let total_rows = metadata.num_rows;
        Ok(Self {
            header,
            metadata,
            total_rows,
            offset: 0,
            block: Vec::new(),
            block_pos: 0,
            block_start: 0,
            gps_cols: Vec::new(),
            gps_block: Vec::new(),
            gps_fixes: Vec::new(),
        })
    }

    /// Reads the file's GPS columns too, when it has `lat_deg` and `lon_deg` (and
    /// `gps_speed_m_s`, if there); returns whether it has. Rows with a null or NaN
    /// latitude or longitude, or exactly 0, 0, are not fixes.
    pub(crate) fn enable_gps(&mut self) -> bool {
        use wheelvib_wire::{GPS_LAT_COLUMN, GPS_LON_COLUMN, GPS_SPEED_COLUMN};
        let has = |c: &str| self.header.iter().any(|h| h == c);
        if !(has(GPS_LAT_COLUMN) && has(GPS_LON_COLUMN)) {
            return false;
        }
        self.gps_cols = vec![GPS_LAT_COLUMN.into(), GPS_LON_COLUMN.into()];
        if has(GPS_SPEED_COLUMN) {
            self.gps_cols.push(GPS_SPEED_COLUMN.into());
        }
        true
    }

    /// True when the GPS columns are read and include a speed.
    pub(crate) fn has_gps_speed(&self) -> bool {
        self.gps_cols.len() == 3
    }

    /// The GPS fixes read since the last call, in time order: `(t_s, [lat_deg, lon_deg,
    /// speed_m_s])` (speed NaN without a speed column).
    pub(crate) fn drain_gps(&mut self) -> std::vec::Drain<'_, (f64, [f64; 3])> {
        self.gps_fixes.drain(..)
    }

    /// The fix of block row `i`, checked (`None`: no fix).
    fn gps_fix(&self, path: &Path, i: usize) -> Result<Option<[f64; 3]>, IngestError> {
        let mut v = [f64::NAN; 3];
        for (k, col) in self.gps_block.iter().enumerate() {
            v[k] = col.get(i).copied().unwrap_or(f64::NAN);
        }
        if v[0].is_nan() || v[1].is_nan() || (v[0] == 0.0 && v[1] == 0.0) {
            return Ok(None);
        }
        super::mapped::check_fix(&v).map_err(|(k, message)| IngestError::Logger {
            path: path.into(),
            row: Some((self.block_start + i) as u64 + 1),
            line: None,
            column: self.gps_cols.get(k).cloned(),
            message,
        })?;
        Ok(Some(v))
    }

    fn load_block(&mut self, path: &Path, columns: &Columns) -> Result<(), IngestError> {
        let data_names: Vec<String> = std::iter::once(columns.t)
            .chain(columns.data.iter().copied())
            .map(|i| self.header.get(i).cloned().unwrap_or_default())
            .collect();
        let mut names = data_names.clone();
        names.extend(self.gps_cols.iter().cloned());
        let file = File::open(path).map_err(|source| IngestError::Io {
            path: path.into(),
            source,
        })?;
        let mut reader = ParquetReader::new(file)
            .with_columns(Some(names.clone()))
            .with_slice(Some((self.offset, parquet_block_rows(names.len()))))
            // On this thread: a block is a few columns, too little to gain from polars'
            // thread pool, and an archive run already keeps every core busy with one
            // recording each; the pool cost more than it gave (docs/performance.md).
            .read_parallel(ParallelStrategy::None);
        reader.set_metadata(self.metadata.clone());
        let df = reader.finish().map_err(|e| pq_err(path, e))?;
        let height = df.height();
        let mut gps_block = Vec::with_capacity(self.gps_cols.len());
        for name in &self.gps_cols {
            // Nulls and NaN are rows without a fix.
            let cast = float_column(&df, name, path, self.offset)?;
            let ca = cast.f64().map_err(|e| pq_err(path, e))?;
            gps_block.push(ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect());
        }
        let mut block = Vec::with_capacity(data_names.len());
        for name in &data_names {
            let cast = float_column(&df, name, path, self.offset)?;
            let ca = cast.f64().map_err(|e| pq_err(path, e))?;
            if ca.null_count() > 0 {
                let i = (0..ca.len()).find(|&i| ca.get(i).is_none()).unwrap_or(0);
                let row = (self.offset + i) as u64 + 1;
                return Err(IngestError::MissingValue {
                    path: path.into(),
                    row,
                    line: None,
                    column: name.clone(),
                });
            }
            // One array (a block spanning row groups comes as several).
            let ca = ca.rechunk().into_owned();
            let values = values(&ca, path)?;
            // One pass the compiler vectorizes; only a failed one looks for the sample.
            if values.iter().fold(false, |bad, v| bad | !v.is_finite())
                && let Some(i) = values.iter().position(|v| !v.is_finite())
            {
                let row = (self.offset + i) as u64 + 1;
                let value = values[i].to_string();
                return Err(IngestError::NonFinite {
                    path: path.into(),
                    row,
                    line: None,
                    column: name.clone(),
                    value,
                });
            }
            block.push(ca);
        }
        self.block_start = self.offset;
        self.offset += height;
        self.block = block;
        self.gps_block = gps_block;
        self.block_pos = 0;
        Ok(())
    }

    /// Reads up to `n` more rows into `t` and `data` (one vector per data column of
    /// `columns`), checking each time with `time`. Every value of a block is checked
    /// (type, null, finite) when the block is loaded, before its times.
    pub(super) fn read(
        &mut self,
        path: &Path,
        columns: &Columns,
        n: usize,
        time: &mut impl TimeRule,
        t: &mut Vec<f64>,
        data: &mut [Vec<f64>],
    ) -> Result<(), IngestError> {
        let start = t.len();
        while t.len() - start < n {
            if self.block.first().is_none_or(|c| self.block_pos >= c.len()) {
                if self.offset >= self.total_rows {
                    break;
                }
                self.load_block(path, columns)?;
                if self.block.first().is_none_or(|c| c.is_empty()) {
                    break;
                }
            }
            let times = match self.block.first() {
                Some(c) => values(c, path)?,
                None => break,
            };
            let take = (n - (t.len() - start)).min(times.len() - self.block_pos);
            let range = self.block_pos..self.block_pos + take;
            time.check_block(path, &times[range.clone()])?;
            if !self.gps_cols.is_empty() {
                for i in range.clone() {
                    if let Some(fix) = self.gps_fix(path, i)? {
                        self.gps_fixes.push((times[i], fix));
                    }
                }
            }
            t.extend_from_slice(&times[range.clone()]);
            for (col, block) in data.iter_mut().zip(self.block.iter().skip(1)) {
                col.extend_from_slice(&values(block, path)?[range.clone()]);
            }
            self.block_pos += take;
        }
        Ok(())
    }
}
