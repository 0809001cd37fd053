//! SVG plots with plotters: titled, axes with units, a legend, optional shaded bands.
//! `prsm plot` feeds it from a run directory's CSV files.

use crate::error::{PrsmError, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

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
    /// Logarithmic x axis.
    pub logx: bool,
    /// Only this x interval is drawn (points outside it are left out); `None`: all data.
    pub x_range: Option<(f64, f64)>,
    /// Legend position.
    pub legend: Legend,
    /// The curves.
    pub series: Vec<Series>,
}

impl Figure {
    /// A figure with a linear x axis over all data and the legend upper right.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            logx: false,
            x_range: None,
            legend: Legend::UpperRight,
            series: vec![],
        }
    }

    /// Whether x is drawn.
    fn shows(&self, x: f64) -> bool {
        self.x_range.is_none_or(|(lo, hi)| x >= lo && x <= hi)
    }
}

/// Unit of a known column or channel name, for axis labels.
pub fn unit(name: &str) -> &'static str {
    match name {
        "t" | "response_time" | "duration" | "ramp_time" | "dt" => "s",
        "frequency" => "Hz",
        "dyn_stiffness" => "N/m",
        "delta_max_ratio" | "velocity_error" | "friction_overshoot" | "slide_roll_ratio" => "-",
        "x_amp" | "delta_max" | "delta_max_sr" | "delta_max_rn" | "clearance" | "error_sd"
        | "nut_displacement" => "m",
        "nut_velocity" | "nut_velocity_ss" => "m/s",
        "friction_force" | "friction_ss" | "load" | "load_amplitude" | "contact_force_sr"
        | "contact_force_rn" => "N",
        "input_torque" | "torque_ss" => "N*m",
        "screw_speed" | "omega" => "rad/s",
        _ => "-",
    }
}

/// Axis label "name [unit]".
pub fn label(name: &str) -> String {
    format!("{name} [{}]", unit(name))
}

const COLORS: [RGBColor; 8] = [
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
    let err = |e: Box<dyn std::error::Error + Send + Sync>| PrsmError::Plot {
        path: path.display().to_string(),
        source: e,
    };
    let series: Vec<Series> = fig
        .series
        .iter()
        .map(|s| Series {
            label: s.label.clone(),
            points: s
                .points
                .iter()
                .copied()
                .filter(|p| fig.shows(p.0))
                .collect(),
            band: s.band.iter().copied().filter(|b| fig.shows(b.0)).collect(),
            style: s.style,
        })
        .collect();
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = match fig.x_range {
        Some(r) if r.1 > r.0 && (!fig.logx || r.0 > 0.0) => r,
        _ => range(xs, fig.logx),
    };
    let ys = series.iter().flat_map(|s| {
        s.points
            .iter()
            .map(|p| p.1)
            .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
    });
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
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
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
                    Style::Line => chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                        .map_err(|e| err(Box::new(e)))?,
                    Style::Dashed => chart
                        .draw_series(DashedLineSeries::new(pts, 8, 6, BLACK.stroke_width(2)))
                        .map_err(|e| err(Box::new(e)))?,
                    Style::Markers => chart
                        .draw_series(pts.map(|p| Circle::new(p, 5, BLACK.stroke_width(2))))
                        .map_err(|e| err(Box::new(e)))?,
                };
                let style = s.style;
                anno.label(s.label.clone()).legend(
                    move |(x, y)| -> DynElement<'static, SVGBackend, (i32, i32)> {
                        match style {
                            Style::Line => {
                                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                                    .into_dyn()
                            }
                            Style::Dashed => {
                                PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                                    .into_dyn()
                            }
                            Style::Markers => {
                                Circle::new((x + 10, y), 5, BLACK.stroke_width(2)).into_dyn()
                            }
                        }
                    },
                );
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
    Ok(())
}

/// A CSV table read whole: header and rows of strings.
#[derive(Debug, Clone)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let bad = |e: csv::Error| PrsmError::csv(path, e);
        let mut r = csv::Reader::from_path(path).map_err(bad)?;
        let header = r
            .headers()
            .map_err(bad)?
            .iter()
            .map(str::to_string)
            .collect();
        let rows = r
            .records()
            .map(|rec| rec.map(|r| r.iter().map(str::to_string).collect()))
            .collect::<std::result::Result<_, _>>()
            .map_err(bad)?;
        Ok(Table { header, rows })
    }
    /// Index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The rows whose column `name` equals `value` (all rows when there is no such column).
    pub fn filter(&self, name: &str, value: &str) -> Table {
        match self.column(name) {
            Some(c) => Table {
                header: self.header.clone(),
                rows: self
                    .rows
                    .iter()
                    .filter(|r| r[c] == value)
                    .cloned()
                    .collect(),
            },
            None => self.clone(),
        }
    }
}

/// Series of `y` against `x` from a wide table, one per distinct value of `group`, with an
/// optional band from columns `band.0` and `band.1`. Rows with non-numeric x or y are skipped.
pub fn series_from_table(
    t: &Table,
    x: &str,
    y: &str,
    group: Option<&str>,
    band: Option<(&str, &str)>,
) -> Result<Vec<Series>> {
    let cols = || t.header.iter().map(String::as_str);
    let col = |option: &str, c: &str| {
        t.column(c)
            .ok_or_else(|| crate::suggest::unknown_name(option, "column", c, cols()))
    };
    let xi = col("--x", x)?;
    let yi = col("--y", y)?;
    let gi = group.map(|g| col("--group", g)).transpose()?;
    let bi = band
        .map(|(lo, hi)| Ok::<_, PrsmError>((col("--band", lo)?, col("--band", hi)?)))
        .transpose()?;
    let mut groups: BTreeMap<String, Series> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    for row in &t.rows {
        let (Ok(xv), Ok(yv)) = (row[xi].parse::<f64>(), row[yi].parse::<f64>()) else {
            continue;
        };
        let key = gi.map_or_else(
            || y.to_string(),
            |g| format!("{} = {}", group.unwrap_or(""), row[g]),
        );
        let s = groups.entry(key.clone()).or_insert_with(|| {
            order.push(key.clone());
            Series::line(key.clone(), vec![])
        });
        s.points.push((xv, yv));
        if let Some((lo, hi)) = bi {
            if let (Ok(l), Ok(h)) = (row[lo].parse::<f64>(), row[hi].parse::<f64>()) {
                s.band.push((xv, l, h));
            }
        }
    }
    let mut out: Vec<Series> = order
        .into_iter()
        .filter_map(|k| groups.remove(&k))
        .collect();
    for s in &mut out {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        s.band.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok(out)
}

/// Time series of `channel` from a long-format probes table (instance, t, channel, value),
/// one series per instance.
pub fn series_from_probes(t: &Table, channel: &str) -> Result<Vec<Series>> {
    let col = |c: &str| {
        t.column(c).ok_or_else(|| PrsmError::DataFile {
            path: "probes.csv".into(),
            message: format!("missing column `{c}`"),
        })
    };
    let (ii, ti, ci, vi) = (col("instance")?, col("t")?, col("channel")?, col("value")?);
    let mut by: BTreeMap<u64, Series> = BTreeMap::new();
    for row in t.rows.iter().filter(|r| r[ci] == channel) {
        let (Ok(inst), Ok(tv), Ok(v)) = (
            row[ii].parse::<u64>(),
            row[ti].parse::<f64>(),
            row[vi].parse::<f64>(),
        ) else {
            continue;
        };
        by.entry(inst)
            .or_insert_with(|| Series::line(format!("instance {inst}"), vec![]))
            .points
            .push((tv, v));
    }
    if by.is_empty() {
        let mut channels: Vec<&str> = t.rows.iter().map(|r| r[ci].as_str()).collect();
        channels.sort_unstable();
        channels.dedup();
        return Err(crate::suggest::unknown_name(
            "--y",
            "probe channel in probes.csv",
            channel,
            channels,
        ));
    }
    Ok(by.into_values().collect())
}

/// Relabels time series named `instance K` (from [`series_from_probes`]) by the value of the
/// axis column `group` of that instance in `instances` (`group = value`), in the order of that
/// value; an error names the missing column.
pub fn group_by_axis(series: Vec<Series>, instances: &Table, group: &str) -> Result<Vec<Series>> {
    let Some(ii) = instances.column("instance") else {
        return Err(PrsmError::DataFile {
            path: "instances.csv".into(),
            message: "has no column `instance`".into(),
        });
    };
    let gi = instances.column(group).ok_or_else(|| {
        crate::suggest::unknown_name(
            "--group",
            "column of instances.csv",
            group,
            instances.header.iter().map(String::as_str),
        )
    })?;
    let mut keyed: Vec<(f64, Series)> = series
        .into_iter()
        .map(|mut s| {
            let id = s.label.trim_start_matches("instance ").to_string();
            let mut key = f64::INFINITY;
            if let Some(row) = instances.rows.iter().find(|r| r[ii] == id) {
                s.label = legend_entry(group, &row[gi]);
                key = row[gi].parse().unwrap_or(f64::INFINITY);
            }
            (key, s)
        })
        .collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(keyed.into_iter().map(|(_, s)| s).collect())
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

/// Ticks of a log axis over [lo, hi]: 1-2-5 in each decade; every 1–9 when that gives fewer
/// than 3; decades only when 1-2-5 gives more than 12.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && lo.is_finite() && hi.is_finite()) {
        return vec![];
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
    if v.len() < 3 {
        within(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    } else if v.len() > 12 {
        within(&[1.0])
    } else {
        v
    }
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

/// The statistics table of a run directory that holds metric `y`: `summary.csv`, or
/// `error_ratio.csv` for `delta_max_ratio`, filtered to the rows of that metric. `None` when
/// neither file has it.
pub fn statistics_of(dir: &Path, y: &str) -> Result<Option<Table>> {
    for f in ["summary.csv", "error_ratio.csv"] {
        let path = dir.join(f);
        if !path.exists() {
            continue;
        }
        let t = Table::read(&path)?.filter("metric", y);
        if t.column("metric").is_some() && !t.rows.is_empty() && t.column("mean").is_some() {
            return Ok(Some(t));
        }
    }
    Ok(None)
}

/// Series of metric `y` against axis `x` from a run directory: the mean of each cell from the
/// statistics (with the band `band` = (lo, hi) statistics, e.g. ("p05", "p95")), one series per
/// value of `group`; without statistics of `y`, the instances themselves. `x = "t"` gives the
/// probe time series of channel `y`, labelled by `group` when given.
pub fn series_from_dir(
    dir: &Path,
    x: &str,
    y: &str,
    group: Option<&str>,
    band: Option<(&str, &str)>,
) -> Result<Vec<Series>> {
    if x == "t" {
        let path = dir.join("probes.csv");
        if !path.exists() {
            return Err(PrsmError::invalid(
                "--x t",
                "needs probes.csv: request probes in the spec's [output] to plot time series",
                path.display(),
            ));
        }
        let s = series_from_probes(&Table::read(&path)?, y)?;
        return match group {
            Some(g) => group_by_axis(s, &Table::read(&dir.join("instances.csv"))?, g),
            None => Ok(s),
        };
    }
    // Statistics lack the per-instance columns (draw, status, …): those come from instances.csv.
    let stats = statistics_of(dir, y)?
        .filter(|t| t.column(x).is_some() && group.is_none_or(|g| t.column(g).is_some()));
    match stats {
        Some(t) => {
            let mut s = series_from_table(&t, x, "mean", group, band)?;
            for ser in &mut s {
                ser.label = match group {
                    Some(g) => {
                        let v = ser.label.trim_start_matches(&format!("{g} = ")).to_string();
                        legend_entry(g, &v)
                    }
                    None => format!("{y} (mean)"),
                };
            }
            Ok(s)
        }
        None => {
            if band.is_some() {
                return Err(PrsmError::invalid(
                    "--band",
                    format!("needs statistics of `{y}` in summary.csv or error_ratio.csv"),
                    y,
                ));
            }
            let t = Table::read(&dir.join("instances.csv"))?;
            series_from_table(&t, x, y, group, None)
        }
    }
}
