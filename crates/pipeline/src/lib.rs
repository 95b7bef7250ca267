//! The wheelvib pipeline: ingest → solver per window → exposure and alarms → sinks.
//!
//! * [`config`]: pipeline files (`pipelines/*.toml`), validated, unknown keys refused.
//! * [`stage`]: the synchronous per-stream stage shared by `simulate` and `run`.
//! * [`simulate()`]: one recorded file through the stage into sinks, no Zenoh.
//! * [`batch`]: many recordings through `simulate` on several threads, skipping those whose
//!   outputs are complete and current.
//! * [`runtime`]: the tokio runtime of `wheelvib run`: a Zenoh subscriber (and, for a
//!   replay pipeline, an in-process replay publisher), one solver state per stream,
//!   bounded channels between stages so a slow sink slows the source.
//!
//! ```no_run
//! use wheelvib_pipeline::config::PipelineFile;
//! let file = PipelineFile::load(std::path::Path::new("pipelines/replay.toml"))?;
//! # Ok::<(), wheelvib_pipeline::PipelineError>(())
//! ```

pub mod batch;
pub mod config;
pub mod cushion;
pub mod record;
pub mod replay;
pub mod replay_test;
pub mod runtime;
mod simulate;
pub mod stage;

pub use simulate::{
    InputOptions, MEMORY_TIME_TOLERANCE, MemoryRecording, MemoryRoad, SimulateSummary,
    StreamOptions, accel_min_rate, accel_read_options, check_layout, known_offsets, simulate,
    simulate_memory, simulate_stream, sink_stopped,
};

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
    /// The inputs of a `simulate` run (files, folders, patterns, names) are wrong.
    #[error("{0}")]
    Inputs(String),
    /// A manifest of recordings has a bad row or column.
    #[error("manifest {}, {row}, column {column}: {message}", path.display())]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// `header` or `row N (line L)`.
        row: String,
        /// The column.
        column: String,
        /// What is wrong.
        message: String,
    },
    /// A setting given without a pipeline file (command-line flags) has a bad value.
    #[error("invalid setting: {0}")]
    Settings(String),
    /// A replay-test spec is unreadable or has a bad value (the message names the spec).
    #[error("{0}")]
    ReplaySpec(String),
    /// A cushion preset or parameter file could not be parsed.
    #[error("cushion preset {origin}: {message}")]
    CushionPreset {
        /// File or bundled preset name.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// A preset name that is neither bundled nor a file.
    #[error("unknown cushion preset {name:?} (bundled: {known}; or give a path to a .toml file)")]
    UnknownCushionPreset {
        /// The name asked for.
        name: String,
        /// Bundled names, comma separated.
        known: String,
    },
    /// A cushion preset file could not be read.
    #[error("cannot read {path}: {error}")]
    CushionIo {
        /// The file.
        path: PathBuf,
        /// Why (in the message, not a `source()`, so a one-line report does not repeat it).
        error: std::io::Error,
    },
    /// A recording that cannot be compared (`cushions`) or solved from memory (arrays).
    #[error("recording {name}: {reason}")]
    BadRecording {
        /// Recording name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// Model parameters are invalid.
    #[error(transparent)]
    Model(#[from] wheelvib_model::ModelError),
    /// A parameter file holds invalid parameters (or is not TOML).
    #[error("parameter file {path}: {source}")]
    Params {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: wheelvib_model::ModelError,
    },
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
    /// Segments (events, automatic segmentation) could not be set up.
    #[error(transparent)]
    Segment(#[from] wheelvib_exposure::segment::SegmentError),
    /// Reading or receiving input failed.
    #[error(transparent)]
    Ingest(#[from] wheelvib_ingest::IngestError),
    /// The Zenoh layer: bad settings, or a session that would not open.
    #[error(transparent)]
    Net(#[from] wheelvib_net::NetError),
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
    /// An exposure location the driven model does not solve.
    #[error(
        "exposure location {location:?} is not solved when the model is driven at `{drive}` \
         (solved: {}, and `{drive}` itself); choose solved masses with --locations and \
         --alarm-locations (pipeline files: [exposure] locations, alarm_locations)",
        solved.join(", ")
    )]
    UnsolvedLocation {
        /// The location.
        location: String,
        /// The drive mass.
        drive: String,
        /// The masses the driven model solves.
        solved: Vec<String>,
    },
    /// Acceleration channels reached a stage that is driven by the road.
    #[error(
        "the input carries accelerations ({}) but the model is driven by the road: choose the \
         channel that drives it with --drive MASS (or [source] drive = \"MASS\")",
        columns.join(", ")
    )]
    AccelerationWithoutDrive {
        /// The acceleration columns.
        columns: Vec<String>,
    },
    /// Road columns reached a stage driven at a mass.
    #[error(
        "the input carries road columns but the model is driven at `{drive}`: an acceleration \
         input has `t_s` and `<mass>_acc_m_s2` (or `_acc_g`) columns; for a road recording \
         leave out --drive (drive = \"road\")"
    )]
    RoadWithDrive {
        /// The drive mass.
        drive: String,
    },
    /// The drive mass has no channel in the input.
    #[error(
        "the model is driven at `{drive}` but the input has no `{drive}_acc_m_s2` or `{drive}_acc_g` \
         column (acceleration columns: {})",
        columns.join(", ")
    )]
    MissingDriveChannel {
        /// The drive mass.
        drive: String,
        /// The acceleration columns present.
        columns: Vec<String>,
    },
    /// An acceleration channel of a mass the model does not have.
    #[error("column `{column}`: no such mass in the model (masses: {})", masses.join(", "))]
    UnknownChannel {
        /// The column.
        column: String,
        /// The model's masses.
        masses: Vec<String>,
    },
    /// A stream changed its channels mid-stream.
    #[error("the stream's acceleration channels changed from {was:?} to {now:?}")]
    ChannelsChanged {
        /// Channels of the first chunk.
        was: Vec<String>,
        /// Channels of this chunk.
        now: Vec<String>,
    },
    /// A stream was held too long for its offsets.
    #[error(
        "held {samples} samples waiting to compute the `{method}` offsets of an acceleration \
         stream without reaching its end: for live streams set a rest interval ([source] rest_s)"
    )]
    HoldTooLong {
        /// Samples held.
        samples: u64,
        /// Offset method.
        method: &'static str,
    },
    /// A rest interval that is empty or inverted.
    #[error("rest interval {from_s} s to {to_s} s: it must be finite with from < to")]
    BadRest {
        /// Start (s).
        from_s: f64,
        /// End (s).
        to_s: f64,
    },
    /// No samples inside the rest interval.
    #[error("rest interval {from_s} s to {to_s} s holds no samples of the stream")]
    EmptyRest {
        /// Start (s).
        from_s: f64,
        /// End (s).
        to_s: f64,
    },
    /// An acceleration stream sampled too slowly.
    #[error(
        "sampling rate {fs_hz} Hz is too low: at least {min_fs_hz} Hz is needed. Below 250 Hz \
         the Wk weighting applied to every location covers only 0.4 Hz to rate/2.5, and at \
         {fs_hz} Hz that band would end at {band_hz} Hz, under the 8 Hz needed to take in the \
         4-8 Hz band where Wk and the seated body's vertical resonances peak. Resampling \
         cannot help: interpolation adds nothing above the record's own Nyquist frequency",
        band_hz = fs_hz / 2.5
    )]
    RateTooLow {
        /// The stream's rate.
        fs_hz: f64,
        /// The lowest accepted.
        min_fs_hz: f64,
    },
    /// Stopped by a signal (Ctrl-C, SIGTERM) before the stream was complete.
    #[error("interrupted")]
    Interrupted,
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
            | PipelineError::Settings(_)
            | PipelineError::Inputs(_)
            | PipelineError::Manifest { .. }
            | PipelineError::ReplaySpec(_)
            | PipelineError::CushionPreset { .. }
            | PipelineError::UnknownCushionPreset { .. }
            | PipelineError::BadRecording { .. }
            | PipelineError::Model(_)
            | PipelineError::Params { .. }
            | PipelineError::ParamsIo { .. }
            | PipelineError::Solver(_)
            | PipelineError::Exposure(_)
            | PipelineError::Name(_)
            | PipelineError::UnknownLocation(_)
            | PipelineError::UnsolvedLocation { .. }
            | PipelineError::AccelerationWithoutDrive { .. }
            | PipelineError::RoadWithDrive { .. }
            | PipelineError::MissingDriveChannel { .. }
            | PipelineError::UnknownChannel { .. }
            | PipelineError::ChannelsChanged { .. }
            | PipelineError::HoldTooLong { .. }
            | PipelineError::BadRest { .. }
            | PipelineError::EmptyRest { .. }
            | PipelineError::RateTooLow { .. }
            | PipelineError::NoSpeed => true,
            // A preset file the user named that is missing, unreadable or not text.
            PipelineError::CushionIo { error, .. } => matches!(
                error.kind(),
                std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::PermissionDenied
                    | std::io::ErrorKind::InvalidData
            ),
            PipelineError::Ingest(e) => e.is_bad_input(),
            PipelineError::Net(e) => e.is_bad_input(),
            PipelineError::Segment(e) => e.is_bad_input(),
            PipelineError::Sink(_)
            | PipelineError::SinkStopped { .. }
            | PipelineError::ShutdownTimeout { .. }
            | PipelineError::Zenoh(_)
            | PipelineError::Interrupted
            | PipelineError::Internal(_) => false,
        }
    }
}

/// Model parameters from a TOML file, or the paper's values without one: the one loader of
/// parameter files, for every command that takes `--params` and for pipeline files'
/// `[model] params`. Errors name the file (bad input: the CLI exits 2).
pub fn load_params(
    path: Option<&std::path::Path>,
) -> Result<wheelvib_model::Params, PipelineError> {
    let Some(path) = path else {
        return Ok(wheelvib_model::Params::paper());
    };
    let text = std::fs::read_to_string(path).map_err(|source| PipelineError::ParamsIo {
        path: path.to_path_buf(),
        source,
    })?;
    wheelvib_model::Params::from_toml_str(&text).map_err(|source| PipelineError::Params {
        path: path.to_path_buf(),
        source,
    })
}

/// Loads model parameters ([`load_params`]) and builds the model.
pub fn load_model(
    params: Option<&std::path::Path>,
) -> Result<wheelvib_model::Model, PipelineError> {
    Ok(load_params(params)?.build()?)
}

/// Reads and checks a recording map (`--map`, `[source] map`, a manifest's `map`), if one
/// is named.
pub fn load_map(
    path: Option<&std::path::Path>,
) -> Result<Option<std::sync::Arc<wheelvib_ingest::RecordingMap>>, PipelineError> {
    Ok(path
        .map(wheelvib_ingest::RecordingMap::load)
        .transpose()?
        .map(std::sync::Arc::new))
}

/// The map `recording` is read through: the one at `path` when given, else, for a
/// canonical CSV with `lat_deg`/`lon_deg` columns, the map that carries its positions
/// ([`wheelvib_ingest::RecordingMap::for_gps_columns`]), else none.
pub fn map_for(
    path: Option<&std::path::Path>,
    recording: &std::path::Path,
) -> Result<Option<std::sync::Arc<wheelvib_ingest::RecordingMap>>, PipelineError> {
    match load_map(path)? {
        Some(m) => Ok(Some(m)),
        None => {
            Ok(wheelvib_ingest::RecordingMap::for_gps_columns(recording)?.map(std::sync::Arc::new))
        }
    }
}
