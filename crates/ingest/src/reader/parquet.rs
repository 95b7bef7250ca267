//! Parquet recordings: blocks of rows read with polars' `ParquetReader::with_slice`.

use std::fs::File;
use std::path::Path;

use polars::prelude::{DataType, FileMetadataRef, ParallelStrategy, ParquetReader, SerReader};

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
    /// Current block: `t_s` then the data columns, and the read position.
    block: Vec<Vec<f64>>,
    block_pos: usize,
}

fn pq_err(path: &Path, source: polars::error::PolarsError) -> IngestError {
    IngestError::Parquet {
        path: path.into(),
        source,
    }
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
        })
    }

    fn load_block(&mut self, path: &Path, columns: &Columns) -> Result<(), IngestError> {
        let names: Vec<String> = std::iter::once(columns.t)
            .chain(columns.data.iter().copied())
            .map(|i| self.header.get(i).cloned().unwrap_or_default())
            .collect();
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
        let mut block = Vec::with_capacity(names.len());
        for name in &names {
            let col = df.column(name).map_err(|e| pq_err(path, e))?;
            let series = col.as_materialized_series();
            let dtype = series.dtype().clone();
            if !dtype.is_primitive_numeric() {
                return Err(IngestError::NonNumeric {
                    path: path.into(),
                    row: self.offset as u64 + 1,
                    line: None,
                    column: name.clone(),
                    value: format!("column of type {dtype}"),
                });
            }
            let cast = series
                .cast(&DataType::Float64)
                .map_err(|e| pq_err(path, e))?;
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
            let mut values = Vec::with_capacity(height);
            for arr in ca.downcast_iter() {
                values.extend_from_slice(arr.values());
            }
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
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
            block.push(values);
        }
        self.offset += height;
        self.block = block;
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
                if self.block.first().is_none_or(Vec::is_empty) {
                    break;
                }
            }
            let take = (n - (t.len() - start)).min(self.block[0].len() - self.block_pos);
            let range = self.block_pos..self.block_pos + take;
            for &tv in &self.block[0][range.clone()] {
                time.check(path, time.rows() + 1, None, tv)?;
            }
            t.extend_from_slice(&self.block[0][range.clone()]);
            for (col, block) in data.iter_mut().zip(&self.block[1..]) {
                col.extend_from_slice(&block[range.clone()]);
            }
            self.block_pos += take;
        }
        Ok(())
    }
}
