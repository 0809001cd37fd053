//! Accuracy the engine controls and reports (docs/accuracy.md): the error check's refinement on
//! a scripted convergence, its columns in instances.csv and summary.csv, and validation that
//! fails (exit code 1) when the step is far too large and the check is off.

use crate::common::sweep::{ok, prsm, run_cpu, setup, text};
use prsm::accuracy::{refine, Trial, ACCURACY_TARGET, MAX_HALVINGS};
use prsm::batch::{BatchRun, Engine, Progress};
use prsm::observe::{HarmonicMetrics, Metrics, ProbeSeries, Status};
use prsm::scenario::ScenarioKind;
use prsm::scenario::{auto_step, StepChoice, DEFAULT_STEP_FACTOR};
use prsm::simulate::{Instance, Outcome};
use prsm::spec::Spec;
use prsm::sweep::Plan;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// The light-load harmonic case of the convergence study (2 kN, 100 Hz, b = 0.02 mm, S_d = 0),
/// short: the roller-mode peaks are what a coarse step gets wrong first.
const LIGHT: &str = r#"
name = "light"
scenario = "harmonic"
[model]
clearance = 0.02e-3
error_sd = 0.0
[harmonic]
load_amplitude = 2000.0
frequency = 100.0
settle_cycles = 2
measure_cycles = 1
"#;

/// A stand-in engine whose metric converges like `1 + a (dt/dt0)^2` (second order) in x_amp and
/// never converges in delta_max (it alternates by 10 % with each halving), so the refinement's
/// choices can be checked exactly.
struct Converging {
    dt0: f64,
    a: f64,
}

impl Engine for Converging {
    fn name(&self) -> &'static str {
        "scripted"
    }
    fn describe(&self) -> String {
        "test engine".into()
    }
    fn run_batch_until(
        &self,
        batch: &[Instance],
        _: Progress<'_>,
        _: &AtomicBool,
    ) -> prsm::Result<BatchRun> {
        Ok(BatchRun::Complete(
            batch
                .iter()
                .map(|inst| {
                    let dt = inst.grid().unwrap().dt;
                    let r = dt / self.dt0;
                    let x = 1.0 + self.a * r * r;
                    let halvings = (1.0 / r).log2().round() as i32;
                    let d = if halvings % 2 == 0 { 1.0 } else { 1.1 };
                    Outcome {
                        metrics: Metrics {
                            status: Status::Ok,
                            steps: 1,
                            dt,
                            energy_residual: 0.0,
                            delta_obs_sr: 0.0,
                            delta_obs_rn: 0.0,
                            steady: None,
                            harmonic: Some(HarmonicMetrics {
                                x_amp: x,
                                dyn_stiffness: 1.0 / x,
                                delta_max_sr: 1.0,
                                delta_max_rn: 1.0,
                                delta_max: d,
                                x_amp_h1: x,
                                dyn_stiffness_h1: 1.0 / x,
                                phase_h1: 0.0,
                            }),
                            speed: None,
                            evaluations: 0,
                            rejected: 0,
                        },
                        probes: ProbeSeries::default(),
                    }
                })
                .collect(),
        ))
    }
    fn fixed_step(&self) -> bool {
        true
    }
}

#[test]
fn refinement_stops_at_the_coarsest_step_that_agrees_and_marks_what_never_does() {
    let spec = Spec::parse(LIGHT, "light", Path::new(".")).unwrap();
    let plan = Plan::new(&spec).unwrap();
    let inst = plan.instance(0).unwrap();
    let dt0 = inst.grid().unwrap().dt;
    // x_amp differences between s/2^h and s/2^(h+1): a·(3/4)/4^h = 2.25 %, 0.56 %, 0.14 %: the
    // first within the 0.5 % target is h = 2.
    let e = Converging { dt0, a: 0.03 };
    let run = |step: StepChoice| {
        let i = plan.instance_with_step(0, step).unwrap();
        e.run_batch(&[i], &|_| {}).unwrap().remove(0)
    };
    let start = Trial {
        id: 0,
        step: StepChoice::AUTO,
        outcome: run(StepChoice::AUTO),
    };
    let build = |id: u64, s: StepChoice| plan.instance_with_step(id, s);
    let r = refine(
        ScenarioKind::Harmonic,
        &e,
        &build,
        vec![(start, MAX_HALVINGS)],
        &AtomicBool::new(false),
    )
    .unwrap()
    .unwrap()
    .remove(0);
    let names = prsm::metric::names(ScenarioKind::Harmonic);
    let at = |n: &str| names.iter().position(|m| *m == n).unwrap();
    assert_eq!(r.halvings, 2, "x_amp agrees first between dt/4 and dt/8");
    assert_eq!(r.trial.step, StepChoice::AUTO.refined(2));
    assert!(r.converged[at("x_amp")]);
    assert!(
        !r.converged[at("delta_max")],
        "a metric that alternates by 10 % never converges: sensitive"
    );
    let err = r.error.expect("compared with half its step");
    let x_err = err.metrics[at("x_amp")].1;
    assert!(x_err <= ACCURACY_TARGET && x_err > 0.0, "{x_err}");
    assert!(err.metrics[at("delta_max")].1 > ACCURACY_TARGET);
    // Started with no halving left, nothing is run again.
    let again = refine(
        ScenarioKind::Harmonic,
        &e,
        &build,
        vec![(
            Trial {
                id: 0,
                step: StepChoice::AUTO,
                outcome: run(StepChoice::AUTO),
            },
            0,
        )],
        &AtomicBool::new(false),
    )
    .unwrap()
    .unwrap()
    .remove(0);
    assert_eq!(again.halvings, 0);
    assert!(again.error.is_none());
}

/// The fixed step of the light-load case at `times` the automatic step.
fn times_auto(times: f64) -> f64 {
    let spec = Spec::parse(LIGHT, "light", Path::new(".")).unwrap();
    let inst = Plan::new(&spec).unwrap().instance(0).unwrap();
    times * DEFAULT_STEP_FACTOR * auto_step(&inst.derived, 2000.0).dt
}

fn with_solver(lines: &str) -> String {
    format!("{LIGHT}[solver]\n{lines}\n")
}

#[test]
fn a_step_three_times_the_automatic_one_fails_validation_unless_the_error_check_refines_it() {
    let dt = times_auto(3.0);
    let (dir, _) = setup(&with_solver(&format!("dt = {dt:e}\nerror_check = \"off\"")));
    let o = prsm(
        dir.path(),
        &["validate", "spec.toml", "--backend", "cpu", "--sample", "1"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stdout));
    let err = text(&o.stderr);
    assert!(
        err.contains("outside the tolerance") && err.contains("instance 0"),
        "names the instance: {err}"
    );
    assert!(err.contains("delta_max"), "names the metric: {err}");
    // The same step with the error check on: refined until half the step agrees, and valid.
    let (dir, _) = setup(&with_solver(&format!(
        "dt = {dt:e}\nerror_check = \"cell\""
    )));
    ok(&prsm(
        dir.path(),
        &["validate", "spec.toml", "--backend", "cpu", "--sample", "1"],
    ));
}

/// The column `name` of a CSV file's rows.
fn column(path: &Path, name: &str) -> Vec<String> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let c = r
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("{}: no column {name}", path.display()));
    r.records().map(|x| x.unwrap()[c].to_string()).collect()
}

#[test]
fn the_error_check_writes_its_estimate_per_instance_and_per_cell() {
    let dt = times_auto(3.0);
    let (dir, _) = setup(&with_solver(&format!("dt = {dt:e}")));
    let d = dir.path();
    ok(&run_cpu(d, "on", &[]));
    let inst = d.join("on/instances.csv");
    let halvings: u32 = column(&inst, "halvings")[0].parse().unwrap();
    assert!(halvings >= 1, "a step 3x too coarse is refined");
    assert_eq!(column(&inst, "checked"), ["1"]);
    let e: f64 = column(&inst, "delta_max_rn_error")[0].parse().unwrap();
    assert!(e <= ACCURACY_TARGET, "{e}");
    let summary = d.join("on/summary.csv");
    let metrics = column(&summary, "metric");
    let errs = column(&summary, "numerical_error");
    let k = metrics.iter().position(|m| m == "delta_max_rn").unwrap();
    assert_eq!(
        errs[k].parse::<f64>().unwrap(),
        e,
        "the cell's estimate is its check's"
    );
    // A cell is sensitive exactly where its estimate stays above the target: at 3x the step,
    // δ_max,SR's estimate (its dt/2 → dt/4 difference times the peak safety factor, 2 × 0.25 %)
    // does, and the refinement stops when that difference no longer halves.
    for (s, e) in column(&summary, "sensitive").iter().zip(&errs) {
        let e: f64 = e.parse().unwrap();
        assert_eq!(
            s == "true",
            e > ACCURACY_TARGET,
            "sensitive {s} with estimate {e}"
        );
    }
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("on/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["numerical"]["error_check"], "cell");

    // Off: nothing compared, so no estimate anywhere.
    let (dir, _) = setup(&with_solver("error_check = \"off\""));
    let d = dir.path();
    ok(&run_cpu(d, "off", &[]));
    let inst = d.join("off/instances.csv");
    assert_eq!(column(&inst, "halvings"), ["0"]);
    assert_eq!(column(&inst, "checked"), ["0"]);
    assert_eq!(column(&inst, "x_amp_error"), ["NaN"]);
    assert!(column(&d.join("off/summary.csv"), "numerical_error")
        .iter()
        .all(|e| e == "NaN"));
}

#[test]
fn bad_solver_keys_name_the_value_and_the_allowed_range() {
    for (lines, needle) in [
        ("step_factor = 0.0", "solver.step_factor"),
        ("step_factor = 3.5", "(0, 2.8]"),
        (
            "error_check = \"sometimes\"",
            "\"cell\", \"all\" or \"off\"",
        ),
        ("dt = 1e-6\nstep_factor = 0.5", "either a step or a factor"),
    ] {
        let (dir, _) = setup(&with_solver(lines));
        let o = run_cpu(dir.path(), "x", &[]);
        assert_eq!(o.status.code(), Some(2), "{lines}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(needle),
            "{lines}: {}",
            text(&o.stderr)
        );
        assert!(
            !dir.path().join("x/instances.csv").exists(),
            "{lines}: wrote nothing"
        );
    }
}

#[test]
fn error_check_all_compares_every_instance_and_cell_only_the_first_of_each_cell() {
    // Two draws per point with machining errors: "cell" checks one instance per cell, "all"
    // every instance.
    let spec = LIGHT.replace("error_sd = 0.0", "error_sd = 0.44e-6")
        + "[sweep]\nmode = \"grid\"\ndraws = 2\n[sweep.axes]\nload_amplitude = [2000.0, 4000.0]\n";
    for (mode, want) in [
        ("cell", ["1", "0", "1", "0"]),
        ("all", ["1", "1", "1", "1"]),
    ] {
        let (dir, _) = setup(&format!("{spec}[solver]\nerror_check = \"{mode}\"\n"));
        ok(&run_cpu(dir.path(), "r", &[]));
        let checked = column(&dir.path().join("r/instances.csv"), "checked");
        assert_eq!(checked, want, "error_check = {mode}");
    }
}
