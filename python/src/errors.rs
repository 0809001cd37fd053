//! The library's errors as the Python exceptions of `prsm._errors`: `SpecError` for what the
//! user got wrong (the CLI's exit code 2), `RunError` for everything else.

use prsm::PrsmError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A CLI option name (`--threads`) as the keyword argument Python takes (`threads`); a spec key
/// (`model.clearance`) stays as it is.
fn keyword(param: &str) -> String {
    match param.strip_prefix("--") {
        Some(option) => option.replace('-', "_"),
        None => param.to_string(),
    }
}

/// Converts `e`. Bad input carries its key, the value given and the rule the value broke (the
/// allowed range or values) as attributes, a spec or clearances file error its path; a
/// failure of a file or a run directory in use (`RunError`) the path involved.
pub fn to_py(e: PrsmError) -> PyErr {
    Python::attach(|py| match build(py, &e) {
        Ok(err) => err,
        Err(import_failed) => import_failed,
    })
}

fn build(py: Python<'_>, e: &PrsmError) -> PyResult<PyErr> {
    let errors = py.import("prsm._errors")?;
    let fields = PyDict::new(py);
    // A run directory in use is no bad input: the same call succeeds once the holder is done.
    let bad_input =
        e.is_user_error() && !e.is_io_failure() && !matches!(e, PrsmError::Locked { .. });
    let class = if bad_input {
        match e {
            PrsmError::InvalidParameter { param, rule, value } => {
                fields.set_item("key", keyword(param))?;
                fields.set_item("value", (!value.is_empty()).then_some(value.as_str()))?;
                fields.set_item("allowed", rule)?;
            }
            PrsmError::Spec { path, .. } | PrsmError::Clearances { path, .. } => {
                fields.set_item("path", path)?;
            }
            PrsmError::Io { path, .. } => fields.set_item("path", path)?,
            _ => {}
        }
        errors.getattr("SpecError")?
    } else {
        match e {
            PrsmError::Io { path, .. }
            | PrsmError::Csv { path, .. }
            | PrsmError::Json { path, .. }
            | PrsmError::Plot { path, .. }
            | PrsmError::DataFile { path, .. } => fields.set_item("path", path)?,
            PrsmError::Locked { dir, .. } => fields.set_item("path", dir)?,
            _ => {}
        }
        errors.getattr("RunError")?
    };
    let message = match e {
        PrsmError::InvalidParameter { param, .. } => {
            e.to_string().replacen(param, &keyword(param), 1)
        }
        _ => e.to_string(),
    };
    let instance = class.call((message,), Some(&fields))?;
    Ok(PyErr::from_value(instance))
}

/// Shorthand: a library result as a Python one.
pub trait IntoPy<T> {
    /// See [`to_py`].
    fn py_err(self) -> PyResult<T>;
}

impl<T> IntoPy<T> for prsm::Result<T> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// A `RunError` with `message`: a failure the library has no error for (a panic).
pub fn run_error(message: &str) -> PyErr {
    Python::attach(|py| {
        match py
            .import("prsm._errors")
            .and_then(|m| m.getattr("RunError"))
            .and_then(|c| c.call1((message,)))
        {
            Ok(instance) => PyErr::from_value(instance),
            Err(import_failed) => import_failed,
        }
    })
}
