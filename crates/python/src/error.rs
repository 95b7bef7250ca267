//! Library errors as Python exceptions: `ValueError` for bad input (what the CLI exits 2
//! for), `RuntimeError` otherwise, each with the CLI's message and its causes.

use pyo3::PyErr;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use wheelvib_pipeline::PipelineError;

/// The message of `e` with its causes, as the CLI prints it.
pub fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    wheelvib_sink::error_chain(e)
}

/// A pipeline error as the CLI would classify it.
pub fn pipeline(e: PipelineError) -> PyErr {
    if e.is_bad_input() {
        PyValueError::new_err(chain(&e))
    } else {
        PyRuntimeError::new_err(chain(&e))
    }
}

/// Bad input, named by the caller.
pub fn bad(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}
