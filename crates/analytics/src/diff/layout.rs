//! Finding the tables, streams and parts of an output folder, and reading their footers.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use super::{DiffError, StreamKey, Tolerance};

/// The tables of a wheelvib output, in report order.
pub const TABLES: [&str; 6] = [
    "response", "windows", "alarms", "exposure", "spectra", "segments",
];

/// What a column holds, as far as comparing goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ColKind {
    /// Any integer, float or boolean type (compared as f64).
    Numeric,
    /// UTF-8 text.
    Text,
    /// Parquet/Arrow null type: no values at all.
    Null,
}

impl ColKind {
    fn of(dt: &ArrowDataType) -> Option<Self> {
        use ArrowDataType as A;
        match dt {
            A::Boolean
            | A::Int8
            | A::Int16
            | A::Int32
            | A::Int64
            | A::UInt8
            | A::UInt16
            | A::UInt32
            | A::UInt64
            | A::Float16
            | A::Float32
            | A::Float64 => Some(Self::Numeric),
            A::Utf8 | A::LargeUtf8 | A::Utf8View => Some(Self::Text),
            A::Null => Some(Self::Null),
            _ => None,
        }
    }

    /// The kind both sides are compared as; `None` when they cannot be.
    pub(crate) fn common(a: Self, b: Self) -> Option<Self> {
        match (a, b) {
            (x, y) if x == y => Some(x),
            (Self::Null, x) | (x, Self::Null) => Some(x),
            _ => None,
        }
    }

    pub(crate) fn describe(self) -> &'static str {
        match self {
            Self::Numeric => "a number",
            Self::Text => "text",
            Self::Null => "all null",
        }
    }
}

/// A column of a stream's schema.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Col {
    pub name: String,
    pub kind: ColKind,
}

/// A column both sides have, with the kind and tolerance it is compared with.
#[derive(Debug, Clone)]
pub(crate) struct Common {
    pub name: String,
    pub kind: ColKind,
    pub tolerance: Tolerance,
}

/// What the footers say about a stream.
#[derive(Debug, Clone, Default)]
pub(crate) struct Meta {
    pub version: Option<String>,
    pub dt_s: Option<String>,
    pub params_toml: Option<String>,
    /// `wheelvib.complete = true` on the last part.
    pub complete: bool,
}

/// The parts of one table of one stream.
#[derive(Debug, Clone)]
pub(crate) struct StreamParts {
    /// Part files, in order.
    pub files: Vec<PathBuf>,
    /// The stream's folder.
    pub dir: PathBuf,
    /// Rows over all parts.
    pub rows: u64,
    pub schema: Vec<Col>,
    pub meta: Meta,
}

impl StreamParts {
    /// A lazy scan of every part.
    pub(crate) fn scan(&self) -> Result<LazyFrame, DiffError> {
        let paths: Vec<PlRefPath> = self
            .files
            .iter()
            .map(|p| PlRefPath::try_from_path(p))
            .collect::<PolarsResult<_>>()
            .map_err(|error| self.polars(error))?;
        let args = ScanArgsParquet {
            glob: false,
            hive_options: HiveOptions::new_disabled(),
            ..ScanArgsParquet::default()
        };
        LazyFrame::scan_parquet_files(paths.into(), args).map_err(|error| self.polars(error))
    }

    pub(crate) fn polars(&self, error: PolarsError) -> DiffError {
        DiffError::Polars {
            path: self.dir.clone(),
            error,
        }
    }
}

/// An output folder: table → stream → parts.
#[derive(Debug)]
pub(crate) struct Output {
    pub tables: BTreeMap<&'static str, BTreeMap<StreamKey, StreamParts>>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> DiffError + '_ {
    move |error| DiffError::Io {
        path: path.to_path_buf(),
        error,
    }
}

fn bad(path: &Path, reason: impl Into<String>) -> DiffError {
    DiffError::BadFile {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Entries of a folder that are not hidden, sorted by name.
fn entries(dir: &Path) -> Result<Vec<(String, PathBuf, bool)>, DiffError> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io(dir))? {
        let e = e.map_err(io(dir))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        let path = e.path();
        let is_dir = path.is_dir();
        out.push((name, path, is_dir));
    }
    out.sort();
    Ok(out)
}

impl Output {
    /// Finds every table, stream and part below `dir` and reads the parts' footers.
    pub(crate) fn discover(dir: &Path, notes: &mut Vec<String>) -> Result<Self, DiffError> {
        let not_output = |reason: String| DiffError::NotAnOutput {
            dir: dir.to_path_buf(),
            reason,
        };
        if !dir.exists() {
            return Err(not_output("no such folder".into()));
        }
        if !dir.is_dir() {
            return Err(not_output("not a folder".into()));
        }
        let mut tables = BTreeMap::new();
        for table in TABLES {
            let tdir = dir.join(table);
            if !tdir.is_dir() {
                continue;
            }
            let streams = discover_table(&tdir, table, notes)?;
            if !streams.is_empty() {
                tables.insert(table, streams);
            }
        }
        if tables.is_empty() {
            return Err(not_output(format!(
                "not a wheelvib output folder: none of the tables {} has a \
                 <table>/trial=<t>/chair=<c>/*.parquet part (as `wheelvib simulate --out` and \
                 `wheelvib run` write)",
                TABLES.join(", ")
            )));
        }
        Ok(Self { tables })
    }
}

fn discover_table(
    tdir: &Path,
    table: &'static str,
    notes: &mut Vec<String>,
) -> Result<BTreeMap<StreamKey, StreamParts>, DiffError> {
    let mut streams = BTreeMap::new();
    for (tname, tpath, is_dir) in entries(tdir)? {
        if !is_dir {
            if tname.ends_with(".parquet") {
                return Err(bad(
                    &tpath,
                    format!(
                        "a part outside a trial=<t>/chair=<c> folder: the `{table}` table is not laid out as wheelvib writes it"
                    ),
                ));
            }
            continue;
        }
        let Some(trial) = tname.strip_prefix("trial=") else {
            return Err(bad(
                &tpath,
                format!("expected trial=<trial> folders in the `{table}` table"),
            ));
        };
        for (cname, cpath, is_dir) in entries(&tpath)? {
            if !is_dir {
                if cname.ends_with(".parquet") {
                    return Err(bad(
                        &cpath,
                        format!("a part outside a chair=<c> folder of the `{table}` table"),
                    ));
                }
                continue;
            }
            let Some(chair) = cname.strip_prefix("chair=") else {
                return Err(bad(
                    &cpath,
                    format!("expected chair=<chair> folders in the `{table}` table"),
                ));
            };
            let files: Vec<PathBuf> = entries(&cpath)?
                .into_iter()
                .filter(|(n, _, d)| !d && n.ends_with(".parquet"))
                .map(|(_, p, _)| p)
                .collect();
            if files.is_empty() {
                notes.push(format!(
                    "{} has no complete part (*.parquet) and was left out",
                    cpath.display()
                ));
                continue;
            }
            let key = StreamKey {
                trial: trial.to_string(),
                chair: chair.to_string(),
            };
            let parts = read_parts(table, &cpath, files)?;
            streams.insert(key, parts);
        }
    }
    Ok(streams)
}

fn read_parts(table: &str, dir: &Path, files: Vec<PathBuf>) -> Result<StreamParts, DiffError> {
    let mut rows = 0u64;
    let mut schema: Option<Vec<Col>> = None;
    let mut meta = Meta::default();
    let n_files = files.len();
    for (i, f) in files.iter().enumerate() {
        let file = File::open(f).map_err(io(f))?;
        let mut reader = ParquetReader::new(file);
        let not_parquet = |e: PolarsError| bad(f, format!("not a readable Parquet file ({e})"));
        let md = reader.get_metadata().map_err(not_parquet)?.clone();
        let kv: BTreeMap<&str, &str> = md
            .key_value_metadata
            .as_ref()
            .map(|kv| {
                kv.iter()
                    .filter_map(|k| k.value.as_deref().map(|v| (k.key.as_str(), v)))
                    .collect()
            })
            .unwrap_or_default();
        match kv.get("wheelvib.table") {
            None => {
                return Err(bad(
                    f,
                    "no `wheelvib.table` file metadata: not a part written by wheelvib",
                ));
            }
            Some(t) if *t != table => {
                return Err(bad(
                    f,
                    format!("its metadata says table `{t}`, but it lies in the `{table}` table"),
                ));
            }
            Some(_) => {}
        }
        let arrow = reader.schema().map_err(not_parquet)?;
        let mut cols = Vec::with_capacity(arrow.len());
        for field in arrow.iter_values() {
            let kind = ColKind::of(&field.dtype).ok_or_else(|| {
                bad(
                    f,
                    format!(
                        "column `{}` has type {:?}, which diff does not compare",
                        field.name, field.dtype
                    ),
                )
            })?;
            cols.push(Col {
                name: field.name.to_string(),
                kind,
            });
        }
        match &schema {
            None => schema = Some(cols),
            Some(s) if *s != cols => {
                return Err(bad(
                    f,
                    format!(
                        "its columns differ from those of {} (parts of one stream must share a schema)",
                        files[0].display()
                    ),
                ));
            }
            Some(_) => {}
        }
        rows += md.num_rows as u64;
        if i == 0 {
            meta.version = kv.get("wheelvib.version").map(|s| s.to_string());
            meta.dt_s = kv.get("wheelvib.dt_s").map(|s| s.to_string());
            meta.params_toml = kv.get("wheelvib.params_toml").map(|s| s.to_string());
        }
        if i + 1 == n_files {
            meta.complete = kv.get("wheelvib.complete") == Some(&"true");
        }
    }
    Ok(StreamParts {
        files,
        dir: dir.to_path_buf(),
        rows,
        schema: schema.unwrap_or_default(),
        meta,
    })
}
