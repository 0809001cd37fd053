//! `mode = "points"` through the binary: each listed point gives the rows of its grid cell, the
//! run directory passes the checks every command makes of its rows, and a row moved to another
//! point is caught by them.

use crate::common::sweep::{edit_field, ok, prsm, read, run_cpu, setup, text, unseal, SPEC};

/// Three of SPEC's six cells as listed points, out of order (the last grid cell first).
const POINTS: &str = r#"
[sweep]
mode = "points"
draws = 3
[sweep.axes]
frequency = [3000.0, 1000.0, 2100.0]
error_sd = [1.1e-6, 0.0, 1.1e-6]
"#;

/// SPEC with its `[sweep]` replaced by POINTS.
fn points_spec() -> String {
    let base = &SPEC[..SPEC.find("[sweep]").expect("SPEC has a sweep")];
    format!("{base}{POINTS}")
}

/// The rows of `instances.csv` by (frequency, error_sd, draw), without the instance id.
fn rows_by_cell(csv: &str) -> std::collections::BTreeMap<(String, String, String), String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (f, e, d) = (col("frequency"), col("error_sd"), col("draw"));
    lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            let key = (v[f].to_string(), v[e].to_string(), v[d].to_string());
            (key, v[1..].join(","))
        })
        .collect()
}

#[test]
fn listed_points_give_their_grid_cells_rows_and_pass_the_checks() {
    let (dir, _) = setup(SPEC);
    let d = dir.path();
    ok(&run_cpu(d, "grid", &[]));
    std::fs::write(d.join("spec.toml"), points_spec()).unwrap();
    ok(&run_cpu(d, "points", &[]));
    let grid = rows_by_cell(&text(&read(d.join("grid/instances.csv"))));
    let points_csv = text(&read(d.join("points/instances.csv")));
    let points = rows_by_cell(&points_csv);
    assert_eq!(points.len(), 9, "3 points x 3 draws");
    for (cell, row) in &points {
        assert_eq!(
            Some(row),
            grid.get(cell),
            "point {cell:?}: its grid cell's row"
        );
    }
    // In the order listed: point 0 (3000 Hz) first; the columns alphabetical, as in a grid.
    let first = points_csv.lines().nth(1).unwrap();
    assert!(first.starts_with("0,0,1.1e-6,3e3,"), "{first}");
    // Every command that reads the rows checks them against the manifest first.
    let o = prsm(d, &["stats", "points"]);
    ok(&o);
    assert!(text(&o.stdout).contains("wrote"), "{}", text(&o.stdout));
    let summary = text(&read(d.join("points/summary.csv")));
    assert!(summary.lines().count() > 3, "{summary}");
}

#[test]
fn a_row_moved_to_another_point_is_refused_naming_the_line() {
    let (dir, _) = setup(&points_spec());
    let d = dir.path();
    ok(&run_cpu(d, "points", &[]));
    unseal(&d.join("points"));
    // Instance 0 belongs to point 0 (3000 Hz); 1000 Hz is point 1's value, a listed one.
    edit_field(&d.join("points/instances.csv"), 2, "frequency", "1e3");
    let o = prsm(d, &["stats", "points"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("line 2: instance 0 has frequency = 1e3 where its cell has 3e3"),
        "{err}"
    );
}
