//! The SIMD CPU engine (`cpu-simd`, `cpu-simd-f32`) against the scalar `cpu` backend.
//!
//! Every lane runs the scalar IEEE operations of its instance in the scalar order, so the
//! parity asked of it is the strictest one: every metric and probe sample bit for bit the
//! scalar engine's of the same precision (tighter than any tolerance of tests/gpu.rs,
//! tests/solver.rs or tests/model.rs), whatever the lane, the batch order or the instruction set.

use prsm::batch::{BatchRun, CpuEngine, Engine, Precision};
use prsm::model::{Clearances, Params};
use prsm::observe::{Channel, Status};
use prsm::scenario::{HarmonicCase, Profile, Scenario, SpeedCase, StepChoice};
use prsm::simd::{Isa, SimdEngine};
use prsm::simulate::{Instance, Outcome};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

fn harmonic(params: Params, cycles: (u32, u32), frequency: f64, seed: u64) -> Instance {
    let c = Clearances::drawn(&params, seed, 0);
    let h = HarmonicCase {
        frequency,
        settle_cycles: Some(cycles.0),
        measure_cycles: cycles.1,
        ..Default::default()
    };
    Instance::new(params, c, Scenario::Harmonic(h), StepChoice::AUTO, 1e-8).expect("valid")
}

fn speed(params: Params, duration: f64, profile: Profile) -> Instance {
    let c = Clearances::drawn(&params, 3, 0);
    let s = SpeedCase {
        duration,
        ramp_time: 0.002,
        profile,
        ..Default::default()
    };
    let mut i =
        Instance::new(params, c, Scenario::Speed(s), StepChoice::AUTO, 1e-8).expect("valid");
    i.probes = vec![
        Channel::FrictionForce,
        Channel::NutDisplacement,
        Channel::EnergyResidual,
    ];
    i.probe_samples = 64;
    i
}

/// A clearance of 0.3 µm with machining errors of 1.1 µm s.d.: many flanks interfere.
fn interfering() -> Params {
    Params {
        clearance: 0.3e-6,
        error_sd: 1.1e-6,
        ..Params::default()
    }
}

/// Harmonic and speed instances of very different lengths, some with interference, one with
/// three rollers (a shape of its own).
fn mixed() -> Vec<Instance> {
    let imperfect = Params {
        error_sd: 0.44e-6,
        ..Params::default()
    };
    let three = Params {
        rollers: 3,
        ..Params::default()
    };
    let mut b = vec![
        harmonic(imperfect.clone(), (2, 1), 900.0, 1),
        harmonic(interfering(), (2, 1), 700.0, 2),
        speed(Params::default(), 0.004, Profile::Ramp),
        harmonic(Params::default(), (1, 1), 1000.0, 3),
        speed(interfering(), 0.002, Profile::Step),
        harmonic(three, (1, 1), 800.0, 4),
        harmonic(interfering(), (3, 2), 400.0, 5),
    ];
    b[0].probes = vec![Channel::NutDisplacement, Channel::ContactForceSr];
    b[0].probe_samples = 33;
    b
}

fn run(e: &dyn Engine, batch: &[Instance]) -> Vec<Outcome> {
    e.run_batch(batch, &|_| {}).expect("batch runs")
}

/// Same status, every metric and every probe sample bit for bit.
fn identical(what: &str, got: &Outcome, want: &Outcome) {
    let (g, w) = (&got.metrics, &want.metrics);
    assert_eq!(g.status, w.status, "{what}: status");
    assert_eq!(g.evaluations, w.evaluations, "{what}: evaluations");
    for ((k, a), (_, b)) in g.values().into_iter().zip(w.values()) {
        assert_eq!(
            a.to_bits(),
            b.to_bits(),
            "{what}: {k} = {a:e}, scalar {b:e}"
        );
    }
    assert_eq!(
        got.probes.channels, want.probes.channels,
        "{what}: channels"
    );
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&got.probes.times),
        bits(&want.probes.times),
        "{what}: probe times"
    );
    for (c, (a, b)) in got
        .probes
        .values
        .iter()
        .zip(&want.probes.values)
        .enumerate()
    {
        assert_eq!(bits(a), bits(b), "{what}: probe channel {c}");
    }
}

fn all_identical(what: &str, got: &[Outcome], want: &[Outcome]) {
    assert_eq!(got.len(), want.len(), "{what}: outcomes");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        identical(&format!("{what} instance {k}"), g, w);
    }
}

#[test]
fn the_mixed_batch_has_interference_and_different_lengths() {
    let b = mixed();
    let negative = b[1].clearances.values.iter().filter(|&&c| c < 0.0).count();
    assert!(
        negative > 0,
        "no negative clearance in the interfering instance"
    );
    let steps: Vec<u64> = b.iter().map(|i| i.grid().unwrap().steps).collect();
    let (lo, hi) = (steps.iter().min().unwrap(), steps.iter().max().unwrap());
    assert!(
        *hi >= 3 * lo,
        "lengths {steps:?} too alike to test the refill"
    );
}

#[test]
fn every_metric_is_the_scalar_cpu_one_bit_for_bit_in_f64_and_f32() {
    let batch = mixed();
    for precision in [Precision::F64, Precision::F32] {
        let want = run(&CpuEngine { precision }, &batch);
        let got = run(&SimdEngine::new(precision), &batch);
        assert!(want.iter().all(|o| o.metrics.status == Status::Ok));
        all_identical(&format!("{precision:?}"), &got, &want);
    }
}

#[test]
fn lanes_refill_from_the_queue_whatever_the_batch_size() {
    // 11 instances (not a multiple of 4 or 8 lanes), of 1 to about 10 times each other's length.
    let batch: Vec<Instance> = (0..11)
        .map(|k| {
            let cycles = if k % 3 == 0 { (4, 2) } else { (1, 1) };
            harmonic(Params::default(), cycles, 300.0 + 60.0 * k as f64, k)
        })
        .collect();
    let e = SimdEngine::new(Precision::F32);
    let count = AtomicU64::new(0);
    let got = e
        .run_batch(&batch, &|n| {
            count.fetch_add(n, Ordering::Relaxed);
        })
        .unwrap();
    assert_eq!(
        count.load(Ordering::Relaxed),
        11,
        "progress of every instance"
    );
    let want = run(
        &CpuEngine {
            precision: Precision::F32,
        },
        &batch,
    );
    all_identical("refill", &got, &want);
    for (o, inst) in got.iter().zip(&batch) {
        assert_eq!(
            o.metrics.steps,
            inst.grid().unwrap().steps,
            "each lane its own length"
        );
    }
}

#[test]
fn outcomes_do_not_depend_on_batch_order_lane_or_instruction_set() {
    let batch = mixed();
    let e = SimdEngine::new(Precision::F64);
    let base = run(&e, &batch);
    let mut reversed = batch.clone();
    reversed.reverse();
    let mut back = run(&e, &reversed);
    back.reverse();
    all_identical("reversed", &back, &base);
    // The first instance alone, then behind six copies of the longest one (another lane).
    let mut crowd = vec![batch[6].clone(); 6];
    crowd.push(batch[0].clone());
    let alone = run(&e, &batch[..1]);
    let crowded = run(&e, &crowd);
    identical("alone vs crowded", &crowded[6], &alone[0]);
    let baseline = SimdEngine {
        isa: Isa::Baseline,
        ..e
    };
    all_identical("baseline build", &run(&baseline, &batch), &base);
}

#[test]
fn a_failing_instance_fails_alone_and_cancel_interrupts() {
    let mut batch = mixed();
    batch[2].probe_samples = 1; // below the 2 a probe schedule needs
    let e = SimdEngine::new(Precision::F64);
    let got = run(&e, &batch);
    let want = run(&CpuEngine::default(), &batch);
    assert_eq!(got[2].metrics.status, Status::Failed);
    all_identical("with a failure", &got, &want);
    let cancel = AtomicBool::new(true);
    let r = e.run_batch_until(&batch, &|_| {}, &cancel).unwrap();
    assert!(matches!(r, BatchRun::Interrupted));
}

#[test]
fn the_engines_name_and_describe_themselves() {
    let e = SimdEngine::new(Precision::F32);
    assert_eq!(e.name(), "cpu-simd-f32");
    assert_eq!(SimdEngine::new(Precision::F64).name(), "cpu-simd");
    assert!(e.describe().contains("lanes"), "{}", e.describe());
    assert!(e.fixed_step());
}
