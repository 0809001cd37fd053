//! The rigid check: the seed compares its bond-graph model with an Adams multibody model under a
//! ramp to 62.8 rad/s and 16 kN; we compare with the exact rigid-body answer v_N(t) = a·ω_in(t)
//! (docs/model.md §8), which Adams approximates for this case.

use crate::error::Result;
use crate::format::number;
use crate::model::Derived;
use crate::plot::{series_from_probes, Figure, Legend, Series, Style, Table};
use crate::reproduce::analysis::{pct, Analysis, Claim, Statement};
use crate::reproduce::case::PaperCase;
use crate::reproduce::preset::set;
use crate::reproduce::report::Verdict;
use crate::reproduce::table::{col, missing, num};
use crate::spec::Spec;
use std::path::Path;
use toml::{Table as Toml, Value};

/// The rigid check against the seed's Adams model.
#[derive(Debug, Clone, Copy, Default)]
pub struct Adams;

/// The seed's statement on the steady state.
const STEADY: Statement = Statement {
    claim: "steady-state nut velocity",
    seed: "differs from Adams by 0.5 %",
};

/// The seed's 0.5 % as the bound on our relative steady-velocity error.
const STEADY_ERROR: f64 = 5e-3;

/// The seed's statement on the rise phase.
const RISE: Statement = Statement {
    claim: "rise phase",
    seed: "the rise phases of bond graph and Adams nearly overlap",
};

/// "Nearly overlap", read as: within 5 % of a·ω₀ at every probe sample.
const RISE_DEVIATION: f64 = 0.05;

impl PaperCase for Adams {
    fn name(&self) -> &'static str {
        "adams"
    }

    fn title(&self) -> &'static str {
        "Rigid check (the seed's Adams comparison)"
    }

    fn preset(&self) -> &'static str {
        include_str!("../../../sweeps/adams.toml")
    }

    fn quick_reduce(&self, root: &mut Toml) {
        set(root, "speed", "duration", Value::Float(0.05));
        set(root, "output", "probe_samples", Value::Integer(501));
    }

    fn validation_sample(&self) -> u64 {
        1
    }

    fn claims(&self) -> Vec<Claim> {
        vec![STEADY.into(), RISE.into()]
    }

    fn analyse(&self, dir: &Path, spec: &Spec) -> Result<Analysis> {
        let mut a = Analysis::default();
        let inst = Table::read(&dir.join("instances.csv"))?;
        let file = "instances.csv";
        let row = inst
            .rows
            .first()
            .ok_or_else(|| missing(dir, file, "has no rows"))?;
        let err = num(row, col(&inst, "velocity_error", file)?);
        let v_ss = num(row, col(&inst, "nut_velocity_ss", file)?);
        let status = row[col(&inst, "status", file)?].clone();
        let d = Derived::new(&spec.model)?;
        let sc = spec.scenario();
        let omega0 = spec.speed.omega;
        let v_rigid = d.a * omega0;
        let probes = Table::read(&dir.join("probes.csv"))?;
        let v = series_from_probes(&probes, "nut_velocity")?
            .into_iter()
            .next()
            .map(|s| s.points)
            .unwrap_or_default();
        let rigid: Vec<(f64, f64)> = v.iter().map(|p| (p.0, d.a * sc.omega_in(p.0))).collect();
        let (mut dev, mut t_dev) = (0.0f64, f64::NAN);
        for (p, r) in v.iter().zip(&rigid) {
            let e = (p.1 - r.1).abs() / v_rigid;
            if e > dev {
                dev = e;
                t_dev = p.0;
            }
        }
        a.numbers.insert("velocity_error".into(), err);
        a.numbers.insert("nut_velocity_ss".into(), v_ss);
        a.numbers.insert("rigid_velocity".into(), v_rigid);
        a.numbers.insert("max_transient_deviation".into(), dev);
        a.find(
            &STEADY.into(),
            format!(
                "v_ss = {v_ss:.7} m/s against the rigid a·ω₀ = {v_rigid:.7} m/s: {err:+.2e} ({status})"
            ),
            if !err.is_finite() {
                Verdict::Unavailable
            } else if err.abs() <= STEADY_ERROR {
                Verdict::Agrees
            } else {
                Verdict::Differs
            },
            Some(
                "the steady state is the kinematic v = a·ω of docs/model.md §2; a larger error means the \
                 run had not settled in its last 20 %"
                    .into(),
            ),
        );
        a.find(
            &RISE.into(),
            format!(
                "largest |v_N − a·ω_in(t)| over the run: {} of a·ω₀ (t = {:.4} s, during the {} s ramp)",
                pct(dev),
                t_dev,
                spec.speed.ramp_time
            ),
            if !dev.is_finite() {
                Verdict::Unavailable
            } else if dev <= RISE_DEVIATION {
                Verdict::Agrees
            } else {
                Verdict::Differs
            },
            Some(format!(
                "the contacts' compliance lets the nut lag the rigid answer while the {} load is \
                 taken up at the start",
                kilonewtons(spec.speed.load)
            )),
        );
        a.notes.push(format!(
            "The seed compares its bond-graph model with an Adams multibody model; we compare with the \
             exact rigid-body answer v_N(t) = a·ω_in(t) (docs/model.md §8), which Adams approximates for this \
             case. The ramp is the model's version (docs/model.md §8) of the Adams STEP function (smooth cubic, {}). \
             The preset starts at the static equilibrium under the load (`initial = \"equilibrium\"`): \
             a rigid model has no load take-up; from rest the nut first falls back onto the threads \
             under the {}, a transient of the contacts that has no rigid counterpart.",
            milliseconds(spec.speed.ramp_time),
            kilonewtons(spec.speed.load)
        ));
        plots(dir, spec, &v, &rigid, &mut a)?;
        Ok(a)
    }
}

/// The nut velocity against the rigid answer, whole run and start.
fn plots(
    dir: &Path,
    spec: &Spec,
    v: &[(f64, f64)],
    rigid: &[(f64, f64)],
    a: &mut Analysis,
) -> Result<()> {
    let start = 3.0 * spec.speed.ramp_time.max(0.01);
    for (file, caption, range) in [
        (
            "nut_velocity.svg",
            "nut velocity against the rigid answer a·ω_in(t)".to_string(),
            None,
        ),
        (
            "nut_velocity_start.svg",
            format!(
                "the same, first {} (the ramp and the load take-up)",
                milliseconds(start)
            ),
            Some((0.0, start)),
        ),
    ] {
        let mut fig = Figure::of(
            format!("Rigid check: v_N against a·ω_in(t), {} N", spec.speed.load),
            "t",
            "nut_velocity",
        );
        fig.x_range = range;
        fig.legend = Legend::LowerRight;
        fig.series = vec![
            Series::line("v_N (prsm)", v.to_vec()),
            Series::line("a·ω_in(t) (rigid)", rigid.to_vec()).styled(Style::Dashed),
        ];
        a.plot(dir, file, &caption, &fig)?;
    }
    Ok(())
}

/// A force in N, written in kN as the seed states its loads.
fn kilonewtons(f: f64) -> String {
    format!("{} kN", number(f * 1e-3))
}

/// A time in s, written in ms.
fn milliseconds(t: f64) -> String {
    format!("{} ms", number(t * 1e3))
}
