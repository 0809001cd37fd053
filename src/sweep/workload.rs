//! A sweep's work without its files: a plan run through the stream of batches exactly as
//! `prsm run` runs it (the engine's own batching, the error check, the refinements), timed.
//! `prsm bench` measures its heterogeneous workload this way, so the figure it reports is the
//! scheduler's, not an idealised batch's.

use super::budget::{batching, BatchClock};
use super::expand::Plan;
use super::schedule::{Ids, SpareCount, Stream};
use super::shard::Shard;
use crate::batch::{Engine, NEVER};
use crate::error::Result;
use crate::spec::Spec;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// The shipped Monte Carlo preset (`sweeps/montecarlo.toml`): frequency 100–1000 Hz, load
/// 2–16 kN, clearance and machining error drawn by Latin hypercube, so instance lengths
/// differ about 14-fold.
pub const MONTECARLO_PRESET: &str = include_str!("../../sweeps/montecarlo.toml");

/// The Monte Carlo preset with `samples` samples.
pub fn montecarlo(samples: u64) -> Result<Plan> {
    let text =
        MONTECARLO_PRESET.replace("samples = 4000", &format!("samples = {}", samples.max(1)));
    Plan::new(&Spec::parse(&text, "montecarlo", Path::new("."))?)
}

/// What a timed stream did.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamRun {
    /// Instances finished.
    pub instances: u64,
    /// Batches (engine calls).
    pub batches: u64,
    /// Runs in them: first runs, check runs, refinements, speculative runs made again.
    pub runs: u64,
    /// Instance-steps of every run the stream took (a dropped spare run's are not counted).
    pub engine_steps: u64,
    /// Instance-steps of the reported runs (one per instance).
    pub reported_steps: u64,
    /// Speculative first runs made again at their cell's refined step.
    pub speculative_reruns: u64,
    /// Spare rungs started on idle lanes, and those a ladder then used (manifest.json's
    /// `timings.spare_runs` and `spare_runs_used`).
    pub spares: SpareCount,
    /// Instances whose reported run ended `ok`.
    pub ok: u64,
    /// Steps of the longest reported run.
    pub longest: u64,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Has `engine` do, before a timed [`run_stream`] of `plan`, the one-off work the run would
/// start with (compiling every GPU kernel variant its instances need: [`Engine::warm_up`]).
pub fn warm_up(plan: &Plan, engine: &dyn Engine) -> Result<()> {
    let insts = (0..plan.total)
        .into_par_iter()
        .map(|id| plan.instance(id))
        .collect::<Result<Vec<_>>>()?;
    engine.warm_up(&insts)
}

/// Runs every instance of `plan` through a stream batched as a sweep on `engine` is.
pub fn run_stream(plan: &Plan, engine: &dyn Engine) -> Result<StreamRun> {
    let check = plan.check()?;
    let mut clock = BatchClock::new(batching(plan, &check, engine, None));
    let mut s = Stream::new(plan, engine, Ids::Shard(Shard::default()), 0, plan.total);
    let mut run = StreamRun {
        instances: 0,
        batches: 0,
        runs: 0,
        engine_steps: 0,
        reported_steps: 0,
        speculative_reruns: 0,
        spares: SpareCount::default(),
        ok: 0,
        longest: 0,
        wall_s: 0.0,
    };
    let t0 = Instant::now();
    while !s.is_done() {
        let t = Instant::now();
        let r = s
            .round(&clock, &|_| {}, &NEVER)?
            .expect("a stream under a never-set flag completes");
        clock.observe(r.predicted_steps, t.elapsed().as_secs_f64());
        run.instances += r.finished.len() as u64;
        for f in &r.finished {
            let m = &f.outcome.metrics;
            run.reported_steps += m.steps;
            run.longest = run.longest.max(m.steps);
            run.ok += u64::from(m.status == crate::observe::Status::Ok);
        }
        run.batches += 1;
        run.runs += r.runs as u64;
        run.engine_steps += r.steps;
        run.spares += r.spares;
    }
    run.wall_s = t0.elapsed().as_secs_f64();
    run.speculative_reruns = s.speculative_reruns;
    Ok(run)
}
