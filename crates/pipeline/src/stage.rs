//! The per-stream processing stage: road → solver (per window) → exposure and alarms.
//!
//! Synchronous and free of I/O, so `simulate` (no Zenoh) and `run` (Zenoh) share it and
//! give the same numbers to the last bit. Samples are buffered into windows of
//! `window_s`; the response does not depend on the window length (the solver's
//! per-sample operations are the same however samples are split), only the `windows`
//! table does.

use std::sync::Arc;

use wheelvib_exposure::{
    AlarmConfig, ExposureMeter, ExposureRow, ExposureTracker, RunningExposure, Weighting,
};
use wheelvib_model::Model;
use wheelvib_solver::{
    InitialState, ResponseChunk, ResponseSchema, RoadDelay, Solver, WindowSummary,
};
use wheelvib_wire::{ExcitationChunk, Road};

use crate::PipelineError;
use crate::config::InitialStateConfig;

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
}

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
    /// Strain alarms and the alarm locations' meters and exposure alarms.
    tracker: ExposureTracker,
    tracker_idx: Vec<usize>,
    /// Metrics-only locations.
    meters: Vec<(usize, ExposureMeter)>,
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
                let meter = self
                    .tracker
                    .meters()
                    .iter()
                    .chain(self.meters.iter().map(|(_, m)| m))
                    .find(|m| m.location() == l)?;
                Some(meter.running(t_s, daily_s))
            })
            .collect()
    }
}

/// One stream's processing state.
pub struct StreamProcessor {
    model: Arc<Model>,
    cfg: StageConfig,
    delay: Option<RoadDelay>,
    running: Option<Running>,
    t_s: Vec<f64>,
    front_m: Vec<f64>,
    rear_m: Vec<f64>,
    samples: u64,
    last_t_s: f64,
}

impl StreamProcessor {
    /// A processor for one stream. The solver starts once the sample period is known
    /// (from the first two samples).
    pub fn new(model: Arc<Model>, cfg: StageConfig) -> Result<Self, PipelineError> {
        for loc in cfg.locations.iter().chain(&cfg.alarm_locations) {
            if !model.mass_names().iter().any(|m| m == loc) {
                return Err(PipelineError::UnknownLocation(loc.clone()));
            }
        }
        Ok(Self {
            model,
            cfg,
            delay: None,
            running: None,
            t_s: Vec::new(),
            front_m: Vec::new(),
            rear_m: Vec::new(),
            samples: 0,
            last_t_s: f64::NAN,
        })
    }

    /// Samples accepted so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Time of the last sample accepted (NaN before the first).
    pub fn last_t_s(&self) -> f64 {
        self.last_t_s
    }

    /// The response schema of this model.
    pub fn schema(&self) -> Arc<ResponseSchema> {
        Arc::new(ResponseSchema::new(
            self.model.mass_names().to_vec(),
            self.model.link_names().to_vec(),
        ))
    }

    /// Feeds a chunk; returns whatever whole windows it completed.
    pub fn push(&mut self, chunk: &ExcitationChunk) -> Result<Vec<Output>, PipelineError> {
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
        };
        self.t_s.extend_from_slice(&chunk.t_s);
        self.front_m.extend_from_slice(&front);
        self.rear_m.extend_from_slice(&rear);
        self.samples += chunk.t_s.len() as u64;
        if let Some(t) = chunk.t_s.last() {
            self.last_t_s = *t;
        }
        self.drain(false)
    }

    /// Ends the stream: processes the last partial window and emits exposure rows.
    pub fn finish(&mut self) -> Result<Vec<Output>, PipelineError> {
        let mut out = self.drain(true)?;
        if let Some(r) = &self.running {
            // Rows in the configured location order.
            let mut rows = r.tracker.rows();
            rows.extend(r.meters.iter().map(|(_, m)| m.row()));
            let order = |row: &ExposureRow| {
                self.cfg
                    .locations
                    .iter()
                    .position(|l| *l == row.location)
                    .unwrap_or(usize::MAX)
            };
            rows.retain(|row| order(row) != usize::MAX);
            rows.sort_by_key(order);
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
        let solver = Solver::new(&self.model, dt_s, init)?;
        let fs_hz = 1.0 / dt_s;
        let index = |l: &String| self.model.mass_names().iter().position(|m| m == l);
        let alarm_locs: Vec<&str> = self
            .cfg
            .alarm_locations
            .iter()
            .map(String::as_str)
            .collect();
        let tracker = ExposureTracker::new(&self.cfg.alarms, fs_hz, &alarm_locs)?;
        let tracker_idx = self.cfg.alarm_locations.iter().filter_map(index).collect();
        let mut meters = Vec::new();
        for l in self
            .cfg
            .locations
            .iter()
            .filter(|l| !self.cfg.alarm_locations.contains(l))
        {
            if let Some(i) = index(l) {
                meters.push((i, ExposureMeter::new(l, Weighting::Wk, fs_hz)?));
            }
        }
        let window_rows = ((self.cfg.window_s / dt_s).round() as usize).max(1);
        self.running = Some(Running {
            solver,
            tracker,
            tracker_idx,
            meters,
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
            let (mut chunk, mut summary) =
                r.solver
                    .process(&axis, &self.front_m[start..end], &self.rear_m[start..end])?;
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
            let acc: Vec<&[f64]> = r.tracker_idx.iter().map(|&i| chunk.acc_m_s2(i)).collect();
            let alarms = r.tracker.push(chunk.t_s(), &acc, chunk.strain())?;
            for (i, m) in &mut r.meters {
                m.push(chunk.acc_m_s2(*i));
            }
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
        Ok(out)
    }
}
