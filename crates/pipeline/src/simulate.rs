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
    let emit = |sink: &mut dyn Sink,
                outs: Vec<Output>,
                done: &mut SimulateSummary|
     -> Result<(), PipelineError> {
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
    let run = || -> Result<SimulateSummary, PipelineError> {
        for chunk in reader {
            let chunk = chunk?;
            let outs = proc.push(&chunk)?;
            emit(sink, outs, &mut done)?;
            progress(proc.samples(), total);
        }
        let outs = proc.finish()?;
        emit(sink, outs, &mut done)?;
        sink.end_stream(id, true)?;
        Ok(done)
    };
    let result = run();
    match result {
        Ok(done) => {
            sink.finish()?;
            Ok(done)
        }
        Err(e) => {
            // A failed sink has removed its in-progress files; the others complete theirs
            // (the stream marked incomplete), and the message says so.
            let others = match sink.finish() {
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
            Err(match e {
                PipelineError::Sink(e) => PipelineError::SinkStopped {
                    error: wheelvib_sink::error_chain(&e),
                    outputs: others,
                },
                other => other,
            })
        }
    }
}
