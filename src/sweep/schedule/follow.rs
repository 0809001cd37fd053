//! A round's batch: each first run and refinement rung is filed as it ends, the cell checks
//! and speculative first runs after the batch, in the order of the batch; an outcome is the
//! same bits either way. On an engine that starts runs while the rest of its batch runs
//! ([`Engine::follows_up`]), once every first run is in a batch, the next rung a run asks for
//! joins the same batch, so a refinement ladder climbs within one batch instead of one rung
//! per batch. Without it, the sweep's last batches held nothing but the top rungs of a few
//! ladders, each bound by its longest run with most lanes idle (docs/performance.md). Lanes
//! that idle there all the same take spare rungs ([`super::spare`]).
//!
//! [`Engine::follows_up`]: crate::batch::Engine::follows_up

use super::spare::{Asked, SpareCount, Spares};
use super::{Job, Purpose, Stream};
use crate::batch::{FollowUps, Followed, Progress, Spare};
use crate::error::Result;
use crate::simulate::{Instance, Outcome};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

/// What the batch ran beyond the round's own runs.
pub(super) struct Ran {
    /// Instance-steps of every run whose outcome the stream took, follow-ups included (a
    /// dropped spare run's are not).
    pub steps: u64,
    /// Follow-ups run (spare runs that became a rung included).
    pub follow_ups: usize,
    /// Their predicted instance-steps.
    pub predicted_steps: u64,
    /// Spare runs ([`super::spare`]).
    pub spares: SpareCount,
}

/// A run of the batch by its tag.
#[allow(clippy::large_enum_variant)] // one per run of a batch, as an Option<Job> would be
enum Slot {
    /// Its outcome is not in yet.
    Run(Job),
    /// A spare run no ladder has asked for yet.
    Spare,
    /// Its outcome is in (or, for a spare run, was kept or dropped).
    Done,
}

struct State<'s, 'a> {
    stream: &'s mut Stream<'a>,
    jobs: Vec<Slot>,
    /// Outcomes filed after the batch, with their tags.
    later: Vec<(usize, Job, Outcome)>,
    ran: Ran,
    spares: Spares,
}

impl State<'_, '_> {
    /// Whether runs the stream asks for join this batch: on an engine that starts runs while
    /// the rest of its batch runs, once every first run is in a batch. Else a later batch
    /// takes them: in lockstep, or with first runs to share its lanes; in this one a rung
    /// would run after most of the batch, bound by its own length.
    fn following(&self) -> bool {
        self.stream.engine.follows_up() && self.stream.first_runs_out()
    }

    /// Whether a spare run may be given now, to some lane.
    fn spare_on_offer(&self) -> bool {
        self.following() && self.spares.any(self.stream)
    }
}

/// The [`FollowUps`] of one round.
struct Batch<'s, 'a> {
    state: Mutex<State<'s, 'a>>,
    /// [`FollowUps::spare_offers`]: moved by every change after which a spare run may be on
    /// offer ([`State::spare_on_offer`]), read without the lock.
    offers: AtomicU64,
}

impl<'s, 'a> Batch<'s, 'a> {
    fn lock(&self) -> std::sync::MutexGuard<'_, State<'s, 'a>> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// `st` changed: idle lanes ask for a spare run again if one may be on offer.
    fn offer(&self, st: &State<'_, '_>) {
        if st.spare_on_offer() {
            self.offers.fetch_add(1, Ordering::AcqRel);
        }
    }
}

impl FollowUps for Batch<'_, '_> {
    fn ended(&self, tag: usize, outcome: Outcome) -> Result<Vec<(usize, Instance)>> {
        let mut guard = self.lock();
        let st = &mut *guard;
        let job = match std::mem::replace(&mut st.jobs[tag], Slot::Done) {
            Slot::Run(job) => job,
            Slot::Spare => {
                // Kept for its ladder; or dropped as it ended, and not counted.
                st.spares.ended(tag, outcome);
                return Ok(Vec::new());
            }
            Slot::Done => unreachable!("a run ends once"),
        };
        st.ran.steps += outcome.metrics.steps;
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
        if !st.following() {
            return Ok(Vec::new());
        }
        let mut runs = Vec::new();
        loop {
            let asked = std::mem::take(&mut st.stream.queue);
            if asked.is_empty() {
                break;
            }
            for job in asked {
                st.ran.follow_ups += 1;
                st.ran.predicted_steps += job.inst.expected_steps();
                st.spares.rung_started(&job);
                match st.spares.asked(job) {
                    Asked::Start(job) => {
                        runs.push((st.jobs.len(), job.inst.clone()));
                        st.jobs.push(Slot::Run(job));
                    }
                    Asked::Running { tag, job } => st.jobs[tag] = Slot::Run(job),
                    Asked::Back(job, outcome) => {
                        st.ran.steps += outcome.metrics.steps;
                        st.stream.take_outcome(job, outcome, &mut Vec::new())?;
                    }
                }
            }
        }
        st.spares.prune(st.stream);
        self.offer(st);
        Ok(runs)
    }

    fn spare(&self, rollers: usize, threads: usize, far_flanks: bool) -> Option<Spare> {
        let mut guard = self.lock();
        let st = &mut *guard;
        if !st.following() {
            return None;
        }
        let tag = st.jobs.len();
        let spare = st
            .spares
            .start(st.stream, (rollers, threads), far_flanks, tag)?;
        st.jobs.push(Slot::Spare);
        // The ladder's next rung deeper may be on offer now.
        self.offer(st);
        Some(spare)
    }

    fn spare_offers(&self) -> u64 {
        self.offers.load(Ordering::Acquire)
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
    let mut spares = Spares::default();
    for job in &jobs {
        spares.rung_started(job);
    }
    let batch = Batch {
        state: Mutex::new(State {
            stream,
            jobs: jobs.into_iter().map(Slot::Run).collect(),
            later: Vec::new(),
            ran: Ran {
                steps: 0,
                follow_ups: 0,
                predicted_steps: 0,
                spares: SpareCount::default(),
            },
            spares,
        }),
        // Asked once per kind of lane at first: the rungs this batch starts with may have
        // spares from the start.
        offers: AtomicU64::new(1),
    };
    if engine.run_batch_following(&insts, &batch, progress, cancel)? == Followed::Interrupted {
        return Ok(None);
    }
    let State {
        stream,
        mut later,
        mut ran,
        spares,
        ..
    } = batch.state.into_inner().unwrap_or_else(|e| e.into_inner());
    ran.spares = spares.count;
    later.sort_by_key(|&(tag, ..)| tag);
    let mut touched: Vec<u64> = Vec::new();
    for (_, job, outcome) in later {
        stream.take_outcome(job, outcome, &mut touched)?;
    }
    stream.advance_checks(&touched)?;
    stream.unpark()?;
    Ok(Some(ran))
}
