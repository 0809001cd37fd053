//! The plots of the report, chosen from the sweep's axes: curves for one grid axis, a map per
//! metric (and curves grouped by the second axis) for two, curves of the first two for more,
//! histograms for random axes (Monte Carlo, LHS) or for draws of a single point; a Bode plot
//! when the run has the first-harmonic metrics over frequency.

use super::html::escape;
use crate::analysis::varied_grid_axes;
use crate::error::Result;
use crate::output::tables::FREQUENCY_AXIS;
use crate::output::Manifest;
use crate::plot::bode::{bode_from_dir, render_bode, MAGNITUDE, PHASE};
use crate::plot::hist::render_histogram;
use crate::plot::map::{map_from_dir, render_map};
use crate::plot::{render_svg, series_from_dir, Figure, Legend, Table};
use crate::stats::counts_in_statistics;
use std::path::Path;

struct Plot {
    caption: String,
    svg: String,
}

/// The plots section.
pub fn section(dir: &Path, m: &Manifest) -> Result<String> {
    let plots = choose(dir, m)?;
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

fn curves(dir: &Path, x: &str, y: &str, group: Option<&str>) -> Result<Plot> {
    let mut fig = Figure::of(format!("{y} against {x}"), x, y);
    fig.logx = x == FREQUENCY_AXIS;
    fig.legend = Legend::UpperRight;
    let band = if group.is_none() {
        Some(("p05", "p95"))
    } else {
        None
    };
    fig.series = series_from_dir(dir, x, y, group, band)?;
    let caption = match group {
        Some(g) => format!("{y} (cell mean) against {x}, one curve per {g}"),
        None => format!("{y} (cell mean, band p05–p95) against {x}"),
    };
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

fn choose(dir: &Path, m: &Manifest) -> Result<Vec<Plot>> {
    let varied = varied_grid_axes(m);
    let axes = m.axis_names();
    let random = m.axes.iter().any(|a| a.kind == "random");
    let mut out = vec![];
    match varied.len() {
        0 => {}
        1 => {
            for y in &m.metrics {
                out.push(curves(dir, &varied[0], y, None)?);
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
            if n == 2 {
                for z in &m.metrics {
                    let data = map_from_dir(dir, &axes, &m.metrics, &x, &g, z)?;
                    out.push(Plot {
                        caption: format!(
                            "{z} over {x} and {g}: cell means; red line: turning point per row; hatched: sensitive or with failed instances; lined: a non-periodic response"
                        ),
                        svg: render_map(&data, &format!("{z} over {x} and {g}"), "report.html")?,
                    });
                }
            }
            for y in &m.metrics {
                let mut p = curves(dir, &x, y, Some(&g))?;
                if n > 2 {
                    p.caption += &format!(" (pooling {})", varied[2..].join(", "));
                }
                out.push(p);
            }
            if varied.iter().any(|a| a == FREQUENCY_AXIS)
                && [MAGNITUDE, PHASE]
                    .iter()
                    .all(|k| m.metrics.iter().any(|x| x == k))
            {
                let b = bode_from_dir(dir, &m.metrics, Some(&g))?;
                out.push(Plot {
                    caption: format!("complex dynamic stiffness, one curve per {g}"),
                    svg: render_bode(
                        &b,
                        "complex dynamic stiffness (first harmonic)",
                        "report.html",
                    )?,
                });
            }
        }
    }
    if varied.len() == 1
        && varied[0] == FREQUENCY_AXIS
        && [MAGNITUDE, PHASE]
            .iter()
            .all(|k| m.metrics.iter().any(|x| x == k))
    {
        let b = bode_from_dir(dir, &m.metrics, None)?;
        out.push(Plot {
            caption: "complex dynamic stiffness".into(),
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
    if random || (varied.is_empty() && m.completed > 1) {
        let t = Table::read(&dir.join("instances.csv"))?;
        let si = t.column("status");
        for y in &m.metrics {
            let Some(c) = t.column(y) else { continue };
            let v: Vec<f64> = t
                .rows
                .iter()
                .filter(|r| si.is_none_or(|s| counts_in_statistics(&r[s])))
                .filter_map(|r| r[c].parse().ok())
                .collect();
            if v.iter().any(|x: &f64| x.is_finite()) {
                out.push(Plot {
                    caption: format!("histogram of {y} over {} instances", v.len()),
                    svg: render_histogram(
                        y,
                        &v,
                        &[],
                        &format!("{y} over the instances"),
                        "report.html",
                    )?,
                });
            }
        }
    }
    Ok(out)
}
