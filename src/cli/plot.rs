//! `prsm plot`: SVG plots from a run directory.

use super::UsageError;
use prsm::plot::{label, pooled_axes, series_from_dir, write_svg, Figure, Legend};
use prsm::spec::check_plain_name;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directory (as written by `prsm run`).
    dir: PathBuf,
    /// X column (`t` plots probe time series from probes.csv).
    #[arg(long)]
    x: String,
    /// Y metric (summary.csv, error_ratio.csv or instances.csv) or probe channel (with --x t).
    #[arg(long)]
    y: String,
    /// Column whose values split the data into series (an axis; with --x t, an axis of
    /// instances.csv that labels each instance's time series).
    #[arg(long)]
    group: Option<String>,
    /// Shaded band from two statistics of the summary, e.g. `p05,p95`.
    #[arg(long)]
    band: Option<String>,
    /// Logarithmic x axis.
    #[arg(long)]
    logx: bool,
    /// Draw only x in LO,HI (e.g. `0,0.01` for the first 10 ms of a time series).
    #[arg(long, value_name = "LO,HI")]
    xlim: Option<String>,
    /// Title (default: "Y against X").
    #[arg(long)]
    title: Option<String>,
    /// Output file (default DIR/Y_vs_X.svg).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn pair(flag: &str, s: &str, what: &str) -> anyhow::Result<(String, String)> {
    s.split_once(',')
        .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
        .ok_or_else(|| UsageError(format!("{flag} {s}: expected {what}")).into())
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let out = match &a.out {
        Some(o) => o.clone(),
        None => {
            // The default file is named after the columns: they must not lead out of DIR.
            let hint = " (it names the default file DIR/Y_vs_X.svg; give --out to name another)";
            check_plain_name("--x", &a.x, hint)?;
            check_plain_name("--y", &a.y, hint)?;
            a.dir.join(format!("{}_vs_{}.svg", a.y, a.x))
        }
    };
    let title = a
        .title
        .clone()
        .unwrap_or_else(|| format!("{} against {}", a.y, a.x));
    let band = a
        .band
        .as_deref()
        .map(|b| pair("--band", b, "two statistics, e.g. p05,p95"))
        .transpose()?;
    let x_range = match a.xlim.as_deref() {
        Some(s) => {
            let (lo, hi) = pair("--xlim", s, "two numbers LO,HI")?;
            match (lo.parse::<f64>(), hi.parse::<f64>()) {
                (Ok(l), Ok(h)) if l.is_finite() && h.is_finite() && h > l => Some((l, h)),
                _ => {
                    return Err(UsageError(format!(
                        "--xlim {s}: expected two finite numbers LO,HI with LO < HI"
                    ))
                    .into())
                }
            }
        }
        None => None,
    };
    if a.x != "t" && !a.dir.join("summary.csv").exists() && !a.dir.join("instances.csv").exists() {
        return Err(UsageError(format!(
            "{}: no summary.csv or instances.csv: not a run directory",
            a.dir.display()
        ))
        .into());
    }
    let series = series_from_dir(
        &a.dir,
        &a.x,
        &a.y,
        a.group.as_deref(),
        band.as_ref().map(|(l, h)| (l.as_str(), h.as_str())),
    )?;
    // A sweep axis off the plot with several values is averaged into every point: say so.
    if let Ok(m) = prsm::output::manifest::Manifest::read(&a.dir) {
        for p in pooled_axes(&a.dir, &m.axis_names(), &a.x, &a.y, a.group.as_deref())? {
            let values: Vec<String> = p
                .values
                .iter()
                .map(|v| {
                    v.parse()
                        .map_or(v.clone(), |x| prsm::format::quantity(&p.axis, x))
                })
                .collect();
            eprintln!(
                "note: each point pools {} = {} (an axis not on the plot); --group {} draws one curve per value",
                p.axis,
                values.join(", "),
                p.axis
            );
        }
    }
    let mut fig = Figure::new(title, label(&a.x), label(&a.y));
    fig.logx = a.logx;
    fig.x_range = x_range;
    fig.legend = if a.x == "t" {
        Legend::LowerRight
    } else {
        Legend::UpperRight
    };
    fig.series = series;
    write_svg(&fig, &out)?;
    println!("wrote {} ({} series)", out.display(), fig.series.len());
    Ok(0)
}
