//! The check of a run directory's `instances.csv` against its `manifest.json`, made before any
//! statistic is computed from it (`prsm stats`, `merge`, `report`, `plot`, `sensitivity`): a
//! deleted, repeated, reordered or changed row, a status or a value that prsm never writes,
//! or a row moved to another cell fails with the file and the line, instead of giving a
//! silently different n (docs/reliability.md).
//!
//! Two checks, both always made unless the user opts out ([`Trust::AsIs`]):
//! - the seal ([`crate::output::seal`]): the bytes up to each committed batch hash as the
//!   run recorded them (directories written before prsm sealed them have none);
//! - the content: the header this sweep writes, each row's field count, ids that are the
//!   shard's first `completed` in order (none missing, none twice), a known status, every
//!   number parsing, the grid axes' values those of the id's cell, and the rows per status
//!   those the manifest counts.

use super::expand::{grid_digits, Mode};
use super::shard::Shard;
use crate::error::{PrsmError, Result};
use crate::observe::steady::Response;
use crate::observe::Status;
use crate::output::csv::{instance_header, num};
use crate::output::seal::{self, Breach};
use crate::output::Manifest;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

/// How far a command trusts a run's `instances.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Trust {
    /// Check it against the manifest (the default).
    #[default]
    Verify,
    /// Use it as it is (`--unverified`: a file edited on purpose).
    AsIs,
}

impl Trust {
    /// The trust of a command given `--unverified` (Python's `unverified=`) or not.
    pub fn unverified(as_is: bool) -> Trust {
        if as_is {
            Trust::AsIs
        } else {
            Trust::Verify
        }
    }
}

/// What the check found in a file it accepted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Verified {
    /// Data rows checked.
    pub rows: u64,
    /// What the user should know (an unsealed directory, an unverified file).
    pub notes: Vec<String>,
}

/// What the message of a failed check tells the user to do.
const REMEDY: &str = "the file is not what prsm wrote; restore it, run the sweep again \
                      (`prsm run SPEC --out DIR --force`), or pass --unverified to use it as it is";

fn damaged(path: &Path, message: impl Into<String>) -> PrsmError {
    PrsmError::DataFile {
        path: path.display().to_string(),
        message: format!("{}; {REMEDY}", message.into()),
    }
}

/// What is wrong with a file that fails its seal.
pub fn breach_text(b: &Breach) -> String {
    match b {
        Breach::Short { bytes, sealed } => {
            format!("holds {bytes} bytes where the batches its manifest.json seals hold {sealed}")
        }
        Breach::Changed { from, to, line } => format!(
            "line {line}: rows {from} to {to} are not the bytes the run committed \
             (manifest.json's seal): a row was changed, deleted or added there"
        ),
    }
}

/// The error for a file that fails its seal.
pub fn breach_error(path: &Path, b: &Breach) -> PrsmError {
    damaged(path, breach_text(b))
}

/// Checks `dir/instances.csv` against `m` (see the module docs).
pub fn instances(dir: &Path, m: &Manifest, trust: Trust) -> Result<Verified> {
    let path = dir.join("instances.csv");
    if trust == Trust::AsIs {
        return Ok(Verified {
            rows: 0,
            notes: vec![format!(
                "{} not checked against its manifest (--unverified)",
                path.display()
            )],
        });
    }
    let mut out = Verified::default();
    let (len, checked_len) = match &m.seal {
        Some(s) => {
            let c = seal::check(&path, s)?;
            if let Some(b) = &c.breach {
                // The rows themselves may say what changed, more precisely than the seal can.
                check_rows(&path, m, c.len)?;
                return Err(breach_error(&path, b));
            }
            let len = c.len;
            let (rows, bytes) = s.end();
            if rows != m.completed {
                return Err(damaged(
                    &dir.join("manifest.json"),
                    format!(
                        "says {} instances are complete where its seal covers {rows} rows",
                        m.completed
                    ),
                ));
            }
            if len > bytes {
                let what = if m.state == "complete" {
                    "after the last batch the run committed".to_string()
                } else {
                    format!(
                        "after the last batch its manifest records: the run was killed while \
                         it wrote them ({}); `prsm run SPEC --out {} --resume` finishes it",
                        m.state,
                        dir.display()
                    )
                };
                return Err(damaged(
                    &path,
                    format!("holds {} bytes {what}", len - bytes),
                ));
            }
            (len, bytes)
        }
        None => {
            out.notes.push(format!(
                "{} has no seal (written before prsm sealed run files): its rows are checked, \
                 its bytes cannot be",
                path.display()
            ));
            let len = std::fs::metadata(&path)
                .map_err(|e| PrsmError::io(&path, e))?
                .len();
            (len, len)
        }
    };
    debug_assert!(checked_len <= len);
    out.rows = check_rows(&path, m, checked_len)?;
    Ok(out)
}

/// What a column holds.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Id,
    Count,
    Flag,
    Float,
    Axis(usize),
    Status,
    Response,
    OptionalCount,
    OptionalFloat,
    Floats,
}

fn kind_of(name: &str, axes: &[String]) -> Kind {
    if let Some(k) = axes.iter().position(|a| a == name) {
        return Kind::Axis(k);
    }
    match name {
        "instance" => Kind::Id,
        "draw" | "steps" | "halvings" => Kind::Count,
        "checked" => Kind::Flag,
        "status" => Kind::Status,
        "response" => Kind::Response,
        "settled" | "measured" => Kind::OptionalCount,
        "window_tol" => Kind::OptionalFloat,
        "poincare" => Kind::Floats,
        _ => Kind::Float,
    }
}

/// Whether `text` is a value of `kind`; `None` when it is.
fn bad_value(kind: Kind, text: &str, responses: &[String]) -> Option<&'static str> {
    let float = |t: &str| t.parse::<f64>().is_ok();
    let count = |t: &str| t.parse::<u64>().is_ok();
    let ok = match kind {
        Kind::Id | Kind::Count => count(text),
        Kind::Flag => text == "0" || text == "1",
        Kind::Float => float(text),
        Kind::Axis(_) => text.parse::<f64>().is_ok_and(f64::is_finite),
        Kind::Status => Status::ALL.iter().any(|s| s.name() == text),
        Kind::Response => text.is_empty() || responses.iter().any(|r| r == text),
        Kind::OptionalCount => text.is_empty() || count(text),
        Kind::OptionalFloat => text.is_empty() || float(text),
        Kind::Floats => text.split(' ').all(|t| t.is_empty() || float(t)),
    };
    (!ok).then_some(match kind {
        Kind::Id | Kind::Count | Kind::OptionalCount => "a whole number",
        Kind::Flag => "0 or 1",
        Kind::Float | Kind::OptionalFloat | Kind::Floats => "a number",
        Kind::Axis(_) => "a finite number",
        Kind::Status => "a status prsm writes",
        Kind::Response => "a response class prsm writes",
    })
}

/// The grid axes' values of `m` (None for a random axis), as the CSV writes them.
fn grid_values(m: &Manifest) -> Vec<Option<Vec<String>>> {
    m.axes
        .iter()
        .map(|a| {
            (a.kind == "grid").then(|| {
                a.values
                    .as_array()
                    .map(|v| v.iter().filter_map(|x| x.as_f64()).map(num).collect())
                    .unwrap_or_default()
            })
        })
        .collect()
}

/// Reads the first `len` bytes of `path` through and checks every row; returns the row count.
fn check_rows(path: &Path, m: &Manifest, len: u64) -> Result<u64> {
    let axes = m.axis_names();
    let axis_refs: Vec<&str> = axes.iter().map(String::as_str).collect();
    let metric_refs: Vec<&str> = m.metrics.iter().map(String::as_str).collect();
    let header = instance_header(&axis_refs, &metric_refs);
    let kinds: Vec<Kind> = header.iter().map(|h| kind_of(h, &axes)).collect();
    let responses = Response::names();
    let grid = grid_values(m);
    let lens: Vec<Option<u64>> = grid
        .iter()
        .map(|g| g.as_ref().map(|v| v.len() as u64))
        .collect();
    let per_cell = m.draws.max(1) * m.samples.max(1);
    // Only the points mode reads its cells otherwise; an unknown name is a foreign manifest,
    // whose rows the checks below refuse on their own.
    let mode = Mode::parse(&m.mode).unwrap_or(Mode::Grid);
    let shard = Shard::from(m.shard);
    let file = std::fs::File::open(path).map_err(|e| PrsmError::io(path, e))?;
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(std::io::BufReader::new(file.take(len)));
    let mut rec = csv::StringRecord::new();
    let at = |line: u64, what: String| damaged(path, format!("line {line}: {what}"));
    let mut rows = 0u64;
    let mut statuses: BTreeMap<String, u64> = BTreeMap::new();
    let mut first = true;
    loop {
        let more = r.read_record(&mut rec).map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            at(line, format!("not CSV ({e})"))
        })?;
        if !more {
            break;
        }
        let line = rec.position().map_or(0, |p| p.line());
        if std::mem::take(&mut first) {
            if rec.iter().ne(header.iter().map(String::as_str)) {
                let found: Vec<&str> = rec.iter().collect();
                let what = match (
                    header.iter().find(|h| !found.contains(&h.as_str())),
                    found.iter().find(|f| !header.iter().any(|h| h == *f)),
                ) {
                    (Some(h), _) => format!("has no column `{h}`, which this sweep writes"),
                    (None, Some(f)) => {
                        format!("has a column `{}` this sweep does not write", clip(f))
                    }
                    (None, None) => "holds this sweep's columns in another order".into(),
                };
                return Err(at(line, what));
            }
            continue;
        }
        if rec.len() != header.len() {
            return Err(at(
                line,
                format!("{} fields where the header has {}", rec.len(), header.len()),
            ));
        }
        for (c, text) in rec.iter().enumerate() {
            if let Some(want) = bad_value(kinds[c], text, &responses) {
                return Err(at(
                    line,
                    format!("`{}` is `{}`, not {want}", header[c], clip(text)),
                ));
            }
        }
        let id: u64 = rec[0].parse().expect("checked as a whole number");
        let expected = shard.id(rows);
        if rows >= m.completed || id != expected {
            let what = if rows >= m.completed {
                format!(
                    "instance {id} is beyond the {} instances manifest.json says are complete",
                    m.completed
                )
            } else if id < expected {
                format!("instance {id} comes again or out of order (instance {expected} is due)")
            } else {
                format!("instance {expected} is missing (instance {id} follows)")
            };
            return Err(at(line, what));
        }
        let digits = grid_digits(mode, id / per_cell, &lens);
        for (k, values) in grid.iter().enumerate() {
            let Some(values) = values else { continue };
            let c = 2 + k;
            let want = values.get(digits[k] as usize);
            if want.map(String::as_str) != Some(&rec[c]) {
                return Err(at(
                    line,
                    format!(
                        "instance {id} has {} = {} where its cell has {}",
                        axes[k],
                        clip(&rec[c]),
                        want.map_or("no value", String::as_str)
                    ),
                ));
            }
        }
        let status = kinds.iter().position(|k| *k == Kind::Status);
        if let Some(c) = status {
            *statuses.entry(rec[c].to_string()).or_default() += 1;
        }
        rows += 1;
    }
    if first {
        return Err(damaged(path, "is empty (no header)"));
    }
    if rows != m.completed {
        return Err(damaged(
            path,
            format!(
                "holds {rows} rows where manifest.json says {} instances are complete \
                 (instance {} is the first missing)",
                m.completed,
                shard.id(rows)
            ),
        ));
    }
    if !m.status_counts.is_empty() && statuses != m.status_counts {
        return Err(damaged(
            path,
            format!(
                "holds {} where manifest.json counts {}",
                counts(&statuses),
                counts(&m.status_counts)
            ),
        ));
    }
    Ok(rows)
}

fn counts(c: &BTreeMap<String, u64>) -> String {
    c.iter()
        .map(|(k, v)| format!("{v} {k}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A field as a message quotes it: at most 40 characters (a damaged file can hold anything).
fn clip(text: &str) -> String {
    const MAX: usize = 40;
    match text.char_indices().nth(MAX) {
        Some((i, _)) => format!("{}…", &text[..i]),
        None => text.to_string(),
    }
}
