//! Spare runs of the last batch: rungs of a refinement ladder beyond the one running, started
//! on lanes that would otherwise idle ([`crate::batch::FollowUps::spare`]).
//!
//! Once every first run is in a batch, a ladder still climbing holds the batch open one rung at
//! a time, each twice as long as the one before, while the lanes empty around it. A spare run
//! is the rung the ladder would ask for next if the running one does not end it
//! ([`Ladder::ahead`]): the same instance at the same step, built and pinned as the ladder
//! builds it, so it has the bits of the run the ladder would start itself. When the ladder asks
//! for that rung, the spare run becomes it (still running, or with its outcome kept); when the
//! ladder ends without it, the spare run is dropped and never counted. Which runs are spare
//! changes when a rung ends, never what it gives.
//!
//! [`Ladder::ahead`]: crate::accuracy::Ladder::ahead

use super::{Job, Purpose, Stream};
use crate::batch::Spare;
use crate::scenario::StepChoice;
use crate::simulate::{Instance, Outcome};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Spare runs of a batch (or a stream): started, and those that became a rung of their
/// ladder; the others were dropped, and their steps count nowhere.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SpareCount {
    /// Spare runs started.
    pub started: usize,
    /// Spare runs that became a rung.
    pub used: usize,
}

impl std::ops::AddAssign for SpareCount {
    fn add_assign(&mut self, o: SpareCount) {
        self.started += o.started;
        self.used += o.used;
    }
}

/// One spare run of a ladder.
struct Run {
    tag: usize,
    step: StepChoice,
    dropped: Arc<AtomicBool>,
    /// Its outcome, once back before the ladder asked for it.
    outcome: Option<Outcome>,
}

/// The running rung of a ladder, as its spare runs need it.
#[derive(Debug, Clone, Copy)]
struct Rung {
    /// (rollers, threads) of its instance: a spare run goes only to a lane vector of them.
    shape: (usize, usize),
    /// Its instance has a negative clearance (so every spare run of it does).
    interferes: bool,
    /// Its predicted steps.
    steps: u64,
}

/// The spare runs of one batch.
#[derive(Default)]
pub(super) struct Spares {
    /// Per position being refined: its spare runs, shallowest first.
    runs: BTreeMap<u64, Vec<Run>>,
    /// Each position's running rung.
    rungs: HashMap<u64, Rung>,
    /// Positions whose next spare run could not be built: none is offered for them (the rung
    /// fails as the ladder's own run when it is asked for).
    unbuilt: BTreeSet<u64>,
    pub count: SpareCount,
}

/// What a rung the ladder asks for turns out to be.
#[allow(clippy::large_enum_variant)] // one per rung asked for, never stored
pub(super) enum Asked {
    /// A new run to start.
    Start(Job),
    /// The spare run `tag`, still running: its outcome is the rung's.
    Running { tag: usize, job: Job },
    /// A spare run already back: the rung's outcome.
    Back(Job, Outcome),
}

impl Spares {
    /// The rung `job` of the ladder at its position runs: spare runs may follow it.
    pub(super) fn rung_started(&mut self, job: &Job) {
        if let Purpose::Rung { pos } = job.purpose {
            let d = &job.inst.derived;
            let rung = Rung {
                shape: (d.rollers, d.threads),
                interferes: job.inst.interferes(),
                steps: job.inst.expected_steps(),
            };
            self.rungs.insert(pos, rung);
        }
    }

    /// The ladder at the position of `job` asks for the rung `job`: a spare run of that step
    /// if one was started, else a run to start.
    pub(super) fn asked(&mut self, job: Job) -> Asked {
        let Purpose::Rung { pos } = job.purpose else {
            return Asked::Start(job);
        };
        let Some(runs) = self.runs.get_mut(&pos) else {
            return Asked::Start(job);
        };
        if runs.first().is_none_or(|r| r.step != job.inst.step) {
            // Not the rung the spares were built for: none of them is wanted.
            self.drop_pos(pos);
            return Asked::Start(job);
        }
        let r = runs.remove(0);
        if runs.is_empty() {
            self.runs.remove(&pos);
        }
        self.count.used += 1;
        match r.outcome {
            Some(o) => Asked::Back(job, o),
            None => Asked::Running { tag: r.tag, job },
        }
    }

    /// Spare run `tag` ended with `outcome`: kept for its ladder while it is wanted (a run
    /// dropped as it ended is found nowhere, and its outcome goes).
    pub(super) fn ended(&mut self, tag: usize, outcome: Outcome) {
        let mut outcome = Some(outcome);
        for runs in self.runs.values_mut() {
            if let Some(r) = runs.iter_mut().find(|r| r.tag == tag) {
                r.outcome = outcome.take();
                return;
            }
        }
    }

    /// Drops the spare runs of every position no longer refined in `stream`.
    pub(super) fn prune(&mut self, stream: &Stream<'_>) {
        let gone: Vec<u64> = self
            .runs
            .keys()
            .copied()
            .filter(|p| !stream.refining.contains_key(p))
            .collect();
        for pos in gone {
            self.drop_pos(pos);
        }
        self.rungs.retain(|p, _| stream.refining.contains_key(p));
        self.unbuilt.retain(|p| stream.refining.contains_key(p));
    }

    fn drop_pos(&mut self, pos: u64) {
        for r in self.runs.remove(&pos).unwrap_or_default() {
            r.dropped.store(true, Ordering::Relaxed);
        }
    }

    /// The rung to start next as a spare, as (position, depth beyond the running rung): over
    /// the ladders with a running rung that fit `lane` (a shape, and whether the vector takes
    /// the far flanks) when given, the shallowest, then the longest (the one the batch's end
    /// waits for), then the first position; `None` when no ladder has a rung left to give.
    fn pick(
        &self,
        stream: &Stream<'_>,
        lane: Option<((usize, usize), bool)>,
    ) -> Option<(u64, u32)> {
        let mut best: Option<(u32, Reverse<u64>, u64)> = None;
        for (&pos, rung) in &self.rungs {
            let fits =
                lane.is_none_or(|(shape, far)| rung.shape == shape && (far || !rung.interferes));
            if !fits || self.unbuilt.contains(&pos) {
                continue;
            }
            let d = 1 + self.runs.get(&pos).map_or(0, Vec::len) as u32;
            let open = stream
                .refining
                .get(&pos)
                .is_some_and(|r| r.ladder.ahead(d).is_some());
            // Each halving doubles the run.
            let key = (d, Reverse(rung.steps.saturating_mul(1 << d.min(32))), pos);
            if open && best.is_none_or(|b| key < b) {
                best = Some(key);
            }
        }
        best.map(|(d, _, pos)| (pos, d))
    }

    /// Whether some ladder has a rung left to give as a spare run, to any lane.
    pub(super) fn any(&self, stream: &Stream<'_>) -> bool {
        self.pick(stream, None).is_some()
    }

    /// A spare run tagged `tag` for a lane vector of `shape` that takes the far flanks
    /// (`far_flanks`) or not: the instance built as its ladder would build it.
    pub(super) fn start(
        &mut self,
        stream: &Stream<'_>,
        shape: (usize, usize),
        far_flanks: bool,
        tag: usize,
    ) -> Option<Spare> {
        let (pos, d) = self.pick(stream, Some((shape, far_flanks)))?;
        let ladder = &stream.refining[&pos].ladder;
        let (id, step) = ladder.ahead(d).expect("picked");
        let Ok(inst) = stream.plan.instance_with_step(id, step) else {
            self.unbuilt.insert(pos);
            return None;
        };
        let inst: Instance = ladder.pin(inst);
        let dropped = Arc::new(AtomicBool::new(false));
        self.runs.entry(pos).or_default().push(Run {
            tag,
            step,
            dropped: dropped.clone(),
            outcome: None,
        });
        self.count.started += 1;
        Some(Spare { tag, inst, dropped })
    }
}
