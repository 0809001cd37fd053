//! `prsm accuracy`: the convergence study behind the default step factor (docs/accuracy.md).

use super::options::QuietOpt;
use super::progress::Bar;
use super::run::set_threads;
use anyhow::Context;
use prsm::convergence::{run_study, study_cases};
use std::path::PathBuf;

/// Marks the start of the generated part of the accuracy document.
pub const DOC_BEGIN: &str = "<!-- prsm accuracy: begin -->";
/// Marks its end.
pub const DOC_END: &str = "<!-- prsm accuracy: end -->";

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Two instances per case instead of the full sample (a smoke run).
    #[arg(long)]
    quick: bool,
    /// Replace the generated tables of this markdown file (between its marker comments).
    #[arg(long, value_name = "FILE")]
    doc: Option<PathBuf>,
    /// Also write every row as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Worker threads [default: every core].
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    quiet: QuietOpt,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    for (option, path) in [("--json", &a.json), ("--doc", &a.doc)] {
        if let Some(p) = path {
            prsm::output::guard::check_output(option, p)?;
        }
    }
    set_threads(a.threads)?;
    let cases = study_cases(a.quick)?;
    let bar = Bar::new(
        a.quiet.quiet,
        "{elapsed_precise} [{wide_bar}] {pos}/{len} runs",
    );
    let study = run_study(&cases, &bar)?;
    let md = study.markdown();
    print!("{md}");
    if let Some(p) = &a.json {
        prsm::output::atomic::write(p, serde_json::to_string_pretty(&study)? + "\n")?;
    }
    if let Some(p) = &a.doc {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        let (Some(b), Some(e)) = (text.find(DOC_BEGIN), text.find(DOC_END)) else {
            return Err(super::UsageError(format!(
                "--doc {}: has no {DOC_BEGIN} … {DOC_END} markers to put the tables between",
                p.display()
            ))
            .into());
        };
        let out = format!("{}{DOC_BEGIN}\n{md}\n{}", &text[..b], &text[e..]);
        prsm::output::atomic::write(p, out)?;
    }
    Ok(0)
}
