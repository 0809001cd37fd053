//! Helpers shared by the GPU test crates (tests/gpu.rs, tests/gpu_clearances.rs, tests/peak.rs): the shared
//! context, engines of either clearance layout, the test instances, random right-hand-side
//! cases and outcome comparison.
//!
//! Without an adapter the engine helpers print why and return `None`, unless
//! `PRSM_REQUIRE_GPU=1`, when they fail.

// Every test crate compiles all of this module but uses only part of it.
#![allow(dead_code)]

use prsm::batch::Engine;
use prsm::gpu::{ClearanceLayout, GpuConfig, GpuContext, GpuEngine};
use prsm::model::{Aux, Clearances, Drive, Layout, Params, Slot};
use prsm::scenario::{HarmonicCase, Profile, Scenario, SpeedCase, StepChoice};
use prsm::simulate::{Instance, Outcome};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, OnceLock};

/// The shared context, or `None` without an adapter.
pub fn context() -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Result<Arc<GpuContext>, String>> = OnceLock::new();
    let c = CTX.get_or_init(|| {
        GpuContext::new(None)
            .map(Arc::new)
            .map_err(|e| e.to_string())
    });
    match c {
        Ok(c) => Some(c.clone()),
        Err(e) => {
            if std::env::var("PRSM_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("PRSM_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("skipping GPU test: {e}");
            None
        }
    }
}

/// An engine with `config` on the shared context.
pub fn engine(config: GpuConfig) -> Option<GpuEngine> {
    let ctx = context()?;
    let e = GpuEngine::with_context(ctx, config);
    eprintln!("engine: {}", e.describe());
    Some(e)
}

/// An engine with `config` whose kernel reads the clearances as `layout`.
pub fn engine_with(layout: ClearanceLayout, config: GpuConfig) -> Option<GpuEngine> {
    engine(GpuConfig {
        clearances: Some(layout),
        ..config
    })
}

/// The engines of both clearance layouts (in [`ClearanceLayout::ALL`] order) with `config`;
/// empty without an adapter.
pub fn engines(config: GpuConfig) -> Vec<(ClearanceLayout, GpuEngine)> {
    ClearanceLayout::ALL
        .into_iter()
        .filter_map(|l| engine_with(l, config.clone()).map(|e| (l, e)))
        .collect()
}

pub fn run(e: &dyn Engine, batch: &[Instance]) -> Vec<Outcome> {
    e.run_batch(batch, &|_| {}).expect("batch runs")
}

pub fn harmonic(params: Params, cycles: (u32, u32), frequency: f64) -> Instance {
    let c = Clearances::drawn(&params, 7, 0);
    let h = HarmonicCase {
        frequency,
        settle_cycles: Some(cycles.0),
        measure_cycles: cycles.1,
        ..Default::default()
    };
    Instance::new(params, c, Scenario::Harmonic(h), StepChoice::AUTO, 1e-8).expect("valid instance")
}

pub fn speed(params: Params, duration: f64) -> Instance {
    let c = Clearances::drawn(&params, 7, 0);
    let s = SpeedCase {
        duration,
        ramp_time: 0.005,
        profile: Profile::Ramp,
        ..Default::default()
    };
    let mut i = Instance::new(params, c, Scenario::Speed(s), StepChoice::AUTO, 1e-8)
        .expect("valid instance");
    i.probe_samples = 400;
    i
}

pub fn imperfect() -> Params {
    Params {
        error_sd: 0.44e-6,
        ..Params::default()
    }
}

/// Relative difference, with `floor` guarding values near zero.
/// The metrics the integrator tests compare against the reference (speed and harmonic).
pub const COMPARED_METRICS: [&str; 6] = [
    "dyn_stiffness",
    "x_amp",
    "delta_max",
    "nut_velocity_ss",
    "friction_ss",
    "response_time",
];

pub fn rel(a: f64, b: f64, floor: f64) -> f64 {
    (a - b).abs() / b.abs().max(floor)
}

/// A random right-hand-side case: parameters, clearances (a third of them interfering) and a
/// state (open, just closed or deeply closed contacts, either flank) with its drive.
pub fn random_case(rng: &mut ChaCha8Rng, case: u64) -> (Instance, Vec<f64>, Drive<f64>) {
    let mut p = Params::default();
    let u = |rng: &mut ChaCha8Rng, a: f64, b: f64| a + (b - a) * rng.random::<f64>();
    p.rollers = match case % 50 {
        0 => 16,
        _ => rng.random_range(1..=8),
    };
    p.threads = match case % 70 {
        0 => 64,
        _ => rng.random_range(1..=30),
    };
    p.clearance = u(rng, 2e-6, 4e-5);
    // A third of the cases have errors larger than the clearance: interference at z = 0.
    p.error_sd = match case % 3 {
        0 => 0.0,
        1 => u(rng, 0.0, 0.3) * p.clearance,
        _ => u(rng, 0.5, 2.0) * p.clearance,
    };
    p.damping_sr = u(rng, 1.0, 100.0);
    p.damping_rn = u(rng, 1.0, 100.0);
    p.torsion_damping_ratio = u(rng, 0.0, 0.1);
    p.axial_damping_ratio = u(rng, 0.0, 0.1);
    p.friction_coulomb = u(rng, 0.05, 0.4);
    p.friction_static = p.friction_coulomb * u(rng, 1.0, 2.0);
    p.stribeck_velocity = u(rng, 1e-4, 1e-2);
    p.bristle_stiffness = u(rng, 3e4, 3e5);
    p.bristle_damping = u(rng, 50.0, 500.0);
    p.viscous_friction = u(rng, 0.0, 1.0);
    p.rolling_friction = u(rng, 0.0, 0.01);
    p.payload_mass = u(rng, 0.0, 2.0);
    p.slide_roll_ratio = Some(u(rng, 0.1, 0.5));
    p.roller_length = u(rng, 0.02, 0.06);
    let c = Clearances::drawn(&p, 11, case);
    // Random parameters need not make a plausible mechanism (one roller with one thread at
    // 16 kN would deflect its flank by half a millimetre): what this checks is the parity of the
    // right-hand side, for any valid parameters.
    let inst = Instance::builder(p.clone(), c, Scenario::Harmonic(HarmonicCase::default()))
        .step(StepChoice::AUTO)
        .rtol(1e-8)
        .allow_implausible(true)
        .build()
        .expect("valid random params");
    let l = Layout::new(p.rollers as usize);
    let f = |v: f64| v as f32 as f64;
    let mut y = vec![0.0; l.len()];
    y[0] = f(u(rng, -1e-3, 1e-3));
    y[1] = f(u(rng, -100.0, 100.0));
    y[2] = f(u(rng, -1e-5, 1e-5));
    y[3] = f(u(rng, -1e-2, 1e-2));
    for i in 0..l.rollers {
        for idx in [l.z_sr(i), l.z_rn(i)] {
            // Open (inside the clearance), just closed, or deeply closed, either flank.
            let depth = match rng.random_range(0..3) {
                0 => u(rng, -0.9, 0.9) * p.clearance,
                1 => p.clearance + u(rng, -1.0, 2.0) * 1e-6,
                _ => p.clearance + u(rng, 0.0, 8.0) * 1e-6,
            };
            y[idx] = f(if rng.random::<bool>() { depth } else { -depth });
        }
        y[l.v_r(i)] = f(u(rng, -0.05, 0.05));
        y[l.beta(i)] = f(u(rng, -5e-4, 5e-4));
    }
    y[l.v_n()] = f(u(rng, -0.05, 0.05));
    for v in &mut y[l.physical()..l.len()] {
        *v = f(u(rng, -1.0, 1.0));
    }
    let d = Drive {
        omega_in: f(u(rng, -70.0, 70.0)),
        load: f(u(rng, -2e4, 2e4)),
        window: if rng.random::<bool>() { 1.0 } else { 0.0 },
    };
    (inst, y, d)
}

/// The auxiliary outputs in the order of [`Aux`]'s fields, for comparisons field by field.
pub fn aux_fields(a: &Aux<f64>) -> [f64; 7] {
    [
        a.friction,
        a.input_torque,
        a.force_sr,
        a.force_rn,
        a.penetration_sr,
        a.penetration_rn,
        a.power_in,
    ]
}

/// Kind of state entry k (for per-kind magnitude scales).
pub fn slot_kind(l: Layout, k: usize) -> usize {
    l.slot(k).expect("inside the state").kind()
}

/// RMS magnitude of each kind of state derivative (`Slot::kind`) over `dys`, each a
/// (rollers, dy) pair: the scale a parity test measures a derivative's error on.
pub fn rms_by_kind<'a>(dys: impl IntoIterator<Item = (usize, &'a [f64])>) -> Vec<f64> {
    let mut sum = [0.0f64; Slot::KINDS];
    let mut cnt = [0usize; Slot::KINDS];
    for (rollers, dy) in dys {
        let l = Layout::new(rollers);
        for (k, v) in dy.iter().enumerate() {
            sum[slot_kind(l, k)] += v * v;
            cnt[slot_kind(l, k)] += 1;
        }
    }
    sum.iter()
        .zip(&cnt)
        .map(|(s, &c)| (s / c.max(1) as f64).sqrt())
        .collect()
}

/// RMS of each column over `rows`.
pub fn rms_columns<const N: usize>(rows: impl ExactSizeIterator<Item = [f64; N]>) -> [f64; N] {
    let n = rows.len().max(1) as f64;
    let mut s = [0.0f64; N];
    for r in rows {
        for (s, v) in s.iter_mut().zip(r) {
            *s += v * v / n;
        }
    }
    s.map(f64::sqrt)
}

/// `got` equals `want`: bit for bit when `tol` is 0, else every metric within `tol` (relative)
/// and every probe value within `tol` of its channel's largest magnitude.
pub fn same_outcome(what: &str, got: &Outcome, want: &Outcome, tol: f64) {
    assert_eq!(got.metrics.status, want.metrics.status, "{what}: status");
    for ((k, g), (_, w)) in got.metrics.values().into_iter().zip(want.metrics.values()) {
        let same = g == w || (g.is_nan() && w.is_nan());
        // The energy residual is itself a rounding measure (E − E0 − W over A): compare it on
        // the scale of the divergence threshold 1e-2, not relative to its own tiny value.
        let floor = match k {
            "energy_residual" => 1e-2,
            "velocity_error" => 1.0,
            _ => 1e-30,
        };
        let ok = if tol == 0.0 {
            g.to_bits() == w.to_bits() || same
        } else {
            same || rel(g, w, floor) <= tol
        };
        assert!(ok, "{what}: {k} = {g:e}, expected {w:e}");
    }
    assert_eq!(
        got.probes.channels, want.probes.channels,
        "{what}: probe channels"
    );
    assert_eq!(got.probes.times, want.probes.times, "{what}: probe times");
    for (c, (gv, wv)) in got
        .probes
        .values
        .iter()
        .zip(&want.probes.values)
        .enumerate()
    {
        assert_eq!(gv.len(), wv.len(), "{what}: probe channel {c} length");
        // Probe values cross zero: compare on the scale of the channel's largest magnitude.
        let scale = wv.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (g, w) in gv.iter().zip(wv) {
            let ok = if tol == 0.0 {
                g.to_bits() == w.to_bits()
            } else {
                (g - w).abs() <= tol * scale
            };
            assert!(ok, "{what}: probe channel {c}: {g:e} vs {w:e}");
        }
    }
}
