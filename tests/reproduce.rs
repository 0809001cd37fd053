//! `prsm reproduce all --quick` end to end (the CI-sized reductions of the seed's cases, on the
//! auto backend): the trends that hold at reduced size, read straight from the CSV files the run
//! wrote — not exact numbers — and the README and plots that go with them.
//!
//! - response time falls with screw speed (fig9) and with slide-roll ratio (fig10);
//! - at the lowest frequency the mean dynamic stiffness falls as the clearance grows (fig11);
//! - every paired error ratio is ≥ 1 and the mean ratio grows with S_d (fig12);
//! - the rigid check's steady velocity is within 1e-3 of a·ω (adams).
//!
//! The turning-point trend of fig11 needs the full frequency resolution: it is checked on the
//! full run and reported in results/README.md, whichever way it comes out.

use prsm::plot::Table;
use prsm::reproduce::{CaseReport, CASES};
use std::path::Path;
use std::process::Command;

use crate::common::svg as plot_helpers;

const BIN: &str = env!("CARGO_BIN_EXE_prsm");

/// The rigid check's steady-state velocity error bound (the acceptance bound; the seed
/// reports 0.5 % against Adams, f32 on the GPU gives about 2e-4).
const ADAMS_VELOCITY_ERROR: f64 = 1e-3;

fn num(t: &Table, row: &[String], c: &str) -> f64 {
    row[t.column(c).unwrap_or_else(|| panic!("column {c}"))]
        .parse()
        .unwrap_or(f64::NAN)
}

/// (axis value, metric) of every row, sorted by the axis.
fn by_axis(t: &Table, axis: &str, metric: &str) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = t
        .rows
        .iter()
        .map(|r| (num(t, r, axis), num(t, r, metric)))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

fn strictly_falling(v: &[(f64, f64)]) -> bool {
    v.windows(2).all(|w| w[1].1 < w[0].1)
}

fn reproduce(out: &Path, args: &[&str]) {
    let o = Command::new(BIN)
        .arg("reproduce")
        .args(args)
        .args(["--quick", "--quiet", "--out"])
        .arg(out)
        .output()
        .expect("prsm runs");
    // Exit 1 with the validation message is a finished run whose validation is outside
    // tolerance (fig12 on the quick presets until the accuracy issue lands): every file is
    // written and the trends are checked below. Any other failure fails the test.
    let err = String::from_utf8_lossy(&o.stderr);
    let validation_only = o.status.code() == Some(1)
        && err.contains("error: validation against the reference outside tolerance in ")
        && err.lines().filter(|l| l.starts_with("error:")).count() == 1;
    assert!(
        o.status.success() || validation_only,
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn reproduce_all_quick_keeps_the_seeds_trends() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    reproduce(out, &["all"]);

    // adams: steady velocity against a·ω.
    let t = Table::read(&out.join("adams/instances.csv")).unwrap();
    let err = num(&t, &t.rows[0], "velocity_error");
    assert!(
        err.abs() < ADAMS_VELOCITY_ERROR,
        "adams velocity error {err}"
    );

    // fig9, fig10: response time falls with speed and with slide-roll ratio.
    for (case, axis, n) in [("fig9", "omega", 3), ("fig10", "slide_roll_ratio", 3)] {
        let t = Table::read(&out.join(case).join("instances.csv")).unwrap();
        let v = by_axis(&t, axis, "response_time");
        assert_eq!(v.len(), n, "{case}");
        assert!(
            v.iter().all(|p| p.1.is_finite() && p.1 > 0.0),
            "{case}: {v:?}"
        );
        assert!(
            strictly_falling(&v),
            "{case}: response time against {axis}: {v:?}"
        );
    }

    // fig11: at the lowest frequency the mean stiffness falls as the clearance grows.
    let s = Table::read(&out.join("fig11/summary.csv"))
        .unwrap()
        .filter("metric", "dyn_stiffness");
    let f_min = s
        .rows
        .iter()
        .map(|r| num(&s, r, "frequency"))
        .fold(f64::INFINITY, f64::min);
    let low = Table {
        header: s.header.clone(),
        rows: s
            .rows
            .iter()
            .filter(|r| num(&s, r, "frequency") == f_min)
            .cloned()
            .collect(),
    };
    let k = by_axis(&low, "clearance", "mean");
    assert_eq!(k.len(), 3, "{k:?}");
    assert!(
        strictly_falling(&k),
        "K_d at {f_min} Hz against clearance: {k:?}"
    );

    // fig12: every paired ratio ≥ 1; the mean ratio grows with S_d at every load.
    let r = Table::read(&out.join("fig12/error_ratio.csv"))
        .unwrap()
        .filter("metric", "delta_max_ratio");
    assert!(!r.rows.is_empty());
    for row in &r.rows {
        assert!(num(&r, row, "min") >= 1.0, "a ratio below 1: {row:?}");
        assert_eq!(num(&r, row, "n_excluded"), 0.0, "{row:?}");
    }
    let loads: Vec<String> = {
        let c = r.column("load_amplitude").unwrap();
        let mut v: Vec<String> = r.rows.iter().map(|row| row[c].clone()).collect();
        v.sort();
        v.dedup();
        v
    };
    assert!(loads.len() >= 2);
    for l in &loads {
        let at = r.filter("load_amplitude", l);
        let m = by_axis(&at, "error_sd", "mean");
        assert!(m.len() >= 2, "{m:?}");
        assert!(
            m.windows(2).all(|w| w[1].1 > w[0].1),
            "mean ratio against S_d at {l} N: {m:?}"
        );
    }

    // The README names every case and shows plots that exist, are valid SVG and hold the
    // series the report says.
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    for c in CASES {
        assert!(
            readme.contains(&format!("## {} — ", c.name())),
            "{}",
            c.name()
        );
        let rep = CaseReport::read(&out.join(c.name())).unwrap();
        assert!(rep.quick);
        assert!(!rep.findings.is_empty(), "{}", c.name());
        // The findings are the case's claim table, in order, whatever the numbers came out as.
        let said: Vec<(&str, &str)> = rep
            .findings
            .iter()
            .map(|f| (f.claim.as_str(), f.seed.as_str()))
            .collect();
        let claims = c.claims();
        let table: Vec<(&str, &str)> = claims
            .iter()
            .map(|k| (k.claim.as_str(), k.seed.as_str()))
            .collect();
        assert_eq!(said, table, "{}: findings against its claims", c.name());
        assert!(
            rep.validation.is_some(),
            "{}: validated on a sample",
            c.name()
        );
        assert!(!rep.plots.is_empty(), "{}", c.name());
        for p in &rep.plots {
            let rel = format!("{}/{}", c.name(), p.file);
            assert!(readme.contains(&format!("]({rel})")), "README links {rel}");
            let svg = plot_helpers::valid_svg(&out.join(&rel));
            let legend = plot_helpers::legend_entries(&svg);
            assert_eq!(legend, p.series, "{rel}: legend entries");
        }
    }
    let expected = [
        ("adams", 2),
        ("fig9", 3),
        ("fig10", 3),
        ("fig11", 4), // three clearances and the turning points
        ("fig12", 3), // two S_d and the line ratio = 1
    ];
    for (case, n) in expected {
        let rep = CaseReport::read(&out.join(case)).unwrap();
        assert_eq!(rep.plots[0].series, n, "{case}");
    }

    // One case again: its directory is replaced, the README still lists every case.
    reproduce(out, &["adams"]);
    let again = std::fs::read_to_string(out.join("README.md")).unwrap();
    for c in CASES {
        assert!(
            again.contains(&format!("## {} — ", c.name())),
            "{}",
            c.name()
        );
    }
}

/// The CLI's choices are the library's registry plus `all`: the help lists them, and an unknown
/// name is a usage error (exit 2) that lists them too.
#[test]
fn reproduce_cli_lists_the_registered_cases() {
    let help = Command::new(BIN)
        .args(["reproduce", "--help"])
        .output()
        .expect("prsm runs");
    assert!(help.status.success());
    let help = String::from_utf8_lossy(&help.stdout);
    let bad = Command::new(BIN)
        .args(["reproduce", "no-such-case", "--quiet"])
        .output()
        .expect("prsm runs");
    assert_eq!(
        bad.status.code(),
        Some(2),
        "an unknown case is a usage error"
    );
    let err = String::from_utf8_lossy(&bad.stderr);
    for name in CASES.iter().map(|c| c.name()).chain(["all"]) {
        assert!(
            help.contains(&format!("- {name}:")),
            "help lists {name}:\n{help}"
        );
        assert!(err.contains(name), "the error lists {name}:\n{err}");
    }
}

/// Without `--out`, reproduce writes into `runs/reproduce` under the working directory (never
/// the committed `results/`), and the README it writes says which case is a `--quick`
/// reduction and which a full run.
#[test]
fn reproduce_defaults_to_runs_reproduce_and_its_readme_says_what_ran() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let run = |args: &[&str]| {
        let o = Command::new(BIN)
            .arg("reproduce")
            .args(args)
            .args(["--quiet", "--backend", "cpu"])
            .current_dir(d)
            .output()
            .expect("prsm runs");
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let entries = |p: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(p)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let header = || {
        let text = std::fs::read_to_string(d.join("runs/reproduce/README.md")).unwrap();
        text.lines().take(3).collect::<Vec<_>>().join("\n")
    };
    run(&["fig10", "--quick"]);
    assert_eq!(entries(d), ["runs"]);
    assert_eq!(entries(&d.join("runs")), ["reproduce"]);
    assert_eq!(entries(&d.join("runs/reproduce")), ["README.md", "fig10"]);
    let h = header();
    assert!(
        h.contains("`prsm reproduce --quick`") && h.contains("These are the `--quick` reductions"),
        "{h}"
    );
    run(&["adams"]);
    assert_eq!(entries(d), ["runs"]);
    assert_eq!(
        entries(&d.join("runs/reproduce")),
        ["README.md", "adams", "fig10"]
    );
    let h = header();
    assert!(
        h.contains("the `--quick` reductions (few draws, few axis points, short runs): trends only of `fig10`; the full presets of `adams`."),
        "the header says which case is which: {h}"
    );
    assert!(!h.contains("These are the `--quick` reductions"), "{h}");
}
