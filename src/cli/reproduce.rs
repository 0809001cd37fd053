//! `prsm reproduce`: the seed's cases from the presets into a results directory with its README.

use super::options::{EngineOpts, QuietOpt};
use super::progress::Bar;
use clap::builder::{PossibleValue, PossibleValuesParser};
use prsm::progress::ProgressSink;
use prsm::reproduce::{run_case, write_readme, Case, Options, CASES};
use prsm::sweep::DEFAULT_TOLERANCE;
use std::path::PathBuf;

/// The choice that runs every case.
const ALL: &str = "all";

/// The choices of CASE: the library's registered cases, then [`ALL`].
fn case_choices() -> PossibleValuesParser {
    PossibleValuesParser::new(
        CASES
            .iter()
            .map(|c| PossibleValue::new(c.name()).help(c.title()))
            .chain([PossibleValue::new(ALL).help("Every case")]),
    )
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Case to run.
    #[arg(default_value = ALL, value_parser = case_choices())]
    case: String,
    /// Results directory (each case in DIR/<case>/, the comparison in DIR/README.md); outside
    /// the committed results/ by default (`--out results` regenerates those).
    #[arg(long, default_value = "runs/reproduce")]
    out: PathBuf,
    /// The reduced presets (few draws, few axis points, short runs): the trends in seconds
    /// (every case in about 3 s on a 2-core CPU with --backend cpu), not the paper's numbers.
    #[arg(long)]
    quick: bool,
    #[command(flatten)]
    engine: EngineOpts,
    /// Instances per case compared against the RKF45 reference [default: per case; 0: none].
    #[arg(long, value_name = "N")]
    validate: Option<u64>,
    /// Tolerance of the validation (relative difference).
    #[arg(long, default_value_t = DEFAULT_TOLERANCE)]
    tolerance: f64,
    #[command(flatten)]
    quiet: QuietOpt,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    super::check_tolerance(a.tolerance)?;
    let cases: Vec<Case> = if a.case == ALL {
        CASES.to_vec()
    } else {
        // clap accepted it, so it is a registered name.
        vec![Case::from_name(&a.case)
            .ok_or_else(|| anyhow::anyhow!("no case named `{}`", a.case))?]
    };
    let engine = a.engine.select()?;
    let opts = Options {
        out: a.out.clone(),
        quick: a.quick,
        validate: a.validate,
        tolerance: a.tolerance,
    };
    let mut failed: Vec<(&str, Vec<String>)> = Vec::new();
    for case in cases {
        if !a.quiet.quiet {
            eprintln!(
                "{}{}: {} on {}",
                case.name(),
                if a.quick { " (quick)" } else { "" },
                case.title(),
                engine.describe()
            );
        }
        let pb = Bar::new(
            a.quiet.quiet,
            "{elapsed_precise} [{wide_bar}] {pos}/{len} instances",
        );
        let r = run_case(case, &opts, engine.as_ref(), &pb)?;
        pb.finish();
        if a.quiet.quiet {
            if let Some(v) = r.validation.as_ref().filter(|v| !v.pass) {
                failed.push((case.name(), v.failures()));
            }
            continue;
        }
        println!(
            "{}: {} on {} in {:.1} s",
            case.name(),
            prsm::format::count(r.instances, "instance"),
            r.backend,
            r.wall_s
        );
        for f in &r.findings {
            println!("  {:<62} {}", f.claim, f.verdict.text());
        }
        if let Some(v) = &r.validation {
            if !v.pass {
                failed.push((case.name(), v.failures()));
            }
        }
    }
    let readme = write_readme(&a.out)?;
    if !a.quiet.quiet {
        println!("wrote {}", readme.display());
    }
    if failed.is_empty() {
        return Ok(0);
    }
    // Everything is written (the README states the same); the exit code says it is not right.
    let names: Vec<&str> = failed.iter().map(|(c, _)| *c).collect();
    eprintln!(
        "error: validation against the reference outside tolerance in {} (details in {}):",
        names.join(", "),
        readme.display()
    );
    for (case, lines) in &failed {
        for l in lines {
            eprintln!("  {case}: {l}");
        }
    }
    Ok(1)
}
