//! Bode plots of the complex dynamic stiffness (`prsm plot --bode`): the magnitude of the
//! first-harmonic stiffness `dyn_stiffness_h1` (log axis) and its phase `phase_h1` over log
//! frequency, one curve per value of a group axis, each axis in its quantity's display unit
//! (N/µm, Hz, °: the tables' units).

use super::{
    axis_label, factor, legend_entry, log_ticks, plot_err, series_from_dir, tick, Series, COLORS,
};
use crate::error::{PrsmError, Result};
use crate::output::tables::FREQUENCY_AXIS;
use plotters::prelude::*;
use std::path::Path;

/// The magnitude metric (N/m).
pub const MAGNITUDE: &str = "dyn_stiffness_h1";
/// The phase metric (degrees).
pub const PHASE: &str = "phase_h1";

/// Magnitude and phase curves, one pair per group value, in SI (as the CSV files hold them).
#[derive(Debug, Clone)]
pub struct Bode {
    /// |K| against frequency, N/m against Hz.
    pub magnitude: Vec<Series>,
    /// Phase against frequency, degrees against Hz.
    pub phase: Vec<Series>,
}

/// The Bode curves of a run directory grouped by `group` (an axis); a run without both
/// first-harmonic metrics is a user error that says so.
pub fn bode_from_dir(dir: &Path, metrics: &[String], group: Option<&str>) -> Result<Bode> {
    let missing: Vec<&str> = [MAGNITUDE, PHASE]
        .into_iter()
        .filter(|m| !metrics.iter().any(|k| k == m))
        .collect();
    if !missing.is_empty() {
        return Err(PrsmError::invalid(
            "--bode",
            format!(
                "needs the first-harmonic metrics {MAGNITUDE} and {PHASE} in instances.csv; this run lacks phase data (no {}; its metrics: {})",
                missing.join(", "),
                metrics.join(", ")
            ),
            dir.display(),
        ));
    }
    // Curves from instances.csv carry the raw cell (`clearance = 1e-5`): label them as the
    // statistics' curves are (`clearance = 0.01 mm`).
    let relabel = |mut v: Vec<Series>| {
        if let Some(g) = group {
            for s in &mut v {
                if let Some(raw) = s.label.strip_prefix(&format!("{g} = ")) {
                    if raw.parse::<f64>().is_ok() {
                        s.label = legend_entry(g, raw);
                    }
                }
            }
        }
        v
    };
    Ok(Bode {
        magnitude: relabel(series_from_dir(dir, "frequency", MAGNITUDE, group, None)?),
        phase: relabel(series_from_dir(dir, "frequency", PHASE, group, None)?),
    })
}

/// The Bode plot as an SVG document (`what` names it in errors).
pub fn render_bode(b: &Bode, title: &str, what: &str) -> Result<String> {
    let err = plot_err(what);
    let (ff, fm, fp) = (factor(FREQUENCY_AXIS), factor(MAGNITUDE), factor(PHASE));
    // Each curve in the display units of its axes.
    let shown = |s: &[Series], fy: f64| -> Vec<Series> {
        s.iter()
            .map(|c| Series {
                points: c.points.iter().map(|p| (p.0 * ff, p.1 * fy)).collect(),
                ..c.clone()
            })
            .collect()
    };
    let (magnitude, phase) = (shown(&b.magnitude, fm), shown(&b.phase, fp));
    let pts = |s: &[Series]| -> Vec<(f64, f64)> {
        s.iter().flat_map(|c| c.points.iter().copied()).collect()
    };
    let (mag, ph) = (pts(&magnitude), pts(&phase));
    let fs: Vec<f64> = mag
        .iter()
        .chain(&ph)
        .map(|p| p.0)
        .filter(|f| *f > 0.0 && f.is_finite())
        .collect();
    if fs.is_empty() {
        return Err(PrsmError::invalid(
            "--bode",
            "has no points with a positive frequency",
            what,
        ));
    }
    let (f0, f1) = bounds(&fs, true);
    let (m0, m1) = bounds(
        &mag.iter()
            .map(|p| p.1)
            .filter(|v| *v > 0.0)
            .collect::<Vec<_>>(),
        true,
    );
    let (p0, p1) = bounds(
        &ph.iter()
            .map(|p| p.1)
            .filter(|v| v.is_finite())
            .collect::<Vec<_>>(),
        false,
    );
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(Box::new(e)))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| err(Box::new(e)))?;
        let (top, bottom) = root.split_vertically(390);
        let mut c = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(96)
            .build_cartesian_2d(
                (f0..f1).log_scale().with_key_points(log_ticks(f0, f1)),
                (m0..m1).log_scale().with_key_points(log_ticks(m0, m1)),
            )
            .map_err(|e| err(Box::new(e)))?;
        c.configure_mesh()
            .x_desc(axis_label(FREQUENCY_AXIS))
            // The bars around the name, the unit after: `|dyn_stiffness_h1| (N/µm)`.
            .y_desc(axis_label(MAGNITUDE).replacen(MAGNITUDE, &format!("|{MAGNITUDE}|"), 1))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(|e| err(Box::new(e)))?;
        for (i, s) in magnitude.iter().enumerate() {
            let colour = COLORS[i % COLORS.len()];
            c.draw_series(LineSeries::new(
                s.points.iter().copied().filter(|p| p.1 > 0.0),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(Box::new(e)))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(|e| err(Box::new(e)))?;
        let mut c = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(96)
            .build_cartesian_2d(
                (f0..f1).log_scale().with_key_points(log_ticks(f0, f1)),
                p0..p1,
            )
            .map_err(|e| err(Box::new(e)))?;
        c.configure_mesh()
            .x_desc(axis_label(FREQUENCY_AXIS))
            .y_desc(axis_label(PHASE))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .draw()
            .map_err(|e| err(Box::new(e)))?;
        for (i, s) in phase.iter().enumerate() {
            let colour = COLORS[i % COLORS.len()];
            c.draw_series(LineSeries::new(
                s.points.iter().copied(),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(Box::new(e)))?;
        }
        root.present().map_err(|e| err(Box::new(e)))?;
    }
    Ok(buf)
}

/// The range of `v` (positive values on a log axis), padded when flat.
fn bounds(v: &[f64], log: bool) -> (f64, f64) {
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    if !lo.is_finite() {
        return if log { (1.0, 10.0) } else { (0.0, 1.0) };
    }
    if hi <= lo {
        return if log {
            (lo / 1.1, hi * 1.1)
        } else {
            (lo - 1.0, hi + 1.0)
        };
    }
    if log {
        (lo, hi)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}
