//! `prsm merge`: joins shard directories and recomputes the statistics.

use super::options::{QuietOpt, VerifyOpt};
use prsm::output::lock::Access;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Shard directories (every shard 0..N of one sweep, each complete).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Directory to write the merged run into.
    #[arg(long)]
    out: PathBuf,
    /// Replace the run files in a non-empty --out (what prsm wrote there; other files stay).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: QuietOpt,
    #[command(flatten)]
    verify: VerifyOpt,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let lock = super::lock::output(&a.out, std::time::Duration::ZERO)?;
    // The shards are read whole: none may be written meanwhile (--out is refused as a shard
    // by the merge itself, so it is not locked twice here).
    let out = a.out.canonicalize().ok();
    let mut shards = Vec::new();
    for d in &a.dirs {
        if d.canonicalize().ok() != out {
            shards.push(super::lock::existing(d, Access::Read)?);
        }
    }
    let m = match prsm::sweep::merge(&a.dirs, &a.out, a.force, a.verify.trust()) {
        Ok(m) => m,
        Err(e) => {
            drop(shards);
            lock.abandon();
            return Err(e.into());
        }
    };
    if !a.quiet.quiet {
        eprintln!(
            "merged {} shards: {} instances into {}: {}",
            a.dirs.len(),
            m.completed,
            a.out.display(),
            m.outputs.join(", ")
        );
    }
    Ok(0)
}
