//! The integrators on their own: the fixed-step RK4 is fourth order (on smooth test problems
//! and on the engaged mechanism), and the RKF45 reference meets analytic solutions, lands on
//! its stops, counts its steps and reports where its step underflowed.

use prsm::model::{rhs, Layout};
use prsm::scenario::{Initial, Scenario, StepChoice};
use prsm::solver::{Rk4, Rkf45, Rkf45Config, Stage, System};
use prsm::spec::Spec;
use prsm::PrsmError;
use std::path::Path;

/// Halving dt divides a fourth-order method's global error by 2⁴ = 16; the issue accepts
/// 12–20, which leaves room for the next term of the error expansion without admitting a
/// third-order (8) or fifth-order (32) method.
const ORDER4_RATIO: std::ops::RangeInclusive<f64> = 12.0..=20.0;

/// Integrates `f` (autonomous or not) with the crate's RK4 from `y0` over `steps` steps of `dt`.
fn rk4_run(y0: &[f64], dt: f64, steps: u64, f: impl Fn(f64, &[f64], &mut [f64])) -> Vec<f64> {
    let mut y = y0.to_vec();
    let mut rk = Rk4::<f64>::new(y.len());
    for k in 0..steps {
        rk.step(dt, &mut y, |stage, s, ds| {
            f((k as f64 + stage.fraction()) * dt, s, ds)
        });
    }
    y
}

#[test]
fn rk4_stage_fractions() {
    assert_eq!(Stage::Start.fraction(), 0.0);
    assert_eq!(Stage::Mid.fraction(), 0.5);
    assert_eq!(Stage::End.fraction(), 1.0);
    // One step of y' = t³ from 0 is exact (RK4 integrates cubics in t exactly): y(h) = h⁴/4.
    let y = rk4_run(&[0.0], 0.5, 1, |t, _, d| d[0] = t * t * t);
    assert!((y[0] - 0.5f64.powi(4) / 4.0).abs() < 1e-16, "{}", y[0]);
}

#[test]
fn rk4_is_fourth_order_on_smooth_problems() {
    // Harmonic oscillator over 10 s: exact (cos t, −sin t).
    let err = |steps: u64| {
        let y = rk4_run(&[1.0, 0.0], 10.0 / steps as f64, steps, |_, s, d| {
            d[0] = s[1];
            d[1] = -s[0];
        });
        ((y[0] - 10f64.cos()).powi(2) + (y[1] + 10f64.sin()).powi(2)).sqrt()
    };
    let ratio = err(100) / err(200);
    println!("oscillator: error ratio {ratio}");
    assert!(
        ORDER4_RATIO.contains(&ratio),
        "oscillator: error ratio {ratio}"
    );

    // Non-autonomous, nonlinear: y' = y cos t, y(0) = 1, exact exp(sin t); checks stage times.
    let err = |steps: u64| {
        let y = rk4_run(&[1.0], 5.0 / steps as f64, steps, |t, s, d| {
            d[0] = s[0] * t.cos()
        });
        (y[0] - 5f64.sin().exp()).abs()
    };
    let ratio = err(50) / err(100);
    println!("exp(sin t): error ratio {ratio}");
    assert!(
        ORDER4_RATIO.contains(&ratio),
        "y' = y cos t: error ratio {ratio}"
    );
}

/// The rigid check of `sweeps/rigid.toml` (b = 0, S_d = 0, 16 kN, ramp to 62.8 rad/s), shortened
/// to 20 ms and started from the static equilibrium under the load, so the flanks are loaded from
/// the first step: every one of the 5 × 20 × 2 flank pairs stays closed (z well away from the
/// kink of δ^{3/2} at δ = 0) and the right-hand side is smooth along the trajectory. The ramp's
/// two kinks in ω̈_in (t = 0 and t = 10 ms) sit on the step grid of every dt used.
fn engaged_prsm() -> prsm::simulate::Instance {
    let mut spec = Spec::from_file(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/sweeps/rigid.toml"
    )))
    .unwrap();
    spec.speed.duration = 0.02;
    spec.speed.initial = Initial::Equilibrium;
    assert_eq!(spec.speed.ramp_time, 0.01);
    spec.instance(0).unwrap()
}

/// Final physical state of the engaged mechanism after RK4 with `steps` steps over its duration.
fn prsm_final_state(inst: &prsm::simulate::Instance, steps: u64) -> Vec<f64> {
    let Scenario::Speed(s) = &inst.scenario else {
        unreachable!()
    };
    let mut inst = inst.clone();
    inst.step = StepChoice::Fixed(s.duration / steps as f64);
    let grid = inst.grid().unwrap();
    assert_eq!(grid.steps, steps);
    let plant = inst.plant::<f64>().unwrap();
    let mut y = inst.initial_state().unwrap();
    let mut rk = Rk4::<f64>::new(y.len());
    for k in 0..grid.steps {
        rk.step(grid.dt, &mut y, |stage, ys, dys| {
            let drive = inst.scenario.drive_at::<f64>(&grid, k, stage.fraction());
            rhs(&plant, &drive, ys, dys);
        });
    }
    y.truncate(plant.layout.physical());
    y
}

/// Scaled max-norm distance: each state over its natural scale (the reference path's absolute
/// tolerance divided by rtol: µm-scale deflections, their rates, bristle deflections).
fn scaled_distance(inst: &prsm::simulate::Instance, a: &[f64], b: &[f64]) -> (f64, usize) {
    let scale: Vec<f64> = inst.default_atol().iter().map(|t| t / inst.rtol).collect();
    a.iter()
        .zip(b)
        .zip(&scale)
        .enumerate()
        .map(|(i, ((x, y), s))| ((x - y).abs() / s, i))
        .fold((0.0, 0), |m, e| if e.0 > m.0 { e } else { m })
}

#[test]
fn rk4_is_fourth_order_on_the_engaged_prsm() {
    let inst = engaged_prsm();
    // dt = 3.33 µs (about the automatic step, 3.1 µs at 16 kN) and 1.67 µs; the reference at
    // dt/16 carries 16⁻⁴ of the coarse error, far below what the ratio test can see. (Measured
    // while writing this: 4th order holds from dt = 5 µs down to 1.25 µs, where rounding starts
    // to show at a scaled error of ~1e-13.)
    let coarse = prsm_final_state(&inst, 6_000);
    let fine = prsm_final_state(&inst, 12_000);
    let reference = prsm_final_state(&inst, 96_000);
    let (e1, i1) = scaled_distance(&inst, &coarse, &reference);
    let (e2, i2) = scaled_distance(&inst, &fine, &reference);
    let l = Layout::new(inst.derived.rollers);
    let ratio = e1 / e2;
    println!(
        "engaged PRSM: errors {e1:e} ({}) and {e2:e} ({}), ratio {ratio}",
        l.name(i1),
        l.name(i2)
    );
    // The flanks must indeed have stayed loaded (otherwise the test would not test smoothness).
    for i in 0..l.rollers {
        assert!(
            reference[l.z_sr(i)] < -5e-6 && reference[l.z_rn(i)] < -5e-6,
            "roller {i} unloaded"
        );
    }
    assert!(e1 > 0.0 && e2 > 0.0);
    assert!(
        ORDER4_RATIO.contains(&ratio),
        "engaged PRSM: error ratio {ratio} (errors {e1:e}, {e2:e})"
    );
}

// ---------------------------------------------------------------------------------------------
// RKF45
// ---------------------------------------------------------------------------------------------

/// rtol of the reference path.
const RTOL: f64 = 1e-8;
/// Global error allowed against an analytic solution: RKF45 controls the local error per step
/// at rtol, and with local extrapolation the accumulated global error stays of the order of rtol
/// over these O(1)-length problems; 10× leaves room for that accumulation.
const GLOBAL_RTOL: f64 = 10.0 * RTOL;

fn solver(dim: usize) -> Rkf45 {
    Rkf45::new(Rkf45Config::uniform(dim, RTOL, 1e-14))
}

#[test]
fn rkf45_meets_analytic_solutions_at_rtol_1e_8() {
    // Exponential decay over 10 s.
    let mut y = [1.0];
    let mut s = solver(1);
    s.integrate(
        &mut |_t: f64, y: &[f64], d: &mut [f64]| d[0] = -y[0],
        0.0,
        &mut y,
        &[10.0],
        |_, _, _| {},
    )
    .unwrap();
    let exact = (-10f64).exp();
    assert!(
        ((y[0] - exact) / exact).abs() < GLOBAL_RTOL,
        "decay: {} vs {exact}",
        y[0]
    );

    // Harmonic oscillator over 20 periods... checked at every stop.
    let stops: Vec<f64> = (1..=40).map(|k| k as f64 * std::f64::consts::PI).collect();
    let mut y = [1.0, 0.0];
    let mut s = solver(2);
    let mut worst: f64 = 0.0;
    s.integrate(
        &mut |_t: f64, y: &[f64], d: &mut [f64]| {
            d[0] = y[1];
            d[1] = -y[0];
        },
        0.0,
        &mut y,
        &stops,
        |t, y, stop| {
            if stop.is_some() {
                worst = worst
                    .max((y[0] - t.cos()).abs())
                    .max((y[1] + t.sin()).abs());
            }
        },
    )
    .unwrap();
    // Amplitude 1 and 40 half-periods: allow the error to grow linearly with the distance.
    assert!(
        worst < 40.0 * GLOBAL_RTOL,
        "oscillator: worst error {worst:e}"
    );

    // Non-autonomous: y' = y cos t, exact exp(sin t), over [0, 6].
    let mut y = [1.0];
    let mut s = solver(1);
    s.integrate(
        &mut |t: f64, y: &[f64], d: &mut [f64]| d[0] = y[0] * t.cos(),
        0.0,
        &mut y,
        &[6.0],
        |_, _, _| {},
    )
    .unwrap();
    let exact = 6f64.sin().exp();
    assert!(
        ((y[0] - exact) / exact).abs() < GLOBAL_RTOL,
        "exp(sin t): {} vs {exact}",
        y[0]
    );

    // Tightening rtol tightens the error (the controller is live, not a fixed tiny step).
    let run = |rtol: f64| {
        let mut y = [1.0];
        let mut s = Rkf45::new(Rkf45Config::uniform(1, rtol, 1e-16));
        s.integrate(
            &mut |t: f64, y: &[f64], d: &mut [f64]| d[0] = y[0] * t.cos(),
            0.0,
            &mut y,
            &[6.0],
            |_, _, _| {},
        )
        .unwrap();
        ((y[0] - exact).abs(), s.stats.accepted)
    };
    let (e6, n6) = run(1e-6);
    let (e10, n10) = run(1e-10);
    assert!(
        e10 < e6 && n10 > n6,
        "rtol 1e-6: {e6:e} in {n6} steps; 1e-10: {e10:e} in {n10} steps"
    );
}

#[test]
fn rkf45_lands_exactly_on_stops_and_never_steps_over_one() {
    // Stops that are not multiples of any natural step, including repeated decimal fractions.
    let stops = [
        0.1,
        0.30000000000000004,
        0.7,
        1.0 / 3.0 + 1.0,
        2.5,
        2.5 + 1e-9,
        9.99,
    ];
    let mut y = [1.0, 0.0];
    let mut s = solver(2);
    let mut seen: Vec<(f64, usize)> = Vec::new();
    let mut times: Vec<f64> = Vec::new();
    s.integrate(
        &mut |_t: f64, y: &[f64], d: &mut [f64]| {
            d[0] = y[1];
            d[1] = -y[0];
        },
        0.0,
        &mut y,
        &stops,
        |t, _, stop| {
            times.push(t);
            if let Some(i) = stop {
                seen.push((t, i));
            }
        },
    )
    .unwrap();
    assert_eq!(
        seen.len(),
        stops.len(),
        "every stop reported once: {seen:?}"
    );
    for (k, (t, i)) in seen.iter().enumerate() {
        assert_eq!(*i, k);
        assert_eq!(
            t.to_bits(),
            stops[k].to_bits(),
            "stop {k}: landed at {t:e}, not {:e}",
            stops[k]
        );
    }
    // Accepted step times rise and never pass the next stop.
    let mut next = 0;
    for w in times.windows(2) {
        assert!(w[1] > w[0], "time went backwards: {w:?}");
    }
    for &t in &times {
        while t > stops[next] {
            next += 1;
        }
        assert!(
            t <= stops[next],
            "stepped over stop {:e} to {t:e}",
            stops[next]
        );
    }
    assert!(
        times.len() > stops.len(),
        "expected steps between stops too"
    );
}

/// Counts right-hand-side calls independently of the solver's own statistics.
struct Counting<F> {
    f: F,
    calls: u64,
}

impl<F: FnMut(f64, &[f64], &mut [f64])> System for Counting<F> {
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.calls += 1;
        (self.f)(t, y, dy)
    }
}

#[test]
fn rkf45_counts_evaluations_accepted_and_rejected_steps() {
    // A sharp pulse forces rejections after the step has grown on the quiet start.
    let pulse = |t: f64| 1e3 * (-((t - 5.0) / 0.01).powi(2)).exp();
    let mut sys = Counting {
        f: |t: f64, y: &[f64], d: &mut [f64]| d[0] = -y[0] + pulse(t),
        calls: 0,
    };
    let mut y = [1.0];
    let mut s = solver(1);
    let mut accepted_seen = 0u64;
    s.integrate(&mut sys, 0.0, &mut y, &[3.0, 10.0], |_, _, _| {
        accepted_seen += 1
    })
    .unwrap();
    let st = s.stats;
    println!("stats {st:?}, rhs calls {}", sys.calls);
    assert_eq!(st.accepted, accepted_seen, "one callback per accepted step");
    assert!(
        st.rejected > 0,
        "the pulse must cause rejected steps: {st:?}"
    );
    // Six stages per attempted step, plus the evaluation that chooses the first step.
    assert_eq!(
        st.evaluations, sys.calls,
        "evaluations must count every rhs call"
    );
    assert_eq!(
        st.evaluations,
        6 * (st.accepted + st.rejected) + 1,
        "{st:?}"
    );
    // ∫ pulse = 1e3 · 0.01 √π; the solution after the pulse is e^{−t} + 17.72 e^{−(t−5)} roughly.
    assert!(y[0] > 0.0);

    // The statistics carry on across calls (a run split into segments).
    let before = s.stats;
    s.integrate(&mut sys, 10.0, &mut y, &[11.0], |_, _, _| {})
        .unwrap();
    assert!(
        s.stats.accepted > before.accepted
            && s.stats.evaluations == 6 * (s.stats.accepted + s.stats.rejected) + 1
    );
}

#[test]
fn rkf45_step_limit_is_an_error_with_t() {
    let mut cfg = Rkf45Config::uniform(1, RTOL, 1e-14);
    cfg.max_steps = 10;
    let mut s = Rkf45::new(cfg);
    let mut y = [1.0];
    let err = s
        .integrate(
            &mut |t: f64, _y: &[f64], d: &mut [f64]| d[0] = (50.0 * t).sin(),
            0.0,
            &mut y,
            &[100.0],
            |_, _, _| {},
        )
        .unwrap_err();
    match err {
        PrsmError::StepLimit { t, max_steps } => {
            assert_eq!(max_steps, 10);
            assert!(t > 0.0 && t < 100.0);
        }
        other => panic!("expected StepLimit, got {other:?}"),
    }
}

#[test]
fn rkf45_step_underflow_carries_the_time() {
    // y' = y², y(0) = 1 blows up at t = 1: the step must shrink to nothing just before it.
    let mut y = [1.0];
    let mut s = solver(1);
    let err = s
        .integrate(
            &mut |_t: f64, y: &[f64], d: &mut [f64]| d[0] = y[0] * y[0],
            0.0,
            &mut y,
            &[2.0],
            |_, _, _| {},
        )
        .unwrap_err();
    match &err {
        PrsmError::StepUnderflow { t, h } => {
            assert!(
                (t - 1.0).abs() < 1e-6,
                "underflow at t = {t}, the singularity is at 1"
            );
            assert!(*h > 0.0 && *h < 1e-12, "h = {h:e}");
            let msg = err.to_string();
            assert!(msg.contains("t = "), "{msg}");
        }
        other => panic!("expected StepUnderflow, got {other:?}"),
    }
}
