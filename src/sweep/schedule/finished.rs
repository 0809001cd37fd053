//! A finished instance of a sweep, and the rule for which first runs are refined on their own
//! (docs/accuracy.md, docs/model.md §11): what the stream hands out, so it lives with the
//! stream and every layer above reads it from here.

use crate::accuracy::{Difference, ErrorCheck, Refined};
use crate::observe::Status;
use crate::scenario::StepChoice;
use crate::simulate::Outcome;

/// One finished instance.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Instance id.
    pub id: u64,
    /// Its outcome at the reported step.
    pub outcome: Outcome,
    /// Times the spec's step was halved for the reported run.
    pub halvings: u32,
    /// The step choice of the reported outcome.
    pub step: StepChoice,
    /// The error check's comparison with the run at half the reported step, if it made one.
    pub error: Option<Difference>,
}

impl Finished {
    /// The instance after the error check: `cell_halvings` of its cell plus its own.
    pub fn refined(r: Refined, cell_halvings: u32) -> Finished {
        Finished {
            id: r.trial.id,
            outcome: r.trial.outcome,
            halvings: cell_halvings + r.halvings,
            step: r.trial.step,
            error: r.error,
        }
    }
}

/// Whether a first run must be refined on its own: every run with `error_check = "all"`; else a
/// run the step check flagged, and on the fixed-step backends one whose energy residual marked
/// it diverged (near resonances the fastest mode can go unstable at the step while the
/// penetrations stay below 2 δ*). A `failed` run is never refined: a smaller step cannot cure it.
pub(super) fn needs_refinement(check: ErrorCheck, fixed_step: bool, o: &Outcome) -> bool {
    if !fixed_step {
        return false;
    }
    match o.metrics.status {
        Status::Failed => false,
        Status::StepLimited => true,
        Status::Diverged => o.metrics.dt.is_finite() || check == ErrorCheck::All,
        _ => check == ErrorCheck::All,
    }
}
