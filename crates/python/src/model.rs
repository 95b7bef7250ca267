//! `wheelvib.Model`: the 11-mass model, its modes and its transmissibility.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wheelvib_model::{Model, Params};

use crate::error;

/// The wheelchair–occupant model: the paper's parameters, or a parameter file's.
///
/// `Model(params=None)`: `params` is the path of a parameter file (TOML, as
/// `wheelvib model --print-params` writes it). `Model.from_toml(text)` takes its text.
#[pyclass(name = "Model", module = "wheelvib", frozen)]
pub struct PyModel {
    pub(crate) model: Arc<Model>,
}

impl PyModel {
    /// The model of `params`, built and checked.
    fn from_params(params: Params) -> PyResult<Self> {
        let model = params.build().map_err(|e| error::bad(error::chain(&e)))?;
        Ok(Self {
            model: Arc::new(model),
        })
    }

    /// The model of an optional parameter file.
    pub(crate) fn load(params: Option<PathBuf>) -> PyResult<Arc<Model>> {
        wheelvib_pipeline::load_model(params.as_deref())
            .map(Arc::new)
            .map_err(error::pipeline)
    }
}

#[pymethods]
impl PyModel {
    #[new]
    #[pyo3(signature = (params = None))]
    fn new(params: Option<PathBuf>) -> PyResult<Self> {
        Ok(Self {
            model: Self::load(params)?,
        })
    }

    /// A model from a parameter file's text (TOML).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        let params = Params::from_toml_str(text).map_err(|e| error::bad(error::chain(&e)))?;
        Self::from_params(params)
    }

    /// A copy with link `name`'s stiffness (N/m) and damping (N s/m) replaced (either may
    /// be left as it is).
    #[pyo3(signature = (name, k_n_m = None, c_n_s_m = None))]
    fn with_link(&self, name: &str, k_n_m: Option<f64>, c_n_s_m: Option<f64>) -> PyResult<Self> {
        let p = self.model.params();
        let link = p.link.iter().find(|l| l.name == name).ok_or_else(|| {
            error::bad(format!(
                "link {name:?}: not a link of the model ({})",
                self.model.link_names().join(", ")
            ))
        })?;
        let params = p
            .with_link(
                name,
                k_n_m.unwrap_or(link.k_n_m),
                c_n_s_m.unwrap_or(link.c_n_s_m),
            )
            .map_err(|e| error::bad(error::chain(&e)))?;
        Self::from_params(params)
    }

    /// A copy on a cushion preset: a bundled name (`wheelvib.Model.cushions()`) or a
    /// preset `.toml` file, as `wheelvib cushions --preset` takes it.
    fn with_cushion(&self, preset: &str) -> PyResult<Self> {
        let preset =
            wheelvib_pipeline::cushion::CushionPreset::resolve(preset).map_err(error::pipeline)?;
        let params = preset.apply(self.model.params()).map_err(error::pipeline)?;
        Self::from_params(params)
    }

    /// The bundled cushion presets' names.
    #[staticmethod]
    fn cushions() -> Vec<&'static str> {
        wheelvib_pipeline::cushion::CushionPreset::bundled_names()
    }

    /// The masses, in the model's order (`head`, …, `seat`, …).
    #[getter]
    fn masses(&self) -> Vec<String> {
        self.model.mass_names().to_vec()
    }

    /// The links (spring–damper pairs), in the model's order.
    #[getter]
    fn links(&self) -> Vec<String> {
        self.model.link_names().to_vec()
    }

    /// The parameters as TOML (what `Model.from_toml` reads back).
    fn params_toml(&self) -> PyResult<String> {
        self.model
            .params()
            .to_toml_string()
            .map_err(|e| error::bad(error::chain(&e)))
    }

    /// The eigenvalues of the state matrix, lowest natural frequency first, as a polars
    /// DataFrame: `natural_freq_hz`, `damping_ratio`, `eigenvalue_re` (1/s),
    /// `eigenvalue_im` (rad/s).
    fn modes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let modes = self.model.modes();
        let cols = PyDict::new(py);
        cols.set_item(
            "natural_freq_hz",
            modes.iter().map(|m| m.natural_freq_hz).collect::<Vec<_>>(),
        )?;
        cols.set_item(
            "damping_ratio",
            modes.iter().map(|m| m.damping_ratio).collect::<Vec<_>>(),
        )?;
        cols.set_item(
            "eigenvalue_re",
            modes.iter().map(|m| m.eigenvalue_re).collect::<Vec<_>>(),
        )?;
        cols.set_item(
            "eigenvalue_im",
            modes.iter().map(|m| m.eigenvalue_im).collect::<Vec<_>>(),
        )?;
        py.import("polars")?.call_method1("DataFrame", (cols,))
    }

    /// |acceleration of `num` / acceleration of `den`| at each frequency (Hz), both tyres
    /// on the same road (the paper's Fig. 2 is pelvis over seat), as a NumPy array.
    #[pyo3(signature = (freq_hz, num = "pelvis", den = "seat"))]
    fn transmissibility<'py>(
        &self,
        py: Python<'py>,
        freq_hz: PyReadonlyArray1<'py, f64>,
        num: &str,
        den: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = freq_hz.as_slice()?;
        let model = &self.model;
        let ratio = py
            .detach(|| model.acceleration_ratio(f, num, den))
            .map_err(|e| error::bad(error::chain(&e)))?;
        Ok(ratio.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Model({} masses, {} links)",
            self.model.n(),
            self.model.link_names().len()
        )
    }
}
