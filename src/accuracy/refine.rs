//! The error check (docs/accuracy.md): a run compared with the same instance at half the step,
//! the step halved again while a metric still moves by more than [`ACCURACY_TARGET`], at most
//! [`MAX_HALVINGS`] times.
//!
//! Per metric, the run at step s has converged when it agrees with the run at s/2. The reported
//! step is the coarsest at which every metric that converges at all has converged; its error
//! estimate per metric is the difference to the run at half that step. A metric that never
//! agrees between successive steps, up to dt/2^MAX_HALVINGS or until its difference stops
//! shrinking ([`STALL_RATIO`]), is `sensitive`: its estimate is the spread measured at the
//! reported step (or between the two finest runs when no metric converged).

use super::compare::Difference;
use super::{ACCURACY_TARGET, MAX_HALVINGS};
use crate::batch::{BatchRun, Engine};
use crate::error::Result;
use crate::observe::Status;
use crate::scenario::ScenarioKind;
use crate::scenario::StepChoice;
use crate::simulate::{Instance, Outcome};
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;

/// One run of one instance at one step.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Instance id.
    pub id: u64,
    /// Step choice of the run.
    pub step: StepChoice,
    /// Its outcome.
    pub outcome: Outcome,
}

/// An instance after the error check.
#[derive(Debug, Clone)]
pub struct Refined {
    /// The run reported: the coarsest converged step (see the module docs).
    pub trial: Trial,
    /// Halvings from the starting step to the reported one.
    pub halvings: u32,
    /// Per metric: the difference between the reported run and the run at half its step (or,
    /// when nothing converged, between the two finest runs); `None` when it ran only once (a
    /// `failed` run, or no halving left).
    pub error: Option<Difference>,
    /// Per metric (same order): whether it converged within [`MAX_HALVINGS`].
    pub converged: Vec<bool>,
}

impl Refined {
    /// Every metric converged.
    pub fn all_converged(&self) -> bool {
        self.converged.iter().all(|&c| c)
    }
}

/// Builds instance `id` at a step choice (a sweep's `Plan::instance_with_step`).
pub type Builder<'a> = &'a (dyn Fn(u64, StepChoice) -> Result<Instance> + Sync);

/// A metric whose difference between successive halvings does not shrink below this fraction
/// of the previous one is not converging (a first-order method halves it; RK4 on a smooth
/// trajectory divides it by 16): when no unconverged metric of an instance converges, its
/// refinement stops early, and what is left is reported sensitive.
pub const STALL_RATIO: f64 = 0.5;

/// The runs of one instance so far, coarsest first: the error check of one instance as a state
/// machine. [`Ladder::next`] names the run it needs, [`Ladder::push`] adds it, and
/// [`Ladder::finish`] reports. [`refine`] drives ladders batch by batch; the sweep scheduler
/// (src/sweep/schedule.rs) drives them inside its stream of batches. Either way a ladder sees
/// the same runs in the same order, so its report does not depend on who drove it.
#[derive(Debug, Clone)]
pub struct Ladder {
    runs: Vec<Trial>,
    /// Most halvings this instance may take.
    limit: u32,
    /// Per metric: the index of the first run that agreed with the next finer one.
    converged_at: Vec<Option<usize>>,
    /// Per metric: the difference of the last pair of runs (NaN before the first pair).
    last_diff: Vec<f64>,
    /// No unconverged metric is converging: halving further would not help.
    stalled: bool,
    scenario: ScenarioKind,
}

impl Ladder {
    /// The ladder of a first run, which may be halved at most `limit` times (at most
    /// [`MAX_HALVINGS`]).
    pub fn new(scenario: ScenarioKind, first: Trial, limit: u32) -> Self {
        let n_metrics = crate::metric::names(scenario).len();
        Ladder {
            runs: vec![first],
            limit: limit.min(MAX_HALVINGS),
            converged_at: vec![None; n_metrics],
            last_diff: vec![f64::NAN; n_metrics],
            stalled: false,
            scenario,
        }
    }

    /// The run the ladder needs next, as (instance id, step), or `None` when it is done: every
    /// metric converged, the refinement stalled, no halving is left, or the last run failed (a
    /// run rejected before its first step is not cured by a smaller step).
    pub fn next(&self) -> Option<(u64, StepChoice)> {
        let last = self.runs.last().expect("a ladder has its first run");
        let open = self.converged_at.iter().any(Option::is_none)
            && !self.stalled
            && self.runs.len() <= self.limit as usize
            && last.outcome.metrics.status != Status::Failed;
        open.then(|| (last.id, last.step.halved()))
    }

    /// The run the ladder would ask for `d` rungs after [`Ladder::next`]'s, if each of them
    /// is needed (`d = 0` is `next`): the same instance at the step halved `d` more times,
    /// within the ladder's halvings. A scheduler may start it ahead; whether the ladder asks
    /// for it depends on the runs before it.
    pub fn ahead(&self, d: u32) -> Option<(u64, StepChoice)> {
        let (id, step) = self.next()?;
        let within = self.runs.len() + d as usize <= self.limit as usize;
        within.then(|| (id, step.refined(d)))
    }

    /// The instance of a run [`Ladder::next`] asked for, as the step check runs it: over the
    /// measuring window of the first run (`Instance::pinned`), so that a harmonic run that
    /// settles itself is compared over the same periods at every step.
    pub fn pin(&self, inst: Instance) -> Instance {
        inst.pinned(&self.runs[0].outcome.metrics)
    }

    /// Adds the run [`Ladder::next`] asked for.
    pub fn push(&mut self, trial: Trial) {
        let k = self.runs.len() - 1;
        let d = Difference::between(
            self.scenario,
            &self.runs[k].outcome.metrics,
            &trial.outcome.metrics,
        );
        let mut converging = false;
        for (m, at) in self.converged_at.iter_mut().enumerate() {
            let e = if d.both_valid {
                d.metrics[m].1
            } else {
                f64::NAN
            };
            if at.is_none() && e <= ACCURACY_TARGET {
                *at = Some(k);
            }
            // Still converging: a first pair, or a difference that at least halves (first
            // order or better). Rounding noise (f32) and impacts do neither.
            let prev = self.last_diff[m];
            let shrinking = prev.is_nan() || e.is_nan() || e <= STALL_RATIO * prev;
            if at.is_none() && shrinking {
                converging = true;
            }
            self.last_diff[m] = e;
        }
        self.stalled = !converging;
        self.runs.push(trial);
    }

    /// The reported run and its error estimate (see the module docs).
    pub fn finish(self) -> Refined {
        report(self.scenario, self)
    }
}

/// Refines every trial (see the module docs), each by at most its number of halvings (at most
/// [`MAX_HALVINGS`]; an instance whose cell was already refined has fewer left, so no run ever
/// goes below dt/2^MAX_HALVINGS of the spec's step); `None` when `cancel` stopped it.
pub fn refine(
    scenario: ScenarioKind,
    engine: &dyn Engine,
    build: Builder<'_>,
    start: Vec<(Trial, u32)>,
    cancel: &AtomicBool,
) -> Result<Option<Vec<Refined>>> {
    let mut ladders: Vec<Ladder> = start
        .into_iter()
        .map(|(t, limit)| Ladder::new(scenario, t, limit))
        .collect();
    loop {
        let next: Vec<(usize, (u64, StepChoice))> = ladders
            .iter()
            .enumerate()
            .filter_map(|(i, l)| l.next().map(|n| (i, n)))
            .collect();
        if next.is_empty() {
            break;
        }
        let insts = next
            .par_iter()
            .map(|&(i, (id, step))| Ok(ladders[i].pin(build(id, step)?)))
            .collect::<Result<Vec<_>>>()?;
        let outs = match engine.run_batch_until(&insts, &|_| {}, cancel)? {
            BatchRun::Complete(v) => v,
            BatchRun::Interrupted => return Ok(None),
        };
        for ((i, (id, step)), outcome) in next.into_iter().zip(outs) {
            ladders[i].push(Trial { id, step, outcome });
        }
    }
    Ok(Some(ladders.into_iter().map(Ladder::finish).collect()))
}

/// The reported run of a ladder and its error estimate.
fn report(scenario: ScenarioKind, mut l: Ladder) -> Refined {
    let finest = l.runs.len() - 1;
    let any_converged = l.converged_at.iter().any(Option::is_some);
    let at = if any_converged {
        l.converged_at.iter().flatten().copied().max().unwrap_or(0)
    } else {
        finest
    };
    let between = |a: usize, b: usize| {
        Difference::between(
            scenario,
            &l.runs[a].outcome.metrics,
            &l.runs[b].outcome.metrics,
        )
    };
    let error = if at < finest {
        Some(between(at, at + 1))
    } else if finest > 0 {
        // Nothing converged: the spread between the two finest runs.
        Some(between(finest, finest - 1))
    } else {
        None
    };
    let converged = l.converged_at.iter().map(Option::is_some).collect();
    let trial = l.runs.swap_remove(at);
    Refined {
        trial,
        halvings: at as u32,
        error,
        converged,
    }
}
