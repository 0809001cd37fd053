//! `prsm reproduce`: the seed paper's cases (docs/model.md §8) run from ready presets, with our
//! numbers computed from the CSV files and set side by side with the seed's statements.
//!
//! - [`case`]: the [`PaperCase`] trait a case implements and the [`Case`] handle naming it;
//! - [`cases`]: one file per case (preset, `--quick` reduction, claims, analysis, plots) and
//!   the registry [`CASES`];
//! - [`analysis`], [`table`], [`preset`]: what the cases share (findings and verdict rules,
//!   reading the CSV files, editing a preset);
//! - [`report`]: `report.json`; [`readme`](mod@readme): the results directory's README.
//!
//! Everything a case reports is read from what the run wrote (`instances.csv`, `summary.csv`,
//! `turning_points.csv`, `error_ratio.csv`, `probes.csv`), never the in-memory outcomes, so the
//! README states exactly what the committed CSV files hold.

pub mod analysis;
pub mod case;
pub mod cases;
pub mod preset;
pub mod readme;
pub mod report;
pub mod table;

pub use analysis::{Analysis, Claim, StatedChange, Statement, PERCENT_MARGIN};
pub use case::{Case, PaperCase, QUICK_VALIDATION_SAMPLE};
pub use cases::{initial_oscillation, CASES};
pub use readme::{readme, reports_in};
pub use report::{CaseReport, Finding, PlotRecord, ValidationBrief, Verdict};

use crate::batch::Engine;
use crate::error::Result;
use crate::progress::ProgressSink;
use crate::spec::Spec;
use crate::sweep::{execute, prepare, Plan, RunOptions, DEFAULT_TOLERANCE};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// How to reproduce.
#[derive(Debug, Clone)]
pub struct Options {
    /// Results directory; case `c` goes to `out/c/`.
    pub out: PathBuf,
    /// Run the `--quick` reductions.
    pub quick: bool,
    /// Instances validated against the reference per case (`None`: the case's default).
    pub validate: Option<u64>,
    /// Tolerance of the validation (relative difference).
    pub tolerance: f64,
}

impl Options {
    /// Full presets into `out`, default validation.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Options {
            out: out.into(),
            quick: false,
            validate: None,
            tolerance: DEFAULT_TOLERANCE,
        }
    }
}

/// Runs one case into `opts.out/<case>/` (replacing an earlier run there), analyses it, writes
/// its plots and `report.json`. `progress` receives the run's progress.
pub fn run_case(
    case: Case,
    opts: &Options,
    engine: &dyn Engine,
    progress: &dyn ProgressSink,
) -> Result<CaseReport> {
    let t0 = Instant::now();
    let text = case.spec_text(opts.quick)?;
    let spec = case.spec(opts.quick)?;
    let plan = Plan::new(&spec)?;
    let dir = opts.out.join(case.name());
    let mut ro = RunOptions::new(&dir);
    ro.force = true;
    ro.validate = Some(
        opts.validate
            .unwrap_or_else(|| case.validation_sample(opts.quick)),
    )
    .filter(|n| *n > 0);
    ro.tolerance = opts.tolerance;
    let prepared = prepare(plan, ro, engine)?;
    let run = execute(prepared, engine, &AtomicBool::new(false), progress)?;
    let spec_path = dir.join("spec.toml");
    crate::output::atomic::write(&spec_path, &text)?;
    let analysis = analyse(case, &dir, &spec)?;
    let m = &run.manifest;
    let validation = run.validation.as_ref().map(|v| ValidationBrief {
        instances: v.instances.clone(),
        tolerance: v.tolerance,
        metrics: v
            .metrics
            .iter()
            .map(|d| (d.metric.clone(), d.compared, d.max_rel_diff, d.pass))
            .collect(),
        worst_instances: v.metrics.iter().map(|d| d.worst_instance).collect(),
        cells: v
            .cells
            .iter()
            .map(|c| {
                (
                    c.metric.clone(),
                    c.cell_instance,
                    c.rel_diff,
                    c.allowed,
                    c.pass,
                )
            })
            .collect(),
        status_mismatches: v.status_mismatches.len(),
        pass: v.pass,
        backend_s: v.backend_s,
        reference_s: v.reference_s,
    });
    let report = CaseReport {
        case,
        title: case.title().into(),
        quick: opts.quick,
        prsm_version: env!("CARGO_PKG_VERSION").into(),
        backend: m.backend.clone(),
        adapter: m.adapter.clone(),
        instances: m.completed,
        status_counts: m.status_counts.clone(),
        reruns: m.reruns,
        instance_steps: m.timings.instance_steps,
        simulate_s: m.timings.simulate_s,
        wall_s: t0.elapsed().as_secs_f64(),
        validation,
        numerical_errors: numerical_errors(&dir)?,
        numerical_target: m.numerical.as_ref().map(|n| n.target),
        fewest_period_steps: fewest_period_steps(&dir, &spec)?,
        findings: analysis.findings,
        numbers: analysis.numbers,
        plots: analysis.plots,
        notes: analysis.notes,
    };
    report.write(&dir)?;
    Ok(report)
}

/// The error check's bars of a run directory, per metric, from its summary.csv: the largest
/// numerical error of any cell, and how many of the cells are sensitive.
fn numerical_errors(dir: &Path) -> Result<Vec<(String, f64, u64, u64)>> {
    let t = crate::plot::Table::read(&dir.join("summary.csv"))?;
    let (Some(mc), Some(ec), Some(sc)) = (
        t.column("metric"),
        t.column("numerical_error"),
        t.column("sensitive"),
    ) else {
        return Ok(vec![]);
    };
    let mut out: Vec<(String, f64, u64, u64)> = Vec::new();
    for r in &t.rows {
        let i = match out.iter().position(|o| o.0 == r[mc]) {
            Some(i) => i,
            None => {
                out.push((r[mc].clone(), f64::NAN, 0, 0));
                out.len() - 1
            }
        };
        let e: f64 = r[ec].parse().unwrap_or(f64::NAN);
        let o = &mut out[i];
        if e.is_finite() {
            o.1 = if o.1.is_nan() { e } else { o.1.max(e) };
        }
        o.2 += u64::from(r[sc].trim() == "true");
        o.3 += 1;
    }
    Ok(out)
}

/// The coarsest time resolution a harmonic run used, from its instances.csv: (load frequency,
/// steps per load period) of the instance with the fewest steps per period (`None` for a speed
/// run or a run without finite rows). The frequency is the `frequency` column where it is an
/// axis, else the spec's.
fn fewest_period_steps(dir: &Path, spec: &Spec) -> Result<Option<(f64, f64)>> {
    let crate::scenario::Scenario::Harmonic(h) = spec.scenario() else {
        return Ok(None);
    };
    let file = "instances.csv";
    let t = crate::plot::Table::read(&dir.join(file))?;
    let dc = table::col(&t, "dt", file)?;
    let fc = t.column("frequency");
    Ok(t.rows
        .iter()
        .map(|r| {
            let f = fc.map_or(h.frequency, |c| table::num(r, c));
            (f, 1.0 / (f * table::num(r, dc)))
        })
        .filter(|p| p.1.is_finite())
        .min_by(|p, q| p.1.total_cmp(&q.1)))
}

/// Analyses the run directory `dir` of `case` (run from `spec`) and writes its plots there.
pub fn analyse(case: Case, dir: &Path, spec: &Spec) -> Result<Analysis> {
    case.analyse(dir, spec)
}

/// Writes `out/README.md` from every case report found under `out`.
pub fn write_readme(out: &Path) -> Result<PathBuf> {
    let reports = reports_in(out)?;
    let path = out.join("README.md");
    crate::output::atomic::write(&path, readme(&reports))?;
    Ok(path)
}
