//! `simulate` on arrays and the streaming `Solver`: the stage of `wheelvib simulate` and of
//! a live pipeline, fed from NumPy arrays.

use std::sync::Arc;

use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use wheelvib_model::Model;
use wheelvib_pipeline::stage::{DriveConfig, OffsetConfig, Output, StreamProcessor};
use wheelvib_pipeline::{MemoryRecording, MemoryRoad, PipelineError};
use wheelvib_sink::{FanOut, Sink};
use wheelvib_wire::{ExcitationChunk, StreamId};

use crate::error;
use crate::model::PyModel;
use crate::settings;

/// The excitation columns of a recording, by their canonical names: `front_m` + `rear_m`,
/// `road_m` (+ `speed_m_s`), or `<mass>_acc_m_s2` per measured mass.
fn road<'a>(columns: &'a [(String, &'a [f64])]) -> PyResult<MemoryRoad<'a>> {
    let find = |name: &str| columns.iter().find(|(n, _)| n == name).map(|(_, v)| *v);
    let accel: Vec<(String, &[f64])> = columns
        .iter()
        .filter_map(|(n, v)| Some((n.strip_suffix("_acc_m_s2")?.to_string(), *v)))
        .collect();
    let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
    let layout = match (find("front_m"), find("rear_m"), find("road_m")) {
        (Some(front_m), Some(rear_m), None) if accel.is_empty() => {
            MemoryRoad::FrontRear { front_m, rear_m }
        }
        (None, None, Some(road_m)) if accel.is_empty() => MemoryRoad::RoadSpeed {
            road_m,
            speed_m_s: find("speed_m_s"),
        },
        (None, None, None) if !accel.is_empty() => MemoryRoad::Acceleration { channels: accel },
        _ => {
            return Err(error::bad(format!(
                "columns {names:?}: give front_m and rear_m, or road_m (and speed_m_s), or \
                 <mass>_acc_m_s2 (or _acc_g) per measured mass, with t_s"
            )));
        }
    };
    let known: usize = match &layout {
        MemoryRoad::FrontRear { .. } => 2,
        MemoryRoad::RoadSpeed { speed_m_s, .. } => 1 + usize::from(speed_m_s.is_some()),
        MemoryRoad::Acceleration { channels } => channels.len(),
    };
    if known != columns.len() {
        return Err(error::bad(format!(
            "columns {names:?}: a recording is either a road or accelerations, not both"
        )));
    }
    Ok(layout)
}

/// Solves one recording held in arrays into Parquet tables under `out_dir` (the layout
/// `wheelvib simulate` writes), as `wheelvib simulate` would solve a file with the same
/// samples. Returns the counts (`samples`, `windows`, `alarms`).
#[pyfunction]
#[pyo3(signature = (t_s, columns, trial, chair, model = None, **settings))]
pub fn simulate_arrays<'py>(
    py: Python<'py>,
    t_s: PyReadonlyArray1<'py, f64>,
    columns: Vec<(String, PyReadonlyArray1<'py, f64>)>,
    trial: &str,
    chair: &str,
    model: Option<PyRef<'py, PyModel>>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let empty = PyDict::new(py);
    let p = settings::pipeline(settings.unwrap_or(&empty))?;
    if p.sinks.parquet_dir.is_none() {
        return Err(error::bad(
            "out_dir: simulate writes its tables into a folder",
        ));
    }
    let id = StreamId::new(trial, chair).map_err(|e| error::bad(error::chain(&e)))?;
    let model = match model {
        Some(m) if p.model.params.is_none() => m.model.clone(),
        Some(_) => return Err(error::bad("give model= or params=, not both")),
        None => PyModel::load(p.model.params.clone())?,
    };
    let stage = wheelvib_pipeline::runtime::stage_config(&p);
    let t = t_s.as_slice()?;
    let slices: Vec<(String, &[f64])> = columns
        .iter()
        .map(|(n, a)| Ok((n.clone(), a.as_slice()?)))
        .collect::<PyResult<_>>()?;
    let rec = MemoryRecording {
        t_s: t,
        road: road(&slices)?,
        source: format!("python arrays ({trial}/{chair})"),
    };
    let done = py.detach(|| -> Result<_, PipelineError> {
        let mut fan = FanOut::new();
        for (s, policy) in wheelvib_pipeline::runtime::build_sink_list(&p.sinks, &p.alarms, None)? {
            fan.add(s, policy);
        }
        let result =
            wheelvib_pipeline::simulate_memory(&rec, &id, model, stage, None, &mut fan, |_, _| {});
        let finished = fan.finish();
        match (result, finished) {
            (Ok(done), Ok(_)) => Ok(done),
            (Ok(_), Err(e)) => Err(e.into()),
            (Err(e), finished) => Err(wheelvib_pipeline::sink_stopped(e, finished)),
        }
    });
    let done = done.map_err(error::pipeline)?;
    let out = PyDict::new(py);
    out.set_item("samples", done.samples)?;
    out.set_item("windows", done.windows)?;
    out.set_item("alarms", done.alarms)?;
    Ok(out)
}

/// The streaming stage: push chunks of a recording in time order (as a live pipeline
/// receives them) and get back the response rows, window summaries, alarms and, at the
/// end, the exposure rows, as `wheelvib run` computes them.
///
/// `Solver(model=None, drive=None, offsets=None, **settings)`: `drive` names the mass the
/// accelerations are measured at (default: a road). An acceleration stream's offsets are
/// its record mean unless `rest_s=(a, b)` or `offsets={"seat": 9.81, …}` (m/s²) are given:
/// with the record mean nothing is solved before `finish()` (the mean needs the whole
/// record), with a rest interval nothing before its end.
#[pyclass(name = "Solver", module = "wheelvib", unsendable)]
pub struct PySolver {
    proc: StreamProcessor,
    model: Arc<Model>,
    finished: bool,
}

impl PySolver {
    /// The outputs as Python values: `response` (dict of column → NumPy array),
    /// `windows`, `alarms`, `exposure` (lists of dicts).
    fn outputs<'py>(&mut self, py: Python<'py>, outs: Vec<Output>) -> PyResult<Bound<'py, PyDict>> {
        let schema = self.proc.schema();
        let mut response: Vec<Vec<f64>> = vec![Vec::new(); schema.columns.len()];
        let windows = PyList::empty(py);
        let alarms = PyList::empty(py);
        let exposure = PyList::empty(py);
        let json = py.import("json")?;
        let links = self.model.link_names().to_vec();
        for o in outs {
            match o {
                Output::Response(c) => {
                    for (dst, src) in response.iter_mut().zip(&c.columns) {
                        dst.extend_from_slice(src);
                    }
                    self.proc.recycle(c);
                }
                Output::Window(w) => {
                    let d = PyDict::new(py);
                    d.set_item("window", w.window)?;
                    d.set_item("t_start_s", w.t_start_s)?;
                    d.set_item("t_end_s", w.t_end_s)?;
                    d.set_item("abdomen_pelvis_peak_strain", w.abdomen_pelvis_peak_strain)?;
                    for (name, v) in links.iter().zip(&w.link_peak_rel_m) {
                        d.set_item(format!("{name}_peak_rel_m"), v)?;
                    }
                    windows.append(d)?;
                }
                Output::Alarm(a) => {
                    let text =
                        serde_json::to_string(&a).map_err(|e| error::bad(format!("alarm: {e}")))?;
                    alarms.append(json.call_method1("loads", (text,))?)?;
                }
                Output::Exposure(rows) => {
                    for r in rows {
                        let text = serde_json::to_string(&r)
                            .map_err(|e| error::bad(format!("exposure row: {e}")))?;
                        exposure.append(json.call_method1("loads", (text,))?)?;
                    }
                }
                Output::RunningExposure(_) | Output::Spectrum(_) | Output::Segments(_) => {}
            }
        }
        let cols = PyDict::new(py);
        for (name, v) in schema.columns.iter().zip(response) {
            cols.set_item(name, v.into_pyarray(py))?;
        }
        let out = PyDict::new(py);
        out.set_item("response", cols)?;
        out.set_item("windows", windows)?;
        out.set_item("alarms", alarms)?;
        out.set_item("exposure", exposure)?;
        Ok(out)
    }
}

#[pymethods]
impl PySolver {
    #[new]
    #[pyo3(signature = (model = None, offsets = None, **settings))]
    fn new(
        py: Python<'_>,
        model: Option<PyRef<'_, PyModel>>,
        offsets: Option<Vec<(String, f64)>>,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let empty = PyDict::new(py);
        let p = settings::pipeline(settings.unwrap_or(&empty))?;
        let model = match model {
            Some(m) => m.model.clone(),
            None => PyModel::load(p.model.params.clone())?,
        };
        let mut stage = wheelvib_pipeline::runtime::stage_config(&p);
        if let (Some(values), DriveConfig::Mass { mass, offset }) = (offsets, &stage.drive) {
            stage.drive = DriveConfig::Mass {
                mass: mass.clone(),
                offset: OffsetConfig::Known {
                    method: Box::new(offset.clone()),
                    values,
                },
            };
        }
        let proc = StreamProcessor::new(model.clone(), stage).map_err(error::pipeline)?;
        Ok(Self {
            proc,
            model,
            finished: false,
        })
    }

    /// The response table's columns, in order.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.proc.schema().columns.clone()
    }

    /// Samples solved so far.
    #[getter]
    fn samples(&self) -> u64 {
        self.proc.samples()
    }

    /// Pushes the next chunk: `t_s` (uniform, continuing the previous chunk) and its
    /// columns (`front_m`/`rear_m`, `road_m`, or `<mass>_acc_m_s2`). Returns what the stage
    /// emitted: `response` (dict of column → array), `windows`, `alarms`, `exposure`.
    fn push<'py>(
        &mut self,
        py: Python<'py>,
        t_s: PyReadonlyArray1<'py, f64>,
        columns: Vec<(String, PyReadonlyArray1<'py, f64>)>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if self.finished {
            return Err(error::bad("the solver is finished: make a new one"));
        }
        let slices: Vec<(String, &[f64])> = columns
            .iter()
            .map(|(n, a)| Ok((n.clone(), a.as_slice()?)))
            .collect::<PyResult<_>>()?;
        let t = t_s.as_slice()?;
        for (name, v) in &slices {
            if v.len() != t.len() {
                return Err(error::bad(format!(
                    "{name} has {} values, t_s has {}",
                    v.len(),
                    t.len()
                )));
            }
        }
        let road = road(&slices)?.slice(0, t.len());
        let chunk = ExcitationChunk {
            t_s: t.to_vec(),
            road,
            gps: None,
        };
        let outs = self.proc.push(&chunk).map_err(error::pipeline)?;
        self.outputs(py, outs)
    }

    /// Ends the stream: solves what is held (an acceleration stream waiting for its
    /// record mean) and returns the last outputs with the exposure rows.
    fn finish<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if self.finished {
            return Err(error::bad("the solver is already finished"));
        }
        self.finished = true;
        let outs = self.proc.finish().map_err(error::pipeline)?;
        self.outputs(py, outs)
    }
}
