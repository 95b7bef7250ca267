//! `wheelvib.Weighting` and `wheelvib.ExposureMeter`: the ISO 2631-1 frequency weightings
//! and the streaming meter of a_w, MTVV, VDV, crest factor and A(8), exactly as the
//! `exposure` table computes them.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use wheelvib_exposure::{ExposureError, ExposureMeter, Weighting, WeightingFilter};

use crate::error;

fn exposure_err(e: ExposureError) -> PyErr {
    error::bad(error::chain(&e))
}

fn weighting(name: &str) -> PyResult<Weighting> {
    name.parse::<Weighting>().map_err(|_| {
        let all: Vec<&str> = Weighting::ALL.iter().map(|w| w.as_str()).collect();
        error::bad(format!(
            "weighting {name:?}: not one of {} (ISO 2631-1 / ISO 8041-1)",
            all.join(", ")
        ))
    })
}

/// A frequency weighting (`"wk"`, `"wd"`, `"wc"`, `"we"`, `"wf"`, `"wb"`) designed for the
/// sampling rate `fs` (Hz), as the exposure metrics apply it.
///
/// `band_limited=True` accepts rates below 2.5 × the upper band limit (a logger at
/// 100–250 Hz) with the band lowered to `fs / 2.5`: such figures are not
/// ISO 8041-conforming (docs/weightings.md).
#[pyclass(name = "Weighting", module = "wheelvib", frozen)]
pub struct PyWeighting {
    w: Weighting,
    fs_hz: f64,
    band_limited: bool,
}

impl PyWeighting {
    fn filter(&self) -> PyResult<WeightingFilter> {
        if self.band_limited {
            WeightingFilter::band_limited(self.w, self.fs_hz)
        } else {
            WeightingFilter::new(self.w, self.fs_hz)
        }
        .map_err(exposure_err)
    }
}

#[pymethods]
impl PyWeighting {
    #[new]
    #[pyo3(signature = (name, fs, band_limited = false))]
    fn new(name: &str, fs: f64, band_limited: bool) -> PyResult<Self> {
        let me = Self {
            w: weighting(name)?,
            fs_hz: fs,
            band_limited,
        };
        me.filter()?;
        Ok(me)
    }

    /// The weighting's name (`"wk"`, …).
    #[getter]
    fn name(&self) -> &'static str {
        self.w.as_str()
    }

    /// The sampling rate it is designed for (Hz).
    #[getter]
    fn fs(&self) -> f64 {
        self.fs_hz
    }

    /// `x` (m/s², sampled at `fs`) weighted, the filter starting at rest: a new array.
    fn apply<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = x.as_slice()?;
        let mut f = self.filter()?;
        let out = py.detach(|| {
            let mut out = vec![0.0; x.len()];
            f.process(x, &mut out);
            out
        });
        Ok(out.into_pyarray(py))
    }

    /// |weighting| of this digital filter at each frequency (Hz).
    fn magnitude<'py>(
        &self,
        py: Python<'py>,
        freq_hz: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = self.filter()?;
        let out: Vec<f64> = freq_hz
            .as_slice()?
            .iter()
            .map(|&v| f.digital_response(v))
            .collect();
        Ok(out.into_pyarray(py))
    }

    /// |weighting| of the analog ISO 8041-1 definition at each frequency (Hz).
    fn analog_magnitude<'py>(
        &self,
        py: Python<'py>,
        freq_hz: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let out: Vec<f64> = freq_hz
            .as_slice()?
            .iter()
            .map(|&v| self.w.analog_magnitude(v))
            .collect();
        Ok(out.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Weighting({:?}, fs={}{})",
            self.w.as_str(),
            self.fs_hz,
            if self.band_limited {
                ", band_limited=True"
            } else {
                ""
            }
        )
    }
}

/// A streaming ISO 2631-1 meter for one channel: push chunks of unweighted acceleration
/// (m/s², at `fs` Hz) in order; read a_w, MTVV, VDV, crest factor and A(8) at any time.
/// The same bits as the `exposure` table's row for the same samples, however they are
/// chunked.
#[pyclass(name = "ExposureMeter", module = "wheelvib")]
pub struct PyExposureMeter {
    meter: ExposureMeter,
}

#[pymethods]
impl PyExposureMeter {
    #[new]
    #[pyo3(signature = (fs, weighting = "wk", band_limited = false))]
    fn new(fs: f64, weighting: &str, band_limited: bool) -> PyResult<Self> {
        let w = self::weighting(weighting)?;
        let meter = if band_limited {
            ExposureMeter::band_limited("python", w, fs)
        } else {
            ExposureMeter::new("python", w, fs)
        }
        .map_err(exposure_err)?;
        Ok(Self { meter })
    }

    /// Adds samples (m/s², unweighted), in time order.
    fn push(&mut self, py: Python<'_>, x: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let x = x.as_slice()?;
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(error::bad(format!(
                "sample {} of the chunk is {}: the meter takes finite accelerations",
                i, x[i]
            )));
        }
        let meter = &mut self.meter;
        py.detach(|| meter.push(x));
        Ok(())
    }

    /// Samples pushed so far.
    #[getter]
    fn samples(&self) -> u64 {
        self.meter.sample_count()
    }

    /// Duration pushed so far (s).
    #[getter]
    fn duration_s(&self) -> f64 {
        self.meter.duration_s()
    }

    /// Weighted r.m.s. a_w (m/s²).
    #[getter]
    fn aw_m_s2(&self) -> f64 {
        self.meter.aw_m_s2()
    }

    /// MTVV: the largest 1 s running r.m.s. (linear average; m/s²).
    #[getter]
    fn mtvv_m_s2(&self) -> f64 {
        self.meter.mtvv_m_s2()
    }

    /// VDV (m/s^1.75).
    #[getter]
    fn vdv_m_s1_75(&self) -> f64 {
        self.meter.vdv_m_s1_75()
    }

    /// Peak |weighted acceleration| over a_w.
    #[getter]
    fn crest_factor(&self) -> f64 {
        self.meter.crest_factor()
    }

    /// Peak |weighted acceleration| (m/s²).
    #[getter]
    fn peak_m_s2(&self) -> f64 {
        self.meter.peak_m_s2()
    }

    /// A(8): the daily exposure if the record were the day's only exposure (m/s²).
    #[getter]
    fn a8_m_s2(&self) -> f64 {
        self.meter.a8_m_s2()
    }

    /// The figures as a dict (the `exposure` table's vertical columns).
    fn result(&self) -> std::collections::BTreeMap<&'static str, f64> {
        [
            ("duration_s", self.meter.duration_s()),
            ("aw_m_s2", self.meter.aw_m_s2()),
            ("mtvv_m_s2", self.meter.mtvv_m_s2()),
            ("vdv_m_s1_75", self.meter.vdv_m_s1_75()),
            ("crest_factor", self.meter.crest_factor()),
            ("a8_m_s2", self.meter.a8_m_s2()),
        ]
        .into_iter()
        .collect()
    }

    /// Starts again with no samples.
    fn reset(&mut self) {
        self.meter.reset();
    }
}
