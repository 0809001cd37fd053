//! `prsm.run` and `prsm.evaluate`: a sweep through the library's runner into a run directory,
//! with the GIL released. The run works on a thread of its own while the calling thread wakes
//! every [`POLL`] to hand the progress to Python and to let it handle signals: a Ctrl-C
//! (KeyboardInterrupt) sets the runner's stop flag, the engine drops the batch in flight within
//! about a second, and the run ends on its last finished batch, resumable as `prsm run
//! --resume` resumes it.

use crate::engine;
use crate::errors::{run_error, to_py};
use crate::spec::Source;
use prsm::output::lock::{Access, RunLock};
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
    let fail = |e: PrsmError| to_py(e);
    let opened = engine::get(&r.backend, r.adapter.as_deref())?;
    let (_, plan) = r.source.plan().map_err(fail)?;
    std::fs::create_dir_all(&r.out).map_err(|e| fail(PrsmError::io(&r.out, e)))?;
    let lock = RunLock::acquire(&r.out, Access::Write, "python: prsm.run", Duration::ZERO)
        .map_err(fail)?;
    let mut opts = RunOptions::new(&r.out);
    opts.force = r.force;
    opts.resume = r.resume;
    opts.max_batches = r.max_batches;
    let engine = opened.engine.as_ref();
    let body = || -> prsm::Result<serde_json::Value> {
        let prepared = prepare(plan, opts, engine)?;
        let report = execute(prepared, engine, stop, shared)?;
        prsm::analysis::write_yield_for_run(&r.out)?;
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
    let result = match r.threads {
        None => body(),
        Some(n) => {
            prsm::batch::check_worker_threads(n).map_err(fail)?;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| fail(PrsmError::invalid("--threads", e.to_string(), n)))?;
            pool.install(body)
        }
    };
    drop(lock);
    result.map_err(fail)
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
                let tick = Python::attach(|py| -> PyResult<()> {
                    if let Some(cb) = &progress {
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
                    // Stop and wait for the run to end on a batch boundary; the first error
                    // (KeyboardInterrupt, or the progress callback's) is what Python sees.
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
