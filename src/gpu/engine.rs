//! [`GpuEngine`]: the batch engine on the GPU. Per batch: group the instances by shape and by
//! the kernel features they need, order each group by predicted step count (longest first, so
//! that instances of similar length share a workgroup and the dispatches shrink as the short
//! ones finish), split it into sub-batches that fit the adapter's limits (src/gpu/dispatch.rs),
//! run each to completion (on a CPU-type adapter the groups side by side, each on a device of
//! its own), and turn the kernel's trackers into the same metrics as the CPU
//! (src/gpu/readback.rs). An instance's
//! results depend neither on its place in the buffers nor on the other instances there.

use super::budget::{budget_chunk, default_loop_budget};
use super::buffers::BufferSet;
use super::context::{Entry, GpuContext, GpuError};
use super::layout::{status, ClearanceLayout};
use super::pack::{features, prepare, Prepared};
use super::readback::outcome;
use super::shader::{KernelFeatures, ShaderShape};
use crate::batch::{failure, BatchHint, BatchRun, Engine, Progress};
use crate::error::{PrsmError, Result};
use crate::model::Layout;
use crate::simulate::{Instance, Outcome};
use std::cmp::Reverse;
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// Instances per thread of a software rasteriser that a batch should hold at least (see
/// [`GpuEngine::lanes_to_fill`]).
const INSTANCES_PER_THREAD: usize = 256;
/// Invocations per workgroup on a CPU-type adapter: one 256-bit vector of f32 lanes, the unit
/// llvmpipe/lavapipe runs a workgroup's invocations in. Workgroups that small let each dispatch
/// spread evenly over the threads as the instances of a batch finish (measured on 2 cores, the
/// Monte Carlo preset's batches: 1.93e6 instance-steps/s against 1.65e6 with 64; equal-length
/// batches run at the same speed either way).
const CPU_WORKGROUP: u32 = 8;
/// Steps of the one-instance run of each kernel variant in [`GpuEngine::warm_up`].
const WARM_UP_STEPS: u64 = 16;
/// Invocations per workgroup on a GPU.
const GPU_WORKGROUP: u32 = 64;
/// Devices of one CPU-type adapter that run a batch's kernel variants side by side (see
/// [`GpuConfig::devices`]).
const CPU_DEVICES: usize = 2;
/// Instances a hardware GPU batch should hold at least: about the invocations a large GPU
/// keeps resident (132 SMs × 2048 on an H100 is 270k; a quarter of that already hides the
/// latency of this compute-bound kernel), before the time target grows batches further.
const HARDWARE_LANES: usize = 1 << 16;

/// Tuning of the GPU engine. Every field has a working default.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuConfig {
    /// Steps per dispatch; 0 picks about [`GpuConfig::TARGET_WORK`] instance-steps per
    /// dispatch, clamped to 16..=4096. Default 0.
    pub chunk_steps: u32,
    /// Most instances in one sub-batch on top of the adapter's limits (a test knob to force
    /// splitting). Default `None`.
    pub max_batch: Option<usize>,
    /// Invocations per workgroup; 0 picks by adapter type: 8 on CPU-type adapters (one vector
    /// of lanes), 64 on GPUs. Default 0.
    pub workgroup: u32,
    /// Run each (rollers, threads) shape with its own exact strides (default true); false pads
    /// every instance to the batch's largest shape in one set of dispatches.
    pub group_by_shape: bool,
    /// Dispatches recorded per submission before waiting. Default 16.
    pub dispatches_per_submit: u32,
    /// Loop iterations one invocation may run per dispatch. Mesa's llvmpipe/lavapipe (gallivm)
    /// end every loop of a shader invocation once all loops together have iterated
    /// `LP_MAX_TGSI_LOOP_ITERATIONS` = 65535 times, silently; the chunk is sized so that a
    /// dispatch stays below this by construction (src/gpu/budget.rs). `None`: 65535 minus a
    /// margin on CPU-type adapters (the Mesa software rasterisers), unlimited elsewhere.
    /// Default `None`.
    pub loop_budget: Option<u64>,
    /// Where the kernel reads the clearances from (both variants give the same bits; they
    /// differ in speed). `None`: the environment variable `PRSM_GPU_CLEARANCES` (`private` or
    /// `coalesced`) when set, else by adapter type ([`ClearanceLayout::for_device`]: the
    /// private copy on CPU-type adapters, coalesced reads on GPUs). Default `None`.
    pub clearances: Option<ClearanceLayout>,
    /// Devices that run the kernel variants of one batch side by side (the instances that need
    /// the interference kernel beside those that do not, each variant's dispatches on its own
    /// device and thread). A software rasteriser runs one queue's dispatches one after another,
    /// each over all cores: a small group alone leaves most of them idle, beside a large one it
    /// fills the gaps. `None`: 2 on CPU-type adapters, 1 on GPUs; always 1 on the GL backend
    /// ([`GpuEngine::devices`]). Results do not depend on it. Default `None`.
    pub devices: Option<usize>,
}

impl GpuConfig {
    /// Instance-steps one automatic chunk aims at.
    pub const TARGET_WORK: u64 = 1 << 19;
}

impl Default for GpuConfig {
    fn default() -> Self {
        GpuConfig {
            chunk_steps: 0,
            max_batch: None,
            workgroup: 0,
            group_by_shape: true,
            dispatches_per_submit: 16,
            loop_budget: None,
            clearances: None,
            devices: None,
        }
    }
}

/// The clearance layout of an engine: `config` when set, else `env` (the value of
/// `PRSM_GPU_CLEARANCES`; unset or blank: not given), else the default of `device`. `Err`
/// carries an `env` that names neither layout.
fn resolve_clearances(
    config: Option<ClearanceLayout>,
    env: Option<String>,
    device: wgpu::DeviceType,
) -> std::result::Result<ClearanceLayout, String> {
    match (config, env.filter(|v| !v.trim().is_empty())) {
        (Some(l), _) => Ok(l),
        (None, Some(v)) => ClearanceLayout::parse(&v).ok_or(v),
        (None, None) => Ok(ClearanceLayout::for_device(device)),
    }
}

/// What a sub-batch run watches between submissions: the cancel flag, and the progress of its
/// instances (counted across the loop-limit retries, so that none is reported twice).
pub(super) struct Watch<'a> {
    /// Set: stop at the next submission.
    pub cancel: &'a AtomicBool,
    /// Receives the instances that finished.
    pub progress: Progress<'a>,
    /// Instances of the sub-batch reported finished so far.
    pub reported: u64,
}

/// The GPU batch engine.
#[derive(Debug)]
pub struct GpuEngine {
    pub(super) ctx: Arc<GpuContext>,
    /// Tuning.
    pub config: GpuConfig,
    pub(super) buffers: Mutex<Option<BufferSet>>,
    /// The clearance layout, resolved when the engine is created; `Err`: the value of
    /// `PRSM_GPU_CLEARANCES`, which names neither layout (an error at the first batch).
    clearances: std::result::Result<ClearanceLayout, String>,
    /// Further devices of a CPU adapter ([`GpuEngine::side_by_side`]).
    siblings: std::sync::OnceLock<Vec<GpuEngine>>,
}

impl GpuEngine {
    /// An engine on a new context (adapter by `name`, else `WGPU_ADAPTER_NAME`, else default).
    pub fn new(name: Option<&str>) -> std::result::Result<Self, GpuError> {
        Ok(Self::with_context(
            Arc::new(GpuContext::new(name)?),
            GpuConfig::default(),
        ))
    }

    /// An engine on an existing context. The clearance layout is resolved here (see
    /// [`GpuConfig::clearances`]): the config's, else `PRSM_GPU_CLEARANCES`, else the adapter's.
    pub fn with_context(ctx: Arc<GpuContext>, config: GpuConfig) -> Self {
        let env = std::env::var(ClearanceLayout::ENV).ok();
        let clearances = resolve_clearances(config.clearances, env, ctx.info.device_type);
        GpuEngine {
            ctx,
            config,
            buffers: Mutex::new(None),
            clearances,
            siblings: std::sync::OnceLock::new(),
        }
    }

    /// Where the kernel reads the clearances from. A `PRSM_GPU_CLEARANCES` that names neither
    /// layout is a user error naming the value and the choices.
    pub fn clearance_layout(&self) -> Result<ClearanceLayout> {
        self.clearances.clone().map_err(|v| {
            let names: Vec<&str> = ClearanceLayout::ALL.iter().map(|l| l.name()).collect();
            PrsmError::invalid(
                ClearanceLayout::ENV,
                format!("must be {} (or unset)", names.join(" or ")),
                v,
            )
        })
    }

    /// The kernel variant for strides (r, t) with `features`.
    pub(super) fn shape(
        &self,
        r: usize,
        t: usize,
        features: KernelFeatures,
    ) -> Result<ShaderShape> {
        Ok(ShaderShape {
            rollers: r as u32,
            threads: t as u32,
            workgroup: self.workgroup(),
            clearances: self.clearance_layout()?,
            features,
        })
    }

    /// The context.
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Fewest instances of a batch that keep the device busy to its last dispatches. A software
    /// rasteriser (lavapipe) runs whole workgroups on each of its threads, one per core: with
    /// fewer than [`INSTANCES_PER_THREAD`] per thread, a batch sorted longest first ends on a
    /// few long instances while the other threads idle (measured on 2 cores: batches of 64–100
    /// instances ran at 1.0e6 instance-steps/s, batches of 1000 at 2.2e6). A hardware GPU holds
    /// tens of thousands of invocations in flight.
    pub fn lanes_to_fill(&self) -> usize {
        if self.is_cpu_adapter() {
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            threads * INSTANCES_PER_THREAD
        } else {
            HARDWARE_LANES
        }
    }

    fn is_cpu_adapter(&self) -> bool {
        self.ctx.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Invocations per workgroup (see [`GpuConfig::workgroup`]).
    pub fn workgroup(&self) -> u32 {
        match self.config.workgroup {
            0 if self.is_cpu_adapter() => CPU_WORKGROUP,
            0 => GPU_WORKGROUP,
            n => n,
        }
    }

    /// Devices that run a batch's kernel variants side by side (see [`GpuConfig::devices`]).
    /// Always 1 on the GL backend: its devices of one adapter share the adapter's one GL
    /// context behind a lock, and a second device waits on it (wgpu-hal gives up after a
    /// second: "Could not lock adapter context").
    pub fn devices(&self) -> usize {
        if self.ctx.info.backend == wgpu::Backend::Gl {
            return 1;
        }
        self.config
            .devices
            .unwrap_or(if self.is_cpu_adapter() {
                CPU_DEVICES
            } else {
                1
            })
            .max(1)
    }

    /// The loop-iteration budget per invocation and dispatch (see [`GpuConfig::loop_budget`]).
    pub fn loop_budget(&self) -> Option<u64> {
        self.config
            .loop_budget
            .or(default_loop_budget(self.ctx.info.device_type))
    }
}

/// A kernel variant: roller and thread strides, features.
type GroupKey = (usize, usize, KernelFeatures);

/// Outcomes by batch position, or `None` when the run was cancelled.
type Placed = Option<Vec<(usize, Outcome)>>;

/// One kernel variant's instances of a batch: strides, features, batch indices, prepared.
struct GroupJob {
    r: usize,
    t: usize,
    needs: KernelFeatures,
    idx: Vec<usize>,
    /// Prepared instances in `idx` order (each taken once, by its sub-batch).
    preps: Vec<Option<Prepared>>,
}

impl GroupJob {
    fn work(&self) -> u64 {
        self.preps.iter().flatten().map(|p| p.expected_steps).sum()
    }
}

impl GpuEngine {
    /// The batch positions of `preps` by kernel variant: by stride (exact shapes, or everything
    /// padded to the largest) and by the kernel features an instance needs, so that an instance
    /// with interference (or probes) does not make the others of its batch run the longer
    /// kernel.
    fn groups(&self, preps: &[Option<Prepared>]) -> BTreeMap<GroupKey, Vec<usize>> {
        let mut groups: BTreeMap<GroupKey, Vec<usize>> = BTreeMap::new();
        let pad = (
            preps
                .iter()
                .flatten()
                .map(|p| p.layout().rollers)
                .max()
                .unwrap_or(1),
            preps
                .iter()
                .flatten()
                .map(|p| p.threads())
                .max()
                .unwrap_or(1),
        );
        for (i, p) in preps.iter().enumerate() {
            if let Some(p) = p {
                let (r, t) = if self.config.group_by_shape {
                    (p.layout().rollers, p.threads())
                } else {
                    pad
                };
                groups
                    .entry((r, t, features(std::iter::once(p))))
                    .or_default()
                    .push(i);
            }
        }
        groups
    }

    /// The engines that run a batch's `groups` side by side: this one and, with more than one
    /// group, up to [`GpuEngine::devices`] − 1 more on further devices of the same adapter
    /// (created on first use; one that cannot be created is done without).
    fn side_by_side(&self, groups: usize) -> Vec<&GpuEngine> {
        let mut v = vec![self];
        let extra = self.devices().min(groups).saturating_sub(1);
        if extra > 0 {
            let more = self.siblings.get_or_init(|| {
                let config = GpuConfig {
                    devices: Some(1),
                    ..self.config.clone()
                };
                (1..self.devices())
                    .filter_map(|_| GpuContext::on(self.ctx.adapter.clone()).ok())
                    .map(|c| GpuEngine::with_context(Arc::new(c), config.clone()))
                    .collect()
            });
            v.extend(more.iter().take(extra));
        }
        v
    }

    /// Runs `jobs` one after another; `None` when cancelled.
    fn run_groups(
        &self,
        batch: &[Instance],
        jobs: Vec<GroupJob>,
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<Placed> {
        let mut out = Vec::new();
        for job in jobs {
            let GroupJob {
                r,
                t,
                needs,
                idx,
                mut preps,
            } = job;
            // The kernel leaves out what no instance of the group needs (KernelFeatures).
            let shape = self.shape(r, t, needs)?;
            let pipe = self.ctx.pipeline(Entry::Step, shape)?;
            let local: Vec<usize> = (0..preps.len()).collect();
            for sub in self.sub_batches(&preps, &local, r, t)? {
                let mut taken: Vec<Prepared> = sub
                    .iter()
                    .map(|&i| preps[i].take().expect("prepared once"))
                    .collect();
                let mut refs: Vec<&mut Prepared> = taken.iter_mut().collect();
                let mut chunk =
                    self.chunk(refs.len())
                        .min(budget_chunk(self.loop_budget(), &refs, &shape));
                let mut watch = Watch {
                    cancel,
                    progress,
                    reported: 0,
                };
                let res = loop {
                    let run = self.run_sub(&pipe, &mut refs, r, t, chunk, &mut watch)?;
                    let Some(res) = run else {
                        return Ok(None);
                    };
                    if chunk == 1 || !res.iter().any(|x| x.tracker.status == status::LOOP_LIMIT) {
                        break res;
                    }
                    // The driver's loop limit cut a dispatch: repeat with half the chunk.
                    chunk /= 2;
                };
                for ((&l, p), kr) in sub.iter().zip(&taken).zip(&res) {
                    let i = idx[l];
                    out.push((i, outcome(&batch[i], p, Layout::new(r), kr)));
                }
                progress((sub.len() as u64).saturating_sub(watch.reported));
            }
        }
        Ok(Some(out))
    }
}

impl Engine for GpuEngine {
    fn name(&self) -> &'static str {
        "gpu"
    }
    fn software_adapter(&self) -> Option<String> {
        self.is_cpu_adapter().then(|| self.ctx.info.name.clone())
    }
    fn check_settings(&self) -> Result<()> {
        self.clearance_layout().map(|_| ())
    }
    fn describe(&self) -> String {
        let layout = match &self.clearances {
            Ok(l) => format!("{l} clearances"),
            Err(v) => format!("invalid {}={v}", ClearanceLayout::ENV),
        };
        format!("GPU RK4 (f32, {layout}) on {}", self.ctx.describe())
    }
    /// RK4 on the instance's grid: a `diverged` instance may be cured at dt/2.
    fn fixed_step(&self) -> bool {
        true
    }
    /// One device runs the whole batch: large batches keep its lanes busy, at least
    /// [`GpuEngine::lanes_to_fill`] instances each.
    fn batch_hint(&self) -> BatchHint {
        BatchHint::device(self.lanes_to_fill())
    }
    /// Compiles, on every device a batch may use, each kernel variant `batch` needs, and runs
    /// it once for [`WARM_UP_STEPS`] steps of one of its instances: the driver compiles a
    /// pipeline to machine code at its first dispatch (seconds on lavapipe).
    fn warm_up(&self, batch: &[Instance]) -> Result<()> {
        let mut preps: Vec<Option<Prepared>> = batch.iter().map(|i| prepare(i).ok()).collect();
        let engines = self.side_by_side(self.devices());
        for ((r, t, needs), idx) in self.groups(&preps) {
            let Some(mut p) = preps[idx[0]].take() else {
                continue;
            };
            // Cut short: its results are dropped.
            p.grid.steps = p.grid.steps.min(WARM_UP_STEPS);
            p.gpu.steps = p.grid.steps as u32;
            for e in &engines {
                let pipe = e.ctx.pipeline(Entry::Step, e.shape(r, t, needs)?)?;
                let mut watch = Watch {
                    cancel: &crate::batch::NEVER,
                    progress: &|_| {},
                    reported: 0,
                };
                e.run_sub(&pipe, &mut [&mut p], r, t, WARM_UP_STEPS as u32, &mut watch)?;
            }
        }
        Ok(())
    }
    /// Looks at `cancel` between submissions (each kept under about a quarter of a second);
    /// reports progress as instances finish, not only per sub-batch.
    fn run_batch_until(
        &self,
        batch: &[Instance],
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<BatchRun> {
        let mut outs: Vec<Option<Outcome>> = vec![None; batch.len()];
        let mut preps: Vec<Option<Prepared>> = Vec::with_capacity(batch.len());
        for (i, inst) in batch.iter().enumerate() {
            match prepare(inst) {
                Ok(p) => preps.push(Some(p)),
                Err(e) => {
                    outs[i] = Some(failure(inst, e)?);
                    progress(1);
                    preps.push(None);
                }
            }
        }
        let mut groups = self.groups(&preps);
        // Longest first (stable: ties keep their batch order).
        for idx in groups.values_mut() {
            idx.sort_by_key(|&i| Reverse(preps[i].as_ref().map_or(0, |p| p.expected_steps)));
        }
        // Every group with its prepared instances, largest predicted work first.
        let mut jobs: Vec<GroupJob> = groups
            .into_iter()
            .map(|((r, t, needs), idx)| {
                let preps = idx.iter().map(|&i| preps[i].take()).collect();
                GroupJob {
                    r,
                    t,
                    needs,
                    idx,
                    preps,
                }
            })
            .collect();
        jobs.sort_by_key(|j| Reverse(j.work()));
        let engines = self.side_by_side(jobs.len());
        // Greedy: each group to the engine with the least predicted work so far.
        let mut load = vec![0u64; engines.len()];
        let mut lists: Vec<Vec<GroupJob>> = (0..engines.len()).map(|_| Vec::new()).collect();
        for j in jobs {
            let e = (0..load.len()).min_by_key(|&e| load[e]).unwrap_or(0);
            load[e] += j.work();
            lists[e].push(j);
        }
        let results: Vec<Result<Placed>> = if lists.len() == 1 {
            let l = lists.pop().unwrap_or_default();
            vec![self.run_groups(batch, l, progress, cancel)]
        } else {
            std::thread::scope(|sc| {
                let handles: Vec<_> = engines
                    .iter()
                    .zip(lists)
                    .map(|(e, l)| sc.spawn(move || e.run_groups(batch, l, progress, cancel)))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("a group thread does not panic"))
                    .collect()
            })
        };
        let mut interrupted = false;
        for r in results {
            match r? {
                Some(v) => {
                    for (i, o) in v {
                        outs[i] = Some(o);
                    }
                }
                None => interrupted = true,
            }
        }
        if interrupted {
            return Ok(BatchRun::Interrupted);
        }
        Ok(BatchRun::Complete(
            outs.into_iter()
                .map(|o| o.expect("every instance has an outcome"))
                .collect(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgpu::DeviceType;

    #[test]
    fn clearance_layout_resolution() {
        let (p, c) = (ClearanceLayout::Private, ClearanceLayout::Coalesced);
        // By adapter type.
        assert_eq!(resolve_clearances(None, None, DeviceType::Cpu), Ok(p));
        for d in [
            DeviceType::DiscreteGpu,
            DeviceType::IntegratedGpu,
            DeviceType::VirtualGpu,
            DeviceType::Other,
        ] {
            assert_eq!(resolve_clearances(None, None, d), Ok(c), "{d:?}");
        }
        // The environment over the adapter, case and blanks ignored; blank is unset.
        let env = |s: &str| Some(s.to_string());
        assert_eq!(
            resolve_clearances(None, env(" Coalesced "), DeviceType::Cpu),
            Ok(c)
        );
        assert_eq!(
            resolve_clearances(None, env("private"), DeviceType::DiscreteGpu),
            Ok(p)
        );
        assert_eq!(resolve_clearances(None, env(" "), DeviceType::Cpu), Ok(p));
        // The config over both, even over a bad environment value.
        assert_eq!(
            resolve_clearances(Some(c), env("private"), DeviceType::Cpu),
            Ok(c)
        );
        assert_eq!(
            resolve_clearances(Some(p), env("shared"), DeviceType::Cpu),
            Ok(p)
        );
        // A bad value is kept for the error message.
        assert_eq!(
            resolve_clearances(None, env("shared"), DeviceType::Cpu),
            Err("shared".to_string())
        );
    }

    #[test]
    fn layout_names_round_trip() {
        for l in ClearanceLayout::ALL {
            assert_eq!(ClearanceLayout::parse(l.name()), Some(l));
            assert_eq!(l.to_string(), l.name());
        }
        assert_eq!(ClearanceLayout::parse("registers"), None);
    }
}
