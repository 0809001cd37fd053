//! One batch of a sweep: its instances built from their ids, run on an engine, and re-run at
//! dt/2 where the step check asks (docs/model.md §11). The runner and the validation both run
//! their instances through here.

use super::expand::Plan;
use crate::batch::{BatchRun, Engine, Progress, NEVER};
use crate::error::Result;
use crate::observe::Status;
use crate::scenario::StepChoice;
use crate::simulate::{Instance, Outcome};
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;

/// One finished instance.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Instance id.
    pub id: u64,
    /// Its outcome (after the dt/2 re-run, if there was one).
    pub outcome: Outcome,
    /// Whether the step check re-ran it at dt/2.
    pub rerun: bool,
    /// The step choice of the reported outcome.
    pub step: StepChoice,
}

/// Runs the instances `ids` of `plan` on `engine`, re-running at dt/2 those the step check
/// flags (docs/model.md §11) and, on the fixed-step backends, those whose energy residual marked
/// them diverged: near resonances the fastest (roller) mode can go unstable at the automatic
/// step while the step check stays quiet (once; the re-run's outcome is reported whatever its
/// status). `progress` counts the first runs only.
pub fn run_ids(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    progress: Progress<'_>,
) -> Result<Vec<Finished>> {
    let insts = build(plan, ids)?;
    let fin = run_built(plan, engine, ids, insts, progress, &NEVER)?;
    Ok(fin.expect("a run under a never-set flag completes"))
}

/// The instances `ids` of `plan`, built in parallel.
pub fn build(plan: &Plan, ids: &[u64]) -> Result<Vec<Instance>> {
    ids.par_iter().map(|&id| plan.instance(id)).collect()
}

/// [`run_ids`] of instances already built (`insts[i]` is instance `ids[i]`), stopping early
/// once `cancel` is set: `None` then, and nothing of the batch is kept.
pub fn run_built(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    insts: Vec<Instance>,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Option<Vec<Finished>>> {
    // Where the clearances do not depend on the draw (S_d = 0, or a measured clearances file),
    // every draw of a point is the same instance: run the first one met, copy its outcome.
    let point = |id: u64| id - plan.locate(id).draw;
    let mut first_of: std::collections::HashMap<u64, usize> = Default::default();
    let mut source: Vec<usize> = Vec::with_capacity(ids.len());
    let mut unique: Vec<usize> = Vec::new();
    for (i, (&id, inst)) in ids.iter().zip(&insts).enumerate() {
        let draw_free = plan.base.clearances_file.is_some() || inst.params.error_sd == 0.0;
        let slot = if draw_free {
            *first_of.entry(point(id)).or_insert_with(|| {
                unique.push(i);
                unique.len() - 1
            })
        } else {
            unique.push(i);
            unique.len() - 1
        };
        source.push(slot);
    }
    let outcomes = if unique.len() == insts.len() {
        match engine.run_batch_until(&insts, progress, cancel)? {
            BatchRun::Complete(v) => v,
            BatchRun::Interrupted => return Ok(None),
        }
    } else {
        let run: Vec<Instance> = unique.iter().map(|&i| insts[i].clone()).collect();
        let copies = (insts.len() - run.len()) as u64;
        let out = match engine.run_batch_until(&run, progress, cancel)? {
            BatchRun::Complete(v) => v,
            BatchRun::Interrupted => return Ok(None),
        };
        progress(copies);
        source.iter().map(|&u| out[u].clone()).collect()
    };
    drop(insts);
    let mut fin: Vec<Finished> = ids
        .iter()
        .zip(outcomes)
        .map(|(&id, outcome)| Finished {
            id,
            outcome,
            rerun: false,
            step: plan.base.dt,
        })
        .collect();
    let fixed_step = engine.fixed_step();
    let limited: Vec<usize> = fin
        .iter()
        .enumerate()
        .filter(|(_, f)| match f.outcome.metrics.status {
            Status::StepLimited => true,
            Status::Diverged => fixed_step && f.outcome.metrics.dt.is_finite(),
            _ => false,
        })
        .map(|(i, _)| i)
        .collect();
    if !limited.is_empty() {
        let steps: Vec<StepChoice> = limited
            .iter()
            .map(|&i| StepChoice::Fixed(fin[i].outcome.metrics.dt / 2.0))
            .collect();
        let again = limited
            .par_iter()
            .zip(&steps)
            .map(|(&i, &s)| plan.instance_with_step(fin[i].id, s))
            .collect::<Result<Vec<_>>>()?;
        let outs = match engine.run_batch_until(&again, &|_| {}, cancel)? {
            BatchRun::Complete(v) => v,
            BatchRun::Interrupted => return Ok(None),
        };
        for ((&i, s), o) in limited.iter().zip(steps).zip(outs) {
            fin[i] = Finished {
                id: fin[i].id,
                outcome: o,
                rerun: true,
                step: s,
            };
        }
    }
    Ok(Some(fin))
}
