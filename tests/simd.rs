//! The SIMD CPU engine (`cpu-simd`, `cpu-simd-f32`), validated as the GPU kernel is: its
//! right-hand side against the scalar f64 one over random states, its runs against the scalar
//! `cpu` engine of the same precision and against the RKF45 reference; and its own outcomes bit
//! for bit the same whatever the lane, the batch order or the instruction set.
//!
//! It has the kernel's structure (the flank sums of every thread, fused multiply-adds, exp,
//! tanh and sin as polynomials), so it agrees with the scalar engines to rounding, not bit for
//! bit.

use crate::common::engines::Lockstep;
use crate::gpu_support::{
    aux_fields, random_case, rel, rms_by_kind, rms_columns, same_outcome, slot_kind,
    COMPARED_METRICS,
};
use prsm::batch::{BatchRun, CpuEngine, Engine, FollowUps, Followed, Precision, Spare};
use prsm::model::{rhs, Clearances, Layout, Params, Plant};
use prsm::observe::{Channel, Status};
use prsm::scenario::{HarmonicCase, Profile, Scenario, SpeedCase, StepChoice};
use prsm::simd::{eval_rhs, Isa, SimdEngine};
use prsm::simulate::{run_reference, Instance, Outcome};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// One right-hand side in f32 against f64, scaled by the derivative's RMS over the set: a
/// handful of f32 ulps of the largest term entering a sum (tests/gpu.rs RHS_TOL, the kernel's).
const RHS_TOL_F32: f64 = 1e-4;
/// The same in f64: the flank sums differ from the scalar ones in order and fusing only.
const RHS_TOL_F64: f64 = 1e-12;
/// A run in f64 against the scalar `cpu` engine: rounding of a different order of operations,
/// accumulated over ~10^4 steps of a damped system.
const RUN_TOL_F64: f64 = 1e-7;
/// A run in f32 against the scalar `cpu-f32` engine (tests/gpu.rs TRAJECTORY_TOL, the kernel's).
const RUN_TOL_F32: f64 = 1e-3;
/// Against the adaptive f64 reference away from resonance: the fixed step's truncation error
/// plus rounding (tests/gpu.rs REFERENCE_TOL).
const REFERENCE_TOL: f64 = 1e-2;
/// Largest acceptable energy residual (docs/model.md §7 marks 1e-2 as diverged).
const RESIDUAL_MAX: f64 = 2e-3;

fn run_tol(precision: Precision) -> f64 {
    match precision {
        Precision::F64 => RUN_TOL_F64,
        Precision::F32 => RUN_TOL_F32,
    }
}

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

/// Same status, step count, every metric and probe sample bit for bit (`tol` 0), else within
/// `tol`. Compared within a tolerance, the energy residual's probe series is left out: it is a
/// rounding measure itself (E − E0 − W over A), whose samples differ by their own size between
/// two orders of operations; its bound is checked on its own.
fn agree(what: &str, got: &[Outcome], want: &[Outcome], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: outcomes");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(
            g.metrics.steps, w.metrics.steps,
            "{what} instance {k}: steps"
        );
        let (mut g, mut w) = (g.clone(), w.clone());
        if tol > 0.0 {
            for o in [&mut g, &mut w] {
                if let Some(c) = o
                    .probes
                    .channels
                    .iter()
                    .position(|&c| c == Channel::EnergyResidual)
                {
                    let v = o.probes.values.remove(c);
                    o.probes.channels.remove(c);
                    let worst = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    assert!(
                        worst < RESIDUAL_MAX,
                        "{what} instance {k}: residual {worst:e}"
                    );
                }
            }
        }
        same_outcome(&format!("{what} instance {k}"), &g, &w, tol);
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
fn every_metric_agrees_with_the_scalar_cpu_engine_in_f64_and_f32() {
    let batch = mixed();
    for precision in [Precision::F64, Precision::F32] {
        let want = run(&CpuEngine { precision }, &batch);
        let got = run(&SimdEngine::new(precision), &batch);
        assert!(want.iter().all(|o| o.metrics.status == Status::Ok));
        agree(&format!("{precision:?}"), &got, &want, run_tol(precision));
    }
}

/// The lane right-hand side (both precisions, both instruction sets) against the scalar f64 one
/// over random states: open, closed and interfering contacts, one to 16 rollers, 1 to 64
/// threads (tests/gpu.rs `rhs_parity_random_states` for the kernel).
#[test]
fn rhs_parity_random_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(2025);
    let cases: Vec<_> = (0..600).map(|k| random_case(&mut rng, k)).collect();
    let items: Vec<_> = cases.iter().map(|(i, y, d)| (i, y.clone(), *d)).collect();
    let want: Vec<_> = cases
        .iter()
        .map(|(inst, y, d)| {
            let plant: Plant<f64> = inst.plant().unwrap();
            let mut dy = vec![0.0; y.len()];
            let aux = rhs(&plant, d, y, &mut dy);
            (dy, aux)
        })
        .collect();
    assert!(
        cases.iter().filter(|(i, _, _)| i.interferes()).count() > 100,
        "the set must cover interference"
    );
    let rms = rms_by_kind(
        cases
            .iter()
            .zip(&want)
            .map(|((inst, _, _), (dy, _))| (inst.params.rollers as usize, dy.as_slice())),
    );
    let aux_rms = rms_columns(want.iter().map(|(_, a)| aux_fields(a)));
    for (precision, tol) in [(Precision::F32, RHS_TOL_F32), (Precision::F64, RHS_TOL_F64)] {
        for isa in Isa::ALL.into_iter().filter(|&i| i.available() == i) {
            let got = eval_rhs(precision, isa, &items).unwrap();
            let mut worst = (0.0f64, String::new());
            for (n, (((inst, _, _), (dy, aux)), g)) in cases.iter().zip(&want).zip(&got).enumerate()
            {
                let l = Layout::new(inst.params.rollers as usize);
                for k in 0..dy.len() {
                    let err = (g.dy[k] - dy[k]).abs() / (dy[k].abs() + rms[slot_kind(l, k)]);
                    if err > worst.0 {
                        worst = (err, format!("case {n} dy[{}]", l.name(k)));
                    }
                }
                for (j, (gv, cv)) in aux_fields(&g.aux)
                    .into_iter()
                    .zip(aux_fields(aux))
                    .enumerate()
                {
                    let err = (gv - cv).abs() / (cv.abs() + aux_rms[j]);
                    if err > worst.0 {
                        worst = (err, format!("case {n} aux[{j}] {gv:e} vs {cv:e}"));
                    }
                }
            }
            eprintln!(
                "{precision:?} {isa:?}: worst scaled difference {:.3e} at {}",
                worst.0, worst.1
            );
            assert!(
                worst.0 <= tol,
                "{precision:?} {isa:?}: {:e} > {tol:e} at {}",
                worst.0,
                worst.1
            );
        }
    }
}

/// The f32 lane engine against the RKF45 reference away from resonance, and its energy
/// residual (tests/gpu.rs `gpu_against_reference_and_energy_residual` for the kernel).
#[test]
fn f32_lanes_against_reference_and_energy_residual() {
    let imperfect = Params {
        error_sd: 0.44e-6,
        ..Params::default()
    };
    let mut sp = speed(imperfect.clone(), 0.06, Profile::Ramp);
    if let Scenario::Speed(s) = &mut sp.scenario {
        s.load = 1600.0;
    }
    let batch = vec![harmonic(imperfect, (3, 2), 200.0, 7), sp];
    let got = run(&SimdEngine::new(Precision::F32), &batch);
    for (inst, g) in batch.iter().zip(&got) {
        let r = run_reference(inst).expect("reference runs");
        let gv: std::collections::HashMap<_, _> = g.metrics.values().into_iter().collect();
        for (k, want) in r.metrics.values() {
            if !COMPARED_METRICS.contains(&k) {
                continue;
            }
            let d = rel(gv[k], want, 1e-30);
            eprintln!(
                "{:<9} {k:<16} {:>14.7e} reference {want:>14.7e} rel {d:.2e}",
                inst.scenario.name(),
                gv[k]
            );
            assert!(
                d <= REFERENCE_TOL,
                "{}: {k} {} vs {want}",
                inst.scenario.name(),
                gv[k]
            );
        }
        assert!(
            g.metrics.energy_residual < RESIDUAL_MAX,
            "energy residual {}",
            g.metrics.energy_residual
        );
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
    agree("refill", &got, &want, RUN_TOL_F32);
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
    for precision in [Precision::F64, Precision::F32] {
        let e = SimdEngine::new(precision);
        let base = run(&e, &batch);
        let mut reversed = batch.clone();
        reversed.reverse();
        let mut back = run(&e, &reversed);
        back.reverse();
        agree("reversed", &back, &base, 0.0);
        // The first instance alone, then behind six copies of the longest one (another lane).
        let mut crowd = vec![batch[6].clone(); 6];
        crowd.push(batch[0].clone());
        let alone = run(&e, &batch[..1]);
        let crowded = run(&e, &crowd);
        agree("alone vs crowded", &crowded[6..], &alone, 0.0);
        // The portable lanes against the AVX and AVX-512 registers, each this CPU has: the same
        // operations, the same bits.
        for isa in Isa::ALL
            .into_iter()
            .filter(|&i| i.available() == i && i != e.isa)
        {
            let other = SimdEngine { isa, ..e };
            agree(
                &format!("{} build", isa.name()),
                &run(&other, &batch),
                &base,
                0.0,
            );
        }
    }
}

/// Follow-ups for a batch of `mixed()`: run `i` of the batch asks for instance (i + 3) mod 7
/// of it (the three-roller one among them, of a shape of its own), and the first three
/// follow-ups ask for one more each, the last one of them a failing instance. Outcomes by tag.
struct Chain {
    batch: Vec<Instance>,
    asked: Mutex<Vec<Instance>>,
    outcomes: Mutex<BTreeMap<usize, Outcome>>,
}

impl FollowUps for Chain {
    fn ended(&self, tag: usize, outcome: Outcome) -> prsm::error::Result<Vec<(usize, Instance)>> {
        let n = self.batch.len();
        assert!(
            self.outcomes.lock().unwrap().insert(tag, outcome).is_none(),
            "run {tag} ended twice"
        );
        let mut asked = self.asked.lock().unwrap();
        let next = match tag {
            t if t < n => Some(self.batch[(t + 3) % n].clone()),
            t if t < n + 3 => {
                let mut i = self.batch[t - n].clone();
                if t == n + 2 {
                    i.probe_samples = 1; // below the 2 a probe schedule needs
                }
                Some(i)
            }
            _ => None,
        };
        Ok(next
            .map(|i| {
                asked.push(i.clone());
                (n + asked.len() - 1, i)
            })
            .into_iter()
            .collect())
    }
}

#[test]
fn follow_ups_run_in_their_batch_with_the_bits_of_a_batch_of_their_own() {
    let batch = mixed();
    let lanes = [
        SimdEngine::new(Precision::F64),
        SimdEngine::new(Precision::F32),
    ];
    let cpu = CpuEngine::default();
    // The lane engines start follow-ups among the batch's runs; the default (the scalar
    // engine here) runs each generation as a batch of its own.
    let engines: [&dyn Engine; 3] = [&lanes[0], &lanes[1], &Lockstep(&cpu)];
    for e in engines {
        let chain = Chain {
            batch: batch.clone(),
            asked: Mutex::new(Vec::new()),
            outcomes: Mutex::new(BTreeMap::new()),
        };
        let ran = e
            .run_batch_following(&batch, &chain, &|_| {}, &AtomicBool::new(false))
            .unwrap();
        assert_eq!(ran, Followed::Complete, "{}", e.name());
        let asked = chain.asked.into_inner().unwrap();
        assert_eq!(
            asked.len(),
            batch.len() + 3,
            "two generations of follow-ups"
        );
        let all: Vec<Instance> = batch.iter().chain(&asked).cloned().collect();
        let got: Vec<Outcome> = chain.outcomes.into_inner().unwrap().into_values().collect();
        assert_eq!(got.len(), all.len(), "{}: every run ended once", e.name());
        let failed = got.iter().filter(|o| o.metrics.status == Status::Failed);
        assert_eq!(
            failed.count(),
            1,
            "{}: the failing follow-up alone",
            e.name()
        );
        agree(e.name(), &got, &run(e, &all), 0.0);
    }
    let chain = Chain {
        batch: batch.clone(),
        asked: Mutex::new(Vec::new()),
        outcomes: Mutex::new(BTreeMap::new()),
    };
    for e in engines {
        let r = e.run_batch_following(&batch, &chain, &|_| {}, &AtomicBool::new(true));
        assert_eq!(r.unwrap(), Followed::Interrupted, "{}", e.name());
    }
}

/// Spare runs for a batch of one instance: `spares` in turn, each with its flag; outcomes by
/// tag (the batch's run is tag 0, spare k tag 1 + k).
struct Offers {
    spares: Vec<(Instance, Arc<AtomicBool>)>,
    given: Mutex<usize>,
    outcomes: Mutex<BTreeMap<usize, Outcome>>,
}

impl FollowUps for Offers {
    fn ended(&self, tag: usize, outcome: Outcome) -> prsm::error::Result<Vec<(usize, Instance)>> {
        let mut o = self.outcomes.lock().unwrap();
        assert!(o.insert(tag, outcome).is_none(), "run {tag} ended twice");
        Ok(Vec::new())
    }
    fn spare(&self, rollers: usize, threads: usize, _far_flanks: bool) -> Option<Spare> {
        let mut given = self.given.lock().unwrap();
        let (inst, dropped) = self.spares.get(*given)?.clone();
        assert_eq!(
            (rollers, threads),
            (inst.derived.rollers, inst.derived.threads)
        );
        *given += 1;
        Some(Spare {
            tag: *given,
            inst,
            dropped,
        })
    }
    fn spare_offers(&self) -> u64 {
        1
    }
}

#[test]
fn a_spare_run_gives_its_own_bits_and_a_dropped_one_nothing() {
    let batch = mixed();
    let first = batch[0].clone();
    // The first spare comes with its flag set: its lane drops it after one step.
    let kept = harmonic(Params::default(), (3, 2), 300.0, 6);
    let dropped = kept.clone();
    for e in [
        SimdEngine::new(Precision::F64),
        SimdEngine::new(Precision::F32),
    ] {
        let offers = Offers {
            spares: vec![
                (dropped.clone(), Arc::new(AtomicBool::new(true))),
                (kept.clone(), Arc::new(AtomicBool::new(false))),
            ],
            given: Mutex::new(0),
            outcomes: Mutex::new(BTreeMap::new()),
        };
        let ran = e
            .run_batch_following(
                std::slice::from_ref(&first),
                &offers,
                &|_| {},
                &AtomicBool::new(false),
            )
            .unwrap();
        assert_eq!(ran, Followed::Complete, "{}", e.name());
        assert_eq!(
            *offers.given.lock().unwrap(),
            2,
            "{}: both spares taken",
            e.name()
        );
        let got = offers.outcomes.into_inner().unwrap();
        assert_eq!(
            got.keys().copied().collect::<Vec<_>>(),
            [0, 2],
            "{}: the dropped spare (tag 1) hands back nothing",
            e.name()
        );
        let got: Vec<Outcome> = got.into_values().collect();
        agree(
            e.name(),
            &got,
            &run(&e, &[first.clone(), kept.clone()]),
            0.0,
        );
    }
}

#[test]
fn a_failing_instance_fails_alone_and_cancel_interrupts() {
    let mut batch = mixed();
    batch[2].probe_samples = 1; // below the 2 a probe schedule needs
    let e = SimdEngine::new(Precision::F64);
    let got = run(&e, &batch);
    let want = run(&CpuEngine::default(), &batch);
    assert_eq!(got[2].metrics.status, Status::Failed);
    agree("with a failure", &got, &want, RUN_TOL_F64);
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

/// `PRSM_SIMD_ISA` caps the instruction set by its key, never above what this CPU has, leaves
/// the widest when unset or blank, and a value that keys none is a user error naming it and
/// the keys.
#[test]
fn the_instruction_set_cap_takes_the_keys_and_names_a_bad_value() {
    let widest = Isa::detect();
    assert_eq!(Isa::configured(None).unwrap(), widest);
    assert_eq!(Isa::configured(Some(" ")).unwrap(), widest);
    for isa in Isa::ALL {
        assert_eq!(Isa::parse(isa.key()), Some(isa));
        let upper = format!(" {} ", isa.key().to_uppercase());
        assert_eq!(Isa::configured(Some(&upper)).unwrap(), isa.available());
        assert!(isa.available() <= widest);
    }
    assert_eq!(Isa::configured(Some("baseline")).unwrap(), Isa::Baseline);
    let e = Isa::configured(Some("avx9")).unwrap_err();
    assert!(e.is_user_error(), "{e}");
    let msg = e.to_string();
    for part in [Isa::ENV, "avx9", "baseline, avx2, avx512"] {
        assert!(msg.contains(part), "`{msg}` lacks `{part}`");
    }
}
