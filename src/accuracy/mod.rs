//! Numerical accuracy as a property the engine controls and reports (docs/accuracy.md):
//!
//! - [`compare`]: the one relative difference of two runs' metrics, used by the error check,
//!   the convergence study and the validation alike;
//! - [`refine`](mod@refine): the error check of a sweep: a run compared with the same instance
//!   at half the step, halving until two successive steps agree within [`ACCURACY_TARGET`].
//!
//! These are the small types the layers from [`crate::output`] up share. The convergence study
//! behind the default step factor ([`crate::scenario::DEFAULT_STEP_FACTOR`], `prsm accuracy`)
//! samples the shipped cases of [`crate::reproduce`], so it sits above them in
//! [`crate::convergence`].

pub mod compare;
pub mod refine;

pub use compare::{
    metric_difference, reference_spread, relative_difference, Difference, REFERENCE_TIGHTENING,
};
pub use refine::{refine, Ladder, Refined, Trial};

use serde::Serialize;

/// The accuracy a converged result is held to, per metric (relative): the error check refines a
/// cell until its metrics change by less than this between the step and half the step, and the
/// default step factor is the largest at which every well-conditioned instance of the shipped
/// cases is within it of the reference.
pub const ACCURACY_TARGET: f64 = 0.005;

/// Most halvings of the step the error check tries (dt/2, dt/4, dt/8): a metric that still moves
/// by more than [`ACCURACY_TARGET`] between dt/4 and dt/8 is not converging at a rate a smaller
/// step would cure (impacts near a resonance), and its cell is reported `sensitive`.
pub const MAX_HALVINGS: u32 = 3;

/// Which instances a sweep re-runs at half the step to measure the numerical error
/// (`[solver] error_check`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ErrorCheck {
    /// One instance per grid cell (its first): the cell's step is refined until it converges,
    /// and every instance of the cell runs at that step. The default.
    #[default]
    Cell,
    /// Every instance, each refined on its own.
    All,
    /// None: the step as given (instances the step check flags are still refined).
    Off,
}

impl ErrorCheck {
    /// Parses the spec's value.
    pub fn parse(s: &str) -> Option<ErrorCheck> {
        match s {
            "cell" => Some(ErrorCheck::Cell),
            "all" => Some(ErrorCheck::All),
            "off" => Some(ErrorCheck::Off),
            _ => None,
        }
    }

    /// Name as in the spec.
    pub fn name(self) -> &'static str {
        match self {
            ErrorCheck::Cell => "cell",
            ErrorCheck::All => "all",
            ErrorCheck::Off => "off",
        }
    }
}
