//! Sweep expansion (counts, order, lhs strata), common random numbers, and the statistics
//! (by hand on a small fixed sample; turning point of a known parabola in log f).

use prsm::model::{Clearances, Interface};
use prsm::spec::Spec;
use prsm::stats::{
    parabola_vertex, quantile_sorted, student_t_975, summarize, turning_point, Extremum,
};
use prsm::sweep::{Mode, Plan};
use std::path::Path;

fn plan(text: &str) -> Plan {
    let spec = Spec::parse(text, "t", Path::new(".")).expect("spec parses");
    Plan::new(&spec).expect("plan expands")
}

fn plan_err(text: &str) -> String {
    let spec = Spec::parse(text, "t", Path::new(".")).expect("spec parses");
    Plan::new(&spec)
        .map(|_| ())
        .expect_err("must be rejected")
        .to_string()
}

const GRID: &str = r#"
scenario = "harmonic"
[harmonic]
settle_cycles = 1
measure_cycles = 1
[sweep]
mode = "grid"
draws = 2
[sweep.axes]
frequency = { log = [100.0, 10000.0], n = 3 }
clearance = [1e-5, 2e-5, 3e-5, 4e-5]
"#;

#[test]
fn grid_counts_and_order() {
    let p = plan(GRID);
    assert_eq!(p.mode, Mode::Grid);
    assert_eq!(p.total, 4 * 3 * 2);
    assert_eq!(p.cells, 12);
    // Axes alphabetical (TOML tables are unordered); the last axis varies fastest, the draw
    // faster still: id = ((i_clearance · 3 + i_frequency) · 2 + draw).
    assert_eq!(p.axis_names(), vec!["clearance", "frequency"]);
    let freqs = [100.0, 1000.0, 10000.0];
    let clear = [1e-5, 2e-5, 3e-5, 4e-5];
    let mut id = 0;
    for c in clear {
        for f in freqs {
            for d in 0..2 {
                let v = p.values(id);
                assert_eq!(v[0], c, "id {id}");
                assert!((v[1] - f).abs() < 1e-9 * f, "id {id}: {} vs {f}", v[1]);
                assert_eq!(p.locate(id).draw, d);
                id += 1;
            }
        }
    }
    // The log range lands exactly on its ends.
    assert_eq!(p.values(0)[1], 100.0);
    assert_eq!(p.values(5)[1], 10000.0);
    // Instances carry the axis values.
    let inst = p.instance(23).unwrap();
    assert_eq!(inst.params.clearance, 4e-5);
}

#[test]
fn sweep_order_key_reorders_axes() {
    let p = plan(&GRID.replace(
        "[sweep.axes]",
        "order = [\"frequency\", \"clearance\"]\n[sweep.axes]",
    ));
    assert_eq!(p.axis_names(), vec!["frequency", "clearance"]);
    assert_eq!(p.values(2), vec![100.0, 2e-5]); // id 2 = cell 1 = (frequency 0, clearance 1)
}

const MC: &str = r#"
scenario = "harmonic"
[harmonic]
settle_cycles = 1
measure_cycles = 1
[sweep]
mode = "monte-carlo"
samples = 50
draws = 3
[sweep.axes]
load_amplitude = [8000.0, 16000.0]
clearance = { uniform = [1e-5, 3e-5] }
error_sd = { lognormal = [4e-7, 0.3] }
"#;

#[test]
fn monte_carlo_counts_order_and_ranges() {
    let p = plan(MC);
    assert_eq!(p.total, 2 * 50 * 3);
    assert_eq!(p.samples, 50);
    // id = (cell · samples + sample) · draws + draw.
    let l = p.locate(2 * 50 * 3 - 1);
    assert_eq!((l.cell, l.sample, l.draw), (1, 49, 2));
    let names = p.axis_names();
    assert_eq!(names, vec!["clearance", "error_sd", "load_amplitude"]);
    for s in 0..50 {
        let a = p.point_values(0, s);
        let b = p.point_values(1, s);
        // Random axes are common to every cell; only the grid axis differs.
        assert_eq!(a[0], b[0]);
        assert_eq!(a[1], b[1]);
        assert_eq!((a[2], b[2]), (8000.0, 16000.0));
        assert!(a[0] >= 1e-5 && a[0] <= 3e-5);
        assert!(a[1] > 0.0);
    }
    // Every draw of a point has the same axis values.
    assert_eq!(p.values(0), p.values(2));
    // Distinct samples differ, and the expansion is a pure function of the spec.
    assert_ne!(p.point_values(0, 0), p.point_values(0, 1));
    assert_eq!(plan(MC).values(77), p.values(77));
    // Another seed gives other samples.
    assert_ne!(plan(&format!("seed = 9\n{MC}")).values(77), p.values(77));
}

#[test]
fn lhs_hits_each_stratum_once_per_axis() {
    const N: u64 = 97;
    let p = plan(&format!(
        r#"
scenario = "harmonic"
[sweep]
mode = "lhs"
samples = {N}
[sweep.axes]
clearance = {{ uniform = [1e-5, 3e-5] }}
load_amplitude = {{ uniform = [1000.0, 16000.0] }}
error_sd = {{ normal = [1e-6, 1e-7] }}
"#
    ));
    assert_eq!(p.total, N);
    for axis in 0..3 {
        let mut hit = vec![0u32; N as usize];
        for s in 0..N {
            let u = p.unit(axis, s);
            assert!(u > 0.0 && u < 1.0);
            hit[(u * N as f64).floor() as usize] += 1;
        }
        assert!(
            hit.iter().all(|&h| h == 1),
            "axis {axis}: strata hits {hit:?}"
        );
    }
    // And the values of a uniform axis sit in their strata.
    let mut hit = vec![0u32; N as usize];
    for s in 0..N {
        let c = p.point_values(0, s)[0];
        let k = (((c - 1e-5) / 2e-5) * N as f64).floor() as usize;
        hit[k.min(N as usize - 1)] += 1;
    }
    assert!(hit.iter().all(|&h| h == 1));
}

#[test]
fn common_random_numbers_same_draw_same_xi() {
    let p = plan(
        r#"
scenario = "harmonic"
seed = 5
[model]
rollers = 3
threads = 6
[sweep]
draws = 4
[sweep.axes]
clearance = [1e-5, 3e-5]
frequency = [200.0, 900.0]
error_sd = [0.44e-6, 1.1e-6]
"#,
    );
    let xi = |id: u64| -> Vec<f64> {
        let inst = p.instance(id).unwrap();
        let (b, sd) = (inst.params.clearance, inst.params.error_sd);
        inst.clearances
            .values
            .iter()
            .map(|c| (c - b) / sd)
            .collect()
    };
    // Tolerance of recovering ξ = (c − b)/S_d in f64: a few ulps of b/S_d ≈ 70.
    const XI_TOL: f64 = 1e-12 * 100.0;
    for d in 0..4 {
        let ids: Vec<u64> = (0..p.total).filter(|&i| p.locate(i).draw == d).collect();
        assert_eq!(ids.len(), 8);
        let x0 = xi(ids[0]);
        for &id in &ids[1..] {
            let x = xi(id);
            for (a, b) in x0.iter().zip(&x) {
                assert!(
                    (a - b).abs() < XI_TOL,
                    "draw {d}, instance {id}: ξ {a} vs {b}"
                );
            }
        }
        // What every backend gets is this CPU-drawn pattern (docs/model.md §10).
        let inst = p.instance(ids[3]).unwrap();
        assert_eq!(inst.clearances, Clearances::drawn(&inst.params, 5, d));
    }
    // Different draws are different patterns.
    assert_ne!(xi(0), xi(1));
    // ξ of one thread does not depend on the number of threads either.
    let c = p.instance(0).unwrap().clearances;
    let mut q = p.instance(0).unwrap().params;
    q.threads = 3;
    let c3 = Clearances::drawn(&q, 5, 0);
    for j in 0..3 {
        assert_eq!(c.get(Interface::Rn, 2, j), c3.get(Interface::Rn, 2, j));
    }
}

#[test]
fn bad_axes_name_the_key() {
    let e = plan_err("scenario = \"harmonic\"\n[sweep.axes]\nclearence = [1e-5]\n");
    assert!(
        e.contains("clearence") && e.contains("did you mean `clearance`"),
        "{e}"
    );
    let e = plan_err("scenario = \"harmonic\"\n[sweep.axes]\nomega = [1.0]\n");
    assert!(e.contains("omega") && e.contains("[speed]"), "{e}");
    let e = plan_err(
        "scenario = \"harmonic\"\n[sweep.axes]\nfrequency = { log = [5000.0, 50.0], n = 4 }\n",
    );
    assert!(
        e.contains("sweep.axes.frequency.log") && e.contains("reversed"),
        "{e}"
    );
    let e =
        plan_err("scenario = \"harmonic\"\n[sweep.axes]\nerror_sd = { uniform = [0.0, 1e-6] }\n");
    assert!(
        e.contains("sweep.axes.error_sd") && e.contains("monte-carlo"),
        "{e}"
    );
    let e = plan_err("scenario = \"harmonic\"\n[sweep]\nmode = \"lhs\"\nsamples = 0\n");
    assert!(e.contains("sweep.samples"), "{e}");
    let e = plan_err("scenario = \"harmonic\"\n[sweep]\nsampels = 3\n");
    assert!(e.contains("did you mean `samples`"), "{e}");
    let e = plan_err("scenario = \"harmonic\"\n[sweep.axes]\nthreads = [2.5]\n");
    assert!(e.contains("sweep.axes.threads"), "{e}");
    let e = plan_err("scenario = \"harmonic\"\n[sweep.axes]\nclearance = [1e-5, 1e-5]\n");
    assert!(e.contains("repeats"), "{e}");
}

#[test]
fn out_of_range_points_are_found_before_any_work() {
    let spec = Spec::parse(
        "scenario = \"harmonic\"\n[sweep]\nmode = \"monte-carlo\"\nsamples = 200\n[sweep.axes]\nerror_sd = { normal = [0.0, 1e-6] }\n",
        "t",
        Path::new("."),
    )
    .unwrap();
    let e = Plan::new(&spec).unwrap().check().unwrap_err().to_string();
    assert!(
        e.contains("model.error_sd") && e.contains("sweep point"),
        "{e}"
    );
}

// ---- statistics ----

/// Tolerance for hand-computed statistics: they are exact up to f64 rounding.
const HAND_TOL: f64 = 1e-12;

#[test]
fn summary_by_hand() {
    // x = 2, 4, 4, 4, 5, 5, 7, 9: mean 5, Σ(x − 5)² = 32, s² = 32/7.
    let mut v = vec![9.0, 4.0, 2.0, 5.0, 4.0, f64::NAN, 7.0, 4.0, 5.0];
    let s = summarize(&mut v);
    assert_eq!(s.n, 8, "the NaN is skipped");
    assert!((s.mean - 5.0).abs() < HAND_TOL);
    let sd = (32.0f64 / 7.0).sqrt();
    assert!((s.std - sd).abs() < HAND_TOL);
    assert_eq!((s.min, s.max), (2.0, 9.0));
    // Type-7 quantiles: h = 7p. p05: h = 0.35 → 2 + 0.35·(4 − 2) = 2.7; p50: h = 3.5 → 4.5;
    // p95: h = 6.65 → 7 + 0.65·(9 − 7) = 8.3.
    assert!((s.p05 - 2.7).abs() < HAND_TOL);
    assert!((s.p50 - 4.5).abs() < HAND_TOL);
    assert!((s.p95 - 8.3).abs() < HAND_TOL);
    // CI: 5 ± t(0.975, 7) · s/√8 with t = 2.364624252.
    let half = 2.364_624_25 * sd / 8f64.sqrt();
    assert!((s.ci95_lo - (5.0 - half)).abs() < 1e-8);
    assert!((s.ci95_hi - (5.0 + half)).abs() < 1e-8);
    assert!((half - 1.787_483).abs() < 1e-5, "half width {half}");
}

#[test]
fn summary_edge_cases() {
    let s = summarize(&mut vec![3.0]);
    assert_eq!((s.n, s.mean, s.p05, s.p95), (1, 3.0, 3.0, 3.0));
    assert!(s.std.is_nan() && s.ci95_lo.is_nan());
    assert_eq!(summarize(&mut vec![]).n, 0);
    assert_eq!(quantile_sorted(&[1.0, 2.0], 0.5), 1.5);
    assert!((student_t_975(1) - 12.706_204_7).abs() < 1e-6);
    assert!((student_t_975(60) - 2.000_297_8).abs() < 1e-6);
}

#[test]
fn turning_point_of_a_parabola_in_log_f() {
    // K(f) = 3e8 + 2e7 (ln f − ln 1234)²: minimum at 1234 Hz, between grid points.
    let f0: f64 = 1234.0;
    let freqs: Vec<f64> = (0..9)
        .map(|i| 100.0 * (100.0f64).powf(i as f64 / 8.0))
        .collect();
    let k: Vec<f64> = freqs
        .iter()
        .map(|f| 3e8 + 2e7 * (f.ln() - f0.ln()).powi(2))
        .collect();
    let tp = turning_point(&freqs, &k).expect("interior minimum");
    assert_eq!(tp.kind, Extremum::Min);
    assert!((tp.frequency - f0).abs() < 1e-6 * f0, "{}", tp.frequency);
    let sampled_min = k.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(tp.value, sampled_min, "the value is the extreme sample's");
    // A maximum when there is no interior minimum; none for a monotonic curve.
    let neg: Vec<f64> = k.iter().map(|v| -v).collect();
    assert_eq!(turning_point(&freqs, &neg).unwrap().kind, Extremum::Max);
    assert!(turning_point(&freqs, &freqs).is_none());
    // Unsorted input gives the same answer.
    let mut pairs: Vec<(f64, f64)> = freqs.iter().copied().zip(k.iter().copied()).collect();
    pairs.reverse();
    let (f2, k2): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
    assert!((turning_point(&f2, &k2).unwrap().frequency - f0).abs() < 1e-6 * f0);
    // A sharp dip (a resonance sampled coarsely): the vertex value stays bounded, not negative.
    let dip = [5e7, 6e7, 1e6, 3e7, 5e7];
    let fd = [100.0, 200.0, 400.0, 800.0, 1600.0];
    let tp = turning_point(&fd, &dip).unwrap();
    assert_eq!(tp.value, 1e6);
    assert!(
        tp.frequency > 200.0 && tp.frequency < 800.0,
        "{}",
        tp.frequency
    );
    let (x, y) = parabola_vertex([0.0, 1.0, 2.0], [1.0, 0.0, 1.0]).unwrap();
    assert_eq!((x, y), (1.0, 0.0));
}

/// A monte-carlo spec without `draws`.
const MC_PER_SAMPLE: &str = r#"
scenario = "harmonic"
[model]
error_sd = 1e-6
[sweep]
mode = "monte-carlo"
samples = 20
[sweep.axes]
load_amplitude = [8000.0, 16000.0]
clearance = { uniform = [1e-5, 3e-5] }
"#;

#[test]
fn monte_carlo_without_draws_reused_one_error_pattern_for_every_sample() {
    let p = plan(MC_PER_SAMPLE);
    // Ids stay (cell · samples + sample): one instance per sample.
    assert_eq!((p.total, p.draws), (2 * 20, 1));
    assert!(p.pattern_per_sample());
    for id in 0..p.total {
        let l = p.locate(id);
        assert_eq!(l.draw, l.sample, "instance {id}");
        assert_eq!(p.point_key(id), id);
    }
    // The same sample in another cell has the same pattern (common random numbers).
    let xi = |id: u64| {
        let inst = p.instance(id).unwrap();
        let (b, sd) = (inst.params.clearance, inst.params.error_sd);
        inst.clearances
            .values
            .iter()
            .map(|c| (c - b) / sd)
            .collect::<Vec<f64>>()
    };
    // Recovering ξ = (c − b)/S_d in f64: a few ulps of b/S_d ≈ 30.
    const XI_TOL: f64 = 1e-12 * 100.0;
    let (a, b) = (xi(3), xi(20 + 3));
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < XI_TOL));
    assert_ne!(xi(3), xi(4), "two samples, two patterns");
    assert!(p.notices().is_empty(), "{:?}", p.notices());
    // lhs likewise.
    let l = plan(&MC_PER_SAMPLE.replace("monte-carlo", "lhs"));
    assert_eq!(l.locate(7).draw, 7);
}

#[test]
fn explicit_draws_keep_their_meaning_and_one_pattern_gets_a_notice() {
    let three = plan(&MC_PER_SAMPLE.replace("samples = 20", "samples = 20\ndraws = 3"));
    assert!(!three.pattern_per_sample());
    assert_eq!(three.total, 2 * 20 * 3);
    let l = three.locate(3 * 5 + 2);
    assert_eq!((l.sample, l.draw), (5, 2));
    assert!(three.notices().is_empty());
    let one = plan(&MC_PER_SAMPLE.replace("samples = 20", "samples = 20\ndraws = 1"));
    assert!((0..one.total).all(|id| one.locate(id).draw == 0));
    assert_eq!(one.notices().len(), 1);
    assert!(
        one.notices()[0].contains("same machining-error pattern")
            && one.notices()[0].contains("leave `draws` out"),
        "{:?}",
        one.notices()
    );
    // Without machining errors there is nothing to notice.
    let none = plan(
        &MC_PER_SAMPLE
            .replace("error_sd = 1e-6", "error_sd = 0.0")
            .replace("samples = 20", "samples = 20\ndraws = 1"),
    );
    assert!(none.notices().is_empty());
}

#[test]
fn sobol_with_error_sd_names_the_error_pattern_choice() {
    let spec = |extra: &str| {
        format!(
            r#"
scenario = "harmonic"
[model]
error_sd = 1e-6
[sweep]
mode = "sobol"
samples = 8
{extra}
[sweep.axes]
clearance = {{ uniform = [1e-5, 3e-5] }}
load_amplitude = {{ uniform = [8000.0, 16000.0] }}
"#
        )
    };
    let silent = plan(&spec(""));
    assert_eq!(silent.notices().len(), 1, "{:?}", silent.notices());
    let n = &silent.notices()[0];
    assert!(
        n.contains("error_pattern = true") && n.contains("error_pattern = false"),
        "{n}"
    );
    // The default stays one fixed pattern: ids and factor count unchanged.
    let fixed = plan(&spec("error_pattern = false"));
    assert!(fixed.notices().is_empty());
    assert_eq!(silent.total, fixed.total);
    assert_eq!(silent.design.as_ref().unwrap().factors.len(), 2);
    assert!((0..silent.total).all(|id| silent.locate(id).draw == 0));
    // The pattern as a factor: one more factor, and the draws vary.
    let factor = plan(&spec("error_pattern = true"));
    assert!(factor.notices().is_empty());
    assert_eq!(factor.design.as_ref().unwrap().factors.len(), 3);
    assert!((0..factor.total).any(|id| factor.locate(id).draw != 0));
    // Morris too.
    let morris = plan(
        &spec("")
            .replace("mode = \"sobol\"", "mode = \"morris\"")
            .replace("samples = 8", "trajectories = 4"),
    );
    assert_eq!(morris.notices().len(), 1);
}

/// Three of GRID's cells, listed as points in another order.
const POINTS: &str = r#"
scenario = "harmonic"
[harmonic]
settle_cycles = 1
measure_cycles = 1
[sweep]
mode = "points"
draws = 2
[sweep.axes]
frequency = [10000.0, 100.0, 100.0]
clearance = [1e-5, 4e-5, 1e-5]
"#;

#[test]
fn points_are_the_grid_cells_of_their_values() {
    let g = plan(GRID);
    let p = plan(POINTS);
    assert_eq!(p.mode, Mode::Points);
    assert_eq!((p.cells, p.total), (3, 6));
    // GRID's cell of (clearance index, frequency index), as its ids count them.
    let grid_cell = |c: u64, f: u64| c * 3 + f;
    for (k, cell) in [grid_cell(0, 2), grid_cell(3, 0), grid_cell(0, 0)]
        .into_iter()
        .enumerate()
    {
        for d in 0..2 {
            let (pid, gid) = (k as u64 * 2 + d, cell * 2 + d);
            assert_eq!(p.locate(pid).cell, k as u64);
            assert_eq!(p.locate(pid).draw, d);
            let (pi, gi) = (p.instance(pid).unwrap(), g.instance(gid).unwrap());
            // Log-spaced grid values are computed, listed ones parsed: equal to rounding.
            let (pv, gv) = (p.values(pid), g.values(gid));
            assert_eq!(pv[0], gv[0]);
            assert!((pv[1] - gv[1]).abs() <= 1e-12 * gv[1], "{pv:?} vs {gv:?}");
            assert_eq!(
                format!("{:?}", pi.clearances),
                format!("{:?}", gi.clearances),
                "point {k} draw {d}: the grid cell's machining-error pattern"
            );
        }
    }
}

#[test]
fn points_refuse_unequal_lists_and_distributions() {
    let e = plan_err(
        "scenario = \"harmonic\"\n[sweep]\nmode = \"points\"\n[sweep.axes]\nclearance = [1e-5, 2e-5]\nfrequency = [100.0]\n",
    );
    assert!(
        e.contains("sweep.axes.frequency")
            && e.contains("1 values")
            && e.contains("clearance has 2"),
        "{e}"
    );
    let e = plan_err(
        "scenario = \"harmonic\"\n[sweep]\nmode = \"points\"\n[sweep.axes]\nerror_sd = { uniform = [0.0, 1e-6] }\n",
    );
    assert!(
        e.contains("sweep.axes.error_sd") && e.contains("points take lists"),
        "{e}"
    );
}
