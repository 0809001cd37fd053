//! A round's batch: each first run and refinement rung is filed as it ends, the cell checks
//! and speculative first runs after the batch, in the order of the batch; an outcome is the
//! same bits either way. On an engine that starts runs while the rest of its batch runs
//! ([`Engine::follows_up`]), once every first run is in a batch, the next rung a run asks for
//! joins the same batch, so a refinement ladder climbs within one batch instead of one rung
//! per batch. Without it, the sweep's last batches held nothing but the top rungs of a few
//! ladders, each bound by its longest run with most lanes idle (docs/performance.md).
//!
//! [`Engine::follows_up`]: crate::batch::Engine::follows_up

use super::{Job, Purpose, Stream};
use crate::batch::{FollowUps, Followed, Progress};
use crate::error::Result;
use crate::simulate::{Instance, Outcome};
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

/// What the batch ran beyond the round's own runs.
pub(super) struct Ran {
    /// Instance-steps of every run, follow-ups included.
    pub steps: u64,
    /// Follow-ups run.
    pub follow_ups: usize,
    /// Their predicted instance-steps.
    pub predicted_steps: u64,
}

struct State<'s, 'a> {
    stream: &'s mut Stream<'a>,
    /// Each run's job by tag, until its outcome is in.
    jobs: Vec<Option<Job>>,
    /// Outcomes filed after the batch, with their tags.
    later: Vec<(usize, Job, Outcome)>,
    ran: Ran,
}

/// The [`FollowUps`] of one round.
struct Batch<'s, 'a>(Mutex<State<'s, 'a>>);

impl FollowUps for Batch<'_, '_> {
    fn ended(&self, tag: usize, outcome: Outcome) -> Result<Vec<(usize, Instance)>> {
        let mut st = self.0.lock().unwrap_or_else(|e| e.into_inner());
        st.ran.steps += outcome.metrics.steps;
        let job = st.jobs[tag].take().expect("a run ends once");
        if !matches!(
            job.purpose,
            Purpose::First {
                speculative: false,
                ..
            } | Purpose::Rung { .. }
        ) {
            st.later.push((tag, job, outcome));
            return Ok(Vec::new());
        }
        // A first run or a rung touches no cell check.
        st.stream.take_outcome(job, outcome, &mut Vec::new())?;
        if !(st.stream.engine.follows_up() && st.stream.first_runs_out()) {
            // A later batch takes the rung: in lockstep, or with first runs to share its
            // lanes; in this one it would run after most of the batch, bound by its own length.
            return Ok(Vec::new());
        }
        let asked = std::mem::take(&mut st.stream.queue);
        let mut runs = Vec::with_capacity(asked.len());
        for job in asked {
            let tag = st.jobs.len();
            st.ran.follow_ups += 1;
            st.ran.predicted_steps += job.inst.expected_steps();
            runs.push((tag, job.inst.clone()));
            st.jobs.push(Some(job));
        }
        Ok(runs)
    }
}

/// Runs `jobs` as one batch (with follow-ups where the engine takes them), then files the
/// outcomes held for after it;
/// `None` when `cancel` stopped the engine.
pub(super) fn run(
    stream: &mut Stream<'_>,
    jobs: Vec<Job>,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Option<Ran>> {
    let engine = stream.engine;
    let insts: Vec<Instance> = jobs.iter().map(|j| j.inst.clone()).collect();
    let batch = Batch(Mutex::new(State {
        stream,
        jobs: jobs.into_iter().map(Some).collect(),
        later: Vec::new(),
        ran: Ran {
            steps: 0,
            follow_ups: 0,
            predicted_steps: 0,
        },
    }));
    if engine.run_batch_following(&insts, &batch, progress, cancel)? == Followed::Interrupted {
        return Ok(None);
    }
    let State {
        stream,
        mut later,
        ran,
        ..
    } = batch.0.into_inner().unwrap_or_else(|e| e.into_inner());
    later.sort_by_key(|&(tag, ..)| tag);
    let mut touched: Vec<u64> = Vec::new();
    for (_, job, outcome) in later {
        stream.take_outcome(job, outcome, &mut touched)?;
    }
    stream.advance_checks(&touched)?;
    stream.unpark()?;
    Ok(Some(ran))
}
