//! Bar charts of the indices: one SVG per cell and metric, factors sorted by importance, S1 and
//! ST side by side (Sobol') or μ* and σ (Morris), with the 95 % bootstrap intervals as whiskers.

use super::analysis::{FactorResult, MetricResult, RunAnalysis};
use super::design::Method;
use crate::error::{PrsmError, Result};
use plotters::prelude::*;
use std::path::Path;

const FIRST: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const SECOND: RGBColor = RGBColor(0xd6, 0x27, 0x28);

/// A bar of the chart: its value and interval.
struct Bar {
    value: f64,
    lo: f64,
    hi: f64,
}

fn bars(f: &FactorResult) -> [Bar; 2] {
    match f {
        FactorResult::Sobol {
            s1,
            s1_ci,
            st,
            st_ci,
        } => [
            Bar {
                value: *s1,
                lo: s1_ci.lo,
                hi: s1_ci.hi,
            },
            Bar {
                value: *st,
                lo: st_ci.lo,
                hi: st_ci.hi,
            },
        ],
        FactorResult::Morris {
            mu_star,
            mu_star_ci,
            sigma,
            sigma_ci,
            ..
        } => [
            Bar {
                value: *mu_star,
                lo: mu_star_ci.lo,
                hi: mu_star_ci.hi,
            },
            Bar {
                value: *sigma,
                lo: sigma_ci.lo,
                hi: sigma_ci.hi,
            },
        ],
    }
}

/// File name of the chart of `metric` in cell `cell` (of `cells`).
pub fn file_name(metric: &str, cell: u64, cells: usize) -> String {
    if cells > 1 {
        format!("sensitivity_{metric}_cell{cell}.svg")
    } else {
        format!("sensitivity_{metric}.svg")
    }
}

fn draw(path: &Path, title: &str, names: &[String], m: &MetricResult, sobol: bool) -> Result<()> {
    let err = |e: Box<dyn std::error::Error + Send + Sync>| PrsmError::Plot {
        path: path.display().to_string(),
        source: e,
    };
    let mut order: Vec<usize> = (0..m.factors.len()).collect();
    order.sort_by(|&x, &y| {
        m.factors[y]
            .importance()
            .total_cmp(&m.factors[x].importance())
    });
    let all: Vec<[Bar; 2]> = order.iter().map(|&i| bars(&m.factors[i])).collect();
    let top = all
        .iter()
        .flatten()
        .flat_map(|b| [b.value, b.hi])
        .filter(|v| v.is_finite())
        .fold(if sobol { 1.0f64 } else { 0.0 }, f64::max)
        .max(1e-300);
    let bottom = all
        .iter()
        .flatten()
        .flat_map(|b| [b.value, b.lo])
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::min);
    let n = order.len();
    // Rendered in memory, so the file on disk is written whole or not at all.
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 540)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(Box::new(e)))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5f64..n as f64 - 0.5, bottom * 1.05..top * 1.05)
            .map_err(|e| err(Box::new(e)))?;
        let label = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-9 && i >= 0.0 && (i as usize) < n {
                names[order[i as usize]].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n.max(1))
            .x_label_formatter(&label)
            .y_desc(if sobol {
                "index"
            } else {
                "per unit probability"
            })
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(Box::new(e)))?;
        let legend = if sobol {
            ["S1", "ST"]
        } else {
            ["mu*", "sigma"]
        };
        for (s, color) in [FIRST, SECOND].into_iter().enumerate() {
            let x0 = |i: usize| i as f64 - 0.38 + 0.38 * s as f64;
            chart
                .draw_series(
                    all.iter()
                        .enumerate()
                        .filter(|(_, b)| b[s].value.is_finite())
                        .map(|(i, b)| {
                            Rectangle::new(
                                [(x0(i), 0.0), (x0(i) + 0.36, b[s].value)],
                                color.mix(0.8).filled(),
                            )
                        }),
                )
                .map_err(|e| err(Box::new(e)))?
                .label(legend[s])
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled())
                });
            chart
                .draw_series(
                    all.iter()
                        .enumerate()
                        .filter(|(_, b)| b[s].lo.is_finite() && b[s].hi.is_finite())
                        .map(|(i, b)| {
                            let x = x0(i) + 0.18;
                            PathElement::new(
                                vec![(x, b[s].lo), (x, b[s].hi)],
                                BLACK.stroke_width(1),
                            )
                        }),
                )
                .map_err(|e| err(Box::new(e)))?;
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(Box::new(e)))?;
        root.present().map_err(|e| err(Box::new(e)))?;
    }
    crate::output::atomic::write(path, buf)
}

/// Writes one chart per cell and metric into `dir`; returns the file names.
pub fn write_all(a: &RunAnalysis, dir: &Path) -> Result<Vec<String>> {
    let sobol = matches!(a.design.method, Method::Sobol { .. });
    let mut out = Vec::new();
    for c in &a.cells {
        for m in &c.metrics {
            let name = file_name(&m.metric, c.cell, a.cells.len());
            let at: Vec<String> = a
                .grid_axes
                .iter()
                .zip(&c.key)
                .map(|(k, v)| format!("{k} = {v}"))
                .collect();
            let what = if sobol {
                "Sobol' indices"
            } else {
                "Morris μ*, σ"
            };
            let title = if at.is_empty() {
                format!("{what} of {}", m.metric)
            } else {
                format!("{what} of {} at {}", m.metric, at.join(", "))
            };
            draw(&dir.join(&name), &title, &a.design.factors, m, sobol)?;
            out.push(name);
        }
    }
    Ok(out)
}
