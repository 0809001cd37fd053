//! The sweep's stream of batches (src/sweep/schedule.rs): whatever the batches, their sizes,
//! the speculative first runs, the follow-ups within a batch and the order of the ids, every
//! instance's result is the same, byte for byte, and results come back in the order asked for.

use crate::common::engines::Lockstep;
use prsm::batch::{CpuEngine, Engine, Precision, NEVER};
use prsm::simd::SimdEngine;
use prsm::spec::Spec;
use prsm::sweep::budget::{batching, BatchClock, Batching};
use prsm::sweep::schedule::{run_all, Ids, SpareCount, Stream};
use prsm::sweep::{Finished, Plan, Shard};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Six cells (three frequencies, each draw-free without machining error and with it) of three
/// draws, short runs; at the default step factor the checks of the 4 kHz cells refine the step
/// and the others keep it.
const SPEC: &str = r#"
name = "schedule"
scenario = "harmonic"
seed = 5
[solver]
step_factor = 0.5
[harmonic]
load_amplitude = 16000.0
settle_cycles = 3
measure_cycles = 2
[sweep]
mode = "grid"
draws = 3
[sweep.axes]
frequency = [300.0, 1500.0, 4000.0]
error_sd = [0.0, 0.44e-6]
"#;

fn plan(spec: &str) -> Plan {
    Plan::new(&Spec::parse(spec, "schedule", Path::new(".")).unwrap()).unwrap()
}

/// Everything a row is written from, as text (NaN compares equal to itself this way).
fn key(f: &[Finished]) -> Vec<String> {
    f.iter()
        .map(|f| {
            format!(
                "{} {} {:?} {:?} {:?}",
                f.id, f.halvings, f.step, f.outcome, f.error
            )
        })
        .collect()
}

/// A timed clock whose batches hold at least `fill` runs: first runs are speculated on while
/// the cells' checks run.
fn timed(fill: usize) -> BatchClock {
    BatchClock::new(Batching::Timed {
        seconds: 1.0,
        first_steps: 1,
        max_instances: 64,
        min_instances: fill,
    })
}

/// Every position of the whole plan through a stream cut by `clock`; the speculative runs it
/// had to run again.
fn stream(plan: &Plan, e: &dyn Engine, clock: &BatchClock) -> (Vec<Finished>, u64) {
    let (out, reruns, _) = rounds(plan, e, clock);
    (out, reruns)
}

/// [`stream`], with the number of rounds it took.
fn rounds(plan: &Plan, e: &dyn Engine, clock: &BatchClock) -> (Vec<Finished>, u64, usize) {
    let (out, reruns, c) = spared(plan, e, clock);
    (out, reruns, c.rounds)
}

/// What [`spared`] counts besides the results.
struct Counts {
    rounds: usize,
    /// Instance-steps of the runs the stream took.
    steps: u64,
    spares: SpareCount,
}

/// [`rounds`], with the steps and spare runs counted.
fn spared(plan: &Plan, e: &dyn Engine, clock: &BatchClock) -> (Vec<Finished>, u64, Counts) {
    let n = plan.total;
    let mut s = Stream::new(plan, e, Ids::Shard(Shard::default()), 0, n);
    let mut out = Vec::new();
    let mut c = Counts {
        rounds: 0,
        steps: 0,
        spares: SpareCount::default(),
    };
    while !s.is_done() {
        let r = s
            .round(clock, &|_| {}, &AtomicBool::new(false))
            .unwrap()
            .expect("never cancelled");
        out.extend(r.finished);
        c.rounds += 1;
        c.steps += r.steps;
        c.spares += r.spares;
    }
    (out, s.speculative_reruns, c)
}

#[test]
fn every_schedule_gives_the_same_results_in_order() {
    let plan = plan(SPEC);
    let e = CpuEngine::default();
    let ids: Vec<u64> = (0..plan.total).collect();
    let all_at_once = run_all(
        &plan,
        &e,
        &ids,
        &BatchClock::new(Batching::Fixed(ids.len())),
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap()
    .unwrap();
    assert_eq!(
        all_at_once.iter().map(|f| f.id).collect::<Vec<_>>(),
        ids,
        "in the order asked for"
    );
    assert!(
        all_at_once.iter().any(|f| f.halvings > 0),
        "some cell's check refined the step (else this test proves little)"
    );
    assert!(
        all_at_once.iter().any(|f| f.halvings == 0),
        "some cell's check kept the step (else no speculative run is kept)"
    );
    let want = key(&all_at_once);
    for size in [1, 2, 5] {
        let (got, _) = stream(&plan, &e, &BatchClock::new(Batching::Fixed(size)));
        assert_eq!(key(&got), want, "fixed batches of {size}");
    }
    let (got, wasted) = stream(&plan, &e, &timed(24));
    assert_eq!(key(&got), want, "timed batches with speculative runs");
    assert!(
        wasted > 0,
        "a refined cell's speculative runs were run again"
    );

    // Ids in another order come back in that order, with the same results.
    let rev: Vec<u64> = ids.iter().rev().copied().collect();
    let back = run_all(
        &plan,
        &e,
        &rev,
        &BatchClock::new(Batching::Fixed(3)),
        &|_| {},
        &AtomicBool::new(false),
    )
    .unwrap()
    .unwrap();
    let mut fwd = key(&back);
    fwd.reverse();
    assert_eq!(fwd, want, "reversed ids");
}

#[test]
fn refined_first_runs_are_identical_in_any_schedule() {
    // Every instance refined on its own: ladders of first runs cross batch boundaries.
    let plan = plan(&SPEC.replace(
        "step_factor = 0.5",
        "step_factor = 0.5\nerror_check = \"all\"",
    ));
    let e = CpuEngine::default();
    let (want, _) = stream(
        &plan,
        &e,
        &BatchClock::new(Batching::Fixed(plan.total as usize)),
    );
    assert!(want.iter().all(|f| f.error.is_some()), "each one compared");
    for size in [1, 4] {
        let (got, _) = stream(&plan, &e, &BatchClock::new(Batching::Fixed(size)));
        assert_eq!(key(&got), key(&want), "fixed batches of {size}");
    }
}

#[test]
fn the_lane_engines_fill_a_round_of_cell_checks_with_first_runs() {
    let plan = plan(SPEC);
    let lanes = SimdEngine::new(Precision::F32);
    let check = plan.check().unwrap();
    let clock = BatchClock::new(batching(&plan, &check, &lanes, None));
    let mut s = Stream::new(&plan, &lanes, Ids::Shard(Shard::default()), 0, plan.total);
    let first = s.round(&clock, &|_| {}, &NEVER).unwrap().unwrap();
    // Six cells, each checked at dt and dt/2 in the first round (fixed settle); with a
    // fixed batch there was nothing else to run until a check ended, and most lanes idled.
    assert!(
        first.runs > 2 * 6,
        "the first round holds speculative first runs beside the 12 check runs: {} runs",
        first.runs
    );
    let (got, _) = stream(&plan, &lanes, &clock);
    let (want, _) = stream(&plan, &lanes, &BatchClock::new(Batching::Fixed(4)));
    assert_eq!(key(&got), key(&want));
}

#[test]
fn first_runs_go_longest_first() {
    // Frequencies in descending order, so that instance order runs the shortest first: a
    // period of 300 Hz takes 13.3 times the steps of one of 4 kHz at the same step.
    let spec = r#"
name = "longest"
scenario = "harmonic"
[solver]
error_check = "off"
[harmonic]
load_amplitude = 16000.0
settle_cycles = 3
measure_cycles = 2
[sweep]
mode = "grid"
draws = 2
[sweep.axes]
frequency = [4000.0, 1500.0, 300.0]
error_sd = [0.44e-6]
"#;
    let plan = plan(spec);
    let e = CpuEngine::default();
    let mut s = Stream::new(&plan, &e, Ids::Shard(Shard::default()), 0, plan.total);
    let first = s
        .round(&BatchClock::new(Batching::Fixed(2)), &|_| {}, &NEVER)
        .unwrap()
        .unwrap();
    let mut ran: Vec<u64> = first
        .finished
        .iter()
        .chain(&first.ahead)
        .map(|f| f.id)
        .collect();
    ran.sort_unstable();
    assert_eq!(
        ran,
        [4, 5],
        "the first batch holds the two 300 Hz instances"
    );
    let (got, _) = stream(&plan, &e, &BatchClock::new(Batching::Fixed(2)));
    assert_eq!(
        got.iter().map(|f| f.id).collect::<Vec<_>>(),
        (0..plan.total).collect::<Vec<_>>(),
        "handed out in instance order all the same"
    );
}

#[test]
fn refinements_climb_within_the_last_batch_on_the_lanes() {
    let plan = plan(&SPEC.replace(
        "step_factor = 0.5",
        "step_factor = 0.5\nerror_check = \"all\"",
    ));
    let lanes = SimdEngine::new(Precision::F32);
    assert!(lanes.follows_up() && !Lockstep(&lanes).follows_up());
    let n = plan.total as usize;
    for size in [n, n / 2] {
        let clock = BatchClock::new(Batching::Fixed(size));
        let (want, _, lockstep) = rounds(&plan, &Lockstep(&lanes), &clock);
        let (got, _, followed) = rounds(&plan, &lanes, &clock);
        assert_eq!(key(&got), key(&want), "batches of {size}");
        // Without follow-ups, a ladder takes a batch per rung after its first run's; with
        // them, the ladders of the last first runs climb within their batch.
        if size == n {
            assert!(lockstep >= 3, "one batch of {size}: {lockstep} rounds");
            assert_eq!(followed, 1, "one batch of {size}");
        } else {
            assert!(
                followed < lockstep,
                "batches of {size}: {followed} rounds against {lockstep}"
            );
        }
    }
}

#[test]
fn spare_rungs_on_idle_lanes_have_the_bits_of_the_rungs_their_ladders_ask_for() {
    // Two instances, each refined on its own, in one batch: one worker (two runs fill no
    // vector), whose idle lanes take the rungs beyond the running one as soon as a ladder
    // starts. The 1500 Hz ladder reports dt/2 (it asks for dt/4 but not dt/8), the 4 kHz
    // one dt/4.
    let spec = SPEC
        .replace(
            "step_factor = 0.5",
            "step_factor = 0.5\nerror_check = \"all\"",
        )
        .replace("draws = 3", "draws = 1")
        .replace("[300.0, 1500.0, 4000.0]", "[1500.0, 4000.0]")
        .replace("[0.0, 0.44e-6]", "[0.44e-6]");
    let plan = plan(&spec);
    assert_eq!(plan.total, 2);
    let clock = BatchClock::new(Batching::Fixed(2));
    for lanes in [
        SimdEngine::new(Precision::F32),
        SimdEngine::new(Precision::F64),
    ] {
        let name = lanes.name();
        let (want, _, lockstep) = spared(&plan, &Lockstep(&lanes), &clock);
        let (got, _, c) = spared(&plan, &lanes, &clock);
        assert_eq!(key(&got), key(&want), "{name}");
        // The same runs taken, so the same steps: a dropped spare run's count nowhere.
        assert_eq!(c.steps, lockstep.steps, "{name}: instance-steps");
        let SpareCount { started, used } = c.spares;
        let halvings: Vec<u32> = want.iter().map(|f| f.halvings).collect();
        assert_eq!(
            halvings,
            [1, 2],
            "{name}: the ladders this test is built on"
        );
        assert!(
            used > 0,
            "{name}: a spare run became a rung ({started} started)"
        );
        assert!(
            started > used,
            "{name}: a spare run no ladder asked for was dropped ({started} started, {used} used)"
        );
    }
}

#[test]
fn a_cancelled_round_keeps_nothing() {
    let plan = plan(SPEC);
    let e = CpuEngine::default();
    let mut s = Stream::new(&plan, &e, Ids::Shard(Shard::default()), 0, plan.total);
    let r = s
        .round(&timed(24), &|_| {}, &AtomicBool::new(true))
        .unwrap();
    assert!(r.is_none(), "a set flag cancels the round");
}
