//! The answers a run is made for: the yield of a design against requirements on its metrics
//! (`yield.csv`), the largest tolerance that keeps the yield above a target (`tolerance.csv`),
//! and the ISO 286 grade that tolerance fits. docs/analysis.md defines every number.

pub mod requirement;
pub mod tolerance;
pub mod yield_table;

pub use requirement::{Comparison, Requirement};
pub use tolerance::{iso286_grade, Allowance, ToleranceRow, TooFew};
pub use yield_table::{wilson, Interval, YieldRow};

use crate::error::{PrsmError, Result};
use std::path::Path;

/// Writes a CSV file through a temporary name in the same directory and a rename.
pub(crate) fn write_csv_atomic(
    path: &Path,
    header: Vec<String>,
    rows: impl Iterator<Item = Vec<String>>,
) -> Result<()> {
    crate::output::atomic::write_csv(path, |w| {
        w.write_record(&header)?;
        for r in rows {
            w.write_record(&r)?;
        }
        Ok(())
    })
}

use crate::output::Manifest;

/// File name of the yield table in a run directory.
pub const YIELD_FILE: &str = "yield.csv";
/// File name of the tolerance answers in a run directory.
pub const TOLERANCE_FILE: &str = "tolerance.csv";

/// Grid axes with at least two different values, in expansion order: the axes a tolerance or
/// a plot can run along. A points sweep's axis holds one value per point, so an axis that is
/// the same at every point is not varied however long its list.
pub fn varied_grid_axes(m: &Manifest) -> Vec<String> {
    m.axes
        .iter()
        .filter(|a| {
            a.kind == "grid"
                && a.values
                    .as_array()
                    .is_some_and(|v| v.iter().any(|x| x != &v[0]))
        })
        .map(|a| a.key.clone())
        .collect()
}

/// The tolerance axis: `given` when it is one of `by` with several values, else `error_sd`,
/// else `clearance`, whichever is; the error says what the sweep offers.
pub fn tolerance_axis(m: &Manifest, by: &[String], given: Option<&str>) -> Result<String> {
    let varied = varied_grid_axes(m);
    let usable: Vec<&String> = varied.iter().filter(|a| by.contains(a)).collect();
    match given {
        Some(g) => {
            if usable.iter().any(|a| *a == g) {
                Ok(g.to_string())
            } else {
                Err(crate::suggest::unknown_name(
                    "--tolerance-axis",
                    "grid axis with several values among the grouping axes",
                    g,
                    usable.iter().map(|s| s.as_str()),
                ))
            }
        }
        None => ["error_sd", "clearance"]
            .iter()
            .find(|k| usable.iter().any(|a| a == *k))
            .map(|k| k.to_string())
            .ok_or_else(|| {
                PrsmError::invalid(
                    "--target",
                    format!(
                        "needs a tolerance axis: error_sd or clearance as a grid axis with several values, or --tolerance-axis NAME (this run's: {})",
                        if usable.is_empty() {
                            "none".to_string()
                        } else {
                            usable.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
                        }
                    ),
                    "(no tolerance axis)",
                )
            }),
    }
}

/// Checks a yield target lies in (0, 1).
pub fn check_target(t: f64) -> Result<()> {
    if t > 0.0 && t < 1.0 {
        Ok(())
    } else {
        Err(PrsmError::invalid(
            "--target",
            "must be a yield strictly between 0 and 1, e.g. 0.95",
            t,
        ))
    }
}

/// The requirements of a run: `given` when not empty (`--require`), else the spec's.
pub fn requirements_of(m: &Manifest, given: &[Requirement]) -> Result<Vec<Requirement>> {
    let reqs = if given.is_empty() {
        requirement::from_manifest_spec(&m.spec)
    } else {
        given.to_vec()
    };
    requirement::check_metrics(&reqs, "--require", &m.metrics)?;
    Ok(reqs)
}

/// After `prsm run`: writes DIR/yield.csv by the grid axes when the spec has requirements;
/// returns the path written.
pub fn write_yield_for_run(dir: &Path) -> Result<Option<std::path::PathBuf>> {
    let m = Manifest::read(dir)?;
    let reqs = requirements_of(&m, &[])?;
    if reqs.is_empty() {
        return Ok(None);
    }
    let by = m.grid_axes();
    let rows = yield_table::compute(&dir.join("instances.csv"), &by, &reqs)?;
    let path = dir.join(YIELD_FILE);
    yield_table::write(&path, &by, &rows)?;
    Ok(Some(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::manifest::AxisRecord;

    fn axis(key: &str, kind: &str, values: serde_json::Value) -> AxisRecord {
        AxisRecord {
            key: key.into(),
            section: "model".into(),
            kind: kind.into(),
            values,
        }
    }

    #[test]
    fn an_axis_with_one_value_repeated_is_not_varied() {
        let m = Manifest {
            axes: vec![
                axis("clearance", "grid", serde_json::json!([1e-5, 1e-5, 1e-5])),
                axis(
                    "frequency",
                    "grid",
                    serde_json::json!([100.0, 200.0, 100.0]),
                ),
                axis("load_amplitude", "grid", serde_json::json!([8000.0])),
                axis(
                    "error_sd",
                    "random",
                    serde_json::json!({"uniform": [0.0, 1e-6]}),
                ),
            ],
            ..Manifest::default()
        };
        assert_eq!(varied_grid_axes(&m), ["frequency"]);
    }
}
