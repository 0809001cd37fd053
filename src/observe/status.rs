//! An instance's status, and the judgement of a finished run's result (docs/model.md §9).

use super::Metrics;
use serde::Serialize;

/// Instance status (docs/model.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Finished normally.
    Ok,
    /// A flank penetrated more than twice the deflection the step was sized for.
    StepLimited,
    /// The energy residual exceeded [`DIVERGED_RESIDUAL`], or the adaptive step failed.
    Diverged,
    /// The state became NaN or infinite.
    Nonfinite,
    /// The run could not be carried out at all, for a reason that is not numerical (an
    /// instance the integrator rejects before its first step): the metrics are NaN.
    Failed,
    /// The run finished, but its result is physically meaningless ([`judge`]): a deformation
    /// below zero (the flanks never touched), or a nut amplitude beyond a thread pitch. The
    /// metrics are kept for inspection and left out of the statistics, like a failure.
    Implausible,
}

impl Status {
    /// Every status, in the order of the enum.
    pub const ALL: [Status; 6] = [
        Status::Ok,
        Status::StepLimited,
        Status::Diverged,
        Status::Nonfinite,
        Status::Failed,
        Status::Implausible,
    ];

    /// Name as in CSV.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::StepLimited => "step_limited",
            Status::Diverged => "diverged",
            Status::Nonfinite => "nonfinite",
            Status::Failed => "failed",
            Status::Implausible => "implausible",
        }
    }
}

/// Marks a finished harmonic run whose result is physically meaningless as
/// [`Status::Implausible`] (docs/model.md §11): a largest deformation `delta_max` below zero,
/// which is a gap, not a deformation (the flanks never touched: a clearance in the wrong unit,
/// `clearance = 20` for 20 µm, gave −17.68e6 µm and `ok`); or a nut amplitude `x_amp` beyond one
/// thread `pitch`, where the rollers would have left the threads the contact law assumes.
/// Runs already marked otherwise keep their status.
pub fn judge(metrics: &mut Metrics, pitch: f64) {
    if !matches!(metrics.status, Status::Ok | Status::StepLimited) {
        return;
    }
    let Some(h) = &metrics.harmonic else {
        return;
    };
    if h.delta_max < 0.0 || h.x_amp > pitch {
        metrics.status = Status::Implausible;
    }
}
