//! From outputs to indices: one cell's outputs in design row order, or a whole run directory.
//!
//! # Instances that did not finish well
//!
//! An evaluation is usable when its status enters the statistics (`ok`, `step_limited` after its
//! dt/2 re-run, as in `summary.csv`) and its value is finite. Any other (failed, diverged,
//! non-finite, or missing from an incomplete run) drops its whole group: the base point with
//! all its k + 2 (2k + 2) evaluations for Sobol', the trajectory with its k + 1 for Morris. The
//! estimators then run on the complete groups only, so every index is computed from matched
//! A, B and A_B^(i) rows and no estimator mixes rows of different base points. The dropped
//! groups and the unusable evaluations are counted per cell and metric and reported. A dropped
//! group is not random when failures cluster in a region of the factor space: the indices then
//! describe the space without that region, which the report says by its counts.

use super::bootstrap::{intervals, Interval};
use super::design::{self, Design, Method};
use super::estimators::SobolOutputs;
use super::morris::Effects;
use crate::error::{PrsmError, Result};
use crate::output::manifest::Manifest;
use crate::stats::counts_in_statistics;
use std::collections::BTreeMap;
use std::path::Path;

/// How to analyse.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Metrics to analyse (empty: every metric of the run).
    pub metrics: Vec<String>,
    /// Compute second-order indices (Sobol' designs with `second_order = true`).
    pub second_order: bool,
    /// Bootstrap resamples per interval (0: no intervals).
    pub resamples: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            metrics: Vec::new(),
            second_order: false,
            resamples: super::bootstrap::DEFAULT_RESAMPLES,
        }
    }
}

/// The statistics of one factor.
#[derive(Debug, Clone, PartialEq)]
pub enum FactorResult {
    /// Sobol' indices.
    Sobol {
        /// First-order index.
        s1: f64,
        /// Its interval.
        s1_ci: Interval,
        /// Total index.
        st: f64,
        /// Its interval.
        st_ci: Interval,
    },
    /// Morris statistics (in metric units per unit of the factor's probability scale).
    Morris {
        /// Mean effect.
        mu: f64,
        /// Its interval.
        mu_ci: Interval,
        /// Mean absolute effect.
        mu_star: f64,
        /// Its interval.
        mu_star_ci: Interval,
        /// Standard deviation of the effects.
        sigma: f64,
        /// Its interval.
        sigma_ci: Interval,
    },
}

impl FactorResult {
    /// The importance the table sorts by: ST (Sobol'), μ* (Morris).
    pub fn importance(&self) -> f64 {
        match self {
            FactorResult::Sobol { st, .. } => *st,
            FactorResult::Morris { mu_star, .. } => *mu_star,
        }
    }
}

/// A second-order index.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// First factor (design order).
    pub i: usize,
    /// Second factor.
    pub j: usize,
    /// S2_ij.
    pub s2: f64,
    /// Its interval.
    pub ci: Interval,
}

/// The analysis of one metric in one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricResult {
    /// Metric.
    pub metric: String,
    /// Groups (base points, trajectories) used.
    pub used: u64,
    /// Groups dropped for an unusable evaluation.
    pub dropped: u64,
    /// Unusable evaluations (bad status, non-finite value, missing).
    pub unusable: u64,
    /// Per factor, in design order.
    pub factors: Vec<FactorResult>,
    /// Second-order indices, when asked for.
    pub pairs: Vec<PairResult>,
}

/// One cell's analyses.
#[derive(Debug, Clone, PartialEq)]
pub struct CellResult {
    /// Cell index.
    pub cell: u64,
    /// Values of the grid axes, as written in instances.csv.
    pub key: Vec<String>,
    /// Per metric.
    pub metrics: Vec<MetricResult>,
}

/// A run directory's analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct RunAnalysis {
    /// The design.
    pub design: Design,
    /// Grid axis names (the cell keys).
    pub grid_axes: Vec<String>,
    /// Per cell.
    pub cells: Vec<CellResult>,
    /// Instances per status, over the rows read.
    pub status_counts: BTreeMap<String, u64>,
    /// Run state (`complete` unless interrupted).
    pub state: String,
}

/// Analyses one metric of one cell: `y` holds the outputs of the design's rows in row order,
/// NaN for an unusable evaluation (its group is dropped, module docs). Intervals come from
/// `resamples` bootstrap resamples of the groups drawn from `seed`.
pub fn analyze_outputs(
    design: &Design,
    metric: &str,
    y: &[f64],
    second_order: bool,
    resamples: usize,
    seed: u64,
) -> MetricResult {
    assert_eq!(y.len() as u64, design.rows(), "one output per design row");
    let block = design.block_len() as usize;
    let k = design.k();
    let mut kept: Vec<usize> = Vec::new();
    for (g, rows) in y.chunks(block).enumerate() {
        if rows.iter().all(|v| v.is_finite()) {
            kept.push(g);
        }
    }
    let unusable = y.iter().filter(|v| !v.is_finite()).count() as u64;
    let used = kept.len();
    let mut out = MetricResult {
        metric: metric.to_string(),
        used: used as u64,
        dropped: design.groups() - used as u64,
        unusable,
        factors: Vec::new(),
        pairs: Vec::new(),
    };
    match design.method {
        Method::Sobol {
            second_order: has_ba,
            ..
        } => {
            let rows: Vec<f64> = kept
                .iter()
                .flat_map(|&g| y[g * block..(g + 1) * block].iter().copied())
                .collect();
            let o = SobolOutputs::from_rows(&rows, k, has_ba);
            let want_s2 = second_order && has_ba;
            let flat = |pick: Option<&[usize]>| {
                let s = o.indices(pick);
                let mut v = s.s1;
                v.extend(s.st);
                if let (true, Some(s2)) = (want_s2, s.s2) {
                    for i in 0..k {
                        v.extend(s2[i][i + 1..].iter().copied());
                    }
                }
                v
            };
            let point = flat(None);
            let ci = intervals(used, point.len(), resamples, seed, |p| flat(Some(p)));
            out.factors = (0..k)
                .map(|i| FactorResult::Sobol {
                    s1: point[i],
                    s1_ci: ci[i],
                    st: point[k + i],
                    st_ci: ci[k + i],
                })
                .collect();
            let mut at = 2 * k;
            if want_s2 {
                for i in 0..k {
                    for j in i + 1..k {
                        out.pairs.push(PairResult {
                            i,
                            j,
                            s2: point[at],
                            ci: ci[at],
                        });
                        at += 1;
                    }
                }
            }
        }
        Method::Morris { .. } => {
            let ts: Vec<u64> = kept.iter().map(|&g| g as u64).collect();
            let ys: Vec<Vec<f64>> = kept
                .iter()
                .map(|&g| y[g * block..(g + 1) * block].to_vec())
                .collect();
            let e = Effects::new(design, &ts, &ys);
            let flat = |pick: Option<&[usize]>| {
                let s = e.stats(pick);
                let mut v: Vec<f64> = s.iter().map(|s| s.mu).collect();
                v.extend(s.iter().map(|s| s.mu_star));
                v.extend(s.iter().map(|s| s.sigma));
                v
            };
            let point = if used > 0 {
                flat(None)
            } else {
                vec![f64::NAN; 3 * k]
            };
            let ci = intervals(used, point.len(), resamples, seed, |p| flat(Some(p)));
            out.factors = (0..k)
                .map(|i| FactorResult::Morris {
                    mu: point[i],
                    mu_ci: ci[i],
                    mu_star: point[k + i],
                    mu_star_ci: ci[k + i],
                    sigma: point[2 * k + i],
                    sigma_ci: ci[2 * k + i],
                })
                .collect();
        }
    }
    out
}

fn user(param: impl Into<String>, rule: impl Into<String>, value: impl ToString) -> PrsmError {
    PrsmError::invalid(param, rule, value)
}

/// The design a run directory's manifest describes, checked against its row count.
pub fn design_of(dir: &Path, m: &Manifest) -> Result<Design> {
    let at = dir.display().to_string();
    if m.mode != "sobol" && m.mode != "morris" {
        return Err(user(
            at,
            format!(
                "is a mode = \"{}\" run; prsm sensitivity needs a run of mode = \"sobol\" or \"morris\"",
                m.mode
            ),
            &m.mode,
        ));
    }
    let table: toml::Table =
        serde_json::from_value(m.sweep.clone()).map_err(|e| PrsmError::DataFile {
            path: dir.join("manifest.json").display().to_string(),
            message: format!("its sweep table does not read back: {e}"),
        })?;
    let random: Vec<&str> = m
        .axes
        .iter()
        .filter(|a| a.kind == "random")
        .map(|a| a.key.as_str())
        .collect();
    let d = design::from_sweep(&table, &m.mode, &random, m.seed)?
        .expect("a sobol or morris sweep has a design");
    if d.rows() != m.samples || m.draws != 1 {
        return Err(PrsmError::DataFile {
            path: dir.join("manifest.json").display().to_string(),
            message: format!(
                "records {} rows per cell and {} draws; its sweep table gives {} rows and 1 draw",
                m.samples,
                m.draws,
                d.rows()
            ),
        });
    }
    Ok(d)
}

/// Analyses the run directory `dir` (its `manifest.json` and `instances.csv`).
pub fn analyze_run(dir: &Path, opts: &Options) -> Result<RunAnalysis> {
    let m = Manifest::read(dir)?;
    let design = design_of(dir, &m)?;
    if m.shard.count > 1 {
        return Err(user(
            dir.display().to_string(),
            format!(
                "is shard {} of {}: merge the shards first (prsm merge), the estimators need every row of a base point",
                m.shard.index, m.shard.count
            ),
            m.shard.count,
        ));
    }
    m.check_metrics("--metric", &opts.metrics)?;
    if opts.second_order
        && !matches!(
            design.method,
            Method::Sobol {
                second_order: true,
                ..
            }
        )
    {
        return Err(user(
            "--second-order",
            "needs a run of mode = \"sobol\" with second_order = true in [sweep] (its design has the B_A blocks)",
            dir.display(),
        ));
    }
    let metrics: Vec<String> = if opts.metrics.is_empty() {
        m.metrics.clone()
    } else {
        opts.metrics.clone()
    };
    let grid_axes = m.grid_axes();
    let rows = design.rows();
    let path = dir.join("instances.csv");
    let mut r = csv::Reader::from_path(&path).map_err(|e| PrsmError::csv(&path, e))?;
    let header = r.headers().map_err(|e| PrsmError::csv(&path, e))?.clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| PrsmError::DataFile {
                path: path.display().to_string(),
                message: format!("has no `{name}` column"),
            })
    };
    let id_col = col("instance")?;
    let status_col = col("status")?;
    let metric_cols = metrics.iter().map(|x| col(x)).collect::<Result<Vec<_>>>()?;
    let grid_cols = grid_axes
        .iter()
        .map(|x| col(x))
        .collect::<Result<Vec<_>>>()?;
    let cells = m.cells as usize;
    let mut y = vec![vec![vec![f64::NAN; rows as usize]; metrics.len()]; cells];
    let mut keys: Vec<Option<Vec<String>>> = vec![None; cells];
    let mut status_counts: BTreeMap<String, u64> = BTreeMap::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| PrsmError::csv(&path, e))?;
        let bad = |what: &str| PrsmError::DataFile {
            path: path.display().to_string(),
            message: format!("line {}: {what}", line + 2),
        };
        let id: u64 = rec[id_col]
            .parse()
            .map_err(|_| bad("instance is not an integer"))?;
        let (cell, row) = ((id / rows) as usize, (id % rows) as usize);
        if cell >= cells {
            return Err(bad("instance id beyond the sweep"));
        }
        let status = &rec[status_col];
        *status_counts.entry(status.to_string()).or_default() += 1;
        if keys[cell].is_none() {
            keys[cell] = Some(grid_cols.iter().map(|&c| rec[c].to_string()).collect());
        }
        if !counts_in_statistics(status) {
            continue;
        }
        for (slot, &c) in y[cell].iter_mut().zip(&metric_cols) {
            // An unparsable value is as unusable as a NaN.
            slot[row] = rec[c].parse::<f64>().unwrap_or(f64::NAN);
        }
    }
    let results = y
        .into_iter()
        .enumerate()
        .filter_map(|(c, per_metric)| {
            let key = keys[c].clone()?;
            let metrics = metrics
                .iter()
                .zip(per_metric)
                .map(|(name, ym)| {
                    analyze_outputs(
                        &design,
                        name,
                        &ym,
                        opts.second_order,
                        opts.resamples,
                        design.bootstrap_seed(c as u64, name),
                    )
                })
                .collect();
            Some(CellResult {
                cell: c as u64,
                key,
                metrics,
            })
        })
        .collect();
    Ok(RunAnalysis {
        design,
        grid_axes,
        cells: results,
        status_counts,
        state: m.state,
    })
}
