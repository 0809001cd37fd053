//! Heatmaps of a metric over two axes (`prsm plot --map`): log frequency on x, a colour bar in
//! the metric's display unit, the turning-point ridge across the rows, hatched cells that are
//! `sensitive` or hold failed instances.

use super::{log_ticks, plot_err, tick, Table};
use crate::error::{PrsmError, Result};
use crate::format::{axis_label, display_unit};
use crate::output::tables;
use plotters::prelude::*;
use std::path::Path;

/// A metric on a grid of two axes, in display units (docs/analysis.md).
#[derive(Debug, Clone, PartialEq)]
pub struct MapData {
    /// X axis key.
    pub x_name: String,
    /// Y axis key.
    pub y_name: String,
    /// Metric key.
    pub z_name: String,
    /// Distinct x values, ascending, in the x axis's display unit.
    pub xs: Vec<f64>,
    /// Distinct y values, ascending, in the y axis's display unit.
    pub ys: Vec<f64>,
    /// z[row of y][column of x], mean of the cell in the metric's display unit; NaN: no value.
    pub z: Vec<Vec<f64>>,
    /// Cells to hatch: flagged `sensitive` in summary.csv, or with instances left out of the
    /// statistics (failed status or non-finite value).
    pub hatched: Vec<Vec<bool>>,
    /// Cells with a non-periodic response (harmonic runs, `observe::steady`): lined across,
    /// unlike the hatching, since their mean is a statistic of a response that never repeats.
    pub non_periodic: Vec<Vec<bool>>,
    /// Logarithmic x axis (on for frequency).
    pub logx: bool,
}

/// One point of the ridge: the x of the row's turning point (refined, as turning_points.csv),
/// at the row's y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RidgePoint {
    /// x of the extremum, display unit.
    pub x: f64,
    /// The row's y, display unit.
    pub y: f64,
}

impl MapData {
    /// Builds the grid from cells (x, y, z, hatched) in display units; missing cells are NaN.
    pub fn from_cells(
        x_name: &str,
        y_name: &str,
        z_name: &str,
        cells: &[(f64, f64, f64, bool)],
    ) -> Self {
        let distinct = |f: fn(&(f64, f64, f64, bool)) -> f64| {
            let mut v: Vec<f64> = cells.iter().map(f).filter(|v| v.is_finite()).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        let xs = distinct(|c| c.0);
        let ys = distinct(|c| c.1);
        let mut z = vec![vec![f64::NAN; xs.len()]; ys.len()];
        let mut hatched = vec![vec![false; xs.len()]; ys.len()];
        let non_periodic = hatched.clone();
        for c in cells {
            let (Some(i), Some(j)) = (
                ys.iter().position(|v| *v == c.1),
                xs.iter().position(|v| *v == c.0),
            ) else {
                continue;
            };
            z[i][j] = c.2;
            hatched[i][j] |= c.3;
        }
        MapData {
            x_name: x_name.into(),
            y_name: y_name.into(),
            z_name: z_name.into(),
            logx: x_name == tables::FREQUENCY_AXIS && xs.first().is_some_and(|v| *v > 0.0),
            xs,
            ys,
            z,
            hatched,
            non_periodic,
        }
    }

    /// Marks the cell at (x, y) (display units) non-periodic.
    pub fn mark_non_periodic(&mut self, x: f64, y: f64) {
        if let (Some(i), Some(j)) = (
            self.ys.iter().position(|v| *v == y),
            self.xs.iter().position(|v| *v == x),
        ) {
            self.non_periodic[i][j] = true;
        }
    }

    /// Per row, the turning point of z over x (interior minimum, else interior maximum,
    /// refined in log x: [`crate::stats::turning_point`]); rows without one are left out.
    pub fn ridge(&self) -> Vec<RidgePoint> {
        self.ys
            .iter()
            .zip(&self.z)
            .filter_map(|(y, row)| {
                crate::stats::turning_point(&self.xs, row).map(|tp| RidgePoint {
                    x: tp.frequency,
                    y: *y,
                })
            })
            .collect()
    }
}

fn truthy(s: &str) -> bool {
    matches!(s.trim(), "true" | "1" | "yes")
}

/// The map of metric `z` over axes `x` and `y` of a run directory: the cell means recomputed
/// from instances.csv grouped by (x, y) (other axes pooled), hatched where summary.csv's
/// optional `sensitive` column says true for any of its rows at that (x, y) or where
/// instances were left out.
pub fn map_from_dir(
    dir: &Path,
    axes: &[String],
    metrics: &[String],
    x: &str,
    y: &str,
    z: &str,
) -> Result<MapData> {
    for (flag, a) in [("--x", x), ("--y", y)] {
        if !axes.iter().any(|k| k == a) {
            return Err(crate::suggest::unknown_name(
                flag,
                "axis",
                a,
                axes.iter().map(String::as_str),
            ));
        }
    }
    if x == y {
        return Err(PrsmError::invalid(
            "--y",
            "must be another axis than --x",
            y,
        ));
    }
    if !metrics.iter().any(|m| m == z) {
        return Err(crate::suggest::unknown_name(
            "--z",
            "metric",
            z,
            metrics.iter().map(String::as_str),
        ));
    }
    let by = [x.to_string(), y.to_string()];
    let t = tables::compute(&dir.join("instances.csv"), axes, &by, &[z.to_string()])?;
    let scale = |name: &str| display_unit(name).map_or(1.0, |d| d.factor);
    let (fx, fy, fz) = (scale(x), scale(y), scale(z));
    let mut sensitive: Vec<(String, String)> = vec![];
    let sp = dir.join("summary.csv");
    if sp.exists() {
        let s = Table::read(&sp)?;
        if let (Some(si), Some(xi), Some(yi)) = (s.column("sensitive"), s.column(x), s.column(y)) {
            for r in s.rows.iter().filter(|r| truthy(&r[si])) {
                sensitive.push((r[xi].clone(), r[yi].clone()));
            }
        }
    }
    let cells: Vec<(f64, f64, f64, bool)> = t
        .summary
        .iter()
        .map(|r| {
            let xv: f64 = r.key[0].parse().unwrap_or(f64::NAN);
            let yv: f64 = r.key[1].parse().unwrap_or(f64::NAN);
            let flagged = sensitive
                .iter()
                .any(|(a, b)| *a == r.key[0] && *b == r.key[1]);
            (
                xv * fx,
                yv * fy,
                r.summary.mean * fz,
                flagged || r.excluded > 0,
            )
        })
        .collect();
    if cells.iter().all(|c| !c.0.is_finite() || !c.1.is_finite()) {
        return Err(PrsmError::invalid(
            "--map",
            "needs numeric axes",
            format!("{x}, {y}"),
        ));
    }
    let mut m = MapData::from_cells(x, y, z, &cells);
    let names = crate::observe::steady::Response::names();
    let np = names.iter().position(|n| n == "non-periodic");
    for r in t.responses.iter().flatten() {
        if np.is_some_and(|i| r.counts[i] > 0) {
            let xv: f64 = r.key[0].parse().unwrap_or(f64::NAN);
            let yv: f64 = r.key[1].parse().unwrap_or(f64::NAN);
            m.mark_non_periodic(xv * fx, yv * fy);
        }
    }
    Ok(m)
}

/// Viridis at 9 stops (matplotlib's table, every 32nd entry).
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// The colour of `u` in [0, 1] on the viridis scale.
pub fn colour(u: f64) -> RGBColor {
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = u * (VIRIDIS.len() - 1) as f64;
    let i = (f.floor() as usize).min(VIRIDIS.len() - 2);
    let t = f - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + t * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Cell edges around sorted centres: midpoints (geometric ones on a log axis), the ends
/// mirrored.
fn edges(c: &[f64], log: bool) -> Vec<f64> {
    let f = |v: f64| if log { v.ln() } else { v };
    let g = |v: f64| if log { v.exp() } else { v };
    let t: Vec<f64> = c.iter().map(|v| f(*v)).collect();
    if t.len() == 1 {
        let h = if log {
            0.1
        } else if t[0] == 0.0 {
            0.5
        } else {
            t[0].abs() * 0.1
        };
        return vec![g(t[0] - h), g(t[0] + h)];
    }
    let mut e = vec![g(t[0] - (t[1] - t[0]) / 2.0)];
    for w in t.windows(2) {
        e.push(g((w[0] + w[1]) / 2.0));
    }
    let n = t.len();
    e.push(g(t[n - 1] + (t[n - 1] - t[n - 2]) / 2.0));
    e
}

/// The map as an SVG document (`what` names it in errors).
pub fn render_map(m: &MapData, title: &str, what: &str) -> Result<String> {
    let err = plot_err(what);
    if m.xs.is_empty() || m.ys.is_empty() {
        return Err(PrsmError::invalid("--map", "has no cells to draw", what));
    }
    let finite: Vec<f64> =
        m.z.iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
    let (mut z0, mut z1) = finite
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    if !z0.is_finite() {
        (z0, z1) = (0.0, 1.0);
    }
    if z1 <= z0 {
        let pad = if z0 == 0.0 { 1.0 } else { z0.abs() * 0.05 };
        (z0, z1) = (z0 - pad, z1 + pad);
    }
    let xe = edges(&m.xs, m.logx);
    let ye = edges(&m.ys, false);
    let (x0, x1, y0, y1) = (xe[0], xe[xe.len() - 1], ye[0], ye[ye.len() - 1]);
    let ridge = m.ridge();
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(Box::new(e)))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| err(Box::new(e)))?;
        let (main, bar) = root.split_horizontally(760);
        let z_label = axis_label(&m.z_name);
        let lerp_x = |a: f64, b: f64, t: f64| {
            if m.logx {
                (a.ln() + t * (b.ln() - a.ln())).exp()
            } else {
                a + t * (b - a)
            }
        };
        macro_rules! draw_main {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_desc(axis_label(&m.x_name))
                    .y_desc(axis_label(&m.y_name))
                    .label_style(("sans-serif", 14))
                    .axis_desc_style(("sans-serif", 16))
                    .x_label_formatter(&|v| tick(*v))
                    .y_label_formatter(&|v| tick(*v))
                    .draw()
                    .map_err(|e| err(Box::new(e)))?;
                for (i, row) in m.z.iter().enumerate() {
                    for (j, v) in row.iter().enumerate() {
                        let fill = if v.is_finite() {
                            colour((v - z0) / (z1 - z0))
                        } else {
                            RGBColor(200, 200, 200)
                        };
                        let (xa, xb, ya, yb) = (xe[j], xe[j + 1], ye[i], ye[i + 1]);
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(xa, ya), (xb, yb)],
                                fill.filled(),
                            )))
                            .map_err(|e| err(Box::new(e)))?;
                        if m.hatched[i][j] || !v.is_finite() {
                            // Diagonals in the cell; white on a black edge reads on any colour.
                            let diagonals: Vec<Vec<(f64, f64)>> = (0..3)
                                .flat_map(|k| {
                                    let t = (k as f64 + 0.5) / 3.0;
                                    [
                                        vec![
                                            (lerp_x(xa, xb, t), ya),
                                            (xb, ya + (1.0 - t) * (yb - ya)),
                                        ],
                                        vec![
                                            (xa, ya + t * (yb - ya)),
                                            (lerp_x(xa, xb, 1.0 - t), yb),
                                        ],
                                    ]
                                })
                                .collect();
                            for (colour, width) in [(BLACK, 3), (WHITE, 1)] {
                                chart
                                    .draw_series(diagonals.iter().map(|d| {
                                        PathElement::new(d.clone(), colour.stroke_width(width))
                                    }))
                                    .map_err(|e| err(Box::new(e)))?;
                            }
                        }
                        if m.non_periodic[i][j] {
                            // Two lines across the cell: distinct from the diagonals.
                            let lines: Vec<Vec<(f64, f64)>> = [1.0 / 3.0, 2.0 / 3.0]
                                .iter()
                                .map(|t| {
                                    let y = ya + t * (yb - ya);
                                    vec![(xa, y), (xb, y)]
                                })
                                .collect();
                            for (colour, width) in [(BLACK, 3), (WHITE, 1)] {
                                chart
                                    .draw_series(lines.iter().map(|d| {
                                        PathElement::new(d.clone(), colour.stroke_width(width))
                                    }))
                                    .map_err(|e| err(Box::new(e)))?;
                            }
                        }
                    }
                }
                let any_hatched =
                    m.z.iter()
                        .zip(&m.hatched)
                        .any(|(r, h)| r.iter().zip(h).any(|(v, h)| *h || !v.is_finite()));
                if any_hatched {
                    chart
                        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                        .map_err(|e| err(Box::new(e)))?
                        .label("hatched: sensitive, or failed instances")
                        .legend(|(x, y)| {
                            PathElement::new(
                                vec![(x, y + 6), (x + 20, y - 6)],
                                BLACK.stroke_width(2),
                            )
                        });
                }
                let any_lined = m.non_periodic.iter().flatten().any(|&b| b);
                if any_lined {
                    chart
                        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                        .map_err(|e| err(Box::new(e)))?
                        .label("lined: non-periodic response")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                        });
                }
                if !ridge.is_empty() || any_hatched || any_lined {
                    let pts: Vec<(f64, f64)> = ridge.iter().map(|p| (p.x, p.y)).collect();
                    if !pts.is_empty() {
                        chart
                            .draw_series(LineSeries::new(pts.clone(), WHITE.stroke_width(3)))
                            .map_err(|e| err(Box::new(e)))?
                            .label(format!("turning point of {} per row", m.z_name))
                            .legend(|(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(3))
                            });
                        chart
                            .draw_series(LineSeries::new(pts.clone(), RED.stroke_width(2)))
                            .map_err(|e| err(Box::new(e)))?;
                        chart
                            .draw_series(pts.iter().map(|p| Circle::new(*p, 4, RED.filled())))
                            .map_err(|e| err(Box::new(e)))?;
                    }
                    chart
                        .configure_series_labels()
                        .background_style(WHITE.mix(0.85))
                        .border_style(BLACK)
                        .label_font(("sans-serif", 14))
                        .position(SeriesLabelPosition::UpperRight)
                        .draw()
                        .map_err(|e| err(Box::new(e)))?;
                }
            }};
        }
        let mut builder = ChartBuilder::on(&main);
        builder
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(80);
        if m.logx {
            draw_main!(builder
                .build_cartesian_2d(
                    (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
                    y0..y1
                )
                .map_err(|e| err(Box::new(e)))?);
        } else {
            draw_main!(builder
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| err(Box::new(e)))?);
        }
        // The colour bar: 64 bands from z0 to z1, ticked in the metric's display unit.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(12)
            .margin_bottom(60)
            .margin_right(8)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..1.0, z0..z1)
            .map_err(|e| err(Box::new(e)))?;
        const BANDS: usize = 64;
        cb.draw_series((0..BANDS).map(|k| {
            let (a, b) = (k as f64 / BANDS as f64, (k + 1) as f64 / BANDS as f64);
            Rectangle::new(
                [(0.0, z0 + a * (z1 - z0)), (1.0, z0 + b * (z1 - z0))],
                colour((a + b) / 2.0).filled(),
            )
        }))
        .map_err(|e| err(Box::new(e)))?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(z_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(|e| err(Box::new(e)))?;
        root.present().map_err(|e| err(Box::new(e)))?;
    }
    Ok(buf)
}
