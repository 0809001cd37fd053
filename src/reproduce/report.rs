//! What `prsm reproduce` records about one case: the types of `<case>/report.json`, which the
//! README writer reads back.

use super::case::Case;
use crate::error::{PrsmError, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// How our number compares with the seed's statement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Same direction and, where the seed gives a size, within the stated margin.
    Agrees,
    /// Same direction, a clearly different size.
    SameTrend,
    /// Opposite direction, or a different shape.
    Differs,
    /// The run gave no finite number to compare (e.g. every instance excluded).
    Unavailable,
}

impl Verdict {
    /// As written in the README.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::SameTrend => "same trend, different size",
            Verdict::Differs => "differs",
            Verdict::Unavailable => "not available",
        }
    }
}

/// One statement of the seed against our number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    /// What is compared.
    pub claim: String,
    /// The seed's statement.
    pub seed: String,
    /// Our number, computed from the CSV files.
    pub ours: String,
    /// Verdict.
    pub verdict: Verdict,
    /// Why ours differs (when it does).
    pub why: Option<String>,
}

/// A plot of the case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlotRecord {
    /// File name inside the case directory.
    pub file: String,
    /// Caption.
    pub caption: String,
    /// Number of series drawn.
    pub series: usize,
}

/// The validation against the reference, in brief.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationBrief {
    /// Instances compared.
    pub instances: Vec<u64>,
    /// Tolerance on the relative difference.
    pub tolerance: f64,
    /// (metric, instances compared, largest relative difference, within tolerance).
    #[serde(deserialize_with = "nan::metrics")]
    pub metrics: Vec<(String, u64, f64, bool)>,
    /// Instance of the largest difference, per metric (in `metrics` order).
    #[serde(default)]
    pub worst_instances: Vec<Option<u64>>,
    /// The cells compared through their means over draws, where a metric is ill-conditioned
    /// per instance: (metric, the cell's first instance, relative difference of the means,
    /// what it may be, within).
    #[serde(default, deserialize_with = "nan::cells")]
    pub cells: Vec<(String, u64, f64, f64, bool)>,
    /// Instances whose status failed on one path only.
    pub status_mismatches: usize,
    /// Everything within tolerance.
    pub pass: bool,
    /// Wall time of the backend on the sample, s.
    pub backend_s: f64,
    /// Wall time of the reference on the sample, s.
    pub reference_s: f64,
}

impl ValidationBrief {
    /// What is outside tolerance, one line each: the metric, its largest relative difference
    /// (and instance) against the tolerance; the count of status mismatches. Empty when it
    /// passes.
    pub fn failures(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .metrics
            .iter()
            .enumerate()
            .filter(|(_, m)| !m.3)
            .map(|(k, (name, compared, max, _))| {
                let worst = self
                    .worst_instances
                    .get(k)
                    .copied()
                    .flatten()
                    .map_or(String::new(), |i| format!(", instance {i}"));
                format!(
                    "{name}: largest relative difference {} ({compared} compared{worst}) > tolerance {}",
                    crate::format::percent(*max),
                    crate::format::percent(self.tolerance)
                )
            })
            .collect();
        for (metric, cell, d, allowed, ok) in &self.cells {
            if !ok {
                out.push(format!(
                    "{metric} (cell of instance {cell}): cell means differ by {} > the tolerance {} and the 95 % interval {}",
                    crate::format::percent(*d),
                    crate::format::percent(self.tolerance),
                    crate::format::percent(*allowed)
                ));
            }
        }
        if self.status_mismatches > 0 {
            out.push(format!(
                "{} instance(s) failed on one path only (status mismatch)",
                self.status_mismatches
            ));
        }
        out
    }
}

/// Everything the README says about one case (also written as `<case>/report.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseReport {
    /// The case.
    pub case: Case,
    /// Title.
    pub title: String,
    /// Whether the `--quick` reduction ran.
    pub quick: bool,
    /// prsm version that wrote it.
    pub prsm_version: String,
    /// Backend name.
    pub backend: String,
    /// Adapter or CPU description.
    pub adapter: String,
    /// Instances run.
    pub instances: u64,
    /// Instances per status.
    pub status_counts: BTreeMap<String, u64>,
    /// Instances compared with a run at half their step (error check and step check).
    pub reruns: u64,
    /// Instance-steps integrated (re-runs included).
    pub instance_steps: u64,
    /// Wall time of the simulation, s.
    pub simulate_s: f64,
    /// Wall time of the whole case (simulation, statistics, validation, report, plots), s.
    pub wall_s: f64,
    /// Validation against the reference.
    pub validation: Option<ValidationBrief>,
    /// The error check's bars per metric: (metric, largest numerical error of any cell, cells
    /// marked sensitive, cells).
    #[serde(default, deserialize_with = "nan::errors")]
    pub numerical_errors: Vec<(String, f64, u64, u64)>,
    /// The accuracy target the error check refined to (relative; the manifest's
    /// `numerical.target`), `None` when the run had no error check or predates the field.
    #[serde(default)]
    pub numerical_target: Option<f64>,
    /// (load frequency in Hz, steps per load period) of the instance with the fewest steps
    /// per period, from instances.csv; `None` for a speed case or a report that predates it.
    #[serde(default)]
    pub fewest_period_steps: Option<(f64, f64)>,
    /// The seed's statements against ours.
    pub findings: Vec<Finding>,
    /// Our key numbers by name (for tests and scripts).
    #[serde(deserialize_with = "nan::map")]
    pub numbers: BTreeMap<String, f64>,
    /// Plots.
    pub plots: Vec<PlotRecord>,
    /// Remarks on the comparison.
    pub notes: Vec<String>,
}

impl CaseReport {
    /// Writes `dir/report.json`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join("report.json");
        let text = serde_json::to_string_pretty(self).map_err(|source| PrsmError::Json {
            path: path.display().to_string(),
            source,
        })?;
        crate::output::atomic::write(&path, text + "\n")
    }

    /// Reads `dir/report.json`.
    pub fn read(dir: &Path) -> Result<CaseReport> {
        let path = dir.join("report.json");
        let text = std::fs::read_to_string(&path).map_err(|e| PrsmError::io(&path, e))?;
        serde_json::from_str(&text).map_err(|source| PrsmError::Json {
            path: path.display().to_string(),
            source,
        })
    }
}

/// JSON has no NaN: serde_json writes it as `null`; these read `null` back as NaN.
mod nan {
    use serde::{Deserialize, Deserializer};
    use std::collections::BTreeMap;

    pub fn map<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
        let m = BTreeMap::<String, Option<f64>>::deserialize(d)?;
        Ok(m.into_iter()
            .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
            .collect())
    }

    pub type Metric = (String, u64, f64, bool);

    pub fn metrics<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Metric>, D::Error> {
        let v = Vec::<(String, u64, Option<f64>, bool)>::deserialize(d)?;
        Ok(v.into_iter()
            .map(|(m, n, x, ok)| (m, n, x.unwrap_or(f64::NAN), ok))
            .collect())
    }

    pub type Cell = (String, u64, f64, f64, bool);

    pub fn cells<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Cell>, D::Error> {
        let v = Vec::<(String, u64, Option<f64>, Option<f64>, bool)>::deserialize(d)?;
        Ok(v.into_iter()
            .map(|(m, c, x, a, ok)| (m, c, x.unwrap_or(f64::NAN), a.unwrap_or(f64::NAN), ok))
            .collect())
    }

    pub type Errors = (String, f64, u64, u64);

    pub fn errors<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Errors>, D::Error> {
        let v = Vec::<(String, Option<f64>, u64, u64)>::deserialize(d)?;
        Ok(v.into_iter()
            .map(|(m, x, s, n)| (m, x.unwrap_or(f64::NAN), s, n))
            .collect())
    }
}
