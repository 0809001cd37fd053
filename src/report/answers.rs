//! The yield and tolerance answers of a run directory, for the summary and the yield section:
//! recomputed from instances.csv with the requirements, grouping and target that the latest
//! yield.csv and tolerance.csv were written with (`prsm stats --require/--target` may have
//! replaced the spec's), so the page says what the terminal said, in the same words.

use crate::analysis::{self, requirement, tolerance, yield_table, Requirement, ToleranceRow};
use crate::analysis::{YieldRow, TOLERANCE_FILE, YIELD_FILE};
use crate::error::Result;
use crate::output::Manifest;
use crate::plot::Table;
use std::path::Path;

/// What the run answers about its requirements.
#[derive(Debug, Clone)]
pub struct Answers {
    /// The grouping axes of the yield (the cells).
    pub by: Vec<String>,
    /// The requirements judged.
    pub reqs: Vec<Requirement>,
    /// One row per cell and requirement (and `all`), as yield.csv.
    pub rows: Vec<YieldRow>,
    /// The tolerance allocation, when tolerance.csv says one was asked for.
    pub tolerance: Option<Tolerance>,
}

/// The tolerance allocation of `prsm stats --target`.
#[derive(Debug, Clone)]
pub struct Tolerance {
    /// The axis allocated (error_sd, clearance, …).
    pub axis: String,
    /// The yield target.
    pub target: f64,
    /// The other grouping axes: one answer per combination of them.
    pub others: Vec<String>,
    /// The answers.
    pub rows: Vec<ToleranceRow>,
}

/// The answers of `dir`; `None` when the run has no requirements.
pub fn of(dir: &Path, m: &Manifest) -> Result<Option<Answers>> {
    let file = read_optional(&dir.join(YIELD_FILE))?;
    let (by, reqs) = match &file {
        // The grouping and the requirements of the latest `prsm stats` (or run).
        Some(t) => {
            let ri = t.column("requirement");
            let by: Vec<String> = t.header[..ri.unwrap_or(0)].to_vec();
            let mut reqs: Vec<Requirement> = vec![];
            for r in ri
                .map(|i| t.rows.iter().map(move |r| &r[i]))
                .into_iter()
                .flatten()
            {
                if r == yield_table::ALL || reqs.iter().any(|q| q.text() == *r) {
                    continue;
                }
                if let Ok(q) = Requirement::parse_expr(r) {
                    reqs.push(q);
                }
            }
            (by, reqs)
        }
        None => (m.grid_axes(), requirement::from_manifest_spec(&m.spec)),
    };
    if reqs.is_empty() {
        return Ok(None);
    }
    let rows = yield_table::compute(&dir.join("instances.csv"), &by, &reqs)?;
    let tolerance = match read_optional(&dir.join(TOLERANCE_FILE))? {
        Some(t) => tolerance_of(&t, &by, &rows),
        None => None,
    };
    Ok(Some(Answers {
        by,
        reqs,
        rows,
        tolerance,
    }))
}

/// The allocation tolerance.csv records (its axis, target and other axes), recomputed from
/// `rows`; `None` when the file does not fit the yield's grouping (written for another one).
fn tolerance_of(t: &Table, by: &[String], rows: &[YieldRow]) -> Option<Tolerance> {
    let ai = t.column("tolerance_axis")?;
    let first = t.rows.first()?;
    let axis = first[ai].clone();
    let target: f64 = first[t.column("target")?].parse().ok()?;
    analysis::check_target(target).ok()?;
    let others: Vec<String> = t.header[..ai].to_vec();
    let expected: Vec<&String> = by.iter().filter(|b| **b != axis).collect();
    if !by.contains(&axis) || expected != others.iter().collect::<Vec<_>>() {
        return None;
    }
    let rows = tolerance::allocate(by, &yield_table::combined(rows), &axis, target);
    Some(Tolerance {
        axis,
        target,
        others,
        rows,
    })
}

/// The table at `path`, if the file exists.
pub fn read_optional(path: &Path) -> Result<Option<Table>> {
    if path.exists() {
        Table::read(path).map(Some)
    } else {
        Ok(None)
    }
}

/// Totals of one requirement (or `all`) over every cell: (instances, passes, the worst cell's
/// row).
pub fn totals<'a>(rows: &'a [YieldRow], requirement: &str) -> (u64, u64, Option<&'a YieldRow>) {
    let mine = rows.iter().filter(|r| r.requirement == requirement);
    let (n, pass) = mine
        .clone()
        .fold((0, 0), |(n, p), r| (n + r.n, p + r.n_pass));
    let worst = mine
        .filter(|r| r.n > 0)
        .min_by(|a, b| a.interval.lo.total_cmp(&b.interval.lo));
    (n, pass, worst)
}
