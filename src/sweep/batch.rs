//! One batch of a sweep: its instances run on an engine at their cell's step, then refined
//! where the error check or the step check asks (docs/accuracy.md, docs/model.md §11). The
//! runner and the validation both run their instances through here.

use super::check::CellSteps;
use super::expand::Plan;
use crate::accuracy::{refine, Difference, ErrorCheck, Refined, Trial, MAX_HALVINGS};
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
    /// Its outcome at the reported step.
    pub outcome: Outcome,
    /// Times the spec's step was halved for the reported run.
    pub halvings: u32,
    /// The step choice of the reported outcome.
    pub step: StepChoice,
    /// The error check's comparison with the run at half the reported step, if it made one.
    pub error: Option<Difference>,
}

impl Finished {
    /// The instance after the error check: `cell_halvings` of its cell plus its own.
    pub fn refined(r: Refined, cell_halvings: u32) -> Finished {
        Finished {
            id: r.trial.id,
            outcome: r.trial.outcome,
            halvings: cell_halvings + r.halvings,
            step: r.trial.step,
            error: r.error,
        }
    }
}

/// Runs the instances `ids` of `plan` on `engine` as a sweep does (every cell at the step its
/// error check found, the flagged instances refined). `progress` counts the first runs only.
pub fn run_ids(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    progress: Progress<'_>,
) -> Result<Vec<Finished>> {
    let mut steps = CellSteps::new(plan, engine);
    let prepared = steps.prepare(ids, &NEVER)?;
    debug_assert!(
        prepared.is_some(),
        "a check under a never-set flag completes"
    );
    let work = steps.work(ids)?;
    let fin = run_built(plan, engine, work, progress, &NEVER)?;
    Ok(fin.expect("a run under a never-set flag completes"))
}

/// The instances `ids` of `plan` at the spec's step, built in parallel.
pub fn build(plan: &Plan, ids: &[u64]) -> Result<Vec<Instance>> {
    ids.par_iter().map(|&id| plan.instance(id)).collect()
}

/// An instance of a batch: either still to run (built, at its cell's step) or already
/// finished by its cell's error check.
#[derive(Debug, Clone)]
pub enum Work {
    /// To run.
    Run {
        /// Instance id.
        id: u64,
        /// The instance, at its cell's step.
        inst: Box<Instance>,
        /// Halvings of its cell's step.
        cell_halvings: u32,
    },
    /// The cell's check instance, finished by the error check.
    Done(Box<Finished>),
}

impl Work {
    /// Instance id.
    pub fn id(&self) -> u64 {
        match self {
            Work::Run { id, .. } => *id,
            Work::Done(f) => f.id,
        }
    }
    /// Predicted steps of the run still to do (0 for a finished one or one without a grid).
    pub fn steps(&self) -> u64 {
        match self {
            Work::Run { inst, .. } => inst.grid().map_or(0, |g| g.steps),
            Work::Done(_) => 0,
        }
    }
}

/// Whether a first run must be refined on its own: every run with `error_check = "all"`; else a
/// run the step check flagged, and on the fixed-step backends one whose energy residual marked
/// it diverged (near resonances the fastest mode can go unstable at the step while the
/// penetrations stay below 2 δ*). A `failed` run is never refined: a smaller step cannot cure it.
fn needs_refinement(check: ErrorCheck, fixed_step: bool, o: &Outcome) -> bool {
    if !fixed_step {
        return false;
    }
    match o.metrics.status {
        Status::Failed => false,
        Status::StepLimited => true,
        Status::Diverged => o.metrics.dt.is_finite() || check == ErrorCheck::All,
        _ => check == ErrorCheck::All,
    }
}

/// Runs a batch (in id order), stopping early once `cancel` is set: `None` then, and nothing of
/// the batch is kept.
pub fn run_built(
    plan: &Plan,
    engine: &dyn Engine,
    work: Vec<Work>,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Option<Vec<Finished>>> {
    let mut slots: Vec<Option<Finished>> = vec![None; work.len()];
    let mut to_run: Vec<(usize, u64, Instance, u32)> = Vec::new();
    let mut done = 0u64;
    for (i, w) in work.into_iter().enumerate() {
        match w {
            Work::Done(f) => {
                slots[i] = Some(*f);
                done += 1;
            }
            Work::Run {
                id,
                inst,
                cell_halvings,
            } => to_run.push((i, id, *inst, cell_halvings)),
        }
    }
    if done > 0 {
        progress(done);
    }
    // Where the clearances do not depend on the draw (S_d = 0, or a measured clearances file),
    // every draw of a point is the same instance: run the first one met, copy its outcome.
    let point = |id: u64| plan.point_key(id);
    let mut first_of: std::collections::HashMap<(u64, u32), usize> = Default::default();
    let mut source: Vec<usize> = Vec::with_capacity(to_run.len());
    let mut unique: Vec<usize> = Vec::new();
    for (k, (_, id, inst, h)) in to_run.iter().enumerate() {
        let draw_free = plan.base.clearances_file.is_some() || inst.params.error_sd == 0.0;
        let slot = if draw_free {
            *first_of.entry((point(*id), *h)).or_insert_with(|| {
                unique.push(k);
                unique.len() - 1
            })
        } else {
            unique.push(k);
            unique.len() - 1
        };
        source.push(slot);
    }
    let run: Vec<Instance> = unique.iter().map(|&k| to_run[k].2.clone()).collect();
    let outs = match engine.run_batch_until(&run, progress, cancel)? {
        BatchRun::Complete(v) => v,
        BatchRun::Interrupted => return Ok(None),
    };
    drop(run);
    progress((to_run.len() - unique.len()) as u64);
    // Refine the unique runs that need it, then copy to the draws that share them.
    let check = plan.base.error_check;
    let fixed_step = engine.fixed_step();
    let flagged: Vec<usize> = (0..unique.len())
        .filter(|&u| {
            to_run[unique[u]].3 < MAX_HALVINGS && needs_refinement(check, fixed_step, &outs[u])
        })
        .collect();
    let mut finished: Vec<Finished> = unique
        .iter()
        .zip(outs)
        .map(|(&k, outcome)| Finished {
            id: to_run[k].1,
            outcome,
            halvings: to_run[k].3,
            step: to_run[k].2.step,
            error: None,
        })
        .collect();
    if !flagged.is_empty() {
        let start: Vec<(Trial, u32)> = flagged
            .iter()
            .map(|&u| {
                let t = Trial {
                    id: finished[u].id,
                    step: finished[u].step,
                    outcome: finished[u].outcome.clone(),
                };
                (t, MAX_HALVINGS.saturating_sub(finished[u].halvings))
            })
            .collect();
        let build_one = |id: u64, s: StepChoice| plan.instance_with_step(id, s);
        let Some(refined) = refine(plan.base.scenario, engine, &build_one, start, cancel)? else {
            return Ok(None);
        };
        for (&u, r) in flagged.iter().zip(refined) {
            let h = finished[u].halvings;
            finished[u] = Finished::refined(r, h);
        }
    }
    for ((i, id, _, _), &u) in to_run.iter().zip(&source) {
        let mut f = finished[u].clone();
        f.id = *id;
        slots[*i] = Some(f);
    }
    Ok(Some(
        slots
            .into_iter()
            .map(|s| s.expect("every slot of the batch is filled"))
            .collect(),
    ))
}
