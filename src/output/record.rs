//! One instance's metrics as a JSON object: what `prsm simulate --json` prints and what
//! `prsm.simulate` in Python returns, written once.

use crate::observe::Metrics;
use serde_json::{Map, Number, Value};

/// A float as JSON: NaN and ±∞, which JSON lacks, as `null`.
fn float(v: f64) -> Value {
    Number::from_f64(v).map_or(Value::Null, Into::into)
}

/// The metrics of one instance: its status, every scalar metric of its scenario, the
/// steady-state report of a harmonic run (response class, periods settled and measured, window
/// tolerance, each metric's window error under the `instances.csv` column name), and the
/// evaluation counts. The caller adds what it knows of the run (name, backend, wall time).
pub fn metrics(m: &Metrics) -> Map<String, Value> {
    let mut obj = Map::new();
    obj.insert("status".into(), m.status.name().into());
    for (k, v) in m.values() {
        obj.insert(k.into(), float(v));
    }
    if let Some(st) = &m.steady {
        obj.insert("response".into(), st.response.name().into());
        obj.insert("settled".into(), st.settled.into());
        obj.insert("measured".into(), st.measured.into());
        obj.insert("window_tol".into(), st.tol.into());
        for (k, e) in &st.errors {
            obj.insert(super::csv::window_error_column(k), float(*e));
        }
    }
    obj.insert("evaluations".into(), m.evaluations.into());
    obj.insert("rejected".into(), m.rejected.into());
    obj
}
