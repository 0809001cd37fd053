//! The analysis as files and text: `sensitivity.csv` (one row per cell, metric and factor),
//! `sensitivity_s2.csv` (second-order pairs) and the terminal table, sorted by importance.

use super::analysis::{FactorResult, MetricResult, RunAnalysis};
use super::bootstrap::Interval;
use super::design::Method;
use crate::error::Result;
use crate::output::csv::num;
use std::path::Path;

/// Name of the indices file.
pub const INDICES_FILE: &str = "sensitivity.csv";
/// Name of the second-order file.
pub const PAIRS_FILE: &str = "sensitivity_s2.csv";

/// Statistic columns of a Sobol' analysis.
pub const SOBOL_COLUMNS: &[&str] = &[
    "S1", "S1_lo", "S1_hi", "S1_conf", "ST", "ST_lo", "ST_hi", "ST_conf",
];
/// Statistic columns of a Morris analysis.
pub const MORRIS_COLUMNS: &[&str] = &[
    "mu",
    "mu_lo",
    "mu_hi",
    "mu_star",
    "mu_star_lo",
    "mu_star_hi",
    "mu_star_conf",
    "sigma",
    "sigma_lo",
    "sigma_hi",
];
/// Count columns, after the statistics.
pub const COUNT_COLUMNS: &[&str] = &["n_used", "n_dropped", "n_unusable"];

fn ci(i: &Interval) -> [String; 3] {
    [num(i.lo), num(i.hi), num(i.conf)]
}

fn stat_cells(f: &FactorResult) -> Vec<String> {
    match f {
        FactorResult::Sobol {
            s1,
            s1_ci,
            st,
            st_ci,
        } => {
            let mut v = vec![num(*s1)];
            v.extend(ci(s1_ci));
            v.push(num(*st));
            v.extend(ci(st_ci));
            v
        }
        FactorResult::Morris {
            mu,
            mu_ci,
            mu_star,
            mu_star_ci,
            sigma,
            sigma_ci,
        } => vec![
            num(*mu),
            num(mu_ci.lo),
            num(mu_ci.hi),
            num(*mu_star),
            num(mu_star_ci.lo),
            num(mu_star_ci.hi),
            num(mu_star_ci.conf),
            num(*sigma),
            num(sigma_ci.lo),
            num(sigma_ci.hi),
        ],
    }
}

fn counts(m: &MetricResult) -> [String; 3] {
    [
        m.used.to_string(),
        m.dropped.to_string(),
        m.unusable.to_string(),
    ]
}

/// Writes `rows` to `path` whole or not at all.
fn write_csv(path: &Path, header: &[String], rows: &[Vec<String>]) -> Result<()> {
    crate::output::atomic::write_csv(path, |w| {
        w.write_record(header)?;
        for r in rows {
            w.write_record(r)?;
        }
        Ok(())
    })
}

/// Writes `sensitivity.csv` (and `sensitivity_s2.csv` when there are pairs) into `dir`;
/// returns the names written.
pub fn write_all(a: &RunAnalysis, dir: &Path) -> Result<Vec<String>> {
    let stats = match a.design.method {
        Method::Sobol { .. } => SOBOL_COLUMNS,
        Method::Morris { .. } => MORRIS_COLUMNS,
    };
    let mut header: Vec<String> = a.grid_axes.clone();
    header.extend(["metric", "factor"].map(String::from));
    header.extend(stats.iter().chain(COUNT_COLUMNS).map(|s| s.to_string()));
    let mut rows = Vec::new();
    let mut pairs = Vec::new();
    for c in &a.cells {
        for m in &c.metrics {
            for (f, r) in a.design.factors.iter().zip(&m.factors) {
                let mut row = c.key.clone();
                row.extend([m.metric.clone(), f.clone()]);
                row.extend(stat_cells(r));
                row.extend(counts(m));
                rows.push(row);
            }
            for p in &m.pairs {
                let mut row = c.key.clone();
                row.extend([
                    m.metric.clone(),
                    a.design.factors[p.i].clone(),
                    a.design.factors[p.j].clone(),
                    num(p.s2),
                ]);
                row.extend(ci(&p.ci));
                row.extend(counts(m));
                pairs.push(row);
            }
        }
    }
    write_csv(&dir.join(INDICES_FILE), &header, &rows)?;
    let mut written = vec![INDICES_FILE.to_string()];
    if !pairs.is_empty() {
        let mut h: Vec<String> = a.grid_axes.clone();
        h.extend(
            [
                "metric", "factor_i", "factor_j", "S2", "S2_lo", "S2_hi", "S2_conf",
            ]
            .map(String::from),
        );
        h.extend(COUNT_COLUMNS.iter().map(|s| s.to_string()));
        write_csv(&dir.join(PAIRS_FILE), &h, &pairs)?;
        written.push(PAIRS_FILE.to_string());
    }
    Ok(written)
}

/// A number in the table: 3 decimals for indices, 4 significant digits for effects.
fn cell(x: f64, sobol: bool) -> String {
    if !x.is_finite() {
        "–".into()
    } else if sobol {
        format!("{x:.3}")
    } else {
        format!("{x:.4e}")
    }
}

fn pm(x: f64, i: &Interval, sobol: bool) -> String {
    if i.lo.is_finite() {
        format!(
            "{} [{}, {}]",
            cell(x, sobol),
            cell(i.lo, sobol),
            cell(i.hi, sobol)
        )
    } else {
        cell(x, sobol)
    }
}

/// The terminal table: per cell and metric, the factors sorted by ST (Sobol') or μ* (Morris),
/// most important first, with the counts of dropped groups.
pub fn render(a: &RunAnalysis) -> String {
    let sobol = matches!(a.design.method, Method::Sobol { .. });
    let (group, heads) = if sobol {
        (
            "base points",
            ["S1 [95 % interval]", "ST [95 % interval]", ""],
        )
    } else {
        ("trajectories", ["mu* [95 % interval]", "mu", "sigma"])
    };
    let width = a
        .design
        .factors
        .iter()
        .map(|f| f.chars().count())
        .max()
        .unwrap_or(6)
        .max(6);
    let mut o = String::new();
    for c in &a.cells {
        for m in &c.metrics {
            let at: Vec<String> = a
                .grid_axes
                .iter()
                .zip(&c.key)
                .map(|(k, v)| format!("{k} = {v}"))
                .collect();
            let place = if at.is_empty() {
                String::new()
            } else {
                format!(" at {}", at.join(", "))
            };
            o += &format!(
                "{}{place}: {} of {} {group} used",
                m.metric,
                m.used,
                m.used + m.dropped
            );
            if m.dropped > 0 {
                o += &format!(
                    " ({} dropped whole for {} unusable evaluations)",
                    m.dropped, m.unusable
                );
            }
            o += "\n";
            let mut order: Vec<usize> = (0..m.factors.len()).collect();
            order.sort_by(|&x, &y| {
                m.factors[y]
                    .importance()
                    .total_cmp(&m.factors[x].importance())
            });
            o += &format!(
                "  {:<width$}  {:<26}  {:<26}  {}\n",
                "factor", heads[0], heads[1], heads[2]
            );
            for i in order {
                let (x, y, z) = match &m.factors[i] {
                    FactorResult::Sobol {
                        s1,
                        s1_ci,
                        st,
                        st_ci,
                    } => (pm(*s1, s1_ci, true), pm(*st, st_ci, true), String::new()),
                    FactorResult::Morris {
                        mu,
                        mu_star,
                        mu_star_ci,
                        sigma,
                        ..
                    } => (
                        pm(*mu_star, mu_star_ci, false),
                        cell(*mu, false),
                        cell(*sigma, false),
                    ),
                };
                o += &format!("  {:<width$}  {x:<26}  {y:<26}  {z}\n", a.design.factors[i]);
            }
            for p in &m.pairs {
                o += &format!(
                    "  S2 {} × {}: {}\n",
                    a.design.factors[p.i],
                    a.design.factors[p.j],
                    pm(p.s2, &p.ci, true)
                );
            }
        }
    }
    o
}
