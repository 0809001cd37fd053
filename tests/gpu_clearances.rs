//! The two clearance layouts of the GPU kernel (docs/model.md §13), private copy and coalesced
//! storage reads, do the same arithmetic in the same order: every result is the same bits, per
//! instance, through the debug entry point, the RK4 engine and the command line; so do kernels
//! with and without the code only some batches need (KernelFeatures). And the
//! variant is chosen as documented: `GpuConfig::clearances`, else `PRSM_GPU_CLEARANCES`, else
//! by adapter type, named by `describe()`; a bad `PRSM_GPU_CLEARANCES` is a user error.
//!
//! Without an adapter these tests print why and return, unless `PRSM_REQUIRE_GPU=1`.

use crate::common::sweep::{setup, text, BIN, SPEC};
use crate::gpu_support::same_outcome;
use crate::gpu_support::{
    context, engine, engine_with, harmonic, imperfect, random_case, run, speed,
};
use prsm::gpu::{ClearanceLayout, GpuConfig};
use prsm::model::{Drive, Params};
use prsm::observe::{Channel, Status};
use prsm::scenario::StepChoice;
use prsm::simulate::Instance;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::process::Command;

/// A batch over every path of the kernel that touches clearances: unrolled and rolled thread
/// loops (T ≤ 32 and T = 33), unrolled and rolled roller loops (R ≤ 8 and R = 16), interference
/// (the loops over negative clearances), every probe channel (the energy evaluation), a speed
/// run, and a run that blows up.
fn batch() -> Vec<Instance> {
    let shape = |rollers: u32, threads: u32| Params {
        rollers,
        threads,
        ..imperfect()
    };
    let interfering = Params {
        error_sd: 1.5 * Params::default().clearance,
        ..shape(3, 9)
    };
    let mut b = vec![
        harmonic(imperfect(), (2, 1), 200.0),
        harmonic(interfering, (2, 1), 150.0),
        speed(shape(2, 7), 0.01),
        harmonic(shape(4, 33), (1, 1), 250.0),
        harmonic(shape(16, 3), (1, 1), 300.0),
    ];
    b[0].probes = Channel::ALL.to_vec();
    b[0].probe_samples = 64;
    b[1].probes = vec![Channel::EnergyResidual, Channel::ContactForceSr];
    let mut blow = harmonic(imperfect(), (2, 1), 200.0);
    blow.step = StepChoice::Fixed(1e-4);
    b.push(blow);
    b
}

#[test]
fn both_layouts_give_the_same_bits_per_instance() {
    let Some(private) = engine_with(ClearanceLayout::Private, GpuConfig::default()) else {
        return;
    };
    let coalesced = engine_with(ClearanceLayout::Coalesced, GpuConfig::default()).unwrap();
    // Padded into one kernel too, so that the long loops run over padding as well.
    let padded = |layout| {
        engine_with(
            layout,
            GpuConfig {
                group_by_shape: false,
                ..GpuConfig::default()
            },
        )
        .unwrap()
    };
    let b = batch();
    let p = run(&private, &b);
    let c = run(&coalesced, &b);
    assert_eq!(p[5].metrics.status, Status::Nonfinite, "the blown-up run");
    assert!(
        p[1].metrics.status == Status::Ok,
        "the interfering run finishes"
    );
    for (k, (x, y)) in c.iter().zip(&p).enumerate() {
        same_outcome(&format!("coalesced vs private, instance {k}"), x, y, 0.0);
    }
    let pp = run(&padded(ClearanceLayout::Private), &b);
    let pc = run(&padded(ClearanceLayout::Coalesced), &b);
    for (k, (x, y)) in pc.iter().zip(&pp).enumerate() {
        same_outcome(&format!("padded coalesced vs private, {k}"), x, y, 0.0);
    }
}

/// A kernel leaves out the code no instance of its batch needs (KernelFeatures: the opposite-
/// flank loops, the probe loop, the energy): an instance gives the same bits in a kernel with
/// all of it as in one without.
#[test]
fn kernel_features_change_no_bits() {
    if context().is_none() {
        return;
    }
    // Alone: no interference, no probes. With company of its shape (5 x 20): an interfering
    // instance that samples the energy residual, so the shared kernel has every feature.
    let lone = harmonic(imperfect(), (2, 1), 200.0);
    let mut company = harmonic(
        Params {
            error_sd: 1.5 * Params::default().clearance,
            ..imperfect()
        },
        (2, 1),
        170.0,
    );
    company.probes = vec![Channel::EnergyResidual];
    company.probe_samples = 40;
    assert!(
        company
            .plant::<f32>()
            .unwrap()
            .clearances
            .iter()
            .any(|&c| c < 0.0),
        "the company interferes"
    );
    for layout in ClearanceLayout::ALL {
        let gpu = engine_with(layout, GpuConfig::default()).unwrap();
        let alone = run(&gpu, std::slice::from_ref(&lone));
        let shared = run(&gpu, &[lone.clone(), company.clone()]);
        same_outcome(
            &format!("{layout}: alone vs shared"),
            &shared[0],
            &alone[0],
            0.0,
        );
    }
}

#[test]
fn both_layouts_give_the_same_right_hand_side_bits() {
    let Some(private) = engine_with(ClearanceLayout::Private, GpuConfig::default()) else {
        return;
    };
    let coalesced = engine_with(ClearanceLayout::Coalesced, GpuConfig::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    // The random set of tests/gpu.rs (a third with interference, up to 16 rollers and 64
    // threads), smaller.
    let cases: Vec<_> = (0..300).map(|k| random_case(&mut rng, k)).collect();
    let items: Vec<(&Instance, Vec<f64>, Drive<f64>)> =
        cases.iter().map(|(i, y, d)| (i, y.clone(), *d)).collect();
    let p = private.eval_rhs(&items).expect("eval runs");
    let c = coalesced.eval_rhs(&items).expect("eval runs");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (n, (a, b)) in c.iter().zip(&p).enumerate() {
        assert_eq!(bits(&a.dy), bits(&b.dy), "case {n}: dy");
        assert_eq!(a.energy.to_bits(), b.energy.to_bits(), "case {n}: energy");
        let aux = |e: &prsm::gpu::RhsEval| {
            bits(&[
                e.aux.friction,
                e.aux.input_torque,
                e.aux.force_sr,
                e.aux.force_rn,
                e.aux.penetration_sr,
                e.aux.penetration_rn,
                e.aux.power_in,
            ])
        };
        assert_eq!(aux(a), aux(b), "case {n}: aux");
    }
}

#[test]
fn the_variant_is_chosen_as_documented_and_described() {
    let Some(ctx) = context() else {
        return;
    };
    for layout in ClearanceLayout::ALL {
        let e = engine_with(layout, GpuConfig::default()).unwrap();
        assert_eq!(e.clearance_layout().unwrap(), layout, "the config wins");
        let d = prsm::batch::Engine::describe(&e);
        assert!(
            d.contains(&format!("{layout} clearances")),
            "describe() names the variant: {d}"
        );
    }
    if std::env::var_os(ClearanceLayout::ENV).is_none() {
        let e = engine(GpuConfig::default()).unwrap();
        assert_eq!(
            e.clearance_layout().unwrap(),
            ClearanceLayout::for_device(ctx.info.device_type),
            "without the config or the environment, the adapter's type decides"
        );
    }
}

/// `prsm run` with `PRSM_GPU_CLEARANCES` set to `value` on the 18-instance sweep.
fn run_with(value: &str, out: &str) -> (tempfile::TempDir, std::process::Output) {
    let (dir, _) = setup(SPEC);
    let o = Command::new(BIN)
        .args(["run", "spec.toml", "--backend", "gpu", "--out", out])
        .current_dir(dir.path())
        .env(ClearanceLayout::ENV, value)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("prsm runs");
    (dir, o)
}

#[test]
fn the_environment_variable_picks_the_variant_and_rejects_others() {
    if context().is_none() {
        return;
    }
    let mut csv = vec![];
    for layout in ClearanceLayout::ALL {
        let (dir, o) = run_with(layout.name(), "out");
        let err = text(&o.stderr);
        assert!(o.status.success(), "{layout}: {err}");
        assert!(
            err.contains(&format!("{layout} clearances")),
            "{layout}: the run names the variant: {err}"
        );
        csv.push(std::fs::read(dir.path().join("out/instances.csv")).unwrap());
    }
    assert!(
        csv[0] == csv[1],
        "instances.csv differs between the two layouts"
    );
    let (_dir, o) = run_with("registers", "bad");
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "a user error: {err}");
    assert!(
        err.contains(ClearanceLayout::ENV) && err.contains("registers"),
        "the message names the variable and the value: {err}"
    );
    assert!(
        err.contains("private or coalesced"),
        "and the choices: {err}"
    );
}
