//! `prsm merge`: joins shard directories and recomputes the statistics.

use super::options::QuietOpt;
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
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let m = prsm::sweep::merge(&a.dirs, &a.out, a.force)?;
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
