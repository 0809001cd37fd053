//! `prsm report`: one self-contained HTML page per run directory (inline SVG, no script, no
//! network), which a person opens instead of the CSV files: the spec as run, the status
//! counts, the numerical-error verdict, the statistics per cell in human units, yield and
//! tolerance answers, the sensitivity table, and the plots that fit the sweep's axes.

mod html;
mod plots;
pub mod verdict;

use crate::analysis::{self, requirement, yield_table};
use crate::error::Result;
use crate::format::{axis_label, cell, number, percent};
use crate::output::Manifest;
use crate::plot::Table;
use html::{escape, table_html};
use std::path::{Path, PathBuf};

/// File name of the page in a run directory.
pub const REPORT_FILE: &str = "report.html";

/// Rows of the per-cell statistics shown before the rest is left to summary.csv.
const MAX_CELL_ROWS: usize = 500;

/// The page of run directory `dir`.
pub fn render(dir: &Path) -> Result<String> {
    let m = Manifest::read(dir)?;
    let mut body = String::new();
    body += &format!("<h1>{}</h1>\n", escape(&m.name));
    body += &overview(dir, &m);
    body += &status_section(&m);
    body += &numerical_section(dir)?;
    body += &yield_section(dir, &m)?;
    body += &csv_section(dir, "sensitivity.csv", "Sensitivity")?;
    body += &statistics_section(dir, &m)?;
    body += &plots::section(dir, &m)?;
    body += &spec_section(dir, &m);
    Ok(html::page(&format!("prsm report: {}", m.name), &body))
}

/// Writes DIR/report.html whole or not at all; returns its path.
pub fn write(dir: &Path) -> Result<PathBuf> {
    let page = render(dir)?;
    let path = dir.join(REPORT_FILE);
    crate::output::atomic::write(&path, page)?;
    Ok(path)
}

fn overview(dir: &Path, m: &Manifest) -> String {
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
            "wall time".into(),
            format!("{} s", number(m.timings.wall_s + m.timings.earlier_wall_s)),
        ],
        vec!["prsm".into(), m.prsm_version.clone()],
    ];
    format!(
        "<section id=\"run\"><h2>Run</h2>\n{}</section>\n",
        table_html(&["", ""], &rows)
    )
}

fn status_section(m: &Manifest) -> String {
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
        "<section id=\"status\"><h2>Status counts</h2>\n<p>{} instances compared with a run at half their step (the error check and the step check, docs/accuracy.md).</p>\n{}</section>\n",
        m.reruns,
        table_html(&["status", "instances", "share"], &rows)
    )
}

fn read_optional(dir: &Path, name: &str) -> Result<Option<Table>> {
    let p = dir.join(name);
    if p.exists() {
        Table::read(&p).map(Some)
    } else {
        Ok(None)
    }
}

fn numerical_section(dir: &Path) -> Result<String> {
    let mut o = String::from("<section id=\"numerical\"><h2>Numerical error</h2>\n");
    let summary = read_optional(dir, "summary.csv")?;
    let col = |t: &Table, c: &str| t.column(c);
    match summary
        .as_ref()
        .and_then(|t| col(t, "numerical_error").map(|c| (t, c)))
    {
        None => o +=
            "<p class=\"verdict\">not measured (summary.csv has no numerical_error column)</p>\n",
        Some((t, c)) => {
            let mi = t.column("metric");
            let mut worst: Vec<(String, f64)> = vec![];
            for r in &t.rows {
                let name = mi.map_or("-".to_string(), |i| r[i].clone());
                let v: f64 = r[c].parse().unwrap_or(f64::NAN);
                match worst.iter_mut().find(|w| w.0 == name) {
                    Some(w) => {
                        if v.is_finite() && (w.1.is_nan() || v > w.1) {
                            w.1 = v;
                        }
                    }
                    None => worst.push((name, v)),
                }
            }
            o += "<p class=\"verdict\">measured: the largest numerical_error of any cell, per metric (summary.csv).</p>\n";
            let rows: Vec<Vec<String>> = worst
                .iter()
                .map(|(k, v)| {
                    let e = if v.is_finite() {
                        crate::format::percent(*v)
                    } else {
                        "–".to_string()
                    };
                    vec![k.clone(), e]
                })
                .collect();
            o += &table_html(&["metric", "largest numerical_error"], &rows);
        }
    }
    if let Some(t) = &summary {
        if let Some(si) = t.column("sensitive") {
            let n = t
                .rows
                .iter()
                .filter(|r| matches!(r[si].trim(), "true" | "1"))
                .count();
            o += &format!(
                "<p>{n} of {} rows of summary.csv are flagged sensitive.</p>\n",
                t.rows.len()
            );
        }
    }
    o += "</section>\n";
    Ok(o)
}

fn yield_section(dir: &Path, m: &Manifest) -> Result<String> {
    let reqs = requirement::from_manifest_spec(&m.spec);
    let file = read_optional(dir, analysis::YIELD_FILE)?;
    if reqs.is_empty() && file.is_none() {
        return Ok(String::new());
    }
    let mut o = String::from("<section id=\"yield\"><h2>Yield against the requirements</h2>\n");
    o += "<p>Pass: status ok or step_limited, and the value meets the requirement. Instances without valid metrics (not ok) count as failures. Interval: Wilson 95 %.</p>\n";
    let table = match file {
        Some(t) => t,
        None => {
            let by = m.grid_axes();
            let rows = yield_table::compute(&dir.join("instances.csv"), &by, &reqs)?;
            let (header, rows) = yield_table::to_text(&by, &rows);
            Table { header, rows }
        }
    };
    o += &human_table(&table, MAX_CELL_ROWS);
    if let Some(t) = read_optional(dir, analysis::TOLERANCE_FILE)? {
        o += "<h3>Tolerance allocation</h3>\n<p>The largest tolerance whose yield's Wilson lower bound meets the target, interpolated between grid values (tolerance.csv).</p>\n";
        o += &human_table(&t, MAX_CELL_ROWS);
    }
    o += "</section>\n";
    Ok(o)
}

fn csv_section(dir: &Path, file: &str, title: &str) -> Result<String> {
    Ok(match read_optional(dir, file)? {
        None => String::new(),
        Some(t) => format!(
            "<section id=\"{}\"><h2>{title}</h2>\n<p>From {file}.</p>\n{}</section>\n",
            file.trim_end_matches(".csv"),
            human_table(&t, MAX_CELL_ROWS)
        ),
    })
}

/// A CSV table for the eye: numbers in their column's display unit.
fn human_table(t: &Table, max_rows: usize) -> String {
    let header: Vec<&str> = t.header.iter().map(String::as_str).collect();
    let rows: Vec<Vec<String>> = t
        .rows
        .iter()
        .take(max_rows)
        .map(|r| {
            r.iter()
                .zip(&t.header)
                .map(|(v, h)| match v.parse::<f64>() {
                    Ok(x)
                        if matches!(
                            h.as_str(),
                            "yield" | "wilson95_lo" | "wilson95_hi" | "target"
                        ) =>
                    {
                        percent(x)
                    }
                    Ok(_) => cell(h, v),
                    Err(_) => v.clone(),
                })
                .collect()
        })
        .collect();
    let mut o = table_html(&header, &rows);
    if t.rows.len() > max_rows {
        o += &format!(
            "<p>… {} more rows in the CSV file.</p>\n",
            t.rows.len() - max_rows
        );
    }
    o
}

fn statistics_section(dir: &Path, m: &Manifest) -> Result<String> {
    let Some(t) = read_optional(dir, "summary.csv")? else {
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
    let mut metrics: Vec<String> = vec![];
    let mut cells: Vec<CellText> = vec![];
    for r in &t.rows {
        let key: Vec<String> = axes.iter().map(|(i, _)| r[*i].clone()).collect();
        let name = r[mi].clone();
        if !metrics.contains(&name) {
            metrics.push(name.clone());
        }
        let (mv, sv): (f64, f64) = (
            r[mean].parse().unwrap_or(f64::NAN),
            r[std].parse().unwrap_or(f64::NAN),
        );
        let f = crate::format::display_unit(&name).map_or(1.0, |d| d.factor);
        let text = if sv.is_finite() && sv > 0.0 {
            format!("{} ± {} (n {})", number(mv * f), number(sv * f), r[n])
        } else {
            format!("{} (n {})", number(mv * f), r[n])
        };
        match cells.iter_mut().find(|c| c.key == key) {
            Some(c) => c.values.push((name, text)),
            None => cells.push(CellText {
                key,
                values: vec![(name, text)],
            }),
        }
    }
    let mut header: Vec<String> = axes.iter().map(|(_, a)| axis_label(a)).collect();
    header.extend(metrics.iter().map(|k| axis_label(k)));
    let rows: Vec<Vec<String>> = cells
        .iter()
        .take(MAX_CELL_ROWS)
        .map(|c| {
            let (key, vals) = (&c.key, &c.values);
            let mut f: Vec<String> = key
                .iter()
                .zip(&axes)
                .map(|(v, (_, a))| match v.parse::<f64>() {
                    Ok(x) => number(x * crate::format::display_unit(a).map_or(1.0, |d| d.factor)),
                    Err(_) => v.clone(),
                })
                .collect();
            for k in &metrics {
                f.push(
                    vals.iter()
                        .find(|v| &v.0 == k)
                        .map_or("-".into(), |v| v.1.clone()),
                );
            }
            f
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut o = String::from("<section id=\"statistics\"><h2>Statistics per cell</h2>\n<p>Mean ± sample standard deviation over the instances of each cell (n: values used), in the units of the header; every digit is in summary.csv.</p>\n");
    o += &table_html(&h, &rows);
    if cells.len() > MAX_CELL_ROWS {
        o += &format!(
            "<p>… {} more cells in summary.csv.</p>\n",
            cells.len() - MAX_CELL_ROWS
        );
    }
    o += "</section>\n";
    Ok(o)
}

/// A cell's statistics as text: its axis values and (metric, "mean ± std (n)") pairs.
struct CellText {
    key: Vec<String>,
    values: Vec<(String, String)>,
}

fn spec_section(dir: &Path, m: &Manifest) -> String {
    let text = match std::fs::read_to_string(dir.join("spec.toml")) {
        Ok(t) => format!("<p>spec.toml of the run directory:</p>\n<pre>{}</pre>\n", escape(&t)),
        Err(_) => format!(
            "<p>The parsed spec as manifest.json records it (every value, defaults included):</p>\n<pre>{}</pre>\n<p>[sweep] as given:</p>\n<pre>{}</pre>\n",
            escape(&serde_json::to_string_pretty(&m.spec).unwrap_or_default()),
            escape(&serde_json::to_string_pretty(&m.sweep).unwrap_or_default())
        ),
    };
    format!("<section id=\"spec\"><h2>Spec as run</h2>\n{text}</section>\n")
}
