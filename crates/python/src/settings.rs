//! The settings `simulate`, `Solver` and the archive functions share, as `wheelvib simulate`
//! takes them on its command line, into a pipeline file ([`PipelineFile`]).

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};
use wheelvib_pipeline::config::{Drive, InitialStateConfig, PipelineFile};

use crate::error;

/// The keys [`pipeline`] accepts (the Python functions' keyword arguments).
const KEYS: [&str; 14] = [
    "params",
    "window_s",
    "at_rest",
    "locations",
    "alarm_locations",
    "alarms",
    "metrics",
    "drive",
    "rest_s",
    "resample_hz",
    "map",
    "tables",
    "out_dir",
    "force",
];

/// A pipeline file from the settings in `kw` (all optional; `wheelvib simulate`'s
/// defaults otherwise). Every value is checked as the CLI checks it; a bad one raises
/// `ValueError` naming the keyword.
pub fn pipeline(kw: &Bound<'_, PyDict>) -> PyResult<PipelineFile> {
    for (k, _) in kw.iter() {
        let k: String = k.extract()?;
        if !KEYS.contains(&k.as_str()) {
            return Err(error::bad(format!(
                "unknown setting {k:?}: the settings are {}",
                KEYS.join(", ")
            )));
        }
    }
    let get = |key: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
        Ok(kw.get_item(key)?.filter(|v| !v.is_none()))
    };
    let named = |key: &'static str| move |e: PyErr| error::bad(format!("{key}: {e}"));
    let mut p =
        PipelineFile::from_toml_str("[source]\nkind = \"replay\"\nfile = \"python\"\n", "python")
            .map_err(error::pipeline)?;
    if let Some(v) = get("params")? {
        p.model.params = Some(v.extract::<PathBuf>().map_err(named("params"))?);
    }
    if let Some(v) = get("window_s")? {
        p.solver.window_s = v.extract().map_err(named("window_s"))?;
    }
    if let Some(v) = get("at_rest")? {
        p.solver.initial_state = if v.extract().map_err(named("at_rest"))? {
            InitialStateConfig::Rest
        } else {
            InitialStateConfig::Equilibrium
        };
    }
    if let Some(v) = get("locations")? {
        p.exposure.locations = v.extract().map_err(named("locations"))?;
    }
    if let Some(v) = get("alarm_locations")? {
        p.exposure.alarm_locations = v.extract().map_err(named("alarm_locations"))?;
    }
    if let Some(v) = get("alarms")? {
        let path: PathBuf = v.extract().map_err(named("alarms"))?;
        let text = std::fs::read_to_string(&path)
            .map_err(|e| error::bad(format!("alarms: cannot read {}: {e}", path.display())))?;
        p.alarms = toml::from_str(&text)
            .map_err(|e| error::bad(format!("alarms: {}: {}", path.display(), e.message())))?;
    }
    if let Some(v) = get("metrics")? {
        let path: PathBuf = v.extract().map_err(named("metrics"))?;
        let text = std::fs::read_to_string(&path)
            .map_err(|e| error::bad(format!("metrics: cannot read {}: {e}", path.display())))?;
        p.apply_metrics_toml(&text, "pass locations= and alarm_locations= instead")
            .map_err(|m| error::bad(format!("metrics {}: {m}", path.display())))?;
    }
    if let Some(v) = get("drive")? {
        let d: String = v.extract().map_err(named("drive"))?;
        p.source.drive = d
            .parse::<Drive>()
            .map_err(|e| error::bad(format!("drive {d:?}: {e}")))?;
    }
    if let Some(v) = get("rest_s")? {
        let (a, b): (f64, f64) = v.extract().map_err(named("rest_s"))?;
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(error::bad(format!(
                "rest_s ({a}, {b}): must be (start, end) in seconds with start < end"
            )));
        }
        p.source.rest_s = Some([a, b]);
    }
    if let Some(v) = get("resample_hz")? {
        p.source.resample_hz = Some(v.extract().map_err(named("resample_hz"))?);
    }
    if let Some(v) = get("map")? {
        p.source.map = Some(v.extract::<PathBuf>().map_err(named("map"))?);
    }
    if let Some(v) = get("tables")? {
        let t: Vec<String> = v.extract().map_err(named("tables"))?;
        p.sinks.parquet_tables = t
            .join(",")
            .parse()
            .map_err(|e: String| error::bad(format!("tables {t:?}: {e}")))?;
    }
    if let Some(v) = get("out_dir")? {
        p.sinks.parquet_dir = Some(v.extract::<PathBuf>().map_err(named("out_dir"))?);
    }
    p.check_settings().map_err(error::pipeline)?;
    if p.source.drive.is_road() && (p.source.rest_s.is_some() || p.source.resample_hz.is_some()) {
        return Err(error::bad(
            "rest_s and resample_hz apply to accelerations: name the mass with drive=",
        ));
    }
    Ok(p)
}

/// Whether `kw` asks to run recordings whose outputs are current too.
pub fn force(kw: &Bound<'_, PyDict>) -> PyResult<bool> {
    Ok(match kw.get_item("force")? {
        Some(v) if !v.is_none() => v.extract()?,
        _ => false,
    })
}
