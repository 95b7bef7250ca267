//! Which recordings a batch runs and what they are called: files, folders and glob patterns
//! ([`expand_inputs`]), a manifest ([`read_manifest`]) or the file stems
//! ([`name_from_stem`]), and each input's [`fingerprint`].

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use wheelvib_wire::StreamId;

use crate::PipelineError;

/// File extensions taken as recordings when a folder is given.
pub const RECORDING_EXTENSIONS: [&str; 3] = ["csv", "parquet", "pq"];

/// Metadata keys of every output file written by `simulate`.
pub mod keys {
    /// `blake3:<hex>` of the input file's bytes.
    pub const INPUT_FINGERPRINT: &str = "wheelvib.input_fingerprint";
    /// Size of the input file in bytes.
    pub const INPUT_BYTES: &str = "wheelvib.input_bytes";
    /// `blake3:<hex>` of [`RUN_SETTINGS`] and the model parameters.
    pub const PARAMS_HASH: &str = "wheelvib.params_hash";
    /// The settings hashed, as TOML (see [`RunSettings`](crate::batch::RunSettings)).
    pub const RUN_SETTINGS: &str = "wheelvib.run_settings";
    /// The recording's start time (from a manifest or `--start-utc`).
    pub const START_UTC: &str = "wheelvib.start_utc";
}

/// The reason [`up_to_date`](crate::batch::up_to_date) gives for a recording with no outputs yet.
pub const NEW: &str = "new";

/// One recording to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// Its stream.
    pub id: StreamId,
    /// When it started (RFC 3339 or `YYYY-MM-DD`), for `wheelvib exposure`'s days.
    pub start_utc: Option<String>,
    /// Its recording map (a manifest's `map` column), if any; else the run's `--map`.
    pub map: Option<PathBuf>,
    /// Its events file (a manifest's `events` column), if any; else the run's `--events`.
    pub events: Option<PathBuf>,
}

fn inputs_error(message: String) -> PipelineError {
    PipelineError::Inputs(message)
}

fn is_recording(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| RECORDING_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

pub(super) fn hidden(p: &Path) -> bool {
    p.file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with('.'))
}

/// Every recording below a folder, sorted, hidden files and folders skipped.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), PipelineError> {
    let rd = std::fs::read_dir(dir).map_err(|source| wheelvib_ingest::IngestError::Io {
        path: dir.into(),
        source,
    })?;
    let mut entries: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if hidden(&p) {
            continue;
        }
        if p.is_dir() {
            walk(&p, out)?;
        } else if is_recording(&p) {
            out.push(p);
        }
    }
    Ok(())
}

/// The recordings the inputs name, in order, each once: a file as given; a folder: every
/// `.csv`, `.parquet` and `.pq` file below it (sorted, hidden entries skipped); a pattern
/// with `*`, `?` or `[` that is not an existing path: its matches (sorted). A folder or
/// pattern with no recording, or a file that does not exist, is an error naming it.
pub fn expand_inputs(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, PipelineError> {
    let mut out: Vec<PathBuf> = Vec::new();
    for input in inputs {
        let before = out.len();
        let text = input.to_string_lossy();
        if input.is_dir() {
            walk(input, &mut out)?;
        } else if input.exists() {
            out.push(input.clone());
            continue;
        } else if text.contains(['*', '?', '[']) {
            let paths = glob::glob(&text).map_err(|e| {
                inputs_error(format!("input pattern {text:?}: {} (at {})", e.msg, e.pos))
            })?;
            let mut found: Vec<PathBuf> = Vec::new();
            for p in paths {
                let p = p.map_err(|e| inputs_error(format!("input pattern {text:?}: {e}")))?;
                if p.is_dir() {
                    walk(&p, &mut found)?;
                } else if is_recording(&p) && !hidden(&p) {
                    found.push(p);
                }
            }
            found.sort();
            out.extend(found);
        } else {
            return Err(wheelvib_ingest::IngestError::Io {
                path: input.clone(),
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            }
            .into());
        }
        if out.len() == before {
            return Err(inputs_error(format!(
                "{}: no recording ({}) found",
                input.display(),
                RECORDING_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
            )));
        }
    }
    // Each file once, at its first place.
    let mut seen = std::collections::BTreeSet::new();
    out.retain(|p| seen.insert(canonical(p)));
    Ok(out)
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// How a batch names each recording's stream from its file name (`--name-pattern`): a
/// template of `{trial}`, `{chair}` and literal text matched against the file stem, e.g.
/// `{trial}_{chair}` (`2026-03-01_am_c07.csv` → trial `2026-03-01_am`, chair `c07`: each
/// placeholder takes as much as it can, left to right, so a trial may hold the separator).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NamePattern {
    parts: Vec<Part>,
    text: String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Part {
    Lit(String),
    Trial,
    Chair,
}

impl NamePattern {
    /// Parses a template; it must hold `{trial}`, at most one `{chair}`, and literal text
    /// between two placeholders.
    pub fn parse(text: &str) -> Result<Self, PipelineError> {
        let bad = |why: &str| inputs_error(format!("--name-pattern {text:?}: {why}"));
        let mut parts = Vec::new();
        let mut rest = text;
        while !rest.is_empty() {
            if let Some(r) = rest.strip_prefix("{trial}") {
                parts.push(Part::Trial);
                rest = r;
            } else if let Some(r) = rest.strip_prefix("{chair}") {
                parts.push(Part::Chair);
                rest = r;
            } else {
                let end = rest[1..].find('{').map_or(rest.len(), |i| i + 1);
                if rest.starts_with('{') {
                    return Err(bad("the placeholders are {trial} and {chair}"));
                }
                parts.push(Part::Lit(rest[..end].to_string()));
                rest = &rest[end..];
            }
        }
        let count = |p: Part| parts.iter().filter(|x| **x == p).count();
        if count(Part::Trial) != 1 || count(Part::Chair) > 1 {
            return Err(bad("it needs {trial} once and {chair} at most once"));
        }
        if parts
            .windows(2)
            .any(|w| !matches!(w[0], Part::Lit(_)) && !matches!(w[1], Part::Lit(_)))
        {
            return Err(bad("put literal text between {trial} and {chair}"));
        }
        Ok(Self {
            parts,
            text: text.into(),
        })
    }

    /// The template as given.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Matches a stem: `(trial, chair)` (chair `0` without `{chair}`).
    fn matches(&self, stem: &str) -> Option<(String, String)> {
        fn go(parts: &[Part], s: &str, out: &mut [Option<String>; 2]) -> bool {
            let Some((first, rest)) = parts.split_first() else {
                return s.is_empty();
            };
            match first {
                Part::Lit(l) => s.strip_prefix(l.as_str()).is_some_and(|r| go(rest, r, out)),
                p => {
                    let k = usize::from(*p == Part::Chair);
                    for end in (1..=s.len()).rev().filter(|e| s.is_char_boundary(*e)) {
                        if go(rest, &s[end..], out) {
                            out[k] = Some(s[..end].to_string());
                            return true;
                        }
                    }
                    false
                }
            }
        }
        let mut out = [None, None];
        go(&self.parts, stem, &mut out).then(|| {
            let [t, c] = out;
            (t.unwrap_or_default(), c.unwrap_or_else(|| "0".into()))
        })
    }
}

/// The stream of a recording in a batch without a manifest: trial = the file stem (reduced
/// to `A-Z a-z 0-9 _ -`, as for a single file) and chair `0`; with a `pattern`, what it
/// matches in the stem.
pub fn name_from_stem(
    path: &Path,
    pattern: Option<&NamePattern>,
) -> Result<StreamId, PipelineError> {
    let Some(pattern) = pattern else {
        let trial = crate::runtime::default_trial(path);
        return StreamId::new(&trial, "0").map_err(|e| {
            inputs_error(format!(
                "{}: cannot name its stream from the file name: {e}; list it in a --manifest \
                 CSV (file,trial,chair[,start_utc][,map])",
                path.display()
            ))
        });
    };
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let bad = |why: String| {
        inputs_error(format!(
            "{}: cannot name its stream from the file name with --name-pattern {:?}: {why}; \
             rename the file or list it in a --manifest CSV (file,trial,chair[,start_utc][,map])",
            path.display(),
            pattern.as_str()
        ))
    };
    let (trial, chair) = pattern
        .matches(&stem)
        .ok_or_else(|| bad(format!("{stem:?} does not match it")))?;
    StreamId::new(&trial, &chair).map_err(|e| bad(e.to_string()))
}

/// One manifest row.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestRow {
    /// The recording (relative paths are relative to the manifest's folder).
    pub path: PathBuf,
    /// Its stream.
    pub id: StreamId,
    /// Its start, if given.
    pub start_utc: Option<String>,
    /// Its recording map, if given (relative paths are relative to the manifest's folder).
    pub map: Option<PathBuf>,
    /// Its events file, if given (relative paths are relative to the manifest's folder).
    pub events: Option<PathBuf>,
    /// 1-based data row.
    pub row: u64,
}

/// Reads a manifest: a CSV with a header row naming `file`, `trial`, `chair` and optionally
/// `start_utc`, `map` and `events` (in any order; other columns are refused). `check_start` vets every
/// non-empty `start_utc` (the caller's date rules). Errors name the manifest, the row and
/// the column.
pub fn read_manifest(
    path: &Path,
    check_start: impl Fn(&str) -> Result<(), String>,
) -> Result<Vec<ManifestRow>, PipelineError> {
    let bad = |row: Option<u64>, column: &str, message: String| PipelineError::Manifest {
        path: path.to_path_buf(),
        row: row.map_or_else(
            || "header".to_string(),
            |r| format!("row {r} (line {})", r + 1),
        ),
        column: column.to_string(),
        message,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .map_err(|e| bad(None, "-", e.to_string()))?;
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| bad(None, "-", e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    const COLUMNS: [&str; 6] = ["file", "trial", "chair", "start_utc", "map", "events"];
    for h in &header {
        if !COLUMNS.contains(&h.as_str()) {
            return Err(bad(
                None,
                h,
                format!("unknown column (the columns are {})", COLUMNS.join(", ")),
            ));
        }
    }
    let at = |name: &str| header.iter().position(|h| h == name);
    let (Some(f), Some(t), Some(c)) = (at("file"), at("trial"), at("chair")) else {
        let missing: Vec<&str> = COLUMNS[..3]
            .iter()
            .copied()
            .filter(|n| at(n).is_none())
            .collect();
        return Err(bad(
            None,
            missing.first().copied().unwrap_or("-"),
            format!("missing column(s) {}", missing.join(", ")),
        ));
    };
    let s = at("start_utc");
    let m = at("map");
    let ev = at("events");
    let base = path.parent().unwrap_or_else(|| Path::new("."));
    let mut rows = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let row = i as u64 + 1;
        let rec = rec.map_err(|e| bad(Some(row), "-", e.to_string()))?;
        let get = |k: usize| rec.get(k).unwrap_or("").to_string();
        let file = get(f);
        if file.is_empty() {
            return Err(bad(Some(row), "file", "empty".into()));
        }
        let id = StreamId::new(&get(t), &get(c)).map_err(|e| {
            let column = if e.what == "trial" { "trial" } else { "chair" };
            bad(Some(row), column, e.to_string())
        })?;
        let start_utc = match s.map(get) {
            Some(v) if !v.is_empty() => {
                check_start(&v).map_err(|m| bad(Some(row), "start_utc", m))?;
                Some(v)
            }
            _ => None,
        };
        let rel = |p: PathBuf| if p.is_relative() { base.join(p) } else { p };
        let path = rel(PathBuf::from(&file));
        let map = m
            .map(get)
            .filter(|v| !v.is_empty())
            .map(|v| rel(PathBuf::from(v)));
        let events = ev
            .map(get)
            .filter(|v| !v.is_empty())
            .map(|v| rel(PathBuf::from(v)));
        for (column, file) in [("map", &map), ("events", &events)] {
            if let Some(mp) = file
                && !mp.is_file()
            {
                return Err(bad(
                    Some(row),
                    column,
                    format!("{}: no such file", mp.display()),
                ));
            }
        }
        rows.push(ManifestRow {
            path,
            id,
            start_utc,
            map,
            events,
            row,
        });
    }
    if rows.is_empty() {
        return Err(bad(None, "-", "no data rows".into()));
    }
    Ok(rows)
}

/// The recordings of a manifest, or of those of its rows whose files `selected` names
/// (none selected: every row). A selected file the manifest does not list is an error.
pub fn from_manifest(
    rows: Vec<ManifestRow>,
    manifest: &Path,
    selected: Option<Vec<PathBuf>>,
) -> Result<Vec<Recording>, PipelineError> {
    let to_rec = |r: ManifestRow| Recording {
        path: r.path,
        id: r.id,
        start_utc: r.start_utc,
        map: r.map,
        events: r.events,
    };
    let Some(selected) = selected else {
        return Ok(rows.into_iter().map(to_rec).collect());
    };
    let mut by_path: BTreeMap<PathBuf, ManifestRow> = BTreeMap::new();
    for r in rows {
        by_path.entry(canonical(&r.path)).or_insert(r);
    }
    selected
        .into_iter()
        .map(|p| {
            by_path.remove(&canonical(&p)).map(to_rec).ok_or_else(|| {
                inputs_error(format!(
                    "{} is not listed in the manifest {}",
                    p.display(),
                    manifest.display()
                ))
            })
        })
        .collect()
}

/// Refuses two recordings of one stream (they would write the same folders).
pub fn check_unique(recordings: &[Recording]) -> Result<(), PipelineError> {
    let mut seen: BTreeMap<&StreamId, &Path> = BTreeMap::new();
    for r in recordings {
        if let Some(first) = seen.insert(&r.id, &r.path) {
            return Err(inputs_error(format!(
                "{} and {} are both stream {} (trial {}, chair {}): each recording needs its own trial and chair",
                first.display(),
                r.path.display(),
                r.id,
                r.id.trial,
                r.id.chair
            )));
        }
    }
    Ok(())
}

/// Bytes of a recording [`read_ahead`] asks for: a whole archive file of the usual sizes,
/// not all of a huge one.
const READ_AHEAD_BYTES: i64 = 64 << 20;

/// Asks the kernel to start reading the first [`READ_AHEAD_BYTES`] of `path` into the page
/// cache now (`posix_fadvise(WILLNEED)`, Linux), so that the worker that takes it next finds
/// it there instead of waiting on the disk while it hashes and decodes it. Advice only:
/// nothing is read here, and an error only means no read-ahead.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub(crate) fn read_ahead(path: &Path) {
    use std::os::fd::AsRawFd;
    let Ok(f) = std::fs::File::open(path) else {
        return;
    };
    // SAFETY: the call reads its integer arguments only; the descriptor is owned by `f`,
    // which outlives it.
    unsafe {
        let _ = libc::posix_fadvise(
            f.as_raw_fd(),
            0,
            READ_AHEAD_BYTES,
            libc::POSIX_FADV_WILLNEED,
        );
    }
}

#[cfg(not(target_os = "linux"))]
pub(crate) fn read_ahead(_path: &Path) {}

/// A file's fingerprint: `blake3:<hex>` of its bytes, and its size.
pub fn fingerprint(path: &Path) -> Result<(String, u64), PipelineError> {
    let io = |source| wheelvib_ingest::IngestError::Io {
        path: path.into(),
        source,
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut hasher = blake3::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut bytes = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        bytes += n as u64;
    }
    Ok((format!("blake3:{}", hasher.finalize().to_hex()), bytes))
}
