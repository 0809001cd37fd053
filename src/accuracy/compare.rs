//! The relative difference of one metric between two runs, the one measure of the error check,
//! the convergence study and the validation.
//!
//! |a − b| / |b| against the value b taken as the better one (the finer step, the reference);
//! the absolute difference where b = 0. Each metric's registry line (`crate::metric`) says which
//! form applies. Metrics that are themselves relative deviations
//! (`velocity_error` = v_ss/v_kin − 1, `friction_overshoot` = max F_L/F_ss − 1) are compared as
//! the ratios they come from, |a − b| / |1 + b|: a settled run has them near 1e-13, where a
//! relative difference of the deviations would measure rounding noise. `phase_h1` (degrees) is
//! compared as an angle against a full turn's scale, |a − b| / 180°, so a phase near zero is not
//! held to a relative accuracy it cannot have.

use crate::metric::{self, names as metric_names, Compare};
use crate::observe::Metrics;
use crate::scenario::ScenarioKind;
use crate::simulate::Outcome;
use crate::stats::counts_in_statistics;
use serde::Serialize;

/// The reference's tolerance is divided by this for the tighter run.
pub const REFERENCE_TIGHTENING: f64 = 100.0;

/// Relative difference of metric `name` between `a` and the better value `b` (module docs);
/// NaN when either is not finite.
pub fn relative_difference(name: &str, a: f64, b: f64) -> f64 {
    if !(a.is_finite() && b.is_finite()) {
        return f64::NAN;
    }
    let denom = match metric::find(name).map_or(Compare::Relative, |m| m.compare) {
        Compare::Relative => b,
        Compare::Deviation => 1.0 + b,
        Compare::Angle => 180.0,
    };
    if denom == 0.0 {
        (a - b).abs()
    } else {
        ((a - b) / denom).abs()
    }
}

/// The error check's safety factor on window extrema (`metric::Window::Extremum`: x_amp,
/// δ_max, …): a flank impact makes an extremum converge at first order in the step, not at
/// RK4's fourth, so the error of the run at dt is up to 2^p/(2^p − 1) = 2 times its difference to
/// the run at dt/2 (p = 1). A light-load case with 4 rollers sat 0.59 % from a converged
/// reference in δ_max,rn while its dt/2 difference was below 0.5 %.
pub const PEAK_SAFETY: f64 = 2.0;

/// The per-metric differences of two runs of one instance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    /// (metric, relative difference), in the scenario's CSV order; NaN where a value is missing.
    pub metrics: Vec<(&'static str, f64)>,
    /// Both runs' statuses count in the statistics (ok or step_limited).
    pub both_valid: bool,
}

impl Difference {
    /// The differences of every metric of `scenario` between `a` and the better run `b`, as
    /// error estimates of `a`: window extrema times [`PEAK_SAFETY`].
    pub fn between(scenario: ScenarioKind, a: &Metrics, b: &Metrics) -> Difference {
        let safety = |n: &str| match metric::find(n).map(|m| m.window) {
            Some(metric::Window::Extremum) => PEAK_SAFETY,
            _ => 1.0,
        };
        Difference {
            metrics: metric_names(scenario)
                .iter()
                .map(|&n| {
                    (
                        n,
                        safety(n) * relative_difference(n, a.value(n), b.value(n)),
                    )
                })
                .collect(),
            both_valid: counts_in_statistics(a.status.name())
                && counts_in_statistics(b.status.name()),
        }
    }

    /// The error estimate of metric `name`: its relative difference, or +inf where the two runs
    /// could not be compared (one failed, or a value is missing): they disagree without bound.
    pub fn estimate(&self, name: &str) -> f64 {
        match self.metrics.iter().find(|(n, _)| *n == name) {
            Some(&(_, v)) if self.both_valid && !v.is_nan() => v,
            _ => f64::INFINITY,
        }
    }

    /// The largest difference over the metrics (NaN when any is NaN or a run is not valid).
    pub fn max(&self) -> f64 {
        if !self.both_valid {
            return f64::NAN;
        }
        self.metrics.iter().map(|m| m.1).fold(0.0, |acc: f64, d| {
            if d.is_nan() || acc.is_nan() {
                f64::NAN
            } else {
                acc.max(d)
            }
        })
    }

    /// Both runs valid and every metric within `tolerance`.
    pub fn within(&self, tolerance: f64) -> bool {
        let m = self.max();
        m.is_finite() && m <= tolerance
    }
}

/// The relative difference of one metric between two outcomes; NaN when either run does not
/// count in the statistics.
pub fn metric_difference(name: &str, a: &Outcome, b: &Outcome) -> f64 {
    let valid = |o: &Outcome| counts_in_statistics(o.metrics.status.name());
    if !(valid(a) && valid(b)) {
        return f64::NAN;
    }
    relative_difference(name, a.metrics.value(name), b.metrics.value(name))
}

/// How far the references at rtol and rtol/10 lie from the one at rtol/100 (the last), the
/// larger of the two; NaN when any of them failed.
pub fn reference_spread(name: &str, r: [&Outcome; 3]) -> f64 {
    let a = metric_difference(name, r[0], r[2]);
    let b = metric_difference(name, r[1], r[2]);
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}
