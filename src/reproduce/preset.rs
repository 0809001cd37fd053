//! Editing a parsed preset for a `--quick` reduction.

use toml::{Table, Value};

/// The table `name` of `root`, created (or replacing a non-table value) when missing.
pub fn section<'a>(root: &'a mut Table, name: &str) -> &'a mut Table {
    let v = root
        .entry(name.to_string())
        .or_insert_with(|| Value::Table(Table::new()));
    if !v.is_table() {
        *v = Value::Table(Table::new());
    }
    v.as_table_mut().expect("a table was just put there")
}

/// Sets `key` of section `sec` to `v`.
pub fn set(root: &mut Table, sec: &str, key: &str, v: Value) {
    section(root, sec).insert(key.into(), v);
}

/// Sets the sweep axis `axis` (`[sweep.axes]`) to `v`.
pub fn set_axis(root: &mut Table, axis: &str, v: Value) {
    section(section(root, "sweep"), "axes").insert(axis.into(), v);
}

/// A list of floats.
pub fn floats(v: &[f64]) -> Value {
    Value::Array(v.iter().map(|x| Value::Float(*x)).collect())
}

/// An axis range `{ <kind> = [lo, hi], n = n }` (`kind`: `linear` or `log`).
pub fn range(kind: &str, lo: f64, hi: f64, n: i64) -> Value {
    let mut t = Table::new();
    t.insert(kind.into(), floats(&[lo, hi]));
    t.insert("n".into(), Value::Integer(n));
    Value::Table(t)
}
