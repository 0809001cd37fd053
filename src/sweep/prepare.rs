//! Preparing a run: every check made before anything is written (the points, the memory
//! estimate, the output directory), and the manifest the run starts from.

use super::budget::{
    batching, gib, memory_estimate, probe_batch_cap, probe_bytes_per_instance,
    probe_output_estimate, Batching, PROBE_OUTPUT_LIMIT,
};
use super::expand::{Plan, PlanCheck};
use super::record::manifest_for;
use super::shard::Shard;
use crate::batch::{Engine, CPU_MAX_BATCH};
use crate::error::{PrsmError, Result};
use crate::metric::names as metric_names;
use crate::output::lock::is_lock_file;
use crate::output::manifest::{available_memory, Manifest, StepRecord};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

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
    /// Most probes.csv the run may write, bytes ([`PROBE_OUTPUT_LIMIT`] unless raised).
    pub probe_limit: u64,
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
            probe_limit: PROBE_OUTPUT_LIMIT,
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
    /// Instances per batch: every batch's size, or the most a timed batch may hold.
    pub batch_size: usize,
    /// How the run cuts its instances into batches.
    pub batching: Batching,
    /// Estimated peak memory, bytes.
    pub memory_estimate: u64,
    /// The manifest of the run being resumed.
    pub(super) previous: Option<Manifest>,
    /// The new manifest, before the run.
    pub(super) manifest: Manifest,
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
    // create_new with O_NOFOLLOW: a symlink planted at the probe's name must not create or
    // truncate a file elsewhere. A leftover of a killed process with this pid goes first.
    let _ = std::fs::remove_file(&probe);
    let created = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&probe);
    match created {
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

/// Checks everything a run needs before writing anything: the engine's settings, every
/// point's values, the memory estimate, the output directory (empty, or `--resume` of the same
/// sweep, or `--force`). `--force` deletes the previous run only after all of these passed.
pub fn prepare(plan: Plan, opts: RunOptions, engine: &dyn Engine) -> Result<Prepared> {
    engine.check_settings()?;
    if opts.resume && opts.force {
        return Err(user(
            "--resume and --force",
            "they exclude each other: --resume continues the run in the directory, --force replaces it; give one",
            "both given",
        ));
    }
    // The estimates first: a sweep too large must fail before the pass over its points. They
    // count the instances this run holds: its shard's.
    let instances = opts.shard.len(plan.total);
    let guess = memory_estimate(
        &plan,
        opts.batch_size
            .unwrap_or(CPU_MAX_BATCH)
            .min(instances.max(1) as usize)
            .min(probe_batch_cap(&plan) as usize),
        instances,
    );
    if let Some(avail) = available_memory() {
        if guess > avail {
            let of = if instances < plan.total {
                format!(
                    " (shard {} of a {}-instance sweep)",
                    opts.shard.label(),
                    plan.total
                )
            } else {
                String::new()
            };
            return Err(user(
                "sweep",
                format!(
                    "is too large for memory: {instances} instances{of} need an estimated {} (statistics keep \
                     16 bytes per instance and metric, a batch its probe series), {} are available; reduce \
                     samples, draws, axis points or probe_samples, or split it with --shard",
                    gib(guess),
                    gib(avail)
                ),
                instances,
            ));
        }
    }
    let probe_bytes = probe_output_estimate(&plan, instances);
    if probe_bytes > opts.probe_limit {
        return Err(user(
            "output.probes",
            format!(
                "would write an estimated {} of probes.csv ({instances} instances × {} channels × {} samples, \
                 {:.1} MiB per instance), above the limit of {}; reduce probe_samples, the probes or the instances, \
                 split the run with --shard, or raise the limit with --probe-limit GIB",
                gib(probe_bytes),
                plan.base.probes.len(),
                plan.base.probe_samples,
                probe_bytes_per_instance(&plan) as f64 / (1u64 << 20) as f64,
                gib(opts.probe_limit)
            ),
            gib(probe_bytes),
        ));
    }
    let check = plan.check()?;
    if opts.batch_size == Some(0) {
        return Err(user("--batch-size", "must be >= 1", 0));
    }
    let batching = batching(&plan, &check, engine, opts.batch_size);
    let batch_size = batching.max_instances();
    let memory_estimate = memory_estimate(&plan, batch_size, instances);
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
            .map_err(|e| PrsmError::io(out, e))?
            .any(|e| e.map_or(true, |e| !is_lock_file(&e.file_name())));
    let mut manifest = manifest_for(&plan, metric_names(plan.base.scenario))?;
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
            if Shard::from(prev.shard) != opts.shard {
                return Err(user(
                    "--shard",
                    format!(
                        "must be {} to resume {} (it was run with that shard)",
                        Shard::from(prev.shard).label(),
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
    manifest.shard = opts.shard.into();
    manifest.shard_instances = opts.shard.len(plan.total);
    manifest.backend = engine.name().to_string();
    manifest.adapter = engine.describe();
    manifest.dt = StepRecord {
        choice: plan.base.dt.label(),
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
        batching,
        memory_estimate,
        previous,
        manifest,
    })
}
