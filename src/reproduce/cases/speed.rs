//! What figures 9 and 10 share: the friction response after a speed step, swept over one axis
//! (the screw speed, the slide-roll ratio). Each figure's file holds its [`SpeedCase`] table.

use crate::error::Result;
use crate::format::percent;
use crate::observe::RESPONSE_BAND;
use crate::plot::{series_from_dir, series_from_probes, Figure, Legend, Table};
use crate::reproduce::analysis::{mm, pct, percent_verdict, Analysis, Claim, StatedChange};
use crate::reproduce::report::Verdict;
use crate::reproduce::table::{col, num};
use crate::spec::Spec;
use std::path::Path;

/// What a speed case compares: the swept axis and the seed's statements about it.
#[derive(Debug, Clone, Copy)]
pub struct SpeedCase {
    /// The swept axis.
    pub axis: &'static str,
    /// Its symbol in the README.
    pub symbol: &'static str,
    /// Unit of the axis, with its leading space (empty for a ratio).
    pub unit: &'static str,
    /// The seed's stated falls of the response time between two axis values.
    pub falls: [StatedChange; 2],
    /// The seed on steady friction.
    pub steady: &'static str,
    /// The seed on the early oscillation.
    pub oscillation: &'static str,
    /// Plot title, before the operating point that [`SpeedCase::title`] appends from the spec.
    pub title: &'static str,
}

/// The claim on the steady friction (the seed's text is the case's [`SpeedCase::steady`]).
const STEADY_CLAIM: &str = "steady friction";

/// The claim on the early oscillation (the seed's text is [`SpeedCase::oscillation`]).
const OSCILLATION_CLAIM: &str =
    "initial oscillation (largest dip of F_L below its running maximum before t_r)";

/// "Similar" / "unchanged" steady friction, read as: spread within 5 % of the mean.
const STEADY_SPREAD: f64 = 0.05;

/// The start plot's span, s: the contact take-up of the first milliseconds.
const START_WINDOW: f64 = 0.01;

/// An overshoot of F_L above F_ss up to this fraction is sampling noise around the settled
/// value, not a response that overshoots (the settled runs sit at a few 1e-4).
const OVERSHOOT_NEGLIGIBLE: f64 = 1e-3;

impl SpeedCase {
    /// The plot title with the operating point the spec fixes (the swept axis left out), so
    /// the figure states what was run rather than what the preset was once written for.
    fn title(&self, spec: &Spec) -> String {
        let mut point = Vec::new();
        if self.axis != "omega" {
            point.push(format!("{} rad/s", spec.speed.omega));
        }
        point.push(format!("b = {}", mm(spec.model.clearance)));
        point.push(format!("{} N", spec.speed.load));
        format!("{} ({})", self.title, point.join(", "))
    }

    /// The claim on the fall `c` of the response time.
    fn fall_claim(&self, c: &StatedChange) -> Claim {
        Claim {
            claim: format!(
                "response time, {sym} = {from} → {to}{u}",
                sym = self.symbol,
                from = c.from,
                to = c.to,
                u = self.unit
            ),
            seed: format!("falls about {:.0} %", c.percent),
        }
    }

    fn steady_claim(&self) -> Claim {
        Claim {
            claim: STEADY_CLAIM.into(),
            seed: self.steady.into(),
        }
    }

    fn oscillation_claim(&self) -> Claim {
        Claim {
            claim: OSCILLATION_CLAIM.into(),
            seed: self.oscillation.into(),
        }
    }

    /// Every claim, in the order of the findings.
    pub fn claims(&self) -> Vec<Claim> {
        let mut v: Vec<Claim> = self.falls.iter().map(|c| self.fall_claim(c)).collect();
        v.push(self.steady_claim());
        v.push(self.oscillation_claim());
        v
    }
}

/// Largest dip of F_L below its running maximum before t_r, as a fraction of F_ss: 0 for a
/// monotonic rise; the size of the early oscillation otherwise (docs/model.md §9 has no metric for
/// it; this is ours, from the probe series).
pub fn initial_oscillation(series: &[(f64, f64)], t_r: f64, f_ss: f64) -> f64 {
    let mut top = f64::NEG_INFINITY;
    let mut dip = 0.0f64;
    for &(t, v) in series {
        if t > t_r {
            break;
        }
        top = top.max(v);
        dip = dip.max(top - v);
    }
    dip / f_ss.abs().max(f64::MIN_POSITIVE)
}

/// One instance of a speed case.
struct Response {
    /// Value of the swept axis.
    x: f64,
    /// Response time, s.
    t_r: f64,
    /// Steady friction force, N.
    f_ss: f64,
    /// [`initial_oscillation`] of its friction probe.
    oscillation: f64,
    /// `friction_overshoot` of instances.csv: max F_L / F_ss − 1.
    overshoot: f64,
}

/// Analyses the run directory `dir` of the speed case `c` (run from `spec`) and writes its
/// plots there.
pub fn analyse(dir: &Path, spec: &Spec, c: &SpeedCase) -> Result<Analysis> {
    let mut a = Analysis::default();
    let file = "instances.csv";
    let inst = Table::read(&dir.join(file))?;
    let (ic, xc) = (col(&inst, "instance", file)?, col(&inst, c.axis, file)?);
    let (tc, fc) = (
        col(&inst, "response_time", file)?,
        col(&inst, "friction_ss", file)?,
    );
    let oc = col(&inst, "friction_overshoot", file)?;
    let probes = Table::read(&dir.join("probes.csv"))?;
    let series = series_from_probes(&probes, "friction_force")?;
    let mut rows: Vec<Response> = inst
        .rows
        .iter()
        .map(|r| {
            let (t_r, f_ss) = (num(r, tc), num(r, fc));
            let label = format!("instance {}", r[ic]);
            let oscillation = series
                .iter()
                .find(|s| s.label == label)
                .map_or(f64::NAN, |s| initial_oscillation(&s.points, t_r, f_ss));
            Response {
                x: num(r, xc),
                t_r,
                f_ss,
                oscillation,
                overshoot: num(r, oc),
            }
        })
        .collect();
    rows.sort_by(|p, q| p.x.total_cmp(&q.x));
    for r in &rows {
        let key = format!("{}={}", c.axis, r.x);
        a.numbers.insert(format!("response_time@{key}"), r.t_r);
        a.numbers.insert(format!("friction_ss@{key}"), r.f_ss);
        a.numbers
            .insert(format!("initial_oscillation@{key}"), r.oscillation);
        a.numbers
            .insert(format!("friction_overshoot@{key}"), r.overshoot);
    }
    let at = |x: f64| {
        rows.iter()
            .find(|r| (r.x - x).abs() <= 1e-9 * x.abs().max(1.0))
            .map(|r| r.t_r)
    };
    let list = rows
        .iter()
        .map(|r| format!("{:.4}", r.t_r))
        .collect::<Vec<_>>()
        .join(", ");
    let values = rows
        .iter()
        .map(|r| format!("{}", r.x))
        .collect::<Vec<_>>()
        .join(", ");
    for stated in &c.falls {
        let (from, to) = (stated.from, stated.to);
        let claim = c.fall_claim(stated);
        let (Some(t0), Some(t1)) = (at(from), at(to)) else {
            a.find(
                &claim,
                format!("not in this run ({} = {values})", c.axis),
                Verdict::Unavailable,
                None,
            );
            continue;
        };
        let fall = 1.0 - t1 / t0;
        let law = 1.0 - from / to;
        a.numbers
            .insert(format!("response_time_fall@{from}->{to}"), fall);
        a.find(
            &claim,
            format!("falls {} (t_r = {t0:.4} s → {t1:.4} s)", pct(fall)),
            percent_verdict(fall, stated.percent),
            Some(format!(
                "the LuGre bristle state settles with the time constant g/(k0·|v_r|) ∝ 1/v_r \
                 (docs/model.md §5), and v_r ∝ {sym}, so t_r ∝ 1/{sym} would fall {}; ours follows that \
                 law; the seed defines neither its response-time criterion nor how its \
                 slide-roll ratio enters v_r (we use v_r = s·(d_S/2)·ω_S and a ±{band} band)",
                pct(law),
                sym = c.symbol,
                band = percent(RESPONSE_BAND)
            )),
        );
    }
    let fss: Vec<f64> = rows
        .iter()
        .map(|r| r.f_ss)
        .filter(|v| v.is_finite())
        .collect();
    let mean = fss.iter().sum::<f64>() / fss.len().max(1) as f64;
    let spread = (fss.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - fss.iter().copied().fold(f64::INFINITY, f64::min))
        / mean;
    a.numbers.insert("friction_ss_spread".into(), spread);
    a.find(
        &c.steady_claim(),
        format!(
            "F_ss = {} N: spread {} of the mean",
            rows.iter()
                .map(|r| format!("{:.1}", r.f_ss))
                .collect::<Vec<_>>()
                .join(", "),
            pct(spread)
        ),
        if !spread.is_finite() {
            Verdict::Unavailable
        } else if spread <= STEADY_SPREAD {
            Verdict::Agrees
        } else {
            Verdict::Differs
        },
        Some("F_ss = μ_c·ΣF_n + k2·v_r: the viscous part grows with v_r".into()),
    );
    let osc: Vec<f64> = rows.iter().map(|r| r.oscillation).collect();
    let rising = osc.windows(2).all(|w| w[1] > w[0]);
    let ends = osc.first().zip(osc.last()).is_some_and(|(p, q)| q > p);
    a.find(
        &c.oscillation_claim(),
        format!(
            "{} of F_ss at {} = {values}",
            osc.iter().map(|v| pct(*v)).collect::<Vec<_>>().join(", "),
            c.symbol
        ),
        if osc.iter().any(|v| !v.is_finite()) {
            Verdict::Unavailable
        } else if rising {
            Verdict::Agrees
        } else if ends {
            Verdict::SameTrend
        } else {
            Verdict::Differs
        },
        Some(
            "the early swings come from the threads closing their clearance (impacts in the first \
             ms), sampled at the probe spacing; not monotonic across all values"
                .into(),
        ),
    );
    a.notes.push(format!(
        "Response times t_r = {list} s at {} = {values} (the earliest time after which F_L stays \
         within ±{} of its mean over the last 20 % of the run, docs/model.md §9). {}",
        c.symbol,
        percent(RESPONSE_BAND),
        overshoot_sentence(&rows, c.symbol)
    ));
    plots(dir, spec, c, &mut a)?;
    Ok(a)
}

/// What `friction_overshoot` of instances.csv says about overshoot: none beyond
/// [`OVERSHOOT_NEGLIGIBLE`], or which axis values overshoot and by how much.
fn overshoot_sentence(rows: &[Response], symbol: &str) -> String {
    let finite: Vec<&Response> = rows.iter().filter(|r| r.overshoot.is_finite()).collect();
    let Some(largest) = finite
        .iter()
        .copied()
        .max_by(|p, q| p.overshoot.total_cmp(&q.overshoot))
    else {
        return "The friction overshoot is not available: friction_overshoot has no finite value \
                in instances.csv."
            .into();
    };
    let take_up = "the early oscillation is the dip of the rising F_L in the first milliseconds, \
                   while the threads take up their clearance";
    let over: Vec<&Response> = finite
        .iter()
        .copied()
        .filter(|r| r.overshoot > OVERSHOOT_NEGLIGIBLE)
        .collect();
    if over.is_empty() {
        return format!(
            "The friction never overshoots its steady value by more than {} here (largest \
             friction_overshoot in instances.csv: {} at {symbol} = {}): {take_up}.",
            percent(OVERSHOOT_NEGLIGIBLE),
            percent(largest.overshoot),
            largest.x
        );
    }
    let at = over
        .iter()
        .map(|r| format!("{} at {symbol} = {}", percent(r.overshoot), r.x))
        .collect::<Vec<_>>()
        .join(", ");
    let rest = finite
        .iter()
        .filter(|r| r.overshoot <= OVERSHOOT_NEGLIGIBLE)
        .map(|r| r.overshoot)
        .fold(f64::NEG_INFINITY, f64::max);
    format!(
        "The friction overshoots its steady value by more than {} in {} of {} runs \
         (friction_overshoot in instances.csv: {at}{}); apart from that, {take_up}.",
        percent(OVERSHOOT_NEGLIGIBLE),
        over.len(),
        finite.len(),
        if rest.is_finite() {
            format!("; the others at most {}", percent(rest))
        } else {
            String::new()
        }
    )
}

/// The friction force of every instance, whole run and start.
fn plots(dir: &Path, spec: &Spec, c: &SpeedCase, a: &mut Analysis) -> Result<()> {
    for (file, caption, range, legend) in [
        (
            "friction.svg",
            "friction force F_L(t)".to_string(),
            None,
            Legend::LowerRight,
        ),
        (
            "friction_start.svg",
            format!(
                "the same, first {} ms (contact take-up)",
                crate::format::number(START_WINDOW * 1e3)
            ),
            Some((0.0, START_WINDOW)),
            Legend::UpperLeft,
        ),
    ] {
        let mut fig = Figure::of(c.title(spec), "t", "friction_force");
        fig.x_range = range;
        fig.legend = legend;
        fig.series = series_from_dir(dir, "t", "friction_force", Some(c.axis), None)?;
        a.plot(dir, file, &caption, &fig)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(x: f64, overshoot: f64) -> Response {
        Response {
            x,
            t_r: 0.01,
            f_ss: 688.0,
            oscillation: 0.1,
            overshoot,
        }
    }

    /// The sentence fig10 wrote while its s = 0.5 run overshot by 17 %: it said "never".
    #[test]
    fn an_overshoot_in_the_data_is_named_with_its_size() {
        let rows = [run(0.1, -2.6e-4), run(0.3, 1.4e-4), run(0.5, 0.1728)];
        let s = overshoot_sentence(&rows, "s");
        assert!(!s.contains("never"), "{s}");
        assert!(s.contains("1 of 3 runs"), "{s}");
        assert!(s.contains("17.3 % at s = 0.5"), "{s}");
        assert!(s.contains("the others at most 0.014 %"), "{s}");
    }

    #[test]
    fn no_overshoot_says_so_with_the_largest_value() {
        let rows = [run(12.5, 5.3e-4), run(62.8, 3.7e-4)];
        let s = overshoot_sentence(&rows, "ω");
        assert!(s.starts_with("The friction never overshoots"), "{s}");
        assert!(s.contains("0.053 % at ω = 12.5"), "{s}");
    }

    #[test]
    fn no_finite_overshoot_is_not_available() {
        let s = overshoot_sentence(&[run(1.0, f64::NAN)], "s");
        assert!(s.contains("not available"), "{s}");
    }
}
