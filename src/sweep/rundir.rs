//! The files prsm writes into a run directory, and their removal by `--force`.
//!
//! `--force` must leave nothing of an earlier run next to a new one (a stale plot or summary
//! would be read as the new run's), and must not touch a file of the user's. So it removes the
//! files `prsm run` and `prsm merge` write ([`OUTPUT_FILES`]) and those `prsm stats` and
//! `prsm plot` write there under their default names, recognised by their whole name:
//! `summary_by_<axes>.csv` (axes joined by `+`, or `all`), `<y>_vs_<x>.svg`, `<metric>_map.svg`
//! and `sensitivity_<metric>[_cell<N>].svg`, where every part is a column name prsm writes (an
//! axis key, a metric, a probe channel, `t`, …); and the fixed names `prsm stats`, `report` and
//! `sensitivity` write ([`OUTPUT_FILES`]). Any other file stays.

use super::axes::sweepable_keys;
use crate::error::{PrsmError, Result};
use crate::metric::names as metric_names;
use crate::observe::Channel;
use crate::output::csv::{LEAD_COLUMNS, STATUS_COLUMNS};
use crate::scenario::ScenarioKind;
use std::path::Path;

/// Files `prsm run` and `prsm merge` write into a run directory.
pub const OUTPUT_FILES: &[&str] = &[
    "instances.csv",
    "summary.csv",
    "turning_points.csv",
    "error_ratio.csv",
    "responses.csv",
    "probes.csv",
    "pending.csv",
    "pending_probes.csv",
    "manifest.json",
    "yield.csv",
    "tolerance.csv",
    "report.html",
    "bode.svg",
    "bifurcation.svg",
    "sensitivity.csv",
    "sensitivity_s2.csv",
];

/// Temporary files and directories prsm leaves only when it is killed: the manifest's
/// temporary copy of earlier versions, and `prsm merge`'s staging directories. The atomic
/// writer's temporary files are recognised by their pattern (`output::atomic::temporary_of`).
pub const TEMPORARY_FILES: &[&str] = &[".manifest.json.tmp", MERGE_STAGING, MERGE_READY];

/// The directory inside `--out` where `prsm merge` writes before moving the files into place.
pub const MERGE_STAGING: &str = ".prsm-merge.partial";

/// [`MERGE_STAGING`] renamed once every merged file in it is complete: from then on the merge
/// only moves files, and a rerun of a killed merge finishes that move instead of starting over.
pub const MERGE_READY: &str = ".prsm-merge.ready";

/// The metric of `error_ratio.csv` (a `--y` of `prsm plot`).
const RATIO_COLUMN: &str = "delta_max_ratio";
/// The x column of probe time series (`prsm plot --x t`).
const TIME_COLUMN: &str = "t";

/// True for the name of a column `prsm plot` can draw or `prsm stats` can group by.
fn is_column(name: &str) -> bool {
    let scenarios = [ScenarioKind::Speed, ScenarioKind::Harmonic];
    LEAD_COLUMNS.contains(&name)
        || STATUS_COLUMNS.contains(&name)
        || name == RATIO_COLUMN
        || name == TIME_COLUMN
        || Channel::ALL.iter().any(|c| c.name() == name)
        || scenarios.iter().any(|&s| {
            metric_names(s).contains(&name) || sweepable_keys(s).iter().any(|k| k.name == name)
        })
}

/// True when a file named `name` in a run directory was written by prsm (see the module docs).
pub fn is_run_file(name: &str) -> bool {
    if OUTPUT_FILES.contains(&name) || TEMPORARY_FILES.contains(&name) {
        return true;
    }
    if let Some(target) = crate::output::atomic::temporary_of(name) {
        return is_run_file(target);
    }
    if let Some(by) = name
        .strip_prefix("summary_by_")
        .and_then(|s| s.strip_suffix(".csv"))
    {
        return by == "all" || by.split('+').all(is_column);
    }
    if let Some(stem) = name.strip_suffix(".svg") {
        // `prsm plot --map` writes `<metric>_map.svg`, `prsm sensitivity` writes
        // `sensitivity_<metric>.svg` (or `…_cell<N>.svg`).
        if stem.strip_suffix("_map").is_some_and(is_column) {
            return true;
        }
        if let Some(rest) = stem.strip_prefix("sensitivity_") {
            let metric = rest.rsplit_once("_cell").map_or(rest, |(m, n)| {
                if n.chars().all(|c| c.is_ascii_digit()) && !n.is_empty() {
                    m
                } else {
                    rest
                }
            });
            return is_column(metric);
        }
        // Column names hold `_`, so try every `_vs_` as the separator.
        return stem
            .match_indices("_vs_")
            .any(|(i, sep)| is_column(&stem[..i]) && is_column(&stem[i + sep.len()..]));
    }
    false
}

/// Removes every file of `dir` that prsm wrote (see [`is_run_file`]), and nothing else; returns
/// the names removed. A missing `dir` has nothing to remove.
pub fn remove_run_files(dir: &Path) -> Result<Vec<String>> {
    remove_run_files_but(dir, "")
}

/// [`remove_run_files`], sparing the entry named `keep` (the merge's staging directory while
/// its files are moved into place).
pub(super) fn remove_run_files_but(dir: &Path, keep: &str) -> Result<Vec<String>> {
    if !dir.is_dir() {
        return Ok(vec![]);
    }
    let mut removed = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| PrsmError::io(dir, e))? {
        let entry = entry.map_err(|e| PrsmError::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !is_run_file(&name) || name == keep {
            continue;
        }
        let path = entry.path();
        let kind = entry.file_type().map_err(|e| PrsmError::io(&path, e))?;
        // A directory is prsm's only as the merge's staging one: never empty another.
        let done = if !kind.is_dir() {
            std::fs::remove_file(&path)
        } else if name == MERGE_STAGING || name == MERGE_READY {
            std::fs::remove_dir_all(&path)
        } else {
            continue;
        };
        done.map_err(|e| PrsmError::io(&path, e))?;
        removed.push(name);
    }
    removed.sort();
    Ok(removed)
}
