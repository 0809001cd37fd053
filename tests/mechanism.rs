//! The whole mechanism through `prsm::simulate`: the energy balance on both CPU paths, the
//! quasi-static compliance, the rigid check, the settled LuGre friction, and agreement between
//! the reference RKF45 and the CPU RK4.

use prsm::model::friction::stribeck;
use prsm::model::Params;
use prsm::observe::{Metrics, Status};
use prsm::scenario::{HarmonicCase, Profile, Scenario, SpeedCase, StepChoice};
use prsm::simulate::{run_reference, run_rk4, Instance, Outcome};
use prsm::spec::Spec;
use std::path::Path;
use std::sync::OnceLock;

use crate::common::static_compliance;

fn spec(name: &str) -> Spec {
    Spec::from_file(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("sweeps")
            .join(name),
    )
    .unwrap()
}

/// The rigid check (`sweeps/rigid.toml`: b = 0, S_d = 0, 16 kN, ramp to 62.8 rad/s, 0.2 s).
fn rigid() -> Instance {
    spec("rigid.toml").instance(0).unwrap()
}

/// A harmonic case with clearance and machining errors (`sweeps/harmonic.toml`: b = 0.02 mm,
/// S_d = 0.44 µm, 16 kN at 200 Hz, 10 + 4 cycles).
fn harmonic() -> Instance {
    spec("harmonic.toml").instance(0).unwrap()
}

/// The settled-LuGre speed case of the issue: F_a = 1600 N, a step to `omega`, b = 0.02 mm,
/// S_d = 0, 0.6 s.
fn lugre_case(omega: f64) -> Instance {
    let p = Params {
        clearance: 0.02e-3,
        error_sd: 0.0,
        ..Params::default()
    };
    let c = prsm::model::Clearances::drawn(&p, 1, 0);
    let s = SpeedCase {
        omega,
        profile: Profile::Step,
        load: 1600.0,
        duration: 0.6,
        ..SpeedCase::default()
    };
    Instance::new(p, c, Scenario::Speed(s), StepChoice::AUTO, 1e-8).unwrap()
}

fn with_step(inst: &Instance, dt: f64) -> Instance {
    let mut i = inst.clone();
    i.step = StepChoice::Fixed(dt);
    i
}

/// Each run once per test binary, shared by the tests that look at it.
macro_rules! cached {
    ($name:ident, $e:expr) => {
        fn $name() -> &'static Outcome {
            static CELL: OnceLock<Outcome> = OnceLock::new();
            CELL.get_or_init(|| $e)
        }
    };
}
cached!(rigid_rk4, run_rk4::<f64>(&rigid()).unwrap());
cached!(rigid_ref, run_reference(&rigid()).unwrap());
cached!(harmonic_rk4, run_rk4::<f64>(&harmonic()).unwrap());
cached!(harmonic_ref, run_reference(&harmonic()).unwrap());
cached!(lugre_rk4, run_rk4::<f64>(&lugre_case(62.8)).unwrap());
cached!(lugre_ref, run_reference(&lugre_case(62.8)).unwrap());

fn print(label: &str, m: &Metrics) {
    let vals: Vec<String> = m
        .values()
        .iter()
        .map(|(k, v)| format!("{k}={v:.7e}"))
        .collect();
    println!("{label}: status {} {}", m.status.name(), vals.join(" "));
}

// ---------------------------------------------------------------------------------------------
// Energy balance (docs/model.md §7)
// ---------------------------------------------------------------------------------------------

/// The bound on the reference path: at rtol 1e-8 the integration error in E − W is of
/// order rtol relative to the energy throughput A; 1e-6 leaves two orders for accumulation.
const REFERENCE_RESIDUAL: f64 = 1e-6;
/// The bound on the CPU RK4 at the automatic step.
const RK4_RESIDUAL: f64 = 1e-3;
/// Halving dt must shrink the RK4 residual at least this much (fourth order gives 16), from the
/// step factor c = 1, where the smooth part of the error dominates.
const RESIDUAL_HALVING: f64 = 16.0;
/// From the default factor c = 0.5 the residual is so small that the flank contact onsets (the
/// δ^{3/2} law has a discontinuous second derivative at δ = 0) set it: RK4 keeps at least second
/// order there (measured: 8.8).
const RESIDUAL_HALVING_AT_DEFAULT: f64 = 4.0;

#[test]
fn reference_energy_residual_below_1e_6() {
    for (label, out) in [("rigid", rigid_ref()), ("harmonic", harmonic_ref())] {
        let m = &out.metrics;
        print(&format!("reference {label}"), m);
        assert_eq!(m.status, Status::Ok, "{label}");
        assert!(
            m.energy_residual < REFERENCE_RESIDUAL,
            "{label}: residual {:e}",
            m.energy_residual
        );
        assert!(
            m.steps > 0 && m.evaluations >= 6 * m.steps,
            "{label}: {m:?}"
        );
    }
}

fn rk4_residual_convergence(label: &str, inst: &Instance, auto: &Outcome, halving: f64) {
    assert_eq!(
        auto.metrics.status,
        Status::Ok,
        "{label}: {:?}",
        auto.metrics
    );
    // Both steps over one time span: a harmonic run that settles itself is pinned to the
    // periods its run at dt settled and measured (a speed run is unchanged).
    let inst = &inst.clone().pinned(&auto.metrics);
    let fixed = run_rk4::<f64>(inst).unwrap();
    let m = &fixed.metrics;
    assert!(
        m.energy_residual < RK4_RESIDUAL,
        "{label}: residual {:e} at auto dt",
        m.energy_residual
    );
    let half = run_rk4::<f64>(&with_step(inst, m.dt / 2.0))
        .unwrap()
        .metrics;
    assert_eq!(
        half.steps,
        2 * m.steps,
        "{label}: dt/2 must give twice the steps on the same grid"
    );
    let ratio = m.energy_residual / half.energy_residual;
    println!(
        "{label}: RK4 residual {:e} at dt {:e}, {:e} at dt/2: ratio {ratio:.2}",
        m.energy_residual, m.dt, half.energy_residual
    );
    assert!(
        ratio >= halving,
        "{label}: residual ratio {ratio} < {halving} ({:e} -> {:e})",
        m.energy_residual,
        half.energy_residual
    );
}

#[test]
fn rk4_energy_residual_converges_on_the_rigid_check() {
    rk4_residual_convergence("rigid", &rigid(), rigid_rk4(), RESIDUAL_HALVING);
}

#[test]
fn rk4_energy_residual_converges_on_a_harmonic_case_with_clearance_and_errors() {
    let inst = harmonic();
    assert!(inst.params.clearance > 0.0 && inst.params.error_sd > 0.0);
    rk4_residual_convergence(
        "harmonic",
        &inst,
        harmonic_rk4(),
        RESIDUAL_HALVING_AT_DEFAULT,
    );
    let mut coarse = inst.clone();
    coarse.step = StepChoice::Auto(1.0);
    let at_one = run_rk4::<f64>(&coarse).unwrap();
    rk4_residual_convergence("harmonic, c = 1", &coarse, &at_one, RESIDUAL_HALVING);
}

// ---------------------------------------------------------------------------------------------
// Quasi-static compliance and the rigid check
// ---------------------------------------------------------------------------------------------

/// The bound. At 20 Hz the lowest mode (≈2.3 kHz) amplifies the static response by
/// 1/(1 − (20/2300)²) − 1 ≈ 8e-5, and the LuGre bristles stiffen the torsion by ~0.02 %.
const COMPLIANCE_RTOL: f64 = 5e-3;

#[test]
fn quasi_static_compliance_matches_the_series_springs() {
    let p = Params {
        clearance: 0.0,
        error_sd: 0.0,
        ..Params::default()
    };
    let c = prsm::model::Clearances::drawn(&p, 1, 0);
    let f0 = 16000.0;
    let h = HarmonicCase {
        load_amplitude: f0,
        frequency: 20.0,
        settle_cycles: Some(1),
        measure_cycles: 1,
        ..HarmonicCase::default()
    };
    let inst = Instance::new(p, c, Scenario::Harmonic(h), StepChoice::AUTO, 1e-8).unwrap();
    let m = run_rk4::<f64>(&inst).unwrap().metrics;
    print("quasi-static", &m);
    assert_eq!(m.status, Status::Ok);
    let x_amp = m.harmonic.unwrap().x_amp;
    let want = static_compliance(&inst.derived, f0);
    let rel = x_amp / want - 1.0;
    println!("quasi-static: x_amp {x_amp:e} m, series springs {want:e} m, relative {rel:e}");
    assert!(
        rel.abs() < COMPLIANCE_RTOL,
        "x_amp {x_amp:e} vs {want:e} ({rel:e})"
    );
}

/// The bound (the seed paper matched Adams to 0.5 %).
const RIGID_VELOCITY_ERROR: f64 = 1e-3;

#[test]
fn rigid_check_nut_follows_the_screw_kinematics() {
    for (label, out) in [("rk4", rigid_rk4()), ("reference", rigid_ref())] {
        let s = out.metrics.speed.unwrap();
        print(&format!("rigid {label}"), &out.metrics);
        assert!(
            s.velocity_error.abs() < RIGID_VELOCITY_ERROR,
            "{label}: velocity error {}",
            s.velocity_error
        );
        assert!(s.nut_velocity_ss > 0.0);
    }
}

// ---------------------------------------------------------------------------------------------
// LuGre in the mechanism
// ---------------------------------------------------------------------------------------------

/// The bound. Over the window [0.48, 0.6] s the bristles have settled to within
/// e^{-7} ≈ 1e-3 at the slowest speed (τ = g_i/(k0 v_r) = 0.069 s at 12.5 rad/s).
const FRICTION_RTOL: f64 = 0.01;

/// μ(v_r) F_a / (cos β cos λ_S) + N k2 v_r: every roller's g at its share of the normal force.
fn settled_friction(inst: &Instance, omega: f64, load: f64) -> f64 {
    let p = &inst.params;
    let d = &inst.derived;
    let v_r = d.slide_lever * omega;
    let mu = stribeck(
        p.friction_coulomb,
        p.friction_static,
        p.stribeck_velocity,
        v_r,
    );
    mu * load / d.cos_sr + d.rollers as f64 * p.viscous_friction * v_r
}

#[test]
fn settled_lugre_friction_and_response_time_falling_with_speed() {
    let mut times = Vec::new();
    for omega in [12.5, 37.68, 62.8] {
        let inst = lugre_case(omega);
        let owned;
        let out = if omega == 62.8 {
            lugre_rk4()
        } else {
            owned = run_rk4::<f64>(&inst).unwrap();
            &owned
        };
        let m = &out.metrics;
        print(&format!("lugre {omega}"), m);
        assert_eq!(m.status, Status::Ok, "{omega}: {m:?}");
        let s = m.speed.unwrap();
        let want = settled_friction(&inst, omega, 1600.0);
        let rel = s.friction_ss / want - 1.0;
        println!("lugre {omega} rad/s: friction_ss {} N, expected {want} N ({rel:e}); response time {} s", s.friction_ss, s.response_time);
        assert!(
            rel.abs() < FRICTION_RTOL,
            "{omega} rad/s: friction {} vs {want} ({rel:e})",
            s.friction_ss
        );
        // A response time inside the run, before the averaging window.
        assert!(
            s.response_time > 0.0 && s.response_time < 0.48,
            "{omega}: t_r = {}",
            s.response_time
        );
        times.push(s.response_time);
    }
    assert!(
        times[0] > times[1] && times[1] > times[2],
        "response time must fall as the speed rises: {times:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Reference against CPU RK4
// ---------------------------------------------------------------------------------------------

/// The bound on every physical metric.
const AGREEMENT_RTOL: f64 = 5e-3;

/// Compares every metric of the two paths. Skipped: energy_residual, steps and dt, which
/// measure the integrators themselves. velocity_error and friction_overshoot are x − 1 of the
/// ratios v_ss/v_kin and max F_L/F_ss; both are ~0 in settled runs (1e-13 here), so 0.5 % of
/// them is rounding noise: they are compared as the ratios 1 + x, which is what 0.5 % means.
fn assert_agree(label: &str, a: &Metrics, b: &Metrics) {
    print(&format!("{label} rk4"), a);
    print(&format!("{label} reference"), b);
    assert_eq!(a.status, b.status, "{label}: status");
    let va = a.values();
    let vb = b.values();
    assert_eq!(va.len(), vb.len());
    let mut compared = 0;
    for ((k, x), (k2, y)) in va.iter().zip(&vb) {
        assert_eq!(k, k2);
        let (x, y) = match *k {
            "energy_residual" | "steps" | "dt" => continue,
            "velocity_error" | "friction_overshoot" => (1.0 + x, 1.0 + y),
            _ => (*x, *y),
        };
        let rel = (x - y).abs() / y.abs();
        assert!(
            rel <= AGREEMENT_RTOL,
            "{label}: {k} differs: rk4 {x:e}, reference {y:e} ({rel:e})"
        );
        compared += 1;
    }
    assert!(compared >= 5, "{label}: only {compared} metrics compared");
}

#[test]
fn reference_and_rk4_agree_on_the_harmonic_case() {
    assert_agree("harmonic", &harmonic_rk4().metrics, &harmonic_ref().metrics);
}

#[test]
fn reference_and_rk4_agree_on_the_speed_cases() {
    assert_agree("rigid", &rigid_rk4().metrics, &rigid_ref().metrics);
    assert_agree("lugre 62.8", &lugre_rk4().metrics, &lugre_ref().metrics);
}

#[test]
fn f32_rk4_runs_the_rigid_check() {
    // The GPU kernel's CPU twin in f32: the same physics to f32 accuracy. f32 carries 7 digits;
    // the velocity error is ~6e-5, so it must still be well inside the rigid-check bound.
    let m = run_rk4::<f32>(&rigid()).unwrap().metrics;
    print("rigid f32", &m);
    assert_eq!(m.status, Status::Ok);
    assert!(m.speed.unwrap().velocity_error.abs() < RIGID_VELOCITY_ERROR);
}
