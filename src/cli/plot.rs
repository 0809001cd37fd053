//! `prsm plot`: SVG plots from a run directory.

use super::UsageError;
use prsm::plot::{label, series_from_probes, series_from_table, write_svg, Figure, Table};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directory (as written by `prsm run`).
    dir: PathBuf,
    /// X column (`t` plots probe time series from probes.csv).
    #[arg(long)]
    x: String,
    /// Y metric or probe channel.
    #[arg(long)]
    y: String,
    /// Column whose values split the data into series.
    #[arg(long)]
    group: Option<String>,
    /// Shaded band from two statistics of the summary, e.g. `p05,p95`.
    #[arg(long)]
    band: Option<String>,
    /// Logarithmic x axis.
    #[arg(long)]
    logx: bool,
    /// Title (default: "Y against X").
    #[arg(long)]
    title: Option<String>,
    /// Output file (default DIR/Y_vs_X.svg).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.dir.join(format!("{}_vs_{}.svg", a.y, a.x)));
    let title = a
        .title
        .clone()
        .unwrap_or_else(|| format!("{} against {}", a.y, a.x));
    let series = if a.x == "t" {
        let path = a.dir.join("probes.csv");
        if !path.exists() {
            return Err(UsageError(format!(
                "{} not found: request probes in the spec's [output] to plot time series",
                path.display()
            ))
            .into());
        }
        let mut s = series_from_probes(&Table::read(&path)?, &a.y)?;
        if let Some(g) = &a.group {
            let inst = Table::read(&a.dir.join("instances.csv"))?;
            let (ii, gi) = match (inst.column("instance"), inst.column(g)) {
                (Some(i), Some(gc)) => (i, gc),
                _ => {
                    return Err(
                        UsageError(format!("--group {g}: no such column in instances.csv")).into(),
                    )
                }
            };
            for ser in &mut s {
                let id = ser.label.trim_start_matches("instance ").to_string();
                if let Some(row) = inst.rows.iter().find(|r| r[ii] == id) {
                    ser.label = format!("{g} = {}", row[gi]);
                }
            }
        }
        s
    } else {
        // summary.csv is long: one row per (cell, metric) with columns mean, std, p05, ...
        let summary_path = a.dir.join("summary.csv");
        let summary = if summary_path.exists() {
            Some(Table::read(&summary_path)?.filter("metric", &a.y))
        } else {
            None
        };
        match summary.filter(|t| !t.rows.is_empty() && t.column("mean").is_some()) {
            Some(t) => {
                let band = match &a.band {
                    Some(b) => Some(b.split_once(',').ok_or_else(|| {
                        UsageError(format!("--band {b}: expected two statistics, e.g. p05,p95"))
                    })?),
                    None => None,
                };
                let mut s = series_from_table(
                    &t,
                    &a.x,
                    "mean",
                    a.group.as_deref(),
                    band.map(|(l, h)| (l.trim(), h.trim())),
                )?;
                if a.group.is_none() {
                    for ser in &mut s {
                        ser.label = format!("{} (mean)", a.y);
                    }
                }
                s
            }
            None => {
                if a.band.is_some() {
                    return Err(UsageError(format!(
                        "--band needs statistics of `{}` in summary.csv",
                        a.y
                    ))
                    .into());
                }
                let t = Table::read(&a.dir.join("instances.csv"))?;
                series_from_table(&t, &a.x, &a.y, a.group.as_deref(), None)?
            }
        }
    };
    let fig = Figure {
        title,
        x_label: label(&a.x),
        y_label: label(&a.y),
        logx: a.logx,
        series,
    };
    write_svg(&fig, &out)?;
    println!("wrote {} ({} series)", out.display(), fig.series.len());
    Ok(0)
}
