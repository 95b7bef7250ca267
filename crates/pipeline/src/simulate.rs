//! `simulate`: one recorded file through the stage into sinks, without Zenoh.

use std::path::Path;
use std::sync::Arc;

use wheelvib_model::Model;
use wheelvib_sink::{Sink, StreamInfo};
use wheelvib_wire::StreamId;

use crate::PipelineError;
use crate::stage::{Output, StageConfig, StreamProcessor};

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
    if summary.layout == (wheelvib_ingest::Layout::RoadSpeed { speed: false })
        && model.params().geometry.speed_m_s.is_none()
    {
        return Err(PipelineError::NoSpeed);
    }
    Ok(())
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
    }
    Ok(())
}

/// Validates `input` completely, then solves it window by window into `sink`.
/// Nothing reaches the sink when validation fails. `progress` gets the samples done so far
/// and the total.
pub fn simulate(
    input: &Path,
    id: &StreamId,
    model: Arc<Model>,
    stage: StageConfig,
    sink: &mut dyn Sink,
    mut progress: impl FnMut(u64, u64),
) -> Result<SimulateSummary, PipelineError> {
    let summary = wheelvib_ingest::validate(input)?;
    check_layout(&summary, &model)?;
    let params_toml = model.params().to_toml_string()?;
    let mut proc = StreamProcessor::new(model, stage)?;
    let reader = wheelvib_ingest::open(input)?;
    sink.begin_stream(&StreamInfo {
        id: id.clone(),
        schema: proc.schema(),
        dt_s: summary.dt_s,
        params_toml,
        source: input.display().to_string(),
    })?;
    let total = summary.rows;
    let mut done = SimulateSummary {
        samples: 0,
        windows: 0,
        alarms: 0,
    };
    let mut emit = |outs: Vec<Output>, done: &mut SimulateSummary| -> Result<(), PipelineError> {
        for o in &outs {
            match o {
                Output::Window(_) => done.windows += 1,
                Output::Alarm(_) => done.alarms += 1,
                Output::Response(c) => done.samples += c.len() as u64,
                Output::Exposure(_) | Output::RunningExposure(_) => {}
            }
            dispatch(sink, id, o)?;
        }
        Ok(())
    };
    for chunk in reader {
        let chunk = chunk?;
        let outs = proc.push(&chunk)?;
        emit(outs, &mut done)?;
        progress(proc.samples(), total);
    }
    let outs = proc.finish()?;
    emit(outs, &mut done)?;
    sink.end_stream(id, true)?;
    sink.finish()?;
    Ok(done)
}
