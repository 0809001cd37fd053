//! Figure 11's plots: the mean K_d curves with their bands, turning points and the spans the
//! error check found sensitive, for the peak-based and the first-harmonic K_d.

use super::{kilonewtons, TurningPoint};
use crate::error::Result;
use crate::plot::{series_from_dir, statistics_of, Figure, Legend, Series, Style, Table};
use crate::reproduce::analysis::{mm, um, Analysis};
use crate::reproduce::table::{col, num, Curve};
use crate::spec::Spec;
use std::path::Path;

/// The mean K_d curves with their bands and the turning points, for the seed's peak-based K_d
/// and for the first-harmonic one, each with the frequencies the error check found sensitive
/// shaded.
pub(super) fn plot(
    dir: &Path,
    spec: &Spec,
    cs: &[Curve],
    tps: &[TurningPoint],
    a: &mut Analysis,
) -> Result<()> {
    for (metric, file, what) in [
        (
            "dyn_stiffness",
            "dyn_stiffness.svg",
            "peak-based K_d = F₀/x_amp",
        ),
        (
            "dyn_stiffness_h1",
            "dyn_stiffness_h1.svg",
            "first-harmonic K_d = F₀/|X₁|",
        ),
    ] {
        let Some(t) = statistics_of(dir, metric)? else {
            continue;
        };
        let mut fig = Figure::of(
            format!(
                "Dynamic stiffness ({what}), S_d = {}, {} (mean, band p05–p95)",
                um(spec.model.error_sd),
                kilonewtons(spec.harmonic.load_amplitude)
            ),
            "frequency",
            metric,
        );
        fig.logx = true;
        fig.legend = Legend::UpperLeft;
        fig.series = series_from_dir(
            dir,
            "frequency",
            metric,
            Some("clearance"),
            Some(("p05", "p95")),
        )?;
        for s in &mut fig.series {
            if let Some(b) = s
                .label
                .strip_prefix("clearance = ")
                .and_then(|v| v.parse().ok())
            {
                s.label = format!("b = {}", mm(b));
            }
        }
        let sensitive = sensitive_spans(&t)?;
        if metric == "dyn_stiffness" {
            let marks: Vec<(f64, f64)> = tps
                .iter()
                .filter_map(|t| {
                    let c = cs.iter().find(|c| c.group == t.clearance)?;
                    c.points.get(t.index).map(|p| (t.frequency, p.1))
                })
                .collect();
            if !marks.is_empty() {
                fig.series
                    .push(Series::line("turning points", marks).styled(Style::Markers));
            }
        }
        let (lo, hi) = fig
            .series
            .iter()
            .flat_map(|s| {
                s.points
                    .iter()
                    .map(|p| p.1)
                    .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
            })
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
        for (k, (f0, f1)) in sensitive.iter().enumerate() {
            fig.series.push(Series {
                label: if k == 0 {
                    "sensitive (error check)".into()
                } else {
                    String::new()
                },
                points: vec![],
                band: vec![(*f0, lo, hi), (*f1, lo, hi)],
                style: Style::Shade,
            });
        }
        a.notes.push(format!(
            "{metric}: the error check found {} frequency span(s) sensitive (its metric still moved \
             by more than {} between halvings of the step in some cell there; shaded in {file})",
            sensitive.len(),
            crate::format::percent(crate::accuracy::ACCURACY_TARGET)
        ));
        a.plot(
            dir,
            file,
            &format!(
                "mean {what} with its 5–95 % band{}; grey: frequencies where the error check \
                 marked a cell sensitive",
                if metric == "dyn_stiffness" {
                    "; circles: turning points"
                } else {
                    ""
                }
            ),
            &fig,
        )?;
    }
    Ok(())
}

/// The frequency spans (first, last) of adjacent frequencies where some cell of the table is
/// `sensitive`; a single frequency is widened to a quarter of the way to its neighbours in
/// ln f, so it shows.
fn sensitive_spans(t: &Table) -> Result<Vec<(f64, f64)>> {
    let file = "summary.csv";
    let fc = col(t, "frequency", file)?;
    let Some(sc) = t.column("sensitive") else {
        return Ok(vec![]);
    };
    let mut freqs: Vec<f64> = t.rows.iter().map(|r| num(r, fc)).collect();
    freqs.sort_by(f64::total_cmp);
    freqs.dedup();
    let flagged: Vec<bool> = freqs
        .iter()
        .map(|f| {
            t.rows
                .iter()
                .any(|r| num(r, fc) == *f && r[sc].trim() == "true")
        })
        .collect();
    let widen = |i: usize, dir: f64| {
        let j = if dir < 0.0 {
            i.checked_sub(1)
        } else {
            Some(i + 1)
        };
        match j.and_then(|j| freqs.get(j)) {
            Some(&g) => (freqs[i].ln() + 0.25 * (g.ln() - freqs[i].ln())).exp(),
            None => freqs[i],
        }
    };
    let mut spans = Vec::new();
    let mut i = 0;
    while i < freqs.len() {
        if !flagged[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i + 1 < freqs.len() && flagged[i + 1] {
            i += 1;
        }
        spans.push((widen(start, -1.0), widen(i, 1.0)));
        i += 1;
    }
    Ok(spans)
}
