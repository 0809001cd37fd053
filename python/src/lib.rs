//! `prsm._prsm`: the native half of the Python package `prsm` (python/prsm/), a thin layer over
//! the prsm library. The public API, its docstrings and the DataFrames are in Python; this
//! module calls the library, with the GIL released while it works, and writes the one thing
//! the library has no call for: the `mode = "points"` sweep table of `prsm.evaluate`.

mod engine;
mod errors;
mod run;
mod spec;
mod study;

use pyo3::prelude::*;

/// The columns of `instances.csv` that hold text, not numbers.
#[pyfunction]
fn text_columns() -> Vec<&'static str> {
    prsm::output::csv::TEXT_COLUMNS.to_vec()
}

/// The files of a run directory's lock, which are no part of the run.
#[pyfunction]
fn lock_files() -> Vec<&'static str> {
    vec![
        prsm::output::lock::LOCK_FILE,
        prsm::output::lease::LEASE_FILE,
    ]
}

#[pymodule]
fn _prsm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(spec::load_spec, m)?)?;
    m.add_function(wrap_pyfunction!(spec::points_spec, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(study::open_run, m)?)?;
    m.add_function(wrap_pyfunction!(study::stats, m)?)?;
    m.add_function(wrap_pyfunction!(study::sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(study::report, m)?)?;
    m.add_function(wrap_pyfunction!(study::yield_of, m)?)?;
    m.add_function(wrap_pyfunction!(study::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(study::adapters, m)?)?;
    m.add_function(wrap_pyfunction!(text_columns, m)?)?;
    m.add_function(wrap_pyfunction!(lock_files, m)?)?;
    Ok(())
}
