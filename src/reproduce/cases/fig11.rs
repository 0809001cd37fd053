//! Figure 11 of the seed: the dynamic stiffness against frequency for three clearances
//! (S_d = 0.44 µm, 16 kN), with its turning points.

use crate::error::Result;
use crate::format::number;
use crate::plot::{statistics_of, Table};
use crate::reproduce::analysis::{mm, percent_verdict, Analysis, Claim, StatedChange, Statement};
use crate::reproduce::case::PaperCase;
use crate::reproduce::preset::{range, set, set_axis};
use crate::reproduce::report::Verdict;
use crate::reproduce::table::{col, curves, missing, num, Curve};
use crate::spec::Spec;
use std::path::Path;
use toml::{Table as Toml, Value};

mod figure;
mod steady_note;
use figure::plot;
use steady_note::steady_note;

/// Figure 11: dynamic stiffness against frequency for three clearances.
#[derive(Debug, Clone, Copy, Default)]
pub struct Fig11;

/// The seed on the stiffness against the clearance.
const STIFFNESS: Statement = Statement {
    claim: "stiffness against clearance",
    seed: "larger clearances reduce the stiffness significantly",
};

/// The seed on how the clearance effect changes with frequency.
const CLEARANCE_EFFECT: Statement = Statement {
    claim: "clearance effect against frequency",
    seed: "especially at higher frequencies",
};

/// The seed on the shape of the curves.
const SHAPE: Statement = Statement {
    claim: "shape of K_d(f)",
    seed: "stiffness first rises with frequency, peaks at a turning point, then slightly decreases",
};

/// The seed's rises of the turning-point frequency between two clearances (in m).
const SHIFTS: [StatedChange; 2] = [
    StatedChange {
        from: 3e-5,
        to: 2e-5,
        percent: 16.7,
    },
    StatedChange {
        from: 2e-5,
        to: 1e-5,
        percent: 35.7,
    },
];

/// "Significantly" read as: the stiffness falls with the clearance at the lowest frequency and
/// at no fewer than `ORDERED_NUMERATOR / ORDERED_DENOMINATOR` of the frequencies.
const ORDERED_NUMERATOR: usize = 4;
/// See [`ORDERED_NUMERATOR`].
const ORDERED_DENOMINATOR: usize = 5;

fn shift_claim(c: &StatedChange) -> Claim {
    Claim {
        claim: format!("turning-point frequency, b = {} → {}", mm(c.from), mm(c.to)),
        seed: format!("rises {} %", c.percent),
    }
}

/// One row of `turning_points.csv`.
pub(super) struct TurningPoint {
    /// Clearance, m.
    pub(super) clearance: f64,
    /// `max`, `min`, or empty when the curve has none.
    pub(super) kind: String,
    /// Frequency, Hz.
    pub(super) frequency: f64,
    /// Index of the frequency on the axis.
    pub(super) index: usize,
}

impl PaperCase for Fig11 {
    fn name(&self) -> &'static str {
        "fig11"
    }

    fn title(&self) -> &'static str {
        "Figure 11: dynamic stiffness against frequency and clearance"
    }

    fn preset(&self) -> &'static str {
        include_str!("../../../sweeps/fig11.toml")
    }

    fn quick_reduce(&self, root: &mut Toml) {
        set(root, "harmonic", "settle_cycles", Value::Integer(3));
        set(root, "harmonic", "measure_cycles", Value::Integer(2));
        set(root, "sweep", "draws", Value::Integer(2));
        set_axis(root, "frequency", range("log", 100.0, 5000.0, 4));
    }

    fn validation_sample(&self) -> u64 {
        6
    }

    fn claims(&self) -> Vec<Claim> {
        let mut v: Vec<Claim> = vec![STIFFNESS.into(), CLEARANCE_EFFECT.into(), SHAPE.into()];
        v.extend(SHIFTS.iter().map(shift_claim));
        v
    }

    fn analyse(&self, dir: &Path, spec: &Spec) -> Result<Analysis> {
        let mut a = Analysis::default();
        let t = statistics_of(dir, "dyn_stiffness")?
            .ok_or_else(|| missing(dir, "summary.csv", "has no dyn_stiffness rows"))?;
        let cs = curves(&t, "clearance", "frequency", "summary.csv")?;
        let low = against_clearance(&cs, &mut a);
        let tps = turning_points(dir)?;
        shape(&cs, &low, &tps, torsional_mode(spec), &mut a);
        shifts(&tps, spec.harmonic.load_amplitude, &mut a);
        let excl = {
            let (nc, ec) = (
                col(&t, "n", "summary.csv")?,
                col(&t, "n_excluded", "summary.csv")?,
            );
            let n: f64 = t.rows.iter().map(|r| num(r, nc)).sum();
            let e: f64 = t.rows.iter().map(|r| num(r, ec)).sum();
            (n, e)
        };
        a.notes.push(format!(
            "{} of {} (cell, draw) values entered the statistics; {} were excluded (diverged or \
             nonfinite after refinement, all near the resonances where contact forces reach many \
             times the load, docs/model.md §11).",
            excl.0,
            excl.0 + excl.1,
            excl.1
        ));
        if let Some(h1) = statistics_of(dir, "dyn_stiffness_h1")? {
            let c1 = curves(&h1, "clearance", "frequency", "summary.csv")?;
            let nf = c1.first().map_or(0, |c| c.points.len());
            let (lo, hi) = (at(&c1, 0), at(&c1, nf.saturating_sub(1)));
            for (c, k) in c1.iter().zip(&lo) {
                a.numbers.insert(
                    format!("dyn_stiffness_h1_lowest_f@clearance={}", c.group),
                    *k,
                );
            }
            let list = |v: &[f64]| v.iter().map(|&k| number(k)).collect::<Vec<_>>().join(" / ");
            a.notes.push(format!(
                "First-harmonic K_d = F₀/|X₁| (docs/model.md §9), which converges where the \
                 peak-to-peak one does not: mean {} N/m at {:.0} Hz and {} N/m at {:.0} Hz for \
                 b = {} (peak-based: {} and {}); its curves are in dyn_stiffness_h1.svg.",
                list(&lo),
                lowest_f(&c1),
                list(&hi),
                highest_f(&c1),
                c1.iter()
                    .map(|c| mm(c.group))
                    .collect::<Vec<_>>()
                    .join(" / "),
                list(&at(&cs, 0)),
                list(&at(&cs, nf.saturating_sub(1)))
            ));
        }
        if let Some(note) = steady_note(dir, spec)? {
            a.notes.push(note);
        }
        plot(dir, spec, &cs, &tps, &mut a)?;
        Ok(a)
    }
}

/// The undamped screw-torsion mode about the static equilibrium of the spec's base instance
/// under its load, Hz (as `prsm info --modes` lists it); `None` when the equilibrium or the
/// modes cannot be computed, so the text leaves the figure out rather than guess it.
fn torsional_mode(spec: &Spec) -> Option<f64> {
    let plant = spec.instance(0).ok()?.plant::<f64>().ok()?;
    let (_, modes) = crate::modes::modes(&plant, spec.scenario().load_scale()).ok()?;
    modes
        .iter()
        .find(|m| m.body == crate::modes::Body::ScrewTorsion)
        .map(|m| m.frequency)
}

/// A force in N, written in kN as the seed states its loads.
pub(super) fn kilonewtons(f: f64) -> String {
    format!("{} kN", number(f * 1e-3))
}

/// Mean K_d of every curve at frequency index `i` (NaN where a curve has no such point).
fn at(cs: &[Curve], i: usize) -> Vec<f64> {
    cs.iter()
        .map(|c| c.points.get(i).map_or(f64::NAN, |p| p.1))
        .collect()
}

fn falls(v: &[f64]) -> bool {
    v.windows(2).all(|w| w[1] < w[0])
}

fn lowest_f(cs: &[Curve]) -> f64 {
    cs.first()
        .and_then(|c| c.points.first())
        .map_or(f64::NAN, |p| p.0)
}

fn highest_f(cs: &[Curve]) -> f64 {
    cs.first()
        .and_then(|c| c.points.last())
        .map_or(f64::NAN, |p| p.0)
}

/// Larger clearance, lower stiffness: at the lowest frequency, and at how many frequencies; then
/// the size of the effect at the lowest and the highest frequency. Returns K_d at the lowest
/// frequency, per clearance.
fn against_clearance(cs: &[Curve], a: &mut Analysis) -> Vec<f64> {
    let nf = cs.first().map_or(0, |c| c.points.len());
    let low = at(cs, 0);
    let ordered = (0..nf).filter(|&i| falls(&at(cs, i))).count();
    for (c, k) in cs.iter().zip(&low) {
        a.numbers
            .insert(format!("dyn_stiffness_lowest_f@clearance={}", c.group), *k);
    }
    let (f_lo, f_hi) = (lowest_f(cs), highest_f(cs));
    let bs = cs
        .iter()
        .map(|c| mm(c.group))
        .collect::<Vec<_>>()
        .join(" / ");
    a.find(
        &STIFFNESS.into(),
        format!(
            "at {f_lo:.0} Hz mean K_d = {} N/m for b = {bs}; ordered so at {ordered} of {nf} \
             frequencies",
            low.iter()
                .map(|&k| number(k))
                .collect::<Vec<_>>()
                .join(" / ")
        ),
        if low.iter().any(|k| !k.is_finite()) {
            Verdict::Unavailable
        } else if falls(&low) && ordered * ORDERED_DENOMINATOR >= nf * ORDERED_NUMERATOR {
            Verdict::Agrees
        } else if falls(&low) {
            Verdict::SameTrend
        } else {
            Verdict::Differs
        },
        Some(
            "near the resonances the ordering is lost: there the clearance sets where the dip \
             falls rather than the level"
                .into(),
        ),
    );
    let high = at(cs, nf.saturating_sub(1));
    let (r_lo, r_hi) = (
        low.first().copied().unwrap_or(f64::NAN) / low.last().copied().unwrap_or(f64::NAN),
        high.first().copied().unwrap_or(f64::NAN) / high.last().copied().unwrap_or(f64::NAN),
    );
    a.find(
        &CLEARANCE_EFFECT.into(),
        format!(
            "K_d(smallest b) / K_d(largest b) = {r_lo:.3} at {f_lo:.0} Hz, {r_hi:.3} at {f_hi:.0} Hz"
        ),
        if !(r_lo.is_finite() && r_hi.is_finite()) {
            Verdict::Unavailable
        } else if r_hi > r_lo && r_hi > 1.0 {
            Verdict::Agrees
        } else {
            Verdict::Differs
        },
        Some(
            "above the resonances K_d is inertia-dominated (it grows like m·ω²), and the larger \
             clearance, whose resonance dip sits slightly lower, is further up that rise: the order \
             reverses at the highest frequencies instead of widening"
                .into(),
        ),
    );
    low
}

/// The rows of `turning_points.csv`, sorted by clearance.
fn turning_points(dir: &Path) -> Result<Vec<TurningPoint>> {
    let file = "turning_points.csv";
    let tp = Table::read(&dir.join(file))?;
    let (bc, kc, fc, ic) = (
        col(&tp, "clearance", file)?,
        col(&tp, "kind", file)?,
        col(&tp, "frequency", file)?,
        col(&tp, "index", file)?,
    );
    let mut tps: Vec<TurningPoint> = tp
        .rows
        .iter()
        .map(|r| TurningPoint {
            clearance: num(r, bc),
            kind: r[kc].clone(),
            frequency: num(r, fc),
            index: r[ic].parse().unwrap_or(usize::MAX),
        })
        .collect();
    tps.sort_by(|p, q| p.clearance.total_cmp(&q.clearance));
    Ok(tps)
}

/// The shape of the curve of the smallest clearance and the kind of every turning point.
fn shape(
    cs: &[Curve],
    low: &[f64],
    tps: &[TurningPoint],
    torsion_hz: Option<f64>,
    a: &mut Analysis,
) {
    let nf = cs.first().map_or(0, |c| c.points.len());
    let high = at(cs, nf.saturating_sub(1));
    let (f_lo, f_hi) = (lowest_f(cs), highest_f(cs));
    for t in tps {
        a.numbers.insert(
            format!("turning_point_hz@clearance={}", t.clearance),
            t.frequency,
        );
    }
    let kinds = tps
        .iter()
        .map(|t| {
            if t.kind.is_empty() {
                format!("none for {}", mm(t.clearance))
            } else {
                format!(
                    "{} at {:.0} Hz for {}",
                    t.kind,
                    t.frequency,
                    mm(t.clearance)
                )
            }
        })
        .collect::<Vec<_>>()
        .join("; ");
    let all_max = !tps.is_empty() && tps.iter().all(|t| t.kind == "max");
    a.find(
        &SHAPE.into(),
        {
            let c0 = cs.first().map(|c| c.points.as_slice()).unwrap_or(&[]);
            let lo = c0.iter().copied().filter(|p| p.1.is_finite()).fold(
                (f64::NAN, f64::INFINITY),
                |m, p| if p.1 < m.1 { p } else { m },
            );
            let hi = c0.iter().copied().filter(|p| p.1.is_finite()).fold(
                (f64::NAN, f64::NEG_INFINITY),
                |m, p| if p.1 > m.1 { p } else { m },
            );
            // The last point is named only where it is not the highest already.
            let last = if hi.0 == f_hi {
                " (the last point)".to_string()
            } else {
                format!(
                    ", and {} at the last point, {f_hi:.0} Hz",
                    number(high.first().copied().unwrap_or(f64::NAN))
                )
            };
            format!(
                "mean K_d for b = {}: {} N/m at {f_lo:.0} Hz, lowest {} at {:.0} Hz, \
                 highest {} at {:.0} Hz{last}; turning point (extremum of the mean curve): \
                 {kinds}",
                cs.first().map_or("?".into(), |c| mm(c.group)),
                number(low.first().copied().unwrap_or(f64::NAN)),
                number(lo.1),
                lo.0,
                number(hi.1),
                hi.0,
            )
        },
        if tps.is_empty() {
            Verdict::Unavailable
        } else if all_max {
            Verdict::Agrees
        } else {
            Verdict::Differs
        },
        Some(format!(
            "K_d = F₀/x_amp of a lightly damped chain (docs/model.md §9): quasi-static below the \
             screw's torsional mode ({}docs/model.md §11), a resonance dip where x_amp peaks, \
             inertia-dominated (rising) above; the extremum docs/model.md §9 asks for is therefore a \
             minimum; the seed gives no damping, nut mass or amplitude definition that would turn \
             the dip into a peak",
            torsion_hz.map_or(String::new(), |f| format!(
                "≈{} kHz undamped at the base instance's equilibrium, ",
                crate::format::sig(f * 1e-3, 2)
            ))
        )),
    );
}

/// How far the turning point moves between the clearances of [`SHIFTS`].
fn shifts(tps: &[TurningPoint], load: f64, a: &mut Analysis) {
    let tp_at = |b: f64| {
        tps.iter()
            .find(|t| (t.clearance - b).abs() <= 1e-9 * b.abs().max(1e-12) && !t.kind.is_empty())
            .map(|t| t.frequency)
    };
    let b_sorted: Vec<f64> = tps.iter().map(|t| t.clearance).collect();
    for stated in &SHIFTS {
        let (from, to) = (stated.from, stated.to);
        let claim = shift_claim(stated);
        match (tp_at(from), tp_at(to)) {
            (Some(f0), Some(f1)) => {
                let shift = f1 / f0 - 1.0;
                a.numbers
                    .insert(format!("turning_point_shift@{from}->{to}"), shift);
                a.find(
                    &claim,
                    format!("{:+.1} % ({f0:.0} Hz → {f1:.0} Hz)", 100.0 * shift),
                    percent_verdict(shift, stated.percent),
                    Some(format!(
                        "our turning point is the resonance dip, set by the torsional mode and \
                         hardly by the clearance (the clearance changes the contact stiffness \
                         seen at {} only a little), so it barely moves; the seed's peak is a \
                         different feature",
                        kilonewtons(load)
                    )),
                );
            }
            _ => a.find(
                &claim,
                format!(
                    "no turning point for one of these clearances in this run (clearances {})",
                    b_sorted
                        .iter()
                        .map(|b| mm(*b))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                Verdict::Unavailable,
                None,
            ),
        }
    }
}
