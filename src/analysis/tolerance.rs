//! Tolerance allocation: for every combination of the other axes, the largest value of a
//! tolerance axis (error_sd, clearance, …) whose yield's Wilson lower bound still meets a
//! target, interpolated linearly between grid values; `tolerance.csv`.
//!
//! The answer is the first crossing: walking the tolerance grid upward from its smallest value,
//! the last value that meets the target and the first that does not bracket it, and the lower
//! bound is interpolated linearly between them. So every grid value below the answer meets the
//! target (a yield that recovers at a larger tolerance, through noise, does not extend it).

use super::yield_table::{best_lower_bound, fewest_instances_for, Interval, YieldRow, Z95};
use crate::error::Result;
use crate::format::{percent, quantity};
use crate::output::csv::num;
use std::path::Path;

/// ISO 286 grades as the seed uses them: the machining-error standard deviation S_d, m.
pub const ISO286_GRADES: [(&str, f64); 3] = [("IT5", 0.44e-6), ("IT6", 0.73e-6), ("IT7", 1.1e-6)];

/// Relative slack when comparing an allowed value with a grade, so an answer that lands on a
/// grid value equal to a grade (0.73e-6 interpolated as 0.7299999…e-6) still names it.
const GRADE_SLACK: f64 = 1e-9;

/// The coarsest ISO 286 grade whose S_d is at most `allowed` (m); `None` below IT5.
pub fn iso286_grade(allowed: f64) -> Option<&'static str> {
    ISO286_GRADES
        .iter()
        .rev()
        .find(|(_, s)| *s <= allowed * (1.0 + GRADE_SLACK))
        .map(|(g, _)| *g)
}

/// What the tolerance grid says about one combination of the other axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Allowance {
    /// The target is crossed between `below` (meets) and `above` (does not); `value` is the
    /// interpolated largest tolerance.
    Interpolated {
        /// Largest allowed tolerance, interpolated.
        value: f64,
        /// The largest grid value that meets the target.
        below: f64,
        /// The next grid value, which does not.
        above: f64,
    },
    /// Every grid value meets the target: the allowed tolerance is at least `largest`.
    AllMeet {
        /// Largest grid value.
        largest: f64,
    },
    /// Not even the smallest grid value meets the target.
    NoneMeets {
        /// Smallest grid value.
        smallest: f64,
    },
}

impl Allowance {
    /// The allowed value the answer gives (the largest grid value for [`Allowance::AllMeet`],
    /// a lower bound), NaN when none meets.
    pub fn value(&self) -> f64 {
        match *self {
            Allowance::Interpolated { value, .. } => value,
            Allowance::AllMeet { largest } => largest,
            Allowance::NoneMeets { .. } => f64::NAN,
        }
    }

    /// Name as in tolerance.csv.
    pub fn name(&self) -> &'static str {
        match self {
            Allowance::Interpolated { .. } => "interpolated",
            Allowance::AllMeet { .. } => "all_meet",
            Allowance::NoneMeets { .. } => "none_meets",
        }
    }
}

/// The allowance from points (tolerance, Wilson lower bound) of one curve (any order; NaN
/// bounds do not meet); `None` without points.
pub fn allowance(points: &[(f64, f64)], target: f64) -> Option<Allowance> {
    let mut p: Vec<(f64, f64)> = points.iter().copied().filter(|q| q.0.is_finite()).collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let meets = |lo: f64| lo >= target;
    let first = *p.first()?;
    if !meets(first.1) {
        return Some(Allowance::NoneMeets { smallest: first.0 });
    }
    match p.iter().position(|q| !meets(q.1)) {
        None => Some(Allowance::AllMeet {
            largest: p[p.len() - 1].0,
        }),
        Some(j) => {
            let (a, b) = (p[j - 1], p[j]);
            // A NaN bound above (an empty cell) gives no slope: stop at the last good value.
            let frac = if b.1.is_finite() && a.1 > b.1 {
                ((a.1 - target) / (a.1 - b.1)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            Some(Allowance::Interpolated {
                value: a.0 + frac * (b.0 - a.0),
                below: a.0,
                above: b.0,
            })
        }
    }
}

/// One row of tolerance.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct ToleranceRow {
    /// Values of the other axes, as written in instances.csv.
    pub key: Vec<String>,
    /// The requirement the yield is of (`all` for every requirement together).
    pub requirement: String,
    /// The answer.
    pub allowance: Allowance,
    /// ISO 286 grade that fits, when the tolerance axis is error_sd and one does.
    pub grade: Option<&'static str>,
    /// Set when the cells of this curve hold too few instances for any yield, even every one
    /// passing, to show the target at 95 % confidence: the answer then says nothing about
    /// the tolerance.
    pub too_few: Option<TooFew>,
}

impl ToleranceRow {
    /// The answer in words, the tolerance in its axis's display unit: `≤ 0.62 µm (IT6)`,
    /// `≥ 1.1 µm (every grid value meets)`, `none (even 0.44 µm fails)`; when the cells hold too
    /// few instances for the bound to reach the target, that reason instead of a tolerance that
    /// would blame the grid. `prsm stats` prints it; the report shows it.
    pub fn text(&self, axis: &str) -> String {
        let too_few = self.too_few.map(|t| {
            let could = t
                .needed
                .map_or("no finite number can show it".to_string(), |k| {
                    format!("{k} per cell could show it")
                });
            format!(
                "{} instances per cell cap the 95 % lower bound at {}; {could}",
                t.n,
                percent(t.best)
            )
        });
        if let (Some(why), Allowance::NoneMeets { .. }) = (&too_few, self.allowance) {
            return format!("undecided: {why}");
        }
        let grade = self.grade.map_or(String::new(), |g| format!(" ({g})"));
        let answer = match self.allowance {
            Allowance::Interpolated { value, .. } => {
                format!("≤ {}{grade}", quantity(axis, value))
            }
            Allowance::AllMeet { largest } => {
                format!(
                    "≥ {}{grade} (every grid value meets)",
                    quantity(axis, largest)
                )
            }
            Allowance::NoneMeets { smallest } => {
                format!("none (even {} fails)", quantity(axis, smallest))
            }
        };
        match too_few {
            Some(why) => format!("{answer}; {why}"),
            None => answer,
        }
    }
}

/// Too few instances per cell to show a target yield: the bound caps below it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TooFew {
    /// Fewest instances in a cell of the curve.
    pub n: u64,
    /// The highest Wilson 95 % lower bound `n` instances give (every one passing).
    pub best: f64,
    /// The fewest instances per cell that could show the target (`None` for a target of 1).
    pub needed: Option<u64>,
}

impl TooFew {
    /// `Some` when `n` instances cannot show `target` at 95 %.
    pub fn check(n: u64, target: f64) -> Option<TooFew> {
        let best = best_lower_bound(n, Z95);
        // n = 0 (an empty cell) gives NaN: it shows nothing either.
        let best = if best.is_nan() { 0.0 } else { best };
        (best < target).then(|| TooFew {
            n,
            best,
            needed: fewest_instances_for(target, Z95),
        })
    }
}

/// The tolerance answers from `rows` (yield rows grouped by `by`, the answering rows of
/// [`super::yield_table::combined`]) for tolerance axis `axis` (one of `by`).
pub fn allocate(by: &[String], rows: &[&YieldRow], axis: &str, target: f64) -> Vec<ToleranceRow> {
    let Some(ti) = by.iter().position(|b| b == axis) else {
        return vec![];
    };
    let mut groups: Vec<Curve> = Vec::new();
    for r in rows {
        let mut key = r.key.clone();
        let t: f64 = key.remove(ti).parse().unwrap_or(f64::NAN);
        let lo = lower(&r.interval);
        match groups
            .iter_mut()
            .find(|g| g.key == key && g.requirement == r.requirement)
        {
            Some(g) => {
                g.points.push((t, lo));
                g.fewest = g.fewest.min(r.n);
            }
            None => groups.push(Curve {
                key,
                requirement: r.requirement.clone(),
                points: vec![(t, lo)],
                fewest: r.n,
            }),
        }
    }
    groups
        .into_iter()
        .filter_map(|c| {
            let allowance = allowance(&c.points, target)?;
            let grade = if axis == "error_sd" {
                iso286_grade(allowance.value())
            } else {
                None
            };
            Some(ToleranceRow {
                key: c.key,
                requirement: c.requirement,
                allowance,
                grade,
                too_few: TooFew::check(c.fewest, target),
            })
        })
        .collect()
}

/// The yield's lower bound along the tolerance axis at one combination of the other axes.
struct Curve {
    key: Vec<String>,
    requirement: String,
    /// (tolerance, Wilson lower bound).
    points: Vec<(f64, f64)>,
    /// Fewest instances in any of its cells.
    fewest: u64,
}

fn lower(i: &Interval) -> f64 {
    i.lo
}

/// Writes tolerance.csv: the other axes, then `tolerance_axis`, `requirement`, `target`,
/// `answer`, `allowed`, `between_lo`, `between_hi`, `iso286` (through a temporary file).
pub fn write(
    path: &Path,
    other_axes: &[String],
    axis: &str,
    target: f64,
    rows: &[ToleranceRow],
) -> Result<()> {
    let mut header: Vec<String> = other_axes.to_vec();
    header.extend(
        [
            "tolerance_axis",
            "requirement",
            "target",
            "answer",
            "allowed",
            "between_lo",
            "between_hi",
            "iso286",
        ]
        .map(String::from),
    );
    let body = rows.iter().map(|r| {
        let (lo, hi) = match r.allowance {
            Allowance::Interpolated { below, above, .. } => (num(below), num(above)),
            _ => (String::new(), String::new()),
        };
        let mut f = r.key.clone();
        f.extend([
            axis.to_string(),
            r.requirement.clone(),
            num(target),
            r.allowance.name().to_string(),
            num(r.allowance.value()),
            lo,
            hi,
            r.grade.unwrap_or("").to_string(),
        ]);
        f
    });
    super::write_csv_atomic(path, header, body)
}
