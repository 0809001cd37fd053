//! `prsm stats`: prints the statistics of a run directory again and writes them as CSV.

use prsm::model::params::unknown_key;
use prsm::output::csv::num;
use prsm::output::{tables, Manifest};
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
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let m = Manifest::read(&a.dir)?;
    let axes = m.axis_names();
    for x in &a.metric {
        if !m.metrics.contains(x) {
            return Err(unknown_key("--metric", x, m.metrics.iter().map(String::as_str)).into());
        }
    }
    let custom = a.by.is_some() || !a.metric.is_empty();
    let by: Vec<String> = match &a.by {
        Some(b) => b.iter().filter(|s| !s.is_empty()).cloned().collect(),
        None => m.grid_axes(),
    };
    for b in &by {
        if !axes.contains(b) {
            return Err(unknown_key("--by", b, axes.iter().map(String::as_str)).into());
        }
    }
    let metrics = if a.metric.is_empty() {
        m.metrics.clone()
    } else {
        a.metric.clone()
    };
    let t = tables::compute(&a.dir.join("instances.csv"), &axes, &by, &metrics)?;
    if m.state != "complete" {
        println!(
            "note: {} is {} ({} of {} instances): statistics of the finished ones",
            a.dir.display(),
            m.state,
            m.completed,
            m.shard_instances
        );
    }
    // Print.
    let mut header: Vec<String> = by.clone();
    header.extend(
        [
            "metric", "n", "mean", "std", "p05", "p50", "p95", "ci95_lo", "ci95_hi",
        ]
        .map(String::from),
    );
    let rows: Vec<Vec<String>> = t
        .summary
        .iter()
        .map(|r| {
            let s = &r.summary;
            let mut f = r.key.clone();
            f.push(r.metric.clone());
            f.push(r.summary.n.to_string());
            f.extend(
                [s.mean, s.std, s.p05, s.p50, s.p95, s.ci95_lo, s.ci95_hi]
                    .iter()
                    .map(|v| format!("{v:.5e}")),
            );
            f
        })
        .collect();
    print_table(&header, &rows);
    if let Some(tp) = &t.turning {
        println!(
            "\nturning point of mean {} over frequency:",
            tables::TURNING_METRIC
        );
        let mut h = t.turning_axes.clone();
        h.extend(["kind", "frequency", tables::TURNING_METRIC].map(String::from));
        let rows: Vec<Vec<String>> = tp
            .iter()
            .map(|r| {
                let mut f = r.key.clone();
                match &r.point {
                    Some(p) => f.extend([
                        p.kind.name().to_string(),
                        format!("{:.5e}", p.frequency),
                        format!("{:.5e}", p.value),
                    ]),
                    None => f.extend(["none (monotonic)".to_string(), "-".into(), "-".into()]),
                }
                f
            })
            .collect();
        print_table(&h, &rows);
    }
    if let Some(er) = &t.error_ratio {
        println!("\nδ_e,max / δ_max paired by draw with the error-free run:");
        let mut h = by.clone();
        h.extend(["n", "mean", "std", "p05", "p50", "p95"].map(String::from));
        let rows: Vec<Vec<String>> = er
            .iter()
            .map(|r| {
                let s = &r.summary;
                let mut f = r.key.clone();
                f.push(s.n.to_string());
                f.extend(
                    [s.mean, s.std, s.p05, s.p50, s.p95]
                        .iter()
                        .map(|v| format!("{v:.5}")),
                );
                f
            })
            .collect();
        print_table(&h, &rows);
    }
    // Write.
    let written = if custom {
        let name = if by.is_empty() {
            "all".to_string()
        } else {
            by.join("+")
        };
        let path = a
            .out
            .clone()
            .unwrap_or_else(|| a.dir.join(format!("summary_by_{name}.csv")));
        t.write_summary(&path)?;
        vec![path.display().to_string()]
    } else if let Some(path) = &a.out {
        t.write_summary(path)?;
        vec![path.display().to_string()]
    } else {
        t.write_all(&a.dir)?
            .into_iter()
            .map(|f| a.dir.join(f).display().to_string())
            .collect()
    };
    println!("\nwrote {}", written.join(", "));
    let _ = num; // numbers in files use the run's format
    Ok(0)
}

fn print_table(header: &[String], rows: &[Vec<String>]) {
    let mut w: Vec<usize> = header.iter().map(|h| h.len()).collect();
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
    println!("{}", line(header));
    for r in rows.iter().take(MAX_PRINTED_ROWS) {
        println!("{}", line(r));
    }
    if rows.len() > MAX_PRINTED_ROWS {
        println!("… {} more rows in the CSV", rows.len() - MAX_PRINTED_ROWS);
    }
}
