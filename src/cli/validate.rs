//! `prsm validate`: a sample of a sweep on a backend and on the reference, compared per metric.

use super::options::EngineOpts;
use super::run::set_threads;
use super::UsageError;
use prsm::spec::Spec;
use prsm::sweep::{spread_ids, validate, Plan, Shard, DEFAULT_TOLERANCE};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spec file (TOML).
    spec: PathBuf,
    /// Instances to compare, spread evenly over the sweep (first and last included).
    #[arg(long, default_value_t = 8)]
    sample: u64,
    /// Largest relative difference allowed; exit code 1 when any metric exceeds it.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE)]
    tolerance: f64,
    #[command(flatten)]
    engine: EngineOpts,
    /// Worker threads [default: every core].
    #[arg(long)]
    threads: Option<usize>,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    if let Some(p) = &a.json {
        prsm::output::guard::check_output("--json", p)?;
    }
    set_threads(a.threads)?;
    if a.sample == 0 {
        return Err(UsageError("--sample = 0: must be >= 1".into()).into());
    }
    super::check_tolerance(a.tolerance)?;
    let spec = Spec::from_file(&a.spec)?;
    let plan = Plan::new(&spec)?;
    plan.check()?;
    let engine = a.engine.select()?;
    let ids = spread_ids(Shard::default(), plan.total, a.sample);
    let report = validate(&plan, engine.as_ref(), &ids, a.tolerance)?;
    super::stats::print_out(&report.table());
    if let Some(p) = &a.json {
        prsm::output::atomic::write(p, serde_json::to_string_pretty(&report)? + "\n")?;
    }
    if report.pass {
        return Ok(0);
    }
    eprintln!(
        "error: {} is outside the tolerance against the reference:",
        report.backend
    );
    for f in report.failures() {
        eprintln!("  {f}");
    }
    Ok(1)
}
