//! Histograms of a metric over the instances of a run (Monte Carlo and LHS studies), in the
//! metric's display unit, with a vertical line at each requirement on it.

use super::{plot_err, tick, Level, COLORS};
use crate::error::{PrsmError, Result};
use crate::format::{axis_label, display_unit};
use plotters::prelude::*;

/// Bins: √n, kept between these bounds so small samples still show a shape and large ones
/// stay readable.
const MIN_BINS: usize = 8;
/// See [`MIN_BINS`].
const MAX_BINS: usize = 40;

/// Counts of `values` (finite ones) in equal bins over their range: (edges, counts).
pub fn bin(values: &[f64]) -> (Vec<f64>, Vec<u64>) {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (vec![], vec![]);
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (
            lo - 0.5_f64.max(lo.abs() * 0.01),
            hi + 0.5_f64.max(hi.abs() * 0.01),
        )
    };
    let k = ((v.len() as f64).sqrt().round() as usize).clamp(MIN_BINS, MAX_BINS);
    let w = (hi - lo) / k as f64;
    let mut counts = vec![0u64; k];
    for x in &v {
        let i = (((x - lo) / w).floor() as usize).min(k - 1);
        counts[i] += 1;
    }
    ((0..=k).map(|i| lo + i as f64 * w).collect(), counts)
}

/// A histogram of metric `name` (SI values) as an SVG document (`what` names it in errors), with
/// a vertical line at each of `levels` (SI values of the metric, e.g. its requirements).
pub fn render_histogram(
    name: &str,
    values: &[f64],
    levels: &[Level],
    title: &str,
    what: &str,
) -> Result<String> {
    let err = plot_err(what);
    let f = display_unit(name).map_or(1.0, |d| d.factor);
    let scaled: Vec<f64> = values.iter().map(|v| v * f).collect();
    let (edges, counts) = bin(&scaled);
    let lines: Vec<(String, f64)> = levels
        .iter()
        .filter(|l| l.y.is_finite())
        .map(|l| (l.label.clone(), l.y * f))
        .collect();
    if counts.is_empty() {
        return Err(PrsmError::invalid(
            "histogram",
            "has no finite values",
            name,
        ));
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.08;
    // The x range holds the requirement lines too, so the margin to them shows.
    let (x0, x1) = lines
        .iter()
        .fold((edges[0], edges[edges.len() - 1]), |(a, b), l| {
            (a.min(l.1), b.max(l.1))
        });
    let pad = if lines.is_empty() {
        0.0
    } else {
        0.03 * (x1 - x0)
    };
    let (x0, x1) = (x0 - pad, x1 + pad);
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(Box::new(e)))?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, 0.0..top)
            .map_err(|e| err(Box::new(e)))?;
        c.configure_mesh()
            .x_desc(axis_label(name))
            .y_desc("instances")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(|e| err(Box::new(e)))?;
        c.draw_series(counts.iter().enumerate().map(|(i, n)| {
            Rectangle::new(
                [(edges[i], 0.0), (edges[i + 1], *n as f64)],
                COLORS[0].mix(0.8).filled(),
            )
        }))
        .map_err(|e| err(Box::new(e)))?;
        for (label, x) in &lines {
            c.draw_series(DashedLineSeries::new(
                [(*x, 0.0), (*x, top)],
                10,
                5,
                RED.stroke_width(2),
            ))
            .map_err(|e| err(Box::new(e)))?
            .label(label.clone())
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        }
        if !lines.is_empty() {
            c.configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| err(Box::new(e)))?;
        }
        root.present().map_err(|e| err(Box::new(e)))?;
    }
    Ok(buf)
}
