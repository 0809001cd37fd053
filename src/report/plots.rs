//! The plots of the report, chosen from the sweep's axes: curves for one grid axis, a map per
//! metric (and curves grouped by the second axis) for two, curves of the first two for more,
//! histograms for random axes (Monte Carlo, LHS) or for draws of a single point; a Bode plot
//! when the run has the first-harmonic metrics over frequency.
//!
//! Ordered by relevance: the metrics the requirements name first (without requirements, the
//! dyn_stiffness the turning points are of), each with its map, then its curves, every curve and
//! histogram with a dashed red line at the requirement; then the Bode plot and the bifurcation
//! diagram; then the other metrics' maps and curves.

use super::html::escape;
use crate::analysis::{varied_grid_axes, Requirement};
use crate::error::Result;
use crate::output::tables::{FREQUENCY_AXIS, TURNING_METRIC};
use crate::output::Manifest;
use crate::plot::bode::{bode_from_dir, render_bode, MAGNITUDE, PHASE};
use crate::plot::hist::render_histogram;
use crate::plot::map::{map_from_dir, render_map};
use crate::plot::{render_svg, series_from_dir, Figure, Legend, Level, Table};
use crate::stats::counts_in_statistics;
use std::path::Path;

struct Plot {
    caption: String,
    svg: String,
}

/// The plots section; `reqs` the requirements judged (their metrics come first, with lines).
pub fn section(dir: &Path, m: &Manifest, reqs: &[Requirement]) -> Result<String> {
    let plots = choose(dir, m, reqs)?;
    if plots.is_empty() {
        return Ok(String::new());
    }
    let mut o = String::from("<section id=\"plots\"><h2>Plots</h2>\n");
    for p in plots {
        // The SVG goes inline; its XML declaration, if any, has no place inside HTML.
        let svg = p.svg.trim_start_matches(|c| c != '<');
        let svg = match svg.strip_prefix("<?xml") {
            Some(rest) => rest.split_once("?>").map_or(rest, |(_, r)| r).trim_start(),
            None => svg,
        };
        o += &format!(
            "<figure>\n{svg}\n<figcaption>{}</figcaption>\n</figure>\n",
            escape(&p.caption)
        );
    }
    o += "</section>\n";
    Ok(o)
}

/// The requirements on `metric` as lines.
fn levels(reqs: &[Requirement], metric: &str) -> Vec<Level> {
    reqs.iter()
        .filter(|r| r.metric == metric)
        .map(|r| Level {
            label: format!("requirement {}", r.display()),
            y: r.threshold,
        })
        .collect()
}

/// " Dashed red: the requirement …" for a caption, when there is one.
fn level_caption(levels: &[Level]) -> String {
    if levels.is_empty() {
        return String::new();
    }
    let names: Vec<&str> = levels
        .iter()
        .map(|l| l.label.trim_start_matches("requirement "))
        .collect();
    format!("; dashed red: the requirement {}", names.join(", "))
}

fn curves(dir: &Path, x: &str, y: &str, group: Option<&str>, reqs: &[Requirement]) -> Result<Plot> {
    let mut fig = Figure::of(format!("{y} against {x}"), x, y);
    fig.logx = x == FREQUENCY_AXIS;
    fig.legend = Legend::UpperRight;
    let band = if group.is_none() {
        Some(("p05", "p95"))
    } else {
        None
    };
    fig.series = series_from_dir(dir, x, y, group, band)?;
    fig.levels = levels(reqs, y);
    let caption = match group {
        Some(g) => format!("{y} (cell mean) against {x}, one curve per {g}"),
        None => format!("{y} (cell mean, band p05–p95) against {x}"),
    } + &level_caption(&fig.levels);
    Ok(Plot {
        caption,
        svg: render_svg(&fig, "report.html")?,
    })
}

/// The bifurcation diagram over frequency (grouped by the other varied axis, if any), when the
/// run kept Poincaré samples (`[output] poincare`).
fn bifurcation(dir: &Path, varied: &[String]) -> Result<Option<Plot>> {
    use crate::plot::bifurcation::{bifurcation_from_dir, POINCARE_COLUMN};
    if !varied.iter().any(|a| a == FREQUENCY_AXIS) {
        return Ok(None);
    }
    let t = Table::read(&dir.join("instances.csv"))?;
    let has = t
        .column(POINCARE_COLUMN)
        .is_some_and(|c| t.rows.iter().any(|r| !r[c].is_empty()));
    if !has {
        return Ok(None);
    }
    let group = varied
        .iter()
        .find(|a| *a != FREQUENCY_AXIS)
        .map(String::as_str);
    let mut fig = Figure::of(
        "Bifurcation diagram: x_N once per load period",
        FREQUENCY_AXIS,
        "nut_displacement",
    );
    fig.logx = true;
    fig.series = bifurcation_from_dir(dir, FREQUENCY_AXIS, group)?;
    let caption = format!(
        "bifurcation diagram: x_N at the start of each load period of the measuring window, \
         against frequency{}; one point per period for a period-1 response, k for period-k, a \
         cloud for a non-periodic one",
        group.map_or(String::new(), |g| format!(", one colour per {g}"))
    );
    Ok(Some(Plot {
        caption,
        svg: render_svg(&fig, "report.html")?,
    }))
}

/// The run's metrics split into the primary ones, plotted first, and the others: the metrics
/// the requirements name; without requirements, the stiffness whose turning point the tables
/// report ([`TURNING_METRIC`]), where the run has it.
fn by_relevance(metrics: &[String], reqs: &[Requirement]) -> (Vec<String>, Vec<String>) {
    let primary = |y: &String| {
        if reqs.is_empty() {
            y == TURNING_METRIC
        } else {
            reqs.iter().any(|r| &r.metric == y)
        }
    };
    metrics.iter().cloned().partition(primary)
}

fn has_bode(m: &Manifest, varied: &[String]) -> bool {
    varied.iter().any(|a| a == FREQUENCY_AXIS)
        && [MAGNITUDE, PHASE]
            .iter()
            .all(|k| m.metrics.iter().any(|x| x == k))
}

fn choose(dir: &Path, m: &Manifest, reqs: &[Requirement]) -> Result<Vec<Plot>> {
    let varied = varied_grid_axes(m);
    let axes = m.axis_names();
    let random = m.axes.iter().any(|a| a.kind == "random");
    let (primary, others) = by_relevance(&m.metrics, reqs);
    // The plots of the primary metrics, and those of the others after the Bode plot.
    let (mut first, mut maps, mut rest) = (vec![], vec![], vec![]);
    let mut group = None;
    match varied.len() {
        0 => {}
        1 => {
            for y in primary.iter().chain(&others) {
                let p = curves(dir, &varied[0], y, None, reqs)?;
                if primary.contains(y) {
                    first.push(p)
                } else {
                    rest.push(p)
                }
            }
        }
        n => {
            // Frequency goes on the map's log x axis; otherwise the first axis.
            let (x, g) = match varied.iter().position(|a| a == FREQUENCY_AXIS) {
                Some(i) => (
                    varied[i].clone(),
                    varied[if i == 0 { 1 } else { 0 }].clone(),
                ),
                None => (varied[0].clone(), varied[1].clone()),
            };
            for y in primary.iter().chain(&others) {
                let is_primary = primary.contains(y);
                if n == 2 {
                    let data = map_from_dir(dir, &axes, &m.metrics, &x, &g, y)?;
                    let p = Plot {
                        caption: format!(
                            "{y} over {x} and {g}: cell means; red line: turning point per row; hatched: sensitive or with failed instances; lined: a non-periodic response"
                        ),
                        svg: render_map(&data, &format!("{y} over {x} and {g}"), "report.html")?,
                    };
                    if is_primary {
                        first.push(p)
                    } else {
                        maps.push(p)
                    }
                }
                let mut p = curves(dir, &x, y, Some(&g), reqs)?;
                if n > 2 {
                    p.caption += &format!(" (pooling {})", varied[2..].join(", "));
                }
                if is_primary {
                    first.push(p)
                } else {
                    rest.push(p)
                }
            }
            group = Some(g);
        }
    }
    let mut out = first;
    if has_bode(m, &varied) {
        let b = bode_from_dir(dir, &m.metrics, group.as_deref())?;
        out.push(Plot {
            caption: match &group {
                Some(g) => format!("complex dynamic stiffness, one curve per {g}"),
                None => "complex dynamic stiffness".into(),
            },
            svg: render_bode(
                &b,
                "complex dynamic stiffness (first harmonic)",
                "report.html",
            )?,
        });
    }
    if let Some(p) = bifurcation(dir, &varied)? {
        out.push(p);
    }
    out.extend(maps);
    out.extend(rest);
    if random || (varied.is_empty() && m.completed > 1) {
        let t = Table::read(&dir.join("instances.csv"))?;
        let si = t.column("status");
        for y in primary.iter().chain(&others) {
            let Some(c) = t.column(y) else { continue };
            let v: Vec<f64> = t
                .rows
                .iter()
                .filter(|r| si.is_none_or(|s| counts_in_statistics(&r[s])))
                .filter_map(|r| r[c].parse().ok())
                .collect();
            if v.iter().any(|x: &f64| x.is_finite()) {
                let lv = levels(reqs, y);
                out.push(Plot {
                    caption: format!("histogram of {y} over {} instances", v.len())
                        + &level_caption(&lv),
                    svg: render_histogram(
                        y,
                        &v,
                        &lv,
                        &format!("{y} over the instances"),
                        "report.html",
                    )?,
                });
            }
        }
    }
    Ok(out)
}
