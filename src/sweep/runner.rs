//! Running a sweep: batches streamed through a backend into the run directory.
//!
//! Instances are built from their ids a window at a time (never the whole sweep) and run
//! through the stream of src/sweep/schedule/, which also runs each cell's error check and the
//! refinement of flagged instances (docs/model.md §11) in the same batches. After every batch
//! the instances that complete the prefix of ids are appended to `instances.csv` (and
//! `probes.csv`), which is flushed and synced (the header as soon as the file is created, the
//! probes of a batch before its rows), so that `instances.csv` is in id order, the same bytes
//! whatever the timing. Instances that finished beyond the prefix (a cell's check or a
//! refinement still running before them) are committed the same way to `pending.csv` (and
//! `pending_probes.csv`), and moved into `instances.csv` when the prefix reaches them: a run
//! killed at any point loses at most the work in flight, and `--resume` continues after the
//! last complete row of `instances.csv` without running again what `pending.csv` holds. Both
//! side files are removed when the run completes.
//!
//! Batches are cut by [`BatchClock`]: a fixed count (the CPU engines, `--batch-size`), or on a
//! device engine about 1–2 s of work each (and at least what fills its lanes), from every
//! run's predicted step count and the throughput of the batches so far. The stop flag (Ctrl-C,
//! SIGTERM) is looked at between batches and, by the engine, within one; a batch cut short is
//! dropped whole, so a stopped run always ends on a boundary with everything finished before
//! it on disk.

use super::budget::BatchClock;
use super::expand::Plan;
use super::prepare::Prepared;
use super::schedule::Finished;
use super::schedule::{Ids, SpareCount, Stream};
use crate::batch::Engine;
use crate::error::{PrsmError, Result};
use crate::metric::names as metric_names;
use crate::output::csv::read_pending;
use crate::output::csv::{
    instance_header, instance_row, probe_header, scan_and_truncate, truncate_probes, write_probes,
    Appender, StepRecord,
};
use crate::output::manifest::{peak_rss_kib, Manifest};
use crate::output::tables;
use crate::progress::ProgressSink;
use std::collections::{BTreeMap, BTreeSet};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How a run ended.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The final manifest (also in the directory).
    pub manifest: Manifest,
    /// True when it stopped early (Ctrl-C or the batch limit); `--resume` continues it.
    pub interrupted: bool,
    /// The validation, when asked for.
    pub validation: Option<super::validate::ValidationReport>,
}

/// The `halvings`, `checked` and error columns of a finished instance.
/// The `instances.csv` row of a finished instance (the same in `pending.csv`).
fn row_of(plan: &Plan, f: &Finished, metrics: &[&str]) -> Vec<String> {
    let draw = plan.locate(f.id).draw;
    instance_row(
        f.id,
        draw,
        &plan.values(f.id),
        &f.outcome,
        step_record(f),
        metrics,
        plan.base.poincare as usize,
    )
}

fn step_record(f: &Finished) -> StepRecord<'_> {
    StepRecord {
        halvings: f.halvings,
        error: f.error.as_ref(),
    }
}

/// The side file of rows finished ahead of the prefix (module docs).
pub const PENDING: &str = "pending.csv";
/// The probe rows of the instances in [`PENDING`].
pub const PENDING_PROBES: &str = "pending_probes.csv";

/// An append-only file opened on its first row.
struct Lazy<'a> {
    path: std::path::PathBuf,
    header: &'a [String],
    w: Option<Appender>,
}

impl<'a> Lazy<'a> {
    fn new(path: std::path::PathBuf, header: &'a [String]) -> Self {
        Lazy {
            path,
            header,
            w: None,
        }
    }
    fn get(&mut self) -> Result<&mut Appender> {
        if self.w.is_none() {
            self.w = Some(Appender::open(&self.path, self.header)?);
        }
        Ok(self.w.as_mut().expect("opened above"))
    }
    fn commit(&mut self) -> Result<()> {
        self.w.as_mut().map_or(Ok(()), Appender::commit)
    }
}

/// What an earlier process committed to the side files beyond `last_id`: each held id's row
/// and probe rows.
struct Held {
    rows: BTreeMap<u64, String>,
    probes: BTreeMap<u64, Vec<String>>,
}

fn read_held(
    out: &Path,
    header: &[String],
    shard: super::Shard,
    last_id: Option<u64>,
    want_probes: bool,
) -> Result<Held> {
    let beyond = |id: u64| shard.contains(id) && last_id.is_none_or(|l| id > l);
    let rows: BTreeMap<u64, String> = read_pending(&out.join(PENDING), header, beyond)?
        .into_iter()
        .collect();
    let mut probes: BTreeMap<u64, Vec<String>> = BTreeMap::new();
    if want_probes {
        for (id, line) in read_pending(&out.join(PENDING_PROBES), &probe_header(), |id| {
            rows.contains_key(&id)
        })? {
            probes.entry(id).or_default().push(line);
        }
    }
    Ok(Held { rows, probes })
}

/// Adds a row's status and its `checked` flag to the manifest's counts.
fn count_row(manifest: &mut Manifest, header: &[String], line: &str) {
    let fields: Vec<&str> = line.split(',').collect();
    let col = |name: &str| header.iter().position(|h| h == name);
    if let Some(st) = col("status").and_then(|c| fields.get(c)) {
        *manifest.status_counts.entry(st.to_string()).or_default() += 1;
    }
    if col("checked").and_then(|c| fields.get(c)) == Some(&"1") {
        manifest.reruns += 1;
    }
}

fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Executes a prepared run: creates the directory, appends batch after batch, and writes the
/// statistics and the manifest. `stop` is polled between batches (set it from a Ctrl-C handler).
pub fn execute(
    p: Prepared,
    engine: &dyn Engine,
    stop: &AtomicBool,
    progress: &dyn ProgressSink,
) -> Result<RunReport> {
    let started = Instant::now();
    let Prepared {
        plan,
        check,
        opts,
        batch_size: _,
        batching,
        previous,
        mut manifest,
        ..
    } = p;
    let _ = check;
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|e| PrsmError::io(out, e))?;
    if opts.force {
        super::rundir::remove_run_files(out)?;
    }
    let metrics = metric_names(plan.base.scenario);
    let axis_names = plan.axis_names();
    let header = instance_header(&axis_names, metrics);
    let inst_path = out.join("instances.csv");
    let probe_path = out.join("probes.csv");
    let want_probes = !plan.base.probes.is_empty();
    let shard = opts.shard;
    let n_shard = shard.len(plan.total);

    let mut done: u64 = 0;
    let earlier_seal = previous.as_ref().and_then(|p| p.seal.as_ref());
    if opts.resume && inst_path.exists() {
        // The rows an earlier process committed must be the ones it sealed; rows after its last
        // mark are a batch a kill caught before the manifest recorded it, kept as they are.
        // From a mark that fails on, nothing is trusted: cut there and run again.
        if let Some(s) = earlier_seal {
            let c = crate::output::seal::check(&inst_path, s)?;
            if let Some(b) = &c.breach {
                let (rows, bytes) = c.good;
                let what = super::verify::breach_text(b);
                progress.notice(&format!(
                    "{}: {what}\n  --resume keeps the first {rows} rows, which are as the run wrote \
                     them, and runs the rest again",
                    inst_path.display()
                ));
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .custom_flags(libc::O_NOFOLLOW)
                    .open(&inst_path)
                    .map_err(|e| PrsmError::io(&inst_path, e))?;
                f.set_len(bytes).map_err(|e| PrsmError::io(&inst_path, e))?;
                f.sync_all().map_err(|e| PrsmError::io(&inst_path, e))?;
            }
        }
        let scan = scan_and_truncate(&inst_path, &header)?;
        if let Some(last) = scan.last_id {
            if scan.rows == 0 || shard.id(scan.rows - 1) != last {
                return Err(PrsmError::invalid(
                    "--resume",
                    format!(
                        "{} does not hold this shard's first {} instances; use --force",
                        inst_path.display(),
                        scan.rows
                    ),
                    last,
                ));
            }
        }
        truncate_probes(&probe_path, scan.last_id)?;
        done = scan.rows;
        manifest.status_counts = scan.status_counts;
        manifest.reruns = scan.reruns;
    }
    let mut held = if opts.resume {
        let last = done.checked_sub(1).map(|p| shard.id(p));
        read_held(out, &header, shard, last, want_probes)?
    } else {
        Held {
            rows: BTreeMap::new(),
            probes: BTreeMap::new(),
        }
    };
    // The ids in the side files beyond the prefix: what an interrupt keeps there.
    let mut pending_ids: BTreeSet<u64> = held.rows.keys().copied().collect();
    let held_pos: BTreeSet<u64> = pending_ids
        .iter()
        .map(|&id| (id - shard.id(0)) / shard.count)
        .collect();
    if let Some(prev) = &previous {
        manifest.timings.earlier_wall_s = prev.timings.earlier_wall_s + prev.timings.wall_s;
    }
    manifest.timings.started_unix = now_unix();
    manifest.completed = done;
    manifest.state = "running".into();
    manifest.outputs = vec!["instances.csv".into(), "manifest.json".into()];
    if want_probes {
        manifest.outputs.push("probes.csv".into());
    }
    manifest.write(out)?;

    let mut rows = Appender::open_sealed(&inst_path, &header, done, earlier_seal)?;
    manifest.seal = rows.seal();
    manifest.write(out)?;
    let mut probes = if want_probes {
        Some(Appender::open(&probe_path, &probe_header())?)
    } else {
        None
    };
    let mut pending = Lazy::new(out.join(PENDING), &header);
    let probe_header = probe_header();
    let mut pending_probes = Lazy::new(out.join(PENDING_PROBES), &probe_header);
    progress.start(n_shard, done + held_pos.len() as u64);
    progress.committed(done + pending_ids.len() as u64);
    progress.message("rate after the first batch");
    let sim_start = Instant::now();
    let mut steps_run: u64 = 0;
    let (mut engine_steps, mut runs) = (0u64, 0u64);
    let mut spares = SpareCount::default();
    let mut batches: u64 = 0;
    let mut interrupted = false;
    let mut clock = BatchClock::new(batching);
    let mut stream =
        Stream::new(&plan, engine, Ids::Shard(shard), done, n_shard).holding(held_pos.clone());
    // The instances --validate compares, kept as they are written.
    let sample: Vec<u64> = opts.validate.map_or(vec![], |n| {
        super::validate::spread_ids(shard, plan.total, n)
    });
    let mut sampled: Vec<Finished> = Vec::new();
    let mut sampled_s = 0.0;
    while done < n_shard {
        if stop.load(Ordering::SeqCst) || opts.max_batches.is_some_and(|m| batches >= m) {
            interrupted = true;
            break;
        }
        let t0 = Instant::now();
        let inc = |n: u64| progress.advance(n);
        let Some(round) = stream.round(&clock, &inc, stop)? else {
            // Cut short by the stop flag: nothing of it is written.
            interrupted = true;
            break;
        };
        clock.observe(round.predicted_steps, t0.elapsed().as_secs_f64());
        engine_steps += round.steps;
        runs += round.runs as u64;
        spares += round.spares;
        let fin = round.finished;
        let end = done + round.handed;
        // Ahead of the prefix: into the side files, probes first as below.
        if !round.ahead.is_empty() {
            if want_probes {
                let w = pending_probes.get()?;
                for f in &round.ahead {
                    write_probes(w, f.id, &f.outcome.probes)?;
                }
                pending_probes.commit()?;
            }
            let w = pending.get()?;
            for f in &round.ahead {
                w.row(row_of(&plan, f, metrics))?;
                pending_ids.insert(f.id);
            }
            pending.commit()?;
        }
        // The prefix in id order: the instances run, and those held from an earlier process.
        let mut ran = fin.iter();
        let order: Vec<Result<&Finished, u64>> = (done..end)
            .map(|pos| {
                if held_pos.contains(&pos) {
                    Err(shard.id(pos))
                } else {
                    Ok(ran.next().expect("the stream hands out every position run"))
                }
            })
            .collect();
        // The batch's probes are on disk before any of its rows: a row that survives a kill
        // always has all its probe rows.
        if let Some(w) = probes.as_mut() {
            for item in &order {
                match item {
                    Ok(f) => write_probes(w, f.id, &f.outcome.probes)?,
                    Err(id) => {
                        for line in held.probes.remove(id).unwrap_or_default() {
                            w.line(&line)?;
                        }
                    }
                }
            }
            w.commit()?;
        }
        let batch_s = t0.elapsed().as_secs_f64();
        for item in &order {
            let f = match item {
                Ok(f) => *f,
                Err(id) => {
                    let line = held.rows.remove(id).expect("a held position has its row");
                    rows.line(&line)?;
                    count_row(&mut manifest, &header, &line);
                    pending_ids.remove(id);
                    continue;
                }
            };
            pending_ids.remove(&f.id);
            if sample.binary_search(&f.id).is_ok() {
                sampled.push(f.clone());
                sampled_s += batch_s / fin.len() as f64;
            }
            rows.row(row_of(&plan, f, metrics))?;
            steps_run += f.outcome.metrics.steps;
            *manifest
                .status_counts
                .entry(f.outcome.metrics.status.name().to_string())
                .or_default() += 1;
            manifest.reruns += u64::from(f.error.is_some());
        }
        rows.commit()?;
        done = end;
        // On disk and synced: a resume keeps these rows even if the manifest below is not
        // written (they lie after its last mark), so they count as kept from now on.
        progress.committed(done + pending_ids.len() as u64);
        // The manifest follows every batch, so that what a kill leaves is sealed and counted.
        manifest.completed = done;
        manifest.pending = pending_ids.len() as u64;
        manifest.seal = rows.seal();
        manifest.write(out)?;
        batches += 1;
        let rate = steps_run as f64 / sim_start.elapsed().as_secs_f64().max(1e-9);
        progress.message(&format!("{rate:.3e} instance-steps/s"));
    }
    manifest.seal = rows.seal();
    drop(rows);
    drop(probes);
    drop(pending);
    drop(pending_probes);
    manifest.pending = pending_ids.len() as u64;
    let simulate_s = sim_start.elapsed().as_secs_f64();
    manifest.peak_rss_simulation_kib = peak_rss_kib();
    manifest.completed = done;
    manifest.timings.simulate_s = simulate_s;
    manifest.timings.instance_steps = steps_run;
    manifest.timings.instance_steps_per_s = steps_run as f64 / simulate_s.max(1e-9);
    manifest.timings.engine_steps = engine_steps;
    manifest.timings.engine_steps_per_s = engine_steps as f64 / simulate_s.max(1e-9);
    manifest.timings.batches = batches;
    manifest.timings.runs = runs;
    manifest.timings.speculative_reruns = stream.speculative_reruns;
    manifest.timings.spare_runs = spares.started as u64;
    manifest.timings.spare_runs_used = spares.used as u64;

    let mut validation = None;
    if interrupted {
        manifest.state = "interrupted".into();
        for name in [PENDING, PENDING_PROBES] {
            if out.join(name).exists() {
                manifest.outputs.push(name.into());
            }
        }
    } else {
        // Every row is in instances.csv now: the side files hold nothing more.
        for name in [PENDING, PENDING_PROBES] {
            let path = out.join(name);
            match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(PrsmError::io(&path, e))
                }
                _ => {}
            }
        }
        progress.finish();
        let t0 = Instant::now();
        let tables = tables::compute(
            &inst_path,
            &manifest.axis_names(),
            &manifest.grid_axes(),
            &metrics.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )?;
        manifest.outputs.extend(tables.write_all(out)?);
        manifest.numerical = Some(super::record::numerical_record(
            plan.base.error_check.name(),
            &tables,
        ));
        drop(tables);
        manifest.timings.statistics_s = t0.elapsed().as_secs_f64();
        if opts.validate.is_some() {
            // A resumed run wrote some sampled rows in an earlier process: run those again.
            let have: Vec<u64> = sampled.iter().map(|f| f.id).collect();
            let missing: Vec<u64> = sample
                .iter()
                .copied()
                .filter(|i| !have.contains(i))
                .collect();
            let t = Instant::now();
            sampled.extend(super::batch::run_ids(&plan, engine, &missing, &|_| {})?);
            sampled.sort_by_key(|f| f.id);
            sampled_s += t.elapsed().as_secs_f64();
            let v = super::validate::compare(&plan, engine, sampled, opts.tolerance, sampled_s)?;
            manifest.validation = Some(serde_json::to_value(&v).map_err(|e| PrsmError::Json {
                path: out.join("manifest.json").display().to_string(),
                source: e,
            })?);
            validation = Some(v);
        }
        manifest.state = "complete".into();
    }
    manifest.outputs.sort();
    manifest.outputs.dedup();
    manifest.timings.wall_s = started.elapsed().as_secs_f64();
    manifest.peak_rss_kib = peak_rss_kib();
    manifest.write(out)?;
    Ok(RunReport {
        manifest,
        interrupted,
        validation,
    })
}
