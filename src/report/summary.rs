//! The summary at the top of the report: what was run, the verdicts (status, numerical error,
//! validation, steady state), the requirement yields and the tolerance answer, in display units
//! and in the words `prsm run` and `prsm stats` print.

use super::answers::{totals, Answers};
use super::html::{escape, table_html};
use super::verdict::{self, Verdict};
use crate::analysis::yield_table::ALL;
use crate::analysis::Requirement;
use crate::error::Result;
use crate::format::{axis_label, cell, number, percent, quantity};
use crate::output::manifest::AxisRecord;
use crate::output::Manifest;
use crate::stats::counts_in_statistics;
use std::path::Path;

/// The summary section.
pub fn section(dir: &Path, m: &Manifest, answers: Option<&Answers>) -> Result<String> {
    let mut o = String::from("<section id=\"summary\"><h2>Summary</h2>\n");
    o += &format!("<p>{}</p>\n", escape(&what_was_run(m)));
    let mut verdicts = vec![status(m)];
    if let Some(n) = &m.numerical {
        verdicts.push(verdict::numerical(n));
    }
    verdicts.push(verdict::validation(m.validation.as_ref()));
    if let Some(s) = verdict::steady(dir)? {
        verdicts.push(s);
    }
    o += "<ul class=\"verdicts\">\n";
    for v in &verdicts {
        let class = match v.pass {
            Some(true) => "pass",
            Some(false) => "fail",
            None => "none",
        };
        o += &format!("<li class=\"{class}\">{}</li>\n", escape(&v.text));
    }
    o += "</ul>\n";
    if let Some(a) = answers {
        o += &requirements(a);
        o += &tolerance(a);
    }
    o += "</section>\n";
    Ok(o)
}

/// One sentence: scenario, axes with their ranges, draws, instances, backend, wall time.
pub fn what_was_run(m: &Manifest) -> String {
    let axes: Vec<String> = m.axes.iter().map(axis_text).collect();
    let over = if axes.is_empty() {
        "a single point".to_string()
    } else if m.mode == crate::output::manifest::POINTS_MODE {
        // Zipped lists, not crossed, and in the caller's order (their first and last are no
        // range): the points and the keys they set.
        format!(
            "{} listed points of {}",
            m.cells,
            m.axes
                .iter()
                .map(|a| a.key.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        format!("{} over {}", m.mode, axes.join(" × "))
    };
    format!(
        "A {} run, {over}, {} draw{} per point: {} of {} instances ({}), {} backend ({}), {} s.",
        m.scenario,
        m.draws,
        if m.draws == 1 { "" } else { "s" },
        m.completed,
        m.shard_instances,
        m.state,
        m.backend,
        m.adapter,
        number(m.timings.wall_s + m.timings.earlier_wall_s)
    )
}

/// `error_sd (5 values, 0.44–1.1 µm)`; a random axis by its distribution.
fn axis_text(a: &AxisRecord) -> String {
    let values: Vec<f64> = a
        .values
        .as_array()
        .map(|v| v.iter().filter_map(serde_json::Value::as_f64).collect())
        .unwrap_or_default();
    // A points sweep's list is in point order and may repeat a value: its range is its least
    // and greatest value, and one value at every point is a constant.
    let lo = values.iter().copied().reduce(f64::min);
    let hi = values.iter().copied().reduce(f64::max);
    match (a.kind.as_str(), lo, hi) {
        ("grid", Some(lo), Some(hi)) if lo != hi => format!(
            "{} ({} values, {} – {})",
            a.key,
            values.len(),
            quantity(&a.key, lo),
            quantity(&a.key, hi)
        ),
        ("grid", Some(v), _) => format!("{} = {}", a.key, quantity(&a.key, v)),
        _ => format!("{} ({}: {})", a.key, a.kind, a.values),
    }
}

/// The status counts as a verdict: every instance usable, or how many are not.
fn status(m: &Manifest) -> Verdict {
    let counts: Vec<String> = m
        .status_counts
        .iter()
        .map(|(k, v)| format!("{v} {k}"))
        .collect();
    let bad: u64 = m
        .status_counts
        .iter()
        .filter(|(k, _)| !counts_in_statistics(k))
        .map(|(_, v)| *v)
        .sum();
    let text = if bad == 0 {
        format!("status: {} (every instance usable)", counts.join(", "))
    } else {
        format!(
            "status: {} ({bad} without valid metrics, left out of the statistics and counted as failures in the yield)",
            counts.join(", ")
        )
    };
    Verdict {
        pass: Some(bad == 0),
        text,
    }
}

/// The cell `key` of the grouping axes `by`, in display units: `error_sd = 0.44 µm, …`.
pub fn cell_text(by: &[String], key: &[String]) -> String {
    if by.is_empty() {
        return "the whole run".into();
    }
    by.iter()
        .zip(key)
        .map(|(a, v)| format!("{a} = {}", cell(a, v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A yield row's requirement for the eye: `dyn_stiffness ≥ 80 N/µm`, `all requirements`.
pub fn requirement_text(text: &str) -> String {
    if text == ALL {
        return "all requirements".into();
    }
    Requirement::shown(text)
}

fn requirements(a: &Answers) -> String {
    let mut names: Vec<String> = a.reqs.iter().map(Requirement::text).collect();
    if a.rows.iter().any(|r| r.requirement == ALL) {
        names.push(ALL.into());
    }
    let rows: Vec<Vec<String>> = names
        .iter()
        .map(|name| {
            let (n, pass, worst) = totals(&a.rows, name);
            vec![
                requirement_text(name),
                format!("{pass} of {n}"),
                worst.map_or("-".into(), |w| {
                    format!(
                        "{} ({} – {}) at {}",
                        percent(w.yield_),
                        percent(w.interval.lo),
                        percent(w.interval.hi),
                        cell_text(&a.by, &w.key)
                    )
                }),
            ]
        })
        .collect();
    format!(
        "<h3>Requirements</h3>\n{}",
        table_html(
            &[
                "requirement",
                "instances passing (all cells)",
                "lowest cell yield (Wilson 95 %)"
            ],
            &rows
        )
    )
}

fn tolerance(a: &Answers) -> String {
    let Some(t) = &a.tolerance else {
        return "<p>No tolerance allocated yet: <code>prsm stats DIR --target 0.95</code> finds the largest tolerance whose yield meets a target (and refreshes this page).</p>\n".into();
    };
    let mut header: Vec<String> = t.others.iter().map(|b| axis_label(b)).collect();
    header.extend(["requirement".to_string(), format!("allowed {}", t.axis)]);
    let rows: Vec<Vec<String>> = t
        .rows
        .iter()
        .map(|r| {
            let mut f: Vec<String> = t
                .others
                .iter()
                .zip(&r.key)
                .map(|(a, v)| match v.parse::<f64>() {
                    Ok(x) => number(x * crate::plot::factor(a)),
                    Err(_) => v.clone(),
                })
                .collect();
            f.push(requirement_text(&r.requirement));
            f.push(r.text(&t.axis));
            f
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    format!(
        "<h3>Tolerance</h3>\n<p>The largest {} whose yield's 95 % lower bound meets {}:</p>\n{}",
        escape(&t.axis),
        percent(t.target),
        table_html(&h, &rows)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(key: &str, values: serde_json::Value) -> AxisRecord {
        AxisRecord {
            key: key.into(),
            section: "harmonic".into(),
            kind: "grid".into(),
            values,
        }
    }

    #[test]
    fn an_axis_reads_as_its_range_or_its_one_value() {
        let f = axis_text(&grid("frequency", serde_json::json!([300.0, 100.0, 200.0])));
        assert!(f.starts_with("frequency (3 values, 100"), "{f}");
        assert!(f.contains("– 300"), "{f}");
        let c = axis_text(&grid("frequency", serde_json::json!([150.0, 150.0])));
        assert!(c.starts_with("frequency = 150"), "{c}");
    }
}
