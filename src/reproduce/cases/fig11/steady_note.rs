//! Figure 11's note on the steady state of its run, from the run's files.

use crate::error::Result;
use crate::format::number;
use crate::plot::Table;
use crate::reproduce::table::{col, num};
use crate::spec::Spec;
use std::path::Path;

/// The steady state of the run (docs/model.md §9): its response classes, settle lengths and
/// window-limited cells, from responses.csv, instances.csv and summary.csv; `None` for a run
/// without response classes.
pub(super) fn steady_note(dir: &Path, spec: &Spec) -> Result<Option<String>> {
    let rp = dir.join(crate::output::tables::RESPONSES_FILE);
    if !rp.exists() {
        return Ok(None);
    }
    let r = Table::read(&rp)?;
    let names = crate::observe::steady::Response::names();
    let mut classes = vec![];
    for n in &names {
        let c = col(&r, &n.replace('-', "_"), "responses.csv")?;
        let total: f64 = r.rows.iter().map(|row| num(row, c)).sum();
        if total > 0.0 {
            classes.push(format!("{} {n}", number(total)));
        }
    }
    let inst = Table::read(&dir.join("instances.csv"))?;
    let sc = col(&inst, "settled", "instances.csv")?;
    let mut settled: Vec<f64> = inst.rows.iter().map(|row| num(row, sc)).collect();
    let s = crate::stats::summarize(&mut settled);
    let t = Table::read(&dir.join("summary.csv"))?;
    let (mc, wc) = (
        col(&t, "metric", "summary.csv")?,
        col(&t, "window_limited", "summary.csv")?,
    );
    let limited = |m: &str| {
        t.rows
            .iter()
            .filter(|row| row[mc] == m && row[wc] == "true")
            .count()
    };
    let how = match spec.harmonic.settle_cycles {
        Some(n) => format!(
            "every instance settled a fixed {n} load periods (settle_cycles), so windows near \
             and above the resonance may still be in the transient"
        ),
        None => format!(
            "every instance settled until its metrics were steady, a median of {} load periods \
             (at most {}), instead of the fixed 10 of earlier versions, whose windows near and \
             above the resonance were still in the transient: that is why these curves and \
             turning points differ from a fixed-settle run's",
            number(s.p50),
            number(s.max)
        ),
    };
    Ok(Some(format!(
        "Steady state (docs/accuracy.md, \"Steady state\"): {how}. Response classes: {}. \
         Window-limited cells (a window error above steady_tol): {} for dyn_stiffness_h1, {} for \
         dyn_stiffness, of {}.",
        classes.join(", "),
        limited("dyn_stiffness_h1"),
        limited("dyn_stiffness"),
        t.rows
            .iter()
            .filter(|row| row[mc] == "dyn_stiffness")
            .count()
    )))
}
