//! The spec as run, as a spec file: the parsed spec of manifest.json (every value, defaults
//! included) written back in the TOML form `prsm run` reads (`[solver] dt = "auto"`,
//! `[requirements] dyn_stiffness = ">= 8e7"`), with only the scenario section the run used.
//! Values are SI, as the spec's plain numbers are; keys that a run derives (a `null` in the
//! manifest: masses, stiffnesses from the geometry) are left out, as a spec leaves them.

use crate::analysis::requirement;
use crate::output::Manifest;
use serde_json::{Map, Value as Json};

/// The spec of `m` as TOML text, sections in the order a spec file has them.
pub fn render(m: &Manifest) -> String {
    let s = &m.spec;
    let mut o = String::new();
    for k in ["name", "scenario", "seed", "allow_implausible"] {
        if let Some(v) = s.get(k).filter(|v| !v.is_null()) {
            o += &format!("{k} = {}\n", value(v));
        }
    }
    let mut model = object(s.get("model"));
    if let Some(v) = s.get("clearances_file").filter(|v| !v.is_null()) {
        model.insert("clearances_file".into(), v.clone());
    }
    table(&mut o, "model", &model);
    // Only the scenario the run used: the other's defaults are noise here.
    if let Some(sc) = s.get("scenario").and_then(Json::as_str) {
        table(&mut o, sc, &object(s.get(sc)));
    }
    table(&mut o, "solver", &solver(s));
    let mut output = Map::new();
    for k in ["probes", "probe_samples", "poincare"] {
        if let Some(v) = s.get(k).filter(|v| !v.is_null()) {
            output.insert(k.into(), v.clone());
        }
    }
    table(&mut o, "output", &output);
    let reqs: Map<String, Json> = requirement::from_manifest_spec(s)
        .iter()
        .map(|r| {
            (
                r.metric.clone(),
                Json::String(format!("{} {:e}", r.op.symbol(), r.threshold)),
            )
        })
        .collect();
    table(&mut o, "requirements", &reqs);
    if let Json::Object(sweep) = &m.sweep {
        table(&mut o, "sweep", sweep);
    }
    o
}

/// `[solver]`: the step choice as the spec writes it, the reference's tolerance, the check.
fn solver(s: &Json) -> Map<String, Json> {
    let mut t = Map::new();
    match s.get("dt") {
        Some(Json::Object(o)) => {
            if let Some(f) = o.get("Auto") {
                t.insert("dt".into(), Json::String("auto".into()));
                t.insert("step_factor".into(), f.clone());
            } else if let Some(v) = o.get("Fixed") {
                t.insert("dt".into(), v.clone());
            }
        }
        Some(v) if !v.is_null() => {
            t.insert("dt".into(), v.clone());
        }
        _ => {}
    }
    for k in ["rtol", "error_check"] {
        if let Some(v) = s.get(k).filter(|v| !v.is_null()) {
            t.insert(k.into(), v.clone());
        }
    }
    t
}

/// The object at `v` (empty when it is none).
fn object(v: Option<&Json>) -> Map<String, Json> {
    match v {
        Some(Json::Object(o)) => o.clone(),
        _ => Map::new(),
    }
}

/// `[name]` and its keys (nulls left out), then its sub-tables as `[name.key]`; nothing for an
/// empty table.
fn table(o: &mut String, name: &str, t: &Map<String, Json>) {
    let leaves: Vec<(&String, &Json)> = t
        .iter()
        .filter(|(_, v)| !v.is_null() && !v.is_object())
        .collect();
    if !leaves.is_empty() {
        *o += &format!("\n[{name}]\n");
        for (k, v) in leaves {
            *o += &format!("{k} = {}\n", value(v));
        }
    }
    for (k, v) in t {
        if let Json::Object(sub) = v {
            table(o, &format!("{name}.{k}"), sub);
        }
    }
}

/// A value as TOML: numbers in the short form (`2e-5`, `16000.0`), objects inline.
fn value(v: &Json) -> String {
    match v {
        Json::Null => "\"\"".into(),
        Json::Bool(b) => b.to_string(),
        Json::Number(n) => match (n.as_i64(), n.as_u64(), n.as_f64()) {
            (Some(i), _, _) => i.to_string(),
            (_, Some(u), _) => u.to_string(),
            (_, _, Some(f)) => float(f),
            _ => n.to_string(),
        },
        Json::String(s) => toml::Value::String(s.clone()).to_string(),
        Json::Array(a) => format!(
            "[{}]",
            a.iter()
                .filter(|v| !v.is_null())
                .map(value)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Json::Object(m) => format!(
            "{{ {} }}",
            m.iter()
                .filter(|(_, v)| !v.is_null())
                .map(|(k, v)| format!("{k} = {}", value(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A float as TOML reads it back bit for bit (Rust's shortest round-trip digits): plain for
/// ordinary magnitudes (`16000.0`, `0.02`), with an exponent beyond (`2e-5`, `2.06e11`).
fn float(f: f64) -> String {
    if !f.is_finite() {
        return if f.is_nan() {
            "nan".into()
        } else if f > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let a = f.abs();
    if a == 0.0 || (1e-3..1e7).contains(&a) {
        let s = format!("{f:?}");
        if s.contains('.') || s.contains('e') {
            s
        } else {
            format!("{s}.0")
        }
    } else {
        format!("{f:e}")
    }
}
