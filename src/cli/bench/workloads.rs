//! The workloads of `prsm bench`: what each runs and how it is timed.

use super::Args;
use prsm::batch::Engine;
use prsm::model::{Clearances, Params};
use prsm::peak::flops_per_step;
use prsm::scenario::{HarmonicCase, Scenario, StepChoice};
use prsm::simulate::Instance;
use std::time::Instant;

/// What one timed run of a workload on an engine did.
pub struct Measured {
    /// Instances run.
    pub instances: usize,
    /// Steps per instance (the longest, where they differ).
    pub steps_per_instance: u64,
    /// Instance-steps done (sum over the instances of the steps each took).
    pub instance_steps: u64,
    /// Wall time of the timed run, s.
    pub wall_s: f64,
    /// Instances that ended with status ok.
    pub ok: usize,
    /// Spare rungs started on idle lanes and used by their ladders (workloads run through the
    /// sweep's stream; `None` for one batch, which has no ladders).
    pub spares: Option<prsm::sweep::schedule::SpareCount>,
}

/// Runs a workload on an engine, at most `max_instances` instances of it (what the slow
/// reference backend is limited to), warm-up excluded from the timing.
pub type RunWorkload = Box<dyn Fn(&dyn Engine, usize) -> anyhow::Result<Measured>>;

/// One workload of the bench: adding one is building one of these in [`workloads`].
pub struct Workload {
    /// Short name (`uniform`), the key of its rows in `--json`.
    pub name: &'static str,
    /// One line saying what it runs.
    pub description: String,
    /// Rollers of its model (for the flank count).
    pub rollers: u64,
    /// Threads per roller of its model.
    pub threads: u64,
    /// Flops per instance-step of its model (docs/performance.md).
    pub flops_per_step: u64,
    /// Runs it.
    pub run: RunWorkload,
}

impl Workload {
    /// Flank evaluations of one instance-step: one per thread, interface (screw–roller,
    /// roller–nut), roller and RK4 stage (the far flanks of interference not counted).
    pub fn flank_evaluations_per_step(&self) -> u64 {
        prsm::peak::flops::STAGES * 2 * self.rollers * self.threads
    }
}

/// The instances of the uniform workload: `n` draws of the default model, harmonic at the
/// default 16 kN and 200 Hz, `steps` rounded up to whole periods (at least two).
fn uniform_batch(n: usize, steps: u64) -> anyhow::Result<Vec<Instance>> {
    let params = Params::default();
    let probe = Instance::new(
        params.clone(),
        Clearances::drawn(&params, 1, 0),
        Scenario::Harmonic(HarmonicCase::default()),
        StepChoice::AUTO,
        1e-8,
    )?;
    let m = probe.grid()?.period_steps.max(1);
    let cycles = steps.div_ceil(m).max(2) as u32;
    let h = HarmonicCase {
        settle_cycles: Some(cycles - 1),
        measure_cycles: 1,
        ..HarmonicCase::default()
    };
    (0..n as u64)
        .map(|draw| {
            Instance::new(
                params.clone(),
                Clearances::drawn(&params, 1, draw),
                Scenario::Harmonic(h.clone()),
                StepChoice::AUTO,
                1e-8,
            )
            .map_err(Into::into)
        })
        .collect()
}

/// Times `batch` (its first `max_instances`) on `engine` after a one-instance warm-up (pipelines
/// compile and buffers are allocated outside the timed run).
fn time_batch(
    engine: &dyn Engine,
    batch: &[Instance],
    max_instances: usize,
) -> anyhow::Result<Measured> {
    let sub = &batch[..max_instances.clamp(1, batch.len())];
    engine.run_batch(&sub[..1], &|_| {})?;
    let t0 = Instant::now();
    let out = engine.run_batch(sub, &|_| {})?;
    let wall_s = t0.elapsed().as_secs_f64();
    let steps_per_instance = sub
        .iter()
        .map(|i| i.grid().map(|g| g.steps))
        .try_fold(0, |m, s| s.map(|s| m.max(s)))?;
    Ok(Measured {
        instances: sub.len(),
        steps_per_instance,
        instance_steps: out.iter().map(|o| o.metrics.steps).sum(),
        wall_s,
        ok: out
            .iter()
            .filter(|o| o.metrics.status == prsm::observe::Status::Ok)
            .count(),
        spares: None,
    })
}

/// The uniform workload: every instance of the same length.
fn uniform(a: &Args) -> anyhow::Result<(Workload, serde_json::Value)> {
    let batch = uniform_batch(a.instances, a.steps)?;
    let grid = batch[0].grid()?;
    let p = &batch[0].params;
    let (rollers, threads) = (p.rollers as u64, p.threads as u64);
    let flops = flops_per_step(rollers, threads);
    // The `workload` object of `--json`, as before there were several.
    let json = serde_json::json!({
        "scenario": "harmonic", "frequency_hz": 200.0, "load_amplitude_n": 16000.0,
        "rollers": rollers, "threads": threads, "dt_s": grid.dt,
        "steps_per_instance": grid.steps, "nominal_flops_per_step": flops,
    });
    let description = format!(
        "harmonic 200 Hz, 16 kN, default model ({rollers} rollers x {threads} threads), {} steps per instance at dt {}",
        grid.steps,
        prsm::format::quantity("dt", grid.dt)
    );
    Ok((
        Workload {
            name: "uniform",
            description,
            rollers,
            threads,
            flops_per_step: flops,
            run: Box::new(move |e, max| time_batch(e, &batch, max)),
        },
        json,
    ))
}

/// The heterogeneous workload: the shipped Monte Carlo preset (`sweeps/montecarlo.toml`,
/// 100–1000 Hz, 2–16 kN, instances 14-fold apart in length) with `--instances` samples, run
/// the way `prsm run` runs it: the engine's own batching through the sweep's stream, with the
/// error check and the refinements. Its instance-steps are every run's, checks included.
fn heterogeneous(a: &Args) -> anyhow::Result<Workload> {
    let plan = prsm::sweep::workload::montecarlo(a.instances as u64)?;
    let m = &plan.base.model;
    let (rollers, threads) = (u64::from(m.rollers), u64::from(m.threads));
    Ok(Workload {
        name: "heterogeneous",
        description: format!(
            "sweeps/montecarlo.toml with {} samples (100-1000 Hz, 2-16 kN, lhs), run as `prsm run` runs it (error check and refinements included)",
            a.instances
        ),
        rollers,
        threads,
        flops_per_step: flops_per_step(rollers, threads),
        run: Box::new(move |e, max| {
            let plan = prsm::sweep::workload::montecarlo(max as u64)?;
            // Warm-up: buffers are allocated and every kernel variant the run needs is
            // compiled outside the timed run, as for the uniform workload.
            prsm::sweep::workload::run_stream(&prsm::sweep::workload::montecarlo(1)?, e)?;
            prsm::sweep::workload::warm_up(&plan, e)?;
            let r = prsm::sweep::workload::run_stream(&plan, e)?;
            Ok(Measured {
                instances: r.instances as usize,
                steps_per_instance: r.longest,
                instance_steps: r.engine_steps,
                wall_s: r.wall_s,
                ok: r.ok as usize,
                spares: Some(r.spares),
            })
        }),
    })
}

/// Every workload of this bench, in the order reported; the first one's figures fill the
/// top-level `workload` and `ratios` of `--json` (as before there were several).
pub(super) fn workloads(a: &Args) -> anyhow::Result<(Vec<Workload>, serde_json::Value)> {
    let (u, json) = uniform(a)?;
    let mut out = Vec::new();
    if a.workloads.is_empty() || a.workloads.contains(&WorkloadArg::Uniform) {
        out.push(u);
    }
    if a.workloads.is_empty() || a.workloads.contains(&WorkloadArg::Heterogeneous) {
        out.push(heterogeneous(a)?);
    }
    Ok((out, json))
}

/// A workload named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(super) enum WorkloadArg {
    /// Every instance of the same length.
    Uniform,
    /// The Monte Carlo preset's mix of lengths, through the sweep scheduler.
    Heterogeneous,
}
