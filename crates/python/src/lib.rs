//! `wheelvib._wheelvib`: the compiled half of the `wheelvib` Python package.
//!
//! A thin layer over the library crates; every number comes from them. The Python half
//! (`python/wheelvib/__init__.py`) turns DataFrames into the arrays these functions take
//! and the Parquet tables they write back into polars DataFrames:
//!
//! - `Model`: the model, its modes and its transmissibility;
//! - `Weighting`, `ExposureMeter`: the ISO 2631-1 weightings and the streaming exposure
//!   meter;
//! - `simulate_arrays`: a recording held in NumPy arrays through the same stage and Parquet
//!   sink as `wheelvib simulate`;
//! - `Solver`: the streaming stage, for a user's own live loop;
//! - `simulate_recording`, `read_manifest`, `check_settings`: one recording of an archive
//!   as `wheelvib simulate` runs it (the Dask tasks), and the manifest.
//!
//! Arrays come in as borrowed NumPy views (no copy of a contiguous float64 array), and the
//! GIL is released while anything is solved or weighted. Errors raise `ValueError` for bad
//! input, with the CLI's message (file, row, column, key, value), and `RuntimeError`
//! otherwise.

// PyO3's macros expand to `unsafe` FFI glue; this crate writes none of its own.
#![allow(unsafe_code)]

use pyo3::prelude::*;

mod archive;
mod error;
mod model;
mod settings;
mod signal;
mod solve;

/// The compiled module.
#[pymodule]
fn _wheelvib(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<model::PyModel>()?;
    m.add_class::<signal::PyWeighting>()?;
    m.add_class::<signal::PyExposureMeter>()?;
    m.add_class::<solve::PySolver>()?;
    m.add_function(wrap_pyfunction!(solve::simulate_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(archive::read_manifest, m)?)?;
    m.add_function(wrap_pyfunction!(archive::simulate_recording, m)?)?;
    m.add_function(wrap_pyfunction!(archive::check_settings, m)?)?;
    Ok(())
}
