//! `prsm merge`: joins shard directories into one, row for row as an unsharded run writes them.

use super::runner::OUTPUT_FILES;
use crate::error::{PrsmError, Result};
use crate::output::manifest::Manifest;
use crate::output::tables;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

fn io(path: &Path, e: std::io::Error) -> PrsmError {
    PrsmError::io(path, e)
}

fn user(param: &str, rule: impl Into<String>, value: impl ToString) -> PrsmError {
    PrsmError::invalid(param, rule, value)
}

struct Lines {
    r: BufReader<File>,
    path: PathBuf,
    buf: String,
}

impl Lines {
    fn open(path: &Path) -> Result<(Lines, String)> {
        let f = File::open(path).map_err(|e| io(path, e))?;
        let mut l = Lines {
            r: BufReader::new(f),
            path: path.to_path_buf(),
            buf: String::new(),
        };
        let header = l.next_line()?.map(|(_, s)| s).unwrap_or_default();
        Ok((l, header))
    }

    /// The next complete line and its leading integer field (0 for the header).
    fn next_line(&mut self) -> Result<Option<(u64, String)>> {
        self.buf.clear();
        let n = self
            .r
            .read_line(&mut self.buf)
            .map_err(|e| io(&self.path, e))?;
        if n == 0 {
            return Ok(None);
        }
        if !self.buf.ends_with('\n') {
            return Err(user(
                "merge",
                format!(
                    "{} ends in a cut row: resume that shard first (prsm run … --resume)",
                    self.path.display()
                ),
                self.path.display(),
            ));
        }
        let id = self
            .buf
            .split(',')
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        Ok(Some((id, std::mem::take(&mut self.buf))))
    }
}

/// K-way merge of CSV files sorted by their first (integer) column; identical headers required.
fn merge_sorted(inputs: &[PathBuf], out: &Path) -> Result<u64> {
    let mut readers = Vec::new();
    let mut header: Option<String> = None;
    for p in inputs {
        let (l, h) = Lines::open(p)?;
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
    w.write_all(header.unwrap_or_default().as_bytes())
        .map_err(|e| io(out, e))?;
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
            w.write_all(line.as_bytes()).map_err(|e| io(out, e))?;
            rows += 1;
        }
        if let Some((id, line)) = readers[i].next_line()? {
            pending[i] = Some(line);
            heap.push(Reverse((id, i)));
        }
    }
    w.flush().map_err(|e| io(out, e))?;
    w.get_ref().sync_data().map_err(|e| io(out, e))?;
    Ok(rows)
}

/// Merges the shard directories `dirs` into `out` and recomputes the statistics there.
/// Every shard 0..N of one sweep (same fingerprint) must be given once, complete.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<Manifest> {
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
        return Err(user(
            "merge",
            format!("shards {} are missing", missing.join(", ")),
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
    if out.is_dir()
        && std::fs::read_dir(out)
            .map_err(|e| io(out, e))?
            .next()
            .is_some()
        && !force
    {
        return Err(user(
            "--out",
            "is not empty: add --force to replace its run files",
            out.display(),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    for f in OUTPUT_FILES {
        let p = out.join(f);
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| io(&p, e))?;
        }
    }
    let inst: Vec<PathBuf> = dirs.iter().map(|d| d.join("instances.csv")).collect();
    let rows = merge_sorted(&inst, &out.join("instances.csv"))?;
    let mut m = first.clone();
    m.outputs = vec!["instances.csv".into(), "manifest.json".into()];
    let probes: Vec<PathBuf> = dirs
        .iter()
        .map(|d| d.join("probes.csv"))
        .filter(|p| p.exists())
        .collect();
    if !probes.is_empty() {
        merge_sorted(&probes, &out.join("probes.csv"))?;
        m.outputs.push("probes.csv".into());
    }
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
    for s in &manifests {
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
    m.timings.statistics_s = t.elapsed().as_secs_f64();
    m.outputs.sort();
    m.write(out)?;
    Ok(m)
}
