//! Whole-or-absent files: every file prsm writes, other than the append-only `instances.csv`
//! and `probes.csv`, goes through [`AtomicFile`].
//!
//! A reader (or a later command after a kill, a full disk or a power cut) sees either the old
//! file or the new one, never a torn or empty one. The temporary file is created with
//! `O_EXCL | O_NOFOLLOW`, so a symlink planted at its name cannot redirect the write, and the
//! rename replaces a symlink planted at the final name instead of writing through it.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{PrsmError, Result};

/// Distinguishes the temporary files of several writers in one process (threads writing plots).
static SEQ: AtomicU64 = AtomicU64::new(0);

/// A file being written under a temporary name beside `path`; [`AtomicFile::commit`] moves it
/// into place. Dropped without a commit (an error on the way), the temporary file is removed,
/// so a failure leaves neither a 0-byte nor a partial file behind.
pub struct AtomicFile {
    file: Option<File>,
    /// `None` when `path` is a stream (a character device or a FIFO) written in place.
    tmp: Option<PathBuf>,
    path: PathBuf,
}

impl AtomicFile {
    /// Creates the temporary file beside `path` (in the same directory, so the rename cannot
    /// cross filesystems).
    ///
    /// A `path` that is a character device or a FIFO (`/dev/null`, `/dev/stdout`, a pipe) is a
    /// stream, not a file: it is written in place, since a rename would replace the device node
    /// itself. Any other non-regular file (a directory, a block device, a socket) is refused.
    pub fn create(path: &Path) -> Result<Self> {
        use std::os::unix::fs::FileTypeExt;
        if let Ok(meta) = std::fs::metadata(path) {
            let t = meta.file_type();
            if t.is_char_device() || t.is_fifo() {
                let file = OpenOptions::new()
                    .write(true)
                    .open(path)
                    .map_err(|e| PrsmError::io(path, e))?;
                return Ok(AtomicFile {
                    file: Some(file),
                    tmp: None,
                    path: path.to_path_buf(),
                });
            }
            if !t.is_file() {
                return Err(PrsmError::io(
                    path,
                    io::Error::other("not a regular file, a character device or a FIFO"),
                ));
            }
        }
        let name = path
            .file_name()
            .ok_or_else(|| PrsmError::io(path, io::Error::other("not a file name")))?
            .to_string_lossy()
            .into_owned();
        let pid = std::process::id();
        // O_EXCL makes a leftover of a killed writer (or a planted entry) a name clash rather
        // than a file we write into; a fresh sequence number steps over it.
        for _ in 0..64 {
            let seq = SEQ.fetch_add(1, Ordering::Relaxed);
            let tmp = path.with_file_name(format!(".{name}.{pid}.{seq}.tmp"));
            match OpenOptions::new()
                .write(true)
                .create_new(true)
                .custom_flags(libc::O_NOFOLLOW)
                .open(&tmp)
            {
                Ok(file) => {
                    return Ok(AtomicFile {
                        file: Some(file),
                        tmp: Some(tmp),
                        path: path.to_path_buf(),
                    })
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(PrsmError::io(path, e)),
            }
        }
        Err(PrsmError::io(
            path,
            io::Error::other("no free temporary name beside it"),
        ))
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Syncs the data, renames it into place and syncs the directory, so the new name survives
    /// a power cut as well as a kill.
    pub fn commit(mut self) -> Result<()> {
        let mut file = self.file.take().expect("commit runs once");
        let Some(tmp) = self.tmp.take() else {
            // A stream: its writes have gone out; there is nothing to sync or rename.
            return file.flush().map_err(|e| PrsmError::io(&self.path, e));
        };
        file.sync_all().map_err(|e| PrsmError::io(&self.path, e))?;
        drop(file);
        std::fs::rename(&tmp, &self.path).map_err(|e| PrsmError::io(&self.path, e))?;
        let dir = match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        File::open(dir)
            .and_then(|d| d.sync_all())
            .map_err(|e| PrsmError::io(dir, e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.as_mut().expect("not committed").write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.as_mut().expect("not committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let (Some(_), Some(tmp)) = (self.file.take(), &self.tmp) {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// The final name of a temporary file [`AtomicFile`] names `name` (`.NAME.PID.SEQ.tmp`), which
/// only a killed writer leaves behind; `None` for any other name.
pub fn temporary_of(name: &str) -> Option<&str> {
    let rest = name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (rest, seq) = rest.rsplit_once('.')?;
    let (target, pid) = rest.rsplit_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(seq) && digits(pid) && !target.is_empty()).then_some(target)
}

/// Writes `bytes` to `path` whole or not at all.
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes.as_ref())
        .map_err(|e| PrsmError::io(path, e))?;
    f.commit()
}

/// Writes a CSV file whole or not at all: `fill` writes the records into the writer it is given.
pub fn write_csv(
    path: &Path,
    fill: impl FnOnce(&mut csv::Writer<AtomicFile>) -> std::result::Result<(), csv::Error>,
) -> Result<()> {
    let mut w = csv::Writer::from_writer(AtomicFile::create(path)?);
    fill(&mut w).map_err(|e| PrsmError::csv(path, e))?;
    let f = w
        .into_inner()
        .map_err(|e| PrsmError::io(path, e.into_error()))?;
    f.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_recognised_and_nothing_else() {
        assert_eq!(temporary_of(".summary.csv.123.4.tmp"), Some("summary.csv"));
        for other in ["summary.csv", ".summary.csv.tmp", ".x.1.y.tmp", "..1.2.tmp"] {
            assert_eq!(temporary_of(other), None, "{other}");
        }
    }

    #[test]
    fn failed_write_leaves_nothing() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.csv");
        let f = AtomicFile::create(&p).unwrap();
        drop(f);
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    }
}
