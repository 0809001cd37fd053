//! SVG plots with plotters: titled, axes with units, a legend, optional shaded bands.
//! `prsm plot` feeds it from a run directory's CSV files.

use crate::error::{PrsmError, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// One curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points, sorted by x.
    pub points: Vec<(f64, f64)>,
    /// Optional band (x, lo, hi) shaded behind the curve.
    pub band: Vec<(f64, f64, f64)>,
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
    /// The curves.
    pub series: Vec<Series>,
}

/// Unit of a known column or channel name, for axis labels.
pub fn unit(name: &str) -> &'static str {
    match name {
        "t" | "response_time" | "duration" | "ramp_time" | "dt" => "s",
        "frequency" => "Hz",
        "dyn_stiffness" => "N/m",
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

/// Writes `fig` as SVG to `path`.
pub fn write_svg(fig: &Figure, path: &Path) -> Result<()> {
    let err = |e: String| PrsmError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e),
    };
    let xs = fig.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = range(xs, fig.logx);
    let ys = fig.series.iter().flat_map(|s| {
        s.points
            .iter()
            .map(|p| p.1)
            .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
    });
    let (y0, y1) = range(ys, false);
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(&fig.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(fig.x_label.as_str())
                .y_desc(fig.y_label.as_str())
                .x_labels(8)
                .y_label_formatter(&|v| format!("{v:.3e}"))
                .draw()
                .map_err(|e| err(e.to_string()))?;
            for (i, s) in fig.series.iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                if !s.band.is_empty() {
                    let poly: Vec<(f64, f64)> = s
                        .band
                        .iter()
                        .map(|b| (b.0, b.2))
                        .chain(s.band.iter().rev().map(|b| (b.0, b.1)))
                        .collect();
                    chart
                        .draw_series(std::iter::once(Polygon::new(poly, color.mix(0.2).filled())))
                        .map_err(|e| err(e.to_string()))?;
                }
                chart
                    .draw_series(LineSeries::new(
                        s.points.iter().copied(),
                        color.stroke_width(2),
                    ))
                    .map_err(|e| err(e.to_string()))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| err(e.to_string()))?;
        }};
    }
    if fig.logx {
        draw!(builder
            .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
            .map_err(|e| err(e.to_string()))?);
    } else {
        draw!(builder
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(e.to_string()))?);
    }
    root.present().map_err(|e| err(e.to_string()))?;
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
        let bad = |m: String| PrsmError::Spec {
            path: path.display().to_string(),
            message: m,
        };
        let mut r = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
        let header = r
            .headers()
            .map_err(|e| bad(e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        let rows = r
            .records()
            .map(|rec| rec.map(|r| r.iter().map(str::to_string).collect()))
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| bad(e.to_string()))?;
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
    let missing = |c: &str| {
        PrsmError::invalid(
            "--x/--y/--group/--band",
            format!("no column `{c}`; columns: {}", t.header.join(", ")),
            c,
        )
    };
    let xi = t.column(x).ok_or_else(|| missing(x))?;
    let yi = t.column(y).ok_or_else(|| missing(y))?;
    let gi = group
        .map(|g| t.column(g).ok_or_else(|| missing(g)))
        .transpose()?;
    let bi = band
        .map(|(lo, hi)| {
            Ok::<_, PrsmError>((
                t.column(lo).ok_or_else(|| missing(lo))?,
                t.column(hi).ok_or_else(|| missing(hi))?,
            ))
        })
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
            Series {
                label: key.clone(),
                points: vec![],
                band: vec![],
            }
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
        t.column(c)
            .ok_or_else(|| PrsmError::invalid("probes.csv", format!("missing column `{c}`"), c))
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
            .or_insert_with(|| Series {
                label: format!("instance {inst}"),
                points: vec![],
                band: vec![],
            })
            .points
            .push((tv, v));
    }
    if by.is_empty() {
        return Err(PrsmError::invalid(
            "--y",
            "no probe samples of this channel in probes.csv",
            channel,
        ));
    }
    Ok(by.into_values().collect())
}
