//! What a run directory records about its sweep: the parts of `manifest.json` the plan fixes
//! (the parsed spec, the axes, the fingerprint that resume and merge compare).

use super::axes::AxisValues;
use super::expand::Plan;
use crate::error::{PrsmError, Result};
use crate::hash::fingerprint;
use crate::output::manifest::{AxisRecord, Manifest};
use crate::output::manifest::{NumericalRecord, SensitiveCell};
use crate::output::tables::Tables;
use crate::scenario::ScenarioKind;

fn json_err(what: &str, e: serde_json::Error) -> PrsmError {
    PrsmError::Json {
        path: what.into(),
        source: e,
    }
}

/// The manifest of a run of `plan` with the metric columns `metrics`, before the run (no run
/// state yet: the runner fills in the shard, the backend, the step and the counts).
pub fn manifest_for(plan: &Plan, metrics: &[&str]) -> Result<Manifest> {
    let spec = serde_json::to_value(&plan.base).map_err(|e| json_err("spec", e))?;
    let sweep = match &plan.original_sweep {
        Some(t) => serde_json::to_value(t).map_err(|e| json_err("sweep", e))?,
        None => serde_json::Value::Null,
    };
    let fingerprint = fingerprint(&format!("{spec}|{sweep}"));
    let axes = plan
        .axes
        .iter()
        .map(|a| {
            let (kind, values) = match &a.values {
                AxisValues::Grid(v) => ("grid", serde_json::to_value(v)),
                AxisValues::Random(d) => ("random", serde_json::to_value(d)),
            };
            Ok(AxisRecord {
                key: a.key.name.to_string(),
                section: a.key.section.name().to_string(),
                kind: kind.to_string(),
                values: values.map_err(|e| json_err("axes", e))?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Manifest {
        prsm_version: env!("CARGO_PKG_VERSION").to_string(),
        name: plan.base.name.clone(),
        scenario: match plan.base.scenario {
            ScenarioKind::Speed => "speed".into(),
            ScenarioKind::Harmonic => "harmonic".into(),
        },
        fingerprint,
        spec,
        sweep,
        mode: plan.mode.name().to_string(),
        seed: plan.base.seed,
        draws: plan.draws,
        samples: plan.samples,
        cells: plan.cells,
        axes,
        metrics: metrics.iter().map(|s| s.to_string()).collect(),
        instances: plan.total,
        state: "running".into(),
        ..Default::default()
    })
}

/// The error check's verdict from the summary rows.
pub fn numerical_record(error_check: &str, tables: &Tables) -> NumericalRecord {
    NumericalRecord {
        error_check: error_check.to_string(),
        target: crate::accuracy::ACCURACY_TARGET,
        max_error: tables
            .summary
            .iter()
            .map(|r| r.numerical_error)
            .filter(|e| e.is_finite())
            .reduce(f64::max),
        sensitive: tables
            .sensitive()
            .map(|r| SensitiveCell {
                cell: tables
                    .by
                    .iter()
                    .zip(&r.key)
                    .map(|(a, v)| format!("{a}={v}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                metric: r.metric.clone(),
                numerical_error: Some(r.numerical_error).filter(|e| e.is_finite()),
            })
            .collect(),
    }
}
