//! The run directory's lock as the commands take it (src/output/lock.rs, docs/reliability.md).

use prsm::output::lock::{wait_from_env, Access, OutputLock, RunLock};
use std::path::Path;
use std::time::Duration;

/// The command line, for the message of a command refused while this one holds the lock.
fn command_line() -> String {
    let args: Vec<String> = std::env::args().collect();
    let mut s = args.join(" ");
    s.truncate(200);
    s
}

/// Locks the run directory `dir` when it exists (a missing one is reported by the command
/// itself, naming what it looked for), waiting up to `PRSM_LOCK_WAIT` seconds (default 0).
pub fn existing(dir: &Path, access: Access) -> anyhow::Result<Option<RunLock>> {
    if !dir.is_dir() {
        return Ok(None);
    }
    let wait = wait_from_env(Duration::ZERO)?;
    Ok(Some(RunLock::acquire(dir, access, &command_line(), wait)?))
}

/// Locks the output directory `dir` of a command that creates it ([`OutputLock::take`]), in
/// this process's name.
pub fn output(dir: &Path, default_wait: Duration) -> anyhow::Result<OutputLock> {
    Ok(OutputLock::take(dir, default_wait, &command_line())?)
}
