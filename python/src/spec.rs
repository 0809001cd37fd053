//! Specs from Python: a path, TOML text or a dict (as JSON), checked as `prsm run` checks them,
//! and the `mode = "points"` spec of `prsm.evaluate`.

use crate::errors::IntoPy;
use prsm::spec::Spec;
use prsm::sweep::axes::resolve_key;
use prsm::sweep::Plan;
use prsm::PrsmError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// The spec text, the name a spec without `name` takes, and the directory its relative paths
/// (a clearances file) start from.
pub struct Source {
    pub text: String,
    pub name: String,
    pub base_dir: PathBuf,
    /// The file the text was read from, which errors name.
    pub path: Option<PathBuf>,
}

impl Source {
    /// Parses and expands the spec: every error `prsm run` reports before it starts a run.
    pub fn plan(&self) -> prsm::Result<(Spec, Plan)> {
        let spec = Spec::parse_of(&self.text, &self.name, &self.base_dir, self.path.as_deref())?;
        let plan = Plan::new(&spec)?;
        Ok((spec, plan))
    }
}

/// The name of a spec given as text or a dict without `name`.
const INLINE: &str = "prsm";

fn source(
    kind: &str,
    value: &str,
    base_dir: Option<&str>,
    name: Option<&str>,
) -> prsm::Result<Source> {
    let inline = name.unwrap_or(INLINE).to_string();
    let base = |dflt: &Path| base_dir.map_or_else(|| dflt.to_path_buf(), PathBuf::from);
    match kind {
        "path" => {
            let path = Path::new(value);
            let (_, text, name, dir) = Spec::read(path)?;
            Ok(Source {
                text,
                name,
                base_dir: base(&dir),
                path: Some(path.to_path_buf()),
            })
        }
        "toml" => Ok(Source {
            text: value.to_string(),
            name: inline,
            base_dir: base(Path::new("")),
            path: None,
        }),
        "json" => {
            let table: Table = serde_json::from_str(value).map_err(|e| PrsmError::Spec {
                path: "(dict)".into(),
                message: format!("cannot be written as TOML: {e}"),
            })?;
            Ok(Source {
                text: toml::to_string(&table).map_err(|e| PrsmError::Spec {
                    path: "(dict)".into(),
                    message: format!("cannot be written as TOML: {e}"),
                })?,
                name: inline,
                base_dir: base(Path::new("")),
                path: None,
            })
        }
        other => Err(PrsmError::invalid(
            "kind",
            "must be \"path\", \"toml\" or \"json\"",
            other,
        )),
    }
}

/// Reads and checks a spec; returns `(toml, name, base_dir, description)` where `name` is what
/// a spec without one is called (the file's stem, else `name` or `prsm`) and the description is
/// JSON: scenario, mode, axes, instances, notices.
#[pyfunction]
#[pyo3(signature = (kind, value, base_dir=None, name=None))]
pub fn load_spec(
    kind: &str,
    value: &str,
    base_dir: Option<&str>,
    name: Option<&str>,
) -> PyResult<(String, String, String, String)> {
    let src = source(kind, value, base_dir, name).py_err()?;
    let (spec, plan) = src.plan().py_err()?;
    let info = serde_json::json!({
        "name": spec.name,
        "scenario": spec.scenario.name(),
        "mode": plan.mode.name(),
        "axes": plan.axis_names(),
        "instances": plan.total,
        "draws": plan.draws,
        "seed": spec.seed,
        "notices": plan.notices(),
    });
    Ok((
        src.text,
        src.name,
        src.base_dir.display().to_string(),
        info.to_string(),
    ))
}

/// The spec with its `[sweep]` replaced by `mode = "points"`: `keys[k]` takes the values
/// `columns[k]` (an integer key as TOML integers), axes in the order given, `draws`
/// machining-error draws per point.
#[pyfunction]
pub fn points_spec(
    text: &str,
    name: &str,
    base_dir: &str,
    keys: Vec<String>,
    columns: Vec<Vec<f64>>,
    draws: i64,
) -> PyResult<String> {
    let src = Source {
        text: text.to_string(),
        name: name.to_string(),
        base_dir: PathBuf::from(base_dir),
        path: None,
    };
    let (spec, _) = src.plan().py_err()?;
    let mut root: Table = text
        .parse()
        .map_err(|e: toml::de::Error| PrsmError::Spec {
            path: "(spec)".into(),
            message: e.to_string(),
        })
        .py_err()?;
    let mut axes = Table::new();
    for (key, column) in keys.iter().zip(&columns) {
        let integer = resolve_key(spec.scenario, key).py_err()?.integer;
        let values = column
            .iter()
            .map(|&x| {
                if integer && x.fract() == 0.0 && x.abs() < 2f64.powi(53) {
                    Value::Integer(x as i64)
                } else {
                    Value::Float(x)
                }
            })
            .collect();
        axes.insert(key.clone(), Value::Array(values));
    }
    let mut sweep = Table::new();
    sweep.insert("mode".into(), Value::String("points".into()));
    // Checked by the sweep's own rule (`sweep.draws`, which Python names `draws`).
    sweep.insert("draws".into(), Value::Integer(draws));
    sweep.insert(
        "order".into(),
        Value::Array(keys.iter().cloned().map(Value::String).collect()),
    );
    sweep.insert("axes".into(), Value::Table(axes));
    root.insert("sweep".into(), Value::Table(sweep));
    Ok(toml::to_string(&root).expect("a parsed table writes as TOML"))
}
