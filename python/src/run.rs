//! `prsm.run` and `prsm.evaluate`: a sweep through the library's runner into a run directory,
//! with the GIL released. The run works on a thread of its own while the calling thread wakes
//! every [`POLL`] to hand the progress to Python and to let it handle signals: a Ctrl-C
//! (KeyboardInterrupt) sets the runner's stop flag, the engine drops the batch in flight within
//! about a second, and the run ends on its last finished batch, resumable as `prsm run
//! --resume` resumes it.

use crate::engine;
use crate::errors::{run_error, to_py};
use crate::spec::Source;
use prsm::output::lock::{OutputLock, RESUME_LOCK_WAIT};
use prsm::progress::ProgressSink;
use prsm::sweep::{execute, prepare, RunOptions};
use prsm::PrsmError;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::Mutex;
use std::time::Duration;

/// How often the waiting thread looks at the run: the delay of a Ctrl-C, and of the progress.
const POLL: Duration = Duration::from_millis(50);

/// The progress of the run, read by the waiting thread.
#[derive(Default)]
struct Shared {
    total: AtomicU64,
    done: AtomicU64,
    message: Mutex<String>,
    notices: Mutex<Vec<String>>,
}

impl ProgressSink for Shared {
    fn start(&self, total: u64, done: u64) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(done, Ordering::Relaxed);
    }
    fn advance(&self, n: u64) {
        self.done.fetch_add(n, Ordering::Relaxed);
    }
    fn message(&self, text: &str) {
        *self.message.lock().unwrap_or_else(|p| p.into_inner()) = text.to_string();
    }
    fn notice(&self, text: &str) {
        self.notices
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(text.to_string());
    }
}

/// What the caller asked for.
struct Request {
    source: Source,
    out: PathBuf,
    backend: String,
    adapter: Option<String>,
    threads: Option<usize>,
    force: bool,
    resume: bool,
    max_batches: Option<u64>,
}

/// What a finished (or stopped) run says, as JSON for Python.
fn work(r: &Request, shared: &Shared, stop: &AtomicBool) -> PyResult<serde_json::Value> {
    // Every argument is checked before the directory is touched, as the CLI does.
    let pool = match r.threads {
        None => None,
        Some(n) => {
            prsm::batch::check_worker_threads(n).map_err(to_py)?;
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| to_py(PrsmError::invalid("--threads", e.to_string(), n)))?,
            )
        }
    };
    let opened = engine::get(&r.backend, r.adapter.as_deref())?;
    let (_, plan) = r.source.plan().map_err(to_py)?;
    // A resume waits for the run it continues, which may still be dying (as `prsm run
    // --resume` does); PRSM_LOCK_WAIT overrides both waits.
    let wait = if r.resume {
        RESUME_LOCK_WAIT
    } else {
        Duration::ZERO
    };
    let lock = OutputLock::take(&r.out, wait, "python: prsm.run").map_err(to_py)?;
    let mut opts = RunOptions::new(&r.out);
    opts.force = r.force;
    opts.resume = r.resume;
    opts.max_batches = r.max_batches;
    let engine = opened.engine.as_ref();
    let prepared_ok = AtomicBool::new(false);
    let body = || -> prsm::Result<serde_json::Value> {
        let prepared = prepare(plan, opts, engine)?;
        prepared_ok.store(true, Ordering::Relaxed);
        let report = execute(prepared, engine, stop, shared)?;
        // The spec's [requirements] answered, as `prsm run` answers them: for a complete run
        // only (a stopped one would hold a table of part of its rows).
        if !report.interrupted {
            prsm::analysis::write_yield_for_run(&r.out)?;
        }
        let mut notices: Vec<String> = opened.notice.iter().cloned().collect();
        notices.extend(
            shared
                .notices
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .drain(..),
        );
        Ok(serde_json::json!({
            "interrupted": report.interrupted,
            "backend": engine.name(),
            "describe": engine.describe(),
            "notices": notices,
        }))
    };
    let result = match &pool {
        None => body(),
        Some(pool) => pool.install(body),
    };
    // A run that failed before writing leaves no directory it created (as the CLI's).
    if result.is_err() && !prepared_ok.load(Ordering::Relaxed) {
        lock.abandon();
    } else {
        drop(lock);
    }
    result.map_err(to_py)
}

/// Runs the spec into `out`; returns the run's JSON description. `progress(done, total,
/// message)` is called from the calling thread, with the GIL, every [`POLL`] while it runs.
#[pyfunction]
#[pyo3(signature = (text, name, base_dir, out, backend, adapter, threads, force, resume, progress, max_batches=None))]
#[allow(clippy::too_many_arguments)]
pub fn run(
    py: Python<'_>,
    text: String,
    name: String,
    base_dir: String,
    out: String,
    backend: String,
    adapter: Option<String>,
    threads: Option<usize>,
    force: bool,
    resume: bool,
    progress: Option<Py<PyAny>>,
    max_batches: Option<u64>,
) -> PyResult<String> {
    let request = Request {
        source: Source {
            text,
            name,
            base_dir: PathBuf::from(base_dir),
            path: None,
        },
        out: PathBuf::from(out),
        backend,
        adapter,
        threads,
        force,
        resume,
        max_batches,
    };
    let shared = Shared::default();
    let stop = AtomicBool::new(false);
    let (result, signal) = py.detach(|| {
        std::thread::scope(|s| {
            // The worker drops `ended` when it returns (or unwinds): the wait ends at once,
            // not at the next poll, which a one-point evaluate would feel.
            let (ended, ends) = mpsc::channel::<()>();
            let worker = s.spawn(|| {
                let _ended = ended;
                work(&request, &shared, &stop)
            });
            let mut signal: Option<PyErr> = None;
            while ends.recv_timeout(POLL) == Err(RecvTimeoutError::Timeout) {
                let stopping = signal.is_some();
                let tick = Python::attach(|py| -> PyResult<()> {
                    if let Some(cb) = progress.as_ref().filter(|_| !stopping) {
                        let message = shared
                            .message
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .clone();
                        cb.call1(
                            py,
                            (
                                shared.done.load(Ordering::Relaxed),
                                shared.total.load(Ordering::Relaxed),
                                message,
                            ),
                        )?;
                    }
                    py.check_signals()
                });
                if let Err(e) = tick {
                    // Stop and wait for the run to end on a batch boundary, within about a
                    // second: the first error (KeyboardInterrupt, or the progress callback's)
                    // is what Python sees. A second Ctrl-C changes nothing: a library call cannot
                    // end the process as the CLI's second Ctrl-C does.
                    stop.store(true, Ordering::SeqCst);
                    signal.get_or_insert(e);
                }
            }
            let result = worker
                .join()
                .unwrap_or_else(|_| Err(run_error("the run panicked (a bug: please report it)")));
            (result, signal)
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    Ok(result?.to_string())
}
