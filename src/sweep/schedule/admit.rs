//! Building first runs ahead of their batch: at their cell's step, as a copy of the cell's
//! check, or speculatively at the spec's step while the check runs; and starting the checks of
//! the cells ahead.

use super::check::check_id;
use super::{Cell, Job, Purpose, Stream, Upcoming, BUILD_WINDOW};
use crate::accuracy::MAX_HALVINGS;
use crate::error::Result;
use rayon::prelude::*;

impl Stream<'_> {
    /// Starts the checks of the cells of positions `next..next + window` not met yet.
    pub(super) fn start_checks(&mut self, window: u64, jobs: &mut Vec<Job>) -> Result<()> {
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
                let first = plan.instance_with_step(id, base)?;
                // The half step runs beside the first, unless it must wait for the first's
                // window (a harmonic run that settles itself: the check compares one window).
                let half = (MAX_HALVINGS > 0 && !first.settles_itself())
                    .then(|| plan.instance_with_step(id, base.halved()))
                    .transpose()?;
                Ok((c, first, half))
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
    pub(super) fn buildable(&self, pos: u64, speculate: bool) -> bool {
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
    pub(super) fn upcoming(&self, pos: u64) -> Result<Upcoming> {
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

    /// Builds the next window of first runs (see [`Stream::buildable`]), longest first; false
    /// when none could be.
    ///
    /// Longest first, because the stream's last round is as long as its longest chain of a
    /// first run and its refinement rungs: in instance order, a long run drawn late ended the
    /// Monte Carlo preset on one busy lane (docs/performance.md). Taken longest first, the long
    /// runs and their rungs share the early rounds with other work and the last round holds
    /// the shortest. A result depends only on its instance and its ladder, and the rows are
    /// handed out in instance order all the same.
    pub(super) fn build_ahead(&mut self, speculate: bool) -> Result<bool> {
        let mut poss = Vec::new();
        while self.next < self.end && poss.len() < BUILD_WINDOW {
            if self.held.contains(&self.next) {
                self.next += 1;
                continue;
            }
            if !self.buildable(self.next, speculate) {
                break;
            }
            poss.push(self.next);
            self.next += 1;
        }
        if poss.is_empty() {
            return Ok(false);
        }
        let mut built = poss
            .par_iter()
            .map(|&pos| self.upcoming(pos))
            .collect::<Result<Vec<_>>>()?;
        built.sort_by_key(|u| std::cmp::Reverse(work_of(u)));
        self.upcoming.extend(built);
        Ok(true)
    }

    /// Whether every first run is in a batch: none is left to build, nor waits for its cell's
    /// check.
    pub(super) fn first_runs_out(&self) -> bool {
        self.next >= self.end
            && self.upcoming.is_empty()
            && self.parked.is_empty()
            && self.awaiting_check.is_empty()
    }

    /// Whether a speculative first run built ahead still waits for its cell's check.
    pub(super) fn still_checking(&self, pos: u64) -> bool {
        !matches!(self.cells.get(&self.cell_of(pos)), Some(Cell::Ready(_)))
    }
}

/// The predicted instance-steps of a first run built ahead; the entries that run nothing (a
/// check instance, a copy) sort ahead of every run, where they cost nothing.
fn work_of(u: &Upcoming) -> u64 {
    match u {
        Upcoming::Run { inst, .. } => super::predicted(inst),
        Upcoming::Done { .. } | Upcoming::Check { .. } => u64::MAX,
    }
}
