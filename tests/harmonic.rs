//! First-harmonic metrics (docs/model.md §9): `x_amp_h1`, `dyn_stiffness_h1` and `phase_h1`.
//!
//! A linear single-degree-of-freedom oscillator, whose complex dynamic stiffness is known in
//! closed form, is integrated with the project's fixed-step RK4 and its adaptive RKF45, and its
//! step points are fed through the engine's own `Observer`; then the three CPU paths of the prsm
//! model agree with one another, and at a quasi-static frequency the first harmonic reads as a
//! spring with a small damping lag.

use prsm::model::{Clearances, Params};
use prsm::observe::{FirstHarmonic, HarmonicMetrics, Observer, RunEnd, Sample, Status};
use prsm::scenario::{Grid, HarmonicCase, Scenario, StepChoice};
use prsm::simulate::{run_reference, run_rk4, Instance, Outcome};
use prsm::solver::{Rk4, Rkf45, Rkf45Config, Stage};
use std::f64::consts::PI;

/// |K| against |k − mω² + icω| (the bar). RK4 at 2000 steps per period has a truncation
/// error near 1e-10 per period, and the trapezoid rule over whole periods of a smooth periodic
/// integrand is exact to rounding, so the bar holds with orders of magnitude to spare.
const SDOF_MAGNITUDE_TOL: f64 = 1e-4;
/// arg K against atan2(cω, k − mω²), rad (the bar, for the same reasons).
const SDOF_PHASE_TOL: f64 = 1e-4;
/// The adaptive path's trapezoid on non-uniform points is second order only: with panels of at
/// most 1/400 period its error is below (2π/400)²/12 ≈ 2e-5, relative, and in radians.
const SDOF_ADAPTIVE_TOL: f64 = 1e-4;
/// Steps per load period of the fixed-step SDOF runs.
const SDOF_STEPS_PER_PERIOD: u64 = 2000;
/// Largest adaptive step of the SDOF reference run, in periods.
const SDOF_ADAPTIVE_MAX_STEP: f64 = 1.0 / 400.0;

/// A linear oscillator m ü + c u̇ + k u = F_0 sin ωt, with u = −x_N (the load pushes the nut
/// towards −x, docs/model.md §8). Natural frequency √(k/m)/2π ≈ 159 Hz, damping ratio 0.05.
#[derive(Debug, Clone, Copy)]
struct Sdof {
    /// m, kg.
    mass: f64,
    /// c, N·s/m.
    damping: f64,
    /// k, N/m.
    stiffness: f64,
    /// F_0, N.
    load: f64,
}

const SDOF: Sdof = Sdof {
    mass: 1.0,
    damping: 100.0,
    stiffness: 1.0e6,
    load: 1000.0,
};

/// Below, near and above the resonance (≈ 159 Hz), Hz.
const SDOF_FREQUENCIES: [f64; 3] = [60.0, 155.0, 400.0];

/// A complex number as (re, im).
#[derive(Debug, Clone, Copy)]
struct Complex {
    re: f64,
    im: f64,
}

impl Sdof {
    /// K = k − mω² + icω.
    fn dynamic_stiffness(&self, omega: f64) -> Complex {
        Complex {
            re: self.stiffness - self.mass * omega * omega,
            im: self.damping * omega,
        }
    }

    /// (u, u̇) of the steady state at t = 0: u = Im(F_0/K e^{iωt}).
    fn steady_start(&self, omega: f64) -> [f64; 2] {
        let k = self.dynamic_stiffness(omega);
        let n = k.re * k.re + k.im * k.im;
        // F_0 / K = F_0 conj(K) / |K|².
        let (re, im) = (self.load * k.re / n, -self.load * k.im / n);
        [im, omega * re]
    }

    fn rhs(&self, omega: f64, t: f64, y: &[f64], dy: &mut [f64]) {
        let f = self.load * (omega * t).sin();
        dy[0] = y[1];
        dy[1] = (f - self.damping * y[1] - self.stiffness * y[0]) / self.mass;
    }
}

/// The scenario and step grid of an SDOF run at `frequency`: one settling period, four measured.
fn sdof_case(frequency: f64) -> (Scenario, Grid) {
    let h = HarmonicCase {
        load_amplitude: SDOF.load,
        frequency,
        settle_cycles: Some(1),
        measure_cycles: 4,
        ..HarmonicCase::default()
    };
    let m = SDOF_STEPS_PER_PERIOD;
    let steps = 5 * m;
    let grid = Grid {
        dt: 1.0 / frequency / m as f64,
        steps,
        window_start: 0,
        window_end: steps,
        period_steps: m,
        // Unused: the step check is not part of Observer::finish.
        delta_star_sr: 1.0,
        delta_star_rn: 1.0,
    };
    (Scenario::Harmonic(h), grid)
}

fn sample(u: f64) -> Sample {
    Sample {
        x_n: -u,
        ..Sample::default()
    }
}

/// The harmonic metrics the engine's observer reports for the observed points.
fn finish(obs: &Observer, scenario: &Scenario, grid: &Grid, steps: u64) -> HarmonicMetrics {
    let end = RunEnd {
        window_integrals: [0.0; 3],
        residual: 0.0,
        status: Status::Ok,
        steps,
    };
    obs.finish(scenario, grid, 1.0, end)
        .harmonic
        .expect("harmonic metrics")
}

/// Fixed-step RK4 as `run_rk4` drives it: stage 1 reports the step point, times from the integer
/// step index, the last point observed after the last step.
fn sdof_rk4(frequency: f64) -> HarmonicMetrics {
    let (scenario, grid) = sdof_case(frequency);
    let omega = 2.0 * PI * frequency;
    let mut obs = Observer::new(&scenario, &[]);
    let mut y = SDOF.steady_start(omega).to_vec();
    let mut rk = Rk4::new(2);
    // The point that ends a load period (the steady-state controller's records).
    let boundary = |k: u64| k > 0 && k.is_multiple_of(grid.period_steps);
    for k in 0..grid.steps {
        rk.step(grid.dt, &mut y, |stage, ys, dys| {
            let t = (k as f64 + stage.fraction()) * grid.dt;
            SDOF.rhs(omega, t, ys, dys);
            if stage == Stage::Start {
                obs.observe(grid.time(k), &sample(ys[0]), boundary(k), false);
            }
        });
    }
    let k = grid.steps;
    obs.observe(grid.time(k), &sample(y[0]), boundary(k), false);
    finish(&obs, &scenario, &grid, grid.steps)
}

/// The adaptive RKF45 as `run_reference` drives it: observed at t = 0, after every accepted
/// step and at the stops, which land exactly on the period boundaries.
fn sdof_adaptive(frequency: f64) -> HarmonicMetrics {
    let (scenario, grid) = sdof_case(frequency);
    let omega = 2.0 * PI * frequency;
    let m = grid.period_steps;
    let stops: Vec<f64> = (1..=grid.steps / m).map(|j| grid.time(j * m)).collect();
    let mut obs = Observer::new(&scenario, &[]);
    let mut y = SDOF.steady_start(omega).to_vec();
    let mut cfg = Rkf45Config::uniform(2, 1e-10, 1e-16);
    cfg.h_max = SDOF_ADAPTIVE_MAX_STEP / frequency;
    let mut solver = Rkf45::new(cfg);
    obs.observe(0.0, &sample(y[0]), false, false);
    let mut sys = |t: f64, y: &[f64], dy: &mut [f64]| SDOF.rhs(omega, t, y, dy);
    solver
        .integrate(&mut sys, 0.0, &mut y, &stops, |t, y, stop| {
            obs.observe(t, &sample(y[0]), stop.is_some(), false);
        })
        .expect("the oscillator integrates");
    finish(&obs, &scenario, &grid, solver.stats.accepted)
}

/// (|K| relative error, arg K error in rad) of `h` against the closed form at `frequency`.
fn sdof_errors(path: &str, h: &HarmonicMetrics, frequency: f64) -> (f64, f64) {
    let k = SDOF.dynamic_stiffness(2.0 * PI * frequency);
    let magnitude = k.re.hypot(k.im);
    let phase = k.im.atan2(k.re);
    let em = (h.dyn_stiffness_h1 - magnitude).abs() / magnitude;
    let ep = (h.phase_h1.to_radians() - phase).abs();
    eprintln!(
        "{path:<8} f {frequency:>5} Hz: |K| {:.9e} (closed form {magnitude:.9e}, rel {em:.1e}), \
         arg K {:.7} deg (closed form {:.7}, {ep:.1e} rad)",
        h.dyn_stiffness_h1,
        h.phase_h1,
        phase.to_degrees()
    );
    // |X1| is F_0 / |K| by definition.
    let ea = (h.x_amp_h1 * h.dyn_stiffness_h1 / SDOF.load - 1.0).abs();
    assert!(ea < 1e-12, "x_amp_h1 · dyn_stiffness_h1 = F_0 (rel {ea:e})");
    (em, ep)
}

#[test]
fn sdof_rk4_matches_the_closed_form_below_near_and_above_resonance() {
    for f in SDOF_FREQUENCIES {
        let (em, ep) = sdof_errors("rk4", &sdof_rk4(f), f);
        assert!(
            em <= SDOF_MAGNITUDE_TOL,
            "{f} Hz: |K| off by {em:e} > {SDOF_MAGNITUDE_TOL:e}"
        );
        assert!(
            ep <= SDOF_PHASE_TOL,
            "{f} Hz: arg K off by {ep:e} rad > {SDOF_PHASE_TOL:e}"
        );
    }
}

#[test]
fn sdof_adaptive_matches_the_closed_form_on_non_uniform_points() {
    for f in SDOF_FREQUENCIES {
        let (em, ep) = sdof_errors("adaptive", &sdof_adaptive(f), f);
        assert!(
            em <= SDOF_ADAPTIVE_TOL && ep <= SDOF_ADAPTIVE_TOL,
            "{f} Hz: |K| off by {em:e}, arg K by {ep:e} rad (> {SDOF_ADAPTIVE_TOL:e})"
        );
    }
}

#[test]
fn first_harmonic_phase_is_the_lag_behind_the_load_whatever_the_sign_of_f0() {
    let tw = 1.0;
    // A spring: x_N = −(F_0/k) sin ωt, so C = 0 and S = −(F_0/k) T_w/2, whatever the sign of F_0.
    for f0 in [2.0, -2.0] {
        let k = 4.0;
        let h = FirstHarmonic {
            cos_integral: 0.0,
            sin_integral: -(f0 / k) * tw / 2.0,
            window: tw,
            load_amplitude: f0,
        };
        assert_eq!(h.phase_degrees(), 0.0, "F_0 = {f0}");
        assert!((h.stiffness() - k).abs() < 1e-15 && (h.amplitude() - 0.5).abs() < 1e-15);
        // A quarter period late: u = U sin(ωt − 90°), x_N = U cos ωt (U = F_0/k).
        let h = FirstHarmonic {
            cos_integral: (f0 / k) * tw / 2.0,
            sin_integral: 0.0,
            ..h
        };
        assert!((h.phase_degrees() - 90.0).abs() < 1e-12, "F_0 = {f0}");
    }
    // A mass line (K = −mω²): 180°, never −180°, also from a negative zero.
    let h = FirstHarmonic {
        cos_integral: -0.0,
        sin_integral: 1.0,
        window: tw,
        load_amplitude: 1.0,
    };
    assert_eq!(h.phase_degrees(), 180.0);
}

/// cpu-f32 against cpu (f64) at the same step: f32 rounding over ~10^4 steps of a damped run.
const F32_TOL: f64 = 1e-3;
/// The fixed step against the adaptive reference well below resonance: truncation error.
const REFERENCE_TOL: f64 = 1e-2;
/// phase_h1 differences, degrees: a few degrees of lag measured to better than 1 % of the lag.
const PHASE_TOL_DEG: f64 = 0.02;
/// At a quasi-static frequency, the first harmonic and the peak-to-peak amplitude of the same
/// response differ by its clearance nonlinearity only (a flattened sine): a few %.
const QUASI_STATIC_TOL: f64 = 0.05;
/// The damping lag at 100 Hz, far below the first axial mode (~2 kHz): small and positive, deg.
const QUASI_STATIC_MAX_LAG_DEG: f64 = 10.0;

fn harmonic_instance(frequency: f64) -> Instance {
    let params = Params::default();
    let c = Clearances::drawn(&params, 7, 0);
    let h = HarmonicCase {
        frequency,
        settle_cycles: Some(2),
        measure_cycles: 2,
        ..Default::default()
    };
    Instance::new(params, c, Scenario::Harmonic(h), StepChoice::AUTO, 1e-8).expect("valid")
}

fn h1(o: &Outcome) -> HarmonicMetrics {
    assert_eq!(o.metrics.status, Status::Ok, "{:?}", o.metrics);
    o.metrics.harmonic.expect("harmonic metrics")
}

fn agree(what: &str, got: &HarmonicMetrics, want: &HarmonicMetrics, tol: f64) {
    for (name, g, w) in [
        ("x_amp_h1", got.x_amp_h1, want.x_amp_h1),
        (
            "dyn_stiffness_h1",
            got.dyn_stiffness_h1,
            want.dyn_stiffness_h1,
        ),
    ] {
        let r = (g - w).abs() / w.abs();
        eprintln!("{what:<22} {name:<17} {g:.7e} vs {w:.7e} (rel {r:.1e})");
        assert!(r <= tol, "{what}: {name} {g:e} vs {w:e}: {r:e} > {tol:e}");
    }
    let d = (got.phase_h1 - want.phase_h1).abs();
    eprintln!(
        "{what:<22} phase_h1          {:.5} vs {:.5} deg",
        got.phase_h1, want.phase_h1
    );
    assert!(
        d <= PHASE_TOL_DEG,
        "{what}: phase_h1 {} vs {} deg",
        got.phase_h1,
        want.phase_h1
    );
}

#[test]
fn cpu_paths_agree_and_100_hz_reads_as_a_damped_spring() {
    let inst = harmonic_instance(100.0);
    let c64 = h1(&run_rk4::<f64>(&inst).unwrap());
    let c32 = h1(&run_rk4::<f32>(&inst).unwrap());
    let reference = h1(&run_reference(&inst).unwrap());
    agree("cpu-f32 vs cpu", &c32, &c64, F32_TOL);
    agree("cpu vs reference", &c64, &reference, REFERENCE_TOL);
    agree("cpu-f32 vs reference", &c32, &reference, REFERENCE_TOL);
    for (what, h) in [("cpu", c64), ("reference", reference)] {
        eprintln!(
            "{what}: K_d h1 {:.4e} peak {:.4e} N/m, lag {:.3} deg",
            h.dyn_stiffness_h1, h.dyn_stiffness, h.phase_h1
        );
        assert!(
            h.phase_h1 > 0.0 && h.phase_h1 < QUASI_STATIC_MAX_LAG_DEG,
            "{what}: phase_h1 {} deg at 100 Hz",
            h.phase_h1
        );
        let r = (h.dyn_stiffness_h1 - h.dyn_stiffness).abs() / h.dyn_stiffness;
        assert!(
            r <= QUASI_STATIC_TOL,
            "{what}: dyn_stiffness_h1 {:e} vs dyn_stiffness {:e} ({r:e})",
            h.dyn_stiffness_h1,
            h.dyn_stiffness
        );
    }
}
