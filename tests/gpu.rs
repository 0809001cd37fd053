//! GPU engine against its CPU twin and the reference: right-hand-side parity through the debug
//! entry point, trajectory parity of the RK4, agreement with RKF45, batching and mixed batches.
//! Every test runs with both clearance layouts of the kernel (private copy and coalesced reads,
//! docs/model.md §13).
//!
//! Without an adapter these tests print why and return, unless `PRSM_REQUIRE_GPU=1`, when they
//! fail. `WGPU_BACKEND` / `WGPU_ADAPTER_NAME` pick the adapter (`.ci/run` runs them on lavapipe
//! and on llvmpipe).

use crate::gpu_support::{
    aux_fields, engine_with, engines, harmonic, imperfect, random_case, rel, rms_by_kind,
    rms_columns, run, same_outcome, slot_kind, speed, COMPARED_METRICS,
};
use prsm::batch::{CpuEngine, Precision};
use prsm::gpu::{ClearanceLayout, GpuConfig};
use prsm::model::{rhs, Drive, Layout, Params, Plant};
use prsm::observe::{Channel, Metrics};
use prsm::scenario::{Scenario, StepChoice};
use prsm::simulate::{run_reference, run_rk4, Instance, Outcome};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// f32 evaluation of one right-hand side against f64: a handful of ulps of the largest term
/// entering each derivative (sums of up to 2n flank forces, products of four factors).
const RHS_TOL: f64 = 1e-4;
/// GPU RK4 (f32) against CPU RK4 (f32 and f64) at the same dt: f32 rounding accumulated over
/// ~10^4 steps of a damped system stays far below this.
const TRAJECTORY_TOL: f64 = 1e-3;
/// GPU against the adaptive f64 reference away from resonance: the fixed step's truncation
/// error plus f32 rounding.
const REFERENCE_TOL: f64 = 1e-2;
/// Largest acceptable energy residual of the GPU run (docs/model.md §7 marks 1e-2 as diverged).
const RESIDUAL_MAX: f64 = 2e-3;
/// The GPU's residual may be at most this multiple of the CPU f32 RK4's at the same dt.
const RESIDUAL_RATIO: f64 = 2.0;

/// Every metric of `got` within `tol` of `want` (the step-count metrics exactly).
fn assert_metrics(what: &str, got: &Metrics, want: &Metrics, tol: f64, skip: &[&str]) {
    if got.status != want.status {
        panic!(
            "{what}: status {:?} != {:?}\ngot  {:?}\nwant {:?}",
            got.status,
            want.status,
            got.values(),
            want.values()
        );
    }
    for ((k, g), (k2, w)) in got.values().into_iter().zip(want.values()) {
        assert_eq!(k, k2);
        if skip.contains(&k) {
            continue;
        }
        // v_ss / v_kin − 1 is a small difference of O(1) numbers: compare it on the scale of 1,
        // i.e. as the relative error of v_ss / v_kin.
        let floor = if k == "velocity_error" { 1.0 } else { 1e-30 };
        let r = rel(g, w, floor);
        eprintln!("{what:<28} {k:<20} got {g:>14.7e} want {w:>14.7e} rel {r:.2e}");
        assert!(
            r <= tol,
            "{what}: {k} = {g:e}, expected {w:e} (relative {r:e} > {tol:e})"
        );
    }
}

#[test]
fn trajectory_parity_harmonic_and_speed() {
    let gpus = engines(GpuConfig::default());
    if gpus.is_empty() {
        return;
    }
    let batch = vec![
        harmonic(imperfect(), (3, 2), 200.0),
        speed(imperfect(), 0.08),
    ];
    let c32 = run(
        &CpuEngine {
            precision: Precision::F32,
        },
        &batch,
    );
    let c64 = run(
        &CpuEngine {
            precision: Precision::F64,
        },
        &batch,
    );
    for (layout, gpu) in &gpus {
        let g = run(gpu, &batch);
        for (n, inst) in batch.iter().enumerate() {
            let name = inst.scenario.name();
            // The energy residual is a rounding measure itself (compared in its own test).
            assert_metrics(
                &format!("{name} gpu ({layout}) vs cpu-f32"),
                &g[n].metrics,
                &c32[n].metrics,
                TRAJECTORY_TOL,
                &["energy_residual"],
            );
            assert_metrics(
                &format!("{name} gpu ({layout}) vs cpu-f64"),
                &g[n].metrics,
                &c64[n].metrics,
                TRAJECTORY_TOL,
                &["energy_residual"],
            );
        }
    }
}

/// First-harmonic magnitudes, GPU (f32 Kahan sums of f32 points) against cpu-f32 and cpu (f64
/// trapezoid sums): what is left is the trajectories' f32 rounding (2e-7 measured on lavapipe),
/// not the sum's, which Kahan keeps near one f32 ulp even over the ~10^5 points of the long
/// window below. Tight on purpose: a plain f32 sum there (a driver folding Kahan's compensation
/// away, as Mesa did before `kahan_add` hid it) is 1.4e-5 off.
const H1_TOL: f64 = 2e-6;
/// phase_h1 differences, degrees (the lag is a few degrees here; measured below 2e-5 degrees).
const H1_PHASE_TOL_DEG: f64 = 1e-4;

#[test]
fn first_harmonic_parity() {
    let gpus = engines(GpuConfig::default());
    if gpus.is_empty() {
        return;
    }
    // Quasi-static (100 Hz) and 200 Hz, short; and 30 measured periods at 100 Hz, ~10^5
    // window points, where a plain f32 sum would drift.
    let batch = vec![
        harmonic(imperfect(), (2, 2), 100.0),
        harmonic(imperfect(), (3, 2), 200.0),
        harmonic(imperfect(), (1, 30), 100.0),
    ];
    let cpus: Vec<(&str, Vec<Outcome>)> = [("cpu-f32", Precision::F32), ("cpu", Precision::F64)]
        .into_iter()
        .map(|(cpu, precision)| (cpu, run(&CpuEngine { precision }, &batch)))
        .collect();
    for ((layout, gpu), (cpu, c)) in gpus.iter().flat_map(|g| cpus.iter().map(move |c| (g, c))) {
        let g = run(gpu, &batch);
        for (n, inst) in batch.iter().enumerate() {
            let (gh, ch) = (
                g[n].metrics.harmonic.unwrap(),
                c[n].metrics.harmonic.unwrap(),
            );
            let Scenario::Harmonic(h) = &inst.scenario else {
                unreachable!()
            };
            let what = format!(
                "{} Hz x{} gpu ({layout}) vs {cpu}",
                h.frequency, h.measure_cycles
            );
            for (k, a, b) in [
                ("x_amp_h1", gh.x_amp_h1, ch.x_amp_h1),
                ("dyn_stiffness_h1", gh.dyn_stiffness_h1, ch.dyn_stiffness_h1),
            ] {
                let r = rel(a, b, 1e-30);
                eprintln!("{what:<28} {k:<17} gpu {a:>14.7e} {cpu} {b:>14.7e} rel {r:.2e}");
                assert!(
                    r <= H1_TOL,
                    "{what}: {k} {a:e} vs {b:e}: {r:e} > {H1_TOL:e}"
                );
            }
            let d = (gh.phase_h1 - ch.phase_h1).abs();
            eprintln!(
                "{what:<28} phase_h1          gpu {:.6} {cpu} {:.6} deg",
                gh.phase_h1, ch.phase_h1
            );
            assert!(
                d <= H1_PHASE_TOL_DEG,
                "{what}: phase_h1 {} vs {} deg",
                gh.phase_h1,
                ch.phase_h1
            );
            assert!(gh.phase_h1 > 0.0, "{what}: the displacement lags the load");
        }
    }
}

#[test]
fn rhs_parity_random_states() {
    let gpus = engines(GpuConfig::default());
    if gpus.is_empty() {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let cases: Vec<_> = (0..1200).map(|k| random_case(&mut rng, k)).collect();
    let items: Vec<(&Instance, Vec<f64>, Drive<f64>)> =
        cases.iter().map(|(i, y, d)| (i, y.clone(), *d)).collect();
    // CPU f64 at the same (f32-representable) points.
    let mut want = Vec::new();
    let mut open = 0;
    let mut closed = 0;
    let mut interference = 0;
    for (inst, y, d) in &cases {
        let plant: Plant<f64> = inst.plant().unwrap();
        let mut dy = vec![0.0; y.len()];
        let aux = rhs(&plant, d, y, &mut dy);
        let e = prsm::model::energy(&plant, y);
        for i in 0..plant.layout.rollers {
            for k in 0..2 {
                let z: f64 = y[if k == 0 {
                    plant.layout.z_sr(i)
                } else {
                    plant.layout.z_rn(i)
                }];
                let cmin = plant.min_clearance(k, i);
                if cmin < 0.0 {
                    interference += 1;
                } else if z.abs() > cmin {
                    closed += 1;
                } else {
                    open += 1;
                }
            }
        }
        want.push((dy, aux, e));
    }
    eprintln!("interfaces: {open} open, {closed} closed, {interference} in interference");
    assert!(
        open > 100 && closed > 100 && interference > 100,
        "the random set must cover every contact regime"
    );
    // Per-kind RMS magnitude of each derivative over the set.
    let rms = rms_by_kind(
        cases
            .iter()
            .zip(&want)
            .map(|((inst, _, _), (dy, _, _))| (inst.params.rollers as usize, dy.as_slice())),
    );
    let aux_rms = rms_columns(want.iter().map(|(_, a, e)| {
        let f = aux_fields(a);
        std::array::from_fn::<f64, 8, _>(|j| if j < 7 { f[j] } else { *e })
    }));
    for (layout, gpu) in &gpus {
        let got = gpu.eval_rhs(&items).expect("eval runs");
        let mut worst = (0.0f64, String::new());
        for (n, (((inst, _, _), (dy, aux, e)), g)) in cases.iter().zip(&want).zip(&got).enumerate()
        {
            let l = Layout::new(inst.params.rollers as usize);
            for k in 0..dy.len() {
                let err = (g.dy[k] - dy[k]).abs() / (dy[k].abs() + rms[slot_kind(l, k)]);
                if err > worst.0 {
                    worst = (
                        err,
                        format!(
                            "{layout}: case {n} dy[{}] gpu {:e} cpu {:e}",
                            l.name(k),
                            g.dy[k],
                            dy[k]
                        ),
                    );
                }
            }
            for (j, (gv, cv)) in aux_fields(&g.aux)
                .into_iter()
                .chain([g.energy])
                .zip(aux_fields(aux).into_iter().chain([*e]))
                .enumerate()
            {
                let err = (gv - cv).abs() / (cv.abs() + aux_rms[j]);
                if err > worst.0 {
                    worst = (
                        err,
                        format!("{layout}: case {n} aux[{j}] gpu {gv:e} cpu {cv:e}"),
                    );
                }
            }
        }
        eprintln!("worst scaled difference {:.3e}: {}", worst.0, worst.1);
        assert!(
            worst.0 <= RHS_TOL,
            "RHS parity: {:e} > {RHS_TOL:e} at {}",
            worst.0,
            worst.1
        );
    }
}

#[test]
fn gpu_against_reference_and_energy_residual() {
    let gpus = engines(GpuConfig::default());
    if gpus.is_empty() {
        return;
    }
    // Away from resonance: 200 Hz against the ~2.4 kHz torsional mode; the seed's speed case
    // (62.8 rad/s against 1600 N), long enough for the friction to settle.
    let mut sp = speed(imperfect(), 0.06);
    if let Scenario::Speed(s) = &mut sp.scenario {
        s.load = 1600.0;
    }
    let batch = vec![harmonic(imperfect(), (3, 2), 200.0), sp];
    let c32 = run(
        &CpuEngine {
            precision: Precision::F32,
        },
        &batch,
    );
    let refs: Vec<Outcome> = batch
        .iter()
        .map(|i| run_reference(i).expect("reference runs"))
        .collect();
    for (layout, gpu) in &gpus {
        let g = run(gpu, &batch);
        for ((n, inst), r) in batch.iter().enumerate().zip(&refs) {
            let (gm, rm) = (&g[n].metrics, &r.metrics);
            let keys = COMPARED_METRICS;
            let gv: std::collections::HashMap<_, _> = gm.values().into_iter().collect();
            for (k, want) in rm.values() {
                if !keys.contains(&k) {
                    continue;
                }
                let got = gv[k];
                let d = rel(got, want, 1e-30);
                eprintln!(
                    "{:<9} {k:<16} gpu ({layout}) {got:>14.7e} reference {want:>14.7e} rel {d:.2e}",
                    inst.scenario.name()
                );
                assert!(
                    d <= REFERENCE_TOL,
                    "{} ({layout}): {k} gpu {got:e} vs reference {want:e}: {d:e} > {REFERENCE_TOL:e}",
                    inst.scenario.name()
                );
            }
            let (eg, ec) = (gm.energy_residual, c32[n].metrics.energy_residual);
            eprintln!(
                "{:<9} energy residual gpu ({layout}) {eg:.3e} cpu-f32 {ec:.3e} reference {:.3e}",
                inst.scenario.name(),
                rm.energy_residual
            );
            assert!(
                eg < RESIDUAL_MAX,
                "GPU ({layout}) energy residual {eg:e} >= {RESIDUAL_MAX:e}"
            );
            assert!(
                eg <= RESIDUAL_RATIO * ec.max(1e-7),
                "GPU ({layout}) residual {eg:e} more than {RESIDUAL_RATIO}x the CPU f32's {ec:e}"
            );
        }
    }
}

/// Instances of one shape but different shaders (padded strides) may differ by the compiler's
/// contraction choices only: a few f32 ulps, accumulated over the run.
const MIXED_TOL: f64 = 1e-5;

#[test]
fn batching_beyond_dispatch_limit_is_invisible() {
    // 70 instances: not a multiple of the workgroup (64), more than 4 sub-batches of 16.
    let batch: Vec<Instance> = (0..70)
        .map(|k| {
            let mut p = imperfect();
            p.clearance = 0.01e-3 + 0.0003e-3 * k as f64;
            let mut inst = harmonic(p, (2, 1), 180.0 + 3.0 * k as f64);
            if k % 7 == 0 {
                inst.probes = vec![Channel::NutDisplacement, Channel::EnergyResidual];
                inst.probe_samples = 50 + k;
            }
            inst
        })
        .collect();
    for layout in ClearanceLayout::ALL {
        let Some(small) = engine_with(
            layout,
            GpuConfig {
                max_batch: Some(16),
                chunk_steps: 100,
                ..GpuConfig::default()
            },
        ) else {
            return;
        };
        let whole = engine_with(layout, GpuConfig::default()).unwrap();
        let a = run(&small, &batch);
        let b = run(&whole, &batch);
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            same_outcome(&format!("{layout}: instance {k}"), x, y, 0.0);
        }
        // And in batches of 3.
        for (c, chunk) in batch.chunks(3).enumerate().take(5) {
            let o = run(&whole, chunk);
            for (j, x) in o.iter().enumerate() {
                same_outcome(
                    &format!("{layout}: instance {} in a batch of 3", 3 * c + j),
                    x,
                    &b[3 * c + j],
                    0.0,
                );
            }
        }
    }
}

#[test]
fn mixed_batch_matches_each_alone() {
    let shape = |rollers: u32, threads: u32| Params {
        rollers,
        threads,
        ..imperfect()
    };
    let mut batch = vec![
        harmonic(shape(1, 4), (2, 1), 200.0),
        harmonic(shape(3, 12), (1, 2), 300.0),
        speed(shape(5, 20), 0.01),
        harmonic(shape(8, 33), (2, 2), 250.0),
        speed(shape(2, 7), 0.02),
    ];
    batch[1].probes = vec![Channel::ContactForceRn, Channel::NutVelocity];
    batch[2].probes = vec![
        Channel::InputTorque,
        Channel::ScrewSpeed,
        Channel::FrictionForce,
    ];
    // A run at 30x the stable step blows up: it must stop as nonfinite, the rest unaffected.
    let mut blow = harmonic(shape(5, 20), (2, 1), 200.0);
    blow.step = StepChoice::Fixed(1e-4);
    batch.push(blow);
    let cpu = run_rk4::<f32>(&batch[5]).unwrap();
    assert_eq!(
        cpu.metrics.status,
        prsm::observe::Status::Nonfinite,
        "the CPU twin blows up too"
    );
    for layout in ClearanceLayout::ALL {
        let Some(grouped) = engine_with(layout, GpuConfig::default()) else {
            return;
        };
        let padded = engine_with(
            layout,
            GpuConfig {
                group_by_shape: false,
                ..GpuConfig::default()
            },
        )
        .unwrap();
        let alone: Vec<Outcome> = batch
            .iter()
            .map(|i| run(&grouped, std::slice::from_ref(i)).remove(0))
            .collect();
        assert_eq!(
            alone[5].metrics.status,
            prsm::observe::Status::Nonfinite,
            "{layout}: the blown-up run"
        );
        let g = run(&grouped, &batch);
        let p = run(&padded, &batch);
        for (k, a) in alone.iter().enumerate() {
            same_outcome(&format!("{layout}: grouped {k}"), &g[k], a, 0.0);
            same_outcome(&format!("{layout}: padded {k}"), &p[k], a, MIXED_TOL);
        }
    }
}
