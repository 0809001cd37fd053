//! What Python does with a run directory and a single instance: the analyses of `prsm stats`,
//! `prsm sensitivity` and `prsm report`, the yield of a table of rows, `prsm simulate`, and the
//! adapter list. Each is one library call; Python reads the files they write.

use crate::errors::IntoPy;
use crate::spec::Source;
use prsm::analysis::{yield_table, Requirement};
use prsm::backend::BackendKind;
use prsm::output::lock::{Access, RunLock};
use prsm::output::Manifest;
use prsm::simulate::{run_reference, run_rk4, Outcome};
use prsm::sweep::stats::{compute, StatsOptions};
use prsm::sweep::verify::{self, Trust};
use prsm::PrsmError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn trust(unverified: bool) -> Trust {
    if unverified {
        Trust::AsIs
    } else {
        Trust::Verify
    }
}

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
        let notes = verify::instances(&dir, &m, trust(unverified))
            .py_err()?
            .notes;
        let json = serde_json::to_string(&m).expect("a manifest serializes");
        Ok((json, notes))
    })
}

/// `prsm stats`; returns the files written.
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
) -> PyResult<Vec<String>> {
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
            trust: trust(unverified),
        };
        let r = compute(&dir, &opts).py_err()?;
        Ok(r.written.iter().map(|p| p.display().to_string()).collect())
    })
}

/// `prsm sensitivity`; returns the files written.
#[pyfunction]
pub fn sensitivity(
    py: Python<'_>,
    dir: String,
    metrics: Vec<String>,
    second_order: bool,
    resamples: usize,
    chart: bool,
    unverified: bool,
) -> PyResult<Vec<String>> {
    use prsm::sensitivity::{analysis, chart as charts, table, Options};
    py.detach(|| {
        let dir = PathBuf::from(dir);
        let _lock = lock(&dir, Access::Write, "Run.sensitivity").py_err()?;
        let m = Manifest::read(&dir).py_err()?;
        verify::instances(&dir, &m, trust(unverified)).py_err()?;
        let opts = Options {
            metrics,
            second_order,
            resamples,
        };
        let r = analysis::analyze_run(&dir, &opts).py_err()?;
        let mut written = table::write_all(&r, &dir).py_err()?;
        if chart {
            written.extend(charts::write_all(&r, &dir).py_err()?);
        }
        if prsm::report::refresh(&dir).py_err()?.is_some() {
            written.push(prsm::report::REPORT_FILE.to_string());
        }
        Ok(written
            .iter()
            .map(|f| dir.join(f).display().to_string())
            .collect())
    })
}

/// `prsm report`; returns the page's path.
#[pyfunction]
pub fn report(py: Python<'_>, dir: String, unverified: bool) -> PyResult<String> {
    py.detach(|| {
        let dir = PathBuf::from(dir);
        let _lock = lock(&dir, Access::Write, "Run.report").py_err()?;
        let m = Manifest::read(&dir).py_err()?;
        verify::instances(&dir, &m, trust(unverified)).py_err()?;
        Ok(prsm::report::write(&dir).py_err()?.display().to_string())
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
        let out: Outcome = match kind {
            BackendKind::Reference => run_reference(&inst),
            BackendKind::Cpu => run_rk4::<f64>(&inst),
            BackendKind::CpuF32 => run_rk4::<f32>(&inst),
            other => {
                let names: Vec<&str> = BackendKind::ONE_INSTANCE.iter().map(|k| k.name()).collect();
                Err(PrsmError::invalid(
                    "--backend",
                    format!("simulate runs one instance on {}", names.join(", ")),
                    other,
                ))
            }
        }
        .py_err()?;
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
