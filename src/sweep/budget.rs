//! The memory and batch-size budget of a run: how large a batch may be, and what the run
//! will hold in memory, estimated before anything runs.

use super::axes::AxisValues;
use super::expand::{Plan, PlanCheck};
use crate::batch::Engine;
use crate::metric::names as metric_names;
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
    let speed = matches!(plan.base.scenario, crate::scenario::ScenarioKind::Speed) as u64;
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

/// Most a timed batch's work may grow or shrink from one batch to the next: a batch slowed by
/// a one-off cost (the first one compiles the kernel) or sped up by luck does not swing the
/// next one far.
const TIMED_STEP_RATIO: f64 = 4.0;

/// How a run cuts its instances into batches (the unit of flushing, resuming and stopping).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Batching {
    /// Every batch holds this many instances (the last one what is left).
    Fixed(usize),
    /// Batches of about `seconds` of work each, sized from every instance's predicted step
    /// count and the throughput measured on the batches so far.
    Timed {
        /// Wall time one batch aims at, s.
        seconds: f64,
        /// Instance-steps of the first batch, before any throughput is known.
        first_steps: u64,
        /// Most instances per batch (the engine's limit and the memory budget).
        max_instances: usize,
        /// Fewest instances per batch, unless fewer are left: what fills the engine's lanes
        /// ([`crate::batch::BatchHint::min_instances`]).
        min_instances: usize,
    },
}

impl Batching {
    /// Most instances one batch may hold.
    pub fn max_instances(&self) -> usize {
        match *self {
            Batching::Fixed(n) => n,
            Batching::Timed { max_instances, .. } => max_instances,
        }
    }
}

/// How `engine` batches this plan: `explicit` instances per batch when given (`--batch-size`),
/// else the engine's hint ([`crate::batch::BatchHint`]): fixed batches of its work target, or,
/// with a time target, batches sized as the run goes (see [`BatchClock`]).
pub fn batching(
    plan: &Plan,
    check: &PlanCheck,
    engine: &dyn Engine,
    explicit: Option<usize>,
) -> Batching {
    if let Some(n) = explicit {
        return Batching::Fixed(n);
    }
    let hint = engine.batch_hint();
    match hint.seconds {
        None => Batching::Fixed(default_batch_size(plan, check, engine)),
        Some(seconds) => Batching::Timed {
            seconds,
            first_steps: hint.instance_steps,
            max_instances: (BATCH_MEMORY / instance_bytes(plan))
                .clamp(1, hint.max_instances.max(1) as u64) as usize,
            min_instances: hint.min_instances.max(1),
        },
    }
}

/// The work the next batch of a timed run should hold, from the throughput of the last one.
#[derive(Debug, Clone)]
pub struct BatchClock {
    batching: Batching,
    /// Instance-steps the next batch aims at.
    target_steps: u64,
}

impl BatchClock {
    /// The clock of a run batched by `batching`.
    pub fn new(batching: Batching) -> Self {
        let target_steps = match batching {
            Batching::Fixed(_) => 0,
            Batching::Timed { first_steps, .. } => first_steps.max(1),
        };
        BatchClock {
            batching,
            target_steps,
        }
    }

    /// How many of the upcoming instances, whose predicted step counts `steps` yields in
    /// order, the next batch takes (at least one when any is left).
    pub fn take(&self, steps: impl IntoIterator<Item = u64>) -> usize {
        let (mut n, mut work) = (0usize, 0u64);
        for s in steps {
            if self.full(n, work) {
                break;
            }
            n += 1;
            work = work.saturating_add(s.max(1));
        }
        n
    }

    /// How far ahead of the first instance not yet run a round looks for cells to check: one
    /// batch's most instances.
    pub fn window(&self) -> usize {
        self.batching.max_instances().max(1)
    }

    /// Instances that fill the engine's lanes (timed batches; 0 for fixed ones, whose size is
    /// the user's or the CPU engine's and holds no speculative runs).
    pub fn lanes_to_fill(&self) -> usize {
        match self.batching {
            Batching::Fixed(_) => 0,
            Batching::Timed {
                min_instances,
                max_instances,
                ..
            } => min_instances.min(max_instances),
        }
    }

    /// Whether a batch of `n` instances of `work` predicted instance-steps is full.
    pub fn full(&self, n: usize, work: u64) -> bool {
        match self.batching {
            Batching::Fixed(k) => n >= k.max(1),
            Batching::Timed {
                max_instances,
                min_instances,
                ..
            } => {
                let max = max_instances.max(1);
                n >= max || (n >= min_instances.min(max) && work >= self.target_steps)
            }
        }
    }

    /// A batch of `steps` predicted instance-steps took `seconds`: aim the next one at the time
    /// target at this throughput.
    pub fn observe(&mut self, steps: u64, seconds: f64) {
        if let Batching::Timed { seconds: aim, .. } = self.batching {
            let rate = steps as f64 / seconds.max(1e-6);
            let last = self.target_steps as f64;
            let next = (rate * aim).clamp(last / TIMED_STEP_RATIO, last * TIMED_STEP_RATIO);
            self.target_steps = (next as u64).max(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One 64-lane workgroup at least.
    const MIN: usize = 64;
    const TIMED: Batching = Batching::Timed {
        seconds: 1.0,
        first_steps: 1000,
        max_instances: 500,
        min_instances: MIN,
    };

    #[test]
    fn fixed_batches_take_their_size() {
        let c = BatchClock::new(Batching::Fixed(3));
        assert_eq!(c.take([5, 5, 5, 5, 5]), 3);
        assert_eq!(c.take([5, 5]), 2);
    }

    #[test]
    fn timed_batches_follow_the_measured_throughput() {
        let mut c = BatchClock::new(TIMED);
        // 1000 steps, but at least one workgroup's worth of instances.
        assert_eq!(c.take(std::iter::repeat(10)), MIN.max(100));
        assert_eq!(c.take(std::iter::repeat(100)), MIN);
        assert_eq!(c.take([7; 3]), 3, "what is left");
        // 1000 steps in 0.1 s: 10,000 steps/s, but at most 4x the last target.
        c.observe(1000, 0.1);
        assert_eq!(c.take(std::iter::repeat(10)), 400);
        c.observe(4000, 0.1);
        assert_eq!(c.take(std::iter::repeat(10)), 500, "at most max_instances");
        // Slow now: 1,000 steps/s, at most a quarter of the last target (16,000).
        c.observe(1000, 1.0);
        assert_eq!(c.take(std::iter::repeat(10)), 400);
    }
}
