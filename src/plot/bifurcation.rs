//! The bifurcation diagram: the once-per-period samples of x_N over the measuring window of each
//! harmonic instance (its `poincare` column, `[output] poincare`), against an axis. A period-k
//! response shows k points at its x, a non-periodic one a cloud.

use super::{legend_entry, Series, Style};
use crate::error::{PrsmError, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// The column of instances.csv that holds the samples (space-separated, m).
pub const POINCARE_COLUMN: &str = "poincare";

/// One marker series per value of `group` (or one), of every instance's Poincaré samples
/// against its `x`. An error names the spec key when the run kept no samples.
pub fn bifurcation_from_dir(dir: &Path, x: &str, group: Option<&str>) -> Result<Vec<Series>> {
    let path = dir.join("instances.csv");
    let t = super::data::Table::read(&path)?;
    let missing = |name: &str, what: &str| PrsmError::DataFile {
        path: path.display().to_string(),
        message: format!("has no column `{name}` ({what})"),
    };
    let xc = t.column(x).ok_or_else(|| missing(x, "--x"))?;
    let pc = t
        .column(POINCARE_COLUMN)
        .ok_or_else(|| missing(POINCARE_COLUMN, "a harmonic run of this version"))?;
    let gc = group
        .map(|g| t.column(g).ok_or_else(|| missing(g, "--group")))
        .transpose()?;
    let mut by: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for r in &t.rows {
        let Ok(xv) = r[xc].parse::<f64>() else {
            continue;
        };
        let key = gc.map_or(String::new(), |c| r[c].clone());
        let pts = by.entry(key).or_default();
        pts.extend(
            r[pc]
                .split_whitespace()
                .filter_map(|s| s.parse::<f64>().ok())
                .map(|v| (xv, v)),
        );
    }
    if by.values().all(Vec::is_empty) {
        return Err(PrsmError::DataFile {
            path: path.display().to_string(),
            message: "holds no Poincaré samples: set `[output] poincare = N` (samples per \
                      instance) in the spec and run it again"
                .into(),
        });
    }
    // Sorted by number where the group values are numbers (clearances), else as text.
    let mut entries: Vec<(String, Vec<(f64, f64)>)> = by.into_iter().collect();
    entries.sort_by(|a, b| match (a.0.parse::<f64>(), b.0.parse::<f64>()) {
        (Ok(x), Ok(y)) => x.total_cmp(&y),
        _ => a.0.cmp(&b.0),
    });
    Ok(entries
        .into_iter()
        .map(|(k, pts)| {
            let label = match group {
                Some(g) => legend_entry(g, &k),
                None => "x_N once per period".to_string(),
            };
            Series::line(label, pts).styled(Style::Dots)
        })
        .collect())
}
