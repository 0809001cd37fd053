//! `prsm stats` as a library call: a run directory's summary tables, its yield against
//! requirements and the tolerance that meets a yield target, computed and written into the
//! directory. The CLI prints what [`compute`] returns; Python's `Run.stats` reads the files.

use super::verify::{self, Trust};
use crate::analysis::{self, tolerance, yield_table, Requirement, ToleranceRow, YieldRow};
use crate::error::{PrsmError, Result};
use crate::output::{tables, Manifest, Tables};
use crate::suggest::unknown_name;
use std::path::{Path, PathBuf};

/// What to compute; every field's default is what `prsm stats DIR` does.
#[derive(Debug, Clone, Default)]
pub struct StatsOptions {
    /// Metrics to summarise (`--metric`); empty: every metric of the run.
    pub metrics: Vec<String>,
    /// Axes to group by (`--by`); `None`: every grid axis; `Some(vec![])` pools everything.
    pub by: Option<Vec<String>>,
    /// The summary CSV to write (`--out`); `None`: `summary.csv` and the tables beside it, or
    /// `summary_by_<axes>.csv` when `by` or `metrics` is given.
    pub out: Option<PathBuf>,
    /// Requirements such as `dyn_stiffness>=1.2e8` (`--require`); empty: the spec's.
    pub require: Vec<String>,
    /// Yield target of the tolerance allocation (`--target`), in (0, 1).
    pub target: Option<f64>,
    /// Axis the tolerance is allocated on (`--tolerance-axis`); `None`: error_sd, else clearance.
    pub tolerance_axis: Option<String>,
    /// How far `instances.csv` is trusted (`--unverified`: [`Trust::AsIs`]).
    pub trust: Trust,
}

/// The tolerance answers of a yield target.
#[derive(Debug, Clone)]
pub struct ToleranceAnswers {
    /// The axis allocated.
    pub axis: String,
    /// The grouping axes other than `axis`.
    pub others: Vec<String>,
    /// The target.
    pub target: f64,
    /// One answer per group and requirement.
    pub rows: Vec<ToleranceRow>,
}

/// What [`compute`] found and wrote.
#[derive(Debug, Clone)]
pub struct StatsOutcome {
    /// The run's manifest.
    pub manifest: Manifest,
    /// The grouping axes.
    pub by: Vec<String>,
    /// The summary, turning-point and error-ratio tables.
    pub tables: Tables,
    /// The yield table, when there are requirements.
    pub yields: Option<Vec<YieldRow>>,
    /// The tolerance answers, with a target.
    pub tolerance: Option<ToleranceAnswers>,
    /// What the verification of `instances.csv` says the user should know.
    pub notes: Vec<String>,
    /// Files written, in order.
    pub written: Vec<PathBuf>,
}

/// Checks `opts` against the run in `dir`, computes the statistics and writes them. The
/// caller holds the directory's lock.
pub fn compute(dir: &Path, opts: &StatsOptions) -> Result<StatsOutcome> {
    let m = Manifest::read(dir)?;
    let axes = m.axis_names();
    m.check_metrics("--metric", &opts.metrics)?;
    let custom = opts.by.is_some() || !opts.metrics.is_empty();
    let by: Vec<String> = match &opts.by {
        Some(b) => b.iter().filter(|s| !s.is_empty()).cloned().collect(),
        None => m.grid_axes(),
    };
    for b in &by {
        if !axes.contains(b) {
            return Err(unknown_name(
                "--by",
                "axis",
                b,
                axes.iter().map(String::as_str),
            ));
        }
    }
    let given = opts
        .require
        .iter()
        .map(|r| Requirement::parse_expr(r))
        .collect::<Result<Vec<_>>>()?;
    let reqs = analysis::requirements_of(&m, &given)?;
    if let Some(t) = opts.target {
        analysis::check_target(t)?;
        if reqs.is_empty() {
            return Err(PrsmError::invalid(
                "--target",
                "needs requirements: --require METRIC>=VALUE or a [requirements] table in the spec",
                t,
            ));
        }
    } else if let Some(a) = &opts.tolerance_axis {
        return Err(PrsmError::invalid(
            "--tolerance-axis",
            "applies with --target",
            a,
        ));
    }
    let tol_axis = match opts.target {
        Some(_) => Some(analysis::tolerance_axis(
            &m,
            &by,
            opts.tolerance_axis.as_deref(),
        )?),
        None => None,
    };
    let metrics = if opts.metrics.is_empty() {
        m.metrics.clone()
    } else {
        opts.metrics.clone()
    };
    let notes = verify::instances(dir, &m, opts.trust)?.notes;
    let t = tables::compute(&dir.join("instances.csv"), &axes, &by, &metrics)?;
    let mut written = if custom {
        let name = if by.is_empty() {
            "all".to_string()
        } else {
            by.join("+")
        };
        let path = opts
            .out
            .clone()
            .unwrap_or_else(|| dir.join(format!("summary_by_{name}.csv")));
        t.write_summary(&path)?;
        vec![path]
    } else if let Some(path) = &opts.out {
        t.write_summary(path)?;
        vec![path.clone()]
    } else {
        t.write_all(dir)?.into_iter().map(|f| dir.join(f)).collect()
    };
    let (mut yields, mut tolerance) = (None, None);
    if !reqs.is_empty() {
        let rows = yield_table::compute(&dir.join("instances.csv"), &by, &reqs)?;
        let path = dir.join(analysis::YIELD_FILE);
        yield_table::write(&path, &by, &rows)?;
        written.push(path);
        if let (Some(target), Some(axis)) = (opts.target, tol_axis) {
            let answers = tolerance::allocate(&by, &yield_table::combined(&rows), &axis, target);
            let others: Vec<String> = by.iter().filter(|b| **b != axis).cloned().collect();
            let path = dir.join(analysis::TOLERANCE_FILE);
            tolerance::write(&path, &others, &axis, target, &answers)?;
            written.push(path);
            tolerance = Some(ToleranceAnswers {
                axis,
                others,
                target,
                rows: answers,
            });
        }
        yields = Some(rows);
    }
    // A page of the run shows these tables: written again, it does not go stale.
    written.extend(crate::report::refresh(dir)?);
    Ok(StatsOutcome {
        manifest: m,
        by,
        tables: t,
        yields,
        tolerance,
        notes,
        written,
    })
}

/// What [`sensitivity`] found and wrote.
#[derive(Debug)]
pub struct SensitivityOutcome {
    /// The indices or statistics, per cell and metric.
    pub analysis: crate::sensitivity::analysis::RunAnalysis,
    /// What the verification of `instances.csv` says the user should know.
    pub notes: Vec<String>,
    /// Files written (names in the directory), in order.
    pub written: Vec<String>,
}

/// `prsm sensitivity` as a library call: the Sobol' indices or Morris statistics of a sobol or
/// morris run in `dir`, their tables, with `charts` their SVG bar charts, and the run's page
/// refreshed when it has one. The caller holds the directory's lock.
pub fn sensitivity(
    dir: &Path,
    opts: &crate::sensitivity::Options,
    charts: bool,
    trust: Trust,
) -> Result<SensitivityOutcome> {
    use crate::sensitivity::{analysis::analyze_run, chart, table};
    let notes = verify::instances(dir, &Manifest::read(dir)?, trust)?.notes;
    let analysis = analyze_run(dir, opts)?;
    let mut written = table::write_all(&analysis, dir)?;
    if charts {
        written.extend(chart::write_all(&analysis, dir)?);
    }
    if crate::report::refresh(dir)?.is_some() {
        written.push(crate::report::REPORT_FILE.to_string());
    }
    Ok(SensitivityOutcome {
        analysis,
        notes,
        written,
    })
}

/// `prsm report` as a library call: the run in `dir` as one HTML page, after the check of its
/// rows; returns the page's path and the check's notes. The caller holds the directory's lock.
pub fn report(dir: &Path, trust: Trust) -> Result<(PathBuf, Vec<String>)> {
    let notes = verify::instances(dir, &Manifest::read(dir)?, trust)?.notes;
    Ok((crate::report::write(dir)?, notes))
}
