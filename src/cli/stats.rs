//! `prsm stats`: prints the statistics of a run directory again and writes them as CSV.

use prsm::analysis::{Requirement, ToleranceRow, YieldRow};
use prsm::format::{axis_label, display_unit, key_cells, number, percent, DisplayUnit};
use prsm::output::tables;
use prsm::sweep::stats::{compute, StatsOptions};
use std::path::PathBuf;

/// Rows printed before the rest is left to the CSV file.
const MAX_PRINTED_ROWS: usize = 60;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directory (written by `prsm run` or `prsm merge`).
    dir: PathBuf,
    /// Metrics to summarise, comma-separated [default: every metric of the scenario].
    #[arg(long, value_delimiter = ',')]
    metric: Vec<String>,
    /// Group by these axes, comma-separated (`--by ''` pools everything) [default: every grid axis].
    #[arg(long, value_delimiter = ',')]
    by: Option<Vec<String>>,
    /// CSV to write [default: DIR/summary.csv, or DIR/summary_by_<axes>.csv with --by or --metric].
    #[arg(long)]
    out: Option<PathBuf>,
    /// A requirement on a metric, e.g. `dyn_stiffness>=1.2e8` (also >, <=, <; repeatable;
    /// replaces the spec's [requirements]): writes DIR/yield.csv.
    #[arg(long, value_name = "METRIC OP VALUE")]
    require: Vec<String>,
    /// Yield target of the tolerance allocation, e.g. 0.95: writes DIR/tolerance.csv.
    #[arg(long)]
    target: Option<f64>,
    /// Axis the tolerance is allocated on [default: error_sd, else clearance].
    #[arg(long, value_name = "NAME")]
    tolerance_axis: Option<String>,
    #[command(flatten)]
    verify: super::options::VerifyOpt,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    if let Some(o) = &a.out {
        prsm::output::guard::check_output("--out", o)?;
    }
    let _lock = super::lock::existing(&a.dir, prsm::output::lock::Access::Write)?;
    let opts = StatsOptions {
        metrics: a.metric.clone(),
        by: a.by.clone(),
        out: a.out.clone(),
        require: a.require.clone(),
        target: a.target,
        tolerance_axis: a.tolerance_axis.clone(),
        trust: a.verify.trust(),
    };
    let r = compute(&a.dir, &opts)?;
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    let (m, by, t) = (&r.manifest, &r.by, &r.tables);
    let mut o = String::new();
    if m.state != "complete" {
        o += &format!(
            "note: {} is {} ({} of {} instances): statistics of the finished ones",
            a.dir.display(),
            m.state,
            m.completed,
            m.shard_instances
        );
    }
    // Print.
    let mut header: Vec<String> = by.iter().map(|b| axis_label(b)).collect();
    header.extend(
        [
            "metric", "unit", "n", "mean", "std", "p05", "p50", "p95", "ci95_lo", "ci95_hi",
        ]
        .map(String::from),
    );
    let rows: Vec<Vec<String>> = t
        .summary
        .iter()
        .map(|r| {
            let s = &r.summary;
            let mut f: Vec<String> = key_cells(by, &r.key);
            let unit = display_unit(&r.metric).unwrap_or(DisplayUnit {
                unit: "",
                factor: 1.0,
            });
            f.push(r.metric.clone());
            f.push(unit.unit.to_string());
            f.push(r.summary.n.to_string());
            f.extend(
                [s.mean, s.std, s.p05, s.p50, s.p95, s.ci95_lo, s.ci95_hi]
                    .iter()
                    .map(|v| number(v * unit.factor)),
            );
            f
        })
        .collect();
    print_table(&mut o, &header, &rows);
    if let Some(tp) = &t.turning {
        o += &format!(
            "\nturning point of mean {} over frequency:\n",
            tables::TURNING_METRIC
        );
        let mut h: Vec<String> = t.turning_axes.iter().map(|b| axis_label(b)).collect();
        h.extend([
            "kind".to_string(),
            axis_label("frequency"),
            axis_label(tables::TURNING_METRIC),
        ]);
        let rows: Vec<Vec<String>> = tp
            .iter()
            .map(|r| {
                let mut f: Vec<String> = key_cells(&t.turning_axes, &r.key);
                let scaled =
                    |name: &str, v: f64| number(v * display_unit(name).map_or(1.0, |d| d.factor));
                match &r.point {
                    Some(p) => f.extend([
                        p.kind.name().to_string(),
                        scaled("frequency", p.frequency),
                        scaled(tables::TURNING_METRIC, p.value),
                    ]),
                    None => f.extend([r.shape.text().to_string(), "-".into(), "-".into()]),
                }
                f
            })
            .collect();
        print_table(&mut o, &h, &rows);
    }
    if let Some(er) = &t.error_ratio {
        o += "\nδ_e,max / δ_max paired by draw with the error-free run:\n";
        let mut h: Vec<String> = by.iter().map(|b| axis_label(b)).collect();
        h.extend(["n", "mean", "std", "p05", "p50", "p95"].map(String::from));
        let rows: Vec<Vec<String>> = er
            .iter()
            .map(|r| {
                let s = &r.summary;
                let mut f: Vec<String> = key_cells(by, &r.key);
                f.push(s.n.to_string());
                f.extend(
                    [s.mean, s.std, s.p05, s.p50, s.p95]
                        .iter()
                        .map(|v| number(*v)),
                );
                f
            })
            .collect();
        print_table(&mut o, &h, &rows);
    }
    if let Some(rows) = &r.yields {
        print_yield(&mut o, by, rows);
    }
    if let Some(ans) = &r.tolerance {
        print_tolerance(&mut o, &ans.others, &ans.axis, ans.target, &ans.rows);
    }
    let written: Vec<String> = r.written.iter().map(|p| p.display().to_string()).collect();
    o += &format!("\nwrote {}\n", written.join(", "));
    print_out(&o);
    Ok(0)
}

/// The yield table for the eye: one row per cell and requirement.
fn print_yield(o: &mut String, by: &[String], rows: &[YieldRow]) {
    *o += "\nyield (pass = status ok or step_limited and the value meets the requirement; not ok counts as a failure):\n";
    let mut h: Vec<String> = by.iter().map(|b| axis_label(b)).collect();
    h.extend(
        YieldRow::COLUMNS
            .iter()
            .chain(&["worst instance"])
            .map(|c| c.to_string()),
    );
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut f = key_cells(by, &r.key);
            f.extend(r.cells(Requirement::shown(&r.requirement)));
            f.push(r.worst.as_ref().map_or("-".into(), |w| w.instance.clone()));
            f
        })
        .collect();
    print_table(o, &h, &body);
}

/// The tolerance answers for the eye.
fn print_tolerance(
    o: &mut String,
    others: &[String],
    axis: &str,
    target: f64,
    rows: &[ToleranceRow],
) {
    *o += &format!(
        "\nlargest {axis} whose yield's 95 % lower bound meets {}:\n",
        percent(target)
    );
    let mut h: Vec<String> = others.iter().map(|b| axis_label(b)).collect();
    h.extend(["requirement".to_string(), format!("allowed {axis}")]);
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut f = key_cells(others, &r.key);
            f.push(Requirement::shown(&r.requirement));
            f.push(r.text(axis));
            f
        })
        .collect();
    print_table(o, &h, &body);
}

fn print_table(o: &mut String, header: &[String], rows: &[Vec<String>]) {
    let mut w: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows.iter().take(MAX_PRINTED_ROWS) {
        for (i, f) in r.iter().enumerate() {
            w[i] = w[i].max(f.chars().count());
        }
    }
    let line = |f: &[String]| {
        f.iter()
            .zip(&w)
            .map(|(s, w)| format!("{s:>w$}"))
            .collect::<Vec<_>>()
            .join("  ")
    };
    *o += &line(header);
    o.push('\n');
    for r in rows.iter().take(MAX_PRINTED_ROWS) {
        *o += &line(r);
        o.push('\n');
    }
    if rows.len() > MAX_PRINTED_ROWS {
        *o += &format!("… {} more rows in the CSV\n", rows.len() - MAX_PRINTED_ROWS);
    }
}

/// Writes `text` to stdout; a closed pipe (`prsm stats … | head`) ends the output quietly.
pub fn print_out(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
}
