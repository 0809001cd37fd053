//! How the GPU engine spreads a batch changes no bits: the workgroup size (8 invocations on a
//! CPU-type adapter by default, 64 on a GPU), the number of devices that run a batch's kernel
//! variants side by side (`GpuConfig::devices`), and a warm-up beforehand
//! (`Engine::warm_up`). Every instance of a batch with several variants (shapes, interference,
//! probes) gives the same outcome, bit for bit, under each.
//!
//! Without an adapter these tests print why and return, unless `PRSM_REQUIRE_GPU=1`.

use crate::gpu_support::{context, engine, harmonic, imperfect, run, same_outcome};
use prsm::batch::Engine;
use prsm::gpu::GpuConfig;
use prsm::model::Params;
use prsm::observe::{Channel, Status};
use prsm::simulate::Instance;

/// Five kernel variants in one batch: two shapes without interference, one with, one with
/// probes, and an interfering one with the energy probe, each group of a different length.
fn batch() -> Vec<Instance> {
    let interfering = Params {
        error_sd: 1.5 * Params::default().clearance,
        ..imperfect()
    };
    let mut b = vec![
        harmonic(imperfect(), (2, 1), 200.0),
        harmonic(interfering.clone(), (2, 1), 150.0),
        harmonic(
            Params {
                rollers: 3,
                threads: 9,
                ..imperfect()
            },
            (1, 1),
            250.0,
        ),
        harmonic(imperfect(), (1, 1), 300.0),
        harmonic(interfering.clone(), (1, 1), 400.0),
        harmonic(imperfect(), (2, 1), 120.0),
        harmonic(interfering, (2, 1), 500.0),
    ];
    b[3].probes = vec![Channel::NutDisplacement];
    b[3].probe_samples = 32;
    b[4].probes = vec![Channel::EnergyResidual];
    b[4].probe_samples = 16;
    b
}

#[test]
fn workgroup_size_devices_and_warm_up_change_no_bits() {
    let Some(reference) = engine(GpuConfig {
        workgroup: 64,
        devices: Some(1),
        ..GpuConfig::default()
    }) else {
        return;
    };
    let b = batch();
    let want = run(&reference, &b);
    // Every run goes to its end (the interfering ones are step_limited at this step).
    assert!(
        want.iter()
            .all(|o| matches!(o.metrics.status, Status::Ok | Status::StepLimited)),
        "every run finishes: {:?}",
        want.iter().map(|o| o.metrics.status).collect::<Vec<_>>()
    );
    for (workgroup, devices) in [(0, None), (8, Some(2)), (32, Some(3)), (1, Some(2))] {
        let e = engine(GpuConfig {
            workgroup,
            devices,
            ..GpuConfig::default()
        })
        .unwrap();
        let what = format!("workgroup {workgroup}, devices {devices:?}");
        let got = run(&e, &b);
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            same_outcome(&format!("{what}, instance {k}"), g, w, 0.0);
        }
        // After a warm-up of the same batch, and in another order.
        e.warm_up(&b).expect("warm-up runs");
        let rev: Vec<Instance> = b.iter().rev().cloned().collect();
        let got = run(&e, &rev);
        for (k, (g, w)) in got.iter().rev().zip(&want).enumerate() {
            same_outcome(&format!("{what}, warmed up, reversed, {k}"), g, w, 0.0);
        }
    }
}

#[test]
fn defaults_follow_the_adapter_type() {
    let Some(ctx) = context() else {
        return;
    };
    let e = engine(GpuConfig::default()).unwrap();
    let cpu = ctx.info.device_type == wgpu::DeviceType::Cpu;
    let gl = ctx.info.backend == wgpu::Backend::Gl;
    assert_eq!(e.workgroup(), if cpu { 8 } else { 64 });
    assert_eq!(e.devices(), if cpu && !gl { 2 } else { 1 });
    if gl {
        let two = engine(GpuConfig {
            devices: Some(2),
            ..GpuConfig::default()
        })
        .unwrap();
        assert_eq!(two.devices(), 1, "GL: one device, whatever the config");
    }
    let set = engine(GpuConfig {
        workgroup: 16,
        devices: Some(0),
        ..GpuConfig::default()
    })
    .unwrap();
    assert_eq!(set.workgroup(), 16, "the config wins");
    assert_eq!(set.devices(), 1, "at least one device");
}
