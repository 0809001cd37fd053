//! The sweep's stream of batches: every run a sweep needs (first runs, the error check of each
//! cell, the refinement of flagged instances) goes through one queue into the engine's batches,
//! so no run waits in a small batch of its own (issue: idle lanes on mixed workloads).
//!
//! Each round cuts one batch:
//! 1. the runs the last round asked for: the next rung of every refinement ladder, and of every
//!    cell check still going ([`crate::accuracy::Ladder`]);
//! 2. the checks of the cells ahead (up to one batch of instances ahead of the first instance
//!    not yet run), each started as its run at the spec's step and, since a ladder that has not
//!    failed always asks for it next, its run at half the step, in the same batch;
//! 3. first runs of the instances whose cell's step is known, until the batch is full
//!    ([`BatchClock`]): built ahead in windows of instances in instance order, and taken from
//!    each window longest first (predicted steps), so that the long runs and their refinements
//!    share the early rounds and the last round holds the short ones. The engine sorts a
//!    batch by length itself.
//!
//! Once every first run is in a batch, an engine that starts runs while the rest of its batch
//! runs (the lane engines) takes each refinement's next rung in the same batch as soon as the
//! rung before it is back ([`follow`]), so the last batch is not followed by one batch per rung;
//! and lanes left idle there start the rungs a ladder may ask for after the running one
//! ([`spare`]).
//!
//! Finished instances are handed out in instance order: [`Stream::round`] returns the
//! instances that completed the prefix, which the runner appends to `instances.csv`, and
//! apart from them those that finished ahead of the prefix ([`Round::ahead`]), which it
//! commits to `pending.csv` so that an interrupt loses none of them. Positions held from an
//! earlier process ([`Stream::holding`]) are never run: they complete the prefix as soon as
//! it reaches them. A result depends only on its instance and its ladder, never on which
//! batch ran it, so the rows are those of any other schedule, byte for byte.

mod admit;
pub mod check;
mod finished;
mod follow;
mod outcome;
mod spare;

pub use finished::Finished;
pub use spare::SpareCount;

use super::budget::BatchClock;
use super::expand::Plan;
use super::shard::Shard;
use crate::accuracy::{ErrorCheck, Ladder};
use crate::batch::{Engine, Progress};
use crate::error::Result;
use crate::simulate::{Instance, Outcome};
use check::CellStep;
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Instances built ahead at once (in parallel) while a batch is being filled.
const BUILD_WINDOW: usize = 1024;

/// The instances a stream runs, by position.
#[derive(Debug, Clone, Copy)]
pub enum Ids<'a> {
    /// The positions of a shard (ids increase with the position).
    Shard(Shard),
    /// A list of ids, in any order.
    List(&'a [u64]),
}

impl Ids<'_> {
    fn id(&self, pos: u64) -> u64 {
        match self {
            Ids::Shard(s) => s.id(pos),
            Ids::List(v) => v[pos as usize],
        }
    }
}

/// What a run of a batch is for.
#[derive(Debug, Clone, Copy)]
enum Purpose {
    /// The first run of the instance at position `pos`, at its cell's step; `speculative`: at
    /// the spec's step while its cell's check still runs (kept when the check ends there).
    First {
        pos: u64,
        halvings: u32,
        speculative: bool,
    },
    /// The next rung of the refinement of the instance at `pos`.
    Rung { pos: u64 },
    /// The first run of cell `cell`'s check.
    CheckFirst { cell: u64 },
    /// A rung of cell `cell`'s check (the speculative dt/2 of a new check included).
    CheckRung { cell: u64 },
}

/// One run of a batch.
struct Job {
    purpose: Purpose,
    inst: Instance,
}

/// A cell's error check.
enum Cell {
    /// Its ladder is running (`None` until its first run is back).
    Checking {
        ladder: Option<Ladder>,
        draw_free: bool,
    },
    /// Done: its step is known.
    Ready(Box<CellStep>),
}

/// An instance being refined on its own, with the halvings of its cell's step.
struct Refining {
    ladder: Ladder,
    cell_halvings: u32,
}

/// A first run built ahead of its batch.
enum Upcoming {
    /// To run; `speculative`: built at the spec's step while its cell's check runs.
    Run {
        pos: u64,
        inst: Box<Instance>,
        halvings: u32,
        speculative: bool,
    },
    /// Finished without a run: its cell's check instance, or a draw-free copy of it.
    Done { pos: u64, finished: Box<Finished> },
    /// Its cell's check instance (or a draw-free copy of it) while the check runs: done when
    /// the check is.
    Check { pos: u64 },
}

/// What one round did.
#[derive(Debug)]
pub struct Round {
    /// The instances that completed the prefix, in position order (held positions left out).
    pub finished: Vec<Finished>,
    /// Positions the prefix advanced by: `finished` and the held positions among them.
    pub handed: u64,
    /// Instances finished beyond the prefix and not reported before, in position order.
    pub ahead: Vec<Finished>,
    /// Runs in the round's batch, its follow-ups included.
    pub runs: usize,
    /// Predicted instance-steps of the batch, its follow-ups included.
    pub predicted_steps: u64,
    /// Instance-steps of the batch's runs whose outcome the stream took (a dropped spare
    /// run's are not counted).
    pub steps: u64,
    /// Spare runs started on lanes that would otherwise idle ([`spare`]).
    pub spares: SpareCount,
}

/// The scheduler of one run over a set of instance positions (module docs).
pub struct Stream<'a> {
    plan: &'a Plan,
    engine: &'a dyn Engine,
    ids: Ids<'a>,
    end: u64,
    /// Next position to build.
    next: u64,
    /// Next position to hand out.
    commit: u64,
    /// Runs the last round asked for.
    queue: Vec<Job>,
    upcoming: VecDeque<Upcoming>,
    cells: HashMap<u64, Cell>,
    refining: HashMap<u64, Refining>,
    finished: BTreeMap<u64, Finished>,
    /// Draw-free instances of the same point and step as a first run in flight: its copies.
    copies: HashMap<u64, Vec<u64>>,
    /// (point, halvings) of the draw-free first runs in flight → their position.
    sources: HashMap<(u64, u32), u64>,
    /// The other way round.
    source_key: HashMap<u64, (u64, u32)>,
    /// Speculative first runs back before their cell's check ended: (position, outcome).
    parked: Vec<(u64, Outcome)>,
    /// Check instances (and their draw-free copies) passed while their cell's check runs.
    awaiting_check: Vec<u64>,
    /// Speculative first runs run again because their cell's check refined the step.
    pub speculative_reruns: u64,
    /// The per-cell check runs (`error_check = "cell"` on a fixed-step engine).
    cell_check: bool,
    /// Positions finished by an earlier process (`pending.csv`): never built nor run.
    held: BTreeSet<u64>,
    /// Positions in `finished` already reported in [`Round::ahead`].
    reported: BTreeSet<u64>,
}

impl<'a> Stream<'a> {
    /// A stream over positions `start..end` of `ids` (positions before `start` are done).
    pub fn new(plan: &'a Plan, engine: &'a dyn Engine, ids: Ids<'a>, start: u64, end: u64) -> Self {
        Stream {
            plan,
            engine,
            ids,
            end,
            next: start,
            commit: start,
            queue: Vec::new(),
            upcoming: VecDeque::new(),
            cells: HashMap::new(),
            refining: HashMap::new(),
            finished: BTreeMap::new(),
            copies: HashMap::new(),
            sources: HashMap::new(),
            source_key: HashMap::new(),
            parked: Vec::new(),
            awaiting_check: Vec::new(),
            speculative_reruns: 0,
            cell_check: plan.base.error_check == ErrorCheck::Cell && engine.fixed_step(),
            held: BTreeSet::new(),
            reported: BTreeSet::new(),
        }
    }

    /// The stream with positions `held` (at or after its start) taken as finished elsewhere:
    /// they are not run, and the prefix passes them (counted in [`Round::handed`]).
    pub fn holding(mut self, held: BTreeSet<u64>) -> Self {
        self.held = held;
        self
    }

    /// Every position is handed out.
    pub fn is_done(&self) -> bool {
        self.commit >= self.end
    }

    fn draw_free(&self, inst: &Instance) -> bool {
        self.plan.base.clearances_file.is_some() || inst.params.error_sd == 0.0
    }

    fn cell_of(&self, pos: u64) -> u64 {
        self.plan.locate(self.ids.id(pos)).cell
    }

    /// Runs one round (module docs); `None` when `cancel` stopped the engine (nothing of the
    /// round is kept; the stream must not be used further).
    pub fn round(
        &mut self,
        clock: &BatchClock,
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<Option<Round>> {
        let mut jobs = std::mem::take(&mut self.queue);
        let window = clock.window() as u64;
        self.start_checks(window, &mut jobs)?;
        let mut work: u64 = jobs.iter().map(|j| predicted(&j.inst)).sum();
        let mut first_runs = 0u64;
        // Speculative first runs fill the lanes a batch of checks alone would leave idle.
        let fill = clock.lanes_to_fill();
        // With probes, copies and finished instances count toward the batch too: their probe
        // rows are written with the round's, and the batch's probe text is what keeps a Ctrl-C
        // prompt (crate::sweep::budget::PROBE_BATCH_BYTES).
        let count_released = !self.plan.base.probes.is_empty();
        let mut released = 0usize;
        loop {
            if clock.full(jobs.len() + released, work) {
                break;
            }
            let speculate = jobs.len() < fill;
            if self.upcoming.is_empty() && !self.build_ahead(speculate)? {
                break;
            }
            let Some(mut u) = self.upcoming.pop_front() else {
                break;
            };
            if let Upcoming::Run {
                pos,
                speculative: true,
                ..
            } = u
            {
                if !self.still_checking(pos) {
                    // Its cell's check ended since it was built: build it as the check says.
                    u = self.upcoming(pos)?;
                } else if !speculate {
                    self.upcoming.push_front(u);
                    break;
                }
            }
            if let Upcoming::Check { pos } = u {
                if self.still_checking(pos) {
                    self.awaiting_check.push(pos);
                    continue;
                }
                u = self.upcoming(pos)?;
            }
            match u {
                Upcoming::Check { .. } => unreachable!("resolved above"),
                Upcoming::Done { pos, finished } => {
                    self.finished.insert(pos, *finished);
                    released += usize::from(count_released);
                    progress(1);
                }
                Upcoming::Run {
                    pos,
                    inst,
                    halvings,
                    speculative,
                } => {
                    if self.draw_free(&inst) {
                        let key = (self.plan.point_key(self.ids.id(pos)), halvings);
                        if let Some(&src) = self.sources.get(&key) {
                            self.copies.entry(src).or_default().push(pos);
                            released += usize::from(count_released);
                            progress(1);
                            continue;
                        }
                        self.sources.insert(key, pos);
                        self.source_key.insert(pos, key);
                    }
                    work += predicted(&inst);
                    first_runs += 1;
                    jobs.push(Job {
                        purpose: Purpose::First {
                            pos,
                            halvings,
                            speculative,
                        },
                        inst: *inst,
                    });
                }
            }
        }
        let mut runs = jobs.len();
        let mut steps = 0u64;
        let mut spares = SpareCount::default();
        if !jobs.is_empty() {
            // The progress bar counts first runs only; the engine reports every run.
            let seen = AtomicU64::new(0);
            let inc = |n: u64| {
                let before = seen.fetch_add(n, Ordering::Relaxed);
                let add = n.min(first_runs.saturating_sub(before));
                if add > 0 {
                    progress(add);
                }
            };
            let Some(ran) = follow::run(self, jobs, &inc, cancel)? else {
                return Ok(None);
            };
            steps = ran.steps;
            runs += ran.follow_ups;
            spares = ran.spares;
            work += ran.predicted_steps;
        }
        let mut out = Vec::new();
        let start = self.commit;
        loop {
            if let Some(f) = self.finished.remove(&self.commit) {
                self.reported.remove(&self.commit);
                out.push(f);
            } else if !self.held.remove(&self.commit) {
                break;
            }
            self.commit += 1;
        }
        let ahead: Vec<Finished> = self
            .finished
            .iter()
            .filter(|(pos, _)| !self.reported.contains(pos))
            .map(|(_, f)| f.clone())
            .collect();
        self.reported.extend(
            self.finished
                .keys()
                .copied()
                .filter(|p| !self.reported.contains(p))
                .collect::<Vec<_>>(),
        );
        if let (Ids::Shard(_), false) = (self.ids, self.is_done()) {
            // Cells behind the first instance not handed out are never met again.
            let c = self.cell_of(self.commit);
            self.cells.retain(|&k, _| k >= c);
        }
        Ok(Some(Round {
            finished: out,
            handed: self.commit - start,
            ahead,
            runs,
            predicted_steps: work,
            steps,
            spares,
        }))
    }
}

/// The predicted steps of a run (0 for one without a grid, which fails at once).
fn predicted(inst: &Instance) -> u64 {
    inst.expected_steps()
}

/// Every instance of `ids` through a stream of batches cut by `clock`, in the order of `ids`;
/// `None` when `cancel` stopped it.
pub fn run_all(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    clock: &BatchClock,
    progress: Progress<'_>,
    cancel: &AtomicBool,
) -> Result<Option<Vec<Finished>>> {
    let mut s = Stream::new(plan, engine, Ids::List(ids), 0, ids.len() as u64);
    let mut out = Vec::with_capacity(ids.len());
    while !s.is_done() {
        let Some(r) = s.round(clock, progress, cancel)? else {
            return Ok(None);
        };
        out.extend(r.finished);
    }
    Ok(Some(out))
}
