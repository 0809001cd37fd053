//! [`GpuEngine`]: the batch engine on the GPU. Per batch: group the instances by shape, order
//! each group by predicted step count (longest first, so that instances of similar length share
//! a workgroup and the dispatches shrink as the short ones finish), split it into sub-batches
//! that fit the adapter's limits (src/gpu/dispatch.rs), run each to completion, and turn the
//! kernel's trackers into the same metrics as the CPU (src/gpu/readback.rs). An instance's
//! results depend neither on its place in the buffers nor on the other instances there.

use super::budget::{budget_chunk, default_loop_budget};
use super::buffers::BufferSet;
use super::context::{Entry, GpuContext, GpuError};
use super::layout::status;
use super::pack::{prepare, Prepared};
use super::readback::outcome;
use crate::batch::{failure, BatchHint, BatchRun, Engine, Progress};
use crate::error::Result;
use crate::model::Layout;
use crate::simulate::{Instance, Outcome};
use std::cmp::Reverse;
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// Workgroups per thread of a software rasteriser that a batch should hold at least (see
/// [`GpuEngine::lanes_to_fill`]).
const WORKGROUPS_PER_THREAD: usize = 4;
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
    /// Invocations per workgroup. Default 64.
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
            workgroup: 64,
            group_by_shape: true,
            dispatches_per_submit: 16,
            loop_budget: None,
        }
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
}

impl GpuEngine {
    /// An engine on a new context (adapter by `name`, else `WGPU_ADAPTER_NAME`, else default).
    pub fn new(name: Option<&str>) -> std::result::Result<Self, GpuError> {
        Ok(Self::with_context(
            Arc::new(GpuContext::new(name)?),
            GpuConfig::default(),
        ))
    }

    /// An engine on an existing context.
    pub fn with_context(ctx: Arc<GpuContext>, config: GpuConfig) -> Self {
        GpuEngine {
            ctx,
            config,
            buffers: Mutex::new(None),
        }
    }

    /// The context.
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Fewest instances of a batch that keep the device busy to its last dispatches. A software
    /// rasteriser (lavapipe) runs whole workgroups on each of its threads, one per core: with
    /// fewer than [`WORKGROUPS_PER_THREAD`] per thread, a batch sorted longest first ends on a
    /// few long workgroups while the other threads idle (measured on 2 cores: batches of 64–100
    /// instances ran at 1.0e6 instance-steps/s, batches of 1000 at 2.2e6). A hardware GPU holds
    /// tens of thousands of invocations in flight.
    pub fn lanes_to_fill(&self) -> usize {
        let wg = self.config.workgroup.max(1) as usize;
        if self.ctx.info.device_type == wgpu::DeviceType::Cpu {
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            threads * WORKGROUPS_PER_THREAD * wg
        } else {
            HARDWARE_LANES
        }
    }

    /// The loop-iteration budget per invocation and dispatch (see [`GpuConfig::loop_budget`]).
    pub fn loop_budget(&self) -> Option<u64> {
        self.config
            .loop_budget
            .or(default_loop_budget(self.ctx.info.device_type))
    }
}

impl Engine for GpuEngine {
    fn name(&self) -> &'static str {
        "gpu"
    }
    fn describe(&self) -> String {
        format!("GPU RK4 (f32) on {}", self.ctx.describe())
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
        // Group by stride: exact shapes, or everything padded to the largest.
        let mut groups: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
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
                let key = if self.config.group_by_shape {
                    (p.layout().rollers, p.threads())
                } else {
                    pad
                };
                groups.entry(key).or_default().push(i);
            }
        }
        // Longest first (stable: ties keep their batch order).
        for idx in groups.values_mut() {
            idx.sort_by_key(|&i| Reverse(preps[i].as_ref().map_or(0, |p| p.grid.steps)));
        }
        for ((r, t), idx) in groups {
            let pipe = self
                .ctx
                .pipeline(Entry::Step, r as u32, t as u32, self.config.workgroup)?;
            for sub in self.sub_batches(&preps, &idx, r, t)? {
                let mut taken: Vec<Prepared> = sub
                    .iter()
                    .map(|&i| preps[i].take().expect("prepared once"))
                    .collect();
                let mut refs: Vec<&mut Prepared> = taken.iter_mut().collect();
                let mut chunk =
                    self.chunk(refs.len())
                        .min(budget_chunk(self.loop_budget(), &refs, r));
                let mut watch = Watch {
                    cancel,
                    progress,
                    reported: 0,
                };
                let res = loop {
                    let run = self.run_sub(&pipe, &mut refs, r, t, chunk, &mut watch)?;
                    let Some(res) = run else {
                        return Ok(BatchRun::Interrupted);
                    };
                    if chunk == 1 || !res.iter().any(|x| x.tracker.status == status::LOOP_LIMIT) {
                        break res;
                    }
                    // The driver's loop limit cut a dispatch: repeat with half the chunk.
                    chunk /= 2;
                };
                for ((&i, p), kr) in sub.iter().zip(&taken).zip(&res) {
                    outs[i] = Some(outcome(&batch[i], p, Layout::new(r), kr));
                }
                progress((sub.len() as u64).saturating_sub(watch.reported));
            }
        }
        Ok(BatchRun::Complete(
            outs.into_iter()
                .map(|o| o.expect("every instance has an outcome"))
                .collect(),
        ))
    }
}
