//! The memory, disk and batch-size budget of a run: how large a batch may be, what the run
//! (one shard of it) will hold in memory and write as probes, estimated before anything runs.
//!
//! A batch's probe rows are formatted in memory and written when the batch commits
//! ([`crate::output::csv::Appender`]), and the stop flag is read between batches: so the probe
//! text of one batch is bounded ([`PROBE_BATCH_BYTES`]), which bounds both the memory it takes
//! and how long a Ctrl-C waits for the write.

use super::axes::AxisValues;
use super::expand::{Plan, PlanCheck};
use crate::batch::Engine;
use crate::metric::names as metric_names;
use crate::output::tables;

/// Memory one batch may hold (instances and outcomes with their probe series), bytes.
const BATCH_MEMORY: u64 = 512 << 20;
/// Memory of the program itself, counted in the estimate, bytes.
const BASE_MEMORY: u64 = 64 << 20;
/// Most probes.csv text one batch may hold, bytes: it is formatted in memory and written at the
/// batch's commit, which at ~100 MB/s takes well under the second a Ctrl-C may wait.
pub const PROBE_BATCH_BYTES: u64 = 32 << 20;
/// Most probes.csv a run (or one shard) may write unless `prsm run --probe-limit` raises it,
/// bytes (2 GiB): a probe study past it is almost always probe_samples or the instance count
/// mistyped, and would fill a disk before anyone looks.
pub const PROBE_OUTPUT_LIMIT: u64 = 2 << 30;
/// Longest text of one number in the CSV files (`-1.2345678901234567e-308`), bytes.
const NUMBER_BYTES: u64 = 24;

/// Bytes one instance's rows take in probes.csv (`instance,t,channel,value`, one row per sample
/// and channel; an upper bound: every number at its longest); 0 without probes.
pub fn probe_bytes_per_instance(plan: &Plan) -> u64 {
    let channels = &plan.base.probes;
    if channels.is_empty() {
        return 0;
    }
    let id = plan.total.max(1).ilog10() as u64 + 1;
    let rows: u64 = channels
        .iter()
        .map(|c| id + NUMBER_BYTES + c.name().len() as u64 + NUMBER_BYTES + 4)
        .sum();
    u64::from(plan.base.probe_samples).saturating_mul(rows)
}

/// Estimated size of the probes.csv a run of `instances` instances of `plan` writes, bytes.
pub fn probe_output_estimate(plan: &Plan, instances: u64) -> u64 {
    probe_bytes_per_instance(plan).saturating_mul(instances)
}

/// Most instances one batch may hold for its probe text to stay within [`PROBE_BATCH_BYTES`]
/// (at least 1; no bound without probes).
pub(super) fn probe_batch_cap(plan: &Plan) -> u64 {
    match probe_bytes_per_instance(plan) {
        0 => u64::MAX,
        b => (PROBE_BATCH_BYTES / b).max(1),
    }
}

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

/// Estimated peak memory of a run of `instances` instances of `plan` (the whole sweep, or the
/// instances of one shard) with batches of `batch`, bytes: the program, one batch in flight
/// with its probe text, and the statistics (8 bytes per instance and metric, doubled for
/// growth, plus one key per cell and, for the error ratio, one per error-free instance).
pub fn memory_estimate(plan: &Plan, batch: usize, instances: u64) -> u64 {
    let metrics = metric_names(plan.base.scenario).len() as u64;
    let key = 64 + 32 * plan.axes.len() as u64;
    let instances = instances.min(plan.total);
    let stats = instances.saturating_mul(metrics * 16);
    // A shard touches at most one cell per instance it runs.
    let cells = plan
        .cells
        .min(instances.max(1))
        .saturating_mul(key + metrics * 200);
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
        (instances / n.max(1)).saturating_mul(key + 16)
    } else {
        0
    };
    let per_instance = 2 * instance_bytes(plan) + probe_bytes_per_instance(plan);
    // An error-free point runs once; its other draws are copies of the outcome, all held until
    // they are written (each with its probe series).
    let copies = if may_copy(plan) {
        (batch as u64)
            .saturating_mul(plan.draws - 1)
            .min(instances)
            .saturating_mul(instance_bytes(plan))
    } else {
        0
    };
    BASE_MEMORY
        .saturating_add((batch as u64).saturating_mul(per_instance))
        .saturating_add(copies)
        .saturating_add(stats)
        .saturating_add(cells)
        .saturating_add(ratio)
}

/// Whether some point of `plan` may run once for all its draws (S_d = 0 somewhere, or measured
/// clearances), its other draws copies ([`super::schedule`]).
fn may_copy(plan: &Plan) -> bool {
    plan.draws > 1
        && (plan.base.clearances_file.is_some()
            || plan.base.model.error_sd == 0.0
            || plan.axes.iter().any(|a| a.key.name == tables::ERROR_AXIS))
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
    by_work.min(by_memory).min(probe_batch_cap(plan)) as usize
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
/// with a time target, batches sized as the run goes (see [`BatchClock`]). Either way a batch
/// holds at most [`PROBE_BATCH_BYTES`] of probe text, so that a Ctrl-C stays prompt.
pub fn batching(
    plan: &Plan,
    check: &PlanCheck,
    engine: &dyn Engine,
    explicit: Option<usize>,
) -> Batching {
    if let Some(n) = explicit {
        return Batching::Fixed((n as u64).min(probe_batch_cap(plan)) as usize);
    }
    let hint = engine.batch_hint();
    match hint.seconds {
        None => Batching::Fixed(default_batch_size(plan, check, engine)),
        Some(seconds) => Batching::Timed {
            seconds,
            first_steps: hint.instance_steps,
            max_instances: (BATCH_MEMORY / instance_bytes(plan))
                .min(probe_batch_cap(plan))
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
    use crate::batch::CpuEngine;
    use crate::spec::Spec;
    use std::path::Path;

    fn plan(text: &str) -> Plan {
        Plan::new(&Spec::parse(text, "t", Path::new(".")).unwrap()).unwrap()
    }

    /// The issue's probe study: 100 instances, 8 channels, 65,536 samples.
    const PROBE_STUDY: &str = r#"
scenario = "harmonic"
[output]
probes = ["nut_displacement", "nut_velocity", "friction_force", "screw_speed", "input_torque", "contact_force_sr", "contact_force_rn", "energy_residual"]
probe_samples = 65536
[sweep]
draws = 100
"#;

    #[test]
    fn memory_estimate_counted_the_whole_sweep_for_one_shard() {
        // 1e9 instances; a 1000-instance shard holds the statistics of its own 1000 only.
        let p = plan("scenario = \"harmonic\"\n[sweep]\ndraws = 1000000000\n");
        let shard = memory_estimate(&p, 1000, 1000);
        let whole = memory_estimate(&p, 1000, p.total);
        assert!(shard < BASE_MEMORY + (64 << 20), "{}", gib(shard));
        assert!(whole > 100 * shard, "{} vs {}", gib(whole), gib(shard));
        // A 10-instance shard is smaller still.
        assert!(memory_estimate(&p, 10, 10) <= shard);
    }

    #[test]
    fn probe_output_is_estimated_from_the_instances_run() {
        let p = plan(PROBE_STUDY);
        let per = probe_bytes_per_instance(&p);
        // 8 × 65,536 rows of `id,t,channel,value`: the 3.08 GB the issue measured for 100
        // instances is 58.7 bytes a row; the bound writes every number at its longest.
        let rows = 8 * 65_536;
        assert!(per >= rows * 58 && per <= rows * 80, "{per}");
        assert_eq!(probe_output_estimate(&p, 100), 100 * per);
        assert!(probe_output_estimate(&p, 100) > PROBE_OUTPUT_LIMIT);
        assert_eq!(
            probe_output_estimate(&plan(PROBE_STUDY.split("[output]").next().unwrap()), 100),
            0
        );
        // The memory estimate holds a batch's probe text.
        assert!(memory_estimate(&p, 100, 100) > 100 * per);
    }

    #[test]
    fn a_batch_of_probe_rows_was_unbounded_so_ctrl_c_waited_for_gigabytes() {
        let p = plan(PROBE_STUDY);
        let check = p.check().unwrap();
        let engine = CpuEngine::default();
        let per = probe_bytes_per_instance(&p);
        for explicit in [None, Some(100)] {
            let b = batching(&p, &check, &engine, explicit).max_instances() as u64;
            // One instance's 37 MB is past the bound alone: it goes by itself.
            assert!(b == 1 || b * per <= PROBE_BATCH_BYTES, "{explicit:?}: {b}");
            assert!(b < 100, "{explicit:?}: {b}");
        }
        let small = plan(&PROBE_STUDY.replace("probe_samples = 65536", "probe_samples = 4096"));
        let check = small.check().unwrap();
        let per = probe_bytes_per_instance(&small);
        let b = batching(&small, &check, &engine, Some(100)).max_instances() as u64;
        assert!(b > 1 && b * per <= PROBE_BATCH_BYTES, "{b} × {per}");
        // Without probes an explicit size stays as given.
        let bare = plan("scenario = \"harmonic\"\n[sweep]\ndraws = 100\n");
        let check = bare.check().unwrap();
        assert_eq!(
            batching(&bare, &check, &engine, Some(100)).max_instances(),
            100
        );
    }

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
