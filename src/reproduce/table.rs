//! Reading the numbers a case's analysis needs out of the CSV files the run wrote.

use crate::error::{PrsmError, Result};
use crate::plot::Table;
use std::collections::BTreeMap;

/// Index of column `name` of `t`, read from `file` (an error naming both when it is missing).
pub fn col(t: &Table, name: &str, file: &str) -> Result<usize> {
    t.column(name).ok_or_else(|| PrsmError::DataFile {
        path: file.to_string(),
        message: format!("has no column `{name}`"),
    })
}

/// A run directory's file `dir/file` lacks what the analysis needs (`what`, e.g. "has no rows"):
/// a data error, not a usage error (see [`PrsmError::DataFile`]).
pub fn missing(dir: &std::path::Path, file: &str, what: &str) -> PrsmError {
    PrsmError::DataFile {
        path: dir.join(file).display().to_string(),
        message: what.to_string(),
    }
}

/// Cell `c` of `row` as a number (NaN when empty or not a number, as the CSV writes nonfinite
/// values).
pub fn num(row: &[String], c: usize) -> f64 {
    row[c].parse().unwrap_or(f64::NAN)
}

/// One curve of a statistics table: the mean against `x` for one value of the grouping axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Value of the grouping axis.
    pub group: f64,
    /// (x, mean), sorted by x.
    pub points: Vec<(f64, f64)>,
}

/// The mean curves of a statistics table `t` (read from `file`): one per value of `group`,
/// sorted by it, each against `x`.
pub fn curves(t: &Table, group: &str, x: &str, file: &str) -> Result<Vec<Curve>> {
    let (gc, xc, mc) = (
        col(t, group, file)?,
        col(t, x, file)?,
        col(t, "mean", file)?,
    );
    // Keyed by the cell text, so one group is one curve however its value prints.
    let mut by: BTreeMap<String, Curve> = BTreeMap::new();
    for r in &t.rows {
        let g = num(r, gc);
        by.entry(r[gc].clone())
            .or_insert_with(|| Curve {
                group: g,
                points: vec![],
            })
            .points
            .push((num(r, xc), num(r, mc)));
    }
    let mut out: Vec<Curve> = by.into_values().collect();
    out.sort_by(|p, q| p.group.total_cmp(&q.group));
    for c in &mut out {
        c.points.sort_by(|p, q| p.0.total_cmp(&q.0));
    }
    Ok(out)
}
