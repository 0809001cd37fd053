//! [`MultiGpuEngine`]: one run's batches spread over several adapters (`--adapter all`), one
//! [`GpuEngine`] per adapter, each on its own thread.
//!
//! Which adapter runs an instance is a function of the instance alone (a hash of its
//! serialised parameters, scenario and step, see [`adapter_of`]), not of its place in a batch:
//! batches are sized from the measured throughput and differ from run to run, the instances do
//! not. With identical cards the choice does not show in the results at all; with different
//! kinds of adapter an instance's results are those of a single-adapter run on the kind it was
//! given, in every run, shard and resume alike. The split balances the instance count, not the
//! work: a slow adapter beside a fast one holds the batch up (use identical cards, or pick one).

use super::engine::{GpuConfig, GpuEngine};
use super::GpuContext;
use crate::batch::{BatchHint, BatchRun, Engine, Progress};
use crate::error::Result;
use crate::hash::fnv1a;
use crate::simulate::{Instance, Outcome};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The adapter (0 … `adapters` − 1) that runs `inst` when `adapters` share a batch: the FNV-1a
/// hash of the instance's JSON form (every field that affects its results) modulo the count.
pub fn adapter_of(inst: &Instance, adapters: usize) -> usize {
    if adapters <= 1 {
        return 0;
    }
    // Serialising plain numbers and enums does not fail; were it to, adapter 0 is as good.
    let bytes = serde_json::to_vec(inst).unwrap_or_default();
    (fnv1a(&bytes) % adapters as u64) as usize
}

/// Several GPU engines behind one [`Engine`]: each batch is split by [`adapter_of`], the parts
/// run at the same time, the outcomes return in batch order.
#[derive(Debug)]
pub struct MultiGpuEngine {
    engines: Vec<GpuEngine>,
}

impl MultiGpuEngine {
    /// One engine per context, in the given order (the index [`adapter_of`] returns).
    /// `contexts` must not be empty.
    pub fn new(contexts: Vec<Arc<GpuContext>>, config: GpuConfig) -> Self {
        assert!(
            !contexts.is_empty(),
            "a multi-adapter engine needs an adapter"
        );
        MultiGpuEngine {
            engines: contexts
                .into_iter()
                .map(|c| GpuEngine::with_context(c, config.clone()))
                .collect(),
        }
    }

    /// The engines, one per adapter, in assignment order.
    pub fn engines(&self) -> &[GpuEngine] {
        &self.engines
    }
}

impl Engine for MultiGpuEngine {
    fn name(&self) -> &'static str {
        "gpu"
    }
    fn software_adapter(&self) -> Option<String> {
        let names: Option<Vec<String>> =
            self.engines.iter().map(|e| e.software_adapter()).collect();
        names.map(|n| n.join(", "))
    }
    fn check_settings(&self) -> Result<()> {
        self.engines.iter().try_for_each(|e| e.check_settings())
    }
    fn describe(&self) -> String {
        let list: Vec<String> = self
            .engines
            .iter()
            .enumerate()
            .map(|(k, e)| {
                format!(
                    "[{k}] {} ({} clearances)",
                    e.context().describe(),
                    e.clearance_layout().map_or("?", |l| l.name())
                )
            })
            .collect();
        format!(
            "GPU RK4 (f32) on {} adapters, instances by hash: {}",
            self.engines.len(),
            list.join("; ")
        )
    }
    fn fixed_step(&self) -> bool {
        true
    }
    /// One device's batch per adapter, so that each part is as large as a lone adapter's.
    fn batch_hint(&self) -> BatchHint {
        let n = self.engines.len();
        let fill: usize = self.engines.iter().map(|e| e.lanes_to_fill()).sum();
        BatchHint {
            instance_steps: BatchHint::DEVICE.instance_steps.saturating_mul(n as u64),
            max_instances: BatchHint::DEVICE.max_instances.saturating_mul(n),
            seconds: BatchHint::DEVICE.seconds,
            min_instances: fill,
        }
    }
    /// Every adapter compiles what its part of `batch` needs.
    fn warm_up(&self, batch: &[Instance]) -> Result<()> {
        let n = self.engines.len();
        for (k, e) in self.engines.iter().enumerate() {
            let part: Vec<Instance> = batch
                .iter()
                .filter(|i| adapter_of(i, n) == k)
                .cloned()
                .collect();
            e.warm_up(&part)?;
        }
        Ok(())
    }
    /// Interrupted when any part was; the first error (in adapter order) when any failed.
    fn run_batch_until(
        &self,
        batch: &[Instance],
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<BatchRun> {
        let n = self.engines.len();
        let mut owner: Vec<usize> = Vec::with_capacity(batch.len());
        let mut parts: Vec<Vec<Instance>> = vec![Vec::new(); n];
        for inst in batch {
            let k = adapter_of(inst, n);
            owner.push(k);
            parts[k].push(inst.clone());
        }
        let runs: Vec<Result<BatchRun>> = std::thread::scope(|s| {
            let handles: Vec<_> = self
                .engines
                .iter()
                .zip(&parts)
                .map(|(e, part)| {
                    s.spawn(move || {
                        if part.is_empty() {
                            return Ok(BatchRun::Complete(Vec::new()));
                        }
                        e.run_batch_until(part, progress, cancel)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| match h.join() {
                    Ok(r) => r,
                    Err(p) => std::panic::resume_unwind(p),
                })
                .collect()
        });
        let mut outs: Vec<std::vec::IntoIter<Outcome>> = Vec::with_capacity(n);
        let mut interrupted = false;
        for run in runs {
            match run? {
                BatchRun::Complete(v) => outs.push(v.into_iter()),
                BatchRun::Interrupted => {
                    interrupted = true;
                    outs.push(Vec::new().into_iter());
                }
            }
        }
        if interrupted {
            return Ok(BatchRun::Interrupted);
        }
        Ok(BatchRun::Complete(
            owner
                .into_iter()
                .map(|k| outs[k].next().expect("one outcome per instance of a part"))
                .collect(),
        ))
    }
}
