//! `prsm run`: a sweep into a run directory (instances.csv, summary.csv, manifest.json, …).

use super::options::{EngineOpts, QuietOpt};
use super::progress::Bar;
use super::UsageError;
use prsm::progress::ProgressSink;
use prsm::spec::Spec;
use prsm::sweep::budget::Batching;
use prsm::sweep::{execute, prepare, Plan, RunOptions, Shard, DEFAULT_TOLERANCE};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// Exit code of a run stopped early (Ctrl-C or the batch limit): 128 + SIGINT.
pub const EXIT_INTERRUPTED: i32 = 130;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spec file (TOML), usually with a [sweep] section.
    spec: PathBuf,
    #[command(flatten)]
    engine: EngineOpts,
    /// Output directory [default: runs/<name>, or runs/<name>-shard-K-of-N for a shard].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only the instances whose id ≡ K (mod N): `K/N` with K from 0, or `auto` to read
    /// SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT or JOB_COMPLETION_INDEX (with --shard-count).
    #[arg(long, value_name = "K/N|auto")]
    shard: Option<String>,
    /// Number of shards for --shard auto (required with a Kubernetes Indexed Job: its completions).
    #[arg(long, value_name = "N")]
    shard_count: Option<u64>,
    /// Continue the run in the output directory, skipping finished instances.
    #[arg(long)]
    resume: bool,
    /// Replace the run files in a non-empty output directory (what prsm run, stats and plot
    /// wrote there; other files stay).
    #[arg(long)]
    force: bool,
    /// After the run, compare N instances spread over it against the reference (exit 1 if any
    /// relative difference exceeds --tolerance); recorded in manifest.json.
    #[arg(long, value_name = "N")]
    validate: Option<u64>,
    /// Tolerance of --validate (relative difference).
    #[arg(long, default_value_t = DEFAULT_TOLERANCE)]
    tolerance: f64,
    #[command(flatten)]
    quiet: QuietOpt,
    /// Runs per batch (the unit of flushing, resuming and stopping; a batch's error-check and
    /// refinement runs count, so it may commit fewer rows) [default: from the work].
    #[arg(long)]
    batch_size: Option<usize>,
    /// Worker threads of the CPU backends [default: every core; RAYON_NUM_THREADS also works].
    #[arg(long)]
    threads: Option<usize>,
    /// Write DIR/report.html at the end (as `prsm report DIR`).
    #[arg(long)]
    report: bool,
    /// Most probes.csv this run (or shard) may write, GiB; a run whose estimate exceeds it is
    /// refused before it starts [default: 2].
    #[arg(long, value_name = "GIB")]
    probe_limit: Option<f64>,
    /// Test knob: stop as if interrupted after this many batches.
    #[arg(long, hide = true)]
    max_batches: Option<u64>,
}

/// The instances a run directory's manifest says are complete, if it has one.
fn prepared_done(out: &std::path::Path) -> Option<u64> {
    prsm::output::manifest::Manifest::read(out)
        .ok()
        .filter(|m| m.state == "complete")
        .map(|m| m.completed)
}

/// Sets the worker thread count, once per process.
pub fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        prsm::batch::check_worker_threads(n)?;
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| UsageError(format!("--threads: {e}")))?;
    }
    Ok(())
}

pub fn shard_of(shard: Option<&str>, count: Option<u64>) -> anyhow::Result<Shard> {
    Ok(match shard {
        None => {
            if count.is_some() {
                return Err(UsageError("--shard-count applies to --shard auto".into()).into());
            }
            Shard::default()
        }
        Some("auto") => Shard::from_env(|k| std::env::var(k).ok(), count)?,
        Some(s) => {
            if count.is_some() {
                return Err(UsageError(
                    "--shard-count applies to --shard auto; K/N already gives N".into(),
                )
                .into());
            }
            Shard::parse(s)?
        }
    })
}

/// The progress bar, and the count of instances on disk for the Ctrl-C handler's message.
struct Committed<'a> {
    bar: &'a Bar,
    done: &'a AtomicU64,
}

impl ProgressSink for Committed<'_> {
    fn start(&self, total: u64, done: u64) {
        self.bar.start(total, done);
    }
    fn advance(&self, n: u64) {
        self.bar.advance(n);
    }
    fn message(&self, text: &str) {
        self.bar.message(text);
    }
    fn notice(&self, text: &str) {
        self.bar.notice(text);
    }
    fn committed(&self, done: u64) {
        self.done.store(done, Ordering::SeqCst);
    }
    fn finish(&self) {
        self.bar.finish();
    }
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    set_threads(a.threads)?;
    super::check_tolerance(a.tolerance)?;
    if a.validate == Some(0) {
        return Err(UsageError("--validate = 0: must be >= 1 (or leave it out)".into()).into());
    }
    let spec = Spec::from_file(&a.spec)?;
    let plan = Plan::new(&spec)?;
    plan.notices()
        .iter()
        .filter(|_| !a.quiet.quiet)
        .for_each(|n| eprintln!("notice: {n}"));
    let shard = shard_of(a.shard.as_deref(), a.shard_count)?;
    let out = a.out.clone().unwrap_or_else(|| {
        let base = PathBuf::from("runs");
        if shard.count > 1 {
            base.join(format!(
                "{}-shard-{}-of-{}",
                spec.name, shard.index, shard.count
            ))
        } else {
            base.join(&spec.name)
        }
    });
    let engine = a.engine.select()?;
    let mut opts = RunOptions::new(&out);
    opts.shard = shard;
    opts.batch_size = a.batch_size;
    opts.resume = a.resume;
    opts.force = a.force;
    opts.max_batches = a.max_batches;
    opts.validate = a.validate;
    opts.tolerance = a.tolerance;
    if let Some(g) = a.probe_limit {
        if !(g.is_finite() && g > 0.0) {
            return Err(UsageError(format!(
                "--probe-limit {g}: must be a size in GiB above 0 (default {})",
                prsm::sweep::budget::PROBE_OUTPUT_LIMIT >> 30
            ))
            .into());
        }
        opts.probe_limit = (g * (1u64 << 30) as f64) as u64;
    }
    // Held to the end, past the yield and the report written after the run. A resume waits:
    // the run it continues may still be dying (a Slurm requeue).
    let wait = if a.resume {
        prsm::output::lock::RESUME_LOCK_WAIT
    } else {
        std::time::Duration::ZERO
    };
    let lock = super::lock::output(&out, wait)?;
    let prepared = match prepare(plan, opts, engine.as_ref()) {
        Ok(p) => p,
        Err(e) => {
            lock.abandon();
            return Err(e.into());
        }
    };

    let mut resume_cmd = format!(
        "prsm run {} --out {} --resume --backend {}",
        a.spec.display(),
        out.display(),
        engine.name()
    );
    if prepared.opts.shard.count > 1 {
        resume_cmd.push_str(&format!(" --shard {}", prepared.opts.shard.label()));
    }
    if let Some(b) = a.batch_size {
        resume_cmd.push_str(&format!(" --batch-size {b}"));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let committed = Arc::new(AtomicU64::new(0));
    {
        let stop = stop.clone();
        let committed = committed.clone();
        let total = prepared.opts.shard.len(prepared.plan.total);
        let (out, cmd) = (out.display().to_string(), resume_cmd.clone());
        // The first Ctrl-C (or SIGTERM) sets the stop flag: the engine drops the batch in flight
        // within about a second, and the run ends on the last finished batch. A second one ends
        // the process at once: the finished batches are on disk already (flushed and synced),
        // and --resume drops whatever of the batch in flight got written.
        let _ = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                // One write, not `eprintln!`'s one per piece: the main thread may end the
                // process as this runs (its batch done), and a line written piece by piece
                // would then be cut after the count. A pipe takes a write this short whole.
                let line = format!(
                    "\nquit: kept the {} of {total} instances of finished batches in {out}; resume with: {cmd}\n",
                    committed.load(Ordering::SeqCst)
                );
                let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), line.as_bytes());
                std::process::exit(EXIT_INTERRUPTED);
            }
            eprintln!(
                "\nstopping: keeping the finished batches, dropping the one in flight (Ctrl-C again to quit now)…"
            );
        });
    }
    let pb = Bar::new(
        a.quiet.quiet,
        "{elapsed_precise} [{wide_bar}] {pos}/{len} instances · {msg} · ETA {eta}",
    );
    let total = prepared.opts.shard.len(prepared.plan.total);
    // A complete run resumed: say so instead of a summary of no work.
    let already_done = a.resume && total > 0 && prepared_done(&out) == Some(total);
    if already_done {
        if !a.quiet.quiet {
            eprintln!(
                "nothing left to run: all {total} instances are in {}",
                out.display()
            );
        }
    } else if !a.quiet.quiet {
        let shard = if prepared.opts.shard.count > 1 {
            format!(" ({total} in shard {})", prepared.opts.shard.label())
        } else {
            String::new()
        };
        let batches = match prepared.batching {
            Batching::Fixed(n) => format!("batches of {n}"),
            Batching::Timed {
                seconds,
                max_instances,
                ..
            } => format!("batches of about {seconds} s (at most {max_instances} instances)"),
        };
        eprintln!(
            "{}: {}{shard}, {batches}, {} backend: {}",
            spec.name,
            prsm::format::count(prepared.plan.total, "instance"),
            engine.name(),
            engine.describe()
        );
    }
    let sink = Committed {
        bar: &pb,
        done: &committed,
    };
    let report = execute(prepared, engine.as_ref(), &stop, &sink)?;
    pb.finish();
    let m = &report.manifest;
    if report.interrupted {
        let kept = m.completed + m.pending;
        let what = match (kept, m.pending) {
            (0, _) => format!(
                "interrupted before any of the {} instances finished: nothing kept in {}",
                m.shard_instances,
                out.display()
            ),
            (_, 0) => format!(
                "interrupted after {kept} of {} instances, all in {}",
                m.shard_instances,
                out.display().to_string() + "/instances.csv"
            ),
            _ => format!(
                "interrupted after {kept} of {} instances: {} in instances.csv, {} held in pending.csv (in {})",
                m.shard_instances,
                m.completed,
                m.pending,
                out.display()
            ),
        };
        eprintln!("{what}; resume with:");
        eprintln!("  {resume_cmd}");
        return Ok(EXIT_INTERRUPTED);
    }
    if !a.quiet.quiet && !already_done {
        let counts: Vec<String> = m
            .status_counts
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        eprintln!(
            "{} ({}), {} compared at half their step; {} s, {} instance-steps/s, peak RSS {} MiB",
            prsm::format::count(m.completed, "instance"),
            counts.join(", "),
            m.reruns,
            prsm::format::number(m.timings.wall_s),
            prsm::format::number(m.timings.instance_steps_per_s),
            m.peak_rss_kib
                .map_or("?".to_string(), |k| format!("{:.1}", k as f64 / 1024.0))
        );
        if let Some(n) = &m.numerical {
            eprintln!("{}", prsm::report::verdict::numerical(n).text);
        }
        eprintln!("wrote {}: {}", out.display(), m.outputs.join(", "));
    }
    // The spec's [requirements] answered, and the page, from the files just written.
    if let Some(p) = prsm::analysis::write_yield_for_run(&out)? {
        if !a.quiet.quiet {
            eprintln!("wrote {}", p.display());
        }
    }
    if a.report {
        let p = prsm::report::write(&out)?;
        if !a.quiet.quiet {
            eprintln!("wrote {}", p.display());
        }
    }
    if let Some(v) = &report.validation {
        super::stats::print_out(&v.table());
        if !v.pass {
            eprintln!(
                "error: {} is outside the tolerance against the reference:",
                v.backend
            );
            for f in v.failures() {
                eprintln!("  {f}");
            }
            return Ok(1);
        }
    }
    Ok(0)
}
