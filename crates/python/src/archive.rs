//! Archives: the manifest and one recording run as `wheelvib simulate` runs each recording
//! of an archive (the same outputs, skip rule and failure report), which is what each task
//! of `wheelvib.dask.simulate_archive` calls.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use wheelvib_pipeline::batch::{
    BatchProgress, BatchSettings, Outcome, Recording, RecordingReport, check_unique, from_manifest,
    run_batch,
};
use wheelvib_wire::StreamId;

use crate::error;
use crate::settings;

/// The recordings a manifest CSV names (`file,trial,chair[,start_utc][,map]`, relative
/// paths relative to its folder), checked as `wheelvib simulate --manifest` checks them:
/// a list of dicts `file`, `trial`, `chair`, `start_utc`, `map`.
#[pyfunction]
pub fn read_manifest<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let rows = wheelvib_pipeline::batch::read_manifest(&path, |s| {
        wheelvib_analytics::Date::parse(s, "start_utc")
            .map(|_| ())
            .map_err(|e| e.to_string())
    })
    .map_err(error::pipeline)?;
    let recs = from_manifest(rows, &path, None).map_err(error::pipeline)?;
    check_unique(&recs).map_err(error::pipeline)?;
    recs.iter().map(|r| recording_dict(py, r)).collect()
}

fn recording_dict<'py>(py: Python<'py>, r: &Recording) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("file", &r.path)?;
    d.set_item("trial", &r.id.trial)?;
    d.set_item("chair", &r.id.chair)?;
    d.set_item("start_utc", &r.start_utc)?;
    d.set_item("map", &r.map)?;
    Ok(d)
}

fn report_dict<'py>(
    py: Python<'py>,
    rec: &Recording,
    r: &RecordingReport,
) -> PyResult<Bound<'py, PyDict>> {
    let d = recording_dict(py, rec)?;
    d.set_item("status", r.outcome.status_word())?;
    let (samples, windows, alarms) = match &r.outcome {
        Outcome::Done(s) => (Some(s.samples), Some(s.windows), Some(s.alarms)),
        _ => (None, None, None),
    };
    d.set_item("samples", samples)?;
    d.set_item("windows", windows)?;
    d.set_item("alarms", alarms)?;
    d.set_item("seconds", r.seconds)?;
    d.set_item("reason", &r.reason)?;
    let (message, bad_input) = match &r.outcome {
        Outcome::Failed(e) => (Some(error::chain(e)), Some(e.is_bad_input())),
        _ => (None, None),
    };
    d.set_item("error", message)?;
    d.set_item("bad_input", bad_input)?;
    d.set_item(
        "cleared",
        r.cleared.iter().map(|t| t.as_str()).collect::<Vec<_>>(),
    )?;
    d.set_item("notes", &r.notes)?;
    Ok(d)
}

/// Runs one recording of an archive into `out_dir` exactly as `wheelvib simulate` runs
/// each recording of an archive: skipped when its outputs are complete and current
/// (unless `force=True`), otherwise solved and written whole, or nothing written if it
/// fails. Returns its report (`status`: `done`, `up to date` or `FAILED`, with `error`);
/// a failure of this recording is in the report, not raised. Settings shared by every
/// recording (a bad model, drive or table name) raise `ValueError`.
#[pyfunction]
#[pyo3(signature = (file, trial, chair, start_utc = None, map = None, **settings))]
pub fn simulate_recording<'py>(
    py: Python<'py>,
    file: PathBuf,
    trial: &str,
    chair: &str,
    start_utc: Option<String>,
    map: Option<PathBuf>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let empty = PyDict::new(py);
    let kw = settings.unwrap_or(&empty);
    let p = settings::pipeline(kw)?;
    if p.sinks.parquet_dir.is_none() {
        return Err(error::bad("out_dir: the archive's tables go into a folder"));
    }
    let rec = Recording {
        path: file,
        id: StreamId::new(trial, chair).map_err(|e| error::bad(error::chain(&e)))?,
        start_utc,
        map,
        events: None,
    };
    let batch = BatchSettings {
        pipeline: p,
        jobs: 1,
        force: settings::force(kw)?,
        fail_fast: false,
        validate_first: false,
    };
    let recs = [rec];
    let reports = py
        .detach(|| {
            run_batch(
                &recs,
                &batch,
                &AtomicBool::new(false),
                &BatchProgress::default(),
                &|_, _| {},
            )
        })
        .map_err(error::pipeline)?;
    let r = reports
        .first()
        .ok_or_else(|| error::bad("the batch reported nothing for the recording"))?;
    report_dict(py, &recs[0], r)
}

/// Checks settings every recording shares (the model, the drive, the tables, …) as
/// [`simulate_recording`] would, without running anything: `ValueError` naming the bad one.
#[pyfunction]
#[pyo3(signature = (**settings))]
pub fn check_settings(py: Python<'_>, settings: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
    let empty = PyDict::new(py);
    let p = settings::pipeline(settings.unwrap_or(&empty))?;
    let model = crate::model::PyModel::load(p.model.params.clone())?;
    wheelvib_pipeline::stage::StreamProcessor::new(
        model,
        wheelvib_pipeline::runtime::stage_config(&p),
    )
    .map_err(error::pipeline)?;
    Ok(())
}
