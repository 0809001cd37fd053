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
//! 3. first runs, in instance order, of the instances whose cell's step is known, until the
//!    batch is full ([`BatchClock`]): the engine sorts a batch by length itself.
//!
//! Finished instances are handed out in instance order only: [`Stream::round`] returns the
//! instances that completed the prefix, which the runner appends and commits. A result
//! depends only on its instance and its ladder, never on which batch ran it, so the rows are
//! those of any other schedule, byte for byte.

use super::batch::{needs_refinement, Finished};
use super::budget::BatchClock;
use super::check::{check_id, CellStep};
use super::expand::Plan;
use super::shard::Shard;
use crate::accuracy::{ErrorCheck, Ladder, Trial, MAX_HALVINGS};
use crate::batch::{BatchRun, Engine, Progress};
use crate::error::Result;
use crate::scenario::StepChoice;
use crate::simulate::{Instance, Outcome};
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap, VecDeque};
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
    Ready(CellStep),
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
    /// The instances that completed the prefix, in position order.
    pub finished: Vec<Finished>,
    /// Runs in the round's batch.
    pub runs: usize,
    /// Predicted instance-steps of the batch.
    pub predicted_steps: u64,
    /// Instance-steps the engine took (every run of the batch).
    pub steps: u64,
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
        }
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

    /// Starts the checks of the cells of positions `next..next + window` not met yet.
    fn start_checks(&mut self, window: u64, jobs: &mut Vec<Job>) -> Result<()> {
        if !self.cell_check {
            return Ok(());
        }
        let to = self.next.saturating_add(window).min(self.end);
        let mut new_cells: Vec<u64> = Vec::new();
        let mut last = None;
        for pos in self.next..to {
            let c = self.cell_of(pos);
            if last != Some(c) && !self.cells.contains_key(&c) && !new_cells.contains(&c) {
                new_cells.push(c);
            }
            last = Some(c);
        }
        let plan = self.plan;
        let base = plan.base.dt;
        let built = new_cells
            .par_iter()
            .map(|&c| {
                let id = check_id(plan, c);
                Ok((
                    c,
                    plan.instance_with_step(id, base)?,
                    (MAX_HALVINGS > 0)
                        .then(|| plan.instance_with_step(id, base.halved()))
                        .transpose()?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        for (cell, first, half) in built {
            let draw_free = self.draw_free(&first);
            self.cells.insert(
                cell,
                Cell::Checking {
                    ladder: None,
                    draw_free,
                },
            );
            jobs.push(Job {
                purpose: Purpose::CheckFirst { cell },
                inst: first,
            });
            if let Some(inst) = half {
                jobs.push(Job {
                    purpose: Purpose::CheckRung { cell },
                    inst,
                });
            }
        }
        Ok(())
    }

    /// Whether position `pos` may be built ahead: its cell's step is known, or, with
    /// `speculate`, its cell's check runs.
    fn buildable(&self, pos: u64, speculate: bool) -> bool {
        if !self.cell_check {
            return true;
        }
        match self.cells.get(&self.cell_of(pos)) {
            Some(Cell::Ready(_)) => true,
            Some(Cell::Checking { .. }) => speculate,
            None => false,
        }
    }

    /// The first run of position `pos` as its cell's step asks, or its copy of the check.
    fn upcoming(&self, pos: u64) -> Result<Upcoming> {
        let plan = self.plan;
        let id = self.ids.id(pos);
        let cs = if self.cell_check {
            match self.cells.get(&plan.locate(id).cell) {
                Some(Cell::Ready(cs)) => Some(cs),
                Some(Cell::Checking { draw_free, .. }) => {
                    let check = check_id(plan, plan.locate(id).cell);
                    if id == check || (*draw_free && plan.point_key(id) == check) {
                        return Ok(Upcoming::Check { pos });
                    }
                    // Speculative: at the spec's step.
                    return Ok(Upcoming::Run {
                        pos,
                        inst: Box::new(plan.instance(id)?),
                        halvings: 0,
                        speculative: true,
                    });
                }
                None => unreachable!("only the positions of met cells are built"),
            }
        } else {
            None
        };
        let Some(cs) = cs else {
            return Ok(Upcoming::Run {
                pos,
                inst: Box::new(plan.instance(id)?),
                halvings: 0,
                speculative: false,
            });
        };
        let same_point = plan.point_key(id) == cs.check.id;
        if id == cs.check.id || (same_point && cs.draw_free) {
            let mut f = cs.check.clone();
            f.id = id;
            return Ok(Upcoming::Done {
                pos,
                finished: Box::new(f),
            });
        }
        let step = plan.base.dt.refined(cs.halvings);
        Ok(Upcoming::Run {
            pos,
            inst: Box::new(plan.instance_with_step(id, step)?),
            halvings: cs.halvings,
            speculative: false,
        })
    }

    /// Builds the next window of first runs (see [`Stream::buildable`]); false when none
    /// could be.
    fn build_ahead(&mut self, speculate: bool) -> Result<bool> {
        let mut poss = Vec::new();
        while self.next < self.end && poss.len() < BUILD_WINDOW {
            if !self.buildable(self.next, speculate) {
                break;
            }
            poss.push(self.next);
            self.next += 1;
        }
        if poss.is_empty() {
            return Ok(false);
        }
        let built = poss
            .par_iter()
            .map(|&pos| self.upcoming(pos))
            .collect::<Result<Vec<_>>>()?;
        self.upcoming.extend(built);
        Ok(true)
    }

    /// Whether a speculative first run built ahead still waits for its cell's check.
    fn still_checking(&self, pos: u64) -> bool {
        !matches!(self.cells.get(&self.cell_of(pos)), Some(Cell::Ready(_)))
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
        loop {
            if clock.full(jobs.len(), work) {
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
        let runs = jobs.len();
        let mut steps = 0u64;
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
            let insts: Vec<Instance> = jobs.iter().map(|j| j.inst.clone()).collect();
            let outs = match self.engine.run_batch_until(&insts, &inc, cancel)? {
                BatchRun::Complete(v) => v,
                BatchRun::Interrupted => return Ok(None),
            };
            drop(insts);
            steps = outs.iter().map(|o| o.metrics.steps).sum();
            let mut touched: Vec<u64> = Vec::new();
            for (job, outcome) in jobs.into_iter().zip(outs) {
                self.take_outcome(job, outcome, &mut touched)?;
            }
            self.advance_checks(&touched)?;
            self.unpark()?;
        }
        let mut out = Vec::new();
        while let Some(f) = self.finished.remove(&self.commit) {
            out.push(f);
            self.commit += 1;
        }
        if let (Ids::Shard(_), false) = (self.ids, self.is_done()) {
            // Cells behind the first instance not handed out are never met again.
            let c = self.cell_of(self.commit);
            self.cells.retain(|&k, _| k >= c);
        }
        Ok(Some(Round {
            finished: out,
            runs,
            predicted_steps: work,
            steps,
        }))
    }

    /// Files one run's outcome with its purpose; `touched` collects the cells whose check
    /// moved.
    fn take_outcome(&mut self, job: Job, outcome: Outcome, touched: &mut Vec<u64>) -> Result<()> {
        let step = job.inst.step;
        let scenario = self.plan.base.scenario;
        match job.purpose {
            Purpose::CheckFirst { cell } => {
                let id = check_id(self.plan, cell);
                if let Some(Cell::Checking { ladder, .. }) = self.cells.get_mut(&cell) {
                    *ladder = Some(Ladder::new(
                        scenario,
                        Trial { id, step, outcome },
                        MAX_HALVINGS,
                    ));
                }
                touched.push(cell);
            }
            Purpose::CheckRung { cell } => {
                if let Some(Cell::Checking {
                    ladder: Some(l), ..
                }) = self.cells.get_mut(&cell)
                {
                    // A speculative dt/2 the ladder does not want (its first run failed) is
                    // dropped.
                    if let Some((id, s)) = l.next().filter(|&(_, s)| s == step) {
                        l.push(Trial {
                            id,
                            step: s,
                            outcome,
                        });
                    }
                }
                touched.push(cell);
            }
            Purpose::First {
                pos,
                speculative: true,
                ..
            } => self.parked.push((pos, outcome)),
            Purpose::First { pos, halvings, .. } => self.first_run(pos, halvings, step, outcome)?,
            Purpose::Rung { pos } => {
                let r = self.refining.get_mut(&pos).expect("a rung has its ladder");
                let id = self.ids.id(pos);
                r.ladder.push(Trial { id, step, outcome });
                self.next_rung(pos)?;
            }
        }
        Ok(())
    }

    /// Takes the speculative first runs whose cell's check has ended: kept where the check
    /// ended at the spec's step (the same instance at the same step: the same outcome), run
    /// again at the check's step where it did not.
    fn unpark(&mut self) -> Result<()> {
        let waiting = std::mem::take(&mut self.awaiting_check);
        for pos in waiting {
            match self.upcoming(pos)? {
                Upcoming::Done { pos, finished } => self.finish(pos, *finished),
                _ => self.awaiting_check.push(pos),
            }
        }
        let parked = std::mem::take(&mut self.parked);
        for (pos, outcome) in parked {
            if self.still_checking(pos) {
                self.parked.push((pos, outcome));
                continue;
            }
            match self.upcoming(pos)? {
                Upcoming::Run {
                    halvings: 0, inst, ..
                } => self.first_run(pos, 0, inst.step, outcome)?,
                Upcoming::Run { inst, halvings, .. } => {
                    self.speculative_reruns += 1;
                    self.queue.push(Job {
                        purpose: Purpose::First {
                            pos,
                            halvings,
                            speculative: false,
                        },
                        inst: *inst,
                    })
                }
                Upcoming::Done { pos, finished } => self.finish(pos, *finished),
                Upcoming::Check { .. } => unreachable!("its cell is ready"),
            }
        }
        Ok(())
    }

    /// Files the first run of position `pos`: refined on its own when it needs it, else done.
    fn first_run(
        &mut self,
        pos: u64,
        halvings: u32,
        step: StepChoice,
        outcome: Outcome,
    ) -> Result<()> {
        let id = self.ids.id(pos);
        let check = self.plan.base.error_check;
        if halvings < MAX_HALVINGS && needs_refinement(check, self.engine.fixed_step(), &outcome) {
            let ladder = Ladder::new(
                self.plan.base.scenario,
                Trial { id, step, outcome },
                MAX_HALVINGS - halvings,
            );
            let cell_halvings = halvings;
            self.refining.insert(
                pos,
                Refining {
                    ladder,
                    cell_halvings,
                },
            );
            self.next_rung(pos)
        } else {
            let f = Finished {
                id,
                outcome,
                halvings,
                step,
                error: None,
            };
            self.finish(pos, f);
            Ok(())
        }
    }

    /// Queues the next rung of the refinement at `pos`, or finishes it.
    fn next_rung(&mut self, pos: u64) -> Result<()> {
        let r = self
            .refining
            .get(&pos)
            .expect("the instance is being refined");
        match r.ladder.next() {
            Some((id, step)) => {
                let inst = self.plan.instance_with_step(id, step)?;
                self.queue.push(Job {
                    purpose: Purpose::Rung { pos },
                    inst,
                });
            }
            None => {
                let r = self.refining.remove(&pos).expect("present");
                let h = r.cell_halvings;
                self.finish(pos, Finished::refined(r.ladder.finish(), h));
            }
        }
        Ok(())
    }

    /// Queues the next rung of every touched cell check, or makes its cell ready.
    fn advance_checks(&mut self, touched: &[u64]) -> Result<()> {
        let mut cells = touched.to_vec();
        cells.sort_unstable();
        cells.dedup();
        for cell in cells {
            let Some(Cell::Checking {
                ladder: Some(l),
                draw_free,
            }) = self.cells.get(&cell)
            else {
                continue;
            };
            match l.next() {
                Some((id, step)) => {
                    let inst = self.plan.instance_with_step(id, step)?;
                    self.queue.push(Job {
                        purpose: Purpose::CheckRung { cell },
                        inst,
                    });
                }
                None => {
                    let draw_free = *draw_free;
                    let Some(Cell::Checking {
                        ladder: Some(l), ..
                    }) = self.cells.remove(&cell)
                    else {
                        unreachable!("matched above")
                    };
                    let r = l.finish();
                    self.cells.insert(
                        cell,
                        Cell::Ready(CellStep {
                            halvings: r.halvings,
                            check: Finished::refined(r, 0),
                            draw_free,
                        }),
                    );
                }
            }
        }
        Ok(())
    }

    /// Records a finished instance and the draw-free copies that waited for it.
    fn finish(&mut self, pos: u64, f: Finished) {
        if let Some(copies) = self.copies.remove(&pos) {
            for c in copies {
                let mut g = f.clone();
                g.id = self.ids.id(c);
                self.finished.insert(c, g);
            }
        }
        if let Some(key) = self.source_key.remove(&pos) {
            self.sources.remove(&key);
        }
        self.finished.insert(pos, f);
    }
}

/// The predicted steps of a run (0 for one without a grid, which fails at once).
fn predicted(inst: &Instance) -> u64 {
    inst.grid().map_or(0, |g| g.steps)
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
