//! The LuGre element of `src/model/friction.rs` on its own, on the cases of Canudas de Wit,
//! Olsson, Åström and Lischinsky, "A new model for control of systems with friction" (IEEE TAC
//! 1995): σ0 = 1e5 N/m, σ1 = √1e5 N·s/m, σ2 = 0.4 N·s/m, F_c = 1 N, F_s = 1.5 N, v_s = 1e-3 m/s,
//! m = 1 kg. The friction level g(v) is `stribeck(F_c, F_s, v_s, v)` (the mechanism scales it by
//! the normal force; here the "normal force" is 1). Integrated with the crate's fixed-step RK4.

use prsm::model::friction::{lugre, stribeck};
use prsm::solver::Rk4;

const SIGMA0: f64 = 1e5;
const SIGMA2: f64 = 0.4;
const FC: f64 = 1.0;
const FS: f64 = 1.5;
const VS: f64 = 1e-3;
const MASS: f64 = 1.0;

fn sigma1() -> f64 {
    1e5f64.sqrt()
}

/// Friction level g(v) and the LuGre rates (ż, F) at velocity `v` and bristle state `z`.
fn friction(v: f64, z: f64) -> (f64, f64) {
    let g = stribeck(FC, FS, VS, v);
    lugre(SIGMA0, sigma1(), SIGMA2, g, v, z)
}

/// Step of the RK4 loops. While sliding at |v| ≈ 0.4 m/s the bristle equation has the
/// eigenvalue −σ0 |v| / g ≈ −4e4 1/s; RK4 is stable for |λ dt| < 2.78 and accurate well below
/// that, so 1e-5 s keeps |λ dt| ≈ 0.4.
const DT: f64 = 1e-5;

// ---------------------------------------------------------------------------------------------
// Stick-slip: a spring of 2 N/m pulled at 0.1 m/s
// ---------------------------------------------------------------------------------------------

/// Expected limit-cycle period, s (the independent RK4 simulation).
const STICK_SLIP_PERIOD: f64 = 6.36;
/// ±2 % as the issue states: the period is set by the stick phase, which an accurate
/// integration reproduces to far better than this.
const PERIOD_RTOL: f64 = 0.02;
/// Expected peak slip velocity, m/s.
const STICK_SLIP_PEAK: f64 = 0.37;
/// ±3 % as the issue states (the peak is a sharp maximum of a fast slip).
const PEAK_RTOL: f64 = 0.03;

#[test]
fn stick_slip_settles_into_the_canudas_de_wit_limit_cycle() {
    const K_SPRING: f64 = 2.0;
    const V_PULL: f64 = 0.1;
    const T_END: f64 = 40.0;
    let steps = (T_END / DT).round() as u64;
    // y = (x, v, z)
    let mut y = [0.0f64; 3];
    let mut rk = Rk4::<f64>::new(3);
    let mut v_prev = 0.0;
    let mut rising = false;
    let mut peaks: Vec<(f64, f64)> = Vec::new(); // (t, v) of each slip maximum
    for k in 0..steps {
        rk.step(DT, &mut y, |stage, s, ds| {
            let t = (k as f64 + stage.fraction()) * DT;
            let (zd, f) = friction(s[1], s[2]);
            ds[0] = s[1];
            ds[1] = (K_SPRING * (V_PULL * t - s[0]) - f) / MASS;
            ds[2] = zd;
        });
        let v = y[1];
        assert!(v.is_finite(), "non-finite at step {k}");
        if v < v_prev && rising && v_prev > 2.0 * V_PULL {
            peaks.push(((k as f64) * DT, v_prev));
        }
        rising = v > v_prev;
        v_prev = v;
    }
    // Skip the first cycle (it starts from a relaxed spring, not from the end of a slip).
    let settled: Vec<(f64, f64)> = peaks.iter().copied().filter(|p| p.0 > 10.0).collect();
    assert!(
        settled.len() >= 3,
        "expected a periodic stick-slip, slip peaks at {peaks:?}"
    );
    let periods: Vec<f64> = settled.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let period = periods.iter().sum::<f64>() / periods.len() as f64;
    // A limit cycle: successive periods and peaks agree with each other.
    for p in &periods {
        assert!(
            (p / period - 1.0).abs() < 1e-3,
            "periods {periods:?} are not settled"
        );
    }
    let peak = settled.last().unwrap().1;
    println!("stick-slip: period {period:.4} s, peak velocity {peak:.4} m/s, peaks {settled:?}");
    assert!(
        (period / STICK_SLIP_PERIOD - 1.0).abs() <= PERIOD_RTOL,
        "period {period} s, expected {STICK_SLIP_PERIOD} s ± {PERIOD_RTOL}"
    );
    assert!(
        (peak / STICK_SLIP_PEAK - 1.0).abs() <= PEAK_RTOL,
        "peak velocity {peak} m/s, expected {STICK_SLIP_PEAK} ± {PEAK_RTOL}"
    );
}

// ---------------------------------------------------------------------------------------------
// Presliding: a force ramped below the break-away force
// ---------------------------------------------------------------------------------------------

/// Expected displacement after the ramp 0 → 1.425 N over 10 s, m.
const PRESLIDING_X: f64 = 4.49e-5;
/// ±3 % as the issue states.
const PRESLIDING_RTOL: f64 = 0.03;

#[test]
fn force_ramp_below_breakaway_gives_presliding_displacement_only() {
    const F_END: f64 = 1.425;
    const T_RAMP: f64 = 10.0;
    let steps = (T_RAMP / DT).round() as u64;
    let mut y = [0.0f64; 3];
    let mut rk = Rk4::<f64>::new(3);
    let mut v_max: f64 = 0.0;
    for k in 0..steps {
        rk.step(DT, &mut y, |stage, s, ds| {
            let t = (k as f64 + stage.fraction()) * DT;
            let (zd, f) = friction(s[1], s[2]);
            ds[0] = s[1];
            ds[1] = (F_END * t / T_RAMP - f) / MASS;
            ds[2] = zd;
        });
        v_max = v_max.max(y[1].abs());
    }
    let x = y[0];
    println!("presliding: x(10 s) = {x:e} m, max |v| = {v_max:e} m/s");
    assert!(
        (x / PRESLIDING_X - 1.0).abs() <= PRESLIDING_RTOL,
        "x = {x:e} m, expected {PRESLIDING_X:e} ± {PRESLIDING_RTOL}"
    );
    // No gross sliding: the mass crept by micrometres and never approached the Stribeck velocity
    // (gross sliding would mean |v| ≳ v_s and x growing without bound).
    assert!(
        v_max < 0.1 * VS,
        "max velocity {v_max:e} m/s: the mass broke away"
    );
    // Presliding is the bristles' deflection: x ≈ z, within a bristle deflection F_s/σ0.
    assert!(x < 10.0 * FS / SIGMA0, "x = {x:e} m is not presliding");
}

// ---------------------------------------------------------------------------------------------
// Steady state: the Stribeck curve
// ---------------------------------------------------------------------------------------------

#[test]
fn steady_state_force_is_the_stribeck_curve() {
    /// The bristle state relaxes as exp(−σ0 |v| t / g); after ≥ 40 time constants the transient
    /// is below 1e-17, so what remains is RK4's (tiny, dt ≪ τ) error and rounding.
    const STEADY_RTOL: f64 = 1e-9;
    for v in [
        -0.3f64, -2e-3, -1e-3, -3e-4, 1e-4, 5e-4, 1e-3, 1.5e-3, 3e-3, 0.01, 0.1, 1.0,
    ] {
        let g = stribeck(FC, FS, VS, v);
        let tau = g / (SIGMA0 * v.abs());
        let dt = (tau / 50.0).min(1e-3);
        let steps = (40.0 * tau / dt).ceil() as u64;
        let mut z = [0.0f64];
        let mut rk = Rk4::<f64>::new(1);
        for _ in 0..steps {
            rk.step(dt, &mut z, |_, s, ds| ds[0] = friction(v, s[0]).0);
        }
        let (zd, f) = friction(v, z[0]);
        let want = g * v.signum() + SIGMA2 * v;
        assert!(
            zd.abs() < 1e-9 * v.abs(),
            "v = {v}: not settled, dz/dt = {zd:e}"
        );
        assert!(
            ((f - want) / want).abs() < STEADY_RTOL,
            "v = {v}: F = {f}, Stribeck curve {want}"
        );
    }
    // And the curve has the Stribeck shape: F_s at rest, F_c when sliding fast.
    assert!((stribeck(FC, FS, VS, 0.0) - FS).abs() < 1e-15);
    assert!((stribeck(FC, FS, VS, 0.1) - FC).abs() < 1e-15);
    // Symmetric in v.
    assert_eq!(stribeck(FC, FS, VS, 7e-4), stribeck(FC, FS, VS, -7e-4));
}

#[test]
fn bristle_rate_and_force_follow_the_lugre_equations() {
    /// Closed-form expressions evaluated two ways: only rounding differs.
    const EQ_RTOL: f64 = 1e-14;
    for (v, z, g) in [
        (0.02, 1e-5, 1.2),
        (-0.05, -3e-6, 1.0),
        (0.0, 4e-6, 1.5),
        (1e-3, 2e-5, 1.05),
    ] {
        let (zd, f) = lugre(SIGMA0, sigma1(), SIGMA2, g, v, z);
        let zd_want = v - SIGMA0 * v.abs() * z / g;
        let f_want = SIGMA0 * z + sigma1() * zd_want + SIGMA2 * v;
        assert!(
            (zd - zd_want).abs() <= EQ_RTOL * zd_want.abs().max(1e-300),
            "zdot {zd} vs {zd_want}"
        );
        assert!(
            (f - f_want).abs() <= EQ_RTOL * f_want.abs(),
            "F {f} vs {f_want}"
        );
    }
}
