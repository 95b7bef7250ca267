//! The per-stream processing stage: road → solver (per window) → exposure and alarms.
//!
//! Synchronous and free of I/O, so `simulate` (no Zenoh) and `run` (Zenoh) share it and
//! give the same numbers to the last bit. Samples are buffered into windows of
//! `window_s`; the response does not depend on the window length (the solver's
//! per-sample operations are the same however samples are split), only the `windows`
//! table does.

use std::sync::Arc;

use wheelvib_exposure::{AlarmConfig, ExposureRow, ExposureTracker};
use wheelvib_model::Model;
use wheelvib_solver::{InitialState, ResponseChunk, ResponseSchema, RoadDelay, Solver, WindowSummary};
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
    /// Masses that get exposure metrics.
    pub locations: Vec<String>,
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
}

struct Running {
    solver: Solver,
    exposure: ExposureTracker,
    location_idx: Vec<usize>,
    window_rows: usize,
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
}

impl StreamProcessor {
    /// A processor for one stream. The solver starts once the sample period is known
    /// (from the first two samples).
    pub fn new(model: Arc<Model>, cfg: StageConfig) -> Result<Self, PipelineError> {
        for loc in &cfg.locations {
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
        })
    }

    /// Samples accepted so far.
    pub fn samples(&self) -> u64 {
        self.samples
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
                let Some(delay) = self.delay.as_mut() else { return Err(PipelineError::NoSpeed) };
                delay.push(&chunk.t_s, road_m, speed_m_s.as_deref())?
            }
        };
        self.t_s.extend_from_slice(&chunk.t_s);
        self.front_m.extend_from_slice(&front);
        self.rear_m.extend_from_slice(&rear);
        self.samples += chunk.t_s.len() as u64;
        self.drain(false)
    }

    /// Ends the stream: processes the last partial window and emits exposure rows.
    pub fn finish(&mut self) -> Result<Vec<Output>, PipelineError> {
        let mut out = self.drain(true)?;
        if let Some(r) = &self.running {
            out.push(Output::Exposure(r.exposure.rows()));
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
        let locs: Vec<&str> = self.cfg.locations.iter().map(String::as_str).collect();
        let exposure = ExposureTracker::new(&self.cfg.alarms, 1.0 / dt_s, &locs)?;
        let location_idx = self
            .cfg
            .locations
            .iter()
            .filter_map(|l| self.model.mass_names().iter().position(|m| m == l))
            .collect();
        let window_rows = ((self.cfg.window_s / dt_s).round() as usize).max(1);
        self.running = Some(Running { solver, exposure, location_idx, window_rows });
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
        let Some(r) = self.running.as_mut() else { return Ok(out) };
        let mut start = 0;
        while self.t_s.len() - start >= r.window_rows || (all && start < self.t_s.len()) {
            let end = (start + r.window_rows).min(self.t_s.len());
            let (chunk, summary) = r.solver.process(
                &self.t_s[start..end],
                &self.front_m[start..end],
                &self.rear_m[start..end],
            )?;
            let acc: Vec<&[f64]> = r.location_idx.iter().map(|&i| chunk.acc_m_s2(i)).collect();
            let alarms = r.exposure.push(chunk.t_s(), &acc, chunk.strain())?;
            out.push(Output::Response(chunk));
            out.push(Output::Window(summary));
            out.extend(alarms.into_iter().map(Output::Alarm));
            start = end;
        }
        self.t_s.drain(..start);
        self.front_m.drain(..start);
        self.rear_m.drain(..start);
        Ok(out)
    }
}
