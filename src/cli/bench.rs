//! `prsm bench` (placeholder until its issue lands: it refuses to run rather than pretend).

#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<i32> {
    Err(super::UsageError("`prsm bench` is not built yet".into()).into())
}
