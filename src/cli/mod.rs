//! Subcommands of the `prsm` binary.

mod accuracy;
mod backend;
mod bench;
mod info;
mod lock;
mod merge;
mod options;
mod plot;
mod progress;
mod report;
mod reproduce;
mod run;
mod sensitivity;
mod simulate;
mod stats;
mod validate;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// A usage error found by the binary itself (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Planetary roller screw dynamics, by the thousand.
#[derive(Debug, Parser)]
#[command(name = "prsm", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the single instance a spec describes and print its metrics.
    Simulate(simulate::Args),
    /// Print every parameter and derived quantity (--model), the static equilibrium and natural
    /// modes (--modes), or the GPU adapters (--adapters).
    Info(info::Args),
    /// Run a sweep: instances.csv, summary.csv, manifest.json and more in the output directory.
    Run(run::Args),
    /// Print and write the statistics of a finished run directory; with --require and --target,
    /// the yield and the largest tolerance that meets the target.
    Stats(stats::Args),
    /// Sobol' indices or Morris screening of a sobol or morris run: DIR/sensitivity.csv and SVG.
    Sensitivity(sensitivity::Args),
    /// Compare a backend against the reference on a sample of a sweep (exit 1 above the
    /// tolerance).
    Validate(validate::Args),
    /// Join shard outputs and recompute the statistics.
    Merge(merge::Args),
    /// SVG plot of a run directory in display units: a metric or probe channel against an axis,
    /// a map (--map), a Bode diagram (--bode) or a bifurcation diagram (--bifurcation).
    Plot(plot::Args),
    /// Throughput of each backend on a uniform harmonic batch and on the Monte Carlo preset, in
    /// one run, with the percent of the measured peak.
    Bench(bench::Args),
    /// Run the seed paper's cases and compare: DIR/<case>/ (CSV + SVG) and DIR/README.md.
    Reproduce(reproduce::Args),
    /// The convergence study behind the default step factor (docs/accuracy.md).
    Accuracy(accuracy::Args),
    /// One self-contained HTML page of a run directory (DIR/report.html): a summary of the
    /// verdicts, yields and tolerance answer, then tables, plots and the spec (stats and
    /// sensitivity refresh it).
    Report(report::Args),
    /// Print the bond graph (docs/model.md §12) as Graphviz DOT.
    Bondgraph {
        /// Spec whose model to draw (defaults when omitted).
        spec: Option<PathBuf>,
    },
}

/// Rejects a `--tolerance` that is not a finite number ≥ 0 (run, validate, reproduce).
pub fn check_tolerance(t: f64) -> Result<(), UsageError> {
    if t.is_finite() && t >= 0.0 {
        Ok(())
    } else {
        Err(UsageError(format!(
            "--tolerance = {t}: must be a finite number >= 0"
        )))
    }
}

/// Runs the parsed command; returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Info(a) => info::run(a),
        Command::Run(a) => run::run(a),
        Command::Stats(a) => stats::run(a),
        Command::Sensitivity(a) => sensitivity::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Reproduce(a) => reproduce::run(a),
        Command::Accuracy(a) => accuracy::run(a),
        Command::Report(a) => report::run(a),
        Command::Bondgraph { spec } => {
            let params = match spec {
                Some(p) => prsm::spec::Spec::from_file(&p)?.model,
                None => prsm::model::Params::default(),
            };
            print!("{}", prsm::model::bondgraph::dot(&params)?);
            Ok(0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    /// clap's own consistency check of every command and option (duplicate names, defaults that
    /// are not possible values, conflicting groups), which parsing alone reports only for the
    /// command line at hand.
    #[test]
    fn the_command_line_passes_clap_debug_assert() {
        Cli::command().debug_assert();
    }
}
