//! `prsm report`: the run directory as one HTML page (DIR/report.html).

use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directory (written by `prsm run` or `prsm merge`).
    dir: PathBuf,
    #[command(flatten)]
    verify: super::options::VerifyOpt,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let _lock = super::lock::existing(&a.dir, prsm::output::lock::Access::Write)?;
    let (path, notes) = prsm::sweep::stats::report(&a.dir, a.verify.trust())?;
    for n in notes {
        eprintln!("note: {n}");
    }
    println!("wrote {}", path.display());
    Ok(0)
}
