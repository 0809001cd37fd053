//! Progress, interrupt and resume on the gpu backend: the progress moves within a batch, a
//! set stop flag cuts a batch short, Ctrl-C stops a long run within a bound, and an
//! interrupted, killed or twice-interrupted run resumes to files byte-identical to an
//! uninterrupted run's.
//!
//! Without an adapter these tests print why and return, unless `PRSM_REQUIRE_GPU=1`, when they
//! fail. They find the adapter themselves (lavapipe or llvmpipe on a machine without a GPU).

use crate::common::process::{
    assert_same_csv_files, csv_files, signal, stderr_lines, wait_for_a_row, wait_for_line,
};
use crate::common::sweep::{ok, prsm, read, setup, text, BIN};
use prsm::batch::{BatchRun, Engine};
use prsm::gpu::{GpuConfig, GpuContext, GpuEngine};
use prsm::progress::ProgressSink;
use prsm::spec::Spec;
use prsm::sweep::batch::build;
use prsm::sweep::{execute, prepare, Plan, RunOptions};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// 384 harmonic instances of 14 cycles over 100–5000 Hz (lengths differ 50-fold): a few
/// seconds on lavapipe, several timed batches.
const SMALL: &str = r#"
name = "gpuint"
scenario = "harmonic"
seed = 11
[model]
error_sd = 0.44e-6
[harmonic]
load_amplitude = 16000.0
settle_cycles = 10
measure_cycles = 4
[output]
probes = ["nut_displacement"]
probe_samples = 3
[sweep]
mode = "grid"
draws = 8
[sweep.axes]
frequency = { log = [100.0, 5000.0], n = 48 }
"#;

/// The same study with 40 times the draws: minutes on lavapipe, so that only a prompt stop
/// ends it within [`STOP_BOUND`].
fn big() -> String {
    SMALL.replace("draws = 8", "draws = 320")
}

/// How long a Ctrl-C'd run may take to exit. Generous: the machine may be shared, and this is
/// no speed test; an uninterrupted run of [`big`] takes minutes.
const STOP_BOUND: Duration = Duration::from_secs(30);
/// The longest any other wait of these tests may take before it counts as a failure.
const PATIENCE: Duration = Duration::from_secs(120);

/// Whether a GPU adapter exists: false (with a notice) lets a test skip, unless
/// `PRSM_REQUIRE_GPU=1`.
fn context() -> Option<Arc<GpuContext>> {
    match GpuContext::new(None) {
        Ok(c) => Some(Arc::new(c)),
        Err(e) => {
            if std::env::var("PRSM_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("PRSM_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("skipping GPU test: {e}");
            None
        }
    }
}

/// Records every call of the sink, in order.
#[derive(Default)]
struct Recorder {
    calls: Mutex<Vec<Call>>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Call {
    Advance(u64),
    Committed(u64),
}

impl ProgressSink for Recorder {
    fn advance(&self, n: u64) {
        self.calls.lock().unwrap().push(Call::Advance(n));
    }
    fn committed(&self, done: u64) {
        self.calls.lock().unwrap().push(Call::Committed(done));
    }
}

fn plan_of(spec: &str) -> Plan {
    Plan::new(&Spec::parse(spec, "gpuint", Path::new(".")).unwrap()).unwrap()
}

/// One dispatch per submission: the progress is reported at every submission where an
/// instance finished.
fn engine(ctx: Arc<GpuContext>) -> GpuEngine {
    GpuEngine::with_context(
        ctx,
        GpuConfig {
            dispatches_per_submit: 1,
            ..GpuConfig::default()
        },
    )
}

#[test]
fn progress_moves_within_one_gpu_batch() {
    let Some(ctx) = context() else { return };
    let e = engine(ctx);
    let dir = tempfile::tempdir().unwrap();
    let mut opts = RunOptions::new(dir.path().join("run"));
    opts.max_batches = Some(1);
    let p = prepare(plan_of(SMALL), opts, &e).unwrap();
    let rec = Recorder::default();
    let report = execute(p, &e, &AtomicBool::new(false), &rec).unwrap();
    assert!(report.interrupted, "one batch of several");
    let calls = rec.calls.lock().unwrap().clone();
    // The first batch: start's committed(0), its advances, its committed(n).
    let first = calls
        .iter()
        .position(|c| matches!(c, Call::Committed(n) if *n > 0))
        .expect("the batch was committed");
    let Call::Committed(n) = calls[first] else {
        unreachable!()
    };
    let advances: Vec<u64> = calls[..first]
        .iter()
        .filter_map(|c| match c {
            Call::Advance(k) => Some(*k),
            _ => None,
        })
        .collect();
    assert!(
        advances.len() >= 3,
        "several advances within the batch: {advances:?}"
    );
    // The batch commits the instances that complete the prefix; its other first runs (those
    // after an instance still being refined, or waiting on a cell's check) are reported as they
    // finish too. So every committed instance was reported, and nothing beyond the batch.
    let reported: u64 = advances.iter().sum();
    assert!(
        reported >= n,
        "each committed instance reported: {reported} < {n}"
    );
    assert!(reported <= 384, "no instance beyond the run: {reported}");
    assert!(n < 384, "the batch is a part of the run, not all of it");
}

#[test]
fn a_stop_flag_cuts_a_gpu_batch_short_and_changes_no_result() {
    let Some(ctx) = context() else { return };
    let e = engine(ctx);
    let plan = plan_of(SMALL);
    let ids: Vec<u64> = (0..96).map(|k| k * 4).collect();
    let insts = build(&plan, &ids).unwrap();
    // Set once the first instances are reported finished: the batch must end interrupted.
    let cancel = AtomicBool::new(false);
    let seen = AtomicU64::new(0);
    let set = |n: u64| {
        seen.fetch_add(n, Ordering::SeqCst);
        cancel.store(true, Ordering::SeqCst);
    };
    let run = e.run_batch_until(&insts, &set, &cancel).unwrap();
    assert!(matches!(run, BatchRun::Interrupted), "cut short");
    assert!(seen.load(Ordering::SeqCst) < 96, "not every instance ran");
    // Alone, in halves, and whole: the same bits (an instance's results do not depend on which
    // others share its dispatch, or on their order).
    let whole = e.run_batch(&insts, &|_| {}).unwrap();
    let mut halves = e.run_batch(&insts[48..], &|_| {}).unwrap();
    halves.splice(0..0, e.run_batch(&insts[..48], &|_| {}).unwrap());
    for k in [0usize, 13, 47, 48, 95] {
        let alone = e.run_batch(&insts[k..k + 1], &|_| {}).unwrap().remove(0);
        for (what, o) in [("whole", &whole[k]), ("halves", &halves[k])] {
            assert_eq!(
                format!("{:?}", o.metrics),
                format!("{:?}", alone.metrics),
                "{what} {k}"
            );
            assert_eq!(
                format!("{:?}", o.probes),
                format!("{:?}", alone.probes),
                "{what} {k}"
            );
        }
    }
}

/// Starts `prsm run` on the gpu backend into `out` under `d`, stderr piped.
fn spawn_run(d: &Path, out: &str) -> Child {
    Command::new(BIN)
        .args(["run", "spec.toml", "--backend", "gpu", "--quiet"])
        .args(["--out", out])
        .current_dir(d)
        .stderr(Stdio::piped())
        .spawn()
        .expect("prsm starts")
}

/// Resumes `out` and checks its CSV files against the uninterrupted run in `full`.
fn resume_equals(d: &Path, out: &str, full: &[(String, Vec<u8>)]) {
    let o = prsm(
        d,
        &[
            "run",
            "spec.toml",
            "--backend",
            "gpu",
            "--quiet",
            "--out",
            out,
            "--resume",
        ],
    );
    ok(&o);
    assert_same_csv_files(&d.join(out), out, full);
}

#[test]
fn ctrl_c_on_the_gpu_backend_stops_promptly_and_resumes_to_identical_files() {
    if context().is_none() {
        return;
    }
    // A long run: Ctrl-C once its first batch is on disk; it must exit 130 within the bound.
    let (dir, _) = setup(&big());
    let d = dir.path();
    let mut child = spawn_run(d, "big");
    let (rx, reader) = stderr_lines(&mut child);
    wait_for_a_row(&mut child, &d.join("big/instances.csv"), PATIENCE);
    signal(&child, "-INT");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > STOP_BOUND {
            child.kill().unwrap();
            panic!("still running {STOP_BOUND:?} after Ctrl-C");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    reader.join().unwrap();
    let err: String = rx.try_iter().map(|l| l + "\n").collect();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("resume with:"), "{err}");
    let rows = text(&read(d.join("big/instances.csv"))).lines().count() - 1;
    assert!(rows > 0 && rows < 40 * 384, "{rows} rows kept");

    // The small study: uninterrupted, then Ctrl-C'd, killed, and interrupted twice, each
    // resumed to the same files.
    let (dir, _) = setup(SMALL);
    let d = dir.path();
    ok(&prsm(
        d,
        &[
            "run",
            "spec.toml",
            "--backend",
            "gpu",
            "--quiet",
            "--out",
            "full",
        ],
    ));
    let full = csv_files(&d.join("full"));
    assert!(full.iter().any(|f| f.0 == "probes.csv"));

    let mut child = spawn_run(d, "i");
    wait_for_a_row(&mut child, &d.join("i/instances.csv"), PATIENCE);
    signal(&child, "-INT");
    assert_eq!(child.wait().unwrap().code(), Some(130));
    resume_equals(d, "i", &full);

    let mut child = spawn_run(d, "k");
    wait_for_a_row(&mut child, &d.join("k/instances.csv"), PATIENCE);
    child.kill().unwrap();
    child.wait().unwrap();
    resume_equals(d, "k", &full);

    let mut child = spawn_run(d, "ii");
    let (rx, reader) = stderr_lines(&mut child);
    wait_for_a_row(&mut child, &d.join("ii/instances.csv"), PATIENCE);
    signal(&child, "-INT");
    let err = wait_for_line(&rx, "stopping", PATIENCE);
    signal(&child, "-INT");
    let status = child.wait().unwrap();
    reader.join().unwrap();
    // The first Ctrl-C may have ended the run before the second arrived: 130 either way.
    assert_eq!(status.code(), Some(130), "{err}");
    resume_equals(d, "ii", &full);
}
