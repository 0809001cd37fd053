//! The report's tables, whole and in display units, each with links to the CSV files that hold
//! every digit: the yield, the statistics per cell, the numerical error per metric with its
//! verdict, the status counts, the run's details and any other CSV table (sensitivity).

use super::answers::{read_optional, Answers};
use super::html::{csv_links, escape, table_html};
use super::summary::requirement_text;
use super::verdict::truthy;
use crate::analysis::{YieldRow, TOLERANCE_FILE, YIELD_FILE};
use crate::error::Result;
use crate::format::{axis_label, cell, key_cells, number, percent, quantity};
use crate::output::Manifest;
use crate::plot::{factor, Table};
use std::path::Path;

/// Rows of a table shown before the rest is left to its CSV file (a page of a 10 000-cell
/// sweep would not open, let alone print).
pub const MAX_ROWS: usize = 500;

/// "… N more rows in F" when a table was cut at [`MAX_ROWS`].
fn more(total: usize, file: &str) -> String {
    if total > MAX_ROWS {
        format!(
            "<p>… {} more rows in {}.</p>\n",
            total - MAX_ROWS,
            escape(file)
        )
    } else {
        String::new()
    }
}

/// The yield per cell and requirement.
pub fn yield_section(dir: &Path, a: &Answers) -> String {
    let mut o = String::from("<section id=\"yield\"><h2>Yield against the requirements</h2>\n");
    o += "<p>Pass: status ok or step_limited, and the value meets the requirement. Instances without valid metrics (not ok) count as failures. Interval: Wilson 95 %. Worst: the instance least inside the requirement, with its value and its margin relative to the threshold.</p>\n";
    let mut header: Vec<String> = a.by.iter().map(|b| axis_label(b)).collect();
    header.extend(
        YieldRow::COLUMNS
            .iter()
            .chain(&["worst instance", "worst value", "worst margin"])
            .map(|c| c.to_string()),
    );
    let rows: Vec<Vec<String>> = a
        .rows
        .iter()
        .take(MAX_ROWS)
        .map(|r| {
            let mut f = key_cells(&a.by, &r.key);
            let metric = a
                .reqs
                .iter()
                .find(|q| q.text() == r.requirement)
                .map(|q| q.metric.as_str());
            f.extend(r.cells(requirement_text(&r.requirement)));
            match &r.worst {
                Some(w) => f.extend([
                    w.instance.clone(),
                    match metric {
                        Some(k) if w.value.is_finite() => quantity(k, w.value),
                        _ => "-".into(),
                    },
                    percent(w.margin),
                ]),
                None => f.extend(["-".into(), "-".into(), "-".into()]),
            }
            f
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    o += &table_html(&h, &rows);
    o += &more(a.rows.len(), YIELD_FILE);
    let mut files = vec![];
    for f in [YIELD_FILE, TOLERANCE_FILE] {
        if dir.join(f).exists() {
            files.push(f);
        }
    }
    if !files.is_empty() {
        o += &csv_links(&files);
    }
    o += "</section>\n";
    o
}

/// Mean ± standard deviation of every metric per cell.
pub fn statistics_section(dir: &Path, m: &Manifest) -> Result<String> {
    let Some(t) = read_optional(&dir.join("summary.csv"))? else {
        return Ok(String::new());
    };
    let (Some(mi), Some(mean), Some(std), Some(n)) = (
        t.column("metric"),
        t.column("mean"),
        t.column("std"),
        t.column("n"),
    ) else {
        return Ok(String::new());
    };
    let axes: Vec<(usize, String)> = m
        .axis_names()
        .into_iter()
        .filter_map(|a| t.column(&a).map(|i| (i, a)))
        .collect();
    let names: Vec<String> = axes.iter().map(|(_, a)| a.clone()).collect();
    let mut metrics: Vec<String> = vec![];
    let mut cells: Vec<CellText> = vec![];
    for r in &t.rows {
        let key: Vec<String> = axes.iter().map(|(i, _)| r[*i].clone()).collect();
        let name = r[mi].clone();
        if !metrics.contains(&name) {
            metrics.push(name.clone());
        }
        let f = factor(&name);
        let (mv, sv): (f64, f64) = (
            r[mean].parse().unwrap_or(f64::NAN),
            r[std].parse().unwrap_or(f64::NAN),
        );
        let text = if sv.is_finite() && sv > 0.0 {
            format!("{} ± {}", number(mv * f), number(sv * f))
        } else {
            number(mv * f)
        };
        let count: u64 = r[n].parse().unwrap_or(0);
        match cells.iter_mut().find(|c| c.key == key) {
            Some(c) => {
                c.n.push(count);
                c.values.push((name, text));
            }
            None => cells.push(CellText {
                key,
                n: vec![count],
                values: vec![(name, text)],
            }),
        }
    }
    let mut header: Vec<String> = names.iter().map(|a| axis_label(a)).collect();
    header.push("n".into());
    header.extend(metrics.iter().map(|k| axis_label(k)));
    let rows: Vec<Vec<String>> = cells
        .iter()
        .take(MAX_ROWS)
        .map(|c| {
            let mut f = key_cells(&names, &c.key);
            let (lo, hi) = (c.n.iter().min(), c.n.iter().max());
            f.push(match (lo, hi) {
                (Some(a), Some(b)) if a != b => format!("{a}–{b}"),
                (Some(a), _) => a.to_string(),
                _ => "-".into(),
            });
            for k in &metrics {
                f.push(
                    c.values
                        .iter()
                        .find(|v| &v.0 == k)
                        .map_or("-".into(), |v| v.1.clone()),
                );
            }
            f
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut o = String::from("<section id=\"statistics\"><h2>Statistics per cell</h2>\n<p>Mean ± sample standard deviation over the instances of each cell (n: values used), in the units of the header.</p>\n");
    o += &table_html(&h, &rows);
    o += &more(cells.len(), "summary.csv");
    o += &csv_links(&["summary.csv", "instances.csv"]);
    o += "</section>\n";
    Ok(o)
}

/// A cell's statistics as text.
struct CellText {
    /// Its axis values, as summary.csv writes them.
    key: Vec<String>,
    /// The n of each of its metrics.
    n: Vec<u64>,
    /// (metric, "mean ± std") in the metric's display unit.
    values: Vec<(String, String)>,
}

/// The error check per metric: its largest numerical error, the sensitive cells, the verdict.
pub fn numerical_section(dir: &Path, m: &Manifest) -> Result<String> {
    let mut o = String::from("<section id=\"numerical\"><h2>Numerical error</h2>\n");
    let target = m
        .numerical
        .as_ref()
        .map_or(crate::accuracy::ACCURACY_TARGET, |n| n.target);
    let summary = read_optional(&dir.join("summary.csv"))?;
    match summary
        .as_ref()
        .and_then(|t| t.column("numerical_error").map(|c| (t, c)))
    {
        None => o +=
            "<p class=\"verdict\">not measured (summary.csv has no numerical_error column)</p>\n",
        Some((t, c)) => {
            let (mi, si) = (t.column("metric"), t.column("sensitive"));
            // Per metric: (largest error, sensitive rows).
            let mut worst: Vec<(String, f64, usize)> = vec![];
            for r in &t.rows {
                let name = mi.map_or("-".to_string(), |i| r[i].clone());
                let v: f64 = r[c].parse().unwrap_or(f64::NAN);
                let sensitive = si.is_some_and(|i| truthy(&r[i]));
                let w = match worst.iter_mut().find(|w| w.0 == name) {
                    Some(w) => w,
                    None => {
                        worst.push((name, f64::NAN, 0));
                        worst.last_mut().expect("just pushed")
                    }
                };
                if v.is_finite() && (w.1.is_nan() || v > w.1) {
                    w.1 = v;
                }
                w.2 += usize::from(sensitive);
            }
            o += &format!(
                "<p class=\"verdict\">measured: the largest numerical_error of any cell, per metric (summary.csv), against the {} target of the error check (docs/accuracy.md).</p>\n",
                percent(target)
            );
            let rows: Vec<Vec<String>> = worst
                .iter()
                .map(|(k, v, s)| {
                    let verdict = if !v.is_finite() {
                        "not compared".to_string()
                    } else if *s > 0 || *v > target {
                        format!("over the target: {s} cells sensitive")
                    } else {
                        "within the target".to_string()
                    };
                    let e = if v.is_finite() {
                        percent(*v)
                    } else {
                        "–".to_string()
                    };
                    vec![k.clone(), e, verdict]
                })
                .collect();
            o += &table_html(&["metric", "largest numerical_error", "verdict"], &rows);
        }
    }
    if let Some(t) = &summary {
        if let Some(si) = t.column("sensitive") {
            let n = t.rows.iter().filter(|r| truthy(&r[si])).count();
            o += &format!(
                "<p>{n} of {} rows of summary.csv are flagged sensitive.</p>\n",
                t.rows.len()
            );
        }
    }
    o += "</section>\n";
    Ok(o)
}

/// Instances per status.
pub fn status_section(m: &Manifest) -> String {
    let rows: Vec<Vec<String>> = m
        .status_counts
        .iter()
        .map(|(k, v)| {
            vec![
                k.clone(),
                v.to_string(),
                percent(*v as f64 / m.completed.max(1) as f64),
            ]
        })
        .collect();
    format!(
        "<section id=\"status\"><h2>Status counts</h2>\n<p>{} compared with a run at half their step (the error check and the step check, docs/accuracy.md).</p>\n{}</section>\n",
        crate::format::count(m.reruns, "instance"),
        table_html(&["status", "instances", "share"], &rows)
    )
}

/// The run's details.
pub fn run_section(dir: &Path, m: &Manifest) -> String {
    let axes: Vec<String> = m
        .axes
        .iter()
        .map(|a| format!("{} ({})", a.key, a.kind))
        .collect();
    let rows = vec![
        vec!["directory".into(), dir.display().to_string()],
        vec!["scenario".into(), m.scenario.clone()],
        vec!["mode".into(), m.mode.clone()],
        vec![
            "axes".into(),
            if axes.is_empty() {
                "none".into()
            } else {
                axes.join(", ")
            },
        ],
        vec!["draws per point".into(), m.draws.to_string()],
        vec![
            "instances".into(),
            format!("{} of {} ({})", m.completed, m.shard_instances, m.state),
        ],
        vec!["backend".into(), format!("{} on {}", m.backend, m.adapter)],
        vec![
            "step".into(),
            format!(
                "{} ({} – {})",
                m.dt.choice,
                quantity("dt", m.dt.min),
                quantity("dt", m.dt.max)
            ),
        ],
        vec![
            "wall time".into(),
            format!("{} s", number(m.timings.wall_s + m.timings.earlier_wall_s)),
        ],
        vec!["prsm".into(), m.prsm_version.clone()],
    ];
    format!(
        "<section id=\"run\"><h2>Run</h2>\n{}{}</section>\n",
        table_html(&["", ""], &rows),
        csv_links(&["manifest.json"])
    )
}

/// Any other CSV table of the run directory (`sensitivity.csv`), numbers in their column's
/// display unit.
pub fn csv_section(dir: &Path, file: &str, title: &str) -> Result<String> {
    Ok(match read_optional(&dir.join(file))? {
        None => String::new(),
        Some(t) => format!(
            "<section id=\"{}\"><h2>{title}</h2>\n{}{}{}</section>\n",
            file.trim_end_matches(".csv"),
            human_table(&t),
            more(t.rows.len(), file),
            csv_links(&[file])
        ),
    })
}

/// A CSV table for the eye: numbers in their column's display unit.
fn human_table(t: &Table) -> String {
    let header: Vec<&str> = t.header.iter().map(String::as_str).collect();
    let rows: Vec<Vec<String>> = t
        .rows
        .iter()
        .take(MAX_ROWS)
        .map(|r| r.iter().zip(&t.header).map(|(v, h)| cell(h, v)).collect())
        .collect();
    table_html(&header, &rows)
}
