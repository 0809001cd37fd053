//! Figure 12 of the seed: the deformation ratio δ_e,max/δ_max with and without machining errors
//! against the load, for three error sizes S_d (IT5, IT6, IT7).

use crate::error::Result;
use crate::format::number;
use crate::plot::{series_from_dir, statistics_of, Figure, Series, Style};
use crate::reproduce::analysis::{mm, pct, um, Analysis, Claim, Statement};
use crate::reproduce::case::PaperCase;
use crate::reproduce::preset::{floats, set, set_axis};
use crate::reproduce::report::Verdict;
use crate::reproduce::table::{col, curves, missing, num, Curve};
use crate::spec::Spec;
use std::path::Path;
use toml::{Table, Value};

/// Figure 12: deformation ratio with/without machining errors against load.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fig12;

/// The seed on the ratio against 1.
const ABOVE_ONE: Statement = Statement {
    claim: "δ_e,max / δ_max against 1",
    seed: "the ratio always exceeds 1",
};

/// The seed on the ratio against the error size.
const AGAINST_SD: Statement = Statement {
    claim: "ratio against S_d",
    seed: "grows with the error (IT5 < IT6 < IT7)",
};

/// The seed on the ratio against the load.
const AGAINST_LOAD: Statement = Statement {
    claim: "ratio against load",
    seed: "shrinks with load (more pronounced at lower loads)",
};

/// The seed on IT7 at the lightest load (the claim names [`IT7_SD`]: see [`it7_claim`]).
const IT7_LIGHT: Statement = Statement {
    claim: "at light load",
    seed: "deformation increased by over 20 %",
};

/// The seed's "over 20 %": the excess ratio − 1 at the lightest load.
const IT7_LIGHT_EXCESS: f64 = 0.2;

/// The seed on IT7 at the heaviest load (the claim names [`IT7_SD`]: see [`it7_claim`]).
const IT7_HEAVY: Statement = Statement {
    claim: "at heavy load",
    seed: "below 5 %",
};

/// The seed's "below 5 %": the excess ratio − 1 at the heaviest load.
const IT7_HEAVY_EXCESS: f64 = 0.05;

/// S_d of the IT7 tolerance grade, m.
const IT7_SD: f64 = 1.1e-6;

/// Matching S_d values read back from the CSV, m (far below the IT grades' spacing).
const SD_MATCH: f64 = 1e-12;

/// An IT7 statement with the grade's S_d written from [`IT7_SD`].
fn it7_claim(s: Statement) -> Claim {
    Claim {
        claim: format!("IT7 (S_d = {}) {}", um(IT7_SD), s.claim),
        seed: s.seed.into(),
    }
}

impl PaperCase for Fig12 {
    fn name(&self) -> &'static str {
        "fig12"
    }

    fn title(&self) -> &'static str {
        "Figure 12: deformation ratio with machining errors against load"
    }

    fn preset(&self) -> &'static str {
        include_str!("../../../sweeps/fig12.toml")
    }

    fn quick_reduce(&self, root: &mut Table) {
        set(root, "harmonic", "settle_cycles", Value::Integer(3));
        set(root, "harmonic", "measure_cycles", Value::Integer(2));
        set(root, "sweep", "draws", Value::Integer(4));
        set_axis(root, "error_sd", floats(&[0.0, 0.44e-6, 1.1e-6]));
        set_axis(root, "load_amplitude", floats(&[2000.0, 16000.0]));
    }

    fn validation_sample(&self) -> u64 {
        6
    }

    fn claims(&self) -> Vec<Claim> {
        let mut v: Vec<Claim> = [ABOVE_ONE, AGAINST_SD, AGAINST_LOAD]
            .into_iter()
            .map(Claim::from)
            .collect();
        v.extend([IT7_LIGHT, IT7_HEAVY].map(it7_claim));
        v
    }

    fn analyse(&self, dir: &Path, spec: &Spec) -> Result<Analysis> {
        let mut a = Analysis::default();
        let file = "error_ratio.csv";
        let t = statistics_of(dir, "delta_max_ratio")?
            .ok_or_else(|| missing(dir, file, "has no delta_max_ratio rows"))?;
        let cs = curves(&t, "error_sd", "load_amplitude", file)?;
        let min_c = col(&t, "min", file)?;
        let smallest = t
            .rows
            .iter()
            .map(|r| num(r, min_c))
            .fold(f64::INFINITY, f64::min);
        let n_c = col(&t, "n", file)?;
        let pairs: f64 = t.rows.iter().map(|r| num(r, n_c)).sum();
        a.numbers.insert("smallest_ratio".into(), smallest);
        for c in &cs {
            for p in &c.points {
                a.numbers
                    .insert(format!("mean_ratio@error_sd={},load={}", c.group, p.0), p.1);
            }
        }
        a.find(
            &ABOVE_ONE.into(),
            format!("smallest ratio over all {pairs} paired draws: {smallest:.4}"),
            if !smallest.is_finite() {
                Verdict::Unavailable
            } else if smallest > 1.0 {
                Verdict::Agrees
            } else {
                Verdict::Differs
            },
            Some("a draw whose thread errors are all positive widens every clearance".into()),
        );
        let loads: Vec<f64> = cs
            .first()
            .map_or(vec![], |c| c.points.iter().map(|p| p.0).collect());
        trends(&cs, loads.len(), &mut a);
        it7(dir, &cs, &mut a)?;
        a.notes.push(format!(
            "Each error draw k is paired with the error-free run at the same load (common random \
             numbers, docs/model.md §10); the seed gives no frequency or clearance for this figure, the \
             preset uses {} Hz (far below the resonances) and b = {}.",
            number(spec.harmonic.frequency),
            mm(spec.model.clearance)
        ));
        plot(dir, spec, &loads, &mut a)?;
        Ok(a)
    }
}

/// The mean ratio against S_d (at each of the `nl` loads) and against the load.
fn trends(cs: &[Curve], nl: usize, a: &mut Analysis) {
    let grows = (0..nl)
        .filter(|&i| {
            let v: Vec<f64> = cs
                .iter()
                .map(|c| c.points.get(i).map_or(f64::NAN, |p| p.1))
                .collect();
            v.windows(2).all(|w| w[1] > w[0])
        })
        .count();
    a.find(
        &AGAINST_SD.into(),
        format!(
            "mean ratio grows with S_d at {grows} of {nl} loads (S_d = {})",
            cs.iter()
                .map(|c| um(c.group))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        if nl == 0 {
            Verdict::Unavailable
        } else if grows == nl {
            Verdict::Agrees
        } else {
            Verdict::Differs
        },
        None,
    );
    let shrink = cs
        .iter()
        .filter(|c| {
            c.points
                .first()
                .zip(c.points.last())
                .is_some_and(|(p, q)| q.1 < p.1)
        })
        .count();
    let monotone = cs
        .iter()
        .filter(|c| c.points.windows(2).all(|w| w[1].1 < w[0].1))
        .count();
    a.find(
        &AGAINST_LOAD.into(),
        format!(
            "lightest > heaviest for {shrink} of {} S_d; monotonic in load for {monotone}",
            cs.len()
        ),
        if cs.is_empty() {
            Verdict::Unavailable
        } else if shrink == cs.len() {
            Verdict::Agrees
        } else {
            Verdict::Differs
        },
        None,
    );
}

/// The IT7 excess at the lightest and the heaviest load, sized against the error-free
/// deformation.
fn it7(dir: &Path, cs: &[Curve], a: &mut Analysis) -> Result<()> {
    let it7 = cs.iter().find(|c| (c.group - IT7_SD).abs() < SD_MATCH);
    let (light, heavy) = it7
        .and_then(|c| c.points.first().zip(c.points.last()))
        .map_or((None, None), |(p, q)| (Some(*p), Some(*q)));
    // The error-free deformation, to size the excess the errors add.
    let d0 = statistics_of(dir, "delta_max")?
        .map(|s| -> Result<Vec<(f64, f64)>> {
            let (ec, lc, mc) = (
                col(&s, "error_sd", "summary.csv")?,
                col(&s, "load_amplitude", "summary.csv")?,
                col(&s, "mean", "summary.csv")?,
            );
            let mut v: Vec<(f64, f64)> = s
                .rows
                .iter()
                .filter(|r| num(r, ec) == 0.0)
                .map(|r| (num(r, lc), num(r, mc)))
                .collect();
            v.sort_by(|p, q| p.0.total_cmp(&q.0));
            Ok(v)
        })
        .transpose()?
        .unwrap_or_default();
    let excess = |load: f64, ratio: f64| {
        d0.iter()
            .find(|p| p.0 == load)
            .map(|p| ((ratio - 1.0) * p.1, p.1))
    };
    let why_heavy = match heavy.and_then(|h| excess(h.0, h.1).map(|e| (h, e))) {
        Some((h, (ex, base))) => format!(
            "docs/model.md §9 takes δ_max as the deepest single flank, |z| − min_j c_ij: with errors \
             that flank's clearance is short by the most negative of the thread errors (about 2 S_d \
             for normal draws over a roller's threads) at every load. At {:.0} N the error-free \
             δ_max is {:.2} µm and the errors add {:.2} µm = {:.1} S_d, so the ratio stays well \
             above {}; the seed does not say how its deformation is taken (a load-weighted mean \
             over threads would shrink the excess with load)",
            h.0,
            base * 1e6,
            ex * 1e6,
            ex / IT7_SD,
            1.0 + IT7_HEAVY_EXCESS
        ),
        None => "δ_max is the deepest single flank (docs/model.md §9), which carries the extreme of \
                 the thread errors at every load"
            .into(),
    };
    let missing = || format!("S_d = {} not in this run", um(IT7_SD));
    match light {
        Some(p) => {
            a.numbers.insert("it7_light_excess".into(), p.1 - 1.0);
            a.find(
                &it7_claim(IT7_LIGHT),
                format!("+{} at {:.0} N", pct(p.1 - 1.0), p.0),
                if p.1 - 1.0 > IT7_LIGHT_EXCESS {
                    Verdict::Agrees
                } else if p.1 > 1.0 {
                    Verdict::SameTrend
                } else {
                    Verdict::Differs
                },
                Some(why_heavy.clone()),
            )
        }
        None => a.find(&it7_claim(IT7_LIGHT), missing(), Verdict::Unavailable, None),
    }
    match heavy {
        Some(p) => {
            a.numbers.insert("it7_heavy_excess".into(), p.1 - 1.0);
            a.find(
                &it7_claim(IT7_HEAVY),
                format!("+{} at {:.0} N", pct(p.1 - 1.0), p.0),
                if p.1 - 1.0 < IT7_HEAVY_EXCESS {
                    Verdict::Agrees
                } else if light.is_some_and(|l| p.1 < l.1) {
                    Verdict::SameTrend
                } else {
                    Verdict::Differs
                },
                Some(why_heavy),
            )
        }
        None => a.find(&it7_claim(IT7_HEAVY), missing(), Verdict::Unavailable, None),
    }
    Ok(())
}

/// The mean paired ratio per S_d with its band, and the line ratio = 1 across the loads.
fn plot(dir: &Path, spec: &Spec, loads: &[f64], a: &mut Analysis) -> Result<()> {
    let mut fig = Figure::of(
        format!(
            "Deformation ratio δ_e,max/δ_max (b = {}, {} Hz; mean, band p05–p95)",
            mm(spec.model.clearance),
            number(spec.harmonic.frequency)
        ),
        "load_amplitude",
        "delta_max_ratio",
    );
    fig.series = series_from_dir(
        dir,
        "load_amplitude",
        "delta_max_ratio",
        Some("error_sd"),
        Some(("p05", "p95")),
    )?;
    for s in &mut fig.series {
        if let Some(v) = s
            .label
            .strip_prefix("error_sd = ")
            .and_then(|v| v.parse().ok())
        {
            s.label = format!("S_d = {}", um(v));
        }
    }
    if let (Some(lo), Some(hi)) = (loads.first(), loads.last()) {
        fig.series
            .push(Series::line("ratio = 1", vec![(*lo, 1.0), (*hi, 1.0)]).styled(Style::Dashed));
    }
    a.plot(
        dir,
        "error_ratio.svg",
        "mean paired ratio with its 5–95 % band",
        &fig,
    )
}
