//! The convergence study behind the default step factor (docs/accuracy.md; `prsm accuracy`).
//!
//! It sits above [`crate::reproduce`], whose shipped cases it samples, and [`crate::sweep`];
//! the comparisons it shares with the validation live below both, in [`crate::accuracy`].
//!
//! For a sample of instances of every shipped case, plus a light-load harmonic case, it runs the
//! adaptive reference at its tolerance, a tenth and a hundredth of it, and the fixed-step RK4
//! (f64 and f32, the GPU's precision) at each factor of [`STUDY_FACTORS`]. Per instance and
//! metric the quantity is *well-conditioned* when the three references agree within
//! [`ACCURACY_TARGET`] (two tolerances alone can agree by chance on a trajectory that impacts
//! make chaotic) and the f64 RK4 at [`FINE_FACTOR`] agrees with them too (near a resonance the
//! impacts can make the trajectory so sensitive that no practical fixed step follows the
//! reference's, while three tight references still agree). Only then is the RK4's error at a
//! factor meaningful, and only those errors enter the table; the others are listed. The cost is the mean number of instance-steps per simulated second.

use crate::accuracy::{metric_difference, reference_spread, refine, Trial};
use crate::accuracy::{ACCURACY_TARGET, MAX_HALVINGS, REFERENCE_TIGHTENING};
use crate::batch::{CpuEngine, Engine, Precision, ReferenceEngine, NEVER};
use crate::error::Result;
use crate::metric::names as metric_names;
use crate::progress::ProgressSink;
use crate::reproduce::cases::CASES;
use crate::scenario::StepChoice;
use crate::simulate::{Instance, Outcome};
use crate::spec::Spec;
use crate::sweep::{spread_ids, Plan, Shard};
use serde::Serialize;
use std::path::Path;

/// Step factors c of dt = c / ω_max the study compares.
pub const STUDY_FACTORS: [f64; 5] = [1.0, 0.7, 0.5, 0.35, 0.25];
/// The fine fixed step that must agree with the references for an instance to count as
/// well-conditioned: the study's finest factor halved [`MAX_HALVINGS`] times, the
/// finest step the error check would reach from it.
pub const FINE_FACTOR: f64 = 0.25 / 8.0;
/// Instances sampled per case (spread evenly over the sweep, first and last included); Figure 11
/// spans 100 Hz to 5 kHz and three clearances, so it gets more.
const SAMPLE_PER_CASE: u64 = 8;
/// Instances sampled from Figure 11.
const SAMPLE_FIG11: u64 = 24;

/// The light-load harmonic case: 2 kN at 100 Hz, b = 0.02 mm, no machining errors, where the
/// contacts run at a small fraction of the design deflection the automatic step is sized for.
pub const LIGHT_LOAD_SPEC: &str = r#"name = "light-load"
scenario = "harmonic"
[model]
clearance = 0.02e-3
error_sd = 0.0
[harmonic]
load_amplitude = 2000.0
frequency = 100.0
"#;

/// One case of the study.
#[derive(Debug, Clone)]
pub struct StudyCase {
    /// Case name (the preset's).
    pub name: String,
    /// Its sweep.
    pub plan: Plan,
    /// The sampled instance ids.
    pub ids: Vec<u64>,
}

/// The shipped cases and the light-load case; `quick` samples two instances per case.
pub fn study_cases(quick: bool) -> Result<Vec<StudyCase>> {
    let mut out = Vec::new();
    for case in CASES {
        let spec = case.spec(false)?;
        let n = match (quick, case.name()) {
            (true, _) => 2,
            (false, "fig11") => SAMPLE_FIG11,
            (false, _) => SAMPLE_PER_CASE,
        };
        out.push(sampled(case.name(), &spec, n)?);
    }
    let spec = Spec::parse(LIGHT_LOAD_SPEC, "light-load", Path::new("."))?;
    out.push(sampled("light-load", &spec, 1)?);
    Ok(out)
}

fn sampled(name: &str, spec: &Spec, n: u64) -> Result<StudyCase> {
    let plan = Plan::new(spec)?;
    let ids = spread_ids(Shard::default(), plan.total, n);
    Ok(StudyCase {
        name: name.to_string(),
        plan,
        ids,
    })
}

/// The largest error of one metric at one factor and precision over a case's well-conditioned
/// instances.
#[derive(Debug, Clone, Serialize)]
pub struct StudyRow {
    /// Case name.
    pub case: String,
    /// Metric.
    pub metric: String,
    /// `f64` or `f32`.
    pub precision: &'static str,
    /// Step factor c.
    pub factor: f64,
    /// Instances sampled.
    pub sampled: usize,
    /// Of them, well-conditioned for this metric (the two references agree).
    pub well_conditioned: usize,
    /// Largest relative error against the tighter reference over those, at the factor.
    pub max_error: f64,
    /// The instance of the largest error.
    pub worst_instance: Option<u64>,
    /// Largest relative error of what a sweep started at this factor reports: the run after
    /// the error check (each sampled instance checked and refined on its own).
    pub max_error_checked: f64,
    /// The instance of that largest error.
    pub worst_checked: Option<u64>,
    /// Mean instance-steps per simulated second at this factor.
    pub steps_per_second: f64,
    /// Mean instance-steps per simulated second of the runs the error check reports.
    pub steps_per_second_checked: f64,
}

/// An instance and metric whose reference moves by more than the target between the two
/// tolerances.
#[derive(Debug, Clone, Serialize)]
pub struct IllConditioned {
    /// Case name.
    pub case: String,
    /// Instance id.
    pub instance: u64,
    /// Metric.
    pub metric: String,
    /// Relative difference between the references.
    pub reference_spread: f64,
}

/// The study's result.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    /// Per case, metric, precision and factor.
    pub rows: Vec<StudyRow>,
    /// The ill-conditioned (instance, metric) pairs.
    pub ill_conditioned: Vec<IllConditioned>,
}

/// Runs the study. `progress` counts instance runs.
pub fn run_study(cases: &[StudyCase], progress: &dyn ProgressSink) -> Result<Study> {
    let runs_per_instance = 4 + 2 * STUDY_FACTORS.len() as u64;
    progress.start(
        cases.iter().map(|c| c.ids.len() as u64).sum::<u64>() * runs_per_instance,
        0,
    );
    let inc = |n: u64| progress.advance(n);
    let mut study = Study {
        rows: vec![],
        ill_conditioned: vec![],
    };
    for case in cases {
        let unpinned = |step: StepChoice, rtol: f64| -> Result<Vec<Instance>> {
            case.ids
                .iter()
                .map(|&id| {
                    let mut i = case.plan.instance_with_step(id, step)?;
                    i.rtol = rtol;
                    Ok(i)
                })
                .collect()
        };
        let rtol = case.plan.base.rtol;
        let fine = CpuEngine {
            precision: Precision::F64,
        }
        .run_batch(&unpinned(StepChoice::Auto(FINE_FACTOR), rtol)?, &inc)?;
        // Every other run measures over the fine run's window (`Instance::pinned`): the study
        // compares steps and tolerances, not where a harmonic run chose to settle.
        let build = |step: StepChoice, rtol: f64| -> Result<Vec<Instance>> {
            Ok(unpinned(step, rtol)?
                .into_iter()
                .zip(&fine)
                .map(|(i, f)| i.pinned(&f.metrics))
                .collect())
        };
        let grid = StepChoice::Auto(1.0);
        let r1 = ReferenceEngine.run_batch(&build(grid, rtol)?, &inc)?;
        let r10 = ReferenceEngine.run_batch(&build(grid, rtol / 10.0)?, &inc)?;
        let r2 = ReferenceEngine.run_batch(&build(grid, rtol / REFERENCE_TIGHTENING)?, &inc)?;
        let names = metric_names(case.plan.base.scenario);
        // conditioned[i][m]: the references and the fine RK4 of instance i agree on metric m.
        let mut conditioned = vec![vec![false; names.len()]; case.ids.len()];
        for (i, ((a, mid), b)) in r1.iter().zip(&r10).zip(&r2).enumerate() {
            for (m, name) in names.iter().enumerate() {
                let spread =
                    reference_spread(name, [a, mid, b]).max(metric_difference(name, &fine[i], b));
                if spread <= ACCURACY_TARGET {
                    conditioned[i][m] = true;
                } else {
                    study.ill_conditioned.push(IllConditioned {
                        case: case.name.clone(),
                        instance: case.ids[i],
                        metric: name.to_string(),
                        reference_spread: spread,
                    });
                }
            }
        }
        for (precision, engine) in [
            (
                "f64",
                CpuEngine {
                    precision: Precision::F64,
                },
            ),
            (
                "f32",
                CpuEngine {
                    precision: Precision::F32,
                },
            ),
        ] {
            for &c in &STUDY_FACTORS {
                let insts = build(StepChoice::Auto(c), rtol)?;
                let rate = insts
                    .iter()
                    .map(|i| i.grid().map_or(f64::NAN, |g| 1.0 / g.dt))
                    .sum::<f64>()
                    / insts.len() as f64;
                let outs = engine.run_batch(&insts, &inc)?;
                let start = case
                    .ids
                    .iter()
                    .zip(&outs)
                    .map(|(&id, o)| {
                        let t = Trial {
                            id,
                            step: StepChoice::Auto(c),
                            outcome: o.clone(),
                        };
                        (t, MAX_HALVINGS)
                    })
                    .collect();
                let one = |id: u64, s: StepChoice| {
                    let n = case.ids.iter().position(|&x| x == id).expect("a case id");
                    Ok(case
                        .plan
                        .instance_with_step(id, s)?
                        .pinned(&fine[n].metrics))
                };
                let checked: Vec<Outcome> =
                    refine(case.plan.base.scenario, &engine, &one, start, &NEVER)?
                        .expect("a never-set flag does not cancel")
                        .into_iter()
                        .map(|r| r.trial.outcome)
                        .collect();
                let rate_checked =
                    checked.iter().map(|o| 1.0 / o.metrics.dt).sum::<f64>() / checked.len() as f64;
                for (m, name) in names.iter().enumerate() {
                    let mut row = StudyRow {
                        case: case.name.clone(),
                        metric: name.to_string(),
                        precision,
                        factor: c,
                        sampled: case.ids.len(),
                        well_conditioned: 0,
                        max_error: 0.0,
                        worst_instance: None,
                        max_error_checked: 0.0,
                        worst_checked: None,
                        steps_per_second: rate,
                        steps_per_second_checked: rate_checked,
                    };
                    for i in 0..outs.len() {
                        if !conditioned[i][m] {
                            continue;
                        }
                        row.well_conditioned += 1;
                        let id = case.ids[i];
                        worst(&mut row.max_error, &mut row.worst_instance, id, {
                            metric_difference(name, &outs[i], &r2[i])
                        });
                        worst(&mut row.max_error_checked, &mut row.worst_checked, id, {
                            metric_difference(name, &checked[i], &r2[i])
                        });
                    }
                    study.rows.push(row);
                }
            }
        }
    }
    progress.finish();
    Ok(study)
}

/// Keeps the larger of `max` and `e` with its instance; a run that fails where the reference
/// does not (NaN) is an infinite error.
fn worst(max: &mut f64, at: &mut Option<u64>, id: u64, e: f64) {
    let e = if e.is_nan() { f64::INFINITY } else { e };
    if at.is_none() || e > *max {
        *max = e;
        *at = Some(id);
    }
}

impl Study {
    /// The largest factor at which every well-conditioned instance of every case meets the
    /// target on every metric, in precision `precision`: at the factor itself (`checked` false)
    /// or after the error check (`checked` true).
    pub fn largest_converged_factor(&self, precision: &str, checked: bool) -> Option<f64> {
        STUDY_FACTORS.iter().copied().find(|&c| {
            self.rows
                .iter()
                .filter(|r| r.precision == precision && r.factor == c)
                .all(|r| {
                    let e = if checked {
                        r.max_error_checked
                    } else {
                        r.max_error
                    };
                    e <= ACCURACY_TARGET
                })
        })
    }

    /// The markdown tables of docs/accuracy.md.
    pub fn markdown(&self) -> String {
        use crate::format::percent;
        let mut s = String::new();
        for precision in ["f64", "f32"] {
            s.push_str(&format!(
                "\n**CPU RK4 in {precision}**: largest relative error against the reference \
                 (rtol/{REFERENCE_TIGHTENING}) over the well-conditioned sampled instances, at the \
                 factor → after the error check started there\n\n"
            ));
            s.push_str("| case | metric | well-conditioned |");
            for c in STUDY_FACTORS {
                s.push_str(&format!(" c = {c} |"));
            }
            s.push_str("\n|---|---|---|");
            s.push_str(&"---|".repeat(STUDY_FACTORS.len()));
            s.push('\n');
            let mut keys: Vec<(&str, &str)> = vec![];
            for r in self.rows.iter().filter(|r| r.precision == precision) {
                if !keys.contains(&(r.case.as_str(), r.metric.as_str())) {
                    keys.push((r.case.as_str(), r.metric.as_str()));
                }
            }
            for (case, metric) in keys {
                let rows: Vec<&StudyRow> = self
                    .rows
                    .iter()
                    .filter(|r| r.precision == precision && r.case == case && r.metric == metric)
                    .collect();
                s.push_str(&format!(
                    "| {case} | `{metric}` | {}/{} |",
                    rows[0].well_conditioned, rows[0].sampled
                ));
                let show = |e: f64| {
                    if e > ACCURACY_TARGET {
                        format!("**{}**", percent(e))
                    } else {
                        percent(e)
                    }
                };
                for r in rows {
                    let cell = if r.well_conditioned == 0 {
                        "–".to_string()
                    } else {
                        format!("{} → {}", show(r.max_error), show(r.max_error_checked))
                    };
                    s.push_str(&format!(" {cell} |"));
                }
                s.push('\n');
            }
        }
        s.push_str(
            "\n**Cost** (f64): mean instance-steps per simulated second, at the factor → of the \
             runs the error check reports\n\n| case |",
        );
        for c in STUDY_FACTORS {
            s.push_str(&format!(" c = {c} |"));
        }
        s.push_str("\n|---|");
        s.push_str(&"---|".repeat(STUDY_FACTORS.len()));
        s.push('\n');
        let mut cases: Vec<&str> = vec![];
        for r in &self.rows {
            if !cases.contains(&r.case.as_str()) {
                cases.push(&r.case);
            }
        }
        for case in cases {
            s.push_str(&format!("| {case} |"));
            for c in STUDY_FACTORS {
                let r = self
                    .rows
                    .iter()
                    .find(|r| r.case == case && r.factor == c && r.precision == "f64")
                    .expect("every case has every factor");
                s.push_str(&format!(
                    " {} → {} |",
                    crate::format::number(r.steps_per_second),
                    crate::format::number(r.steps_per_second_checked)
                ));
            }
            s.push('\n');
        }
        s.push_str(&format!(
            "\n**Ill-conditioned** (the references at rtol, rtol/10 and rtol/{REFERENCE_TIGHTENING} \
             and the f64 RK4 at c = {FINE_FACTOR} differ by more than {}): {} of the sampled \
             (instance, metric) pairs\n\n",
            percent(ACCURACY_TARGET),
            self.ill_conditioned.len()
        ));
        if !self.ill_conditioned.is_empty() {
            s.push_str("| case | instance | metric | spread |\n|---|---|---|---|\n");
            for x in &self.ill_conditioned {
                s.push_str(&format!(
                    "| {} | {} | `{}` | {} |\n",
                    x.case,
                    x.instance,
                    x.metric,
                    percent(x.reference_spread)
                ));
            }
        }
        for precision in ["f64", "f32"] {
            for (checked, what) in [(false, "at the factor"), (true, "after the error check")] {
                s.push_str(&format!(
                    "\nLargest factor meeting {} on every well-conditioned instance, {what} \
                     ({precision}): {}\n",
                    percent(ACCURACY_TARGET),
                    self.largest_converged_factor(precision, checked)
                        .map_or("none of the study's".to_string(), |c| format!("c = {c}"))
                ));
            }
        }
        s
    }
}
