//! A finished instance of a sweep, and the rule for which first runs are refined on their own
//! (docs/accuracy.md, docs/model.md §11). The runner and the validation both run their
//! instances through the stream of src/sweep/schedule.rs.

use super::budget::{BatchClock, Batching};
use super::expand::Plan;
use super::schedule::run_all;
use crate::accuracy::{Difference, ErrorCheck, Refined};
use crate::batch::{Engine, Progress, NEVER};
use crate::error::Result;
use crate::observe::Status;
use crate::scenario::StepChoice;
use crate::simulate::{Instance, Outcome};
use rayon::prelude::*;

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
/// error check found, the flagged instances refined), in one stream of batches of all of them.
/// `progress` counts the first runs only.
pub fn run_ids(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    progress: Progress<'_>,
) -> Result<Vec<Finished>> {
    let clock = BatchClock::new(Batching::Fixed(ids.len().max(1)));
    let fin = run_all(plan, engine, ids, &clock, progress, &NEVER)?;
    Ok(fin.expect("a run under a never-set flag completes"))
}

/// The instances `ids` of `plan` at the spec's step, built in parallel.
pub fn build(plan: &Plan, ids: &[u64]) -> Result<Vec<Instance>> {
    ids.par_iter().map(|&id| plan.instance(id)).collect()
}

/// Whether a first run must be refined on its own: every run with `error_check = "all"`; else a
/// run the step check flagged, and on the fixed-step backends one whose energy residual marked
/// it diverged (near resonances the fastest mode can go unstable at the step while the
/// penetrations stay below 2 δ*). A `failed` run is never refined: a smaller step cannot cure it.
pub(super) fn needs_refinement(check: ErrorCheck, fixed_step: bool, o: &Outcome) -> bool {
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
