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

use wheelvib_exposure::octave::ThirdOctaveBank;
use wheelvib_exposure::segment::{
    AutoLabel, AutoSegmenter, Segment, SegmentMeters, SegmentRow, SegmentSettings,
};
use wheelvib_exposure::shock::{InjuryCurve, Occupant, ShockTrace, SpinalDoseMeter, spinal_row};
use wheelvib_exposure::triaxial::{self, Axis, AxisFactors};
use wheelvib_exposure::{
    Alarm, AlarmConfig, EnergyMeter, ExposureMeter, ExposureRow, ExposureSource, ExposureTracker,
    RunningExposure, SpectrumRow, Weighting,
};
use wheelvib_ingest::RecordingKind;
use wheelvib_ingest::offset::MeanAccumulator;
use wheelvib_model::Model;
use wheelvib_solver::{
    ColumnSet, InitialState, MeasuredWindow, ResponseChunk, ResponseSchema, RoadDelay, Solver,
    WindowSummary,
};
use wheelvib_wire::{ExcitationChunk, Gps, Road};

use crate::PipelineError;
use crate::config::InitialStateConfig;

mod distance;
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
    /// Axis weightings and factors, and the ISO 2631-5 occupant.
    pub metrics: MetricsConfig,
    /// Segments of the record (events, automatic rest/shock/ride): the `segments` table.
    pub segments: SegmentsConfig,
}

/// What the `segments` table holds (docs/outputs.md, "segments"): per segment and
/// exposure location, the exposure metrics of the samples in it, from the weighting filters
/// that run over the whole record (only the integration restarts at a segment's start).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SegmentsConfig {
    /// Labelled spans, seconds from the stream's first sample (an events file, resolved
    /// against the recording).
    pub events: Vec<Segment>,
    /// Automatic segmentation and its thresholds, and the labels written (`rest`, `shock`,
    /// `ride`: the detector tiles the record with all three; rows of labels not listed are
    /// not written).
    pub auto: Option<(SegmentSettings, Vec<AutoLabel>)>,
    /// Distance segments: cut the record each time the chair has travelled this far (m)
    /// along its GPS fixes (module `distance`); nothing for a stream without GPS.
    pub segment_m: Option<f64>,
}

impl SegmentsConfig {
    /// True when no segment is asked for.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty() && self.auto.is_none() && self.segment_m.is_none()
    }
}

/// What the exposure rows compute beyond the vertical ISO 2631-1 metrics
/// (docs/analytics.md, "Exposure").
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsConfig {
    /// Weighting and `k` of each axis at every location (default: seated, health).
    pub axes: AxisFactors,
    /// Per location, overriding `axes`.
    pub axes_at: Vec<(String, AxisFactors)>,
    /// The ISO 2631-5 occupant (`[occupant]`): without one the seat's row has `Dz` and
    /// `Dzd` only.
    pub occupant: Option<Occupant>,
    /// The Weibull curve of the probability of injury: `[occupant] weibull_alpha`,
    /// `weibull_beta`, or Table C.1's for the occupant's sex (what a pipeline file's
    /// `[occupant]` gives without them). Without a curve `p_injury` is null.
    pub injury_curve: Option<InjuryCurve>,
    /// Whether to compute one-third-octave spectra (`[exposure] spectra`).
    pub spectra: bool,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            axes: AxisFactors::default(),
            axes_at: Vec::new(),
            occupant: None,
            injury_curve: None,
            spectra: true,
        }
    }
}

/// The band range of the `spectra` table (Hz): ISO 2631-1's 0.5–80 Hz, as far as the
/// rate allows.
pub const SPECTRUM_BAND_HZ: (f64, f64) = (0.5, 80.0);

impl MetricsConfig {
    /// The axis settings at `location`.
    pub fn axes_at(&self, location: &str) -> AxisFactors {
        self.axes_at
            .iter()
            .find(|(l, _)| l == location)
            .map_or(self.axes, |(_, f)| *f)
    }
}

/// The mass whose acceleration SEAT divides the seat's by (the frame under the cushion).
pub const SEAT_FRAME_MASS: &str = "suspension";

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
    /// The drive of a pipeline's `[source]`: the road, or a mass with its offset removal
    /// (the record mean, or the rest interval's mean).
    pub fn of_source(source: &crate::config::SourceConfig) -> Self {
        match &source.drive {
            crate::config::Drive::Road => DriveConfig::Road,
            crate::config::Drive::Mass(mass) => DriveConfig::Mass {
                mass: mass.clone(),
                offset: match source.rest_s {
                    Some([from_s, to_s]) => OffsetConfig::Rest { from_s, to_s },
                    None => OffsetConfig::RecordMean,
                },
            },
        }
    }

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
    /// One-third-octave spectra: each window's (after its running exposure), then at
    /// the end of the stream the whole record's (after the exposure rows).
    Spectrum(Vec<wheelvib_exposure::SpectrumRow>),
    /// Rows of the `segments` table: each segment's rows once the stream has passed its
    /// end (events in the order of their start, automatic ones as they are decided).
    Segments(Vec<SegmentRow>),
}

struct Running {
    solver: Solver,
    /// Strain alarms, and a meter for every exposure location: the alarm locations
    /// (with their exposure alarms), then the metrics-only ones.
    tracker: ExposureTracker,
    /// Per tracker meter: what feeds it.
    feed: Vec<Feed>,
    /// One meter per measured channel.
    measured_meters: Vec<ExposureMeter>,
    /// Per energy meter of the tracker: the mass whose acceleration feeds it.
    energy_feed: Vec<usize>,
    /// The tracker's energy meter with Wf on the seat's vertical acceleration (MSDV).
    msdv: Option<usize>,
    /// ISO 2631-5 spinal dose of the seat's vertical acceleration, and its mass index.
    spinal: Option<(SpinalDoseMeter, usize)>,
    /// The tracker's energy meter of the frame under the seat, for SEAT, when the model
    /// solves it and it is no exposure location.
    frame: Option<usize>,
    /// One-third-octave banks of the seat and the measured channels.
    spectra: Vec<SpectrumChannel>,
    /// Windows solved so far.
    windows_done: u64,
    window_rows: usize,
    /// First sample time and sample period: the solver's uniform time axis.
    t0_s: f64,
    dt_s: f64,
    /// Samples solved so far.
    solved: u64,
    /// The `segments` table's meters, if any segment is asked for.
    segments: Option<Segments>,
}

/// A stream's segment meters: the events' and the automatic segmentation's, fed the
/// weighted samples of the tracker's vertical meters.
struct Segments {
    /// The tracker meters (indices) whose weighted samples feed the segments.
    meters: Vec<usize>,
    events: Option<SegmentMeters>,
    auto: Option<(AutoSegmenter, Vec<AutoLabel>)>,
    distance: Option<distance::Distance>,
    /// With a shock channel (the seat's ISO 2631-5 dose): what completes a segment's dose
    /// row, as the exposure row's (occupant, injury curve, daily exposure).
    dose: Option<(Option<Occupant>, Option<InjuryCurve>, f64)>,
}

impl Segments {
    fn push(
        &mut self,
        first: u64,
        weighted: &[&[f64]],
        strain: &[f64],
        gps: Option<(&[f64], &[f64])>,
        shock: Option<&ShockTrace>,
    ) -> Result<Vec<SegmentRow>, PipelineError> {
        let w: Vec<&[f64]> = self.meters.iter().map(|&k| weighted[k]).collect();
        let mut rows = Vec::new();
        if let (Some(d), Some((lat, lon))) = (self.distance.as_mut(), gps) {
            rows.extend(d.push(first, &w, strain, lat, lon)?);
        }
        if let Some(m) = self.events.as_mut() {
            m.push(first, &w)?;
            if !strain.is_empty() {
                m.push_peak(first, strain)?;
            }
        }
        if let Some((a, _)) = self.auto.as_mut() {
            a.push(first, &w)?;
            if !strain.is_empty() {
                a.push_peak(first, strain)?;
            }
        }
        if let Some(t) = shock {
            rows.extend(self.push_shock(t)?);
        }
        if let Some(m) = self.events.as_mut() {
            rows.extend(m.drain_finished());
        }
        if let Some((a, labels)) = self.auto.as_mut() {
            rows.extend(keep_labels(a.drain_finished(), labels));
        }
        self.complete(&mut rows);
        Ok(rows)
    }

    /// Feeds a piece of the seat's shock trace to every segmentation that has the channel;
    /// returns the distance segments it finishes.
    fn push_shock(&mut self, t: &ShockTrace) -> Result<Vec<SegmentRow>, PipelineError> {
        if self.dose.is_none() {
            return Ok(Vec::new());
        }
        if let Some(m) = self.events.as_mut() {
            m.push_shock(t)?;
        }
        if let Some((a, _)) = self.auto.as_mut() {
            a.push_shock(t)?;
        }
        match self.distance.as_mut() {
            Some(d) => d.push_shock(t),
            None => Ok(Vec::new()),
        }
    }

    /// Completes the rows' ISO 2631-5 columns over each segment's duration.
    fn complete(&self, rows: &mut [SegmentRow]) {
        let Some((occupant, curve, daily_s)) = &self.dose else {
            return;
        };
        for row in rows {
            if let Some(sp) = row.spinal.as_mut() {
                *sp = spinal_row(
                    sp.dz_m_s2,
                    sp.applies,
                    row.duration_s,
                    occupant.as_ref(),
                    curve.as_ref(),
                    *daily_s,
                );
            }
        }
    }

    /// Ends the record, with the rest of the shock trace (if any).
    fn finish(mut self, shock: Option<ShockTrace>) -> Result<Vec<SegmentRow>, PipelineError> {
        let mut rows = match &shock {
            Some(t) => self.push_shock(t)?,
            None => Vec::new(),
        };
        if let Some(m) = self.events.take() {
            rows.extend(m.finish());
        }
        if let Some((a, labels)) = self.auto.take() {
            rows.extend(keep_labels(a.finish(), &labels));
        }
        if let Some(d) = self.distance.take() {
            rows.extend(d.finish());
        }
        self.complete(&mut rows);
        Ok(rows)
    }
}

fn keep_labels(rows: Vec<SegmentRow>, labels: &[AutoLabel]) -> impl Iterator<Item = SegmentRow> {
    rows.into_iter()
        .filter(move |r| labels.iter().any(|l| l.as_str() == r.label))
}

impl Running {
    /// The tracker's energy meter `k`, if any.
    fn energy(&self, k: Option<usize>) -> Option<&EnergyMeter> {
        k.and_then(|k| self.tracker.energy_meters().get(k))
    }

    /// Every exposure location's running exposure, in the configured order; each carries
    /// the location's `exposure` row so far.
    fn running(&self, cfg: &StageConfig, drive: Option<&str>, t_s: f64) -> Vec<RunningExposure> {
        let daily_s = cfg.alarms.daily_exposure_s;
        let rows = self.rows(cfg, drive);
        cfg.locations
            .iter()
            .filter_map(|l| {
                let meter = self.tracker.meters().iter().find(|m| m.location() == l)?;
                let row = rows.iter().find(|r| r.location == *l)?.clone();
                Some(RunningExposure {
                    row,
                    ..meter.running(t_s, daily_s)
                })
            })
            .collect()
    }

    /// The `exposure` table's rows so far: the configured locations in order, then the
    /// measured channels (a three-axis sensor's folded into one row), completed.
    fn rows(&self, cfg: &StageConfig, drive: Option<&str>) -> Vec<ExposureRow> {
        let mut rows = self.tracker.rows();
        let order = |row: &ExposureRow| {
            cfg.locations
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
        rows.extend(self.measured_meters.iter().map(|m| ExposureRow {
            source: ExposureSource::Measured,
            ..m.row()
        }));
        self.complete_rows(cfg, rows)
    }

    /// The rows' triaxial columns, and at the seat MSDV, SEAT and the ISO 2631-5 dose.
    fn complete_rows(&self, cfg: &StageConfig, rows: Vec<ExposureRow>) -> Vec<ExposureRow> {
        let r = self;
        let metrics = &cfg.metrics;
        let mut rows = triaxial::fold_rows(rows, |loc| metrics.axes_at(loc));
        let daily_s = cfg.alarms.daily_exposure_s;
        // The frame's a_w for SEAT: a measured frame channel first, else the model's.
        let frame_aw = rows
            .iter()
            .find(|row| row.location == SEAT_FRAME_MASS && row.source == ExposureSource::Measured)
            .or_else(|| rows.iter().find(|row| row.location == SEAT_FRAME_MASS))
            .map(|row| row.aw_m_s2)
            .or_else(|| r.energy(r.frame).map(EnergyMeter::aw_m_s2));
        // The first seat row is the tracker's: the model's seat, or the drive channel.
        if let Some(row) = rows.iter_mut().find(|row| row.location == "seat") {
            if let Some(m) = r.energy(r.msdv) {
                row.msdv_m_s1_5 = Some(m.msdv_m_s1_5());
            }
            row.seat_pct = frame_aw
                .filter(|f| *f > 0.0)
                .map(|f| 100.0 * row.aw_m_s2 / f);
            if let Some((m, _)) = &r.spinal {
                row.spinal = Some(m.row(
                    metrics.occupant.as_ref(),
                    metrics.injury_curve.as_ref(),
                    daily_s,
                ));
            }
        }
        rows
    }
}

/// A one-third-octave bank and the channel it analyses.
struct SpectrumChannel {
    bank: ThirdOctaveBank,
    location: String,
    source: ExposureSource,
    /// The response's mass (the seat) or a measured channel (factor 1).
    feed: Feed,
}

impl SpectrumChannel {
    fn rows(&self, rms: &[f64], window: Option<u64>, t: (f64, f64)) -> Vec<SpectrumRow> {
        self.bank
            .bands()
            .iter()
            .zip(rms)
            .map(|(b, &rms_m_s2)| SpectrumRow {
                location: self.location.clone(),
                source: self.source,
                window,
                t_start_s: t.0,
                t_end_s: t.1,
                band_hz: b.nominal_hz,
                centre_hz: b.centre_hz,
                rms_m_s2,
            })
            .collect()
    }
}

/// What feeds one of the tracker's meters.
#[derive(Debug, Clone, Copy)]
enum Feed {
    /// The response's acceleration of the mass with this index.
    Mass(usize),
    /// Measured channel `k`, multiplied by the factor.
    Measured(usize, f64),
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
    Chunk(Vec<f64>, Vec<Vec<f64>>, Option<Gps>),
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
    /// The GPS columns the stream carries (fixed by its first chunk: none, or `lat_deg`,
    /// `lon_deg` [, `gps_speed_m_s`]), and their values, parallel to `t_s`.
    gps_names: Option<Vec<String>>,
    gps: Vec<Vec<f64>>,
    samples: u64,
    last_t_s: f64,
    /// A response chunk handed back by the caller ([`StreamProcessor::recycle`]), whose
    /// buffers the next window reuses.
    spare: Option<ResponseChunk>,
    /// Compute only the response columns the stage itself reads
    /// ([`StreamProcessor::stage_columns_only`]).
    stage_columns_only: bool,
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
            gps_names: None,
            gps: Vec::new(),
            samples: 0,
            last_t_s: f64::NAN,
            spare: None,
            stage_columns_only: false,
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
    /// Its GPS columns are known once the first chunk was pushed, too.
    pub fn schema(&self) -> Arc<ResponseSchema> {
        let gps = self.gps_names.clone().unwrap_or_default();
        match &self.driven {
            None => Arc::new(Solver::schema_for(&self.model).with_gps(gps)),
            Some(d) => {
                let measured = d
                    .channels
                    .iter()
                    .flatten()
                    .filter(|c| **c != d.drive)
                    .cloned()
                    .collect();
                Arc::new(
                    Solver::schema_for(&d.model)
                        .with_measured(measured)
                        .with_gps(gps),
                )
            }
        }
    }

    /// Facts about the stream's input for output metadata, as `(key, value)` pairs: the
    /// drive (`road` or the mass) and, for a driven stream, how the offsets were removed
    /// and their values once known.
    pub fn input_metadata(&self) -> Vec<(String, String)> {
        let mut meta = match &self.driven {
            None => vec![("wheelvib.drive".into(), "road".into())],
            Some(d) => {
                let mut meta = Self::driven_metadata(d);
                if let Some(band_hz) = self.band_limit_hz() {
                    meta.extend(band_limit_metadata(band_hz));
                }
                meta
            }
        };
        if !self.cfg.segments.is_empty() {
            // The tag names of the events, in order of first appearance.
            let mut tags: Vec<&str> = Vec::new();
            for (name, _) in self.cfg.segments.events.iter().flat_map(|e| &e.tags) {
                if !tags.contains(&name.as_str()) {
                    tags.push(name);
                }
            }
            if self.cfg.segments.segment_m.is_some() {
                for t in distance::TAGS {
                    if !tags.contains(&t) {
                        tags.push(t);
                    }
                }
            }
            meta.push((wheelvib_sink::SEGMENTS_KEY.into(), tags.join(",")));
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
        let delayed;
        let (front, rear): (&[f64], &[f64]) = match &chunk.road {
            Road::FrontRear { front_m, rear_m } => (front_m, rear_m),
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
                delayed = delay.push_rear(&chunk.t_s, road_m, speed_m_s.as_deref())?;
                (road_m, &delayed)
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
        self.accept(&chunk.t_s, front, rear, Vec::new(), chunk.gps.as_ref());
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

    fn accept(
        &mut self,
        t_s: &[f64],
        front: &[f64],
        rear: &[f64],
        measured: Vec<Vec<f64>>,
        gps: Option<&Gps>,
    ) {
        self.accept_gps(t_s.len(), gps);
        self.t_s.extend_from_slice(t_s);
        self.front_m.extend_from_slice(front);
        self.rear_m.extend_from_slice(rear);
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

    /// Buffers `n` samples' GPS: the stream's first chunk fixes its GPS columns; a later
    /// chunk without GPS (or without the speed) gives NaN, GPS on a stream that began
    /// without it is not carried.
    fn accept_gps(&mut self, n: usize, gps: Option<&Gps>) {
        let names = self.gps_names.get_or_insert_with(|| {
            gps.map_or_else(Vec::new, |g| Gps::column_names(g.speed_m_s.is_some()))
        });
        self.gps.resize_with(names.len(), Vec::new);
        for (k, buf) in self.gps.iter_mut().enumerate() {
            let col = gps.and_then(|g| match k {
                0 => Some(g.lat_deg.as_slice()),
                1 => Some(g.lon_deg.as_slice()),
                _ => g.speed_m_s.as_deref(),
            });
            match col {
                Some(c) if c.len() == n => buf.extend_from_slice(c),
                _ => buf.resize(buf.len() + n, f64::NAN),
            }
        }
    }

    /// The solver computes only the response columns this stage reads itself (the
    /// accelerations of the exposure locations, of the energy meters, of the ISO 2631-5 and
    /// spectrum channels and of the measured masses), plus what the window summaries need
    /// (every displacement and link displacement, the strain): for a run whose sinks read
    /// no response chunk (a `--tables` list without `response`, [`wheelvib_sink::Sink::reads_response`]).
    /// Every other solved column of the `Output::Response` chunks is then NaN; every other
    /// output is bit for bit the same. Call before the first sample.
    pub fn stage_columns_only(&mut self) {
        self.stage_columns_only = true;
    }

    /// Ends the stream: processes the last partial window and emits exposure rows.
    pub fn finish(&mut self) -> Result<Vec<Output>, PipelineError> {
        let mut out = Vec::new();
        if self.holding() && self.driven.as_ref().is_some_and(|d| !d.held.is_empty()) {
            out.extend(self.release()?);
        }
        out.extend(self.drain(true)?);
        if let Some(r) = self.running.as_mut()
            && let Some(seg) = r.segments.take()
        {
            let tail = r.spinal.as_mut().map(|(m, _)| m.finish_trace());
            let rows = seg.finish(tail)?;
            if !rows.is_empty() {
                out.push(Output::Segments(rows));
            }
        }
        if let Some(r) = &self.running {
            let drive = self.driven.as_ref().map(|d| d.drive.as_str());
            out.push(Output::Exposure(r.rows(&self.cfg, drive)));
            let t = (r.t0_s, self.last_t_s);
            let spectrum: Vec<SpectrumRow> = r
                .spectra
                .iter()
                .flat_map(|c| c.rows(&c.bank.record_rms(), None, t))
                .collect();
            if !spectrum.is_empty() {
                out.push(Output::Spectrum(spectrum));
            }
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
        }
        .with_gps(schema.gps.clone());
        let index = |l: &str| schema.mass_index(l);
        let metrics = &self.cfg.metrics;
        // Each channel's weighting and k: a three-axis sensor's horizontal channels
        // `<mass>_x`, `<mass>_y` those of the axis at their mass, the others z's.
        let axis_of = |channel: &str| -> (Weighting, f64) {
            match triaxial::horizontal_of(channel) {
                Some((base, axis)) if self.model.mass_index(base).is_some() => {
                    let a = metrics.axes_at(base).axis(axis);
                    (a.weighting, a.k)
                }
                _ => {
                    let a = metrics.axes_at(channel).axis(Axis::Z);
                    (a.weighting, a.k)
                }
            }
        };
        // The tracker's meters: the alarm locations, then the horizontal measured channels
        // of alarm locations (their alarms watch k a_w, the Directive's basis), then the
        // metrics-only locations.
        let mut alarm_locs: Vec<&str> = self
            .cfg
            .alarm_locations
            .iter()
            .map(String::as_str)
            .collect();
        let mut feed: Vec<Feed> = alarm_locs
            .iter()
            .filter_map(|l| index(l))
            .map(Feed::Mass)
            .collect();
        for (k, m) in schema.measured.iter().enumerate() {
            let alarmed = triaxial::horizontal_of(m)
                .is_some_and(|(base, _)| self.cfg.alarm_locations.iter().any(|l| l == base));
            if alarmed {
                let factor = axis_of(m).1;
                feed.push(Feed::Measured(k, factor));
                alarm_locs.push(m.as_str());
            }
        }
        // Metrics-only locations: the others whose mass the response has.
        let (metric_locs, metric_idx): (Vec<&str>, Vec<usize>) = self
            .cfg
            .locations
            .iter()
            .filter(|l| !self.cfg.alarm_locations.contains(l))
            .filter_map(|l| Some((l.as_str(), index(l)?)))
            .unzip();
        feed.extend(metric_idx.into_iter().map(Feed::Mass));
        // An acceleration-driven stream is weighted over the band its rate carries (the
        // full ISO band at and above 250 Hz, the same filters as a road-driven one).
        let tracker = ExposureTracker::with_weightings(
            &self.cfg.alarms,
            fs_hz,
            &alarm_locs,
            &metric_locs,
            self.driven.is_some(),
            &|loc| axis_of(loc).0,
        )?;
        let measured_meters = schema
            .measured
            .iter()
            .map(|m| ExposureMeter::band_limited(m, axis_of(m).0, fs_hz))
            .collect::<Result<Vec<_>, _>>()?;
        let solved = |mass: &str| index(mass).filter(|&i| schema.is_solved(schema.col_acc(i)));
        let seat = solved("seat");
        // MSDV's Wf on the seat and SEAT's frame meter run in the tracker's filter lanes:
        // each is the index of its energy meter, fed by the mass beside it.
        let mut energy = Vec::new();
        let mut energy_feed = Vec::new();
        let mut add_energy =
            |w: Weighting, mass: Option<usize>| -> Result<Option<usize>, PipelineError> {
                let Some(i) = mass else { return Ok(None) };
                energy.push(EnergyMeter::band_limited(w, fs_hz)?);
                energy_feed.push(i);
                Ok(Some(energy.len() - 1))
            };
        let msdv = add_energy(Weighting::Wf, seat)?;
        let frame_mass = solved(SEAT_FRAME_MASS)
            .filter(|_| !self.cfg.locations.iter().any(|l| l == SEAT_FRAME_MASS));
        let frame = add_energy(axis_of(SEAT_FRAME_MASS).0, frame_mass)?;
        let tracker = tracker.with_energy_meters(energy);
        // ISO 2631-5 needs 200 Hz and up: a slower record has no spinal dose.
        // With segments, its trace gives each segment's dose.
        let traced = !self.cfg.segments.is_empty();
        let spinal = seat.and_then(|i| SpinalDoseMeter::new(fs_hz).ok().map(|m| (m, i)));
        let spinal = spinal.map(|(m, i)| (if traced { m.with_trace() } else { m }, i));
        // Spectra of the seat (the model's, or the drive's) and of every measured channel;
        // none where the rate carries no band of the range.
        let mut spectra = Vec::new();
        if metrics.spectra {
            let (lo, hi) = SPECTRUM_BAND_HZ;
            let drive = self.driven.as_ref().map(|d| d.drive.as_str());
            let seat_source = if drive == Some("seat") {
                ExposureSource::Measured
            } else {
                ExposureSource::Model
            };
            let channels =
                seat.map(|i| ("seat".to_string(), seat_source, Feed::Mass(i)))
                    .into_iter()
                    .chain(schema.measured.iter().enumerate().map(|(k, m)| {
                        (m.clone(), ExposureSource::Measured, Feed::Measured(k, 1.0))
                    }));
            for (location, source, feed) in channels {
                if let Ok(bank) = ThirdOctaveBank::new(fs_hz, lo, hi) {
                    spectra.push(SpectrumChannel {
                        bank,
                        location,
                        source,
                        feed,
                    });
                }
            }
        }
        let segments = if self.cfg.segments.is_empty() {
            None
        } else {
            // The vertical meters (a mass's own acceleration), in the tracker's order.
            let (meters, names): (Vec<usize>, Vec<&str>) = feed
                .iter()
                .zip(tracker.meters())
                .enumerate()
                .filter(|(_, (f, _))| matches!(f, Feed::Mass(_)))
                .map(|(k, (_, m))| (k, m.location()))
                .unzip();
            let strain = schema.is_solved(schema.col_strain());
            // The seat's ISO 2631-5 dose per segment, where the record has one.
            let shock = (spinal.is_some() && names.contains(&"seat")).then_some("seat");
            let events = if self.cfg.segments.events.is_empty() {
                None
            } else {
                let m = SegmentMeters::new(self.cfg.segments.events.clone(), fs_hz, &names)?;
                let m = if strain { m.with_peak_channel() } else { m };
                Some(match shock {
                    Some(loc) => m.with_shock_channel(loc)?,
                    None => m,
                })
            };
            let auto = match &self.cfg.segments.auto {
                None => None,
                Some((settings, labels)) => {
                    // Detected on the seat where it is an exposure location, else on the
                    // first location.
                    let detect = names
                        .iter()
                        .find(|n| **n == "seat")
                        .or(names.first())
                        .copied()
                        .unwrap_or("seat");
                    let a = AutoSegmenter::new(settings, fs_hz, &names, detect)?;
                    let a = if strain { a.with_peak_channel() } else { a };
                    let a = match shock {
                        Some(loc) => a.with_shock_channel(loc)?,
                        None => a,
                    };
                    Some((a, labels.clone()))
                }
            };
            // Distance segments need positions: a stream without GPS has none.
            let distance = match self.cfg.segments.segment_m {
                Some(step_m) if schema.gps.len() >= 2 => Some(distance::Distance::new(
                    step_m, fs_hz, &names, strain, shock,
                )?),
                _ => None,
            };
            let dose = shock.map(|_| {
                (
                    metrics.occupant,
                    metrics.injury_curve,
                    self.cfg.alarms.daily_exposure_s,
                )
            });
            Some(Segments {
                meters,
                events,
                auto,
                distance,
                dose,
            })
        };
        let mut solver = solver;
        if self.stage_columns_only {
            let sch = solver.schema();
            let mut set = ColumnSet::none(&sch);
            let masses = feed
                .iter()
                .filter_map(|f| match *f {
                    Feed::Mass(i) => Some(i),
                    Feed::Measured(..) => None,
                })
                .chain(energy_feed.iter().copied())
                .chain(spinal.as_ref().map(|(_, i)| *i))
                .chain(spectra.iter().filter_map(|c| match c.feed {
                    Feed::Mass(i) => Some(i),
                    Feed::Measured(..) => None,
                }))
                .chain(sch.measured.iter().filter_map(|m| sch.mass_index(m)));
            for i in masses {
                set.insert(sch.col_acc(i));
            }
            solver.set_columns(&set);
        }
        let window_rows = wheelvib_solver::window_rows(self.cfg.window_s, dt_s);
        self.running = Some(Running {
            solver,
            tracker,
            feed,
            measured_meters,
            energy_feed,
            msdv,
            spinal,
            frame,
            spectra,
            windows_done: 0,
            window_rows,
            t0_s: self.t_s[0],
            dt_s,
            solved: 0,
            segments,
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
            for (k, g) in self.gps.iter().enumerate() {
                chunk.columns[schema.col_gps(k)].copy_from_slice(&g[start..end]);
            }
            // Scaled copies of the measured channels whose alarms the tracker watches.
            let scaled: Vec<Vec<f64>> = r
                .feed
                .iter()
                .filter_map(|f| match *f {
                    Feed::Measured(k, factor) => Some(
                        self.measured[k][start..end]
                            .iter()
                            .map(|a| factor * a)
                            .collect(),
                    ),
                    Feed::Mass(_) => None,
                })
                .collect();
            let mut scaled_iter = scaled.iter();
            let acc: Vec<&[f64]> = r
                .feed
                .iter()
                .filter_map(|f| match *f {
                    Feed::Mass(i) => Some(chunk.acc_m_s2(i)),
                    Feed::Measured(..) => scaled_iter.next().map(Vec::as_slice),
                })
                .collect();
            let shock = match r.spinal.as_mut() {
                Some((m, i)) => {
                    m.push(chunk.acc_m_s2(*i));
                    // The trace feeds the segments' doses (empty without segments).
                    Some(m.take_trace())
                }
                None => None,
            };
            let energy: Vec<&[f64]> = r.energy_feed.iter().map(|&i| chunk.acc_m_s2(i)).collect();
            let strain = if schema.is_solved(schema.col_strain()) {
                chunk.strain()
            } else {
                &[]
            };
            let alarms = r
                .tracker
                .push_with_energy(chunk.t_s(), &acc, &energy, strain)?;
            let segment_rows = match r.segments.as_mut() {
                Some(seg) => {
                    let first = r.solved - true_t.len() as u64;
                    let gps = match self.gps.as_slice() {
                        [lat, lon, ..] => Some((&lat[start..end], &lon[start..end])),
                        _ => None,
                    };
                    seg.push(
                        first,
                        &r.tracker.last_weighted(),
                        strain,
                        gps,
                        shock.as_ref(),
                    )?
                }
                None => Vec::new(),
            };
            let mut spectrum = Vec::new();
            let t_window = (true_t[0], true_t[true_t.len() - 1]);
            for c in &mut r.spectra {
                match c.feed {
                    Feed::Mass(i) => c.bank.process(chunk.acc_m_s2(i)),
                    Feed::Measured(k, _) => c.bank.process(&self.measured[k][start..end]),
                }
                let rms = c.bank.take_window();
                spectrum.extend(c.rows(&rms, Some(r.windows_done), t_window));
            }
            r.windows_done += 1;
            out.push(Output::Response(chunk));
            out.push(Output::Window(summary));
            out.extend(alarms.into_iter().map(Output::Alarm));
            let t_end_s = true_t[true_t.len() - 1];
            let drive = self.driven.as_ref().map(|d| d.drive.as_str());
            out.push(Output::RunningExposure(
                r.running(&self.cfg, drive, t_end_s),
            ));
            if !spectrum.is_empty() {
                out.push(Output::Spectrum(spectrum));
            }
            if !segment_rows.is_empty() {
                out.push(Output::Segments(segment_rows));
            }
            start = end;
        }
        self.t_s.drain(..start);
        self.front_m.drain(..start);
        self.rear_m.drain(..start);
        for m in self.measured.iter_mut().chain(&mut self.gps) {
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
