//! Replay tests (`wheelvib replay-test SPEC.toml`): the spec, read and checked. A spec
//! names a pipeline file, a baseline folder, the comparison's tolerances and tables, and
//! the cases (a recording each); docs/replay-tests.md describes the format.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use wheelvib_analytics::diff::{
    ColumnPattern, ColumnRule, DiffOptions, TABLES, Tolerance, Tolerances,
};

use crate::PipelineError;
use crate::config::PipelineFile;

/// A spec file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    pipeline: PathBuf,
    baseline: PathBuf,
    #[serde(default)]
    tolerance: SpecTolerance,
    #[serde(default)]
    tables: Option<Vec<String>>,
    #[serde(default)]
    ignore_columns: Vec<String>,
    #[serde(default)]
    allow_new_columns: bool,
    #[serde(rename = "case", default)]
    cases: Vec<SpecCase>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecTolerance {
    #[serde(default)]
    abs: f64,
    #[serde(default)]
    rel: f64,
    #[serde(default)]
    time_s: f64,
    #[serde(default)]
    columns: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecCase {
    name: String,
    recording: PathBuf,
    #[serde(default)]
    trial: Option<String>,
    #[serde(default)]
    chair: Option<String>,
    #[serde(default)]
    pipeline: Option<PathBuf>,
}

/// A case ready to run.
#[derive(Debug, Clone)]
pub struct Case {
    /// The case's name: its baseline folder and default trial.
    pub name: String,
    /// The recording replayed.
    pub recording: PathBuf,
    /// Stream trial name.
    pub trial: String,
    /// Stream chair name.
    pub chair: String,
    /// The pipeline file it runs through.
    pub pipeline: PipelineFile,
}

/// A validated spec: every path resolved against the spec's folder, every pipeline file
/// loaded, every recording present.
#[derive(Debug, Clone)]
pub struct Spec {
    /// The baseline folder (one sub-folder per case).
    pub baseline: PathBuf,
    /// How outputs are compared with the baseline.
    pub options: DiffOptions,
    /// The cases, in the spec's order.
    pub cases: Vec<Case>,
}

fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 64
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

impl Spec {
    /// Reads and checks a spec; every refusal names the spec (bad input).
    pub fn load(path: &Path) -> Result<Spec, PipelineError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| {
            PipelineError::ReplaySpec(format!("cannot read replay-test spec {origin}: {e}"))
        })?;
        let file: SpecFile = toml::from_str(&text).map_err(|e| {
            let line = e
                .span()
                .map(|s| {
                    format!(
                        " line {}",
                        text[..s.start.min(text.len())].lines().count().max(1)
                    )
                })
                .unwrap_or_default();
            PipelineError::ReplaySpec(format!("{origin}{line}: {}", e.message()))
        })?;
        let bad = |m: String| PipelineError::ReplaySpec(format!("{origin}: {m}"));
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        let resolve = |p: &Path| {
            if p.is_relative() {
                base.join(p)
            } else {
                p.to_path_buf()
            }
        };
        if file.cases.is_empty() {
            return Err(bad("no [[case]]: list at least one recording".into()));
        }
        let default = Tolerance::new(file.tolerance.abs, file.tolerance.rel)
            .map_err(|e| bad(format!("[tolerance]: {e}")))?;
        if !(file.tolerance.time_s.is_finite() && file.tolerance.time_s >= 0.0) {
            return Err(bad(format!(
                "tolerance.time_s must be a finite number >= 0, got {}",
                file.tolerance.time_s
            )));
        }
        let columns = file
            .tolerance
            .columns
            .iter()
            .map(|s| ColumnRule::parse(s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| bad(format!("tolerance.columns: {e}")))?;
        let ignore_columns = file
            .ignore_columns
            .iter()
            .map(|s| ColumnPattern::parse(s))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| bad(format!("ignore_columns: {e}")))?;
        let tables = file
            .tables
            .unwrap_or_else(|| TABLES.iter().map(|t| t.to_string()).collect());
        if let Some(t) = tables.iter().find(|t| !TABLES.contains(&t.as_str())) {
            return Err(bad(format!(
                "tables: {t:?} is not a table (tables: {})",
                TABLES.join(", ")
            )));
        }
        let options = DiffOptions {
            tolerances: Tolerances { default, columns },
            time_tol_s: file.tolerance.time_s,
            tables,
            ignore_columns,
            allow_new_columns: file.allow_new_columns,
            ..DiffOptions::default()
        };
        let load_pipeline = |p: &Path| -> Result<PipelineFile, PipelineError> {
            if !p.is_file() {
                return Err(bad(format!("pipeline file {} does not exist", p.display())));
            }
            PipelineFile::load(p)
        };
        let main_pipeline = load_pipeline(&resolve(&file.pipeline))?;
        let mut cases: Vec<Case> = Vec::new();
        for c in file.cases {
            if !valid_name(&c.name) {
                return Err(bad(format!(
                    "case name {:?} must be 1-64 characters of [A-Za-z0-9_-] (it names the baseline folder)",
                    c.name
                )));
            }
            if cases.iter().any(|x| x.name == c.name) {
                return Err(bad(format!("two cases are named {:?}", c.name)));
            }
            let recording = resolve(&c.recording);
            if !recording.is_file() {
                return Err(bad(format!(
                    "case {}: recording {} does not exist",
                    c.name,
                    recording.display()
                )));
            }
            let trial = c.trial.unwrap_or_else(|| c.name.clone());
            let chair = c.chair.unwrap_or_else(|| "0".into());
            wheelvib_wire::StreamId::new(&trial, &chair)
                .map_err(|e| bad(format!("case {}: {e}", c.name)))?;
            let pipeline = match &c.pipeline {
                Some(p) => load_pipeline(&resolve(p))?,
                None => main_pipeline.clone(),
            };
            cases.push(Case {
                name: c.name,
                recording,
                trial,
                chair,
                pipeline,
            });
        }
        Ok(Spec {
            baseline: resolve(&file.baseline),
            options,
            cases,
        })
    }
}
