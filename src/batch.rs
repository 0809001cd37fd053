//! Backends behind one interface: run a batch of instances, get one outcome per instance.
//!
//! `cpu` is the fixed-step RK4 twin of the GPU kernel across all cores (rayon), `reference` the
//! adaptive RKF45, `gpu` the WGSL kernel (see `gpu`). A failing instance never stops a batch:
//! it comes back with its status and NaN metrics.

use crate::error::{PrsmError, Result};
use crate::metric::{HarmonicMetrics, SpeedMetrics};
use crate::observe::{Metrics, ProbeSeries, Status};
use crate::scenario::Scenario;
use crate::simulate::{run_reference, run_rk4, Instance, Outcome};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Precision of the CPU RK4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// f64 (default).
    #[default]
    F64,
    /// f32, bit-comparable to the GPU where Rust and WGSL round alike.
    F32,
}

impl Precision {
    /// Name as printed (`f64`, `f32`).
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

/// Progress callback: called with the number of instances just finished.
pub type Progress<'a> = &'a (dyn Fn(u64) + Sync);

/// Instances per batch on the engines that share a batch among CPU threads.
pub const CPU_MAX_BATCH: usize = 4096;
/// Instances per batch on an engine that runs a whole batch on a device (the GPU).
pub const DEVICE_MAX_BATCH: usize = 65_536;
/// Instance-steps per batch and worker thread a CPU engine aims at (about a second of work).
const CPU_STEPS_PER_THREAD: u64 = 1_000_000;
/// Instance-steps of a device engine's first batch, before its throughput is measured: about
/// a second on a software rasteriser (lavapipe), milliseconds on a discrete GPU, whose later
/// batches grow to [`BATCH_SECONDS`].
const DEVICE_FIRST_BATCH_STEPS: u64 = 1 << 21;
/// Wall time one timed batch aims at (a device engine's, the CPU lane engines'), s: short
/// enough that the progress moves and Ctrl-C lands on a batch boundary within a few seconds,
/// long enough to keep the lanes busy.
pub const BATCH_SECONDS: f64 = 1.5;
/// Fewest instances of a device batch when the device does not say: one 64-lane workgroup.
const DEVICE_MIN_BATCH: usize = 64;

/// The batch size an engine works best with, from which a sweep picks its own (within its
/// memory budget): about `instance_steps` of work, at most `max_instances`; with `seconds`, the
/// first batch holds `instance_steps` and later ones aim at `seconds` of wall time each at the
/// throughput measured so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchHint {
    /// Instance-steps one batch (with `seconds`: the first batch) should hold.
    pub instance_steps: u64,
    /// Most instances per batch.
    pub max_instances: usize,
    /// Wall time a batch aims at, s; `None` sizes every batch by `instance_steps`.
    pub seconds: Option<f64>,
    /// Fewest instances that keep the engine's lanes busy: a timed batch holds at least this
    /// many (unless fewer are left), whatever its time target says. Below it the throughput
    /// that sizes the next batch falls, and with it the next batch (a spiral to one workgroup).
    pub min_instances: usize,
}

impl BatchHint {
    /// An engine that runs a whole batch at once on a device: large batches hide the cost of
    /// each dispatch and readback.
    pub const DEVICE: BatchHint = BatchHint::device(DEVICE_MIN_BATCH);

    /// [`BatchHint::DEVICE`] on a device that needs `min_instances` instances to fill its lanes.
    pub const fn device(min_instances: usize) -> BatchHint {
        BatchHint {
            instance_steps: DEVICE_FIRST_BATCH_STEPS,
            max_instances: DEVICE_MAX_BATCH,
            seconds: Some(BATCH_SECONDS),
            min_instances,
        }
    }

    /// An engine that shares a batch among the rayon worker threads: about a second of work per
    /// thread, so a batch (the unit of flushing and of stopping) stays short.
    pub fn cpu_threads() -> BatchHint {
        BatchHint {
            instance_steps: CPU_STEPS_PER_THREAD * rayon::current_num_threads().max(1) as u64,
            max_instances: CPU_MAX_BATCH,
            seconds: None,
            min_instances: 1,
        }
    }

    /// An engine that runs a batch on lane vectors across the worker threads, about `speedup`
    /// times as fast as the scalar one: batches timed as a device's ([`BATCH_SECONDS`]), the
    /// first of [`BatchHint::cpu_threads`]'s work times `speedup`, each of at least
    /// `min_instances`. The sweep's stream then fills a round that holds only cell checks with
    /// speculative first runs, as on a device (docs/performance.md).
    pub fn cpu_lanes(speedup: u64, min_instances: usize) -> BatchHint {
        BatchHint {
            instance_steps: BatchHint::cpu_threads().instance_steps * speedup,
            max_instances: CPU_MAX_BATCH,
            seconds: Some(BATCH_SECONDS),
            min_instances,
        }
    }
}

/// How a batch run that may be cancelled ended.
#[derive(Debug, Clone)]
pub enum BatchRun {
    /// Every instance ran: outcome `i` belongs to `batch[i]`.
    Complete(Vec<Outcome>),
    /// The cancel flag was seen before the batch ended: nothing of it is kept.
    Interrupted,
}

/// A cancel flag that is never set: what [`Engine::run_batch`] passes to
/// [`Engine::run_batch_until`].
pub static NEVER: AtomicBool = AtomicBool::new(false);

/// The outcomes of a batch run under [`NEVER`], which always completes.
pub(crate) fn complete(run: Result<BatchRun>) -> Result<Vec<Outcome>> {
    match run? {
        BatchRun::Complete(v) => Ok(v),
        BatchRun::Interrupted => unreachable!("the never-set flag cancelled a batch"),
    }
}

/// Runs `f` on every instance of `batch` across the rayon threads, skipping what is left once
/// `cancel` is set (one relaxed load per instance): the shared body of the CPU engines.
fn run_each(
    batch: &[Instance],
    progress: Progress<'_>,
    cancel: &AtomicBool,
    f: impl Fn(&Instance) -> Result<Outcome> + Sync,
) -> Result<BatchRun> {
    let outs: Vec<Option<Outcome>> = batch
        .par_iter()
        .map(|inst| {
            if cancel.load(Ordering::Relaxed) {
                return Ok(None);
            }
            let out = f(inst).or_else(|e| failure(inst, e))?;
            progress(1);
            Ok(Some(out))
        })
        .collect::<Result<_>>()?;
    Ok(outs
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .map_or(BatchRun::Interrupted, BatchRun::Complete))
}

/// The most worker threads the CPU engines take (`--threads`, Python's `threads=`). Each is an
/// OS thread with its own stack, started at once: 100 000 of them exhaust memory and the
/// process table long before any work, and no machine prsm runs on has more than a few hundred
/// cores to keep them busy.
pub const MAX_WORKER_THREADS: usize = 1024;

/// Checks a worker thread count against 1..=[`MAX_WORKER_THREADS`].
pub fn check_worker_threads(n: usize) -> Result<()> {
    if (1..=MAX_WORKER_THREADS).contains(&n) {
        Ok(())
    } else {
        Err(PrsmError::invalid(
            "--threads",
            format!("must be between 1 and {MAX_WORKER_THREADS}"),
            n,
        ))
    }
}

/// Takes each run of a batch as it ends and names the runs that follow it in the same batch
/// ([`Engine::run_batch_following`]): the sweep's stream asks for the next rung of a
/// refinement as soon as the rung before it is back, instead of in its next batch.
pub trait FollowUps: Sync {
    /// The run tagged `tag` ended with `outcome`. The runs returned, each with a tag not used
    /// before in this batch, join the batch. An error stops the batch and is its error.
    fn ended(&self, tag: usize, outcome: Outcome) -> Result<Vec<(usize, Instance)>>;
    /// A run for a lane that would otherwise idle, once neither the batch nor a follow-up
    /// waits: a run the batch may ask for later (a refinement's rung beyond the one running),
    /// given ahead so that the batch's last lanes are not bound by a ladder climbing one rung
    /// at a time; for a vector of instances of `rollers` and `threads` that evaluates the far
    /// flanks (`far_flanks`: it holds an interfering instance, or nothing) or not, so that an
    /// interfering spare run never makes a vector's other lanes take the far flanks. `None` (the
    /// default) when there is none; the engine asks again for that kind of lane only once
    /// [`FollowUps::spare_offers`] has moved.
    fn spare(&self, rollers: usize, threads: usize, far_flanks: bool) -> Option<Spare> {
        let _ = (rollers, threads, far_flanks);
        None
    }
    /// A count that moves whenever [`FollowUps::spare`] may have a run it did not have before,
    /// read without a lock by every idle lane at every step; 0 (the default): never one.
    fn spare_offers(&self) -> u64 {
        0
    }
}

/// A run given to an idle lane ([`FollowUps::spare`]). Its outcome goes to
/// [`FollowUps::ended`] like any other run's, unless `dropped` is set first: then the engine
/// stops it at its next step and hands nothing back (the batch no longer needs it).
#[derive(Debug)]
pub struct Spare {
    /// Its tag, not used before in this batch.
    pub tag: usize,
    /// The run.
    pub inst: Instance,
    /// Set once the run is no longer wanted.
    pub dropped: Arc<AtomicBool>,
}

/// How a batch with follow-ups ([`Engine::run_batch_following`]) ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Followed {
    /// Every run, follow-ups included, ran and went to the [`FollowUps`].
    Complete,
    /// The cancel flag was seen first: the outcomes given so far are all there is.
    Interrupted,
}

/// A batch integrator.
pub trait Engine: Send + Sync {
    /// Short backend name (`gpu`, `cpu`, `reference`).
    fn name(&self) -> &'static str;
    /// One line describing the hardware (adapter name, cores).
    fn describe(&self) -> String;
    /// Runs every instance; outcome `i` belongs to `batch[i]`. An instance that fails comes
    /// back with its status (see [`failure`]); an error of the engine itself (the device, a
    /// file) is returned as the batch's error. [`Engine::run_batch_until`] with a flag that is
    /// never set.
    fn run_batch(&self, batch: &[Instance], progress: Progress<'_>) -> Result<Vec<Outcome>> {
        complete(self.run_batch_until(batch, progress, &NEVER))
    }
    /// [`Engine::run_batch`] that stops early once `cancel` is set (polled between instances
    /// or device submissions, so within about a second) and then returns
    /// [`BatchRun::Interrupted`]. Results of the instances never depend on `cancel` or on which
    /// other instances share the batch.
    fn run_batch_until(
        &self,
        batch: &[Instance],
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<BatchRun>;
    /// Whether [`Engine::run_batch_following`] starts a follow-up while the rest of its batch
    /// runs (the lane engines refill a lane from the batch's queue as its run ends). An engine
    /// that runs a batch in lockstep (the GPU) says no: a follow-up there would run in a
    /// sub-batch of its own, so the sweep's stream gives it to the next batch instead.
    fn follows_up(&self) -> bool {
        false
    }
    /// Runs `batch` (run `i` tagged `i`) and, as each run ends, hands its outcome to `follow`
    /// and runs the follow-ups it names, until none is left. An outcome never depends on which
    /// runs shared its batch. The default runs each generation of follow-ups as a batch of its
    /// own after the one before ([`Engine::run_batch_until`]).
    fn run_batch_following(
        &self,
        batch: &[Instance],
        follow: &dyn FollowUps,
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<Followed> {
        let mut tags: Vec<usize> = (0..batch.len()).collect();
        let mut owned: Vec<Instance> = Vec::new();
        let mut first = true;
        while first || !owned.is_empty() {
            let runs = if first { batch } else { &owned[..] };
            let BatchRun::Complete(outs) = self.run_batch_until(runs, progress, cancel)? else {
                return Ok(Followed::Interrupted);
            };
            let mut next = Vec::new();
            for (&tag, outcome) in tags.iter().zip(outs) {
                next.extend(follow.ended(tag, outcome)?);
            }
            (tags, owned) = next.into_iter().unzip();
            first = false;
        }
        Ok(Followed::Complete)
    }
    /// The software adapter(s) a GPU engine runs on (Mesa's lavapipe or llvmpipe), by name;
    /// `None` for a hardware GPU and for every CPU engine. `auto` takes the CPU f32 lanes
    /// instead of such an adapter ([`crate::backend::open`]).
    fn software_adapter(&self) -> Option<String> {
        None
    }
    /// The precision of the square root that every flank evaluation takes on the CPU's vector
    /// unit, for an engine that evaluates every flank of every thread there without an early
    /// exit (`contact::Every`): `prsm bench` bounds its rate by the measured square roots
    /// (docs/performance.md). The default: f32 for the WGSL kernel on a software adapter,
    /// `None` for a hardware GPU and for the scalar CPU paths, which stop at the first open
    /// thread; the lane engines give their own precision.
    fn cpu_flank_sqrt(&self) -> Option<Precision> {
        self.software_adapter().map(|_| Precision::F32)
    }
    /// True when the engine integrates at the instance's fixed grid step (RK4), so that a
    /// `diverged` status (the energy residual, docs/model.md §7) may be cured by a run at dt/2;
    /// false for an adaptive integrator, whose `diverged` means its own step control gave up.
    /// The default suits the RK4 engines (cpu, gpu).
    fn fixed_step(&self) -> bool {
        true
    }
    /// The batch size the engine works best with. The default suits an engine that runs a
    /// whole batch on a device (the GPU); engines that share a batch among CPU threads return
    /// [`BatchHint::cpu_threads`].
    fn batch_hint(&self) -> BatchHint {
        BatchHint::DEVICE
    }
    /// Does, outside a timed run, the one-off work that running `batch` would start with
    /// (compiling the GPU kernel variants its instances need); no results. The default does
    /// nothing.
    fn warm_up(&self, batch: &[Instance]) -> Result<()> {
        let _ = batch;
        Ok(())
    }
    /// Checks the engine's own settings (environment overrides such as a GPU clearance
    /// layout) before a run writes or deletes anything; a bad one is a user error. The default
    /// has none.
    fn check_settings(&self) -> Result<()> {
        Ok(())
    }
}

/// The CPU RK4 backend.
#[derive(Debug, Clone, Default)]
pub struct CpuEngine {
    /// Precision of the integration.
    pub precision: Precision,
}

impl Engine for CpuEngine {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn describe(&self) -> String {
        format!(
            "CPU RK4 ({}), {} threads",
            self.precision.name(),
            rayon::current_num_threads()
        )
    }
    fn run_batch_until(
        &self,
        batch: &[Instance],
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<BatchRun> {
        run_each(batch, progress, cancel, |inst| match self.precision {
            Precision::F64 => run_rk4::<f64>(inst),
            Precision::F32 => run_rk4::<f32>(inst),
        })
    }
    fn fixed_step(&self) -> bool {
        true
    }
    fn batch_hint(&self) -> BatchHint {
        BatchHint::cpu_threads()
    }
}

/// The RKF45 reference backend.
#[derive(Debug, Clone, Default)]
pub struct ReferenceEngine;

impl Engine for ReferenceEngine {
    fn name(&self) -> &'static str {
        "reference"
    }
    fn describe(&self) -> String {
        format!(
            "CPU RKF45 (f64, adaptive), {} threads",
            rayon::current_num_threads()
        )
    }
    fn run_batch_until(
        &self,
        batch: &[Instance],
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<BatchRun> {
        run_each(batch, progress, cancel, run_reference)
    }
    fn fixed_step(&self) -> bool {
        false
    }
    fn batch_hint(&self) -> BatchHint {
        BatchHint::cpu_threads()
    }
}

/// The status of an instance whose run failed with `e`, or `None` when `e` is no failure of
/// the instance but of the engine (the GPU, a file) and must stop the batch.
///
/// The integrator giving up (RKF45 step underflow or step budget) is `diverged`; an instance
/// rejected for a reason that is not numerical (a parameter, its grid, its probes) is
/// `failed`, never disguised as a numerical status.
pub fn failure_status(e: &PrsmError) -> Option<Status> {
    match e {
        PrsmError::NonFinite { .. } => Some(Status::Nonfinite),
        PrsmError::StepUnderflow { .. } | PrsmError::StepLimit { .. } => Some(Status::Diverged),
        PrsmError::InvalidParameter { .. }
        | PrsmError::Spec { .. }
        | PrsmError::Clearances { .. } => Some(Status::Failed),
        PrsmError::Gpu(_)
        | PrsmError::Io { .. }
        | PrsmError::Csv { .. }
        | PrsmError::Json { .. }
        | PrsmError::Plot { .. }
        | PrsmError::DataFile { .. }
        | PrsmError::Locked { .. } => None,
    }
}

/// What a failed run of `inst` means for its batch: the instance's outcome with its status
/// (see [`failure_status`]), or `e` itself when the engine, not the instance, failed.
pub fn failure(inst: &Instance, e: PrsmError) -> Result<Outcome> {
    match failure_status(&e) {
        Some(status) => Ok(failed_with(inst, status)),
        None => Err(e),
    }
}

/// The outcome of an instance whose run failed with `e` (see [`failure_status`]); an error of
/// the engine rather than the instance gives `failed` here. Prefer [`failure`], which returns
/// such an error instead.
pub fn failed(inst: &Instance, e: &PrsmError) -> Outcome {
    failed_with(inst, failure_status(e).unwrap_or(Status::Failed))
}

/// The outcome of a failed instance: NaN metrics (with the scenario's metric names, so tables
/// keep their columns) and `status`.
fn failed_with(inst: &Instance, status: Status) -> Outcome {
    let dt = inst.grid().map_or(f64::NAN, |g| g.dt);
    let metrics = Metrics {
        status,
        steps: 0,
        dt,
        energy_residual: f64::NAN,
        delta_obs_sr: f64::NAN,
        delta_obs_rn: f64::NAN,
        harmonic: matches!(inst.scenario, Scenario::Harmonic(_)).then_some(HarmonicMetrics::NAN),
        speed: matches!(inst.scenario, Scenario::Speed(_)).then_some(SpeedMetrics::NAN),
        steady: None,
        evaluations: 0,
        rejected: 0,
    };
    Outcome {
        metrics,
        probes: ProbeSeries::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_numerical_failures_get_numerical_statuses() {
        let status = |e: PrsmError| failure_status(&e);
        assert_eq!(
            status(PrsmError::NonFinite { t: 1.0 }),
            Some(Status::Nonfinite)
        );
        assert_eq!(
            status(PrsmError::StepUnderflow { t: 1.0, h: 1e-300 }),
            Some(Status::Diverged)
        );
        assert_eq!(
            status(PrsmError::StepLimit {
                t: 1.0,
                max_steps: 10
            }),
            Some(Status::Diverged)
        );
        assert_eq!(
            status(PrsmError::invalid(
                "output.probe_samples",
                "must be >= 2",
                1
            )),
            Some(Status::Failed)
        );
        assert_eq!(
            status(crate::gpu::GpuError::Readback("device lost".into()).into()),
            None
        );
        assert_eq!(
            status(PrsmError::io(
                std::path::Path::new("x"),
                std::io::Error::other("disk full")
            )),
            None
        );
    }

    struct Bare;

    impl Engine for Bare {
        fn name(&self) -> &'static str {
            "bare"
        }
        fn describe(&self) -> String {
            String::new()
        }
        fn run_batch_until(
            &self,
            _: &[Instance],
            _: Progress<'_>,
            cancel: &AtomicBool,
        ) -> Result<BatchRun> {
            Ok(if cancel.load(Ordering::SeqCst) {
                BatchRun::Interrupted
            } else {
                BatchRun::Complete(vec![])
            })
        }
    }

    #[test]
    fn capabilities_of_each_engine() {
        let cpu = CpuEngine::default();
        assert!(cpu.fixed_step());
        assert!(!ReferenceEngine.fixed_step());
        for e in [&cpu as &dyn Engine, &ReferenceEngine] {
            let h = e.batch_hint();
            assert_eq!(h, BatchHint::cpu_threads(), "{}", e.name());
            assert_eq!(h.max_instances, CPU_MAX_BATCH);
        }
        // The defaults are the GPU engine's: fixed step, device-sized batches.
        assert!(Bare.fixed_step());
        assert_eq!(Bare.batch_hint(), BatchHint::DEVICE);
        assert_eq!(BatchHint::DEVICE.max_instances, DEVICE_MAX_BATCH);
        assert_eq!(BatchHint::DEVICE.seconds, Some(BATCH_SECONDS));
        assert_eq!(BatchHint::cpu_threads().seconds, None);
    }

    #[test]
    fn a_set_cancel_flag_interrupts_every_engine() {
        let inst = Instance::new(
            crate::model::Params::default(),
            crate::model::Clearances::drawn(&crate::model::Params::default(), 1, 0),
            Scenario::Harmonic(Default::default()),
            crate::scenario::StepChoice::AUTO,
            1e-8,
        )
        .unwrap();
        let batch = vec![inst; 3];
        let cancel = AtomicBool::new(true);
        let count = std::sync::atomic::AtomicU64::new(0);
        let progress = |n: u64| {
            count.fetch_add(n, Ordering::Relaxed);
        };
        for e in [
            &CpuEngine::default() as &dyn Engine,
            &ReferenceEngine,
            &Bare,
        ] {
            let run = e.run_batch_until(&batch, &progress, &cancel).unwrap();
            assert!(matches!(run, BatchRun::Interrupted), "{}", e.name());
        }
        assert_eq!(count.load(Ordering::Relaxed), 0, "nothing ran");
    }
}
