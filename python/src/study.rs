//! What Python does with a run directory and a single instance: the analyses of `prsm stats`,
//! `prsm sensitivity` and `prsm report`, the yield of a table of rows, `prsm simulate`, and the
//! adapter list. Each is one library call; Python reads the files they write.

use crate::errors::IntoPy;
use crate::spec::Source;
use prsm::analysis::{yield_table, Requirement};
use prsm::backend::BackendKind;
use prsm::output::lock::{Access, RunLock};
use prsm::output::Manifest;
use prsm::simulate::Outcome;
use prsm::sweep::stats::{compute, StatsOptions};
use prsm::sweep::verify::{self, Trust};
use prsm::PrsmError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Locks a run directory for a command of `what` (`Run.stats`, …): one writer at a time.
fn lock(dir: &Path, access: Access, what: &str) -> prsm::Result<RunLock> {
    // A missing directory is the manifest's error to report, naming what was looked for.
    Manifest::read(dir)?;
    RunLock::acquire(dir, access, &format!("python: {what}"), Duration::ZERO)
}

/// Checks `instances.csv` against the manifest (as every command that reads a run does);
/// returns the manifest as JSON and the check's notes.
#[pyfunction]
pub fn open_run(py: Python<'_>, dir: String, unverified: bool) -> PyResult<(String, Vec<String>)> {
    py.detach(|| {
        let dir = PathBuf::from(dir);
        let _lock = lock(&dir, Access::Read, "prsm.open").py_err()?;
        let m = Manifest::read(&dir).py_err()?;
        let notes = verify::instances(&dir, &m, Trust::unverified(unverified))
            .py_err()?
            .notes;
        let json = serde_json::to_string(&m).expect("a manifest serializes");
        Ok((json, notes))
    })
}

/// `prsm stats`; returns the files written and the check's notes.
#[pyfunction]
#[pyo3(signature = (dir, metrics, by, require, target, tolerance_axis, unverified))]
#[allow(clippy::too_many_arguments)]
pub fn stats(
    py: Python<'_>,
    dir: String,
    metrics: Vec<String>,
    by: Option<Vec<String>>,
    require: Vec<String>,
    target: Option<f64>,
    tolerance_axis: Option<String>,
    unverified: bool,
) -> PyResult<(Vec<String>, Vec<String>)> {
    py.detach(|| {
        let dir = PathBuf::from(dir);
        let _lock = lock(&dir, Access::Write, "Run.stats").py_err()?;
        let opts = StatsOptions {
            metrics,
            by,
            out: None,
            require,
            target,
            tolerance_axis,
            trust: Trust::unverified(unverified),
        };
        let r = compute(&dir, &opts).py_err()?;
        let written = r.written.iter().map(|p| p.display().to_string()).collect();
        Ok((written, r.notes))
    })
}

/// `prsm sensitivity`; returns the files written and the check's notes.
#[pyfunction]
pub fn sensitivity(
    py: Python<'_>,
    dir: String,
    metrics: Vec<String>,
    second_order: bool,
    resamples: usize,
    chart: bool,
    unverified: bool,
) -> PyResult<(Vec<String>, Vec<String>)> {
    py.detach(|| {
        let dir = PathBuf::from(dir);
        let _lock = lock(&dir, Access::Write, "Run.sensitivity").py_err()?;
        let opts = prsm::sensitivity::Options {
            metrics,
            second_order,
            resamples,
        };
        let out =
            prsm::sweep::stats::sensitivity(&dir, &opts, chart, Trust::unverified(unverified))
                .py_err()?;
        let written = out
            .written
            .iter()
            .map(|f| dir.join(f).display().to_string())
            .collect();
        Ok((written, out.notes))
    })
}

/// `prsm report`; returns the page's path and the check's notes.
#[pyfunction]
pub fn report(py: Python<'_>, dir: String, unverified: bool) -> PyResult<(String, Vec<String>)> {
    py.detach(|| {
        let dir = PathBuf::from(dir);
        let _lock = lock(&dir, Access::Write, "Run.report").py_err()?;
        let (page, notes) =
            prsm::sweep::stats::report(&dir, Trust::unverified(unverified)).py_err()?;
        Ok((page.display().to_string(), notes))
    })
}

/// The yield of the rows of `instances` (a CSV with `instance`, `status`, the `by` columns and
/// the metrics required), grouped by `by`, written as `out` (yield.csv's columns).
#[pyfunction]
pub fn yield_of(
    instances: String,
    by: Vec<String>,
    require: Vec<String>,
    out: String,
) -> PyResult<()> {
    let reqs = require
        .iter()
        .map(|r| Requirement::parse_expr(r))
        .collect::<prsm::Result<Vec<_>>>()
        .py_err()?;
    if reqs.is_empty() {
        return Err(PrsmError::invalid(
            "require",
            "needs at least one requirement such as \"delta_max<=2e-5\"",
            "[]",
        ))
        .py_err();
    }
    let rows = yield_table::compute(Path::new(&instances), &by, &reqs).py_err()?;
    yield_table::write(Path::new(&out), &by, &rows).py_err()
}

/// `prsm simulate`: the metrics as JSON (`prsm simulate --json`'s object) and the probe series
/// as (times, channel names, values per channel).
#[pyfunction]
#[allow(clippy::type_complexity)]
pub fn simulate(
    py: Python<'_>,
    text: String,
    name: String,
    base_dir: String,
    draw: u64,
    backend: String,
) -> PyResult<(String, Vec<f64>, Vec<String>, Vec<Vec<f64>>)> {
    py.detach(|| {
        let src = Source {
            text,
            name,
            base_dir: PathBuf::from(base_dir),
            path: None,
        };
        let (spec, _) = src.plan().py_err()?;
        let kind: BackendKind = backend.parse().py_err()?;
        let inst = spec.instance(draw).py_err()?;
        let started = std::time::Instant::now();
        let out: Outcome = prsm::backend::simulate(kind, &inst).py_err()?;
        let mut obj = serde_json::Map::new();
        obj.insert("name".into(), spec.name.clone().into());
        obj.insert("scenario".into(), inst.scenario.name().into());
        obj.insert("backend".into(), kind.name().into());
        obj.insert("draw".into(), draw.into());
        obj.extend(prsm::output::record::metrics(&out.metrics));
        obj.insert("wall_s".into(), started.elapsed().as_secs_f64().into());
        let p = out.probes;
        Ok((
            serde_json::Value::Object(obj).to_string(),
            p.times,
            p.channels.iter().map(|c| c.name().to_string()).collect(),
            p.values,
        ))
    })
}

/// The GPU adapters wgpu finds, as JSON (`prsm info --adapters`).
#[pyfunction]
pub fn adapters(py: Python<'_>) -> String {
    py.detach(|| serde_json::to_string(&prsm::gpu::list_adapters()).expect("adapters serialize"))
}
