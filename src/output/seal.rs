//! The seal of `instances.csv`: its length and hash where batches were committed, recorded in
//! `manifest.json`, so that a row deleted, repeated or changed after prsm wrote it is found
//! before any statistic is computed from it (docs/reliability.md).
//!
//! The hash is FNV-1a ([`crate::hash`]), carried from batch to batch, so sealing costs no
//! extra read. It finds accidents and edits, not forgery: anyone who can edit the file can
//! edit the manifest too.

use crate::error::{PrsmError, Result};
use crate::hash::{fnv1a_extend, FNV1A_EMPTY};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

/// Most marks a seal keeps: a long run commits thousands of batches, and the manifest, written
/// after each, must not grow with them. When full, every second mark is dropped, so the
/// spacing doubles and a changed row is still placed within 1/32 of the file or better.
pub const MAX_MARKS: usize = 64;

/// The file as it was after one commit.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Mark {
    /// Data rows (the header not counted).
    pub rows: u64,
    /// Bytes, the header included.
    pub bytes: u64,
    /// FNV-1a of those bytes, 16 hex digits (a JSON number cannot hold 64 bits).
    pub fnv1a: String,
}

/// Marks in file order; the last is the whole committed file.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Seal {
    /// Marks, at most [`MAX_MARKS`].
    pub marks: Vec<Mark>,
}

impl Seal {
    /// The whole committed file: rows and bytes (0 for an empty seal).
    pub fn end(&self) -> (u64, u64) {
        self.marks.last().map_or((0, 0), |m| (m.rows, m.bytes))
    }
}

/// Builds a seal while a file is written.
#[derive(Debug, Clone)]
pub struct Sealer {
    rows: u64,
    bytes: u64,
    hash: u64,
    marks: Vec<Mark>,
}

impl Default for Sealer {
    fn default() -> Self {
        Sealer {
            rows: 0,
            bytes: 0,
            hash: FNV1A_EMPTY,
            marks: Vec::new(),
        }
    }
}

impl Sealer {
    /// Carries on the seal of the existing file `path` of `rows` data rows (a resumed run): its
    /// bytes are hashed once, and the marks of `earlier` that lie within them are kept.
    pub fn over_file(path: &Path, rows: u64, earlier: Option<&Seal>) -> Result<Sealer> {
        let mut s = Sealer::default();
        let f = File::open(path).map_err(|e| PrsmError::io(path, e))?;
        let mut r = BufReader::with_capacity(1 << 16, f);
        let mut buf = vec![0u8; 1 << 16];
        loop {
            let n = r.read(&mut buf).map_err(|e| PrsmError::io(path, e))?;
            if n == 0 {
                break;
            }
            s.feed(&buf[..n], 0);
        }
        s.rows = rows;
        if let Some(e) = earlier {
            s.marks = e
                .marks
                .iter()
                .filter(|m| m.bytes <= s.bytes)
                .cloned()
                .collect();
        }
        s.mark();
        Ok(s)
    }

    /// Adds `bytes` holding `rows` data rows.
    pub fn feed(&mut self, bytes: &[u8], rows: u64) {
        self.hash = fnv1a_extend(self.hash, bytes);
        self.bytes += bytes.len() as u64;
        self.rows += rows;
    }

    /// Records the file as it is now (after a commit).
    pub fn mark(&mut self) {
        if self.marks.last().is_some_and(|m| m.bytes == self.bytes) {
            return;
        }
        self.marks.push(Mark {
            rows: self.rows,
            bytes: self.bytes,
            fnv1a: format!("{:016x}", self.hash),
        });
        if self.marks.len() > MAX_MARKS {
            let last = self.marks.pop();
            self.marks = self
                .marks
                .drain(..)
                .skip(1)
                .step_by(2)
                .chain(last)
                .collect();
        }
    }

    /// The seal so far.
    pub fn seal(&self) -> Seal {
        Seal {
            marks: self.marks.clone(),
        }
    }
}

/// What a check of a file against its seal found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Breach {
    /// The file ends before the seal does.
    Short {
        /// Bytes in the file.
        bytes: u64,
        /// Bytes the seal covers.
        sealed: u64,
    },
    /// The bytes up to a mark are not those sealed: the change lies in these data rows
    /// (1-based, the header not counted; `from` > 1 means the rows before are as written).
    Changed {
        /// First row of the span the change is in.
        from: u64,
        /// Last row of that span.
        to: u64,
        /// Line of the file where the first differing mark's span starts (the header is 1).
        line: u64,
    },
}

/// What [`check`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Checked {
    /// The first mark that fails, if one does.
    pub breach: Option<Breach>,
    /// Bytes in the file.
    pub len: u64,
    /// Rows and bytes up to the last mark that matches: what is still as the run wrote it.
    pub good: (u64, u64),
}

/// Checks `path` against `seal`. Bytes after the last mark are not looked at: the caller
/// decides what they mean.
pub fn check(path: &Path, seal: &Seal) -> Result<Checked> {
    let f = File::open(path).map_err(|e| PrsmError::io(path, e))?;
    let len = f.metadata().map_err(|e| PrsmError::io(path, e))?.len();
    let mut r = BufReader::with_capacity(1 << 16, f);
    let (mut pos, mut hash) = (0u64, FNV1A_EMPTY);
    let (mut prev_rows, mut prev_bytes, mut buf) = (0u64, 0u64, vec![0u8; 1 << 16]);
    for m in &seal.marks {
        let good = (prev_rows, prev_bytes);
        if len < m.bytes {
            return Ok(Checked {
                breach: Some(Breach::Short {
                    bytes: len,
                    sealed: seal.end().1,
                }),
                len,
                good,
            });
        }
        while pos < m.bytes {
            let want = ((m.bytes - pos) as usize).min(buf.len());
            r.read_exact(&mut buf[..want])
                .map_err(|e| PrsmError::io(path, e))?;
            hash = fnv1a_extend(hash, &buf[..want]);
            pos += want as u64;
        }
        if format!("{hash:016x}") != m.fnv1a {
            return Ok(Checked {
                breach: Some(Breach::Changed {
                    from: prev_rows + 1,
                    to: m.rows.max(prev_rows + 1),
                    line: prev_rows + 2,
                }),
                len,
                good,
            });
        }
        prev_rows = m.rows;
        prev_bytes = pos;
    }
    Ok(Checked {
        breach: None,
        len,
        good: (prev_rows, prev_bytes),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_thin_to_the_cap_and_keep_the_end() {
        let mut s = Sealer::default();
        for k in 0..1000u64 {
            s.feed(format!("{k},x\n").as_bytes(), 1);
            s.mark();
            assert!(s.marks.len() <= MAX_MARKS);
        }
        let seal = s.seal();
        assert_eq!(seal.end().0, 1000);
        assert!(seal.marks.windows(2).all(|w| w[0].bytes < w[1].bytes));
        assert!(seal.marks.len() >= MAX_MARKS / 2);
    }

    #[test]
    fn a_changed_byte_is_placed_between_marks() {
        let dir = std::env::temp_dir().join(format!("prsm-seal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("f.csv");
        let mut s = Sealer::default();
        let mut text = String::from("id,v\n");
        s.feed(text.as_bytes(), 0);
        s.mark();
        for k in 0..10 {
            let row = format!("{k},1\n");
            s.feed(row.as_bytes(), 1);
            text += &row;
            if k % 3 == 2 {
                s.mark();
            }
        }
        s.mark();
        std::fs::write(&path, &text).unwrap();
        assert_eq!(check(&path, &s.seal()).unwrap().breach, None);
        std::fs::write(&path, text.replace("4,1", "4,2")).unwrap();
        let c = check(&path, &s.seal()).unwrap();
        assert_eq!(
            c.breach,
            Some(Breach::Changed {
                from: 4,
                to: 6,
                line: 5
            })
        );
        assert_eq!(
            c.good,
            (3, 5 + 3 * 4),
            "the header and rows 1 to 3 are as written"
        );
        std::fs::write(&path, &text[..text.len() - 3]).unwrap();
        assert!(matches!(
            check(&path, &s.seal()).unwrap().breach,
            Some(Breach::Short { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
