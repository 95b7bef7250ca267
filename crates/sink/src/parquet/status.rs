//! What a stream's folder already holds: its parts and their file metadata, for callers that
//! decide whether a stream must be written again (`wheelvib simulate` skips recordings whose
//! outputs are complete and current).

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

use polars::prelude::{ParquetReader, SerReader};
use wheelvib_wire::stream::StreamId;

use super::{ParquetSink, SINK};
use crate::SinkError;

/// One finished part of a stream's table.
#[derive(Debug, Clone, PartialEq)]
pub struct PartInfo {
    /// The file.
    pub path: PathBuf,
    /// Its `wheelvib.*` (and any other) key-value metadata.
    pub metadata: BTreeMap<String, String>,
}

impl PartInfo {
    /// A metadata value.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }
}

/// The finished parts (`part-NNNNN.parquet`, hidden temporaries skipped) of one table of one
/// stream below `out_dir`, in part order, each with its file metadata. None when the folder
/// does not exist.
pub fn stream_parts(
    out_dir: &Path,
    table: &str,
    id: &StreamId,
) -> Result<Vec<PartInfo>, SinkError> {
    let dir = ParquetSink::stream_dir(out_dir, table, id);
    let entries = match fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(SinkError::io(SINK, "list folder", &dir, e)),
    };
    let mut paths = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| SinkError::io(SINK, "list folder", &dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with("part-") && name.ends_with(".parquet") {
            paths.push(entry.path());
        }
    }
    paths.sort();
    paths
        .into_iter()
        .map(|path| {
            let f = File::open(&path).map_err(|e| SinkError::io(SINK, "open", &path, e))?;
            let mut reader = ParquetReader::new(f);
            let md = reader.get_metadata().map_err(|e| SinkError::Parquet {
                path: path.clone(),
                message: e.to_string(),
            })?;
            let metadata = md
                .key_value_metadata
                .iter()
                .flatten()
                .map(|kv| (kv.key.clone(), kv.value.clone().unwrap_or_default()))
                .collect();
            Ok(PartInfo { path, metadata })
        })
        .collect()
}
