//! The wheelvib pipeline: ingest → solver per window → exposure and alarms → sinks.
//!
//! * [`config`]: pipeline files (`pipelines/*.toml`), validated, unknown keys refused.
//! * [`stage`]: the synchronous per-stream stage shared by `simulate` and `run`.
//! * [`simulate()`]: one recorded file through the stage into sinks, no Zenoh.
//! * [`runtime`]: the tokio runtime of `wheelvib run`: a Zenoh subscriber (and, for a
//!   replay pipeline, an in-process replay publisher), one solver state per stream,
//!   bounded channels between stages so a slow sink slows the source.
//!
//! ```no_run
//! use wheelvib_pipeline::config::PipelineFile;
//! let file = PipelineFile::load(std::path::Path::new("pipelines/replay.toml"))?;
//! # Ok::<(), wheelvib_pipeline::PipelineError>(())
//! ```

pub mod config;
pub mod record;
pub mod runtime;
mod simulate;
pub mod stage;

pub use simulate::{SimulateSummary, check_layout, simulate};

use std::path::PathBuf;

/// Everything that can stop a pipeline.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A pipeline file is malformed or has a bad value.
    #[error("pipeline file {path}: {message}")]
    Config {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Model parameters are invalid.
    #[error(transparent)]
    Model(#[from] wheelvib_model::ModelError),
    /// A parameter file could not be read.
    #[error("cannot read parameter file {path}: {source}")]
    ParamsIo {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The solver refused its input.
    #[error(transparent)]
    Solver(#[from] wheelvib_solver::SolverError),
    /// Exposure metrics could not be set up.
    #[error(transparent)]
    Exposure(#[from] wheelvib_exposure::ExposureError),
    /// Reading or receiving input failed.
    #[error(transparent)]
    Ingest(#[from] wheelvib_ingest::IngestError),
    /// A sink failed.
    #[error(transparent)]
    Sink(#[from] wheelvib_sink::SinkError),
    /// A stream name is invalid.
    #[error(transparent)]
    Name(#[from] wheelvib_wire::InvalidName),
    /// An exposure location is not a mass of the model.
    #[error("exposure location {0:?} is not a mass of the model")]
    UnknownLocation(String),
    /// `road_m` without `speed_m_s` and no fixed speed in the parameters.
    #[error(
        "the input has `road_m` but no `speed_m_s` column, and the parameters fix no geometry.speed_m_s"
    )]
    NoSpeed,
    /// Zenoh failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A sink failed and stopped the run (`on_error = "stop"`): its error with every cause,
    /// and what became of the other outputs.
    #[error("{error}; {outputs}")]
    SinkStopped {
        /// The failed sink's error and its causes, on one line.
        error: String,
        /// Whether the other outputs are complete, and where they are.
        outputs: String,
    },
    /// After Ctrl-C or SIGTERM, some stage did not finish within the grace period; the
    /// process ends without it.
    #[error(
        "stopping: {what} did not finish within {grace_s} s of the signal and was left; its files stay hidden (.inprogress) for the next run to clean"
    )]
    ShutdownTimeout {
        /// The stages left.
        what: String,
        /// The grace period (s).
        grace_s: u64,
    },
    /// An internal stage stopped unexpectedly.
    #[error("internal: {0}")]
    Internal(String),
}

impl PipelineError {
    /// True when the user's input or settings are at fault (the CLI exits 2).
    pub fn is_bad_input(&self) -> bool {
        match self {
            PipelineError::Config { .. }
            | PipelineError::Model(_)
            | PipelineError::ParamsIo { .. }
            | PipelineError::Solver(_)
            | PipelineError::Exposure(_)
            | PipelineError::Name(_)
            | PipelineError::UnknownLocation(_)
            | PipelineError::NoSpeed => true,
            PipelineError::Ingest(e) => e.is_bad_input(),
            PipelineError::Sink(_)
            | PipelineError::SinkStopped { .. }
            | PipelineError::ShutdownTimeout { .. }
            | PipelineError::Zenoh(_)
            | PipelineError::Internal(_) => false,
        }
    }
}

/// Loads model parameters (a TOML file, or the paper's values) and builds the model.
pub fn load_model(
    params: Option<&std::path::Path>,
) -> Result<wheelvib_model::Model, PipelineError> {
    let p = match params {
        None => wheelvib_model::Params::paper(),
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| PipelineError::ParamsIo {
                path: path.to_path_buf(),
                source,
            })?;
            wheelvib_model::Params::from_toml_str(&text)?
        }
    };
    Ok(p.build()?)
}
