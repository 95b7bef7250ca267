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
    summary
        .findings
        .iter()
        .map(|f| Alarm {
            t_s: summary.t0_s,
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
    if !summary.findings.is_empty() {
        out.push((
            "wheelvib.input_quality".into(),
            summary
                .findings
                .iter()
                .map(|f| format!("{}: {}", f.kind.as_str(), f.message))
                .collect::<Vec<_>>()
                .join("\n"),
        ));
    }
    out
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
    let (items, total, dt_s): (Items, u64, f64) = match stage.drive.for_recording(&kind)? {
        None if opts.validate_first => {
            let summary = wheelvib_ingest::validate(input)?;
            check_layout(&summary, &model)?;
            let reader = wheelvib_ingest::open(input)?;
            let items = reader.map(|c| c.map(Ordered::Chunk));
            (Box::new(items), summary.rows, summary.dt_s)
        }
        None => {
            let reader = wheelvib_ingest::open(input)?;
            let meta = reader.meta();
            check_road_layout(meta.layout, &model)?;
            let items = reader.map(|c| c.map(Ordered::Chunk));
            (Box::new(items), meta.rows.unwrap_or(0), meta.dt_s)
        }
        Some((mass, offset)) => {
            // The drive mass must be able to drive the model before the file is read.
            model.driven_at(mass)?;
            let read = accel_read_options(&model, mass, offset, opts.input.clone());
            let summary = wheelvib_ingest::validate_accel(input, &read)?;
            let reader = wheelvib_ingest::open_accel_timed(input, &read, &summary.source)?;
            stage.drive = DriveConfig::Mass {
                mass: mass.clone(),
                offset: known_offsets(&summary),
            };
            metadata.extend(input_quality_metadata(&summary, opts.input.map.as_deref()));
            // Data-quality findings: `input_quality` warnings at the record's start, after
            // the first chunk (which fixes the stream's channels).
            let mut quality = input_quality_alarms(&summary);
            // Gaps become `input_gap` alarms exactly as the live path raises them.
            let mut order = StreamOrder::new(wheelvib_net::OrderConfig::default());
            let items = reader.flat_map(move |c| match c {
                Ok(chunk) => {
                    let mut v: Vec<_> = order.push(chunk).into_iter().map(Ok).collect();
                    v.extend(quality.drain(..).map(|a| Ok(Ordered::Gap(a))));
                    v
                }
                Err(e) => vec![Err(e)],
            });
            (Box::new(items), summary.rows, summary.dt_s)
        }
    };
    solve_items(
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
    )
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
    let mut run = Run {
        sink,
        id,
        begun: false,
        done: SimulateSummary {
            samples: 0,
            windows: 0,
            alarms: 0,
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

/// A recording held in memory (a notebook's arrays): sample times and the excitation, as a
/// file reader would hand them over.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryRecording {
    /// Sample times (s): strictly increasing and uniform (within 1e-6 of a period).
    pub t_s: Vec<f64>,
    /// Road heights, or the accelerations measured at masses (m/s², as recorded).
    pub road: wheelvib_wire::Road,
    /// What the output metadata names as the source (`wheelvib.source`).
    pub source: String,
}

/// How far a sample time may stray from the uniform grid of a [`MemoryRecording`], as a
/// share of the period.
pub const MEMORY_TIME_TOLERANCE: f64 = 1e-6;

impl MemoryRecording {
    /// The columns by name, in the order the file readers use.
    fn columns(&self) -> Vec<(String, &[f64])> {
        use wheelvib_wire::Road;
        match &self.road {
            Road::FrontRear { front_m, rear_m } => vec![
                ("front_m".into(), front_m.as_slice()),
                ("rear_m".into(), rear_m.as_slice()),
            ],
            Road::RoadSpeed { road_m, speed_m_s } => {
                let mut v = vec![("road_m".to_string(), road_m.as_slice())];
                if let Some(s) = speed_m_s {
                    v.push(("speed_m_s".into(), s.as_slice()));
                }
                v
            }
            Road::Acceleration { channels } => channels
                .iter()
                .map(|c| (format!("{}_acc_m_s2", c.mass), c.acc_m_s2.as_slice()))
                .collect(),
        }
    }

    /// The sampling period, after checking the times and the columns: lengths, finite
    /// values, strictly increasing and uniform times. The error names the column and row
    /// (rows counted from 1, as in a file without its header).
    pub fn check(&self) -> Result<f64, PipelineError> {
        let bad = |message: String| PipelineError::BadRecording {
            name: self.source.clone(),
            reason: message,
        };
        let n = self.t_s.len();
        if n < 2 {
            return Err(bad(format!(
                "t_s has {n} sample(s): a recording needs at least 2"
            )));
        }
        for (name, col) in self.columns() {
            if col.len() != n {
                return Err(bad(format!(
                    "{name} has {} values, t_s has {n}: every column needs one per time",
                    col.len()
                )));
            }
            if let Some(i) = col.iter().position(|v| !v.is_finite()) {
                return Err(bad(format!(
                    "{name}: row {}: {} is not a finite number",
                    i + 1,
                    col[i]
                )));
            }
        }
        if let Some(i) = self.t_s.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!(
                "t_s: row {}: {} is not a finite time",
                i + 1,
                self.t_s[i]
            )));
        }
        let t0 = self.t_s[0];
        let dt_s = (self.t_s[n - 1] - t0) / (n - 1) as f64;
        if dt_s <= 0.0 {
            return Err(bad("t_s must increase".into()));
        }
        for (i, w) in self.t_s.windows(2).enumerate() {
            if w[1] <= w[0] {
                return Err(bad(format!(
                    "t_s: row {}: {} s does not follow {} s (times must increase)",
                    i + 2,
                    w[1],
                    w[0]
                )));
            }
        }
        for (i, &t) in self.t_s.iter().enumerate() {
            let off = (t - (t0 + i as f64 * dt_s)).abs() / dt_s;
            if off > MEMORY_TIME_TOLERANCE {
                return Err(bad(format!(
                    "t_s: row {}: {t} s is {off:.2e} of a period off the uniform grid of \
                     {dt_s} s from {t0} s (at most {MEMORY_TIME_TOLERANCE:e}): resample the \
                     recording first, or simulate its file, which resamples",
                    i + 1
                )));
            }
        }
        Ok(dt_s)
    }
}

/// Solves a [`MemoryRecording`] into `sink` as stream `id`, ending the stream but leaving the
/// sink open, exactly as [`simulate_stream`] solves a file holding the same samples: in
/// chunks of the readers' size, with an acceleration recording's offsets computed as the
/// file readers compute them (the record mean, or the rest interval's mean, in time order).
/// Nothing reaches the sink for a recording that does not check ([`MemoryRecording::check`]).
pub fn simulate_memory(
    rec: &MemoryRecording,
    id: &StreamId,
    model: Arc<Model>,
    mut stage: StageConfig,
    cancel: Option<&AtomicBool>,
    sink: &mut dyn Sink,
    mut progress: impl FnMut(u64, u64),
) -> Result<SimulateSummary, PipelineError> {
    use wheelvib_wire::{ExcitationChunk, Road};
    let dt_s = rec.check()?;
    match (&rec.road, &stage.drive) {
        (Road::Acceleration { .. }, DriveConfig::Road) => {
            return Err(PipelineError::BadRecording {
                name: rec.source.clone(),
                reason: "accelerations drive the model at a mass: name it (drive=\"seat\", …)"
                    .into(),
            });
        }
        (Road::Acceleration { channels }, DriveConfig::Mass { mass, offset }) => {
            model.driven_at(mass)?;
            let (method, range) = match offset {
                OffsetConfig::Known { .. } => (None, None),
                OffsetConfig::RecordMean => (Some(OffsetConfig::RecordMean), None),
                OffsetConfig::Rest { from_s, to_s } => {
                    let lo = rec.t_s.partition_point(|t| *t < *from_s);
                    let hi = rec.t_s.partition_point(|t| *t <= *to_s);
                    if hi <= lo {
                        return Err(PipelineError::BadRecording {
                            name: rec.source.clone(),
                            reason: format!(
                                "the rest interval {from_s}–{to_s} s holds no sample (the record \
                                 runs {} to {} s)",
                                rec.t_s[0],
                                rec.t_s[rec.t_s.len() - 1]
                            ),
                        });
                    }
                    (Some(offset.clone()), Some(lo..hi))
                }
            };
            if let Some(method) = method {
                let values = channels
                    .iter()
                    .map(|c| {
                        let v = &c.acc_m_s2[range.clone().unwrap_or(0..c.acc_m_s2.len())];
                        let mean = wheelvib_ingest::offset::record_mean(v).unwrap_or(0.0);
                        (c.mass.clone(), mean)
                    })
                    .collect();
                stage.drive = DriveConfig::Mass {
                    mass: mass.clone(),
                    offset: OffsetConfig::Known {
                        method: Box::new(method),
                        values,
                    },
                };
            }
        }
        (_, DriveConfig::Mass { mass, .. }) => {
            return Err(PipelineError::BadRecording {
                name: rec.source.clone(),
                reason: format!(
                    "a road drives the model at the tyres: drop drive=\"{mass}\", or pass the \
                     accelerations measured at {mass}"
                ),
            });
        }
        _ => {
            if matches!(
                &rec.road,
                Road::RoadSpeed {
                    speed_m_s: None,
                    ..
                }
            ) {
                check_road_layout(wheelvib_ingest::Layout::RoadSpeed { speed: false }, &model)?;
            }
        }
    }
    let n = rec.t_s.len();
    let rows = wheelvib_ingest::READ_CHUNK_ROWS;
    let take = |v: &[f64], a: usize, b: usize| v[a..b].to_vec();
    let chunks = (0..n.div_ceil(rows)).map(move |k| {
        let (a, b) = (k * rows, ((k + 1) * rows).min(n));
        let road = match &rec.road {
            Road::FrontRear { front_m, rear_m } => Road::FrontRear {
                front_m: take(front_m, a, b),
                rear_m: take(rear_m, a, b),
            },
            Road::RoadSpeed { road_m, speed_m_s } => Road::RoadSpeed {
                road_m: take(road_m, a, b),
                speed_m_s: speed_m_s.as_ref().map(|s| take(s, a, b)),
            },
            Road::Acceleration { channels } => Road::Acceleration {
                channels: channels
                    .iter()
                    .map(|c| wheelvib_wire::AccelChannel {
                        mass: c.mass.clone(),
                        acc_m_s2: take(&c.acc_m_s2, a, b),
                    })
                    .collect(),
            },
        };
        Ok(Ordered::Chunk(ExcitationChunk {
            t_s: take(&rec.t_s, a, b),
            road,
            gps: None,
        }))
    });
    solve_items(
        chunks,
        n as u64,
        dt_s,
        &rec.source,
        &[],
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
                Output::Exposure(_) | Output::RunningExposure(_) | Output::Spectrum(_) => {}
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
    use wheelvib_wire::{AccelChannel, Road};

    fn stage(drive: DriveConfig) -> StageConfig {
        StageConfig {
            window_s: 0.5,
            initial_state: InitialStateConfig::Equilibrium,
            locations: vec!["seat".into(), "pelvis".into()],
            alarm_locations: vec!["seat".into()],
            alarms: AlarmConfig::default(),
            drive,
            metrics: Default::default(),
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
            t_s: t.clone(),
            road: Road::FrontRear {
                front_m: front,
                rear_m: rear,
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
            t_s: t,
            road: Road::Acceleration {
                channels: vec![AccelChannel {
                    mass: "seat".into(),
                    acc_m_s2: seat,
                }],
            },
            source: "arrays".into(),
        };
        let (a, b) = (run_memory(&rec, drive.clone()), run_file(&path, drive));
        assert_eq!(a.column("pelvis_acc_m_s2"), b.column("pelvis_acc_m_s2"));
        assert_eq!(a.exposure, b.exposure);
    }

    /// Bad arrays are refused naming the column and row, before anything is written.
    #[test]
    fn bad_memory_recordings_name_the_column_and_row() {
        let good: Vec<f64> = (0..100).map(|i| i as f64 / 1000.0).collect();
        let road = |t: Vec<f64>, v: Vec<f64>| MemoryRecording {
            t_s: t,
            road: Road::FrontRear {
                front_m: v.clone(),
                rear_m: vec![0.0; v.len()],
            },
            source: "arrays".into(),
        };
        let mut v = vec![0.0; 100];
        v[41] = f64::NAN;
        let cases = [
            (road(good.clone(), v), "front_m: row 42"),
            (road(good.clone(), vec![0.0; 99]), "front_m has 99 values"),
            (road(vec![0.0], vec![0.0]), "at least 2"),
            (
                {
                    let mut t = good.clone();
                    t[10] = t[9];
                    road(t, vec![0.0; 100])
                },
                "t_s: row 11",
            ),
            (
                {
                    let mut t = good.clone();
                    t[50] += 2e-5;
                    road(t, vec![0.0; 100])
                },
                "off the uniform grid",
            ),
        ];
        for (rec, want) in cases {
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
