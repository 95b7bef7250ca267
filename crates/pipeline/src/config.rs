//! Pipeline files (`pipelines/*.toml`): the one place a run's settings enter.
//!
//! Unknown keys are refused everywhere. Relative input paths (`source.file`,
//! `model.params`) are resolved against the pipeline file's folder; output paths
//! (`sinks.*`) against the working directory, so a run writes where it is started.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use wheelvib_exposure::AlarmConfig;
use wheelvib_ingest::ZenohSettings;

use crate::PipelineError;

/// A whole pipeline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    /// Where excitation comes from.
    pub source: SourceConfig,
    /// The Zenoh session of this process.
    #[serde(default)]
    pub zenoh: ZenohSettings,
    /// Model parameters.
    #[serde(default)]
    pub model: ModelConfig,
    /// Solver settings.
    #[serde(default)]
    pub solver: SolverConfig,
    /// Exposure metrics.
    #[serde(default)]
    pub exposure: ExposureConfig,
    /// Alarm thresholds.
    #[serde(default)]
    pub alarms: AlarmConfig,
    /// Outputs.
    #[serde(default)]
    pub sinks: SinksConfig,
    /// Exit once every stream seen has ended and every sink has flushed.
    #[serde(default)]
    pub exit_on_eos: bool,
    /// Exit once this many streams have ended (for runs that know how many chairs to
    /// expect: with `exit_on_eos` alone, a stream that ends before another one has started
    /// ends the run).
    #[serde(default)]
    pub expect_streams: Option<usize>,
}

/// Kind of source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// A recorded file replayed over the process's own Zenoh session.
    Replay,
    /// Live excitation from other Zenoh nodes.
    Live,
}

/// `[source]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceConfig {
    /// `replay` or `live`.
    pub kind: SourceKind,
    /// Replay: the recording (CSV or Parquet).
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// Replay: trial name (default: the file stem).
    #[serde(default)]
    pub trial: Option<String>,
    /// Replay: chair name (default `0`).
    #[serde(default)]
    pub chair: Option<String>,
    /// Replay: `max` (as fast as the solver takes it, lossless) or a factor of real time.
    #[serde(default = "default_speed")]
    pub speed: String,
    /// Replay: rows per Zenoh sample.
    #[serde(default = "default_chunk_rows")]
    pub chunk_rows: usize,
    /// Live: key expressions to subscribe to (default `wheelvib/*/*/excitation`).
    #[serde(default = "default_key_exprs")]
    pub key_exprs: Vec<String>,
    /// Live: out-of-order chunks held per stream before refusing.
    #[serde(default = "default_reorder")]
    pub reorder_chunks: usize,
}

fn default_speed() -> String {
    "max".into()
}
fn default_chunk_rows() -> usize {
    1000
}
fn default_key_exprs() -> Vec<String> {
    vec!["wheelvib/*/*/excitation".into()]
}
fn default_reorder() -> usize {
    16
}

/// `[model]`
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// A parameter file (TOML, as `wheelvib model --params`); default: the paper's values.
    #[serde(default)]
    pub params: Option<PathBuf>,
}

/// Initial state of every stream's solver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialStateConfig {
    /// Static equilibrium on the first road sample (MODEL.md's default).
    #[default]
    Equilibrium,
    /// At rest at zero.
    Rest,
}

/// `[solver]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    /// Window length (s): one `windows` row per window. Does not change the response.
    #[serde(default = "default_window_s")]
    pub window_s: f64,
    /// Initial state.
    #[serde(default)]
    pub initial_state: InitialStateConfig,
}

fn default_window_s() -> f64 {
    1.0
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            window_s: default_window_s(),
            initial_state: InitialStateConfig::default(),
        }
    }
}

/// `[exposure]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExposureConfig {
    /// Masses whose absolute acceleration gets ISO 2631-1 Wk metrics.
    #[serde(default = "default_locations")]
    pub locations: Vec<String>,
    /// Masses whose running VDV and projected A(8) raise alarms (EU 2002/44/EC values
    /// apply at the seat).
    #[serde(default = "default_alarm_locations")]
    pub alarm_locations: Vec<String>,
}

fn default_alarm_locations() -> Vec<String> {
    vec!["seat".into()]
}

fn default_locations() -> Vec<String> {
    vec!["seat".into(), "head".into(), "pelvis".into()]
}

impl Default for ExposureConfig {
    fn default() -> Self {
        Self {
            locations: default_locations(),
            alarm_locations: default_alarm_locations(),
        }
    }
}

/// What to do when a sink fails.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnErrorConfig {
    /// Stop the run with the sink's error.
    #[default]
    Stop,
    /// Drop the sink, count it, warn, carry on with the others.
    Drop,
}

/// `[sinks]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinksConfig {
    /// Parquet output folder (hive layout); none = no Parquet.
    #[serde(default)]
    pub parquet_dir: Option<PathBuf>,
    /// `.rrd` file; none = no file.
    #[serde(default)]
    pub rrd: Option<PathBuf>,
    /// Live Rerun viewer URL (e.g. `rerun+http://127.0.0.1:9876/proxy`).
    #[serde(default)]
    pub rerun_connect: Option<String>,
    /// Dashboard rate for Rerun scalars (Hz); Parquet is always full rate.
    #[serde(default = "default_decimate")]
    pub rerun_hz: f64,
    /// Publish responses and alarms on Zenoh.
    #[serde(default)]
    pub zenoh_results: bool,
    /// Sink failure policy.
    #[serde(default)]
    pub on_error: OnErrorConfig,
    /// Live viewer (`rerun_connect`): how long connecting, handing over data, flushing and
    /// closing may each wait before the viewer counts as gone (s); at most 1 s once Ctrl-C
    /// or SIGTERM was received.
    #[serde(default = "default_rerun_timeout_s")]
    pub rerun_timeout_s: f64,
}

fn default_decimate() -> f64 {
    100.0
}

fn default_rerun_timeout_s() -> f64 {
    5.0
}

impl Default for SinksConfig {
    fn default() -> Self {
        Self {
            parquet_dir: None,
            rrd: None,
            rerun_connect: None,
            rerun_hz: default_decimate(),
            zenoh_results: false,
            on_error: OnErrorConfig::default(),
            rerun_timeout_s: default_rerun_timeout_s(),
        }
    }
}

impl PipelineFile {
    /// Parses a pipeline file's text. `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, PipelineError> {
        let file: PipelineFile = toml::from_str(text).map_err(|e| PipelineError::Config {
            path: origin.into(),
            message: e.message().to_string(),
        })?;
        file.validate(origin)?;
        Ok(file)
    }

    /// Reads, parses and validates a pipeline file, resolving its relative input paths.
    pub fn load(path: &Path) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|e| PipelineError::Config {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let mut file = Self::from_toml_str(&text, &path.display().to_string())?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        file.resolve_inputs(base);
        Ok(file)
    }

    /// Makes relative input paths relative to `base`.
    pub fn resolve_inputs(&mut self, base: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        if let Some(p) = self.source.file.as_mut() {
            fix(p);
        }
        if let Some(p) = self.model.params.as_mut() {
            fix(p);
        }
    }

    fn validate(&self, origin: &str) -> Result<(), PipelineError> {
        let bad = |message: String| PipelineError::Config {
            path: origin.into(),
            message,
        };
        if !(self.solver.window_s.is_finite() && self.solver.window_s > 0.0) {
            return Err(bad(format!(
                "solver.window_s must be a positive number, got {}",
                self.solver.window_s
            )));
        }
        if !(self.sinks.rerun_timeout_s.is_finite()
            && self.sinks.rerun_timeout_s > 0.0
            && self.sinks.rerun_timeout_s <= 86_400.0)
        {
            return Err(bad(format!(
                "sinks.rerun_timeout_s must be a positive number of seconds (at most a day), got {}",
                self.sinks.rerun_timeout_s
            )));
        }
        if !(self.sinks.rerun_hz.is_finite() && self.sinks.rerun_hz > 0.0) {
            return Err(bad(format!(
                "sinks.rerun_hz must be a positive number, got {}",
                self.sinks.rerun_hz
            )));
        }
        match self.source.kind {
            SourceKind::Replay => {
                if self.source.file.is_none() {
                    return Err(bad(
                        "source.file is required when source.kind = \"replay\"".into()
                    ));
                }
                parse_speed(&self.source.speed).map_err(bad)?;
                if self.source.chunk_rows == 0 {
                    return Err(bad("source.chunk_rows must be at least 1".into()));
                }
            }
            SourceKind::Live => {
                if self.source.key_exprs.is_empty() {
                    return Err(bad(
                        "source.key_exprs must list at least one key expression".into(),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Parses a replay speed: `max` or `0` = as fast as possible, else a positive factor.
pub fn parse_speed(s: &str) -> Result<Option<f64>, String> {
    if s.eq_ignore_ascii_case("max") {
        return Ok(None);
    }
    match s.parse::<f64>() {
        Ok(0.0) => Ok(None),
        Ok(v) if v.is_finite() && v > 0.0 => Ok(Some(v)),
        _ => Err(format!(
            "source.speed must be `max`, 0 or a positive factor of real time, got {s:?}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundled(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../pipelines")
            .join(name)
    }

    #[test]
    fn every_bundled_pipeline_file_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                PipelineFile::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                n += 1;
            }
        }
        assert!(
            n >= 3,
            "expected replay, live and a multi-host example, found {n}"
        );
    }

    #[test]
    fn default_pipeline_is_a_replay_of_a_bundled_dataset() {
        let p = PipelineFile::load(&bundled("replay.toml")).unwrap();
        assert_eq!(p.source.kind, SourceKind::Replay);
        assert!(p.source.file.as_ref().unwrap().exists());
        assert!(p.sinks.parquet_dir.is_some() && p.sinks.rrd.is_some());
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let e = PipelineFile::from_toml_str("[source]\nkind = \"live\"\nbogus = 1\n", "x.toml")
            .unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\n[sinks]\nparquet = \"x\"\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("parquet"), "{e}");
    }

    #[test]
    fn bad_values_are_refused() {
        let e = PipelineFile::from_toml_str("[source]\nkind = \"replay\"\n", "x.toml").unwrap_err();
        assert!(e.to_string().contains("source.file"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"replay\"\nfile = \"a.csv\"\nspeed = \"fast\"\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("fast"), "{e}");
        let e = PipelineFile::from_toml_str(
            "[source]\nkind = \"live\"\n[solver]\nwindow_s = -1\n",
            "x.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("window_s"), "{e}");
    }

    #[test]
    fn speeds() {
        assert_eq!(parse_speed("max"), Ok(None));
        assert_eq!(parse_speed("0"), Ok(None));
        assert_eq!(parse_speed("2.5"), Ok(Some(2.5)));
        assert!(parse_speed("-1").is_err());
    }
}
