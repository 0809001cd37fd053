//! What a run's outcome does to the stream: a check's ladder moves (and its cell becomes
//! ready), a first run finishes or starts its own refinement, a speculative run is kept or
//! made again, and finished instances release their draw-free copies.

use super::check::{check_id, CellStep};
use super::finished::{needs_refinement, Finished};
use super::{Cell, Job, Purpose, Refining, Stream, Upcoming};
use crate::accuracy::{Ladder, Trial, MAX_HALVINGS};
use crate::error::Result;
use crate::scenario::StepChoice;
use crate::simulate::Outcome;

impl Stream<'_> {
    /// Files one run's outcome with its purpose; `touched` collects the cells whose check
    /// moved.
    pub(super) fn take_outcome(
        &mut self,
        job: Job,
        outcome: Outcome,
        touched: &mut Vec<u64>,
    ) -> Result<()> {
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
                    // A speculative dt/2 the ladder does not want (its first run failed, or it
                    // was built before the first run's window was known) is dropped.
                    let wanted = l.pin(job.inst.clone()).scenario == job.inst.scenario;
                    if let Some((id, s)) = l.next().filter(|&(_, s)| s == step && wanted) {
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
    pub(super) fn unpark(&mut self) -> Result<()> {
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
    pub(super) fn first_run(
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
    pub(super) fn next_rung(&mut self, pos: u64) -> Result<()> {
        let r = self
            .refining
            .get(&pos)
            .expect("the instance is being refined");
        match r.ladder.next() {
            Some((id, step)) => {
                let inst = r.ladder.pin(self.plan.instance_with_step(id, step)?);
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
    pub(super) fn advance_checks(&mut self, touched: &[u64]) -> Result<()> {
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
                    let inst = l.pin(self.plan.instance_with_step(id, step)?);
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
                        Cell::Ready(Box::new(CellStep {
                            halvings: r.halvings,
                            check: Finished::refined(r, 0),
                            draw_free,
                        })),
                    );
                }
            }
        }
        Ok(())
    }

    /// Records a finished instance and the draw-free copies that waited for it.
    pub(super) fn finish(&mut self, pos: u64, f: Finished) {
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
