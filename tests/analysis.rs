//! Requirements, yield and tolerance allocation (docs/analysis.md): Wilson intervals against
//! published values, the yield of a synthetic instances.csv with a known pass count, the
//! tolerance interpolation on a constructed monotone yield curve, the ridge of a map on a
//! constructed surface, and a Monte Carlo study whose requirement half the draws fail.

use prsm::analysis::tolerance::{allowance, iso286_grade, Allowance};
use prsm::analysis::yield_table::{compute, wilson, Z95};
use prsm::analysis::Requirement;
use prsm::plot::map::MapData;

use crate::common::sweep::{ok, prsm, setup, text};

/// Published Wilson intervals are given to 4 decimals (Newcombe 1998, Table I; Brown, Cai &
/// DasGupta 2001): agreement to half a unit in the 4th decimal.
const PUBLISHED_TOL: f64 = 5e-5 + 1e-9;

#[test]
fn wilson_matches_published_intervals() {
    // (passes, n, lo, hi): Newcombe (1998) examples 81/263 and 15/148, and 0/20 (an interval
    // that reaches 0 exactly), all at z = 1.96.
    for (x, n, lo, hi) in [
        (81u64, 263u64, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ] {
        let i = wilson(x, n, 1.96);
        assert!(
            (i.lo - lo).abs() < PUBLISHED_TOL && (i.hi - hi).abs() < PUBLISHED_TOL,
            "{x}/{n}: {i:?}, published {lo}–{hi}"
        );
    }
    // With every instance passing the lower bound is n / (n + z²): 100 draws clear 95 %.
    let i = wilson(100, 100, Z95);
    assert!((i.lo - 100.0 / (100.0 + Z95 * Z95)).abs() < 1e-12);
    assert!(i.lo > 0.95 && wilson(32, 32, Z95).lo < 0.95);
}

const INSTANCES: &str = "\
instance,draw,load,status,steps,dyn_stiffness,delta_max
0,0,1e3,ok,10,1.5e8,1e-5
1,1,1e3,ok,10,1.1e8,1e-5
2,2,1e3,step_limited,10,1.3e8,3e-5
3,3,1e3,diverged,10,NaN,NaN
4,4,1e3,ok,10,1.25e8,1.9e-5
5,0,2e3,ok,10,1.0e8,1e-5
6,1,2e3,failed,10,NaN,NaN
7,2,2e3,ok,10,1.3e8,1e-5
";

#[test]
fn yield_of_a_known_sample() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("instances.csv");
    std::fs::write(&path, INSTANCES).unwrap();
    let reqs = vec![
        Requirement::parse_expr("dyn_stiffness>=1.2e8").unwrap(),
        Requirement::parse_expr("delta_max<=2.0e-5").unwrap(),
    ];
    let rows = compute(&path, &["load".to_string()], &reqs).unwrap();
    let find = |load: &str, req: &str| {
        rows.iter()
            .find(|r| r.key == [load] && r.requirement == req)
            .unwrap_or_else(|| panic!("{load} {req}"))
    };
    // load 1e3: stiffness passes 0, 2 (step_limited counts), 4; fails 1; 3 diverged.
    let s = find("1e3", "dyn_stiffness>=1.2e8");
    assert_eq!((s.n, s.n_pass, s.n_not_ok), (5, 3, 1));
    assert_eq!(s.worst.as_ref().unwrap().instance, "1");
    assert!((s.yield_ - 0.6).abs() < 1e-15);
    let d = find("1e3", "delta_max<=2e-5");
    assert_eq!(
        (d.n_pass, d.worst.as_ref().unwrap().instance.as_str()),
        (3, "2")
    );
    // All: 0 and 4 pass both; 2 fails delta_max, 1 fails stiffness.
    let all = find("1e3", "all");
    assert_eq!((all.n, all.n_pass, all.n_not_ok), (5, 2, 1));
    // The failed instance is never a pass.
    let a2 = find("2e3", "all");
    assert_eq!((a2.n, a2.n_pass, a2.n_not_ok), (3, 1, 1));
    assert!(a2.interval.lo < a2.yield_ && a2.yield_ < a2.interval.hi);
}

#[test]
fn unknown_metric_is_a_user_error_naming_the_valid_ones() {
    let (dir, spec) = setup("scenario = \"harmonic\"\n[requirements]\nstiffness = \">= 1e8\"\n");
    let o = prsm(dir.path(), &["run", spec.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let e = text(&o.stderr);
    assert!(
        e.contains("stiffness") && e.contains("dyn_stiffness"),
        "{e}"
    );
    let (dir, spec) =
        setup("scenario = \"harmonic\"\n[requirements]\ndyn_stiffness = \"about 1e8\"\n");
    let o = prsm(dir.path(), &["run", spec.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains(">="), "{}", text(&o.stderr));
}

/// Interpolation is linear: exact to rounding.
const INTERPOLATION_TOL: f64 = 1e-12;

#[test]
fn tolerance_interpolates_a_monotone_yield_curve() {
    // Lower bound 1 − t/10 on t = 0.1 … 1: crosses 0.95 at t = 0.5 between 0.4 and 0.6 (grid
    // of 0.2 steps from 0.2).
    let pts: Vec<(f64, f64)> = (1..=5)
        .map(|k| 0.2 * k as f64)
        .map(|t| (t, 1.0 - t / 10.0))
        .collect();
    match allowance(&pts, 0.95).unwrap() {
        Allowance::Interpolated {
            value,
            below,
            above,
        } => {
            assert!((value - 0.5).abs() < INTERPOLATION_TOL, "{value}");
            assert!(
                (below - 0.4).abs() < INTERPOLATION_TOL && (above - 0.6).abs() < INTERPOLATION_TOL
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        allowance(&pts, 0.999),
        Some(Allowance::NoneMeets { .. })
    ));
    assert!(matches!(allowance(&pts, 0.5), Some(Allowance::AllMeet { largest }) if largest == 1.0));
    // ISO 286 as the seed uses it: the coarsest grade within the allowance.
    assert_eq!(iso286_grade(0.8e-6), Some("IT6"));
    assert_eq!(iso286_grade(0.73e-6), Some("IT6"));
    assert_eq!(iso286_grade(2e-6), Some("IT7"));
    assert_eq!(iso286_grade(0.3e-6), None);
}

/// The ridge is the parabola vertex in log f: exact for a surface parabolic in log f.
const RIDGE_TOL: f64 = 1e-9;

#[test]
fn map_ridge_follows_the_minimum_of_a_constructed_surface() {
    // z(f, y) = (ln f − ln f0(y))² + y with f0 = 1000 · (1 + y) Hz on a log grid 100…10000 Hz.
    let fs: Vec<f64> = (0..25)
        .map(|k| 100.0 * 10f64.powf(k as f64 / 12.0))
        .collect();
    let mut cells = vec![];
    for y in [0.0f64, 0.5, 1.0, 2.0] {
        for f in &fs {
            let f0: f64 = 1000.0 * (1.0 + y);
            cells.push((*f, y, (f.ln() - f0.ln()).powi(2) + y, false));
        }
    }
    let m = MapData::from_cells("frequency", "clearance", "dyn_stiffness", &cells);
    let ridge = m.ridge();
    assert_eq!(ridge.len(), 4);
    for p in ridge {
        let f0 = 1000.0 * (1.0 + p.y);
        assert!((p.x / f0 - 1.0).abs() < RIDGE_TOL, "{p:?}");
    }
    assert!(m.logx);
}

#[test]
fn monte_carlo_requirement_that_half_the_draws_fail() {
    let (dir, spec) = setup(
        r#"
name = "mc"
scenario = "harmonic"
[model]
threads = 4
rollers = 2
[harmonic]
settle_cycles = 2
measure_cycles = 1
frequency = 500.0
[sweep]
mode = "monte-carlo"
samples = 40
[sweep.axes]
error_sd = { uniform = [0.0, 1.1e-6] }
"#,
    );
    let out = dir.path().join("run");
    let out_s = out.to_str().unwrap();
    ok(&prsm(
        dir.path(),
        &[
            "run",
            spec.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out_s,
            "--quiet",
        ],
    ));
    // The median of the 40 draws splits them in halves: the requirement below it fails 20.
    let t = prsm::plot::Table::read(&out.join("instances.csv")).unwrap();
    let c = t.column("delta_max").unwrap();
    let mut v: Vec<f64> = t.rows.iter().map(|r| r[c].parse().unwrap()).collect();
    v.sort_by(f64::total_cmp);
    let median = 0.5 * (v[19] + v[20]);
    let req = format!("delta_max<={median:e}");
    ok(&prsm(dir.path(), &["stats", out_s, "--require", &req]));
    let y = prsm::plot::Table::read(&out.join("yield.csv")).unwrap();
    let col = |n: &str| y.column(n).unwrap();
    let row = &y.rows[0];
    assert_eq!(row[col("n")], "40");
    assert_eq!(row[col("n_pass")], "20");
    let lo: f64 = row[col("wilson95_lo")].parse().unwrap();
    let hi: f64 = row[col("wilson95_hi")].parse().unwrap();
    assert!(lo < 0.5 && 0.5 < hi, "{lo} {hi}");
}

#[test]
fn tolerance_with_too_few_draws_says_the_draws_cap_the_bound() {
    // 4 draws that all pass cap the Wilson lower bound at 51 %: a 95 % target is out of reach
    // at any tolerance, and the answer must say so instead of "even the smallest value fails".
    let (dir, spec) = setup(
        r#"
name = "few"
scenario = "harmonic"
[model]
threads = 4
rollers = 2
[harmonic]
settle_cycles = 2
measure_cycles = 1
frequency = 500.0
[sweep]
mode = "grid"
draws = 4
[sweep.axes]
error_sd = [0.44e-6, 0.73e-6]
"#,
    );
    let out = dir.path().join("run");
    let out_s = out.to_str().unwrap();
    ok(&prsm(
        dir.path(),
        &[
            "run",
            spec.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out_s,
            "--quiet",
        ],
    ));
    let o = prsm(
        dir.path(),
        &[
            "stats",
            out_s,
            "--require",
            "delta_max<=1",
            "--target",
            "0.95",
        ],
    );
    ok(&o);
    let s = text(&o.stdout);
    assert!(
        s.contains("undecided: 4 instances per cell cap the 95 % lower bound at 51")
            && s.contains("73 per cell could"),
        "{s}"
    );
    assert!(!s.contains("fails"), "{s}");
}

/// A near-inert random axis (roller length varied by one part in 10⁹) and a fixed S_d: any
/// spread of δ_max across the samples comes from their machining-error patterns.
const INERT_LHS: &str = r#"
name = "inert"
scenario = "harmonic"
seed = 11
[model]
threads = 4
rollers = 2
error_sd = 1.1e-6
[harmonic]
settle_cycles = 2
measure_cycles = 1
frequency = 500.0
[sweep]
mode = "lhs"
samples = 24
[sweep.axes]
roller_length = { uniform = [0.045, 0.045000000045] }
"#;

/// The same point run for 24 draws.
const ONE_POINT_DRAWS: &str = r#"
name = "draws"
scenario = "harmonic"
seed = 11
[model]
threads = 4
rollers = 2
error_sd = 1.1e-6
[harmonic]
settle_cycles = 2
measure_cycles = 1
frequency = 500.0
[sweep]
mode = "grid"
draws = 24
"#;

fn run_column(spec: &str, column: &str) -> (tempfile::TempDir, Vec<f64>) {
    let (dir, path) = setup(spec);
    let out = dir.path().join("run");
    ok(&prsm(
        dir.path(),
        &[
            "run",
            path.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
    ));
    let t = prsm::plot::Table::read(&out.join("instances.csv")).unwrap();
    let c = t.column(column).unwrap();
    let v = t.rows.iter().map(|r| r[c].parse().unwrap()).collect();
    (dir, v)
}

fn sd(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Two estimates of one spread from 24 values each: their ratio stays within 2 (the issue's
/// bound; a 24-value standard deviation is within about ±30 % at 95 %).
const SPREAD_RATIO: f64 = 2.0;

#[test]
fn lhs_samples_reused_one_error_pattern_so_delta_max_did_not_spread() {
    let (_d1, samples) = run_column(INERT_LHS, "delta_max");
    let (_d2, draws) = run_column(ONE_POINT_DRAWS, "delta_max");
    let (a, b) = (sd(&samples), sd(&draws));
    assert!(b > 0.0, "the draws of one point spread: {draws:?}");
    assert!(
        a / b < SPREAD_RATIO && b / a < SPREAD_RATIO,
        "spread across samples {a:e}, across draws {b:e}"
    );
}

#[test]
fn simulate_draw_reproduces_a_sampled_instance() {
    let (dir, delta) = run_column(INERT_LHS, "delta_max");
    let t = prsm::plot::Table::read(&dir.path().join("run/instances.csv")).unwrap();
    let col = |n: &str| t.column(n).unwrap();
    for k in [5usize, 17] {
        let row = &t.rows[k];
        let draw = &row[col("draw")];
        assert_eq!(
            draw,
            &k.to_string(),
            "the draw column names the sample's pattern"
        );
        // The instance's own values as a one-instance spec, run with its draw.
        let one = INERT_LHS.split("[sweep]").next().unwrap().replace(
            "[model]\n",
            &format!("[model]\nroller_length = {}\n", row[col("roller_length")]),
        );
        let spec = dir.path().join(format!("one{k}.toml"));
        std::fs::write(&spec, one).unwrap();
        let o = prsm(
            dir.path(),
            &[
                "simulate",
                spec.to_str().unwrap(),
                "--backend",
                "cpu",
                "--draw",
                draw,
                "--json",
            ],
        );
        ok(&o);
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(
            j["delta_max"].as_f64().unwrap(),
            delta[k],
            "instance {k}, draw {draw}"
        );
    }
}
