//! `simulate`: one recorded file through the stage into sinks, without Zenoh.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use wheelvib_exposure::{Alarm, AlarmLevel};
use wheelvib_ingest::{AccelReadOptions, MinRate};
use wheelvib_model::Model;
use wheelvib_net::{Ordered, StreamOrder};
use wheelvib_sink::{Sink, StreamInfo};
use wheelvib_wire::StreamId;

use crate::PipelineError;
use crate::stage::{DriveConfig, OffsetConfig, Output, StageConfig, StreamProcessor};

/// How a recording is read, beyond what the stage needs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputOptions {
    /// Acceleration recordings: resample onto this rate (Hz) instead of the median period.
    pub resample_hz: Option<f64>,
    /// A logger's file: read through this recording map.
    pub map: Option<Arc<wheelvib_ingest::RecordingMap>>,
    /// An events file (`--events`): its events become segments of the recording (resolved
    /// against it before anything is written: cut at its ends with a note, refused when
    /// wholly outside), rows of the `segments` table.
    pub events: Option<Arc<wheelvib_ingest::EventsFile>>,
}

/// The lowest sampling rate an acceleration-driven stream is solved at, and why. From it
/// up to 250 Hz the exposure weighting is band-limited to 0.4 Hz – rate/2.5.
pub fn accel_min_rate() -> MinRate {
    MinRate {
        hz: wheelvib_exposure::Weighting::Wk.min_band_limited_fs_hz(),
        reason: "below 250 Hz the Wk exposure weighting covers only 0.4 Hz to rate/2.5, and \
                 below 20 Hz that band would end under 8 Hz, short of the 4-8 Hz band where \
                 Wk and the seated body's vertical resonances peak; resampling cannot help \
                 (interpolation adds nothing above the record's own Nyquist frequency)"
            .into(),
    }
}

/// Reading options for an acceleration recording driving `model` at `mass`.
pub fn accel_read_options(
    model: &Model,
    mass: &str,
    offset: &OffsetConfig,
    input: InputOptions,
) -> AccelReadOptions {
    AccelReadOptions {
        chunk_rows: wheelvib_ingest::READ_CHUNK_ROWS,
        masses: model.mass_names().to_vec(),
        drive: Some(mass.to_string()),
        resample_hz: input.resample_hz,
        min_rate: Some(accel_min_rate()),
        map: input.map,
        quality: false,
        rest_s: match offset {
            OffsetConfig::Rest { from_s, to_s } => Some((*from_s, *to_s)),
            _ => None,
        },
    }
}

/// The offsets a validated acceleration recording's summary gives for the stage's method
/// (the record mean, or the rest interval's mean, per channel).
pub fn known_offsets(summary: &wheelvib_ingest::AccelSummary) -> OffsetConfig {
    let method = match summary.rest_s {
        Some((from_s, to_s)) => OffsetConfig::Rest { from_s, to_s },
        None => OffsetConfig::RecordMean,
    };
    OffsetConfig::Known {
        method: Box::new(method),
        values: summary
            .channels
            .iter()
            .map(|c| {
                let v = match summary.rest_s {
                    Some(_) => c.rest_mean_m_s2.unwrap_or(c.mean_m_s2),
                    None => c.mean_m_s2,
                };
                (c.info.mass.clone(), v)
            })
            .collect(),
    }
}

/// The `input_quality` alarms (warning level) of a validated acceleration recording's
/// data-quality findings, at its first grid time.
pub fn input_quality_alarms(summary: &wheelvib_ingest::AccelSummary) -> Vec<Alarm> {
    quality_alarms(&summary.findings, summary.t0_s)
}

/// The `input_quality` alarms of data-quality findings, at time `t0_s`.
fn quality_alarms(findings: &[wheelvib_ingest::quality::Finding], t0_s: f64) -> Vec<Alarm> {
    findings
        .iter()
        .map(|f| Alarm {
            t_s: t0_s,
            kind: "input_quality".into(),
            level: AlarmLevel::Warning,
            value: f.value,
            threshold: f.kind.threshold(),
            message: format!("{}: {}", f.kind.as_str(), f.message),
        })
        .collect()
}

/// Output metadata of a validated acceleration recording: the map, the source rate, each
/// sensor's rotation and tilt, and the data-quality findings (`kind: message`, one a line).
pub fn input_quality_metadata(
    summary: &wheelvib_ingest::AccelSummary,
    map: Option<&wheelvib_ingest::RecordingMap>,
) -> Vec<(String, String)> {
    let mut out = vec![(
        "wheelvib.source_rate_hz".to_string(),
        format!("{}", summary.source.median_rate_hz),
    )];
    if let Some(m) = map {
        out.push(("wheelvib.map".into(), m.path.display().to_string()));
        out.push((
            "wheelvib.map_toml".into(),
            wheelvib_ingest::inspect::map_to_toml(m),
        ));
    }
    for f in &summary.source.frames {
        let r = &f.chair_from_sensor.m;
        out.push((
            format!("wheelvib.orientation.{}", f.sensor),
            format!(
                "chair_from_sensor [[{}, {}, {}], [{}, {}, {}], [{}, {}, {}]]",
                r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]
            ),
        ));
        if let Some(g) = f.gravity_m_s2 {
            let (_, tilt) = wheelvib_ingest::quality::nearest_up_axis(g);
            out.push((format!("wheelvib.tilt_deg.{}", f.sensor), format!("{tilt}")));
        }
    }
    if let Some(t) = summary.source.start_unix_ns {
        out.push((
            "wheelvib.source_start_utc".into(),
            wheelvib_ingest::inspect::format_utc(t),
        ));
    }
    out.extend(quality_metadata(&summary.findings));
    out
}

/// The `wheelvib.input_quality` metadata of data-quality findings (`kind: message`, one a
/// line), when there are any.
fn quality_metadata(findings: &[wheelvib_ingest::quality::Finding]) -> Option<(String, String)> {
    (!findings.is_empty()).then(|| {
        (
            "wheelvib.input_quality".to_string(),
            findings
                .iter()
                .map(|f| format!("{}: {}", f.kind.as_str(), f.message))
                .collect::<Vec<_>>()
                .join("\n"),
        )
    })
}

/// An acceleration stream's chunks as the stage takes them: gaps between chunks become
/// `input_gap` alarms exactly as the live path raises them, and the data-quality alarms
/// follow the first chunk (which fixes the stream's channels).
fn ordered_with_quality<'a>(
    chunks: impl Iterator<Item = Result<wheelvib_wire::ExcitationChunk, wheelvib_ingest::IngestError>>
    + 'a,
    mut quality: Vec<Alarm>,
) -> impl Iterator<Item = Result<Ordered, wheelvib_ingest::IngestError>> + 'a {
    let mut order = StreamOrder::new(wheelvib_net::OrderConfig::default());
    chunks.flat_map(move |c| match c {
        Ok(chunk) => {
            let mut v: Vec<_> = order.push(chunk).into_iter().map(Ok).collect();
            v.extend(quality.drain(..).map(|a| Ok(Ordered::Gap(a))));
            v
        }
        Err(e) => vec![Err(e)],
    })
}

/// What a simulation did.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateSummary {
    /// Samples solved.
    pub samples: u64,
    /// Windows solved.
    pub windows: u64,
    /// Alarms raised.
    pub alarms: u64,
    /// What the run wants the user to know (events cut at the recording's ends).
    pub notes: Vec<String>,
}

/// Refuses a recording the model cannot be driven by (before any output exists).
pub fn check_layout(
    summary: &wheelvib_ingest::RecordingSummary,
    model: &Model,
) -> Result<(), PipelineError> {
    check_road_layout(summary.layout, model)
}

/// Hands one stage output to a sink.
pub(crate) fn dispatch(
    sink: &mut dyn Sink,
    id: &StreamId,
    out: &Output,
) -> Result<(), PipelineError> {
    match out {
        Output::Response(c) => sink.response(id, c)?,
        Output::Window(w) => sink.window(id, w)?,
        Output::Alarm(a) => sink.alarm(id, a)?,
        Output::Exposure(rows) => sink.exposure(id, rows)?,
        Output::RunningExposure(rows) => sink.running_exposure(id, rows)?,
        Output::Spectrum(rows) => sink.spectrum(id, rows)?,
        Output::Segments(rows) => sink.segments(id, rows)?,
    }
    Ok(())
}

/// Validates `input` completely, then solves it window by window into `sink`, then
/// finishes the sink. Nothing reaches the sink when validation fails. `progress` gets the
/// samples done so far and the total.
///
/// A road recording needs a road-driven stage; an acceleration recording
/// (`<mass>_acc_m_s2` / `_acc_g` columns) a stage driven at one of its masses. Its offsets
/// come from the validation pass (the same values a live stream computes from the same
/// samples), and gaps in it raise `input_gap` alarms as on a live stream.
pub fn simulate(
    input: &Path,
    id: &StreamId,
    model: Arc<Model>,
    stage: StageConfig,
    input_opts: InputOptions,
    sink: &mut dyn Sink,
    progress: impl FnMut(u64, u64),
) -> Result<SimulateSummary, PipelineError> {
    let opts = StreamOptions {
        input: input_opts,
        ..StreamOptions::default()
    };
    let result = simulate_stream(input, id, model, stage, &opts, sink, progress);
    let finished = sink.finish();
    match (result, finished) {
        (Ok(done), Ok(_)) => Ok(done),
        (Ok(_), Err(e)) => Err(e.into()),
        (Err(e), finished) => Err(sink_stopped(e, finished)),
    }
}

/// The error of a stream that stopped, once the sinks were finished: a sink's failure
/// (that sink has removed its in-progress files) says what became of the other outputs,
/// completed by `finished` with the stream marked incomplete, or removed when they failed
/// too. Other errors are returned as they are.
pub fn sink_stopped(
    e: PipelineError,
    finished: Result<wheelvib_sink::SinkReport, wheelvib_sink::SinkError>,
) -> PipelineError {
    let PipelineError::Sink(e) = e else {
        return e;
    };
    let outputs = match finished {
        Ok(report) if report.files.is_empty() => "no other output was written".into(),
        Ok(report) => {
            let mut names: Vec<String> = report
                .files
                .iter()
                .take(3)
                .map(|f| f.display().to_string())
                .collect();
            if report.files.len() > 3 {
                names.push(format!("{} more", report.files.len() - 3));
            }
            format!(
                "the other outputs are complete ({}; the stream is marked incomplete)",
                names.join(", ")
            )
        }
        Err(e) => format!(
            "the other outputs failed too and were removed: {}",
            wheelvib_sink::error_chain(&e)
        ),
    };
    PipelineError::SinkStopped {
        error: wheelvib_sink::error_chain(&e),
        outputs,
    }
}

/// How [`simulate_stream`] reads a recording and what it adds to the outputs.
#[derive(Debug, Clone)]
pub struct StreamOptions<'a> {
    /// Reading options.
    pub input: InputOptions,
    /// Read a road recording once completely before anything reaches the sink (the
    /// default), so that nothing at all is written for a bad file. When false the file is
    /// read once: a fault found part-way aborts the stream ([`Sink::abort_stream`]: what
    /// it had written is removed). Acceleration recordings are always read in full first
    /// (their offsets and resampling grid need the whole record).
    pub validate_first: bool,
    /// Further `(key, value)` pairs for the stream's output metadata.
    pub metadata: Vec<(String, String)>,
    /// When it becomes true, the stream is aborted at the next chunk and
    /// [`PipelineError::Interrupted`] returned.
    pub cancel: Option<&'a AtomicBool>,
}

impl Default for StreamOptions<'_> {
    fn default() -> Self {
        Self {
            input: InputOptions::default(),
            validate_first: true,
            metadata: Vec::new(),
            cancel: None,
        }
    }
}

/// Solves one recording into `sink` as stream `id`, ending the stream but leaving the
/// sink open (see [`simulate`], which also finishes it). On any failure once the stream has
/// begun (a bad row found part-way, a sink error, cancellation) the stream is aborted
/// ([`Sink::abort_stream`]) before the error is returned.
pub fn simulate_stream(
    input: &Path,
    id: &StreamId,
    model: Arc<Model>,
    mut stage: StageConfig,
    opts: &StreamOptions<'_>,
    sink: &mut dyn Sink,
    mut progress: impl FnMut(u64, u64),
) -> Result<SimulateSummary, PipelineError> {
    let kind = wheelvib_ingest::detect_with(input, opts.input.map.as_deref())?;
    let mut metadata = opts.metadata.clone();
    type Items = Box<dyn Iterator<Item = Result<Ordered, wheelvib_ingest::IngestError>>>;
    let mut start_unix_ns = None;
    // Columns the reader does not use, for a note.
    let mut ignored: Vec<String> = Vec::new();
    let (items, total, dt_s): (Items, u64, f64) = match stage.drive.for_recording(&kind)? {
        None if opts.validate_first => {
            let summary = wheelvib_ingest::validate(input)?;
            check_layout(&summary, &model)?;
            ignored.clone_from(&summary.ignored_columns);
            let reader = wheelvib_ingest::open(input)?;
            let items = reader.map(|c| c.map(Ordered::Chunk));
            (Box::new(items), summary.rows, summary.dt_s)
        }
        None => {
            let reader = wheelvib_ingest::open(input)?;
            let meta = reader.meta();
            check_road_layout(meta.layout, &model)?;
            ignored.clone_from(&meta.ignored_columns);
            let items = reader.map(|c| c.map(Ordered::Chunk));
            (Box::new(items), meta.rows.unwrap_or(0), meta.dt_s)
        }
        Some((mass, offset)) => {
            // The drive mass must be able to drive the model before the file is read.
            model.driven_at(mass)?;
            let read = accel_read_options(&model, mass, offset, opts.input.clone());
            let summary = wheelvib_ingest::validate_accel(input, &read)?;
            ignored.clone_from(&summary.ignored_columns);
            let reader = wheelvib_ingest::open_accel_timed(input, &read, &summary.source)?;
            stage.drive = DriveConfig::Mass {
                mass: mass.clone(),
                offset: known_offsets(&summary),
            };
            metadata.extend(input_quality_metadata(&summary, opts.input.map.as_deref()));
            start_unix_ns = summary.source.start_unix_ns;
            // Data-quality findings: `input_quality` warnings at the record's start.
            let items = ordered_with_quality(reader, input_quality_alarms(&summary));
            (Box::new(items), summary.rows, summary.dt_s)
        }
    };
    // Events become segments of this recording, before anything is written.
    let mut notes = Vec::new();
    if !ignored.is_empty() {
        let gps = ["lat_deg", "lon_deg"]
            .iter()
            .all(|c| ignored.iter().any(|i| i == c));
        notes.push(if gps {
            format!(
                "ignoring column(s) {}: GPS columns go with acceleration recordings (field \
                 records, CSV or Parquet), not with a road profile, so this run has no route \
                 and no distance segments",
                ignored.join(", ")
            )
        } else {
            format!("ignoring unknown column(s): {}", ignored.join(", "))
        });
    }
    if let Some(events) = &opts.input.events {
        let known = opts.validate_first || total > 0;
        let span = wheelvib_ingest::RecordSpan {
            duration_s: known.then_some(total as f64 * dt_s),
            start_unix_ns,
        };
        let resolved = events.resolve(span)?;
        notes = resolved.notes;
        stage.segments.events = resolved.segments;
        metadata.push(("wheelvib.events".into(), events.path.display().to_string()));
    }
    let mut done = solve_items(
        items,
        total,
        dt_s,
        &input.display().to_string(),
        &metadata,
        model,
        stage,
        opts.cancel,
        sink,
        id,
        &mut progress,
    )?;
    done.notes = notes;
    Ok(done)
}

/// The stream of `items` through the stage into `sink` as stream `id`: begun at the first
/// output, ended when the items end; aborted on a failure once begun (see
/// [`simulate_stream`]). `source` names the input in the output metadata.
#[allow(clippy::too_many_arguments)]
fn solve_items(
    items: impl Iterator<Item = Result<Ordered, wheelvib_ingest::IngestError>>,
    total: u64,
    dt_s: f64,
    source: &str,
    metadata: &[(String, String)],
    model: Arc<Model>,
    stage: StageConfig,
    cancel: Option<&AtomicBool>,
    sink: &mut dyn Sink,
    id: &StreamId,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<SimulateSummary, PipelineError> {
    let params_toml = model.params().to_toml_string()?;
    let mut proc = StreamProcessor::new(model, stage)?;
    // No sink reads the response (e.g. `--tables windows,exposure,alarms`): the solver
    // computes only what the stage reads.
    if !sink.reads_response() {
        proc.stage_columns_only();
    }
    let mut run = Run {
        sink,
        id,
        begun: false,
        done: SimulateSummary {
            samples: 0,
            windows: 0,
            alarms: 0,
            notes: Vec::new(),
        },
    };
    let result = (|| -> Result<(), PipelineError> {
        for item in items {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                return Err(PipelineError::Interrupted);
            }
            let outs = match item? {
                Ordered::Chunk(chunk) => proc.push(&chunk)?,
                Ordered::Gap(alarm) | Ordered::Recovered(alarm) => proc.alarm_in(alarm),
                Ordered::End => Vec::new(),
            };
            // Begun with the first output, as the live runtime does: by then an
            // acceleration stream's channels (and offsets) are fixed. A gap or quality
            // alarm read before the first chunk is held by the stage, not output.
            if !outs.is_empty() {
                run.begin(&proc, dt_s, &params_toml, source, metadata)?;
            }
            run.emit(&mut proc, outs)?;
            progress(proc.samples(), total);
        }
        run.begin(&proc, dt_s, &params_toml, source, metadata)?;
        let outs = proc.finish()?;
        run.emit(&mut proc, outs)?;
        run.sink.end_stream(id, true)?;
        Ok(())
    })();
    match result {
        Ok(()) => Ok(run.done),
        // A sink's failure: the caller finishes the others (see [`sink_stopped`]).
        Err(e @ PipelineError::Sink(_)) => Err(e),
        Err(e) => {
            if run.begun {
                // The error is what the caller reports; a stream that cannot be removed
                // leaves only hidden temporaries, which the next run of it clears.
                let _ = run.sink.abort_stream(id);
            }
            Err(e)
        }
    }
}

/// A recording held in memory (a notebook's arrays), borrowed: sample times and the
/// excitation, as a file reader would hand them over. Only one reader-sized chunk at a time
/// is copied while it is solved.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryRecording<'a> {
    /// Sample times (s): strictly increasing; a road's uniform (within
    /// [`MEMORY_TIME_TOLERANCE`] of a period), accelerations' as a logger stamped them.
    pub t_s: &'a [f64],
    /// Road heights, or the accelerations measured at masses.
    pub road: MemoryRoad<'a>,
    /// What the output metadata names as the source (`wheelvib.source`).
    pub source: String,
}

/// The excitation columns of a [`MemoryRecording`] (the layouts of docs/inputs.md).
#[derive(Debug, Clone, PartialEq)]
pub enum MemoryRoad<'a> {
    /// `front_m`, `rear_m`: road heights under the front and the rear tyres (m).
    FrontRear {
        /// Under the front tyres (m).
        front_m: &'a [f64],
        /// Under the rear tyres (m).
        rear_m: &'a [f64],
    },
    /// `road_m` (+ `speed_m_s`): one profile, the rear sees it a wheelbase later.
    RoadSpeed {
        /// The profile (m).
        road_m: &'a [f64],
        /// The speed (m/s), when recorded; else the model's.
        speed_m_s: Option<&'a [f64]>,
    },
    /// `<mass>_acc_m_s2`: vertical accelerations measured at masses (m/s², as recorded:
    /// gravity and bias included).
    Acceleration {
        /// `(mass, acc_m_s2)` per channel.
        channels: Vec<(String, &'a [f64])>,
    },
}

impl MemoryRoad<'_> {
    /// Rows `a..b` as an excitation chunk's columns (copied).
    pub fn slice(&self, a: usize, b: usize) -> wheelvib_wire::Road {
        use wheelvib_wire::Road;
        let take = |v: &[f64]| v[a..b].to_vec();
        match self {
            MemoryRoad::FrontRear { front_m, rear_m } => Road::FrontRear {
                front_m: take(front_m),
                rear_m: take(rear_m),
            },
            MemoryRoad::RoadSpeed { road_m, speed_m_s } => Road::RoadSpeed {
                road_m: take(road_m),
                speed_m_s: speed_m_s.map(take),
            },
            MemoryRoad::Acceleration { channels } => Road::Acceleration {
                channels: channels
                    .iter()
                    .map(|(mass, v)| wheelvib_wire::AccelChannel {
                        mass: mass.clone(),
                        acc_m_s2: take(v),
                    })
                    .collect(),
            },
        }
    }
}

/// How far a road's sample time may stray from the uniform grid of a [`MemoryRecording`],
/// as a share of the period (accelerations may be irregular: they are resampled).
pub const MEMORY_TIME_TOLERANCE: f64 = 1e-6;

impl MemoryRecording<'_> {
    /// The columns by name, in the order the file readers use.
    fn columns(&self) -> Vec<(String, &[f64])> {
        match &self.road {
            MemoryRoad::FrontRear { front_m, rear_m } => {
                vec![("front_m".into(), *front_m), ("rear_m".into(), *rear_m)]
            }
            MemoryRoad::RoadSpeed { road_m, speed_m_s } => {
                let mut v = vec![("road_m".to_string(), *road_m)];
                if let Some(s) = speed_m_s {
                    v.push(("speed_m_s".into(), *s));
                }
                v
            }
            MemoryRoad::Acceleration { channels } => channels
                .iter()
                .map(|(mass, v)| (format!("{mass}_acc_m_s2"), *v))
                .collect(),
        }
    }

    fn bad(&self, reason: String) -> PipelineError {
        PipelineError::BadRecording {
            name: self.source.clone(),
            reason,
        }
    }

    /// The sampling period, after checking the times and the columns: lengths, finite
    /// values, strictly increasing times, and for a road uniform ones. Accelerations take
    /// the file reader's period: the median step. The error names the column and row
    /// (rows counted from 1, as in a file without its header).
    pub fn check(&self) -> Result<f64, PipelineError> {
        let n = self.t_s.len();
        if n < 2 {
            return Err(self.bad(format!(
                "t_s has {n} sample(s): a recording needs at least 2"
            )));
        }
        for (name, col) in self.columns() {
            if col.len() != n {
                return Err(self.bad(format!(
                    "{name} has {} values, t_s has {n}: every column needs one per time",
                    col.len()
                )));
            }
            if let Some(i) = col.iter().position(|v| !v.is_finite()) {
                return Err(self.bad(format!(
                    "{name}: row {} (index {i}): {} is not a finite number",
                    i + 1,
                    col[i]
                )));
            }
        }
        if let Some(i) = self.t_s.iter().position(|v| !v.is_finite()) {
            return Err(self.bad(format!(
                "t_s: row {} (index {i}): {} is not a finite time",
                i + 1,
                self.t_s[i]
            )));
        }
        for (i, w) in self.t_s.windows(2).enumerate() {
            if w[1] <= w[0] {
                return Err(self.bad(format!(
                    "t_s: row {} (index {}): {} s does not follow {} s (times must increase)",
                    i + 2,
                    i + 1,
                    w[1],
                    w[0]
                )));
            }
        }
        if let MemoryRoad::Acceleration { .. } = self.road {
            return Ok(self.median_period_s());
        }
        let t0 = self.t_s[0];
        let dt_s = (self.t_s[n - 1] - t0) / (n - 1) as f64;
        for (i, &t) in self.t_s.iter().enumerate() {
            let off = (t - (t0 + i as f64 * dt_s)).abs() / dt_s;
            if off > MEMORY_TIME_TOLERANCE {
                return Err(self.bad(format!(
                    "t_s: row {} (index {i}): {t} s is {off:.2e} of a period off the uniform \
                     grid of {dt_s} s from {t0} s (at most {MEMORY_TIME_TOLERANCE:e}): a road \
                     must be uniformly sampled",
                    i + 1
                )));
            }
        }
        Ok(dt_s)
    }

    /// The median time step, as the file reader's scan finds it.
    fn median_period_s(&self) -> f64 {
        let mut hist = wheelvib_ingest::resample::PeriodHistogram::new();
        for w in self.t_s.windows(2) {
            hist.push(w[1] - w[0]);
        }
        hist.median_s().unwrap_or(f64::NAN).max(hist.resolution_s())
    }
}

/// Row `i` of `channels` into `x` (one value per channel).
fn row_into(channels: &[(String, &[f64])], i: usize, x: &mut [f64]) {
    for (xi, (_, v)) in x.iter_mut().zip(channels) {
        *xi = v[i];
    }
}

/// An acceleration recording on the file reader's grid (`t0 + k·h`, `h` the median step;
/// uniform samples keep their values, bit for bit), in chunks of the reader's size.
struct GridChunks<'a> {
    t_s: &'a [f64],
    channels: &'a [(String, &'a [f64])],
    grid: wheelvib_ingest::resample::Resampler,
    row: usize,
    x: Vec<f64>,
    done: bool,
}

impl<'a> GridChunks<'a> {
    fn new(t_s: &'a [f64], channels: &'a [(String, &'a [f64])], period_s: f64) -> Self {
        use wheelvib_ingest::resample::{GridPlan, Resampler};
        Self {
            t_s,
            channels,
            grid: Resampler::new(GridPlan::new(period_s, period_s), channels.len()),
            row: 0,
            x: vec![0.0; channels.len()],
            done: false,
        }
    }
}

impl Iterator for GridChunks<'_> {
    type Item = (Vec<f64>, Vec<Vec<f64>>);

    fn next(&mut self) -> Option<Self::Item> {
        let rows = wheelvib_ingest::READ_CHUNK_ROWS;
        while !self.done && self.grid.ready() < rows {
            let Some(&t) = self.t_s.get(self.row) else {
                self.grid.finish();
                self.done = true;
                break;
            };
            row_into(self.channels, self.row, &mut self.x);
            self.row += 1;
            self.grid.push(self.row as u64, t, &self.x);
        }
        (self.grid.ready() > 0).then(|| self.grid.take(rows))
    }
}

/// Solves a [`MemoryRecording`] into `sink` as stream `id`, ending the stream but leaving the
/// sink open, exactly as [`simulate_stream`] solves a file holding the same samples. A
/// road goes in chunks of the readers' size. Accelerations go as the acceleration reader
/// takes them: onto its grid (resampled when irregular; a gap raises `input_gap`), with
/// the data-quality findings of its scan as `input_quality` alarms, and offsets computed on
/// the grid as the reader computes them (the record mean, or the rest interval's mean).
/// Nothing reaches the sink for a recording that does not check.
pub fn simulate_memory(
    rec: &MemoryRecording<'_>,
    id: &StreamId,
    model: Arc<Model>,
    mut stage: StageConfig,
    cancel: Option<&AtomicBool>,
    sink: &mut dyn Sink,
    mut progress: impl FnMut(u64, u64),
) -> Result<SimulateSummary, PipelineError> {
    use wheelvib_wire::{ExcitationChunk, Road};
    let dt_s = rec.check()?;
    let n = rec.t_s.len();
    let rows = wheelvib_ingest::READ_CHUNK_ROWS;
    type Items<'a> = Box<dyn Iterator<Item = Result<Ordered, wheelvib_ingest::IngestError>> + 'a>;
    let mut metadata = Vec::new();
    let items: Items<'_> = match (&rec.road, &stage.drive) {
        (MemoryRoad::Acceleration { .. }, DriveConfig::Road) => {
            return Err(rec.bad(
                "accelerations drive the model at a mass: name it (drive=\"seat\", …)".into(),
            ));
        }
        (MemoryRoad::Acceleration { channels }, DriveConfig::Mass { mass, offset }) => {
            model.driven_at(mass)?;
            let min = accel_min_rate();
            if 1.0 / dt_s < min.hz {
                return Err(rec.bad(format!(
                    "sampled at {} Hz (median step), under the minimum {} Hz: {}",
                    1.0 / dt_s,
                    min.hz,
                    min.reason
                )));
            }
            // The reader's validation pass: the quality scan on the samples as given, the
            // offsets on the grid.
            let names = channels.iter().map(|(m, _)| m.clone()).collect();
            let mut scan = wheelvib_ingest::quality::QualityScan::new(1.0 / dt_s, names).ok();
            if let Some(q) = &mut scan {
                let mut x = vec![0.0; channels.len()];
                for (i, &t) in rec.t_s.iter().enumerate() {
                    row_into(channels, i, &mut x);
                    let _ = q.push_row_at(t, &x);
                }
            }
            let findings = scan.map_or_else(Vec::new, |q| {
                q.findings(&wheelvib_ingest::quality::QualityOptions::default())
            });
            let rest = match offset {
                OffsetConfig::Rest { from_s, to_s } => Some((*from_s, *to_s)),
                _ => None,
            };
            let mut means = vec![wheelvib_ingest::offset::MeanAccumulator::new(); channels.len()];
            let mut rest_means = means.clone();
            let mut t0_s = f64::NAN;
            for (t, values) in GridChunks::new(rec.t_s, channels, dt_s) {
                if t0_s.is_nan() {
                    t0_s = t.first().copied().unwrap_or(f64::NAN);
                }
                for (m, v) in means.iter_mut().zip(&values) {
                    m.push_slice(v);
                }
                if let Some((a, b)) = rest {
                    let lo = t.partition_point(|t| *t < a);
                    let hi = t.partition_point(|t| *t <= b);
                    for (m, v) in rest_means.iter_mut().zip(&values) {
                        m.push_slice(&v[lo..hi.max(lo)]);
                    }
                }
            }
            if let Some((a, b)) = rest {
                let (first, last) = (rec.t_s[0], rec.t_s[n - 1]);
                let tol = 0.5 * dt_s;
                if a < first - tol || b > last + tol || rest_means[0].count() == 0 {
                    return Err(rec.bad(format!(
                        "the rest interval {a}–{b} s is not inside the record ({first} to {last} s) \
                         or holds no sample"
                    )));
                }
            }
            if !matches!(offset, OffsetConfig::Known { .. }) {
                let values = channels
                    .iter()
                    .zip(means.iter().zip(&rest_means))
                    .map(|((mass, _), (m, r))| {
                        let v = match rest {
                            Some(_) => r.mean().or(m.mean()),
                            None => m.mean(),
                        };
                        (mass.clone(), v.unwrap_or(f64::NAN))
                    })
                    .collect();
                stage.drive = DriveConfig::Mass {
                    mass: mass.clone(),
                    offset: OffsetConfig::Known {
                        method: Box::new(offset.clone()),
                        values,
                    },
                };
            }
            metadata.push((
                "wheelvib.source_rate_hz".to_string(),
                format!("{}", 1.0 / dt_s),
            ));
            metadata.extend(quality_metadata(&findings));
            let chunks = GridChunks::new(rec.t_s, channels, dt_s).map(move |(t_s, values)| {
                let channels = channels
                    .iter()
                    .zip(values)
                    .map(|((mass, _), acc_m_s2)| wheelvib_wire::AccelChannel {
                        mass: mass.clone(),
                        acc_m_s2,
                    })
                    .collect();
                Ok(ExcitationChunk {
                    t_s,
                    road: Road::Acceleration { channels },
                    gps: None,
                })
            });
            Box::new(ordered_with_quality(
                chunks,
                quality_alarms(&findings, t0_s),
            ))
        }
        (_, DriveConfig::Mass { mass, .. }) => {
            return Err(rec.bad(format!(
                "a road drives the model at the tyres: drop drive=\"{mass}\", or pass the \
                 accelerations measured at {mass}"
            )));
        }
        (road, DriveConfig::Road) => {
            if matches!(
                road,
                MemoryRoad::RoadSpeed {
                    speed_m_s: None,
                    ..
                }
            ) {
                check_road_layout(wheelvib_ingest::Layout::RoadSpeed { speed: false }, &model)?;
            }
            Box::new((0..n.div_ceil(rows)).map(move |k| {
                let (a, b) = (k * rows, ((k + 1) * rows).min(n));
                Ok(Ordered::Chunk(ExcitationChunk {
                    t_s: rec.t_s[a..b].to_vec(),
                    road: road.slice(a, b),
                    gps: None,
                }))
            }))
        }
    };
    solve_items(
        items,
        n as u64,
        dt_s,
        &rec.source,
        &metadata,
        model,
        stage,
        cancel,
        sink,
        id,
        &mut progress,
    )
}

/// [`check_layout`] from the layout alone (known once a reader is open).
fn check_road_layout(layout: wheelvib_ingest::Layout, model: &Model) -> Result<(), PipelineError> {
    if layout == (wheelvib_ingest::Layout::RoadSpeed { speed: false })
        && model.params().geometry.speed_m_s.is_none()
    {
        return Err(PipelineError::NoSpeed);
    }
    Ok(())
}

/// One stream on its way into a sink.
struct Run<'a> {
    sink: &'a mut dyn Sink,
    id: &'a StreamId,
    begun: bool,
    done: SimulateSummary,
}

impl Run<'_> {
    /// Begins the stream, once.
    fn begin(
        &mut self,
        proc: &StreamProcessor,
        dt_s: f64,
        params_toml: &str,
        source: &str,
        extra: &[(String, String)],
    ) -> Result<(), PipelineError> {
        if !self.begun {
            begin(
                &mut *self.sink,
                self.id,
                proc,
                dt_s,
                params_toml,
                source,
                extra,
            )?;
            self.begun = true;
        }
        Ok(())
    }

    /// Hands stage outputs to the sink, counting them; response chunks go back to the
    /// processor for reuse.
    fn emit(&mut self, proc: &mut StreamProcessor, outs: Vec<Output>) -> Result<(), PipelineError> {
        for o in outs {
            match &o {
                Output::Window(_) => self.done.windows += 1,
                Output::Alarm(_) => self.done.alarms += 1,
                Output::Response(c) => self.done.samples += c.len() as u64,
                Output::Exposure(_)
                | Output::RunningExposure(_)
                | Output::Spectrum(_)
                | Output::Segments(_) => {}
            }
            dispatch(&mut *self.sink, self.id, &o)?;
            if let Output::Response(c) = o {
                proc.recycle(c);
            }
        }
        Ok(())
    }
}

fn begin(
    sink: &mut dyn Sink,
    id: &StreamId,
    proc: &StreamProcessor,
    dt_s: f64,
    params_toml: &str,
    source: &str,
    extra: &[(String, String)],
) -> Result<(), PipelineError> {
    let mut metadata = proc.input_metadata();
    metadata.extend(extra.iter().cloned());
    sink.begin_stream(&StreamInfo {
        id: id.clone(),
        schema: proc.schema(),
        dt_s,
        params_toml: params_toml.to_string(),
        source: source.to_string(),
        metadata,
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::config::InitialStateConfig;
    use wheelvib_exposure::AlarmConfig;
    use wheelvib_sink::MemorySink;
    fn stage(drive: DriveConfig) -> StageConfig {
        StageConfig {
            window_s: 0.5,
            initial_state: InitialStateConfig::Equilibrium,
            locations: vec!["seat".into(), "pelvis".into()],
            alarm_locations: vec!["seat".into()],
            alarms: AlarmConfig::default(),
            drive,
            metrics: Default::default(),
            segments: Default::default(),
        }
    }

    fn run_memory(rec: &MemoryRecording, drive: DriveConfig) -> wheelvib_sink::RecordedStream {
        let mut sink = MemorySink::new();
        let id = StreamId::new("t", "c").unwrap();
        simulate_memory(
            rec,
            &id,
            Arc::new(Model::paper()),
            stage(drive),
            None,
            &mut sink,
            |_, _| {},
        )
        .unwrap();
        sink.recorded().streams.remove(&id).unwrap()
    }

    fn run_file(path: &Path, drive: DriveConfig) -> wheelvib_sink::RecordedStream {
        let mut sink = MemorySink::new();
        let id = StreamId::new("t", "c").unwrap();
        simulate_stream(
            path,
            &id,
            Arc::new(Model::paper()),
            stage(drive),
            &StreamOptions::default(),
            &mut sink,
            |_, _| {},
        )
        .unwrap();
        sink.recorded().streams.remove(&id).unwrap()
    }

    /// The same samples solve to the same bits from memory as from a file (road and
    /// accelerations, whose offsets are the record mean), with the source named.
    #[test]
    fn memory_recordings_solve_as_their_files_do() {
        let d = tempfile::tempdir().unwrap();
        let n = 3001;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / 1000.0).collect();
        let front: Vec<f64> = t.iter().map(|t| 0.005 * (12.0 * t).sin()).collect();
        let rear: Vec<f64> = t.iter().map(|t| 0.004 * (9.0 * t).cos()).collect();
        let mut csv = String::from("t_s,front_m,rear_m\n");
        for i in 0..n {
            csv += &format!("{:?},{:?},{:?}\n", t[i], front[i], rear[i]);
        }
        let path = d.path().join("road.csv");
        std::fs::write(&path, csv).unwrap();
        let rec = MemoryRecording {
            t_s: &t,
            road: MemoryRoad::FrontRear {
                front_m: &front,
                rear_m: &rear,
            },
            source: "arrays".into(),
        };
        let (a, b) = (
            run_memory(&rec, DriveConfig::Road),
            run_file(&path, DriveConfig::Road),
        );
        assert_eq!(a.info.source, "arrays");
        assert_eq!((a.chunks.len(), a.response_rows()), (b.chunks.len(), n));
        for name in ["pelvis_acc_m_s2", "abdomen_pelvis_strain"] {
            assert_eq!(a.column(name), b.column(name), "{name}");
        }
        assert_eq!(a.windows, b.windows);
        assert_eq!(a.exposure, b.exposure);
        // Accelerations at the seat, with gravity and a bias: the record mean is removed.
        let seat: Vec<f64> = t
            .iter()
            .map(|t| 9.81 + 0.02 + 0.7 * (13.0 * t).sin())
            .collect();
        let mut csv = String::from("t_s,seat_acc_m_s2\n");
        for i in 0..n {
            csv += &format!("{:?},{:?}\n", t[i], seat[i]);
        }
        let path = d.path().join("seat.csv");
        std::fs::write(&path, csv).unwrap();
        let drive = DriveConfig::Mass {
            mass: "seat".into(),
            offset: OffsetConfig::RecordMean,
        };
        let rec = MemoryRecording {
            t_s: &t,
            road: MemoryRoad::Acceleration {
                channels: vec![("seat".into(), &seat)],
            },
            source: "arrays".into(),
        };
        let (a, b) = (run_memory(&rec, drive.clone()), run_file(&path, drive));
        for name in ["t_s", "pelvis_acc_m_s2", "seat_acc_m_s2"] {
            assert_eq!(a.column(name), b.column(name), "{name}");
        }
        assert_eq!(a.exposure, b.exposure);
    }

    /// Bad arrays are refused naming the column and row, before anything is written.
    #[test]
    fn bad_memory_recordings_name_the_column_and_row() {
        let good: Vec<f64> = (0..100).map(|i| i as f64 / 1000.0).collect();
        let zeros = vec![0.0; 100];
        let mut nan = zeros.clone();
        nan[41] = f64::NAN;
        let mut repeated = good.clone();
        repeated[10] = repeated[9];
        let mut jittered = good.clone();
        jittered[50] += 2e-5;
        let one = [0.0];
        let cases: [(&[f64], &[f64], &str); 5] = [
            (&good, &nan, "front_m: row 42 (index 41)"),
            (&good, &zeros[..99], "front_m has 99 values"),
            (&one, &one, "at least 2"),
            (&repeated, &zeros, "t_s: row 11 (index 10)"),
            (&jittered, &zeros, "off the uniform grid"),
        ];
        for (t, v, want) in cases {
            let rear = vec![0.0; v.len()];
            let rec = MemoryRecording {
                t_s: t,
                road: MemoryRoad::FrontRear {
                    front_m: v,
                    rear_m: &rear,
                },
                source: "arrays".into(),
            };
            let mut sink = MemorySink::new();
            let id = StreamId::new("t", "c").unwrap();
            let e = simulate_memory(
                &rec,
                &id,
                Arc::new(Model::paper()),
                stage(DriveConfig::Road),
                None,
                &mut sink,
                |_, _| {},
            )
            .unwrap_err()
            .to_string();
            assert!(e.contains(want), "{e} (wanted {want})");
            assert!(
                sink.recorded().streams.is_empty(),
                "{want}: nothing written"
            );
        }
    }
}
