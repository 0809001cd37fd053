//! Validation of a backend against the adaptive RKF45 reference on a sample of a sweep
//! (docs/accuracy.md).
//!
//! The sample is spread evenly over the sweep's ids (first and last included). Both paths run the
//! same instances (the backend as a sweep runs them: at its cell's step, refined where flagged;
//! the reference integrating that same instance to its own tolerance, and again to a tenth and a
//! hundredth of it). Per metric the relative difference of [`crate::accuracy::relative_difference`] is
//! taken.
//!
//! - **Per instance** where the quantity is well-conditioned: the three references agree within
//!   [`ACCURACY_TARGET`] and the backend's error check did not mark it sensitive. The difference
//!   must be within the tolerance.
//! - **Per cell, statistically** where it is not (impacts near a resonance make the value of one
//!   instance ill-conditioned, while the cell's distribution over the machining-error draws is
//!   not): up to [`STATISTICAL_SAMPLE`] draws of the cell run on both paths, and the cell means
//!   must agree within the tolerance or within their combined 95 % confidence interval
//!   (√(h_a² + h_r²), h = t₀.₉₇₅ s/√n). A cell whose draws are all the same instance (S_d = 0)
//!   has no spread to test against: there the difference must lie within the tolerance plus the
//!   measured uncertainties (the references' spread and the backend's numerical error).
//!
//! A status that fails on one path only (diverged or nonfinite against ok or step_limited) is a
//! failure too.

use super::batch::run_ids;
use super::expand::Plan;
use super::schedule::check::check_id;
use super::schedule::Finished;
use super::shard::Shard;
use crate::accuracy::{
    reference_spread, relative_difference, ACCURACY_TARGET, REFERENCE_TIGHTENING,
};
use crate::batch::{Engine, ReferenceEngine};
use crate::error::Result;
use crate::metric::names as metric_names;
use crate::simulate::Outcome;
use crate::stats::{counts_in_statistics, summarize};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Draws of a cell the statistical comparison runs on each path: enough for a t-interval of
/// the mean to be meaningful (t₀.₉₇₅ = 2.36 at 8), few enough that the reference stays cheap.
pub const STATISTICAL_SAMPLE: u64 = 8;

/// Default tolerance on the relative difference (1 %).
pub const DEFAULT_TOLERANCE: f64 = 0.01;

/// Differences of one metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricDiff {
    /// Metric name.
    pub metric: String,
    /// Instances where both paths gave a finite value.
    pub compared: u64,
    /// Largest relative difference.
    pub max_rel_diff: f64,
    /// Mean relative difference.
    pub mean_rel_diff: f64,
    /// Instance of the largest difference.
    pub worst_instance: Option<u64>,
    /// max_rel_diff ≤ tolerance.
    pub pass: bool,
}

/// An instance whose status differs in kind between the paths.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatusMismatch {
    /// Instance id.
    pub instance: u64,
    /// Status on the backend.
    pub backend: String,
    /// Status on the reference.
    pub reference: String,
}

/// A cell compared through its mean over draws (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellComparison {
    /// The cell's first instance (its id names the cell).
    pub cell_instance: u64,
    /// The cell's axis values, as `axis=value` pairs.
    pub cell: String,
    /// Metric.
    pub metric: String,
    /// Draws compared on each path.
    pub n: u64,
    /// Mean on the backend.
    pub mean_backend: f64,
    /// Mean on the reference.
    pub mean_reference: f64,
    /// Relative difference of the means.
    pub rel_diff: f64,
    /// What the difference is allowed to be: the combined 95 % half-width (relative), or for a
    /// draw-free cell the measured uncertainties.
    pub allowed: f64,
    /// rel_diff ≤ max(tolerance, allowed).
    pub pass: bool,
}

/// The result of a validation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationReport {
    /// Backend validated.
    pub backend: String,
    /// Instances compared.
    pub instances: Vec<u64>,
    /// Tolerance on the relative difference.
    pub tolerance: f64,
    /// Per metric, over the well-conditioned instances.
    pub metrics: Vec<MetricDiff>,
    /// The ill-conditioned (instance, metric) pairs, compared per cell instead.
    pub cells: Vec<CellComparison>,
    /// Status mismatches.
    pub status_mismatches: Vec<StatusMismatch>,
    /// Every metric within tolerance and no status mismatch.
    pub pass: bool,
    /// Wall time of the backend, s.
    pub backend_s: f64,
    /// Wall time of the reference, s.
    pub reference_s: f64,
}

/// `n` ids spread evenly over the shard's instances of a sweep of `total` (all when n ≥ its size).
pub fn spread_ids(shard: Shard, total: u64, n: u64) -> Vec<u64> {
    let m = shard.len(total);
    if n == 0 || m == 0 {
        return vec![];
    }
    if n >= m {
        return (0..m).map(|j| shard.id(j)).collect();
    }
    if n == 1 {
        return vec![shard.id(0)];
    }
    (0..n)
        .map(|i| shard.id(((i as u128 * (m - 1) as u128) / (n - 1) as u128) as u64))
        .collect()
}

/// The metric `name` of an outcome (NaN when absent).
fn metric(o: &Outcome, name: &str) -> f64 {
    o.metrics.value(name)
}

/// Runs `fin`'s instances on the reference at `rtol_divisor`-tightened tolerance.
fn reference(plan: &Plan, fin: &[Finished], rtol_divisor: f64) -> Result<Vec<Outcome>> {
    let insts = fin
        .iter()
        .map(|f| {
            // Over the backend's window: the comparison is of the integrators, not the settling.
            let mut i = plan
                .instance_with_step(f.id, f.step)?
                .pinned(&f.outcome.metrics);
            i.rtol /= rtol_divisor;
            Ok(i)
        })
        .collect::<Result<Vec<_>>>()?;
    ReferenceEngine.run_batch(&insts, &|_| {})
}

/// Runs `ids` on `engine` and on the reference and compares the metrics (module docs).
pub fn validate(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    tolerance: f64,
) -> Result<ValidationReport> {
    let t0 = Instant::now();
    let fin = run_ids(plan, engine, ids, &|_| {})?;
    compare(plan, engine, fin, tolerance, t0.elapsed().as_secs_f64())
}

/// [`validate`] of instances the backend has already run as the sweep runs them (a run's own
/// sampled rows, so `--validate` does not run them twice); `backend_s` is what they cost.
pub fn compare(
    plan: &Plan,
    engine: &dyn Engine,
    fin: Vec<Finished>,
    tolerance: f64,
    backend_s: f64,
) -> Result<ValidationReport> {
    let ids: Vec<u64> = fin.iter().map(|f| f.id).collect();
    let mut backend_s = backend_s;
    let t1 = Instant::now();
    let reference = self::reference(plan, &fin, 1.0)?;
    let mid = self::reference(plan, &fin, 10.0)?;
    let tight = self::reference(plan, &fin, REFERENCE_TIGHTENING)?;
    let mut reference_s = t1.elapsed().as_secs_f64();
    let names = metric_names(plan.base.scenario);
    let mut diffs: Vec<(u64, f64, f64, Option<u64>)> = vec![(0, 0.0, 0.0, None); names.len()];
    let mut mismatches = Vec::new();
    // (cell, metric index) → the uncertainty measured on the sampled instance.
    let mut ill: BTreeMap<(u64, usize), f64> = BTreeMap::new();
    for (((f, r), rm), rt) in fin.iter().zip(&reference).zip(&mid).zip(&tight) {
        let (sa, sr) = (f.outcome.metrics.status.name(), r.metrics.status.name());
        if counts_in_statistics(sa) != counts_in_statistics(sr) {
            mismatches.push(StatusMismatch {
                instance: f.id,
                backend: sa.into(),
                reference: sr.into(),
            });
            continue;
        }
        for (k, name) in names.iter().enumerate() {
            let (a, b) = (metric(&f.outcome, name), metric(r, name));
            if !(a.is_finite() && b.is_finite()) {
                continue;
            }
            let spread = reference_spread(name, [r, rm, rt]);
            let own = f.error.as_ref().map_or(0.0, |e| e.estimate(name));
            let settled = spread.is_finite() && spread <= ACCURACY_TARGET;
            if !settled || own > ACCURACY_TARGET {
                let u = if spread.is_nan() {
                    f64::INFINITY
                } else {
                    spread
                } + own;
                ill.insert((plan.locate(f.id).cell, k), u);
                continue;
            }
            let rel = relative_difference(name, a, b);
            let d = &mut diffs[k];
            d.0 += 1;
            d.2 += rel;
            if d.3.is_none() || rel > d.1 {
                d.1 = rel;
                d.3 = Some(f.id);
            }
        }
    }
    let metrics: Vec<MetricDiff> = names
        .iter()
        .zip(diffs)
        .map(|(name, (n, max, sum, worst))| MetricDiff {
            metric: name.to_string(),
            compared: n,
            max_rel_diff: if n > 0 { max } else { f64::NAN },
            mean_rel_diff: if n > 0 { sum / n as f64 } else { f64::NAN },
            worst_instance: worst,
            pass: n == 0 || max <= tolerance,
        })
        .collect();

    // The ill-conditioned pairs, per cell over its draws.
    let mut cells = Vec::new();
    let mut by_cell: BTreeMap<u64, Vec<(usize, f64)>> = BTreeMap::new();
    for (&(cell, k), &u) in &ill {
        by_cell.entry(cell).or_default().push((k, u));
    }
    for (cell, flagged) in by_cell {
        let first = check_id(plan, cell);
        let size = plan.samples * plan.draws;
        let n = size.min(STATISTICAL_SAMPLE);
        let draw_ids: Vec<u64> = (0..n).map(|j| first + j * size / n).collect();
        // The sampled instances already run are not run again.
        let missing: Vec<u64> = draw_ids
            .iter()
            .copied()
            .filter(|id| !fin.iter().any(|f| f.id == *id))
            .collect();
        let t = Instant::now();
        let mut fa = run_ids(plan, engine, &missing, &|_| {})?;
        backend_s += t.elapsed().as_secs_f64();
        fa.extend(fin.iter().filter(|f| draw_ids.contains(&f.id)).cloned());
        fa.sort_by_key(|f| f.id);
        let t = Instant::now();
        let fr = self::reference(plan, &fa, 1.0)?;
        reference_s += t.elapsed().as_secs_f64();
        let draw_free =
            plan.instance(first)?.params.error_sd == 0.0 || plan.base.clearances_file.is_some();
        let label = plan
            .axis_names()
            .iter()
            .zip(plan.values(first))
            .filter(|(a, _)| plan.axes.iter().any(|x| x.key.name == **a && x.is_grid()))
            .map(|(a, v)| format!("{a} = {}", crate::format::quantity(a, v)))
            .collect::<Vec<_>>()
            .join(", ");
        for (k, uncertainty) in flagged {
            let name = names[k];
            let valid = |o: &Outcome| counts_in_statistics(o.metrics.status.name());
            let mut va: Vec<f64> = fa
                .iter()
                .map(|f| &f.outcome)
                .filter(|o| valid(o))
                .map(|o| metric(o, name))
                .collect();
            let mut vr: Vec<f64> = fr
                .iter()
                .filter(|o| valid(o))
                .map(|o| metric(o, name))
                .collect();
            let (sa, sr) = (summarize(&mut va), summarize(&mut vr));
            let rel_diff = relative_difference(name, sa.mean, sr.mean);
            let scale = relative_difference(name, sr.mean + 1.0, sr.mean);
            let allowed = if draw_free || sa.n < 2 || sr.n < 2 {
                uncertainty
            } else {
                let h = |s: &crate::stats::Summary| 0.5 * (s.ci95_hi - s.ci95_lo);
                // The half-widths in the metric's own relative measure.
                (h(&sa).powi(2) + h(&sr).powi(2)).sqrt() * scale
            };
            let pass =
                rel_diff <= tolerance.max(allowed) || (rel_diff.is_nan() && sa.n == 0 && sr.n == 0);
            cells.push(CellComparison {
                cell_instance: first,
                cell: label.clone(),
                metric: name.to_string(),
                n: sa.n.min(sr.n),
                mean_backend: sa.mean,
                mean_reference: sr.mean,
                rel_diff,
                allowed,
                pass,
            });
        }
    }
    let pass =
        mismatches.is_empty() && metrics.iter().all(|m| m.pass) && cells.iter().all(|c| c.pass);
    Ok(ValidationReport {
        backend: engine.name().to_string(),
        instances: ids,
        tolerance,
        metrics,
        cells,
        status_mismatches: mismatches,
        pass,
        backend_s,
        reference_s,
    })
}

impl ValidationReport {
    /// What is outside tolerance, one line each (the metric, its largest relative difference
    /// and instance against the tolerance; each status mismatch). Empty when it passes.
    pub fn failures(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .metrics
            .iter()
            .filter(|m| !m.pass)
            .map(|m| {
                format!(
                    "{}: largest relative difference {} ({} compared{}) > tolerance {}",
                    m.metric,
                    crate::format::percent(m.max_rel_diff),
                    m.compared,
                    m.worst_instance
                        .map_or(String::new(), |i| format!(", instance {i}")),
                    crate::format::percent(self.tolerance)
                )
            })
            .collect();
        out.extend(self.cells.iter().filter(|c| !c.pass).map(|c| {
            format!(
                "{} (cell of instance {}: {}): cell means differ by {} over {} draws > tolerance {} and the 95 % interval {}",
                c.metric,
                c.cell_instance,
                c.cell,
                crate::format::percent(c.rel_diff),
                c.n,
                crate::format::percent(self.tolerance),
                crate::format::percent(c.allowed)
            )
        }));
        out.extend(self.status_mismatches.iter().map(|x| {
            format!(
                "instance {}: {} on {}, {} on the reference",
                x.instance, x.backend, self.backend, x.reference
            )
        }));
        out
    }

    /// The table a person reads.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} vs reference on {} (tolerance {}; backend {} s, reference {} s)\n",
            self.backend,
            crate::format::count(self.instances.len() as u64, "instance"),
            crate::format::percent(self.tolerance),
            crate::format::sig(self.backend_s, 3),
            crate::format::sig(self.reference_s, 3)
        );
        s.push_str(&format!(
            "{:<20} {:>8} {:>14} {:>14} {:>10}  {}\n",
            "metric", "compared", "max_rel_diff", "mean_rel_diff", "worst_id", "result"
        ));
        for m in &self.metrics {
            s.push_str(&format!(
                "{:<20} {:>8} {:>14} {:>14} {:>10}  {}\n",
                m.metric,
                m.compared,
                crate::format::number(m.max_rel_diff),
                crate::format::number(m.mean_rel_diff),
                m.worst_instance.map_or("-".to_string(), |i| i.to_string()),
                if m.pass { "pass" } else { "FAIL" }
            ));
        }
        if !self.cells.is_empty() {
            s.push_str(&format!(
                "ill-conditioned per instance, compared per cell over its draws:\n{:<20} {:>10} {:>3} {:>12} {:>12} {:>10} {:>10}  {}\n",
                "metric", "cell_of", "n", "mean", "mean_ref", "rel_diff", "allowed", "result"
            ));
            for c in &self.cells {
                s.push_str(&format!(
                    "{:<20} {:>10} {:>3} {:>12} {:>12} {:>10} {:>10}  {}\n",
                    c.metric,
                    c.cell_instance,
                    c.n,
                    crate::format::number(c.mean_backend),
                    crate::format::number(c.mean_reference),
                    crate::format::number(c.rel_diff),
                    crate::format::number(c.allowed),
                    if c.pass { "pass" } else { "FAIL" }
                ));
            }
        }
        for x in &self.status_mismatches {
            s.push_str(&format!(
                "status mismatch: instance {}: {} on {}, {} on reference\n",
                x.instance, x.backend, self.backend, x.reference
            ));
        }
        s.push_str(if self.pass {
            "result: pass\n"
        } else {
            "result: FAIL\n"
        });
        s
    }
}
