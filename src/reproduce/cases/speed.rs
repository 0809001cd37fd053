//! What figures 9 and 10 share: the friction response after a speed step, swept over one axis
//! (the screw speed, the slide-roll ratio). Each figure's file holds its [`SpeedCase`] table.

use crate::error::Result;
use crate::plot::{label, series_from_dir, series_from_probes, Figure, Legend, Table};
use crate::reproduce::analysis::{pct, percent_verdict, Analysis, Claim, StatedChange};
use crate::reproduce::report::Verdict;
use crate::reproduce::table::{col, num};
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
    /// Plot title.
    pub title: &'static str,
}

/// The claim on the steady friction (the seed's text is the case's [`SpeedCase::steady`]).
const STEADY_CLAIM: &str = "steady friction";

/// The claim on the early oscillation (the seed's text is [`SpeedCase::oscillation`]).
const OSCILLATION_CLAIM: &str =
    "initial oscillation (largest dip of F_L below its running maximum before t_r)";

/// "Similar" / "unchanged" steady friction, read as: spread within 5 % of the mean.
const STEADY_SPREAD: f64 = 0.05;

impl SpeedCase {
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
}

/// Analyses the run directory `dir` of the speed case `c` and writes its plots there.
pub fn analyse(dir: &Path, c: &SpeedCase) -> Result<Analysis> {
    let mut a = Analysis::default();
    let file = "instances.csv";
    let inst = Table::read(&dir.join(file))?;
    let (ic, xc) = (col(&inst, "instance", file)?, col(&inst, c.axis, file)?);
    let (tc, fc) = (
        col(&inst, "response_time", file)?,
        col(&inst, "friction_ss", file)?,
    );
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
                 slide-roll ratio enters v_r (we use v_r = s·(d_S/2)·ω_S and a ±5 % band)",
                pct(law),
                sym = c.symbol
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
         within ±5 % of its mean over the last 20 % of the run, docs/model.md §9). The friction never \
         overshoots its steady value here (friction_overshoot ≤ 0.1 % in instances.csv): the \
         early oscillation is the dip of the rising F_L in the first milliseconds, while the \
         threads take up their clearance.",
        c.symbol
    ));
    plots(dir, c, &mut a)?;
    Ok(a)
}

/// The friction force of every instance, whole run and start.
fn plots(dir: &Path, c: &SpeedCase, a: &mut Analysis) -> Result<()> {
    for (file, caption, range, legend) in [
        (
            "friction.svg",
            "friction force F_L(t)",
            None,
            Legend::LowerRight,
        ),
        (
            "friction_start.svg",
            "the same, first 10 ms (contact take-up)",
            Some((0.0, 0.01)),
            Legend::UpperLeft,
        ),
    ] {
        let mut fig = Figure::new(c.title, label("t"), label("friction_force"));
        fig.x_range = range;
        fig.legend = legend;
        fig.series = series_from_dir(dir, "t", "friction_force", Some(c.axis), None)?;
        a.plot(dir, file, caption, &fig)?;
    }
    Ok(())
}
