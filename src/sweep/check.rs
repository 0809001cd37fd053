//! The error check of `[solver] error_check = "cell"` (docs/accuracy.md): before the first
//! batch that holds instances of a grid cell, the cell's first instance is run at the spec's
//! step and refined ([`crate::accuracy::refine`]) until its metrics agree with half the step;
//! every instance of the cell then runs at the step that converged.
//!
//! The check depends only on the cell, never on the batch, the shard or the order, so every
//! shard that holds instances of a cell finds the same step (and runs the check itself; only
//! the shard that holds the check instance writes its row).

use super::batch::{Finished, Work};
use super::expand::Plan;
use crate::accuracy::{refine, ErrorCheck, Trial, MAX_HALVINGS};
use crate::batch::{BatchRun, Engine};
use crate::error::Result;
use crate::scenario::StepChoice;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::AtomicBool;

/// The first instance of grid cell `cell`: the one its error check runs.
pub fn check_id(plan: &Plan, cell: u64) -> u64 {
    cell * plan.samples * plan.draws
}

/// A cell after its check: the step its instances run at, and the check instance itself.
#[derive(Debug, Clone)]
struct CellStep {
    halvings: u32,
    check: Finished,
    /// Every draw of the check's point is the same instance (S_d = 0, or measured clearances).
    draw_free: bool,
}

/// The steps of the cells checked so far.
pub struct CellSteps<'a> {
    plan: &'a Plan,
    engine: &'a dyn Engine,
    cells: HashMap<u64, CellStep>,
}

impl<'a> CellSteps<'a> {
    /// No cell checked yet.
    pub fn new(plan: &'a Plan, engine: &'a dyn Engine) -> Self {
        CellSteps {
            plan,
            engine,
            cells: HashMap::new(),
        }
    }

    /// The check runs only per cell, and only on a fixed-step backend.
    fn active(&self) -> bool {
        self.plan.base.error_check == ErrorCheck::Cell && self.engine.fixed_step()
    }

    /// Checks every cell of `ids` not checked yet; `None` when `cancel` stopped it.
    pub fn prepare(&mut self, ids: &[u64], cancel: &AtomicBool) -> Result<Option<()>> {
        if !self.active() {
            return Ok(Some(()));
        }
        let mut cells: Vec<u64> = ids.iter().map(|&id| self.plan.locate(id).cell).collect();
        cells.sort_unstable();
        cells.dedup();
        cells.retain(|c| !self.cells.contains_key(c));
        if cells.is_empty() {
            return Ok(Some(()));
        }
        let plan = self.plan;
        let base = plan.base.dt;
        let insts = cells
            .par_iter()
            .map(|&c| plan.instance_with_step(check_id(plan, c), base))
            .collect::<Result<Vec<_>>>()?;
        let outs = match self.engine.run_batch_until(&insts, &|_| {}, cancel)? {
            BatchRun::Complete(v) => v,
            BatchRun::Interrupted => return Ok(None),
        };
        let draw_free: Vec<bool> = insts
            .iter()
            .map(|i| plan.base.clearances_file.is_some() || i.params.error_sd == 0.0)
            .collect();
        drop(insts);
        let start = cells
            .iter()
            .zip(outs)
            .map(|(&c, outcome)| {
                let t = Trial {
                    id: check_id(plan, c),
                    step: base,
                    outcome,
                };
                (t, MAX_HALVINGS)
            })
            .collect();
        let build = |id: u64, s: StepChoice| plan.instance_with_step(id, s);
        let Some(refined) = refine(plan.base.scenario, self.engine, &build, start, cancel)? else {
            return Ok(None);
        };
        for ((&c, r), draw_free) in cells.iter().zip(refined).zip(draw_free) {
            let halvings = r.halvings;
            self.cells.insert(
                c,
                CellStep {
                    halvings,
                    check: Finished::refined(r, 0),
                    draw_free,
                },
            );
        }
        Ok(Some(()))
    }

    /// The batch of `ids` (all of whose cells are prepared): each check instance finished, the
    /// other draws of a draw-free check point copied from it, the rest to run at their cell's
    /// step.
    pub fn work(&self, ids: &[u64]) -> Result<Vec<Work>> {
        let plan = self.plan;
        ids.par_iter()
            .map(|&id| {
                let loc = plan.locate(id);
                let Some(cs) = self.cells.get(&loc.cell).filter(|_| self.active()) else {
                    return Ok(Work::Run {
                        id,
                        inst: Box::new(plan.instance(id)?),
                        cell_halvings: 0,
                    });
                };
                let same_point = plan.point_key(id) == cs.check.id;
                if id == cs.check.id || (same_point && cs.draw_free) {
                    let mut f = cs.check.clone();
                    f.id = id;
                    return Ok(Work::Done(Box::new(f)));
                }
                let step = plan.base.dt.refined(cs.halvings);
                Ok(Work::Run {
                    id,
                    inst: Box::new(plan.instance_with_step(id, step)?),
                    cell_halvings: cs.halvings,
                })
            })
            .collect()
    }

    /// Forgets the cells before `cell` (the stream has passed them).
    pub fn forget_before(&mut self, cell: u64) {
        self.cells.retain(|&c, _| c >= cell);
    }
}
