//! The steady state of harmonic runs (`prsm::observe::steady`, docs/model.md §9): automatic
//! settling against a closed form, the response classes of cases of the model, and the class
//! and settle length being the same on every bit-identical path.

use prsm::batch::{CpuEngine, Engine, Precision};
use prsm::model::{Clearances, Params};
use prsm::observe::steady::Response;
use prsm::observe::{Metrics, Observer, RunEnd, Sample, Status};
use prsm::scenario::{Grid, HarmonicCase, Scenario, StepChoice};
use prsm::simd::{Isa, SimdEngine};
use prsm::simulate::{run_reference, run_rk4, Instance};
use prsm::solver::{Rk4, Stage};
use std::f64::consts::PI;

/// Damping ratio of the light oscillator (the issue's): ~550 periods from rest to 0.1 %.
const ZETA: f64 = 0.002;
/// Its natural frequency, driven at resonance, Hz.
const F0: f64 = 100.0;
/// Steps per period: RK4's phase error per period (2π/400)^5/120 ≈ 8e-12 stays far below the
/// bars over the ~600 periods of the run.
const STEPS_PER_PERIOD: u64 = 400;
/// The bars for the automatic settling against the closed form.
const MAGNITUDE_TOL: f64 = 1e-3;
const PHASE_TOL_DEG: f64 = 0.1;
/// Ten fixed periods from rest are "visibly off": the amplitude has grown to
/// 1 − exp(−2πζ·10) ≈ 12 % of its steady value, so |K| reads ~8× too stiff.
const VISIBLY_OFF: f64 = 0.5;

/// Runs m ü + c u̇ + k u = F sin ωt at resonance from rest (x_N = −u, docs/model.md §8) through
/// the engine's observer and its steady-state controller, ending when the controller has its
/// window (or the grid's end).
fn sdof(case: HarmonicCase) -> Metrics {
    let w = 2.0 * PI * F0;
    let (m, k, c, f) = (1.0, w * w, 2.0 * ZETA * w, 1.0);
    let scenario = Scenario::Harmonic(HarmonicCase {
        load_amplitude: f,
        frequency: F0,
        ..case
    });
    let Scenario::Harmonic(h) = &scenario else {
        unreachable!()
    };
    let periods = prsm::observe::steady::SteadyConfig::of(h).max_periods();
    let n = STEPS_PER_PERIOD;
    let grid = Grid {
        dt: 1.0 / F0 / n as f64,
        steps: periods * n,
        window_start: 0,
        window_end: periods * n,
        period_steps: n,
        delta_star_sr: 1.0,
        delta_star_rn: 1.0,
    };
    let mut obs = Observer::new(&scenario, &[]);
    let mut y = vec![0.0, 0.0];
    let mut rk = Rk4::new(2);
    let sample = |y: &[f64]| Sample {
        x_n: -y[0],
        v_n: -y[1],
        ..Sample::default()
    };
    let mut steps = grid.steps;
    for step in 0..grid.steps {
        rk.step(grid.dt, &mut y, |stage, ys, dys| {
            let t = (step as f64 + stage.fraction()) * grid.dt;
            dys[0] = ys[1];
            dys[1] = (f * (w * t).sin() - c * ys[1] - k * ys[0]) / m;
            if stage == Stage::Start {
                let boundary = step > 0 && step.is_multiple_of(n);
                obs.observe(grid.time(step), &sample(ys), boundary, false);
            }
        });
        if obs.done() {
            steps = step + 1;
            break;
        }
    }
    if !obs.done() {
        obs.observe(grid.time(grid.steps), &sample(&y), true, false);
    }
    let end = RunEnd {
        window_integrals: [0.0; 3],
        residual: 0.0,
        status: Status::Ok,
        steps,
    };
    obs.finish(&scenario, &grid, 1.0, end)
}

#[test]
fn light_damping_at_resonance_settles_to_the_closed_form() {
    // K = k − mω² + icω = i c ω at resonance: |K| = 2ζ m ω², 90°.
    let w = 2.0 * PI * F0;
    let exact = 2.0 * ZETA * w * w;
    let fixed = sdof(HarmonicCase {
        settle_cycles: Some(10),
        ..HarmonicCase::default()
    });
    let hf = fixed.harmonic.expect("harmonic metrics");
    let off = (hf.dyn_stiffness_h1 - exact).abs() / exact;
    eprintln!(
        "10 fixed periods: |K| {:.6e} against {exact:.6e} ({off:.2e})",
        hf.dyn_stiffness_h1
    );
    assert!(
        off > VISIBLY_OFF,
        "10 periods from rest are off by {off:e} only"
    );

    let auto = sdof(HarmonicCase {
        settle_max: 2000,
        ..HarmonicCase::default()
    });
    let h = auto.harmonic.expect("harmonic metrics");
    let st = auto.steady.expect("a steady-state report");
    let em = (h.dyn_stiffness_h1 - exact).abs() / exact;
    let ep = (h.phase_h1 - 90.0).abs();
    eprintln!(
        "automatic: {} after {} periods, |K| {:.6e} ({em:.2e}), phase {:.4}° ({ep:.2e}°)",
        st.response.name(),
        st.settled,
        h.dyn_stiffness_h1,
        h.phase_h1
    );
    assert_eq!(st.response, Response::Period(1));
    assert!(em <= MAGNITUDE_TOL, "|K| off by {em:e}");
    assert!(ep <= PHASE_TOL_DEG, "phase off by {ep}°");
    // The report says how close it is, and that is no further than it is.
    let said = st
        .errors
        .iter()
        .find(|e| e.0 == "dyn_stiffness_h1")
        .unwrap()
        .1;
    assert!(
        said <= st.tol && em <= said,
        "window error {said:e}, actual {em:e}"
    );
    // Settling stopped near the theory's 550 periods, not at the first small difference.
    let theory = (1.0 / MAGNITUDE_TOL).ln() / (2.0 * PI * ZETA);
    assert!(
        (st.settled as f64) > 0.8 * theory && (st.settled as f64) < 1.5 * theory,
        "settled after {} periods, theory {theory:.0}",
        st.settled
    );
}

/// The grid point: 16 kN, S_d = 0.44 µm, seed 13, draw 0, clearance in m.
fn model_case(clearance: f64, frequency: f64) -> Instance {
    let params = Params {
        clearance,
        error_sd: 0.44e-6,
        ..Params::default()
    };
    let c = Clearances::drawn(&params, 13, 0);
    let h = HarmonicCase {
        frequency,
        ..HarmonicCase::default()
    };
    Instance::new(params, c, Scenario::Harmonic(h), StepChoice::AUTO, 1e-8).expect("valid")
}

#[test]
fn a_period_two_and_a_period_three_case_of_the_model_are_classified() {
    for (f, k) in [(2706.0, 2), (924.0, 3)] {
        let out = run_rk4::<f64>(&model_case(1e-5, f)).unwrap();
        let st = out.metrics.steady.expect("report");
        eprintln!(
            "{f} Hz: {} after {}, window {}",
            st.response.name(),
            st.settled,
            st.measured
        );
        assert_eq!(st.response, Response::Period(k), "{f} Hz");
        // Measured over whole orbits.
        assert_eq!(st.measured % k, 0);
        for (m, e) in &st.errors {
            assert!(*e <= st.tol.to_degrees(), "{f} Hz: {m} window error {e}");
        }
    }
}

#[test]
fn a_non_periodic_case_gets_a_window_error() {
    let out = run_rk4::<f64>(&model_case(1e-5, 1077.0)).unwrap();
    let st = out.metrics.steady.expect("report");
    eprintln!(
        "{} after {}, window {}: {:?}",
        st.response.name(),
        st.settled,
        st.measured,
        st.errors
    );
    assert_eq!(st.response, Response::NonPeriodic);
    // Measured in blocks, at least MIN_BLOCKS of them.
    let h = HarmonicCase::default();
    assert!(st.measured >= prsm::observe::steady::MIN_BLOCKS * h.measure_cycles);
    // Every metric has an error bar, and the extrema's spread is not zero.
    assert!(st.errors.iter().all(|e| e.1.is_finite() && e.1 >= 0.0));
    let dmax = st.errors.iter().find(|e| e.0 == "delta_max").unwrap().1;
    assert!(dmax > 0.0);
}

#[test]
fn class_and_settle_length_agree_between_cpu_cpu_simd_and_thread_counts() {
    let batch: Vec<Instance> = [(1e-5, 924.0), (1e-5, 1077.0), (2e-5, 2706.0), (3e-5, 500.0)]
        .iter()
        .map(|&(b, f)| model_case(b, f))
        .collect();
    let key = |o: &prsm::simulate::Outcome| {
        let s = o.metrics.steady.as_ref().expect("report");
        (s.response, s.settled, s.measured, o.metrics.steps)
    };
    let cpu = CpuEngine {
        precision: Precision::F64,
    };
    let simd = SimdEngine {
        precision: Precision::F64,
        isa: Isa::detect(),
    };
    let run = |e: &dyn Engine, threads: usize| -> Vec<_> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| e.run_batch(&batch, &|_| {}).unwrap())
            .iter()
            .map(key)
            .collect()
    };
    let a = run(&cpu, 1);
    let b = run(&cpu, 2);
    let c = run(&simd, 2);
    assert_eq!(a, b, "1 against 2 threads");
    assert_eq!(a, c, "cpu against cpu-simd");
    // The reference classifies the periodic cases alike (a chaotic one may differ).
    let r = run_reference(&batch[0]).unwrap();
    assert_eq!(key(&r).0, a[0].0);
}

use crate::common;

/// The shared 18-instance sweep, settling itself, with Poincaré samples.
fn auto_spec() -> String {
    common::sweep::SPEC
        .replace("settle_cycles = 2\n", "")
        .replace("probe_samples = 3\n", "probe_samples = 3\npoincare = 8\n")
}

/// The (instance, response, settled, measured, poincare) columns of a run's instances.csv.
fn classes(path: &std::path::Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    let cols: Vec<usize> = ["instance", "response", "settled", "measured", "poincare"]
        .iter()
        .map(|c| h.iter().position(|x| x == *c).expect(c))
        .collect();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            cols.iter().map(|&c| rec[c].to_string()).collect()
        })
        .collect()
}

#[test]
fn class_and_settle_length_are_identical_across_threads_shards_and_cpu_simd() {
    use common::sweep::{ok, prsm, read, run_cpu, setup};
    let (dir, _) = setup(&auto_spec());
    let d = dir.path();
    ok(&run_cpu(d, "a", &["--threads", "1", "--batch-size", "5"]));
    ok(&run_cpu(d, "b", &["--threads", "2", "--batch-size", "7"]));
    for k in 0..3 {
        ok(&run_cpu(
            d,
            &format!("s{k}"),
            &["--shard", &format!("{k}/3")],
        ));
    }
    ok(&prsm(
        d,
        &["merge", "s0", "s1", "s2", "--out", "m", "--quiet"],
    ));
    ok(&prsm(
        d,
        &[
            "run",
            "spec.toml",
            "--backend",
            "cpu-simd",
            "--quiet",
            "--out",
            "v",
        ],
    ));
    let a = classes(&d.join("a/instances.csv"));
    assert_eq!(a.len(), 18);
    // Every instance was classified and measured, and kept its samples.
    assert!(a
        .iter()
        .all(|r| !r[1].is_empty() && r[3] != "0" && !r[4].is_empty()));
    for other in ["b", "m"] {
        assert_eq!(
            a,
            classes(&d.join(other).join("instances.csv")),
            "a against {other}"
        );
    }
    // cpu-simd agrees with cpu to rounding, not bit for bit: the same class, settle length and
    // window, and as many Poincaré samples (whose values a non-periodic orbit spreads apart).
    let head = |rows: Vec<Vec<String>>| -> Vec<(Vec<String>, usize)> {
        rows.into_iter()
            .map(|r| (r[..4].to_vec(), r[4].split_whitespace().count()))
            .collect()
    };
    assert_eq!(
        head(a.clone()),
        head(classes(&d.join("v/instances.csv"))),
        "a against cpu-simd"
    );
    // The per-cell table of classes.
    let r = String::from_utf8(read(d.join("a/responses.csv"))).unwrap();
    assert!(
        r.lines().next().unwrap().contains(",n,period_1,period_2,"),
        "{r}"
    );
    assert_eq!(r.lines().count(), 1 + 6);
    // The bifurcation diagram draws the samples.
    ok(&prsm(
        d,
        &["plot", "a", "--bifurcation", "--x", "frequency"],
    ));
    assert!(d.join("a/bifurcation.svg").exists());
}

#[test]
fn the_step_check_compares_one_window_and_is_conservative_on_extrema() {
    use prsm::accuracy::compare::{relative_difference, Difference, PEAK_SAFETY};
    use prsm::scenario::ScenarioKind;
    // A run that settled itself, pinned: the same periods at any step.
    let inst = model_case(1e-5, 924.0);
    assert!(inst.settles_itself());
    let first = run_rk4::<f64>(&inst).unwrap();
    let st = first.metrics.steady.clone().unwrap();
    let pinned = inst.clone().pinned(&first.metrics);
    assert!(!pinned.settles_itself());
    let again = run_rk4::<f64>(&pinned).unwrap();
    let st2 = again.metrics.steady.unwrap();
    assert_eq!((st2.settled, st2.measured), (st.settled, st.measured));
    // The same window at the same step: the same metrics.
    assert_eq!(again.metrics.harmonic, first.metrics.harmonic);
    // Window extrema carry the safety factor, window means do not.
    let mut b = first.metrics.clone();
    let h = b.harmonic.as_mut().unwrap();
    h.delta_max *= 1.001;
    h.dyn_stiffness_h1 *= 1.001;
    let d = Difference::between(ScenarioKind::Harmonic, &first.metrics, &b);
    let (dm, kh) = (d.estimate("delta_max"), d.estimate("dyn_stiffness_h1"));
    let raw = relative_difference(
        "delta_max",
        first.metrics.value("delta_max"),
        b.value("delta_max"),
    );
    assert!((dm - PEAK_SAFETY * raw).abs() < 1e-15, "{dm} against {raw}");
    assert!((kh - raw).abs() < 1e-9, "{kh}");
}

/// A GPU adapter, or `None` (with a notice) to skip, unless `PRSM_REQUIRE_GPU=1`.
fn gpu_context() -> Option<std::sync::Arc<prsm::gpu::GpuContext>> {
    match prsm::gpu::GpuContext::new(None) {
        Ok(c) => Some(std::sync::Arc::new(c)),
        Err(e) => {
            if std::env::var("PRSM_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("PRSM_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("skipping GPU test: {e}");
            None
        }
    }
}

#[test]
fn gpu_windows_do_not_depend_on_submissions_chunks_or_batches() {
    use prsm::gpu::{GpuConfig, GpuEngine};
    let Some(ctx) = gpu_context() else { return };
    // Settling from 5 to ~90 periods: the host stops instances at different submissions.
    let batch: Vec<Instance> = [(1e-5, 924.0), (1e-5, 2706.0), (3e-5, 500.0), (2e-5, 1077.0)]
        .iter()
        .map(|&(b, f)| model_case(b, f))
        .collect();
    // Everything but the energy residual, which the GPU takes at the state it stopped in.
    let run = |cfg: GpuConfig| {
        GpuEngine::with_context(ctx.clone(), cfg)
            .run_batch(&batch, &|_| {})
            .unwrap()
            .into_iter()
            .map(|o| prsm::observe::Metrics {
                energy_residual: 0.0,
                steady: o
                    .metrics
                    .steady
                    .map(|s| prsm::observe::steady::SteadyReport { residual: 0.0, ..s }),
                ..o.metrics
            })
            .collect::<Vec<_>>()
    };
    let a = run(GpuConfig::default());
    let b = run(GpuConfig {
        chunk_steps: 97,
        dispatches_per_submit: 1,
        max_batch: Some(3),
        ..GpuConfig::default()
    });
    assert_eq!(a, b);
    assert!(a
        .iter()
        .all(|m| m.steady.as_ref().is_some_and(|s| s.measured > 0)));
}
