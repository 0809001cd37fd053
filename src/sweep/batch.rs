//! A list of a sweep's instances through the stream of batches (src/sweep/schedule/), as the
//! validation and the runner's sampled rows run them.

use super::budget::{BatchClock, Batching};
use super::expand::Plan;
use super::schedule::{run_all, Finished};
use crate::batch::{Engine, Progress, NEVER};
use crate::error::Result;
use crate::simulate::Instance;
use rayon::prelude::*;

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
