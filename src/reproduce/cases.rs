//! The seed paper's cases as ready sweeps (`sweeps/*.toml`, embedded so `prsm reproduce` works
//! from any directory) and the reductions of `--quick`.

use crate::error::{PrsmError, Result};
use crate::spec::Spec;
use serde::{Deserialize, Serialize};
use std::path::Path;
use toml::{Table, Value};

/// One of the seed's cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Case {
    /// The rigid check against the seed's Adams model (ramp to 62.8 rad/s, 16 kN).
    Adams,
    /// Figure 9: friction response at three screw speeds.
    Fig9,
    /// Figure 10: friction response at five slide-roll ratios.
    Fig10,
    /// Figure 11: dynamic stiffness against frequency for three clearances.
    Fig11,
    /// Figure 12: deformation ratio with/without machining errors against load.
    Fig12,
}

/// Every case, in report order.
pub const CASES: [Case; 5] = [
    Case::Adams,
    Case::Fig9,
    Case::Fig10,
    Case::Fig11,
    Case::Fig12,
];

impl Case {
    /// Name of the case (its directory and spec file stem).
    pub fn name(self) -> &'static str {
        match self {
            Case::Adams => "adams",
            Case::Fig9 => "fig9",
            Case::Fig10 => "fig10",
            Case::Fig11 => "fig11",
            Case::Fig12 => "fig12",
        }
    }

    /// The case by name.
    pub fn from_name(name: &str) -> Option<Case> {
        CASES.into_iter().find(|c| c.name() == name)
    }

    /// One-line title.
    pub fn title(self) -> &'static str {
        match self {
            Case::Adams => "Rigid check (the seed's Adams comparison)",
            Case::Fig9 => "Figure 9: friction response against screw speed",
            Case::Fig10 => "Figure 10: friction response against slide-roll ratio",
            Case::Fig11 => "Figure 11: dynamic stiffness against frequency and clearance",
            Case::Fig12 => "Figure 12: deformation ratio with machining errors against load",
        }
    }

    /// The preset: the text of `sweeps/<case>.toml`.
    pub fn preset(self) -> &'static str {
        match self {
            Case::Adams => include_str!("../../sweeps/adams.toml"),
            Case::Fig9 => include_str!("../../sweeps/fig9.toml"),
            Case::Fig10 => include_str!("../../sweeps/fig10.toml"),
            Case::Fig11 => include_str!("../../sweeps/fig11.toml"),
            Case::Fig12 => include_str!("../../sweeps/fig12.toml"),
        }
    }

    /// Instances compared against the reference after the run (spread over the sweep).
    pub fn validation_sample(self, quick: bool) -> u64 {
        match (self, quick) {
            (_, true) => 1,
            (Case::Adams, false) => 1,
            (Case::Fig9, false) => 3,
            (Case::Fig10, false) => 5,
            (Case::Fig11, false) | (Case::Fig12, false) => 6,
        }
    }

    /// The spec text to run: the preset, or its `--quick` reduction.
    pub fn spec_text(self, quick: bool) -> Result<String> {
        if !quick {
            return Ok(self.preset().to_string());
        }
        let mut root: Table =
            self.preset()
                .parse()
                .map_err(|e: toml::de::Error| PrsmError::Spec {
                    path: format!("sweeps/{}.toml", self.name()),
                    message: e.to_string(),
                })?;
        quick_reduce(self, &mut root);
        Ok(format!(
            "# {}: `prsm reproduce --quick` reduction of sweeps/{}.toml\n{root}",
            self.name(),
            self.name()
        ))
    }

    /// The parsed spec to run.
    pub fn spec(self, quick: bool) -> Result<Spec> {
        Spec::parse(&self.spec_text(quick)?, self.name(), Path::new("."))
    }
}

fn section<'a>(root: &'a mut Table, name: &str) -> &'a mut Table {
    let v = root
        .entry(name.to_string())
        .or_insert_with(|| Value::Table(Table::new()));
    if !v.is_table() {
        *v = Value::Table(Table::new());
    }
    v.as_table_mut().expect("a table was just put there")
}

fn floats(v: &[f64]) -> Value {
    Value::Array(v.iter().map(|x| Value::Float(*x)).collect())
}

fn range(kind: &str, lo: f64, hi: f64, n: i64) -> Value {
    let mut t = Table::new();
    t.insert(kind.into(), floats(&[lo, hi]));
    t.insert("n".into(), Value::Integer(n));
    Value::Table(t)
}

/// The `--quick` reductions: few draws, few axis points, short runs. They keep the trends the
/// tests check (response time against speed and slide-roll ratio, stiffness against clearance
/// at low frequency, the error ratio against S_d), not the exact numbers.
fn quick_reduce(case: Case, root: &mut Table) {
    let set = |root: &mut Table, sec: &str, key: &str, v: Value| {
        section(root, sec).insert(key.into(), v);
    };
    match case {
        Case::Adams => {
            set(root, "speed", "duration", Value::Float(0.05));
            set(root, "output", "probe_samples", Value::Integer(501));
        }
        Case::Fig9 => {
            set(root, "speed", "duration", Value::Float(0.3));
            set(root, "output", "probe_samples", Value::Integer(1501));
        }
        Case::Fig10 => {
            set(root, "speed", "duration", Value::Float(0.15));
            set(root, "output", "probe_samples", Value::Integer(1501));
            let axes = section(section(root, "sweep"), "axes");
            axes.insert("slide_roll_ratio".into(), floats(&[0.1, 0.3, 0.5]));
        }
        Case::Fig11 => {
            set(root, "harmonic", "settle_cycles", Value::Integer(3));
            set(root, "harmonic", "measure_cycles", Value::Integer(2));
            set(root, "sweep", "draws", Value::Integer(2));
            let axes = section(section(root, "sweep"), "axes");
            axes.insert("frequency".into(), range("log", 100.0, 5000.0, 4));
        }
        Case::Fig12 => {
            set(root, "harmonic", "settle_cycles", Value::Integer(3));
            set(root, "harmonic", "measure_cycles", Value::Integer(2));
            set(root, "sweep", "draws", Value::Integer(4));
            let axes = section(section(root, "sweep"), "axes");
            axes.insert("error_sd".into(), floats(&[0.0, 0.44e-6, 1.1e-6]));
            axes.insert("load_amplitude".into(), floats(&[2000.0, 16000.0]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::Plan;

    #[test]
    fn presets_and_quick_reductions_parse() {
        for c in CASES {
            for quick in [false, true] {
                let spec = c
                    .spec(quick)
                    .unwrap_or_else(|e| panic!("{} {quick}: {e}", c.name()));
                let plan = Plan::new(&spec).unwrap();
                assert!(plan.total >= 1);
                assert_eq!(spec.name, c.name());
            }
        }
    }
}
