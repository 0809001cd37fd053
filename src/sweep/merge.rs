//! `prsm merge`: joins shard directories into one, row for row as an unsharded run writes them.
//!
//! Nothing is written before every shard has been read through and found whole: its header the
//! one its sweep writes, every row complete with the header's field count, its ids its own
//! shard's, ascending, and as many rows as its manifest says. A damaged shard fails naming its
//! file, the line and what is wrong. The merged files are then written into a staging directory
//! inside `--out` ([`MERGE_STAGING`]), renamed [`MERGE_READY`] once complete, and moved into
//! place at the end, so a merge that fails or is killed never leaves a merged file that passes
//! for complete, and the old merged files stay until the new ones are whole. Killed before the
//! rename, a rerun of the same command discards the staging directory and starts over; killed
//! after it, the rerun finishes moving the files (`super::staging`).

use super::rundir::{MERGE_READY, MERGE_STAGING};
use super::staging::{fault, finish_swap, same_merge, sync_dir};
use super::verify::Trust;
use super::Shard;
use crate::error::{PrsmError, Result};
use crate::output::csv::{instance_header, probe_header};
use crate::output::lock::is_lock_file;
use crate::output::manifest::Manifest;
use crate::output::seal::{Seal, Sealer};
use crate::output::tables;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fmt::Display;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

/// How to repair a damaged shard (`--resume` keeps its complete rows and runs the rest again).
const REPAIR: &str = "the shard is damaged: repair it with `prsm run <its spec> --out <its \
                      directory> --resume`, then merge again";

pub(super) fn io(path: &Path, e: std::io::Error) -> PrsmError {
    PrsmError::io(path, e)
}

pub(super) fn user(param: &str, rule: impl Into<String>, value: impl ToString) -> PrsmError {
    PrsmError::invalid(param, rule, value)
}

/// A shard's file is damaged at `line` (1-based; the header is line 1). A data-file error, not
/// a user error: the command line is right, a file prsm wrote is not (see
/// [`PrsmError::DataFile`]).
fn damaged(path: &Path, line: u64, what: impl Display) -> PrsmError {
    PrsmError::DataFile {
        path: path.display().to_string(),
        message: format!("line {line}: {what}; {REPAIR}"),
    }
}

/// The lines of a shard's CSV file, each checked to be complete UTF-8 text.
struct Lines {
    r: BufReader<File>,
    path: PathBuf,
    buf: Vec<u8>,
    /// Lines read so far.
    line: u64,
}

impl Lines {
    /// Opens `path` and reads its header line (without its line end; `None` for an empty file).
    fn open(path: &Path) -> Result<(Lines, Option<String>)> {
        let f = File::open(path).map_err(|e| io(path, e))?;
        let mut l = Lines {
            r: BufReader::new(f),
            path: path.to_path_buf(),
            buf: Vec::new(),
            line: 0,
        };
        let header = l.next_text()?;
        Ok((l, header.map(|h| h.trim_end().to_string())))
    }

    /// The next line, line end included; an error for a line cut short or not UTF-8.
    fn next_text(&mut self) -> Result<Option<String>> {
        self.buf.clear();
        let n = self
            .r
            .read_until(b'\n', &mut self.buf)
            .map_err(|e| io(&self.path, e))?;
        if n == 0 {
            return Ok(None);
        }
        self.line += 1;
        if self.buf.last() != Some(&b'\n') {
            return Err(damaged(
                &self.path,
                self.line,
                "the last row is cut short (no line end)",
            ));
        }
        match String::from_utf8(std::mem::take(&mut self.buf)) {
            Ok(s) => Ok(Some(s)),
            Err(_) => Err(damaged(&self.path, self.line, "not UTF-8 text")),
        }
    }

    /// The next line and its leading integer field (the instance id).
    fn next_line(&mut self) -> Result<Option<(u64, String)>> {
        let Some(text) = self.next_text()? else {
            return Ok(None);
        };
        let first = text.split(',').next().unwrap_or_default().trim_end();
        match first.parse() {
            Ok(id) => Ok(Some((id, text))),
            Err(_) => Err(damaged(
                &self.path,
                self.line,
                format!("the instance id `{first}` is not a whole number"),
            )),
        }
    }
}

/// How the ids of a shard's file follow each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum IdOrder {
    /// One row per instance (`instances.csv`).
    Ascending,
    /// Several rows per instance (`probes.csv`).
    NonDecreasing,
}

/// Reads the shard file `path` through (O(1) memory) and checks its header against `header`,
/// every row's field count, and that its ids are `shard`'s, below `total`, in `order`; returns
/// the number of rows.
fn check_shard_file(
    path: &Path,
    header: &str,
    shard: Shard,
    total: u64,
    order: IdOrder,
) -> Result<u64> {
    let (mut lines, found) = Lines::open(path)?;
    match found {
        None => return Err(damaged(path, 1, "the file is empty (no header)")),
        Some(h) if h != header => {
            return Err(damaged(
                path,
                1,
                format!("the header is not the one this sweep writes (`{header}`)"),
            ))
        }
        Some(_) => {}
    }
    let fields = header.split(',').count();
    let mut last: Option<u64> = None;
    let mut rows = 0;
    while let Some((id, text)) = lines.next_line()? {
        let line = lines.line;
        let n = text.split(',').count();
        if n != fields {
            return Err(damaged(
                path,
                line,
                format!("{n} fields where the header has {fields}"),
            ));
        }
        if !shard.contains(id) || id >= total {
            return Err(damaged(
                path,
                line,
                format!(
                    "instance {id} is not one of shard {}'s (ids ≡ {} mod {}, below {total})",
                    shard.label(),
                    shard.index,
                    shard.count
                ),
            ));
        }
        if let Some(prev) = last {
            let out_of_order = match order {
                IdOrder::Ascending => id <= prev,
                IdOrder::NonDecreasing => id < prev,
            };
            if out_of_order {
                return Err(damaged(
                    path,
                    line,
                    format!("instance {id} comes after instance {prev} (ids must ascend)"),
                ));
            }
        }
        last = Some(id);
        rows += 1;
    }
    Ok(rows)
}

/// Checks every shard's files before anything is written (see the module docs); returns
/// whether the shards have `probes.csv`.
fn check_shards(dirs: &[PathBuf], manifests: &[Manifest], trust: Trust) -> Result<bool> {
    let first = &manifests[0];
    let axes = first.axis_names();
    let axes: Vec<&str> = axes.iter().map(String::as_str).collect();
    let metrics: Vec<&str> = first.metrics.iter().map(String::as_str).collect();
    let header = instance_header(&axes, &metrics).join(",");
    for (d, m) in dirs.iter().zip(manifests) {
        let path = d.join("instances.csv");
        let shard = Shard::from(m.shard);
        let rows = check_shard_file(&path, &header, shard, m.instances, IdOrder::Ascending)?;
        if rows != m.completed {
            return Err(PrsmError::DataFile {
                path: path.display().to_string(),
                message: format!(
                    "holds {rows} rows where its manifest.json says {} instances are complete; \
                     {REPAIR}",
                    m.completed
                ),
            });
        }
        // Whole rows, but are they the ones the shard's run wrote?
        super::verify::instances(d, m, trust)?;
    }
    let with_probes: Vec<&PathBuf> = dirs
        .iter()
        .filter(|d| d.join("probes.csv").exists())
        .collect();
    let Some(example) = with_probes.first() else {
        return Ok(false);
    };
    let header = probe_header().join(",");
    for (d, m) in dirs.iter().zip(manifests) {
        let path = d.join("probes.csv");
        if !path.exists() {
            return Err(PrsmError::DataFile {
                path: path.display().to_string(),
                message: format!(
                    "is missing while {} has one: the shard is damaged; run it again with --force",
                    example.join("probes.csv").display()
                ),
            });
        }
        let shard = Shard::from(m.shard);
        check_shard_file(&path, &header, shard, m.instances, IdOrder::NonDecreasing)?;
    }
    Ok(true)
}

/// K-way merge of CSV files sorted by their first (integer) column; identical headers required.
fn merge_sorted(inputs: &[PathBuf], out: &Path) -> Result<(u64, Seal)> {
    let mut readers = Vec::new();
    let mut header: Option<String> = None;
    for p in inputs {
        let (l, h) = Lines::open(p)?;
        let h = h.unwrap_or_default() + "\n";
        match &header {
            None => header = Some(h),
            Some(h0) if *h0 != h => {
                return Err(user(
                    "merge",
                    format!(
                        "{} has another header than {}",
                        p.display(),
                        inputs[0].display()
                    ),
                    p.display(),
                ))
            }
            _ => {}
        }
        readers.push(l);
    }
    let f = File::create(out).map_err(|e| io(out, e))?;
    let mut w = BufWriter::new(f);
    let header = header.unwrap_or_default();
    w.write_all(header.as_bytes()).map_err(|e| io(out, e))?;
    let mut sealer = Sealer::default();
    sealer.feed(header.as_bytes(), 0);
    sealer.mark();
    let mut heap = BinaryHeap::new();
    let mut pending: Vec<Option<String>> = vec![None; readers.len()];
    for (i, r) in readers.iter_mut().enumerate() {
        if let Some((id, line)) = r.next_line()? {
            pending[i] = Some(line);
            heap.push(Reverse((id, i)));
        }
    }
    let mut rows = 0;
    while let Some(Reverse((_, i))) = heap.pop() {
        if let Some(line) = pending[i].take() {
            // One line end, as prsm writes: a row saved by a Windows editor keeps no `\r`.
            let line = line.trim_end_matches(['\n', '\r']);
            for part in [line.as_bytes(), b"\n"] {
                w.write_all(part).map_err(|e| io(out, e))?;
                sealer.feed(part, 0);
            }
            rows += 1;
            sealer.feed(&[], 1);
            if rows % MARK_ROWS == 0 {
                sealer.mark();
            }
        }
        if let Some((id, line)) = readers[i].next_line()? {
            pending[i] = Some(line);
            heap.push(Reverse((id, i)));
        }
    }
    w.flush().map_err(|e| io(out, e))?;
    w.get_ref().sync_data().map_err(|e| io(out, e))?;
    sealer.mark();
    Ok((rows, sealer.seal()))
}

/// Rows between the marks of a merged file's seal (thinned to [`crate::output::seal::MAX_MARKS`]
/// as it grows): a merge commits no batches of its own.
const MARK_ROWS: u64 = 256;

/// Merges the shard directories `dirs` into `out` and recomputes the statistics there.
/// Every shard 0..N of one sweep (same fingerprint) must be given once, complete.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool, trust: Trust) -> Result<Manifest> {
    if dirs.is_empty() {
        return Err(user(
            "merge",
            "needs at least one shard directory",
            "(none)",
        ));
    }
    let mut manifests = Vec::new();
    for d in dirs {
        let m = Manifest::read(d).map_err(|_| {
            user(
                "merge",
                format!(
                    "{} has no readable manifest.json: not a prsm run directory",
                    d.display()
                ),
                d.display(),
            )
        })?;
        manifests.push(m);
    }
    let first = &manifests[0];
    let n = first.shard.count;
    let mut seen = vec![None; n as usize];
    for (d, m) in dirs.iter().zip(&manifests) {
        if m.fingerprint != first.fingerprint {
            return Err(user(
                "merge",
                format!(
                    "{} holds another sweep than {} (fingerprint {} ≠ {})",
                    d.display(),
                    dirs[0].display(),
                    m.fingerprint,
                    first.fingerprint
                ),
                d.display(),
            ));
        }
        if m.shard.count != n {
            return Err(user(
                "merge",
                format!(
                    "{} is shard {} but {} is one of {n}",
                    d.display(),
                    super::Shard::from(m.shard).label(),
                    dirs[0].display()
                ),
                d.display(),
            ));
        }
        if m.state != "complete" {
            return Err(user(
                "merge",
                format!(
                    "{} is {} ({} of {} instances): finish it with --resume first",
                    d.display(),
                    m.state,
                    m.completed,
                    m.shard_instances
                ),
                d.display(),
            ));
        }
        if let Some(other) = seen[m.shard.index as usize].replace(d.clone()) {
            return Err(user(
                "merge",
                format!(
                    "shard {} is given twice: {} and {}",
                    super::Shard::from(m.shard).label(),
                    other.display(),
                    d.display()
                ),
                d.display(),
            ));
        }
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        let given: Vec<String> = seen
            .iter()
            .enumerate()
            .filter_map(|(i, s)| {
                s.as_ref()
                    .map(|d| format!("{} (shard {i}/{n})", d.display()))
            })
            .collect();
        let (which, it) = if missing.len() == 1 {
            (format!("the directory of shard {}", missing[0]), "it")
        } else {
            (
                format!("the directories of shards {}", missing.join(", ")),
                "them",
            )
        };
        return Err(user(
            "merge",
            format!(
                "{which} is missing: the sweep has {n} shards and only {} given ({}); \
                 add {it} (written by `prsm run --shard {}`)",
                given.len(),
                given.join(", "),
                missing.join("`, `--shard ")
            ),
            missing.join(","),
        ));
    }
    let canon = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    if dirs.iter().any(|d| canon(d) == canon(out)) {
        return Err(user(
            "--out",
            "must not be one of the shard directories",
            out.display(),
        ));
    }
    if out.exists() && !out.is_dir() {
        return Err(user(
            "--out",
            "exists and is not a directory",
            out.display(),
        ));
    }
    let staging = out.join(MERGE_STAGING);
    let ready = out.join(MERGE_READY);
    if ready.is_dir() {
        if same_merge(&ready, out, dirs, &manifests[0]) {
            // The command that built it passed every check (--force included): finish its move.
            return finish_swap(out, &ready);
        }
        // Another merge's files: never moved, never to be.
        std::fs::remove_dir_all(&ready).map_err(|e| io(&ready, e))?;
    }
    // A killed merge's staging directory is no file of the user's: it does not need --force.
    let occupied = out.is_dir()
        && std::fs::read_dir(out).map_err(|e| io(out, e))?.any(|e| {
            e.map_or(true, |e| {
                e.file_name() != MERGE_STAGING && !is_lock_file(&e.file_name())
            })
        });
    if occupied && !force {
        return Err(user(
            "--out",
            "is not empty: add --force to replace its run files",
            out.display(),
        ));
    }
    let with_probes = check_shards(dirs, &manifests, trust)?;
    let created = first_missing_ancestor(out);
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    if staging.exists() {
        // Left by a merge that was killed: nothing in it was ever moved into place.
        std::fs::remove_dir_all(&staging).map_err(|e| io(&staging, e))?;
    }
    std::fs::create_dir(&staging).map_err(|e| io(&staging, e))?;
    let merged = write_merged(dirs, &manifests, with_probes, &staging);
    if let Err(e) = merged {
        // Best effort: the error at hand is the one to report.
        let _ = std::fs::remove_dir_all(&staging);
        if let Some(top) = created {
            let _ = std::fs::remove_dir_all(top);
        }
        return Err(e);
    }
    fault("merge-built");
    std::fs::rename(&staging, &ready).map_err(|e| io(&ready, e))?;
    sync_dir(out)?;
    finish_swap(out, &ready)
}

/// The outermost directory of `path` that does not exist yet (what `create_dir_all` creates,
/// and a failed merge removes again); `None` when `path` exists.
fn first_missing_ancestor(path: &Path) -> Option<PathBuf> {
    path.ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .last()
        .map(Path::to_path_buf)
}

/// Writes the merged run of the checked shards `dirs` into the empty directory `out`.
fn write_merged(
    dirs: &[PathBuf],
    manifests: &[Manifest],
    with_probes: bool,
    out: &Path,
) -> Result<Manifest> {
    let first = &manifests[0];
    let inst: Vec<PathBuf> = dirs.iter().map(|d| d.join("instances.csv")).collect();
    let (rows, seal) = merge_sorted(&inst, &out.join("instances.csv"))?;
    let mut m = first.clone();
    m.outputs = vec!["instances.csv".into(), "manifest.json".into()];
    if with_probes {
        let probes: Vec<PathBuf> = dirs.iter().map(|d| d.join("probes.csv")).collect();
        merge_sorted(&probes, &out.join("probes.csv"))?;
        m.outputs.push("probes.csv".into());
    }
    m.seal = Some(seal);
    m.shard = Default::default();
    m.shard_instances = m.instances;
    m.completed = rows;
    m.state = if rows == m.instances {
        "complete".into()
    } else {
        "incomplete".into()
    };
    m.status_counts.clear();
    m.reruns = 0;
    m.timings = Default::default();
    m.peak_rss_kib = None;
    m.peak_rss_simulation_kib = None;
    let mut backends: Vec<String> = Vec::new();
    for s in manifests {
        for (k, v) in &s.status_counts {
            *m.status_counts.entry(k.clone()).or_default() += v;
        }
        m.reruns += s.reruns;
        m.timings.wall_s += s.timings.wall_s + s.timings.earlier_wall_s;
        m.timings.simulate_s += s.timings.simulate_s;
        m.timings.instance_steps += s.timings.instance_steps;
        m.peak_rss_kib = m.peak_rss_kib.max(s.peak_rss_kib);
        m.peak_rss_simulation_kib = m.peak_rss_simulation_kib.max(s.peak_rss_simulation_kib);
        if !backends.contains(&s.backend) {
            backends.push(s.backend.clone());
        }
    }
    m.backend = backends.join("+");
    m.timings.instance_steps_per_s =
        m.timings.instance_steps as f64 / m.timings.simulate_s.max(1e-9);
    m.merged_from = dirs.iter().map(|d| d.display().to_string()).collect();
    m.validation = None;
    let t = std::time::Instant::now();
    let tables = tables::compute(
        &out.join("instances.csv"),
        &m.axis_names(),
        &m.grid_axes(),
        &m.metrics,
    )?;
    m.outputs.extend(tables.write_all(out)?);
    m.numerical = first
        .numerical
        .as_ref()
        .map(|n| super::record::numerical_record(&n.error_check, &tables));
    m.timings.statistics_s = t.elapsed().as_secs_f64();
    m.outputs.sort();
    m.write(out)?;
    Ok(m)
}
