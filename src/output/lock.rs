//! One writer per run directory: an advisory lock (`flock`) on `DIR/.lock`, held by every
//! command that writes into the directory for as long as it runs (docs/reliability.md).
//!
//! Two `prsm run --resume` at once appended every instance twice while the manifest said
//! complete, and `stats` then counted n = 20 per cell instead of 10 (issue 22, item 1). `flock`
//! is released by the kernel when the process dies, however it dies, so a SIGKILL never leaves
//! a stale lock to clean up by hand. The holder writes its pid, command and start time into the
//! file, so that the command refused can name it. Commands that only read the directory take
//! the lock shared: they wait for no other reader, and no writer starts while they read.
//! Where the filesystem has no `flock` (ENOLCK, some network filesystems) a lease file with a
//! heartbeat stands in for it (`super::lease`).

use crate::error::{PrsmError, Result};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The lock file's name inside a run directory: there while a command holds it (a writer
/// removes it when done), not a run file (`--force` leaves it).
pub const LOCK_FILE: &str = ".lock";

/// True for the files of the directory's lock (the `flock` file and the lease that stands in
/// for it): no file of a run, and no reason to call a directory occupied.
pub fn is_lock_file(name: &std::ffi::OsStr) -> bool {
    name == LOCK_FILE || name == super::lease::LEASE_FILE
}

/// How long `prsm run --resume` waits for the lock by default: a Slurm job requeued after a
/// pre-emption or a node failure can start while the old task is still being killed (its
/// SIGTERM grace period, then SIGKILL, is 30 s by default: `KillWait`).
pub const RESUME_LOCK_WAIT: Duration = Duration::from_secs(30);

/// The environment variable that overrides the wait, in seconds (every command: 0 by default,
/// [`RESUME_LOCK_WAIT`] for `--resume`).
pub const LOCK_WAIT_ENV: &str = "PRSM_LOCK_WAIT";

/// How often a waiting command tries the lock again.
const RETRY: Duration = Duration::from_millis(100);

/// How a command holds the lock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// A command that writes into the directory: alone.
    Write,
    /// A command that only reads it: together with other readers, never with a writer.
    Read,
}

/// A held lock on a run directory, released when dropped (or when the process dies).
#[derive(Debug)]
pub struct RunLock {
    /// Holds the lock: closing it releases it.
    file: File,
    path: PathBuf,
    access: Access,
    /// The lease that stands in for `flock` where the filesystem has none.
    _lease: Option<super::lease::Lease>,
}

/// Test-only: makes `flock` fail as with ENOLCK when set, so that the lease that stands in
/// for it there runs in tests on a local filesystem.
pub const NO_FLOCK_ENV: &str = "PRSM_TEST_NO_FLOCK";

/// The wait of a command: [`LOCK_WAIT_ENV`] when set, else `default`. A value that is not a
/// number of seconds ≥ 0 is an error naming it.
pub fn wait_from_env(default: Duration) -> Result<Duration> {
    match std::env::var(LOCK_WAIT_ENV) {
        Err(_) => Ok(default),
        Ok(v) => match v.trim().parse::<f64>() {
            Ok(s) if s.is_finite() && (0.0..=86_400.0).contains(&s) => {
                Ok(Duration::from_secs_f64(s))
            }
            _ => Err(PrsmError::invalid(
                LOCK_WAIT_ENV,
                "must be a number of seconds from 0 to 86400",
                v,
            )),
        },
    }
}

impl RunLock {
    /// Locks the existing directory `dir` for `command` (as the user typed it, for the message
    /// of a command refused), trying for up to `wait`. Held by another command after the wait:
    /// [`PrsmError::Locked`], naming the directory and the holder.
    pub fn acquire(dir: &Path, access: Access, command: &str, wait: Duration) -> Result<RunLock> {
        let path = dir.join(LOCK_FILE);
        let open = || {
            // O_NOFOLLOW: a symlink planted as `.lock` must not make prsm write elsewhere.
            OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
                .open(&path)
                .map_err(|e| PrsmError::io(&path, e))
        };
        let mut file = open()?;
        let op = match access {
            Access::Write => libc::LOCK_EX,
            Access::Read => libc::LOCK_SH,
        };
        let start = Instant::now();
        let mut lease = None;
        let no_flock = std::env::var_os(NO_FLOCK_ENV).is_some();
        loop {
            // SAFETY: flock on a descriptor this function owns; no memory is passed.
            let rc = if no_flock {
                -1
            } else {
                unsafe { libc::flock(file.as_raw_fd(), op | libc::LOCK_NB) }
            };
            if rc == 0 {
                // A writer removes the file when it is done (Drop): a lock won on the file it
                // removed is no lock on the directory, so take the one now in its place.
                if same_file(&file, &path) {
                    break;
                }
                file = open()?;
                continue;
            }
            let err = if no_flock {
                std::io::Error::from_raw_os_error(libc::ENOLCK)
            } else {
                std::io::Error::last_os_error()
            };
            match err.raw_os_error() {
                Some(libc::EWOULDBLOCK) => {}
                Some(libc::EINTR) => continue,
                // Some network filesystems have no flock (ENOLCK): a lease file with a
                // heartbeat stands in for it (src/output/lease.rs).
                Some(libc::ENOLCK) => {
                    let tell = |s: &str| eprintln!("notice: {s}");
                    match access {
                        Access::Write => {
                            let left = wait.saturating_sub(start.elapsed());
                            lease = Some(super::lease::Lease::acquire(dir, command, left, &tell)?);
                        }
                        Access::Read => super::lease::Lease::check_free(dir)?,
                    }
                    break;
                }
                _ => return Err(PrsmError::io(&path, err)),
            }
            if start.elapsed() >= wait {
                return Err(PrsmError::Locked {
                    dir: dir.display().to_string(),
                    holder: holder(&mut file),
                    waited_s: wait.as_secs_f64(),
                });
            }
            std::thread::sleep(RETRY);
        }
        if access == Access::Write {
            let started = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            let text = format!(
                "pid {}\ncommand {}\nstarted_unix {started}\n",
                std::process::id(),
                command.replace('\n', " ")
            );
            file.set_len(0)
                .and_then(|()| file.rewind())
                .and_then(|()| file.write_all(text.as_bytes()))
                .map_err(|e| PrsmError::io(&path, e))?;
        }
        Ok(RunLock {
            file,
            path,
            access,
            _lease: lease,
        })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Removed while still held, so that a directory keeps no trace of a command that
        // ended: a command waiting on the removed file finds it gone once it wins it
        // (`same_file`) and locks the new one. A reader removes it only when it can make its
        // lock exclusive, i.e. no other reader holds it. A file left by a killed command is
        // harmless: its lock died with it.
        let alone = self.access == Access::Write
            // SAFETY: flock on the descriptor this lock owns; no memory is passed.
            || unsafe { libc::flock(self.file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0;
        if alone {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// True when `path` is still the file `file` has open.
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::symlink_metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Who holds the lock, from what its holder wrote (a reader writes nothing).
fn holder(file: &mut File) -> String {
    let mut text = String::new();
    let _ = file.rewind().and_then(|()| file.read_to_string(&mut text));
    let field = |k: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(k).map(|v| v.trim().to_string()))
    };
    match (field("pid "), field("command "), field("started_unix ")) {
        (Some(pid), cmd, started) => {
            let mut s = format!("pid {pid}");
            if let Some(c) = cmd {
                s.push_str(&format!(" ({c}"));
                if let Some(t) = started.and_then(|t| t.parse::<u64>().ok()) {
                    let now = std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .map_or(t, |d| d.as_secs());
                    s.push_str(&format!(", started {} s ago", now.saturating_sub(t)));
                }
                s.push(')');
            }
            s
        }
        _ => "a prsm command reading it".into(),
    }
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
    /// Locks `dir` for writing, waiting `default_wait` (or `PRSM_LOCK_WAIT`), for `command`
    /// (what a refused command's message names). A `dir` that is no directory or cannot be
    /// created is left to the command to report.
    pub fn take(dir: &Path, default_wait: Duration, command: &str) -> Result<OutputLock> {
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
        match RunLock::acquire(dir, Access::Write, command, wait) {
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
                Err(e)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Within one process two opens of the file are two open file descriptions, which `flock`
    /// treats as two holders: the second writer is refused, naming the first's pid.
    #[test]
    fn a_second_writer_is_refused_naming_the_first() {
        let dir = tempfile::tempdir().unwrap();
        let first = RunLock::acquire(dir.path(), Access::Write, "prsm run x", Duration::ZERO)
            .expect("the first writer locks");
        let e = RunLock::acquire(dir.path(), Access::Read, "prsm stats", Duration::ZERO)
            .expect_err("a reader waits for the writer");
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("pid {}", std::process::id())) && msg.contains("prsm run x"),
            "{msg}"
        );
        drop(first);
        let a = RunLock::acquire(dir.path(), Access::Read, "a", Duration::ZERO).unwrap();
        let b = RunLock::acquire(dir.path(), Access::Read, "b", Duration::ZERO)
            .expect("readers share the lock");
        let e = RunLock::acquire(dir.path(), Access::Write, "c", Duration::ZERO).unwrap_err();
        assert!(e.to_string().contains("reading it"), "{e}");
        drop((a, b));
    }
}
