//! Yield against requirements: per cell, how many instances meet each requirement (and all of
//! them together), with the Wilson score interval; `yield.csv`.
//!
//! Definitions (docs/analysis.md):
//! - `n` counts every instance of the cell, whatever its status.
//! - An instance passes a requirement when its status enters the statistics (`ok`, or
//!   `step_limited` after its dt/2 re-run, as in summary.csv) and its value is finite and meets
//!   the requirement. It passes `all` when it passes every requirement.
//! - `n_not_ok` counts the instances whose status is `diverged`, `nonfinite` or `failed`: they
//!   have no valid metrics, so they are never passes; they count as failures in the yield
//!   (`yield = n_pass / n`), a conservative reading of a run that could not judge them.
//! - The interval is Wilson's score interval at 95 % (z = 1.959964):
//!   (p̂ + z²/2n ± z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n).
//! - The worst instance is the one furthest from (or least inside) the requirement by the
//!   relative margin (v − threshold)/|threshold| (sign turned for `<=` and `<`); for `all`, the
//!   smallest margin over the requirements. Instances without a valid value are not candidates.

use super::requirement::Requirement;
use crate::error::{PrsmError, Result};
use crate::output::csv::num;
use crate::stats::counts_in_statistics;
use std::collections::HashMap;
use std::path::Path;

/// z of the two-sided 95 % normal interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The requirement column of the row that joins every requirement.
pub const ALL: &str = "all";

/// A confidence interval of a proportion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end, in [0, 1].
    pub lo: f64,
    /// Upper end, in [0, 1].
    pub hi: f64,
}

/// Wilson score interval of `passes` out of `n` at normal quantile `z`; (NaN, NaN) for n = 0.
pub fn wilson(passes: u64, n: u64, z: f64) -> Interval {
    if n == 0 {
        return Interval {
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let n = n as f64;
    let p = passes as f64 / n;
    let z2 = z * z;
    let centre = p + z2 / (2.0 * n);
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    let d = 1.0 + z2 / n;
    // At p̂ = 0 (or 1) the lower (upper) end is 0 (1) exactly; rounding would leave 1e-18.
    let passes_all = p == 1.0;
    Interval {
        lo: if passes == 0 {
            0.0
        } else {
            ((centre - half) / d).clamp(0.0, 1.0)
        },
        hi: if passes_all {
            1.0
        } else {
            ((centre + half) / d).clamp(0.0, 1.0)
        },
    }
}

/// The highest Wilson lower bound `n` instances can give at quantile `z`, reached when every
/// one passes: n/(n + z²) (NaN for n = 0).
pub fn best_lower_bound(n: u64, z: f64) -> f64 {
    wilson(n, n, z).lo
}

/// The fewest instances whose Wilson lower bound at quantile `z` can reach `target` when every
/// one passes (the smallest n with n/(n + z²) ≥ target); `None` for a target of 1 or more,
/// which no finite count shows.
pub fn fewest_instances_for(target: f64, z: f64) -> Option<u64> {
    if target >= 1.0 || target.is_nan() {
        return None;
    }
    if target <= 0.0 {
        return Some(1);
    }
    // n ≥ target·z²/(1 − target); the ceiling, then a step either way against rounding.
    let mut n = (target * z * z / (1.0 - target)).ceil().max(1.0) as u64;
    while n > 1 && best_lower_bound(n - 1, z) >= target {
        n -= 1;
    }
    while best_lower_bound(n, z) < target {
        n += 1;
    }
    Some(n)
}

/// The worst instance of a cell for one requirement (or all of them).
#[derive(Debug, Clone, PartialEq)]
pub struct Worst {
    /// Its `instance` id.
    pub instance: String,
    /// Its value of the metric (NaN for the `all` row, which mixes metrics).
    pub value: f64,
    /// Its relative margin (negative: it fails).
    pub margin: f64,
}

/// One row of yield.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct YieldRow {
    /// Values of the grouping axes, as written in instances.csv.
    pub key: Vec<String>,
    /// The requirement as text (`dyn_stiffness>=1.2e8`), or [`ALL`].
    pub requirement: String,
    /// Instances of the cell, every status.
    pub n: u64,
    /// Instances that pass.
    pub n_pass: u64,
    /// Instances without valid metrics (diverged, nonfinite, failed): failures, never passes.
    pub n_not_ok: u64,
    /// n_pass / n (NaN for n = 0).
    pub yield_: f64,
    /// Wilson 95 % interval of the yield.
    pub interval: Interval,
    /// The worst instance, when the cell has one with a valid value.
    pub worst: Option<Worst>,
}

impl YieldRow {
    /// Headers of [`YieldRow::cells`].
    pub const COLUMNS: [&'static str; 6] = [
        "requirement",
        "n",
        "pass",
        "not ok",
        "yield",
        "95 % interval",
    ];

    /// The row's counts as a person reads them, the terminal's table and the report's alike.
    pub fn cells(&self, requirement: String) -> [String; 6] {
        use crate::format::percent;
        [
            requirement,
            self.n.to_string(),
            self.n_pass.to_string(),
            self.n_not_ok.to_string(),
            percent(self.yield_),
            format!(
                "{} – {}",
                percent(self.interval.lo),
                percent(self.interval.hi)
            ),
        ]
    }
}

struct Cell {
    key: Vec<String>,
    n: u64,
    n_not_ok: u64,
    /// Per requirement, then `all`.
    passes: Vec<u64>,
    worst: Vec<Option<Worst>>,
}

fn keep_worse(slot: &mut Option<Worst>, cand: Worst) {
    if slot.as_ref().is_none_or(|w| cand.margin < w.margin) {
        *slot = Some(cand);
    }
}

/// The yield of every cell (combination of the `by` columns, in order of first appearance) of
/// `instances` for each of `reqs` and, when there are several, for all of them together.
pub fn compute(instances: &Path, by: &[String], reqs: &[Requirement]) -> Result<Vec<YieldRow>> {
    let bad = |e: csv::Error| PrsmError::csv(instances, e);
    let mut r = csv::Reader::from_path(instances).map_err(bad)?;
    let header = r.headers().map_err(bad)?.clone();
    let col = |name: &str| -> Result<usize> {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| PrsmError::DataFile {
                path: instances.display().to_string(),
                message: format!("has no column `{name}`"),
            })
    };
    let by_cols = by.iter().map(|b| col(b)).collect::<Result<Vec<_>>>()?;
    let req_cols = reqs
        .iter()
        .map(|q| col(&q.metric))
        .collect::<Result<Vec<_>>>()?;
    let (status_col, id_col) = (col("status")?, col("instance")?);
    let slots = reqs.len() + 1;
    let mut index: HashMap<Vec<String>, usize> = HashMap::new();
    let mut cells: Vec<Cell> = Vec::new();
    let mut rec = csv::StringRecord::new();
    while r.read_record(&mut rec).map_err(bad)? {
        let key: Vec<String> = by_cols.iter().map(|&c| rec[c].to_string()).collect();
        let ci = *index.entry(key.clone()).or_insert_with(|| {
            cells.push(Cell {
                key,
                n: 0,
                n_not_ok: 0,
                passes: vec![0; slots],
                worst: vec![None; slots],
            });
            cells.len() - 1
        });
        let c = &mut cells[ci];
        c.n += 1;
        let valid = counts_in_statistics(&rec[status_col]);
        if !valid {
            c.n_not_ok += 1;
            continue;
        }
        let mut all_pass = true;
        let mut all_margin = f64::INFINITY;
        let mut all_valid = true;
        for (k, (q, &mc)) in reqs.iter().zip(&req_cols).enumerate() {
            let v: f64 = rec[mc].parse().unwrap_or(f64::NAN);
            let pass = v.is_finite() && q.passes(v);
            all_pass &= pass;
            if pass {
                c.passes[k] += 1;
            }
            if v.is_finite() {
                let m = q.margin(v);
                all_margin = all_margin.min(m);
                keep_worse(
                    &mut c.worst[k],
                    Worst {
                        instance: rec[id_col].to_string(),
                        value: v,
                        margin: m,
                    },
                );
            } else {
                all_valid = false;
            }
        }
        if all_pass {
            c.passes[reqs.len()] += 1;
        }
        if all_valid && !reqs.is_empty() {
            keep_worse(
                &mut c.worst[reqs.len()],
                Worst {
                    instance: rec[id_col].to_string(),
                    value: f64::NAN,
                    margin: all_margin,
                },
            );
        }
    }
    let mut rows = Vec::new();
    for c in cells {
        let mut names: Vec<String> = reqs.iter().map(Requirement::text).collect();
        names.push(ALL.to_string());
        for (k, name) in names.into_iter().enumerate() {
            // With one requirement, `all` would repeat its row.
            if k == reqs.len() && reqs.len() < 2 {
                continue;
            }
            let p = c.passes[k];
            rows.push(YieldRow {
                key: c.key.clone(),
                requirement: name,
                n: c.n,
                n_pass: p,
                n_not_ok: c.n_not_ok,
                yield_: if c.n == 0 {
                    f64::NAN
                } else {
                    p as f64 / c.n as f64
                },
                interval: wilson(p, c.n, Z95),
                worst: c.worst[k].clone(),
            });
        }
    }
    Ok(rows)
}

/// The rows that answer for every requirement at once: the `all` rows with several
/// requirements, the rows of the only one otherwise.
pub fn combined(rows: &[YieldRow]) -> Vec<&YieldRow> {
    if rows.iter().any(|r| r.requirement == ALL) {
        rows.iter().filter(|r| r.requirement == ALL).collect()
    } else {
        rows.iter().collect()
    }
}

/// Columns of yield.csv after the grouping axes.
pub const COLUMNS: [&str; 10] = [
    "requirement",
    "n",
    "n_pass",
    "n_not_ok",
    "yield",
    "wilson95_lo",
    "wilson95_hi",
    "worst_instance",
    "worst_value",
    "worst_margin",
];

/// yield.csv as header and rows of text.
pub fn to_text(by: &[String], rows: &[YieldRow]) -> (Vec<String>, Vec<Vec<String>>) {
    let mut header: Vec<String> = by.to_vec();
    header.extend(COLUMNS.map(String::from));
    let body = rows
        .iter()
        .map(|r| {
            let mut f = r.key.clone();
            f.extend([
                r.requirement.clone(),
                r.n.to_string(),
                r.n_pass.to_string(),
                r.n_not_ok.to_string(),
                num(r.yield_),
                num(r.interval.lo),
                num(r.interval.hi),
            ]);
            match &r.worst {
                Some(w) => f.extend([
                    w.instance.clone(),
                    if w.value.is_nan() {
                        String::new()
                    } else {
                        num(w.value)
                    },
                    num(w.margin),
                ]),
                None => f.extend([String::new(), String::new(), String::new()]),
            }
            f
        })
        .collect();
    (header, body)
}

/// Writes `rows` to `path` (through a temporary file in the same directory and a rename, so a
/// reader never sees half a file).
pub fn write(path: &Path, by: &[String], rows: &[YieldRow]) -> Result<()> {
    let (header, body) = to_text(by, rows);
    super::write_csv_atomic(path, header, body.into_iter())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_draws_cannot_show_a_95_percent_yield() {
        // docs/analysis.md: 4 draws cap the bound at 51 %, 73 are the fewest that show 95 %.
        assert!((best_lower_bound(4, Z95) - 0.510).abs() < 1e-3);
        assert_eq!(fewest_instances_for(0.95, Z95), Some(73));
        assert!(best_lower_bound(72, Z95) < 0.95 && best_lower_bound(73, Z95) >= 0.95);
        assert_eq!(fewest_instances_for(1.0, Z95), None);
    }

    #[test]
    fn wilson_is_empty_for_no_instances() {
        assert!(wilson(0, 0, Z95).lo.is_nan());
        let i = wilson(0, 10, Z95);
        assert_eq!(i.lo, 0.0);
        assert!(i.hi > 0.0);
    }
}
