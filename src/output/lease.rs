//! The lock of a run directory where `flock` is unavailable (ENOLCK: some network
//! filesystems, the cluster volumes of docs/cluster.md): a lease file, `DIR/.lock.lease`, that
//! names its holder (host, pid, command) and a heartbeat the holder renews while it runs.
//!
//! The kernel releases a `flock` when its holder dies; nothing releases a lease file. So a
//! lease whose heartbeat stopped for [`STALE_AFTER`], or whose holder is a process of this
//! host that no longer exists, is stale, and the next command takes it over, saying whose it
//! was. Only writers take the lease; a reader is refused while a writer's lease is live, but
//! does not keep a writer out (a weaker promise than `flock`'s, said in docs/reliability.md).

use crate::error::{PrsmError, Result};
use std::fs::OpenOptions;
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The lease file's name inside a run directory.
pub const LEASE_FILE: &str = ".lock.lease";

/// How often the holder renews its heartbeat.
pub const HEARTBEAT: Duration = Duration::from_secs(10);

/// A heartbeat older than this means the holder is gone: six missed renewals, so a holder
/// stalled by a busy filesystem for a minute is not taken over.
pub const STALE_AFTER: Duration = Duration::from_secs(60);

/// How often a waiting command looks at the lease again.
const RETRY: Duration = Duration::from_millis(200);

/// A held lease: renewed by a thread of its own, removed when dropped.
#[derive(Debug)]
pub struct Lease {
    path: PathBuf,
    me: String,
    stop: Arc<AtomicBool>,
    beat: Option<std::thread::JoinHandle<()>>,
}

fn now_unix() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// This machine's name (the holder's host decides whether its pid can be looked at).
fn host() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into the buffer it is given.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    if rc == 0 {
        String::from_utf8_lossy(&buf[..end]).into_owned()
    } else {
        "unknown".into()
    }
}

/// The fields of a lease file.
#[derive(Debug, Default)]
struct Holder {
    host: String,
    pid: u32,
    command: String,
    heartbeat: u64,
}

impl Holder {
    fn read(path: &Path) -> Option<Holder> {
        let text = std::fs::read_to_string(path).ok()?;
        let field = |k: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(k).map(|v| v.trim().to_string()))
        };
        Some(Holder {
            host: field("host ")?,
            pid: field("pid ")?.parse().ok()?,
            command: field("command ").unwrap_or_default(),
            heartbeat: field("heartbeat_unix ")?.parse().ok()?,
        })
    }

    /// Why the holder is gone, if it is.
    fn gone(&self, host: &str) -> Option<String> {
        let age = now_unix().saturating_sub(self.heartbeat);
        if age >= STALE_AFTER.as_secs() {
            return Some(format!("its last heartbeat was {age} s ago"));
        }
        // SAFETY: kill with signal 0 sends nothing; it only asks whether the pid exists.
        let dead = self.host == host
            && unsafe { libc::kill(self.pid as libc::pid_t, 0) } != 0
            && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH);
        dead.then(|| "that process no longer exists".to_string())
    }

    fn describe(&self) -> String {
        let age = now_unix().saturating_sub(self.heartbeat);
        format!(
            "pid {} on {} ({}, heartbeat {age} s ago)",
            self.pid, self.host, self.command
        )
    }
}

fn text(me: &str) -> String {
    format!("{me}heartbeat_unix {}\n", now_unix())
}

impl Lease {
    /// Takes the lease of `dir` for `command`, waiting up to `wait` for a live holder;
    /// `notice` receives what the user should know (a stale lease taken over).
    pub fn acquire(
        dir: &Path,
        command: &str,
        wait: Duration,
        notice: &dyn Fn(&str),
    ) -> Result<Lease> {
        let path = dir.join(LEASE_FILE);
        let host = host();
        let me = format!(
            "host {host}\npid {}\ncommand {}\n",
            std::process::id(),
            command.replace('\n', " ")
        );
        let start = Instant::now();
        loop {
            let created = OpenOptions::new()
                .write(true)
                .create_new(true)
                .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
                .open(&path);
            match created {
                Ok(mut f) => {
                    f.write_all(text(&me).as_bytes())
                        .and_then(|()| f.sync_all())
                        .map_err(|e| PrsmError::io(&path, e))?;
                    return Ok(Lease::hold(path, me));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(PrsmError::io(&path, e)),
            }
            match Holder::read(&path) {
                Some(h) => {
                    if let Some(why) = h.gone(&host) {
                        notice(&format!(
                            "took over the lock of {} from {}: {why}",
                            dir.display(),
                            h.describe()
                        ));
                        let _ = std::fs::remove_file(&path);
                        continue;
                    }
                    if start.elapsed() >= wait {
                        return Err(PrsmError::Locked {
                            dir: dir.display().to_string(),
                            holder: h.describe(),
                            waited_s: wait.as_secs_f64(),
                        });
                    }
                }
                // Being written by its creator this instant, or not a lease at all: a file
                // that stays unreadable for STALE_AFTER is taken over like a stale one.
                None => {
                    let age = std::fs::metadata(&path)
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|t| t.elapsed().ok())
                        .unwrap_or_default();
                    if age >= STALE_AFTER {
                        let _ = std::fs::remove_file(&path);
                        continue;
                    }
                }
            }
            std::thread::sleep(RETRY);
        }
    }

    /// Checks, for a command that only reads `dir`, that no writer holds a live lease.
    pub fn check_free(dir: &Path) -> Result<()> {
        let path = dir.join(LEASE_FILE);
        match Holder::read(&path) {
            Some(h) if h.gone(&host()).is_none() => Err(PrsmError::Locked {
                dir: dir.display().to_string(),
                holder: h.describe(),
                waited_s: 0.0,
            }),
            _ => Ok(()),
        }
    }

    fn hold(path: PathBuf, me: String) -> Lease {
        let stop = Arc::new(AtomicBool::new(false));
        let (p, m, s) = (path.clone(), me.clone(), stop.clone());
        let beat = std::thread::spawn(move || {
            while !s.load(Ordering::SeqCst) {
                std::thread::park_timeout(HEARTBEAT);
                if s.load(Ordering::SeqCst) {
                    break;
                }
                // Renewed in place only while it is still this holder's.
                if std::fs::read_to_string(&p).is_ok_and(|t| t.starts_with(&m)) {
                    let _ = std::fs::write(&p, text(&m));
                }
            }
        });
        Lease {
            path,
            me,
            stop,
            beat: Some(beat),
        }
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(b) = self.beat.take() {
            b.thread().unpark();
            let _ = b.join();
        }
        if std::fs::read_to_string(&self.path).is_ok_and(|t| t.starts_with(&self.me)) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_live_lease_refuses_a_stale_one_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let quiet = |_: &str| {};
        let first = Lease::acquire(dir.path(), "prsm run a", Duration::ZERO, &quiet).unwrap();
        let e = Lease::acquire(dir.path(), "prsm run b", Duration::ZERO, &quiet).unwrap_err();
        assert!(e.to_string().contains("prsm run a"), "{e}");
        assert!(Lease::check_free(dir.path()).is_err());
        drop(first);
        assert!(
            !dir.path().join(LEASE_FILE).exists(),
            "removed when dropped"
        );
        // A holder whose heartbeat stopped long ago, on another host.
        let old = now_unix() - STALE_AFTER.as_secs() - 5;
        std::fs::write(
            dir.path().join(LEASE_FILE),
            format!("host elsewhere\npid 1\ncommand prsm run c\nheartbeat_unix {old}\n"),
        )
        .unwrap();
        let said = std::cell::RefCell::new(String::new());
        let tell = |s: &str| *said.borrow_mut() = s.to_string();
        let l = Lease::acquire(dir.path(), "prsm run d", Duration::ZERO, &tell).unwrap();
        assert!(
            said.borrow().contains("took over") && said.borrow().contains("pid 1 on elsewhere"),
            "{}",
            said.borrow()
        );
        drop(l);
    }
}
