//! `prsm sensitivity`: Sobol' indices or Morris statistics of a sobol or morris run directory.

use prsm::sensitivity::{table, Options};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directory of a `mode = "sobol"` or `"morris"` sweep (written by `prsm run` or `prsm merge`).
    dir: PathBuf,
    /// Metrics to analyse, comma-separated or repeated [default: every metric of the run].
    #[arg(long, value_delimiter = ',')]
    metric: Vec<String>,
    /// Also compute the second-order indices S2 (needs `second_order = true` in [sweep]).
    #[arg(long)]
    second_order: bool,
    /// Bootstrap resamples per 95 % interval (0: no intervals).
    #[arg(long, default_value_t = prsm::sensitivity::bootstrap::DEFAULT_RESAMPLES)]
    resamples: usize,
    /// Skip the SVG bar charts.
    #[arg(long)]
    no_chart: bool,
    #[command(flatten)]
    verify: super::options::VerifyOpt,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let opts = Options {
        metrics: a.metric,
        second_order: a.second_order,
        resamples: a.resamples,
    };
    let _lock = super::lock::existing(&a.dir, prsm::output::lock::Access::Write)?;
    let out = prsm::sweep::stats::sensitivity(&a.dir, &opts, !a.no_chart, a.verify.trust())?;
    for n in &out.notes {
        eprintln!("note: {n}");
    }
    let r = &out.analysis;
    if r.state != "complete" {
        println!(
            "note: {} is {}: the missing rows drop their base points or trajectories",
            a.dir.display(),
            r.state
        );
    }
    let bad: Vec<String> = r
        .status_counts
        .iter()
        .filter(|(s, _)| !prsm::stats::counts_in_statistics(s))
        .map(|(s, n)| format!("{n} {s}"))
        .collect();
    if !bad.is_empty() {
        println!(
            "instances not used: {} (each drops its whole base point or trajectory)",
            bad.join(", ")
        );
    }
    print!("{}", table::render(r));
    let written = &out.written;
    println!("wrote {} in {}", written.join(", "), a.dir.display());
    Ok(0)
}
