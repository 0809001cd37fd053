//! The error check of `[solver] error_check = "cell"` (docs/accuracy.md): before any other
//! instance of a grid cell runs, the cell's first instance is run at the spec's step and refined
//! ([`crate::accuracy::Ladder`]) until its metrics agree with half the step; every instance of
//! the cell then runs at the step that converged. The stream ([`super`]) runs the
//! checks' rungs in its batches with everything else.
//!
//! The check depends only on the cell, never on the batch, the shard or the order, so every
//! shard that holds instances of a cell finds the same step (and runs the check itself; only
//! the shard that holds the check instance writes its row).

use super::Finished;
use crate::sweep::expand::Plan;

/// The first instance of grid cell `cell`: the one its error check runs.
pub fn check_id(plan: &Plan, cell: u64) -> u64 {
    cell * plan.samples * plan.draws
}

/// A cell after its check: the step its instances run at, and the check instance itself.
#[derive(Debug, Clone)]
pub(super) struct CellStep {
    /// Halvings of the spec's step the check converged at.
    pub halvings: u32,
    /// The check instance, finished.
    pub check: Finished,
    /// Every draw of the check's point is the same instance (S_d = 0, or measured clearances).
    pub draw_free: bool,
}
