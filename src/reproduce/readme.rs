//! The README of a results directory: the seed's statements against ours, the run times and one
//! section per case, in Markdown, from the `report.json` files the cases wrote.

use super::cases::CASES;
use super::report::{CaseReport, Finding};
use crate::error::Result;
use std::fmt::Write as _;
use std::path::Path;

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// The cases with a `report.json` under `out`, in report order.
pub fn reports_in(out: &Path) -> Result<Vec<CaseReport>> {
    CASES
        .iter()
        .filter(|c| out.join(c.name()).join("report.json").exists())
        .map(|c| CaseReport::read(&out.join(c.name())))
        .collect()
}

/// The README of a results directory from its case reports.
pub fn readme(reports: &[CaseReport]) -> String {
    let mut s = String::new();
    header(&mut s, reports);
    comparison(&mut s, reports);
    run_times(&mut s, reports);
    for r in reports {
        case_section(&mut s, r);
    }
    s
}

/// The cases of `reports`, as a Markdown list of code names (`` `fig9`, `fig11` ``).
fn case_names(reports: &[&CaseReport]) -> String {
    reports
        .iter()
        .map(|r| format!("`{}`", r.case.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The title and what the directory holds: the full presets, the `--quick` reductions, or
/// (cases run separately) which case is which.
fn header(s: &mut String, reports: &[CaseReport]) {
    let (quick, full): (Vec<&CaseReport>, Vec<&CaseReport>) = reports.iter().partition(|r| r.quick);
    let reduced = "(few draws, few axis points, short runs): trends only";
    let (command, kind) = match (quick.is_empty(), full.is_empty()) {
        (true, _) => ("`prsm reproduce`".to_string(), String::new()),
        (false, true) => (
            "`prsm reproduce --quick`".to_string(),
            format!(" **These are the `--quick` reductions** {reduced}."),
        ),
        (false, false) => (
            "`prsm reproduce`, case by case".to_string(),
            format!(
                " **Not one kind of run:** the `--quick` reductions {reduced} of {}; the full \
                 presets of {}.",
                case_names(&quick),
                case_names(&full)
            ),
        ),
    };
    let _ = writeln!(s, "# prsm against the seed paper\n");
    let _ = writeln!(
        s,
        "Written by {command} (prsm {}). Each case directory holds the run (`spec.toml` as \
         run, `instances.csv`, `summary.csv`, … as `prsm run` writes them), its plots and \
         `report.json`; every number below is computed from those CSV files. Regenerate rather than \
         edit.{kind}\n",
        reports.first().map_or("?", |r| r.prsm_version.as_str()),
    );
}

fn comparison(s: &mut String, reports: &[CaseReport]) {
    let _ = writeln!(s, "## The seed's statements against ours\n");
    let _ = writeln!(s, "| case | claim | seed | ours (from the CSV) | verdict |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for r in reports {
        for f in &r.findings {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                r.case.name(),
                md_cell(&f.claim),
                md_cell(&f.seed),
                md_cell(&f.ours),
                f.verdict.text()
            );
        }
    }
}

fn run_times(s: &mut String, reports: &[CaseReport]) {
    let _ = writeln!(s, "\n## Run times\n");
    let _ = writeln!(
        s,
        "| case | instances | backend | wall time | simulation | instance-steps/s | compared at half the step | statuses | validation |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for r in reports {
        let statuses = r
            .status_counts
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ");
        let val = r.validation.as_ref().map_or("—".to_string(), |v| {
            format!(
                "{} on {} ({})",
                if v.pass { "pass" } else { "see below" },
                v.instances.len(),
                r.case.name()
            )
        });
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} s | {:.1} s | {} | {} | {} | {} |",
            r.case.name(),
            r.instances,
            r.backend,
            r.wall_s,
            r.simulate_s,
            crate::format::number(r.instance_steps as f64 / r.simulate_s.max(1e-9)),
            r.reruns,
            statuses,
            val
        );
    }
    let total: f64 = reports.iter().map(|r| r.wall_s).sum();
    let _ = writeln!(s, "\nTotal {total:.1} s.");
    let adapters: Vec<String> = {
        let mut v: Vec<String> = reports
            .iter()
            .map(|r| format!("{}: {}", r.backend, r.adapter))
            .collect();
        v.dedup();
        v
    };
    let _ = writeln!(s, "Backend used: {}.\n", adapters.join("; "));
}

fn case_section(s: &mut String, r: &CaseReport) {
    let _ = writeln!(s, "## {} — {}\n", r.case.name(), r.title);
    let _ = writeln!(
        s,
        "Spec: [`{0}/spec.toml`]({0}/spec.toml) ({1}). {2} on {3}, {4:.1} s.\n",
        r.case.name(),
        if r.quick {
            format!("the `--quick` reduction of `sweeps/{}.toml`", r.case.name())
        } else {
            format!("`sweeps/{}.toml`", r.case.name())
        },
        crate::format::count(r.instances, "instance"),
        r.backend,
        r.wall_s
    );
    for p in &r.plots {
        let _ = writeln!(
            s,
            "![{}: {}]({}/{})\n",
            r.case.name(),
            p.caption,
            r.case.name(),
            p.file
        );
        let _ = writeln!(s, "*{}* ({} series)\n", p.caption, p.series);
    }
    let _ = writeln!(s, "| claim | seed | ours | verdict |");
    let _ = writeln!(s, "|---|---|---|---|");
    for f in &r.findings {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            md_cell(&f.claim),
            md_cell(&f.seed),
            md_cell(&f.ours),
            f.verdict.text()
        );
    }
    let whys: Vec<&Finding> = r.findings.iter().filter(|f| f.why.is_some()).collect();
    if !whys.is_empty() {
        let _ = writeln!(s, "\nWhere ours differs, and why:\n");
        for f in whys {
            let _ = writeln!(
                s,
                "- *{}* ({}): {}.",
                f.claim,
                f.verdict.text(),
                f.why.as_deref().unwrap_or("")
            );
        }
    }
    for n in &r.notes {
        let _ = writeln!(s, "\n{n}");
    }
    if !r.numerical_errors.is_empty() {
        let _ = writeln!(
            s,
            "\nNumerical error bars (the error check, docs/accuracy.md: each cell's first \
             instance against half its step, refined until they agree{}):\n",
            r.numerical_target.map_or(String::new(), |t| format!(
                " within {}",
                crate::format::percent(t)
            ))
        );
        let _ = writeln!(
            s,
            "| metric | largest numerical error of a cell | sensitive cells |"
        );
        let _ = writeln!(s, "|---|---|---|");
        for (m, e, sens, n) in &r.numerical_errors {
            let _ = writeln!(
                s,
                "| {m} | {} | {sens} of {n} |",
                if e.is_nan() {
                    "—".to_string()
                } else {
                    crate::format::percent(*e)
                }
            );
        }
    }
    if let Some(v) = &r.validation {
        let _ = writeln!(
            s,
            "\nValidation: {} against the RKF45 reference on instances {:?} (tolerance {} \
             relative; {:.2} s against {:.2} s): {}{}.\n",
            r.backend,
            v.instances,
            v.tolerance,
            v.backend_s,
            v.reference_s,
            if v.pass {
                "every metric within tolerance"
            } else {
                "not every metric within tolerance"
            },
            if v.status_mismatches > 0 {
                format!(", {} status mismatches", v.status_mismatches)
            } else {
                String::new()
            }
        );
        let _ = writeln!(
            s,
            "| metric | compared | largest relative difference | within |"
        );
        let _ = writeln!(s, "|---|---|---|---|");
        for (m, n, d, ok) in &v.metrics {
            let _ = writeln!(
                s,
                "| {m} | {n} | {} | {} |",
                crate::format::percent(*d),
                if *ok { "yes" } else { "no" }
            );
        }
        if !v.cells.is_empty() {
            let _ = writeln!(
                s,
                "\nIll-conditioned per instance (the references at rtol, rtol/10 and rtol/100 \
                 disagree, or the error check marked the cell sensitive), so compared per cell \
                 over its draws: the means must agree within the tolerance or their combined \
                 95 % interval.\n"
            );
            let _ = writeln!(
                s,
                "| metric | cell of instance | means differ by | allowed | within |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|");
            for (m, c, d, a, ok) in &v.cells {
                let _ = writeln!(
                    s,
                    "| {m} | {c} | {} | {} | {} |",
                    crate::format::percent(*d),
                    crate::format::percent(*a),
                    if *ok { "yes" } else { "no" }
                );
            }
        }
        if !v.pass {
            let resolution = r.fewest_period_steps.map_or(String::new(), |(f, n)| {
                format!(
                    ": the automatic step gives few steps per period at the highest \
                     frequencies (as few as {n:.0} at {} Hz in `instances.csv`)",
                    crate::format::number(f)
                )
            });
            let _ = writeln!(
                s,
                "\nA metric whose reference value is near zero (friction_overshoot, \
                 velocity_error) has a meaningless relative difference; the others are \
                 the backend's fixed step (and f32 on the GPU) against the adaptive f64 \
                 reference{resolution}, and the deepest-flank penetrations are peaks \
                 sampled at the step points (see `instances.csv` for the instance named)."
            );
        }
    }
    let _ = writeln!(s);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::report::ValidationBrief;
    use crate::reproduce::Case;

    fn failed_report(fewest_period_steps: Option<(f64, f64)>) -> CaseReport {
        CaseReport {
            case: Case::from_name("fig11").expect("fig11 is registered"),
            title: "t".into(),
            quick: false,
            prsm_version: "0".into(),
            backend: "gpu".into(),
            adapter: "a".into(),
            instances: 1,
            status_counts: Default::default(),
            reruns: 0,
            instance_steps: 1,
            simulate_s: 1.0,
            wall_s: 1.0,
            validation: Some(ValidationBrief {
                instances: vec![0],
                tolerance: 0.01,
                metrics: vec![("x_amp".into(), 1, 0.5, false)],
                worst_instances: vec![Some(0)],
                cells: vec![],
                status_mismatches: 0,
                pass: false,
                backend_s: 1.0,
                reference_s: 1.0,
            }),
            numerical_errors: vec![("x_amp".into(), 0.001, 0, 1)],
            numerical_target: Some(0.005),
            fewest_period_steps,
            findings: vec![],
            numbers: Default::default(),
            plots: vec![],
            notes: vec![],
        }
    }

    /// The README once gave "65 at 5 kHz" whatever the run: at the step factor of the committed
    /// run the fewest were 129. The figures now come from the report.
    #[test]
    fn a_failed_validation_gives_the_run_s_own_resolution_and_target() {
        let md = readme(&[failed_report(Some((5000.0, 129.0)))]);
        assert!(md.contains("as few as 129 at 5000 Hz"), "{md}");
        assert!(md.contains("refined until they agree within 0.5 %"), "{md}");
        let md = readme(&[failed_report(None)]);
        assert!(!md.contains("as few as"), "{md}");
    }
}
