//! Running a sweep: batches streamed through a backend into the run directory.
//!
//! Instances are built from their ids one batch at a time (never the whole sweep), run, re-run
//! at dt/2 when the step check flags them (docs/model.md §11), and appended to `instances.csv` (and
//! `probes.csv`), which is flushed and synced after every batch: a run killed at any point loses
//! at most the batch in flight, and `--resume` continues after the last complete row. The stop
//! flag (Ctrl-C) is looked at between batches only, so a stopped run always ends on a boundary.

use super::expand::{Plan, PlanCheck};
use super::shard::Shard;
use crate::batch::Engine;
use crate::error::{PrsmError, Result};
use crate::observe::Status;
use crate::output::csv::{
    instance_header, instance_row, metric_names, probe_header, scan_and_truncate, truncate_probes,
    write_probes, Appender,
};
use crate::output::manifest::{available_memory, peak_rss_kib, Manifest, StepRecord};
use crate::output::tables;
use crate::progress::ProgressSink;
use crate::scenario::StepChoice;
use crate::simulate::{Instance, Outcome};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Every file a run directory may hold (`--force` removes these, and only these).
pub const OUTPUT_FILES: &[&str] = &[
    "instances.csv",
    "summary.csv",
    "turning_points.csv",
    "error_ratio.csv",
    "probes.csv",
    "manifest.json",
];

/// Most instances per batch on the CPU backends (a batch is the unit of flushing and stopping).
pub const CPU_MAX_BATCH: usize = 4096;
/// Most instances per batch on the GPU.
pub const GPU_MAX_BATCH: usize = 65_536;
/// Instance-steps per batch and worker thread the CPU batch size aims at (about a second of work).
const CPU_STEPS_PER_THREAD: u64 = 1_000_000;
/// Instance-steps per GPU batch.
const GPU_STEPS_PER_BATCH: u64 = 1_000_000_000;
/// Memory one batch may hold (instances and outcomes with their probe series), bytes.
const BATCH_MEMORY: u64 = 512 << 20;
/// Memory of the program itself, counted in the estimate, bytes.
const BASE_MEMORY: u64 = 64 << 20;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Shard of the sweep to run.
    pub shard: Shard,
    /// Instances per batch; `None` picks one from the work per instance.
    pub batch_size: Option<usize>,
    /// Continue a run in `out`.
    pub resume: bool,
    /// Replace the run files in `out`.
    pub force: bool,
    /// Stop (as if interrupted) after this many batches: a test knob.
    pub max_batches: Option<u64>,
    /// Validate this many instances against the reference after the run.
    pub validate: Option<u64>,
    /// Tolerance of that validation (relative difference).
    pub tolerance: f64,
}

impl RunOptions {
    /// Options for `out` with everything else at its default.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        RunOptions {
            out: out.into(),
            shard: Shard::default(),
            batch_size: None,
            resume: false,
            force: false,
            max_batches: None,
            validate: None,
            tolerance: super::validate::DEFAULT_TOLERANCE,
        }
    }
}

/// A checked run, ready to execute: nothing has been written yet.
#[derive(Debug)]
pub struct Prepared {
    /// The sweep.
    pub plan: Plan,
    /// What the pass over every point found.
    pub check: PlanCheck,
    /// The options.
    pub opts: RunOptions,
    /// Instances per batch.
    pub batch_size: usize,
    /// Estimated peak memory, bytes.
    pub memory_estimate: u64,
    /// The manifest of the run being resumed.
    previous: Option<Manifest>,
    /// The new manifest, before the run.
    manifest: Manifest,
}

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

/// One finished instance.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Instance id.
    pub id: u64,
    /// Its outcome (after the dt/2 re-run, if there was one).
    pub outcome: Outcome,
    /// Whether the step check re-ran it at dt/2.
    pub rerun: bool,
    /// The step choice of the reported outcome.
    pub step: StepChoice,
}

/// Bytes one instance and its outcome hold while a batch is in flight.
fn instance_bytes(plan: &Plan) -> u64 {
    let m = &plan.base.model;
    let (rollers, threads) = (u64::from(m.rollers), u64::from(m.threads));
    let mut max_rt = rollers * threads;
    for a in &plan.axes {
        if let super::AxisValues::Grid(v) = &a.values {
            if matches!(a.key.name, "rollers" | "threads") {
                let top = v.iter().copied().fold(0.0, f64::max) as u64;
                max_rt = max_rt.max(
                    top * if a.key.name == "rollers" {
                        threads
                    } else {
                        rollers
                    }
                    .max(1),
                );
            }
        }
    }
    let samples = u64::from(plan.base.probe_samples);
    let channels = plan.base.probes.len() as u64;
    let speed = matches!(plan.base.scenario, crate::spec::ScenarioKind::Speed) as u64;
    4096 + 2 * 8 * max_rt + samples * 8 * (channels + 1 + 2 * speed)
}

/// Estimated peak memory of a run of `plan` with batches of `batch`, bytes: the program, one
/// batch in flight, and the statistics (8 bytes per instance and metric, doubled for growth,
/// plus one key per cell and, for the error ratio, one per error-free instance).
pub fn memory_estimate(plan: &Plan, batch: usize) -> u64 {
    let metrics = metric_names(plan.base.scenario).len() as u64;
    let key = 64 + 32 * plan.axes.len() as u64;
    let stats = plan.total.saturating_mul(metrics * 16);
    let cells = plan.cells.saturating_mul(key + metrics * 200);
    let ratio = if plan
        .axes
        .iter()
        .any(|a| a.key.name == tables::ERROR_AXIS && a.is_grid())
    {
        let n = plan
            .axes
            .iter()
            .find(|a| a.key.name == tables::ERROR_AXIS)
            .map_or(1, |a| a.len());
        (plan.total / n.max(1)).saturating_mul(key + 16)
    } else {
        0
    };
    BASE_MEMORY
        .saturating_add((batch as u64).saturating_mul(2 * instance_bytes(plan)))
        .saturating_add(stats)
        .saturating_add(cells)
        .saturating_add(ratio)
}

fn gib(b: u64) -> String {
    format!("{:.2} GiB", b as f64 / (1u64 << 30) as f64)
}

/// The default batch size for `engine` and this plan's work per instance.
pub fn default_batch_size(plan: &Plan, check: &PlanCheck, engine: &dyn Engine) -> usize {
    let threads = rayon::current_num_threads().max(1) as u64;
    let mean_steps = (check.instance_steps / plan.total.max(1)).max(1);
    let (target, cap) = if engine.name() == "gpu" {
        (GPU_STEPS_PER_BATCH, GPU_MAX_BATCH)
    } else {
        (CPU_STEPS_PER_THREAD * threads, CPU_MAX_BATCH)
    };
    let by_work = (target / mean_steps).clamp((4 * threads).min(cap as u64), cap as u64);
    let by_memory = (BATCH_MEMORY / instance_bytes(plan)).max(1);
    by_work.min(by_memory) as usize
}

fn user(param: &str, rule: impl Into<String>, value: impl ToString) -> PrsmError {
    PrsmError::invalid(param, rule, value)
}

/// Checks that `dir` can be created or written, without leaving anything behind.
fn check_writable(dir: &Path) -> Result<()> {
    let mut probe_dir = dir.to_path_buf();
    while !probe_dir.exists() {
        match probe_dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => probe_dir = p.to_path_buf(),
            _ => {
                probe_dir = PathBuf::from(".");
                break;
            }
        }
    }
    if !probe_dir.is_dir() {
        return Err(user(
            "--out",
            format!(
                "cannot be created: {} is not a directory",
                probe_dir.display()
            ),
            dir.display(),
        ));
    }
    let probe = probe_dir.join(format!(".prsm-write-test-{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(user(
            "--out",
            format!("is not writable ({}: {e})", probe_dir.display()),
            dir.display(),
        )),
    }
}

/// Checks everything a run needs before writing anything: every point's values, the memory
/// estimate, the output directory (empty, or `--resume` of the same sweep, or `--force`).
pub fn prepare(plan: Plan, opts: RunOptions, engine: &dyn Engine) -> Result<Prepared> {
    if opts.resume && opts.force {
        return Err(user(
            "--resume",
            "and --force exclude each other",
            "--resume --force",
        ));
    }
    // The estimate first: a sweep too large must fail before the pass over its points.
    let guess = memory_estimate(
        &plan,
        opts.batch_size
            .unwrap_or(CPU_MAX_BATCH)
            .min(plan.total.max(1) as usize),
    );
    if let Some(avail) = available_memory() {
        if guess > avail {
            return Err(user(
                "sweep",
                format!(
                    "is too large for memory: {} instances need an estimated {} (statistics keep 16 bytes per \
                     instance and metric), {} are available; reduce samples, draws or axis points, or split it \
                     with --shard",
                    plan.total,
                    gib(guess),
                    gib(avail)
                ),
                plan.total,
            ));
        }
    }
    let check = plan.check()?;
    if opts.batch_size == Some(0) {
        return Err(user("--batch-size", "must be >= 1", 0));
    }
    let batch_size = opts
        .batch_size
        .unwrap_or_else(|| default_batch_size(&plan, &check, engine));
    let memory_estimate = memory_estimate(&plan, batch_size);
    let out = &opts.out;
    let mut previous = None;
    if out.exists() && !out.is_dir() {
        return Err(user(
            "--out",
            "exists and is not a directory",
            out.display(),
        ));
    }
    let non_empty = out.is_dir()
        && std::fs::read_dir(out)
            .map_err(|e| io(out, e))?
            .next()
            .is_some();
    let mut manifest = Manifest::for_plan(&plan, metric_names(plan.base.scenario))?;
    if non_empty {
        if opts.resume {
            let prev = Manifest::read(out).map_err(|_| {
                user(
                    "--resume",
                    "found no readable manifest.json: this is not a prsm run directory",
                    out.display(),
                )
            })?;
            if prev.fingerprint != manifest.fingerprint {
                return Err(user(
                    "--resume",
                    format!(
                        "{} holds another sweep (fingerprint {} ≠ {}); use another --out, or --force to replace it",
                        out.display(),
                        prev.fingerprint,
                        manifest.fingerprint
                    ),
                    out.display(),
                ));
            }
            if prev.shard != opts.shard {
                return Err(user(
                    "--shard",
                    format!(
                        "must be {} to resume {} (it was run with that shard)",
                        prev.shard.label(),
                        out.display()
                    ),
                    opts.shard.label(),
                ));
            }
            if prev.backend != engine.name() {
                return Err(user(
                    "--backend",
                    format!(
                        "must be {} to resume {} (rows of two backends would mix)",
                        prev.backend,
                        out.display()
                    ),
                    engine.name(),
                ));
            }
            previous = Some(prev);
        } else if !opts.force {
            return Err(user(
                "--out",
                "is not empty: add --resume to continue the run there, or --force to replace its run files",
                out.display(),
            ));
        }
    }
    check_writable(out)?;
    manifest.shard = opts.shard;
    manifest.shard_instances = opts.shard.len(plan.total);
    manifest.backend = engine.name().to_string();
    manifest.adapter = engine.describe();
    manifest.dt = StepRecord {
        choice: match plan.base.dt {
            StepChoice::Auto => "auto".into(),
            StepChoice::Fixed(dt) => format!("{dt:e}"),
        },
        min: check.dt_min,
        max: check.dt_max,
    };
    manifest.batch_size = batch_size as u64;
    manifest.threads = rayon::current_num_threads() as u64;
    manifest.memory_estimate_bytes = memory_estimate;
    Ok(Prepared {
        plan,
        check,
        opts,
        batch_size,
        memory_estimate,
        previous,
        manifest,
    })
}

fn io(path: &Path, e: std::io::Error) -> PrsmError {
    PrsmError::Io {
        path: path.display().to_string(),
        source: e,
    }
}

/// Runs the instances `ids` of `plan` on `engine`, re-running at dt/2 those the step check
/// flags (docs/model.md §11) and, on the fixed-step backends, those whose energy residual marked
/// them diverged: near resonances the fastest (roller) mode can go unstable at the automatic
/// step while the step check stays quiet (once; the re-run's outcome is reported whatever its
/// status). `progress` counts the first runs only.
pub fn run_ids(
    plan: &Plan,
    engine: &dyn Engine,
    ids: &[u64],
    progress: crate::batch::Progress<'_>,
) -> Result<Vec<Finished>> {
    let insts = ids
        .par_iter()
        .map(|&id| plan.instance(id))
        .collect::<Result<Vec<_>>>()?;
    // Where the clearances do not depend on the draw (S_d = 0, or a measured clearances file),
    // every draw of a point is the same instance: run the first one met, copy its outcome.
    let point = |id: u64| id - plan.locate(id).draw;
    let mut first_of: std::collections::HashMap<u64, usize> = Default::default();
    let mut source: Vec<usize> = Vec::with_capacity(ids.len());
    let mut unique: Vec<usize> = Vec::new();
    for (i, (&id, inst)) in ids.iter().zip(&insts).enumerate() {
        let draw_free = plan.base.clearances_file.is_some() || inst.params.error_sd == 0.0;
        let slot = if draw_free {
            *first_of.entry(point(id)).or_insert_with(|| {
                unique.push(i);
                unique.len() - 1
            })
        } else {
            unique.push(i);
            unique.len() - 1
        };
        source.push(slot);
    }
    let outcomes = if unique.len() == insts.len() {
        engine.run_batch(&insts, progress)?
    } else {
        let run: Vec<Instance> = unique.iter().map(|&i| insts[i].clone()).collect();
        let copies = (insts.len() - run.len()) as u64;
        let out = engine.run_batch(&run, progress)?;
        progress(copies);
        source.iter().map(|&u| out[u].clone()).collect()
    };
    drop(insts);
    let mut fin: Vec<Finished> = ids
        .iter()
        .zip(outcomes)
        .map(|(&id, outcome)| Finished {
            id,
            outcome,
            rerun: false,
            step: plan.base.dt,
        })
        .collect();
    let fixed_step = engine.name() != "reference";
    let limited: Vec<usize> = fin
        .iter()
        .enumerate()
        .filter(|(_, f)| match f.outcome.metrics.status {
            Status::StepLimited => true,
            Status::Diverged => fixed_step && f.outcome.metrics.dt.is_finite(),
            _ => false,
        })
        .map(|(i, _)| i)
        .collect();
    if !limited.is_empty() {
        let steps: Vec<StepChoice> = limited
            .iter()
            .map(|&i| StepChoice::Fixed(fin[i].outcome.metrics.dt / 2.0))
            .collect();
        let again = limited
            .par_iter()
            .zip(&steps)
            .map(|(&i, &s)| plan.instance_with_step(fin[i].id, s))
            .collect::<Result<Vec<_>>>()?;
        let outs = engine.run_batch(&again, &|_| {})?;
        for ((&i, s), o) in limited.iter().zip(steps).zip(outs) {
            fin[i] = Finished {
                id: fin[i].id,
                outcome: o,
                rerun: true,
                step: s,
            };
        }
    }
    Ok(fin)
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
        batch_size,
        previous,
        mut manifest,
        ..
    } = p;
    let _ = check;
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    if opts.force {
        for f in OUTPUT_FILES {
            let path = out.join(f);
            if path.exists() {
                std::fs::remove_file(&path).map_err(|e| io(&path, e))?;
            }
        }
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
    if opts.resume && inst_path.exists() {
        let scan = scan_and_truncate(&inst_path, &header)?;
        if let Some(last) = scan.last_id {
            if scan.rows == 0 || shard.id(scan.rows - 1) != last {
                return Err(user(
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

    let mut rows = Appender::open(&inst_path, &header)?;
    let mut probes = if want_probes {
        Some(Appender::open(&probe_path, &probe_header())?)
    } else {
        None
    };
    progress.start(n_shard, done);
    progress.message("– instance-steps/s");
    let sim_start = Instant::now();
    let mut steps_run: u64 = 0;
    let mut batches: u64 = 0;
    let mut interrupted = false;
    while done < n_shard {
        if stop.load(Ordering::SeqCst) || opts.max_batches.is_some_and(|m| batches >= m) {
            interrupted = true;
            break;
        }
        let end = (done + batch_size as u64).min(n_shard);
        let ids: Vec<u64> = (done..end).map(|j| shard.id(j)).collect();
        let inc = |n: u64| progress.advance(n);
        let fin = run_ids(&plan, engine, &ids, &inc)?;
        for f in &fin {
            let loc = plan.locate(f.id);
            rows.row(instance_row(
                f.id,
                loc.draw,
                &plan.values(f.id),
                &f.outcome,
                f.rerun,
                metrics,
            ))?;
            if let Some(w) = probes.as_mut() {
                write_probes(w, f.id, &f.outcome.probes)?;
            }
            steps_run += f.outcome.metrics.steps;
            *manifest
                .status_counts
                .entry(f.outcome.metrics.status.name().to_string())
                .or_default() += 1;
            manifest.reruns += u64::from(f.rerun);
        }
        if let Some(w) = probes.as_mut() {
            w.commit()?;
        }
        rows.commit()?;
        done = end;
        batches += 1;
        let rate = steps_run as f64 / sim_start.elapsed().as_secs_f64().max(1e-9);
        progress.message(&format!("{rate:.3e} instance-steps/s"));
    }
    drop(rows);
    drop(probes);
    let simulate_s = sim_start.elapsed().as_secs_f64();
    manifest.peak_rss_simulation_kib = peak_rss_kib();
    manifest.completed = done;
    manifest.timings.simulate_s = simulate_s;
    manifest.timings.instance_steps = steps_run;
    manifest.timings.instance_steps_per_s = steps_run as f64 / simulate_s.max(1e-9);

    let mut validation = None;
    if interrupted {
        manifest.state = "interrupted".into();
    } else {
        progress.finish();
        let t0 = Instant::now();
        let tables = tables::compute(
            &inst_path,
            &manifest.axis_names(),
            &manifest.grid_axes(),
            &metrics.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )?;
        manifest.outputs.extend(tables.write_all(out)?);
        drop(tables);
        manifest.timings.statistics_s = t0.elapsed().as_secs_f64();
        if let Some(n) = opts.validate {
            let ids = super::validate::spread_ids(shard, plan.total, n);
            let v = super::validate::validate(&plan, engine, &ids, opts.tolerance)?;
            manifest.validation =
                Some(serde_json::to_value(&v).map_err(|e| io(out, std::io::Error::other(e)))?);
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
