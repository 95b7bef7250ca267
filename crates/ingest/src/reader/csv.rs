//! CSV recordings: a streaming record-by-record source.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use super::number::{field_error, parse_field};
use super::time::TimeRule;
use crate::IngestError;

/// Header indices of the columns a reader uses: `t_s` and the data columns, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Columns {
    /// Index of `t_s`.
    pub t: usize,
    /// Indices of the data columns.
    pub data: Vec<usize>,
}

impl Columns {
    /// The indices of `t_s` and of `names` in `header` (names not found map to 0; callers
    /// resolve the columns against the header first).
    pub fn find(header: &[String], names: &[&str]) -> Self {
        let pos = |name: &str| header.iter().position(|h| h == name).unwrap_or(0);
        Self {
            t: pos("t_s"),
            data: names.iter().map(|n| pos(n)).collect(),
        }
    }
}

/// A CSV file read record by record into one reused `csv::ByteRecord`.
pub(crate) struct CsvSource {
    rdr: csv::Reader<BufReader<File>>,
    rec: csv::ByteRecord,
    /// Column names (trimmed, without a byte-order mark).
    pub header: Vec<String>,
}

impl CsvSource {
    /// Opens the file and reads its header row.
    pub(super) fn open(path: &Path) -> Result<Self, IngestError> {
        let file = File::open(path).map_err(|source| IngestError::Io {
            path: path.into(),
            source,
        })?;
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .buffer_capacity(1 << 16)
            .from_reader(BufReader::with_capacity(1 << 16, file));
        let header = rdr.byte_headers().map_err(|e| csv_err(path, e))?;
        if header.is_empty() || (header.len() == 1 && header[0].trim_ascii().is_empty()) {
            return Err(IngestError::Empty {
                path: path.into(),
                what: "no header row",
            });
        }
        let header: Vec<String> = header
            .iter()
            .map(|h| {
                String::from_utf8_lossy(h.trim_ascii())
                    .trim_start_matches('\u{feff}')
                    .to_string()
            })
            .collect();
        Ok(Self {
            rdr,
            rec: csv::ByteRecord::new(),
            header,
        })
    }

    /// Reads up to `n` more rows into `t` and `data` (one vector per column of `columns`,
    /// header indices, in that order), checking each time with `time`. Fields are parsed in
    /// order (`t_s`, then the columns), then the time is checked.
    pub(super) fn read(
        &mut self,
        path: &Path,
        columns: &Columns,
        n: usize,
        time: &mut impl TimeRule,
        t: &mut Vec<f64>,
        data: &mut [Vec<f64>],
    ) -> Result<(), IngestError> {
        let expected = self.header.len();
        let start = t.len();
        while t.len() - start < n {
            match self.rdr.read_byte_record(&mut self.rec) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => return Err(csv_err(path, e)),
            }
            let row = time.rows() + 1;
            let line = self.rec.position().map(|p| p.line());
            if self.rec.len() != expected {
                let column =
                    (self.rec.len() < expected).then(|| self.header[self.rec.len()].clone());
                return Err(IngestError::TruncatedRow {
                    path: path.into(),
                    row,
                    line,
                    found: self.rec.len(),
                    expected,
                    column,
                });
            }
            let field = |i: usize, rec: &csv::ByteRecord| -> Result<f64, IngestError> {
                let raw = rec.get(i).unwrap_or_default();
                parse_field(raw)
                    .map_err(|e| field_error(e, path, row, line, self.header[i].clone(), raw))
            };
            let tv = field(columns.t, &self.rec)?;
            for (col, &i) in data.iter_mut().zip(&columns.data) {
                col.push(field(i, &self.rec)?);
            }
            time.check(path, row, line, tv)?;
            t.push(tv);
        }
        Ok(())
    }
}

/// A CSV error as an [`IngestError`] (I/O errors keep their kind).
fn csv_err(path: &Path, e: csv::Error) -> IngestError {
    if e.is_io_error() {
        if let csv::ErrorKind::Io(io) = e.into_kind() {
            return IngestError::Io {
                path: path.into(),
                source: io,
            };
        }
        return IngestError::Empty {
            path: path.into(),
            what: "unreadable",
        };
    }
    IngestError::Csv {
        path: path.into(),
        source: e,
    }
}
