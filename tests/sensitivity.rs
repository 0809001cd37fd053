//! Sensitivity analysis: the estimators on analytic benchmarks through the same code path as
//! `prsm sensitivity` (a plain vector of outputs in design row order), the sobol and morris sweep
//! modes (ids, shards, errors), and a physics sanity check run through prsm itself.

use crate::common::sweep::{ok, prsm, run_cpu, setup, text};
use prsm::sensitivity::design::{self, Design, Method, DUMMY};
use prsm::sensitivity::{analyze_outputs, FactorResult};
use prsm::spec::Spec;
use prsm::sweep::Plan;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::Path;

/// Shares recovered to this at N = 2^13 (the issue's tolerance; the estimators' standard error
/// is about 0.005 there for Ishigami).
const SHARE_TOL: f64 = 0.02;
/// Bootstrap resamples in the tests: enough for an interval, cheap on 2 cores.
const RESAMPLES: usize = 100;

fn sobol(k: usize, n: u64, names: &[&str]) -> Design {
    assert_eq!(names.len(), k);
    Design::new(
        Method::Sobol {
            samples: n,
            second_order: false,
        },
        names.iter().map(|s| s.to_string()).collect(),
        2026,
    )
    .unwrap()
}

/// The model outputs on every design row, in row order: what instances.csv holds per cell.
fn evaluate(d: &Design, f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    (0..d.rows()).map(|r| f(&d.unit(r))).collect()
}

fn s1_st(f: &FactorResult) -> (f64, f64) {
    match f {
        FactorResult::Sobol { s1, st, .. } => (*s1, *st),
        other => panic!("not a Sobol' result: {other:?}"),
    }
}

/// Ishigami on [-π, π]³ with a = 7, b = 0.1.
fn ishigami(u: &[f64]) -> f64 {
    let x: Vec<f64> = u.iter().map(|u| -PI + 2.0 * PI * u).collect();
    x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
}

#[test]
fn ishigami_indices_are_recovered() {
    let d = sobol(3, 1 << 13, &["x1", "x2", "x3"]);
    let r = analyze_outputs(&d, "y", &evaluate(&d, ishigami), false, RESAMPLES, 1);
    assert_eq!((r.used, r.dropped), (1 << 13, 0));
    let s1 = [0.314, 0.442, 0.0];
    let st = [0.558, 0.442, 0.244];
    for (i, f) in r.factors.iter().enumerate() {
        let (g1, gt) = s1_st(f);
        assert!(
            (g1 - s1[i]).abs() < SHARE_TOL,
            "S1[{i}] = {g1}, want {}",
            s1[i]
        );
        assert!(
            (gt - st[i]).abs() < SHARE_TOL,
            "ST[{i}] = {gt}, want {}",
            st[i]
        );
        let FactorResult::Sobol { st_ci, .. } = f else {
            unreachable!()
        };
        // The interval brackets the estimate and is narrow at this N.
        const MAX_WIDTH: f64 = 0.1;
        assert!(st_ci.lo <= gt && gt <= st_ci.hi && st_ci.hi - st_ci.lo < MAX_WIDTH);
    }
}

#[test]
fn linear_additive_shares_and_the_dummy() {
    // y = x1 + 2 x2 + 3 x3 on the unit cube: each share is c_i² / Σ c²; the dummy is read by
    // no evaluation, so it cancels row by row in both estimators.
    let c = [1.0, 2.0, 3.0];
    let d = sobol(4, 1 << 11, &["a", "b", "c", DUMMY]);
    let y = evaluate(&d, |u| u.iter().zip(&c).map(|(u, c)| u * c).sum());
    let r = analyze_outputs(&d, "y", &y, false, RESAMPLES, 2);
    for (ci, f) in c.iter().zip(&r.factors) {
        let share = ci * ci / 14.0;
        let (s1, st) = s1_st(f);
        assert!((s1 - share).abs() < SHARE_TOL && (st - share).abs() < SHARE_TOL);
    }
    // The dummy's floor: an inert factor's indices are zero to rounding.
    const FLOOR: f64 = 1e-12;
    let (s1, st) = s1_st(&r.factors[3]);
    assert!(s1.abs() < FLOOR && st.abs() < FLOOR, "dummy {s1} {st}");
}

#[test]
fn a_failed_evaluation_drops_its_whole_base_point() {
    let d = sobol(3, 64, &["x1", "x2", "x3"]);
    let mut y = evaluate(&d, ishigami);
    // One A_B row of base point 5 and the B row of base point 9.
    y[5 * 5 + 2] = f64::NAN;
    y[9 * 5 + 4] = f64::INFINITY;
    let r = analyze_outputs(&d, "y", &y, false, RESAMPLES, 3);
    assert_eq!((r.used, r.dropped, r.unusable), (62, 2, 2));
    assert!(r.factors.iter().all(|f| s1_st(f).0.is_finite()));
}

#[test]
fn morris_recovers_linear_slopes() {
    let d = Design::new(
        Method::Morris {
            trajectories: 20,
            levels: 4,
        },
        vec!["a".into(), "b".into(), DUMMY.into()],
        7,
    )
    .unwrap();
    let c = [3.0, -0.5];
    let y = evaluate(&d, |u| c[0] * u[0] + c[1] * u[1]);
    let r = analyze_outputs(&d, "y", &y, false, RESAMPLES, 4);
    // Differences of exact level values: exact to rounding.
    const EXACT: f64 = 1e-9;
    for (i, want) in [3.0, 0.5, 0.0].iter().enumerate() {
        let FactorResult::Morris { mu_star, sigma, .. } = r.factors[i] else {
            panic!("not Morris")
        };
        assert!(
            (mu_star - want).abs() < EXACT && sigma < EXACT,
            "{i}: {mu_star} {sigma}"
        );
    }
}

const SOBOL_SPEC: &str = r#"
name = "sens"
scenario = "harmonic"
seed = 5
[model]
threads = 4
rollers = 2
error_sd = 0.44e-6
[harmonic]
frequency = 100.0
settle_cycles = 2
measure_cycles = 1
[sweep]
mode = "sobol"
samples = 4
error_pattern = true
[sweep.axes]
clearance = { uniform = [1e-5, 3e-5] }
load_amplitude = [8000.0, 16000.0]
"#;

#[test]
fn sobol_plan_rows_are_the_saltelli_blocks() {
    let spec = Spec::parse(SOBOL_SPEC, "sens", Path::new(".")).unwrap();
    let p = Plan::new(&spec).unwrap();
    // Factors: clearance, error_pattern; k + 2 = 4 rows per base point, 2 cells.
    assert_eq!((p.samples, p.cells, p.total), (16, 2, 32));
    let clearance = |id: u64| p.values(id)[0];
    for j in 0..4 {
        let row = |b: u64| j * 4 + b;
        let (a, ab0, ab1, b) = (row(0), row(1), row(2), row(3));
        // A_B^(clearance) takes clearance from B, the pattern from A; A_B^(pattern) the reverse.
        assert_eq!(clearance(ab0), clearance(b));
        assert_eq!(p.locate(ab0).draw, p.locate(a).draw);
        assert_eq!(clearance(ab1), clearance(a));
        assert_eq!(p.locate(ab1).draw, p.locate(b).draw);
        // Every row is its own point: no draw-free copy may stand in for another row.
        assert_eq!(p.point_key(ab1), ab1);
        // The second cell repeats the design (common random numbers across grid cells).
        assert_eq!(p.values(16 + a)[0], clearance(a));
        assert_eq!(p.locate(16 + b).draw, p.locate(b).draw);
    }
}

#[test]
fn sensitivity_keys_are_checked() {
    let bad = |edit: &str, needle: &str| {
        let s = SOBOL_SPEC.replace("error_pattern = true", edit);
        let e = Spec::parse(&s, "sens", Path::new("."))
            .and_then(|s| Plan::new(&s))
            .expect_err(edit)
            .to_string();
        assert!(e.contains(needle), "{edit}: {e}");
    };
    bad("error_pattern = true\ndraws = 2", "sweep.draws");
    bad("trajectories = 4", "sweep.trajectories");
    bad("error_pattern = 1", "sweep.error_pattern");
    bad("dumy = true", "dummy");
    let no_sd = SOBOL_SPEC.replace("error_sd = 0.44e-6", "");
    let e = Spec::parse(&no_sd, "sens", Path::new("."))
        .and_then(|s| Plan::new(&s))
        .expect_err("pattern without error_sd")
        .to_string();
    assert!(e.contains("error_pattern"), "{e}");
    let t: toml::Table = toml::from_str("samples = 4\ntrajectories = 3").unwrap();
    assert!(design::from_sweep(&t, "lhs", &["clearance"], 0).is_err());
}

fn read_rows(path: &Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            h.iter()
                .map(String::from)
                .zip(rec.iter().map(String::from))
                .collect()
        })
        .collect()
}

#[test]
fn sobol_runs_shard_merge_and_analyse() {
    let (dir, _) = setup(SOBOL_SPEC);
    let d = dir.path();
    let run = |out: &str, extra: &[&str]| {
        let mut a = vec![
            "run",
            "spec.toml",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            out,
        ];
        a.extend_from_slice(extra);
        ok(&prsm(d, &a));
    };
    run("all", &[]);
    run("s0", &["--shard", "0/2"]);
    run("s1", &["--shard", "1/2"]);
    ok(&prsm(d, &["merge", "s0", "s1", "--out", "m", "--quiet"]));
    assert_eq!(
        std::fs::read(d.join("all/instances.csv")).unwrap(),
        std::fs::read(d.join("m/instances.csv")).unwrap(),
        "2 shards merged vs no sharding"
    );
    // A shard alone is refused: its base points are incomplete.
    let o = prsm(d, &["sensitivity", "s0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let o = prsm(
        d,
        &[
            "sensitivity",
            "m",
            "--metric",
            "dyn_stiffness",
            "--resamples",
            "50",
        ],
    );
    ok(&o);
    assert!(text(&o.stdout).contains("error_pattern"));
    let rows = read_rows(&d.join("m/sensitivity.csv"));
    // 2 cells × 1 metric × 2 factors.
    assert_eq!(rows.len(), 4);
    assert!(rows
        .iter()
        .all(|r| r["ST"].parse::<f64>().unwrap().is_finite()));
    assert!(d.join("m/sensitivity_dyn_stiffness_cell0.svg").exists());
    // Bad input: an unknown metric names the valid ones; a grid run is not a design.
    let o = prsm(d, &["sensitivity", "m", "--metric", "stiffness"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("dyn_stiffness"),
        "{}",
        text(&o.stderr)
    );
    let o = prsm(d, &["sensitivity", "m", "--second-order"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("second_order"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn morris_runs_through_prsm() {
    let spec = SOBOL_SPEC
        .replace("mode = \"sobol\"", "mode = \"morris\"")
        .replace("samples = 4", "trajectories = 3\nlevels = 4")
        .replace("load_amplitude = [8000.0, 16000.0]", "");
    let (dir, _) = setup(&spec);
    let d = dir.path();
    ok(&run_cpu(d, "r", &["--report"]));
    let page = || std::fs::read_to_string(d.join("r/report.html")).unwrap();
    assert!(!page().contains("<section id=\"sensitivity\">"));
    ok(&prsm(
        d,
        &["sensitivity", "r", "--metric", "x_amp", "--no-chart"],
    ));
    // The page of the run is written again with the new table: it does not go stale.
    assert!(page().contains("<section id=\"sensitivity\">"));
    let rows = read_rows(&d.join("r/sensitivity.csv"));
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| r["n_used"] == "3"));
    assert!(rows[0]["mu_star"].parse::<f64>().unwrap() > 0.0);
    // A grid run is not a design: exit 2, naming the modes that are.
    let grid = "name = \"g\"\nscenario = \"harmonic\"\n[model]\nthreads = 4\nrollers = 2\n\
                [harmonic]\nsettle_cycles = 2\nmeasure_cycles = 1\n";
    std::fs::write(d.join("grid.toml"), grid).unwrap();
    ok(&prsm(
        d,
        &[
            "run",
            "grid.toml",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            "g",
        ],
    ));
    let o = prsm(d, &["sensitivity", "g"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("sobol"), "{}", text(&o.stderr));
}

/// The seed's screw at 100 Hz, 16 kN, over the seed's clearance and IT-grade ranges, with a
/// factor known to be negligible: ω_ε over [0.5, 2] rad/s moves K_d by about 0.03 %.
const PHYSICS_SPEC: &str = r#"
name = "physics"
scenario = "harmonic"
seed = 11
[harmonic]
load_amplitude = 16000.0
frequency = 100.0
settle_cycles = 2
measure_cycles = 1
[sweep]
mode = "sobol"
samples = 16
[sweep.axes]
clearance = { uniform = [1e-5, 3e-5] }
error_sd = { uniform = [0.0, 1.1e-6] }
rolling_sign_eps = { uniform = [0.5, 2.0] }
"#;

#[test]
fn physics_clearance_dominates_and_a_negligible_factor_is_negligible() {
    let (dir, _) = setup(PHYSICS_SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    ok(&prsm(
        d,
        &[
            "sensitivity",
            "r",
            "--metric",
            "dyn_stiffness",
            "--resamples",
            "50",
            "--no-chart",
        ],
    ));
    let st: HashMap<String, f64> = read_rows(&d.join("r/sensitivity.csv"))
        .into_iter()
        .map(|r| (r["factor"].clone(), r["ST"].parse().unwrap()))
        .collect();
    // The issue's threshold for a negligible factor.
    const NEGLIGIBLE: f64 = 0.01;
    assert!(st["rolling_sign_eps"] < NEGLIGIBLE, "{st:?}");
    assert!(st["clearance"] > 10.0 * st["error_sd"], "{st:?}");
    assert!(st["clearance"] > 0.5, "{st:?}");
}

#[test]
fn second_order_indices_through_prsm() {
    let spec = SOBOL_SPEC
        .replace("error_pattern = true", "second_order = true")
        .replace(
            "load_amplitude = [8000.0, 16000.0]",
            "load_amplitude = { uniform = [8000.0, 16000.0] }",
        );
    let (dir, _) = setup(&spec);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    ok(&prsm(
        d,
        &[
            "sensitivity",
            "r",
            "--metric",
            "x_amp",
            "--second-order",
            "--no-chart",
        ],
    ));
    // k = 2 factors: one pair.
    let pairs = read_rows(&d.join("r/sensitivity_s2.csv"));
    assert_eq!(pairs.len(), 1);
    assert_eq!(
        (pairs[0]["factor_i"].as_str(), pairs[0]["factor_j"].as_str()),
        ("clearance", "load_amplitude")
    );
    assert!(pairs[0]["S2"].parse::<f64>().unwrap().is_finite());
}

#[test]
fn sensitivity_refuses_rows_changed_after_the_run() {
    let (dir, _) = setup(SOBOL_SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "r", &[]));
    let path = d.join("r/instances.csv");
    let t = String::from_utf8(std::fs::read(&path).unwrap()).unwrap();
    let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
    let c = lines[0].split(',').position(|h| h == "x_amp").unwrap();
    let mut f: Vec<String> = lines[3].split(',').map(str::to_string).collect();
    f[c] = "1e0".into();
    lines[3] = f.join(",");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let o = prsm(d, &["sensitivity", "r", "--no-chart"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("r/instances.csv: ")
            && (err.contains("are not the bytes the run committed") || err.contains("holds ")),
        "names the file and the seal that fails: {err}"
    );
    assert!(!d.join("r/sensitivity.csv").exists(), "nothing computed");
    let o = prsm(d, &["sensitivity", "r", "--no-chart", "--unverified"]);
    ok(&o);
}
