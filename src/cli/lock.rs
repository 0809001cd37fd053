//! The run directory's lock as the commands take it (src/output/lock.rs, docs/reliability.md).

use prsm::output::lock::{wait_from_env, Access, RunLock};
use std::path::{Path, PathBuf};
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

/// A lock on an output directory that may not exist yet: it is created (with its missing
/// parents) so that two commands racing to create it cannot both write into it.
/// [`OutputLock::abandon`] removes what was created when the command fails before writing.
pub struct OutputLock {
    lock: Option<RunLock>,
    /// The outermost directory created here, and `dir` itself.
    created: Option<(PathBuf, PathBuf)>,
}

impl OutputLock {
    /// Locks `dir` for writing, waiting `default_wait` (or `PRSM_LOCK_WAIT`). A `dir` that
    /// is no directory or cannot be created is left to the command to report.
    pub fn take(dir: &Path, default_wait: Duration) -> anyhow::Result<OutputLock> {
        if dir.exists() && !dir.is_dir() {
            return Ok(OutputLock {
                lock: None,
                created: None,
            });
        }
        let wait = wait_from_env(default_wait)?;
        let top = dir
            .ancestors()
            .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
            .last()
            .map(Path::to_path_buf);
        let created = top.map(|t| (t, dir.to_path_buf()));
        if std::fs::create_dir_all(dir).is_err() {
            // Left to the command, whose check of --out names the flag and the rule.
            OutputLock {
                lock: None,
                created,
            }
            .abandon();
            return Ok(OutputLock {
                lock: None,
                created: None,
            });
        }
        match RunLock::acquire(dir, Access::Write, &command_line(), wait) {
            Ok(lock) => Ok(OutputLock {
                lock: Some(lock),
                created,
            }),
            Err(e) => {
                OutputLock {
                    lock: None,
                    created,
                }
                .abandon();
                Err(e.into())
            }
        }
    }

    /// Gives the lock up after a failure before anything was written: a directory created by
    /// [`OutputLock::take`] is removed again if it is empty (the lock file goes with the lock).
    pub fn abandon(mut self) {
        drop(self.lock.take());
        let Some((top, dir)) = self.created.take() else {
            return;
        };
        for d in dir.ancestors() {
            // remove_dir refuses a directory that is not empty: nothing of anyone is lost.
            if std::fs::remove_dir(d).is_err() || d == top {
                break;
            }
        }
    }
}
