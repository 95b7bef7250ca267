//! The per-stream processing stage: excitation → solver (per window) → exposure and alarms.
//!
//! Synchronous and free of I/O, so `simulate` (no Zenoh) and `run` (Zenoh) share it and
//! give the same numbers to the last bit. Samples are buffered into windows of
//! `window_s`; the response does not depend on the window length (the solver's
//! per-sample operations are the same however samples are split), only the `windows`
//! table does.
//!
//! Two kinds of excitation (the [`DriveConfig`] of the stage):
//! - **road** (`front_m`/`rear_m` or `road_m` [+ `speed_m_s`]): the full model;
//! - **acceleration at a mass** (`<mass>_acc_m_s2` channels): the drive mass's channel
//!   drives the model cut at that mass ([`Model::driven_at`]); every other channel is a
//!   *measured* channel, written next to the model's prediction and compared per window.
//!   The constant part of every channel (gravity, sensor bias) is removed by subtracting a
//!   constant ([`OffsetConfig`]), never by filtering: the organ links respond far below
//!   1 Hz, where a high-pass filter would distort them.

use std::sync::Arc;

use wheelvib_exposure::{
    Alarm, AlarmConfig, ExposureMeter, ExposureRow, ExposureSource, ExposureTracker,
    RunningExposure, Weighting,
};
use wheelvib_ingest::RecordingKind;
use wheelvib_ingest::offset::MeanAccumulator;
use wheelvib_model::Model;
use wheelvib_solver::{
    InitialState, MeasuredWindow, ResponseChunk, ResponseSchema, RoadDelay, Solver, WindowSummary,
};
use wheelvib_wire::{ExcitationChunk, Road};

use crate::PipelineError;
use crate::config::InitialStateConfig;

mod driven;

/// Settings of a stage, shared by every stream of a run.
#[derive(Debug, Clone)]
pub struct StageConfig {
    /// Window length (s).
    pub window_s: f64,
    /// Initial state of the solver.
    pub initial_state: InitialStateConfig,
    /// Masses that get exposure metrics (rows of the `exposure` table).
    pub locations: Vec<String>,
    /// Of those, the masses whose running VDV and projected A(8) raise alarms. The EU
    /// 2002/44/EC values are defined at the seat interface, so the default is `seat`.
    pub alarm_locations: Vec<String>,
    /// Alarm thresholds.
    pub alarms: AlarmConfig,
    /// What drives the model.
    pub drive: DriveConfig,
}

/// What drives the model.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum DriveConfig {
    /// Road excitation under the tyres: the full model.
    #[default]
    Road,
    /// The measured vertical acceleration of a mass.
    Mass {
        /// The drive mass.
        mass: String,
        /// How the constant part of each channel is removed.
        offset: OffsetConfig,
    },
}

impl DriveConfig {
    /// What this drive makes of a recording of `kind`: `None` for a road recording under the
    /// road drive, the drive mass and offset method for an acceleration recording under a
    /// mass drive. The two mismatches are refused: a road recording with a drive mass
    /// ([`PipelineError::RoadWithDrive`]), an acceleration recording without one
    /// ([`PipelineError::AccelerationWithoutDrive`]).
    pub fn for_recording(
        &self,
        kind: &RecordingKind,
    ) -> Result<Option<(&String, &OffsetConfig)>, PipelineError> {
        match (kind, self) {
            (RecordingKind::Road, DriveConfig::Road) => Ok(None),
            (RecordingKind::Road, DriveConfig::Mass { mass, .. }) => {
                Err(PipelineError::RoadWithDrive {
                    drive: mass.clone(),
                })
            }
            (RecordingKind::Acceleration { columns }, DriveConfig::Road) => {
                Err(PipelineError::AccelerationWithoutDrive {
                    columns: columns.clone(),
                })
            }
            (RecordingKind::Acceleration { .. }, DriveConfig::Mass { mass, offset }) => {
                Ok(Some((mass, offset)))
            }
        }
    }
}

/// How the constant part (gravity, sensor bias) of acceleration channels is removed.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum OffsetConfig {
    /// Each channel's mean over the whole record (the default). A stream is held, and
    /// nothing of it solved, until its end-of-stream marker (bounded by
    /// [`MAX_HELD_SAMPLES`]).
    #[default]
    RecordMean,
    /// Each channel's mean over a rest interval `[from_s, to_s]` of the stream's time axis
    /// (the chair standing still). A stream is held until a sample at or after `to_s`.
    Rest {
        /// Start of the rest interval (s).
        from_s: f64,
        /// End of the rest interval (s).
        to_s: f64,
    },
    /// Known offsets per channel (m/s²), e.g. from a file's validation pass; channels not
    /// listed are refused.
    Known {
        /// How they were computed: [`OffsetConfig::RecordMean`] or [`OffsetConfig::Rest`].
        method: Box<OffsetConfig>,
        /// Per channel (mass name), m/s².
        values: Vec<(String, f64)>,
    },
}

impl OffsetConfig {
    /// The method's name for output metadata (`record_mean`, `rest`, `known`).
    pub fn method(&self) -> &'static str {
        match self {
            OffsetConfig::RecordMean => "record_mean",
            OffsetConfig::Rest { .. } => "rest",
            OffsetConfig::Known { method, .. } => method.method(),
        }
    }
}

/// Samples a stream may hold while its offsets are not yet known (2 h at 1 kHz).
pub const MAX_HELD_SAMPLES: u64 = 7_200_000;

/// What the stage emits, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Response rows of one window.
    Response(ResponseChunk),
    /// The window's summary.
    Window(WindowSummary),
    /// An alarm raised in that window.
    Alarm(wheelvib_exposure::Alarm),
    /// Exposure rows at end of stream.
    Exposure(Vec<ExposureRow>),
    /// Each exposure location's running exposure at the end of a window (after the
    /// window's alarms), in the configured location order: the dashboard's exposure series.
    RunningExposure(Vec<RunningExposure>),
}

struct Running {
    solver: Solver,
    /// Strain alarms, and a meter for every exposure location: the alarm locations
    /// (with their exposure alarms), then the metrics-only ones.
    tracker: ExposureTracker,
    /// Per tracker meter: the index of its mass in the response schema.
    tracker_idx: Vec<usize>,
    /// One meter per measured channel.
    measured_meters: Vec<ExposureMeter>,
    window_rows: usize,
    /// First sample time and sample period: the solver's uniform time axis.
    t0_s: f64,
    dt_s: f64,
    /// Samples solved so far.
    solved: u64,
}

impl Running {
    /// Every exposure location's running exposure, in the configured order.
    fn running(&self, cfg: &StageConfig, t_s: f64) -> Vec<RunningExposure> {
        let daily_s = cfg.alarms.daily_exposure_s;
        cfg.locations
            .iter()
            .filter_map(|l| {
                let meter = self.tracker.meters().iter().find(|m| m.location() == l)?;
                Some(meter.running(t_s, daily_s))
            })
            .collect()
    }
}

/// An acceleration-driven stream's channels and offsets.
struct Driven {
    /// The model cut at the drive mass.
    model: Arc<Model>,
    drive: String,
    offset: OffsetConfig,
    /// Channel names (masses) in the stream's order, fixed by its first chunk.
    channels: Option<Vec<String>>,
    /// Index of the drive channel in `channels`.
    drive_ch: usize,
    /// Per channel, once known.
    offsets: Option<Vec<f64>>,
    /// While the offsets are unknown: what arrived, in order.
    held: Vec<Held>,
    held_samples: u64,
    /// Per channel, the accumulators of the offset being computed.
    acc: Vec<MeanAccumulator>,
}

enum Held {
    Chunk(Vec<f64>, Vec<Vec<f64>>),
    Alarm(Alarm),
}

/// One stream's processing state.
pub struct StreamProcessor {
    model: Arc<Model>,
    cfg: StageConfig,
    delay: Option<RoadDelay>,
    driven: Option<Driven>,
    running: Option<Running>,
    t_s: Vec<f64>,
    /// Front road, or the drive acceleration (offset removed).
    front_m: Vec<f64>,
    /// Rear road, or zeros.
    rear_m: Vec<f64>,
    /// Measured channels (offset removed), parallel to `t_s`.
    measured: Vec<Vec<f64>>,
    samples: u64,
    last_t_s: f64,
    /// A response chunk handed back by the caller ([`StreamProcessor::recycle`]), whose
    /// buffers the next window reuses.
    spare: Option<ResponseChunk>,
}

impl StreamProcessor {
    /// A processor for one stream. The solver starts once the sample period is known
    /// (from the first two samples). Refused here: an exposure location that is not a
    /// mass, a drive mass that cannot drive the model, and (for a driven stage) a
    /// location the driven model does not solve.
    pub fn new(model: Arc<Model>, cfg: StageConfig) -> Result<Self, PipelineError> {
        for loc in cfg.locations.iter().chain(&cfg.alarm_locations) {
            if !model.mass_names().iter().any(|m| m == loc) {
                return Err(PipelineError::UnknownLocation(loc.clone()));
            }
        }
        let driven = match &cfg.drive {
            DriveConfig::Road => None,
            DriveConfig::Mass { mass, offset } => {
                if let OffsetConfig::Rest { from_s, to_s } = offset
                    && !(from_s.is_finite() && to_s.is_finite() && from_s < to_s)
                {
                    return Err(PipelineError::BadRest {
                        from_s: *from_s,
                        to_s: *to_s,
                    });
                }
                let sub = model.driven_at(mass)?;
                let schema = Solver::schema_for(&sub);
                for loc in cfg.locations.iter().chain(&cfg.alarm_locations) {
                    let solved = schema
                        .mass_index(loc)
                        .is_some_and(|i| schema.is_solved(schema.col_acc(i)));
                    if !solved {
                        return Err(PipelineError::UnsolvedLocation {
                            location: loc.clone(),
                            drive: mass.clone(),
                            solved: sub.mass_names().to_vec(),
                        });
                    }
                }
                Some(Driven {
                    model: Arc::new(sub),
                    drive: mass.clone(),
                    offset: offset.clone(),
                    channels: None,
                    drive_ch: 0,
                    offsets: None,
                    held: Vec::new(),
                    held_samples: 0,
                    acc: Vec::new(),
                })
            }
        };
        Ok(Self {
            model,
            cfg,
            delay: None,
            driven,
            running: None,
            t_s: Vec::new(),
            front_m: Vec::new(),
            rear_m: Vec::new(),
            measured: Vec::new(),
            samples: 0,
            last_t_s: f64::NAN,
            spare: None,
        })
    }

    /// Hands back a response chunk this processor emitted, once its consumers are done
    /// with it: the next window is solved into its buffers instead of fresh ones (every
    /// value is overwritten, so the output is the same either way).
    pub fn recycle(&mut self, chunk: ResponseChunk) {
        self.spare = Some(chunk);
    }

    /// Samples accepted so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Time of the last sample accepted (NaN before the first).
    pub fn last_t_s(&self) -> f64 {
        self.last_t_s
    }

    /// The response schema of this stream. For an acceleration-driven stream its measured
    /// columns are known once the first chunk was pushed (before: none).
    pub fn schema(&self) -> Arc<ResponseSchema> {
        match &self.driven {
            None => Arc::new(Solver::schema_for(&self.model)),
            Some(d) => {
                let measured = d
                    .channels
                    .iter()
                    .flatten()
                    .filter(|c| **c != d.drive)
                    .cloned()
                    .collect();
                Arc::new(Solver::schema_for(&d.model).with_measured(measured))
            }
        }
    }

    /// Facts about the stream's input for output metadata, as `(key, value)` pairs: the
    /// drive (`road` or the mass) and, for a driven stream, how the offsets were removed
    /// and their values once known.
    pub fn input_metadata(&self) -> Vec<(String, String)> {
        let Some(d) = &self.driven else {
            return vec![("wheelvib.drive".into(), "road".into())];
        };
        let mut meta = Self::driven_metadata(d);
        if let Some(band_hz) = self.band_limit_hz() {
            meta.extend(band_limit_metadata(band_hz));
        }
        meta
    }

    /// The upper band limit (Hz) the exposure weighting of this stream is lowered to, for
    /// an acceleration-driven stream sampled below 250 Hz (2.5 × Wk's f2) once its rate is
    /// known (two samples); `None` at full band.
    pub fn band_limit_hz(&self) -> Option<f64> {
        self.driven.as_ref()?;
        let dt_s = match &self.running {
            Some(r) => r.dt_s,
            None if self.t_s.len() >= 2 => self.t_s[1] - self.t_s[0],
            None => return None,
        };
        Weighting::Wk.band_limit_hz(1.0 / dt_s)
    }

    fn driven_metadata(d: &Driven) -> Vec<(String, String)> {
        let mut meta = vec![
            ("wheelvib.drive".into(), d.drive.clone()),
            ("wheelvib.offset_method".into(), d.offset.method().into()),
        ];
        let rest = match &d.offset {
            OffsetConfig::Known { method, .. } => method.as_ref(),
            other => other,
        };
        if let OffsetConfig::Rest { from_s, to_s } = rest {
            meta.push((
                "wheelvib.offset_rest_s".into(),
                format!("{from_s:?}:{to_s:?}"),
            ));
        }
        if let (Some(ch), Some(off)) = (&d.channels, &d.offsets) {
            let obj: Vec<String> = ch
                .iter()
                .zip(off)
                .map(|(c, o)| format!("\"{c}\":{o:?}"))
                .collect();
            meta.push((
                "wheelvib.offsets_m_s2".into(),
                format!("{{{}}}", obj.join(",")),
            ));
        }
        meta
    }

    /// True while an acceleration-driven stream is held because its offsets are not yet
    /// known (nothing of it has been solved).
    pub fn holding(&self) -> bool {
        self.driven.as_ref().is_some_and(|d| d.offsets.is_none())
    }

    /// Feeds a chunk; returns whatever whole windows it completed.
    pub fn push(&mut self, chunk: &ExcitationChunk) -> Result<Vec<Output>, PipelineError> {
        if self.driven.is_some() {
            return self.push_driven(chunk);
        }
        let (front, rear) = match &chunk.road {
            Road::FrontRear { front_m, rear_m } => (front_m.clone(), rear_m.clone()),
            Road::RoadSpeed { road_m, speed_m_s } => {
                let geometry = &self.model.params().geometry;
                if speed_m_s.is_none() && geometry.speed_m_s.is_none() {
                    return Err(PipelineError::NoSpeed);
                }
                if self.delay.is_none() {
                    self.delay = Some(RoadDelay::new(geometry.wheelbase_m, geometry.speed_m_s)?);
                }
                let Some(delay) = self.delay.as_mut() else {
                    return Err(PipelineError::NoSpeed);
                };
                delay.push(&chunk.t_s, road_m, speed_m_s.as_deref())?
            }
            Road::Acceleration { channels } => {
                return Err(PipelineError::AccelerationWithoutDrive {
                    columns: channels
                        .iter()
                        .map(|c| format!("{}_acc_m_s2", c.mass))
                        .collect(),
                });
            }
        };
        self.accept(&chunk.t_s, front, rear, Vec::new());
        self.drain(false)
    }

    /// An alarm raised upstream for this stream (an `input_gap`): emitted in order with the
    /// stream's outputs (held with the samples while the stream is held).
    pub fn alarm_in(&mut self, alarm: Alarm) -> Vec<Output> {
        match self.driven.as_mut() {
            Some(d) if d.offsets.is_none() => {
                d.held.push(Held::Alarm(alarm));
                Vec::new()
            }
            _ => vec![Output::Alarm(alarm)],
        }
    }

    fn accept(&mut self, t_s: &[f64], front: Vec<f64>, rear: Vec<f64>, measured: Vec<Vec<f64>>) {
        self.t_s.extend_from_slice(t_s);
        self.front_m.extend(front);
        self.rear_m.extend(rear);
        if self.measured.len() < measured.len() {
            self.measured.resize_with(measured.len(), Vec::new);
        }
        for (buf, m) in self.measured.iter_mut().zip(measured) {
            buf.extend(m);
        }
        self.samples += t_s.len() as u64;
        if let Some(t) = t_s.last() {
            self.last_t_s = *t;
        }
    }

    /// Ends the stream: processes the last partial window and emits exposure rows.
    pub fn finish(&mut self) -> Result<Vec<Output>, PipelineError> {
        let mut out = Vec::new();
        if self.holding() && self.driven.as_ref().is_some_and(|d| !d.held.is_empty()) {
            out.extend(self.release()?);
        }
        out.extend(self.drain(true)?);
        if let Some(r) = &self.running {
            // Rows in the configured location order, then the measured channels.
            let drive = self.driven.as_ref().map(|d| d.drive.as_str());
            let mut rows = r.tracker.rows();
            let order = |row: &ExposureRow| {
                self.cfg
                    .locations
                    .iter()
                    .position(|l| *l == row.location)
                    .unwrap_or(usize::MAX)
            };
            rows.retain(|row| order(row) != usize::MAX);
            rows.sort_by_key(order);
            for row in &mut rows {
                if Some(row.location.as_str()) == drive {
                    row.source = ExposureSource::Measured;
                }
            }
            rows.extend(r.measured_meters.iter().map(|m| ExposureRow {
                source: ExposureSource::Measured,
                ..m.row()
            }));
            out.push(Output::Exposure(rows));
        }
        Ok(out)
    }

    fn start(&mut self) -> Result<(), PipelineError> {
        let dt_s = self.t_s[1] - self.t_s[0];
        let init = match self.cfg.initial_state {
            InitialStateConfig::Equilibrium => InitialState::StaticEquilibrium,
            InitialStateConfig::Rest => InitialState::AtRest,
        };
        let fs_hz = 1.0 / dt_s;
        let schema = self.schema();
        let solver = match &self.driven {
            None => Solver::new(&self.model, dt_s, init)?,
            Some(d) => {
                // Below 2.5 x f2 the exposure weighting is band-limited (see
                // `band_limit_hz`); below this floor nothing meaningful is left.
                let min_hz = Weighting::Wk.min_band_limited_fs_hz();
                if fs_hz < min_hz {
                    return Err(PipelineError::RateTooLow {
                        fs_hz,
                        min_fs_hz: min_hz,
                    });
                }
                Solver::new(&d.model, dt_s, init)?.with_measured(schema.measured.clone())
            }
        };
        let index = |l: &String| schema.mass_index(l);
        let alarm_locs: Vec<&str> = self
            .cfg
            .alarm_locations
            .iter()
            .map(String::as_str)
            .collect();
        // Metrics-only locations: the others whose mass the response has.
        let (metric_locs, metric_idx): (Vec<&str>, Vec<usize>) = self
            .cfg
            .locations
            .iter()
            .filter(|l| !self.cfg.alarm_locations.contains(l))
            .filter_map(|l| Some((l.as_str(), index(l)?)))
            .unzip();
        // An acceleration-driven stream is weighted over the band its rate carries (the
        // full ISO band at and above 250 Hz, the same filters as a road-driven one).
        let tracker = if self.driven.is_some() {
            ExposureTracker::band_limited(&self.cfg.alarms, fs_hz, &alarm_locs, &metric_locs)?
        } else {
            ExposureTracker::with_metric_locations(
                &self.cfg.alarms,
                fs_hz,
                &alarm_locs,
                &metric_locs,
            )?
        };
        let tracker_idx = self
            .cfg
            .alarm_locations
            .iter()
            .filter_map(index)
            .chain(metric_idx)
            .collect();
        let measured_meters = schema
            .measured
            .iter()
            .map(|m| {
                // A three-axis sensor's horizontal channels get ISO 2631-1's Wd, the
                // vertical ones Wk.
                let horizontal = wheelvib_ingest::accel::horizontal_base(m)
                    .is_some_and(|base| self.model.mass_index(base).is_some());
                let w = if horizontal {
                    Weighting::Wd
                } else {
                    Weighting::Wk
                };
                ExposureMeter::band_limited(m, w, fs_hz)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let window_rows = wheelvib_solver::window_rows(self.cfg.window_s, dt_s);
        self.running = Some(Running {
            solver,
            tracker,
            tracker_idx,
            measured_meters,
            window_rows,
            t0_s: self.t_s[0],
            dt_s,
            solved: 0,
        });
        Ok(())
    }

    fn drain(&mut self, all: bool) -> Result<Vec<Output>, PipelineError> {
        let mut out = Vec::new();
        if self.running.is_none() {
            if self.t_s.len() < 2 {
                return Ok(out);
            }
            self.start()?;
        }
        let Some(r) = self.running.as_mut() else {
            return Ok(out);
        };
        let mut start = 0;
        while self.t_s.len() - start >= r.window_rows || (all && start < self.t_s.len()) {
            let end = (start + r.window_rows).min(self.t_s.len());
            // The solver sees a uniform time axis: across a live-input gap (reported as an
            // `input_gap` alarm upstream) it continues from its last state with the next
            // sample. The output keeps the true times.
            let true_t = &self.t_s[start..end];
            let t0 = r.t0_s;
            let dt = r.dt_s;
            let axis: Vec<f64> = (0..true_t.len())
                .map(|k| t0 + (r.solved + k as u64) as f64 * dt)
                .collect();
            let mut chunk = match self.spare.take() {
                Some(c) => c,
                None => ResponseChunk::with_capacity(r.solver.schema(), true_t.len()),
            };
            let mut summary = r.solver.process_into(
                &axis,
                &self.front_m[start..end],
                &self.rear_m[start..end],
                &mut chunk,
            )?;
            r.solved += true_t.len() as u64;
            chunk.columns[ResponseSchema::COL_T].copy_from_slice(true_t);
            let to_true = |t: f64| -> f64 {
                let k = ((t - axis[0]) / dt).round();
                if k.is_finite() && k >= 0.0 && (k as usize) < true_t.len() {
                    true_t[k as usize]
                } else {
                    t
                }
            };
            summary.t_start_s = true_t[0];
            summary.t_end_s = true_t[true_t.len() - 1];
            for t in &mut summary.link_peak_t_s {
                *t = to_true(*t);
            }
            // Measured channels next to the model, and their per-window comparison.
            let schema = chunk.schema.clone();
            for (k, (mass, buf)) in schema.measured.iter().zip(&self.measured).enumerate() {
                let m = &buf[start..end];
                chunk.columns[schema.col_measured(k)].copy_from_slice(m);
                r.measured_meters[k].push(m);
                let model = schema
                    .mass_index(mass)
                    .map(|i| schema.col_acc(i))
                    .filter(|&c| schema.is_solved(c));
                summary.measured.push(match model {
                    Some(c) => MeasuredWindow::of(m, chunk.column(c)),
                    None => MeasuredWindow {
                        model_rms_m_s2: f64::NAN,
                        rms_error: f64::NAN,
                        ..MeasuredWindow::of(m, m)
                    },
                });
            }
            let acc: Vec<&[f64]> = r.tracker_idx.iter().map(|&i| chunk.acc_m_s2(i)).collect();
            let strain = if schema.is_solved(schema.col_strain()) {
                chunk.strain()
            } else {
                &[]
            };
            let alarms = r.tracker.push(chunk.t_s(), &acc, strain)?;
            out.push(Output::Response(chunk));
            out.push(Output::Window(summary));
            out.extend(alarms.into_iter().map(Output::Alarm));
            let t_end_s = true_t[true_t.len() - 1];
            out.push(Output::RunningExposure(r.running(&self.cfg, t_end_s)));
            start = end;
        }
        self.t_s.drain(..start);
        self.front_m.drain(..start);
        self.rear_m.drain(..start);
        for m in &mut self.measured {
            m.drain(..start);
        }
        Ok(out)
    }
}

/// The output metadata of a band-limited stream: the band limit and its note.
fn band_limit_metadata(band_limit_hz: f64) -> [(String, String); 2] {
    [
        (
            wheelvib_sink::BAND_LIMIT_KEY.into(),
            format!("{band_limit_hz:?}"),
        ),
        (
            wheelvib_sink::BAND_LIMIT_NOTE_KEY.into(),
            wheelvib_sink::band_limit_note(band_limit_hz),
        ),
    ]
}

#[cfg(test)]
mod tests;
