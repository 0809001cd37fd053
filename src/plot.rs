//! SVG plots with plotters: titled, axes with units, a legend, optional shaded bands.
//! `prsm plot` feeds it from a run directory's CSV files.

use crate::error::{PrsmError, Result};
use plotters::prelude::*;
use std::path::Path;

pub mod bifurcation;
pub mod bode;
mod data;
pub mod hist;
pub mod map;

pub use data::{
    group_by_axis, pooled_axes, series_from_dir, series_from_probes, series_from_table,
    statistics_of, Table,
};

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Style {
    /// A solid line.
    #[default]
    Line,
    /// A dashed line (reference curves, e.g. the rigid answer a·ω_in(t)).
    Dashed,
    /// Markers only (e.g. turning points).
    Markers,
    /// Small dots in the series' colour (clouds of samples: the bifurcation diagram).
    Dots,
    /// Only the band, filled grey, no line: a region of the x axis (e.g. where the error check
    /// found a cell sensitive).
    Shade,
}

/// One curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points, sorted by x.
    pub points: Vec<(f64, f64)>,
    /// Optional band (x, lo, hi) shaded behind the curve.
    pub band: Vec<(f64, f64, f64)>,
    /// How it is drawn.
    pub style: Style,
}

impl Series {
    /// A solid line without band.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
            band: vec![],
            style: Style::Line,
        }
    }

    /// The same series drawn in `style`.
    pub fn styled(mut self, style: Style) -> Self {
        self.style = style;
        self
    }
}

/// Where the legend sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Legend {
    /// Upper right corner.
    #[default]
    UpperRight,
    /// Lower right corner.
    LowerRight,
    /// Upper left corner.
    UpperLeft,
    /// Lower left corner.
    LowerLeft,
}

/// What to draw.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// X-axis label with unit.
    pub x_label: String,
    /// Y-axis label with unit.
    pub y_label: String,
    /// What an x value of the series is multiplied by to read it in the x label's unit (1e3
    /// for SI metres shown in mm); 1 for series already in that unit.
    pub x_factor: f64,
    /// The same for y.
    pub y_factor: f64,
    /// Logarithmic x axis.
    pub logx: bool,
    /// Only this x interval (in the series' unit) is drawn (points outside it are left out);
    /// `None`: all data.
    pub x_range: Option<(f64, f64)>,
    /// Legend position.
    pub legend: Legend,
    /// The curves.
    pub series: Vec<Series>,
    /// Horizontal reference lines across the plot (a requirement on the y quantity).
    pub levels: Vec<Level>,
}

/// A horizontal line at a value of the y quantity, labelled in the legend.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    /// Legend label (`requirement dyn_stiffness ≥ 80 N/µm`).
    pub label: String,
    /// The y value, in the series' unit.
    pub y: f64,
}

impl Figure {
    /// A figure with the given labels, series in their units, a linear x axis over all data
    /// and the legend upper right.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_factor: 1.0,
            y_factor: 1.0,
            logx: false,
            x_range: None,
            legend: Legend::UpperRight,
            series: vec![],
            levels: vec![],
        }
    }

    /// A figure of quantity `y` against quantity `x` (axis keys, metrics, probe channels, `t`),
    /// series in SI: drawn in the display unit of each ([`crate::format::display_unit`], the
    /// tables' unit), labelled `name (unit)` ([`crate::format::axis_label`]).
    pub fn of(title: impl Into<String>, x: &str, y: &str) -> Self {
        let mut f = Figure::new(title, axis_label(x), axis_label(y));
        f.x_factor = factor(x);
        f.y_factor = factor(y);
        f
    }

    /// Whether x (series unit) is drawn.
    fn shows(&self, x: f64) -> bool {
        self.x_range.is_none_or(|(lo, hi)| x >= lo && x <= hi)
    }
}

/// What an SI value of quantity `name` is multiplied by to read it in its display unit.
pub fn factor(name: &str) -> f64 {
    crate::format::display_unit(name).map_or(1.0, |d| d.factor)
}

pub use crate::format::axis_label;

pub(crate) const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn range(vals: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi <= lo {
        let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.05 };
        return (lo - pad, hi + pad);
    }
    if log {
        (lo, hi)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

/// A tick label: [`crate::format::number`] (`2000`, not `2000.0`; `12.5e-6`).
pub fn tick(v: f64) -> String {
    crate::format::number(v)
}

/// Writes `fig` as SVG to `path`.
pub fn write_svg(fig: &Figure, path: &Path) -> Result<()> {
    let svg = render_svg(fig, &path.display().to_string())?;
    write_text(path, &svg)
}

/// Writes an SVG document to `path`, whole or not at all.
pub fn write_text(path: &Path, svg: &str) -> Result<()> {
    crate::output::atomic::write(path, svg)
}

/// The error of drawing into the plot named `what`.
pub(crate) fn plot_err(
    what: &str,
) -> impl Fn(Box<dyn std::error::Error + Send + Sync>) -> PrsmError + '_ {
    move |e| PrsmError::Plot {
        path: what.to_string(),
        source: e,
    }
}

/// `fig` as an SVG document (`what` names it in errors: the file it goes to, or the page).
pub fn render_svg(fig: &Figure, what: &str) -> Result<String> {
    let err = plot_err(what);
    // Drawn in the labels' units: every value times its axis's factor.
    let (fx, fy) = (fig.x_factor, fig.y_factor);
    let series: Vec<Series> = fig
        .series
        .iter()
        .map(|s| Series {
            label: s.label.clone(),
            points: s
                .points
                .iter()
                .filter(|p| fig.shows(p.0))
                .map(|p| (p.0 * fx, p.1 * fy))
                .collect(),
            band: s
                .band
                .iter()
                .filter(|b| fig.shows(b.0))
                .map(|b| (b.0 * fx, b.1 * fy, b.2 * fy))
                .collect(),
            style: s.style,
        })
        .collect();
    let levels: Vec<Level> = fig
        .levels
        .iter()
        .filter(|l| l.y.is_finite())
        .map(|l| Level {
            label: l.label.clone(),
            y: l.y * fy,
        })
        .collect();
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = match fig.x_range {
        Some(r) if r.1 > r.0 && (!fig.logx || r.0 > 0.0) => (r.0 * fx, r.1 * fx),
        _ => range(xs, fig.logx),
    };
    // A requirement line is in range, so the plot shows the margin to it.
    let ys = series
        .iter()
        .flat_map(|s| {
            s.points
                .iter()
                .map(|p| p.1)
                .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
        })
        .chain(levels.iter().map(|l| l.y));
    let (y0, y1) = range(ys, false);
    let all: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| {
            s.points
                .iter()
                .copied()
                .chain(s.band.iter().flat_map(|b| [(b.0, b.1), (b.0, b.2)]))
        })
        .collect();
    let legend = free_corner(fig.legend, &all, (x0, x1), (y0, y1), fig.logx);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(Box::new(e)))?;
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&fig.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(96);
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(fig.x_label.as_str())
                    .y_desc(fig.y_label.as_str())
                    .x_labels(8)
                    .label_style(("sans-serif", 14))
                    .axis_desc_style(("sans-serif", 16))
                    .x_label_formatter(&|v| tick(*v))
                    .y_label_formatter(&|v| tick(*v))
                    .draw()
                    .map_err(|e| err(Box::new(e)))?;
                for (i, s) in series.iter().enumerate() {
                    let color = COLORS[i % COLORS.len()];
                    if s.style == Style::Shade {
                        let poly: Vec<(f64, f64)> = s
                            .band
                            .iter()
                            .map(|b| (b.0, b.2))
                            .chain(s.band.iter().rev().map(|b| (b.0, b.1)))
                            .collect();
                        let shade = chart
                            .draw_series(std::iter::once(Polygon::new(
                                poly,
                                BLACK.mix(0.10).filled(),
                            )))
                            .map_err(|e| err(Box::new(e)))?;
                        if !s.label.is_empty() {
                            shade.label(s.label.clone()).legend(|(x, y)| {
                                Rectangle::new(
                                    [(x, y - 5), (x + 20, y + 5)],
                                    BLACK.mix(0.10).filled(),
                                )
                            });
                        }
                        continue;
                    }
                    if !s.band.is_empty() {
                        let poly: Vec<(f64, f64)> = s
                            .band
                            .iter()
                            .map(|b| (b.0, b.2))
                            .chain(s.band.iter().rev().map(|b| (b.0, b.1)))
                            .collect();
                        // A light fill, so overlapping bands stay visible, and an outline at lo and
                        // hi in the series' colour, so each band reads on its own.
                        chart
                            .draw_series(std::iter::once(Polygon::new(
                                poly,
                                color.mix(0.12).filled(),
                            )))
                            .map_err(|e| err(Box::new(e)))?;
                        for edge in [1, 2] {
                            let line = s
                                .band
                                .iter()
                                .map(|b| (b.0, if edge == 1 { b.1 } else { b.2 }));
                            chart
                                .draw_series(DashedLineSeries::new(
                                    line,
                                    4,
                                    3,
                                    color.mix(0.7).stroke_width(1),
                                ))
                                .map_err(|e| err(Box::new(e)))?;
                        }
                    }
                    let pts = s.points.iter().copied();
                    let anno = match s.style {
                        Style::Line | Style::Shade => chart
                            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                            .map_err(|e| err(Box::new(e)))?,
                        Style::Dashed => chart
                            .draw_series(DashedLineSeries::new(pts, 8, 6, BLACK.stroke_width(2)))
                            .map_err(|e| err(Box::new(e)))?,
                        Style::Markers => chart
                            .draw_series(pts.map(|p| Circle::new(p, 5, BLACK.stroke_width(2))))
                            .map_err(|e| err(Box::new(e)))?,
                        Style::Dots => chart
                            .draw_series(pts.map(|p| Circle::new(p, 2, color.filled())))
                            .map_err(|e| err(Box::new(e)))?,
                    };
                    let style = s.style;
                    anno.label(s.label.clone()).legend(
                        move |(x, y)| -> DynElement<'static, SVGBackend, (i32, i32)> {
                            match style {
                                Style::Line | Style::Shade => PathElement::new(
                                    vec![(x, y), (x + 20, y)],
                                    color.stroke_width(2),
                                )
                                .into_dyn(),
                                Style::Dashed => PathElement::new(
                                    vec![(x, y), (x + 20, y)],
                                    BLACK.stroke_width(2),
                                )
                                .into_dyn(),
                                Style::Markers => {
                                    Circle::new((x + 10, y), 5, BLACK.stroke_width(2)).into_dyn()
                                }
                                Style::Dots => {
                                    Circle::new((x + 10, y), 3, color.filled()).into_dyn()
                                }
                            }
                        },
                    );
                }
                for l in &levels {
                    chart
                        .draw_series(DashedLineSeries::new(
                            [(x0, l.y), (x1, l.y)],
                            10,
                            5,
                            RED.stroke_width(2),
                        ))
                        .map_err(|e| err(Box::new(e)))?
                        .label(l.label.clone())
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2))
                        });
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 14))
                    .position(match legend {
                        Legend::UpperRight => SeriesLabelPosition::UpperRight,
                        Legend::LowerRight => SeriesLabelPosition::LowerRight,
                        Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
                        Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
                    })
                    .draw()
                    .map_err(|e| err(Box::new(e)))?;
            }};
        }
        if fig.logx {
            draw!(builder
                .build_cartesian_2d(
                    (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
                    y0..y1
                )
                .map_err(|e| err(Box::new(e)))?);
        } else {
            draw!(builder
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| err(Box::new(e)))?);
        }
        root.present().map_err(|e| err(Box::new(e)))?;
    }
    Ok(buf)
}

/// A number from a CSV cell in a short form for legends (`1.25e1` → `12.5`, `2e-5` → `20e-6`).
pub fn short(cell: &str) -> String {
    match cell.parse::<f64>() {
        Ok(v) => crate::format::number(v),
        Err(_) => cell.to_string(),
    }
}

/// A legend entry `name = value unit` for a CSV cell of axis `name` (`clearance = 0.01 mm`).
pub fn legend_entry(name: &str, cell: &str) -> String {
    format!("{name} = {}", crate::format::cell(name, cell))
}

/// Ticks of a log axis over [lo, hi]: 1-2-5 in each decade; decades only when that gives
/// more than 12; below a decade, evenly spaced round values ([`linear_ticks`]), since 1-2-5 would
/// leave most of the span unlabelled (a Bode magnitude from 120 to 180 N/µm has no 1-2-5 tick
/// inside it).
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && lo.is_finite() && hi.is_finite()) {
        return vec![];
    }
    if hi / lo < 10.0 {
        return linear_ticks(lo, hi);
    }
    let within = |mults: &[f64]| -> Vec<f64> {
        let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        let mut v = Vec::new();
        for d in d0..=d1 {
            for m in mults {
                let x = m * 10f64.powi(d);
                // A hair of slack so an end that is itself a tick (100 Hz) is kept.
                if x >= lo * (1.0 - 1e-9) && x <= hi * (1.0 + 1e-9) {
                    v.push(x);
                }
            }
        }
        v
    };
    let v = within(&[1.0, 2.0, 5.0]);
    if v.len() > 12 {
        within(&[1.0])
    } else {
        v
    }
}

/// Ticks wanted on a span below a decade.
const LINEAR_TICKS: f64 = 5.0;

/// Round values (multiples of 1, 2, 2.5 or 5 × 10^k) over [lo, hi], about [`LINEAR_TICKS`] of
/// them, never fewer than 2.
pub fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(hi > lo && lo.is_finite() && hi.is_finite()) {
        return vec![];
    }
    let raw = (hi - lo) / LINEAR_TICKS;
    let mag = 10f64.powf(raw.log10().floor());
    let mut v = vec![];
    for m in [1.0, 2.0, 2.5, 5.0, 10.0] {
        let step = m * mag;
        let (k0, k1) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
        // Each tick from its integer multiple, so rounding does not accumulate.
        let t: Vec<f64> = (k0..=k1).map(|k| k as f64 * step).collect();
        if t.len() as f64 <= LINEAR_TICKS + 1.0 {
            if t.len() >= 2 {
                return t;
            }
            break;
        }
        v = t;
    }
    v
}

/// The corner whose quarter of the plot holds the fewest points, `preferred` on a tie: the
/// legend goes where it covers no data (fig10's transient sat under an upper-right legend).
fn free_corner(
    preferred: Legend,
    pts: &[(f64, f64)],
    x: (f64, f64),
    y: (f64, f64),
    logx: bool,
) -> Legend {
    let fx = |v: f64| {
        if logx {
            (v.ln() - x.0.ln()) / (x.1.ln() - x.0.ln())
        } else {
            (v - x.0) / (x.1 - x.0)
        }
    };
    let fy = |v: f64| (v - y.0) / (y.1 - y.0);
    // The legend box is about 40 % wide and 30 % high of the plot area.
    let count = |c: Legend| {
        pts.iter()
            .filter(|p| {
                let (u, w) = (fx(p.0), fy(p.1));
                let left = u <= 0.4;
                let right = u >= 0.6;
                let top = w >= 0.7;
                let bottom = w <= 0.3;
                match c {
                    Legend::UpperRight => right && top,
                    Legend::LowerRight => right && bottom,
                    Legend::UpperLeft => left && top,
                    Legend::LowerLeft => left && bottom,
                }
            })
            .count()
    };
    let order = [
        preferred,
        Legend::UpperRight,
        Legend::UpperLeft,
        Legend::LowerRight,
        Legend::LowerLeft,
    ];
    order
        .into_iter()
        .min_by_key(|c| count(*c))
        .unwrap_or(preferred)
}
