//! Bounded, safe reads of the files a user names (a spec, a `clearances_file`).
//!
//! A path that is not a regular file (a FIFO would block forever, `/dev/zero` or
//! `/dev/urandom` never end, a directory is no text) or that is larger than its limit is
//! refused before reading, from its metadata; the read itself stops one byte past the limit,
//! so a file that grows while it is read cannot exhaust memory either.

use crate::error::{PrsmError, Result};
use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Largest spec file read, bytes. The shipped specs are a few KiB; 4 MiB leaves room for axes
/// given as long explicit lists (about 200,000 values) while refusing a wrong path at once.
pub const SPEC_MAX_BYTES: u64 = 4 << 20;

/// Largest `clearances_file` read, bytes. The largest model (16 rollers × 64 threads, two
/// interfaces) has 2,048 rows of at most about 40 bytes, some 80 KiB; 16 MiB allows generous
/// comments and formatting and still refuses a wrong path before it can fill memory.
pub const CLEARANCES_MAX_BYTES: u64 = 16 << 20;

/// Reads `path` as UTF-8 text of at most `limit` bytes; `what` names the file's role in the
/// messages ("spec file", "clearances file"). A special file, a directory, a larger file or
/// text that is not UTF-8 is an [`PrsmError::Spec`] naming the file and the rule, never its
/// content.
pub fn read_text(path: &Path, limit: u64, what: &str) -> Result<String> {
    let refuse = |message: String| PrsmError::Spec {
        path: path.display().to_string(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| PrsmError::io(path, e))?;
    if !meta.is_file() {
        let kind = if meta.is_dir() {
            "a directory"
        } else {
            "a special file (a FIFO, device or socket)"
        };
        return Err(refuse(format!(
            "is {kind}: a {what} must be a regular file"
        )));
    }
    let too_large = |size: String| {
        refuse(format!(
            "is {size} bytes: a {what} may hold at most {limit} bytes"
        ))
    };
    if meta.len() > limit {
        return Err(too_large(meta.len().to_string()));
    }
    // O_NONBLOCK: should the path be swapped for a FIFO after the check, the open does not
    // wait for a writer (and the check below on the opened file refuses it).
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| PrsmError::io(path, e))?;
    if !file
        .metadata()
        .map_err(|e| PrsmError::io(path, e))?
        .is_file()
    {
        return Err(refuse(format!(
            "is not a regular file: a {what} must be one"
        )));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| PrsmError::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(format!("more than {limit}")));
    }
    String::from_utf8(bytes).map_err(|e| {
        let before = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let column = before.len()
            - before
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |p| p + 1)
            + 1;
        refuse(format!(
            "line {line}, column {column}: not UTF-8 text: a {what} must be a text file"
        ))
    })
}
