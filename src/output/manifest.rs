//! `manifest.json`: what was run, how, on what, and how it went.
//!
//! Plain records, read and written here; the sweep fills them in (`crate::sweep::record`).

use crate::error::{PrsmError, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The `mode` of a sweep of listed points (`crate::sweep::Mode::Points` is named by it), whose
/// axes are zipped, not crossed: the one mode a reader of a manifest reads otherwise.
pub const POINTS_MODE: &str = "points";

/// One axis as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisRecord {
    /// Bare key (the CSV column).
    pub key: String,
    /// Section it sets.
    pub section: String,
    /// `grid` or `random`.
    pub kind: String,
    /// The values (grid axes), or the distribution (random axes) as `{"uniform": [a, b]}`.
    pub values: serde_json::Value,
}

/// Timings of a run, s.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Start of this invocation, seconds since the Unix epoch.
    pub started_unix: f64,
    /// Wall time of this invocation, s.
    pub wall_s: f64,
    /// Wall time spent integrating (batches, re-runs, writing rows), s.
    pub simulate_s: f64,
    /// Wall time of the statistics, s.
    pub statistics_s: f64,
    /// Instance-steps integrated by this invocation.
    pub instance_steps: u64,
    /// instance_steps / simulate_s.
    pub instance_steps_per_s: f64,
    /// Wall time of earlier invocations of a resumed run, s.
    pub earlier_wall_s: f64,
    /// Instance-steps of every run the engine made: the reported ones, the error checks', the
    /// refinements' and the speculative runs made again at a cell's refined step; not those of
    /// the spare runs dropped (`spare_runs` − `spare_runs_used`).
    #[serde(default)]
    pub engine_steps: u64,
    /// engine_steps / simulate_s: the engine's throughput.
    #[serde(default)]
    pub engine_steps_per_s: f64,
    /// Batches (engine calls) of this invocation.
    #[serde(default)]
    pub batches: u64,
    /// Runs in those batches.
    #[serde(default)]
    pub runs: u64,
    /// Speculative first runs made again because their cell's check refined the step.
    #[serde(default)]
    pub speculative_reruns: u64,
    /// Refinement rungs started ahead on lanes that would otherwise idle (lane engines, last
    /// batch); counted in `runs` only where their ladder asked for them.
    #[serde(default)]
    pub spare_runs: u64,
    /// Those that became a rung of their ladder; the others were dropped, and their steps are
    /// in no count.
    #[serde(default)]
    pub spare_runs_used: u64,
}

/// Step sizes of the sweep's points, s.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// `auto` or the spec's fixed step.
    pub choice: String,
    /// Smallest grid step of any point, s.
    pub min: f64,
    /// Largest grid step of any point, s.
    pub max: f64,
}

/// The error check's verdict of a run (docs/accuracy.md).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NumericalRecord {
    /// `[solver] error_check`: `cell`, `all` or `off`.
    pub error_check: String,
    /// The accuracy target of the check (relative).
    pub target: f64,
    /// Largest numerical error of any cell and metric (`None`: no instance compared; JSON has no
    /// NaN).
    pub max_error: Option<f64>,
    /// The (cell, metric) pairs that did not converge within the target.
    pub sensitive: Vec<SensitiveCell>,
}

/// A cell and metric the error check could not converge.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SensitiveCell {
    /// The cell's axis values, `axis=value` joined by `, `.
    pub cell: String,
    /// Metric.
    pub metric: String,
    /// Its measured spread (`None` where the runs could not be compared, one having failed).
    pub numerical_error: Option<f64>,
}

/// The shard a run directory holds: the instances whose id ≡ `index` (mod `count`); the
/// sweep's `Shard` converts to and from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardRecord {
    /// K, from 0.
    pub index: u64,
    /// N ≥ 1.
    pub count: u64,
}

impl Default for ShardRecord {
    /// The whole sweep: shard 0 of 1.
    fn default() -> Self {
        ShardRecord { index: 0, count: 1 }
    }
}

/// The manifest.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// prsm version that wrote it.
    pub prsm_version: String,
    /// Study name.
    pub name: String,
    /// `speed` or `harmonic`.
    pub scenario: String,
    /// Hash of the parsed spec and sweep: resume and merge accept only equal fingerprints.
    pub fingerprint: String,
    /// The parsed spec (every value, defaults included).
    pub spec: serde_json::Value,
    /// The `[sweep]` table as given.
    pub sweep: serde_json::Value,
    /// `grid`, `monte-carlo` or `lhs`.
    pub mode: String,
    /// Machining-error seed.
    pub seed: u64,
    /// Draws per point.
    pub draws: u64,
    /// Points per cell.
    pub samples: u64,
    /// Grid cells.
    pub cells: u64,
    /// Axes in expansion order.
    pub axes: Vec<AxisRecord>,
    /// Metric columns of instances.csv.
    pub metrics: Vec<String>,
    /// Instances in the whole sweep.
    pub instances: u64,
    /// This directory's shard.
    pub shard: ShardRecord,
    /// Instances of this shard.
    pub shard_instances: u64,
    /// Instances finished and written to `instances.csv` (a prefix of the shard's ids),
    /// updated after every batch.
    pub completed: u64,
    /// Instances finished beyond that prefix, held in `pending.csv` until it reaches them
    /// (src/sweep/runner.rs); 0 once the run is complete, and then not written.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub pending: u64,
    /// The seal of `instances.csv` (`super::seal`): its length and hash after the batches
    /// committed, updated after each. Absent in directories written before prsm sealed them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seal: Option<super::seal::Seal>,
    /// `running`, `interrupted` or `complete`.
    pub state: String,
    /// Backend name.
    pub backend: String,
    /// Hardware the backend ran on.
    pub adapter: String,
    /// Steps.
    pub dt: StepRecord,
    /// Instances per batch.
    pub batch_size: u64,
    /// Worker threads.
    pub threads: u64,
    /// Instances the error check or the step check compared with a run at half their step.
    pub reruns: u64,
    /// The error check's verdict (complete runs).
    #[serde(default)]
    pub numerical: Option<NumericalRecord>,
    /// Instances per final status.
    pub status_counts: BTreeMap<String, u64>,
    /// Timings.
    pub timings: Timings,
    /// Estimated peak memory of the run, bytes (the check against available memory).
    pub memory_estimate_bytes: u64,
    /// Peak resident memory (VmHWM) when the integration finished, KiB.
    pub peak_rss_simulation_kib: Option<u64>,
    /// Peak resident memory (VmHWM) at the end, statistics included, KiB.
    pub peak_rss_kib: Option<u64>,
    /// Validation against the reference, when asked for (`--validate N`).
    pub validation: Option<serde_json::Value>,
    /// Shard directories this one was merged from.
    pub merged_from: Vec<String>,
    /// Files of the run.
    pub outputs: Vec<String>,
}

impl Manifest {
    /// Axis columns.
    pub fn axis_names(&self) -> Vec<String> {
        self.axes.iter().map(|a| a.key.clone()).collect()
    }

    /// Grid axis columns (the default grouping of the statistics).
    pub fn grid_axes(&self) -> Vec<String> {
        self.axes
            .iter()
            .filter(|a| a.kind == "grid")
            .map(|a| a.key.clone())
            .collect()
    }

    /// Checks that every name of `given` (the value of `option`) is a metric of this run;
    /// an unknown one is a user error naming the nearest.
    pub fn check_metrics(&self, option: &str, given: &[String]) -> Result<()> {
        match given.iter().find(|x| !self.metrics.contains(x)) {
            None => Ok(()),
            Some(x) => Err(crate::suggest::unknown_name(
                option,
                "metric",
                x,
                self.metrics.iter().map(String::as_str),
            )),
        }
    }

    /// Reads `dir/manifest.json`.
    pub fn read(dir: &Path) -> Result<Manifest> {
        // A directory that is not there is what the user got wrong, not its manifest.
        if !dir.is_dir() {
            return Err(PrsmError::Io {
                path: dir.display().to_string(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such run directory"),
            });
        }
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|e| PrsmError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        serde_json::from_str(&text).map_err(|e| PrsmError::Spec {
            path: path.display().to_string(),
            message: format!("not a prsm manifest: {e}"),
        })
    }

    /// Writes `dir/manifest.json` whole or not at all ([`super::atomic`]), so it is never torn.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join("manifest.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| PrsmError::Json {
            path: path.display().to_string(),
            source: e,
        })?;
        super::atomic::write(&path, text + "\n")
    }
}

/// Peak resident set size of this process (VmHWM in /proc/self/status), KiB; `None` off Linux.
pub fn peak_rss_kib() -> Option<u64> {
    proc_status_kib("VmHWM:")
}

/// Current resident set size (VmRSS), KiB.
pub fn rss_kib() -> Option<u64> {
    proc_status_kib("VmRSS:")
}

fn proc_status_kib(field: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with(field))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Memory the system can still hand out (MemAvailable in /proc/meminfo), bytes.
pub fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib: u64 = s
        .lines()
        .find(|l| l.starts_with("MemAvailable:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kib * 1024)
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}
