//! Validation of a backend against the adaptive RKF45 reference on a sample of a sweep.
//!
//! The sample is spread evenly over the sweep's ids (first and last included). Both paths run the
//! same instances (with the backend's dt/2 re-run applied, the reference integrating that same
//! instance to its own tolerance); per metric the relative difference |a − r| / |r| is taken
//! (the absolute difference where r = 0). Metrics that are themselves relative deviations
//! (`velocity_error` = v_ss/v_kin − 1, `friction_overshoot` = max F_L/F_ss − 1) are compared as
//! the ratios they come from, |a − r| / |1 + r|: a settled run has them near 1e-13, where a
//! relative difference of the deviations would measure rounding noise. A status that fails on one path only (diverged or
//! nonfinite against ok or step_limited) is a failure too.

use super::batch::run_ids;
use super::expand::Plan;
use super::shard::Shard;
use crate::batch::{Engine, ReferenceEngine};
use crate::error::Result;
use crate::output::csv::metric_names;
use crate::output::tables::counts_in_statistics;
use serde::Serialize;
use std::time::Instant;

/// Metrics of the form ratio − 1, compared through the ratio (see the module docs).
pub const DEVIATION_METRICS: &[&str] = &["velocity_error", "friction_overshoot"];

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

/// The result of a validation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationReport {
    /// Backend validated.
    pub backend: String,
    /// Instances compared.
    pub instances: Vec<u64>,
    /// Tolerance on the relative difference.
    pub tolerance: f64,
    /// Per metric.
    pub metrics: Vec<MetricDiff>,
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

/// Runs `ids` on `engine` and on the reference and compares the metrics.
pub fn validate(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    tolerance: f64,
) -> Result<ValidationReport> {
    let t0 = Instant::now();
    let fin = run_ids(plan, engine, ids, &|_| {})?;
    let backend_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let insts = fin
        .iter()
        .map(|f| plan.instance_with_step(f.id, f.step))
        .collect::<Result<Vec<_>>>()?;
    let reference = ReferenceEngine.run_batch(&insts, &|_| {})?;
    let reference_s = t1.elapsed().as_secs_f64();
    let names = metric_names(plan.base.scenario);
    let mut diffs: Vec<(u64, f64, f64, Option<u64>)> = vec![(0, 0.0, 0.0, None); names.len()];
    let mut mismatches = Vec::new();
    for (f, r) in fin.iter().zip(&reference) {
        let (sa, sr) = (f.outcome.metrics.status.name(), r.metrics.status.name());
        if counts_in_statistics(sa) != counts_in_statistics(sr) {
            mismatches.push(StatusMismatch {
                instance: f.id,
                backend: sa.into(),
                reference: sr.into(),
            });
            continue;
        }
        let (va, vr) = (f.outcome.metrics.values(), r.metrics.values());
        for (k, name) in names.iter().enumerate() {
            let get =
                |v: &[(&str, f64)]| v.iter().find(|(n, _)| n == name).map_or(f64::NAN, |p| p.1);
            let (a, b) = (get(&va), get(&vr));
            if !(a.is_finite() && b.is_finite()) {
                continue;
            }
            let denom = if DEVIATION_METRICS.contains(name) {
                1.0 + b
            } else {
                b
            };
            let rel = if denom == 0.0 {
                (a - b).abs()
            } else {
                ((a - b) / denom).abs()
            };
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
    let pass = mismatches.is_empty() && metrics.iter().all(|m| m.pass);
    Ok(ValidationReport {
        backend: engine.name().to_string(),
        instances: ids.to_vec(),
        tolerance,
        metrics,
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
            "{} vs reference on {} instances (tolerance {}; backend {} s, reference {} s)\n",
            self.backend,
            self.instances.len(),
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
