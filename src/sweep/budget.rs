//! The memory and batch-size budget of a run: how large a batch may be, and what the run
//! will hold in memory, estimated before anything runs.

use super::axes::AxisValues;
use super::expand::{Plan, PlanCheck};
use crate::batch::Engine;
use crate::output::csv::metric_names;
use crate::output::tables;

/// Memory one batch may hold (instances and outcomes with their probe series), bytes.
const BATCH_MEMORY: u64 = 512 << 20;
/// Memory of the program itself, counted in the estimate, bytes.
const BASE_MEMORY: u64 = 64 << 20;

/// Bytes one instance and its outcome hold while a batch is in flight.
fn instance_bytes(plan: &Plan) -> u64 {
    let m = &plan.base.model;
    let (rollers, threads) = (u64::from(m.rollers), u64::from(m.threads));
    let mut max_rt = rollers * threads;
    for a in &plan.axes {
        if let AxisValues::Grid(v) = &a.values {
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

/// `b` bytes in GiB, for messages.
pub(super) fn gib(b: u64) -> String {
    format!("{:.2} GiB", b as f64 / (1u64 << 30) as f64)
}

/// The default batch size for `engine` and this plan's work per instance.
pub fn default_batch_size(plan: &Plan, check: &PlanCheck, engine: &dyn Engine) -> usize {
    let threads = rayon::current_num_threads().max(1) as u64;
    let mean_steps = (check.instance_steps / plan.total.max(1)).max(1);
    let hint = engine.batch_hint();
    let (target, cap) = (hint.instance_steps, hint.max_instances);
    let by_work = (target / mean_steps).clamp((4 * threads).min(cap as u64), cap as u64);
    let by_memory = (BATCH_MEMORY / instance_bytes(plan)).max(1);
    by_work.min(by_memory) as usize
}
