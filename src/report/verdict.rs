//! The verdicts of a run in words, for `prsm run`'s last lines and the report's summary alike:
//! the error check (numerical error), the validation against the reference, and the steady
//! state of a harmonic run's windows.

use crate::error::Result;
use crate::format::{cell_key, percent};
use crate::output::manifest::NumericalRecord;
use crate::plot::Table;
use std::path::Path;

/// Sensitive cells named before the rest is left to summary.csv.
const NAMED_CELLS: usize = 5;

/// One verdict: whether the run passed it (`None`: not measured) and what it says.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// `Some(true)`: within its target; `Some(false)`: not; `None`: not measured.
    pub pass: Option<bool>,
    /// The sentence (lines after the first list the cells that fail).
    pub text: String,
}

impl Verdict {
    fn new(pass: Option<bool>, text: impl Into<String>) -> Self {
        Verdict {
            pass,
            text: text.into(),
        }
    }
}

/// The error check's verdict: the largest numerical error against its target, or the sensitive
/// cells, each in display units (`frequency = 769.6 Hz`).
pub fn numerical(n: &NumericalRecord) -> Verdict {
    if n.error_check == "off" {
        return Verdict::new(None, "numerical error: not checked (error_check = \"off\")");
    }
    let Some(max) = n.max_error else {
        return Verdict::new(None, "numerical error: no instance compared");
    };
    let mut s = format!(
        "numerical error: largest {} per cell (target {})",
        percent(max),
        percent(n.target)
    );
    if n.sensitive.is_empty() {
        s.push_str(", every cell converged");
        return Verdict::new(Some(true), s);
    }
    s.push_str(&format!(
        "; {} (cell, metric) sensitive (still moving at dt/8):",
        n.sensitive.len()
    ));
    for c in n.sensitive.iter().take(NAMED_CELLS) {
        s.push_str(&format!(
            "\n  {} at {}: spread {}",
            c.metric,
            cell_key(&c.cell),
            c.numerical_error
                .map_or("unbounded (a run failed)".to_string(), percent)
        ));
    }
    if n.sensitive.len() > NAMED_CELLS {
        s.push_str(&format!(
            "\n  … {} more in summary.csv (sensitive = true)",
            n.sensitive.len() - NAMED_CELLS
        ));
    }
    Verdict::new(Some(false), s)
}

/// The validation against the reference (`prsm run --validate N`), from manifest.json.
pub fn validation(v: Option<&serde_json::Value>) -> Verdict {
    let Some(v) = v.filter(|v| !v.is_null()) else {
        return Verdict::new(
            None,
            "validation: not run (prsm run --validate N compares N instances with the reference)",
        );
    };
    let pass = v.get("pass").and_then(serde_json::Value::as_bool);
    let n = v
        .get("instances")
        .and_then(serde_json::Value::as_array)
        .map_or(0, Vec::len);
    let tol = v.get("tolerance").and_then(serde_json::Value::as_f64);
    let worst = v
        .get("metrics")
        .and_then(serde_json::Value::as_array)
        .into_iter()
        .flatten()
        .filter_map(|m| m.get("max_rel_diff").and_then(serde_json::Value::as_f64))
        .filter(|d| d.is_finite())
        .reduce(f64::max);
    let backend = v
        .get("backend")
        .and_then(serde_json::Value::as_str)
        .unwrap_or("the backend");
    let mut s = format!(
        "validation: {} against the reference on {n} instances",
        match pass {
            Some(true) => "passed",
            Some(false) => "FAILED",
            None => "recorded",
        }
    );
    s += &format!(" ({backend}");
    if let Some(w) = worst {
        s += &format!(", largest relative difference {}", percent(w));
    }
    if let Some(t) = tol {
        s += &format!(", tolerance {}", percent(t));
    }
    s.push(')');
    Verdict::new(pass, s)
}

/// The steady state of a harmonic run: the (cell, metric) rows of summary.csv whose window
/// error exceeds its target (`window_limited`) and the non-periodic instances of responses.csv.
/// `None` for a run without those columns (a speed run).
pub fn steady(dir: &Path) -> Result<Option<Verdict>> {
    let summary = dir.join("summary.csv");
    if !summary.exists() {
        return Ok(None);
    }
    let t = Table::read(&summary)?;
    let Some(wl) = t.column("window_limited") else {
        return Ok(None);
    };
    let limited = t.rows.iter().filter(|r| truthy(&r[wl])).count();
    let (mut n, mut non_periodic) = (0u64, 0u64);
    let responses = dir.join("responses.csv");
    if responses.exists() {
        let r = Table::read(&responses)?;
        if let (Some(ni), Some(pi)) = (r.column("n"), r.column("non_periodic")) {
            for row in &r.rows {
                n += row[ni].parse::<u64>().unwrap_or(0);
                non_periodic += row[pi].parse::<u64>().unwrap_or(0);
            }
        }
    }
    let mut s = if limited == 0 {
        "steady state: every window error within its target (steady_tol)".to_string()
    } else {
        format!(
            "steady state: {limited} of {} (cell, metric) rows window-limited (window error over steady_tol; summary.csv window_limited)",
            t.rows.len()
        )
    };
    if n > 0 {
        s += &format!("; {non_periodic} of {n} instances non-periodic");
    }
    // A non-periodic response is the mechanism's, not an error of the run: it is said, not failed.
    Ok(Some(Verdict::new(Some(limited == 0), s)))
}

/// A CSV boolean.
pub(super) fn truthy(s: &str) -> bool {
    matches!(s.trim(), "true" | "1")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::manifest::SensitiveCell;

    #[test]
    fn sensitive_cells_are_named_in_display_units() {
        let n = NumericalRecord {
            error_check: "cell".into(),
            target: 0.005,
            max_error: Some(0.468),
            sensitive: vec![SensitiveCell {
                cell: "frequency=7.696136340726077e2, clearance=2e-5".into(),
                metric: "dyn_stiffness".into(),
                numerical_error: Some(0.468),
            }],
        };
        let v = numerical(&n);
        assert_eq!(v.pass, Some(false));
        assert!(
            v.text.contains(
                "dyn_stiffness at frequency = 769.6 Hz, clearance = 0.02 mm: spread 46.8 %"
            ),
            "{}",
            v.text
        );
        assert!(!v.text.contains("e2"), "{}", v.text);
    }
}
