//! What the analysis of a case produces, and the shared vocabulary the cases use to set our
//! numbers against the seed's claims: verdict rules, number formats, plot recording.

use super::report::{Finding, PlotRecord, Verdict};
use crate::error::Result;
use crate::plot::{write_svg, Figure};
use std::collections::BTreeMap;
use std::path::Path;

/// Margin within which a percentage the seed states counts as reproduced, percentage points.
/// The seed reads its percentages off plotted curves with an undefined response-time criterion,
/// so a few points either way is agreement.
pub const PERCENT_MARGIN: f64 = 5.0;

/// One statement of the seed that a case sets our number against.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Claim {
    /// What is compared (the README's "claim" column).
    pub claim: String,
    /// The seed's statement.
    pub seed: String,
}

/// A claim with fixed text: the form the cases' const tables hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Statement {
    /// What is compared.
    pub claim: &'static str,
    /// The seed's statement.
    pub seed: &'static str,
}

impl From<Statement> for Claim {
    fn from(s: Statement) -> Claim {
        Claim {
            claim: s.claim.into(),
            seed: s.seed.into(),
        }
    }
}

/// A change the seed states in percent between two values of a swept quantity (a response
/// time falling between two speeds, a turning point rising between two clearances).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatedChange {
    /// The swept value the change starts from (in the axis' unit).
    pub from: f64,
    /// The swept value it goes to.
    pub to: f64,
    /// The seed's change, %.
    pub percent: f64,
}

/// What the analysis of one case found.
#[derive(Debug, Clone, Default)]
pub struct Analysis {
    /// The seed's statements against ours.
    pub findings: Vec<Finding>,
    /// Key numbers.
    pub numbers: BTreeMap<String, f64>,
    /// Plots written.
    pub plots: Vec<PlotRecord>,
    /// Remarks.
    pub notes: Vec<String>,
}

impl Analysis {
    /// Records our number `ours` against `claim`; `why` is dropped when the verdict agrees.
    pub fn find(&mut self, claim: &Claim, ours: String, verdict: Verdict, why: Option<String>) {
        self.findings.push(Finding {
            claim: claim.claim.clone(),
            seed: claim.seed.clone(),
            ours,
            verdict,
            why: if verdict == Verdict::Agrees {
                None
            } else {
                why
            },
        });
    }

    /// Writes `fig` as `dir/file` and records it with its caption.
    pub fn plot(&mut self, dir: &Path, file: &str, caption: &str, fig: &Figure) -> Result<()> {
        write_svg(fig, &dir.join(file))?;
        self.plots.push(PlotRecord {
            file: file.into(),
            caption: caption.into(),
            series: fig.series.len(),
        });
        Ok(())
    }
}

/// A fraction as a percentage with one decimal.
pub fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

/// A clearance in m, written in mm (rounded to 1e-6 mm so float noise does not show).
pub fn mm(b: f64) -> String {
    format!("{} mm", (b * 1e3 * 1e6).round() / 1e6)
}

/// A thread-error standard deviation in m, written in µm (rounded to 1e-4 µm).
pub fn um(s: f64) -> String {
    format!("{} µm", (s * 1e6 * 1e4).round() / 1e4)
}

/// Compares a stated percentage change with ours (a fraction): agreement within
/// [`PERCENT_MARGIN`].
pub fn percent_verdict(ours: f64, seed_pct: f64) -> Verdict {
    if !ours.is_finite() {
        Verdict::Unavailable
    } else if (100.0 * ours - seed_pct).abs() <= PERCENT_MARGIN {
        Verdict::Agrees
    } else if ours.signum() == seed_pct.signum() {
        Verdict::SameTrend
    } else {
        Verdict::Differs
    }
}
