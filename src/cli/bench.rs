//! `prsm bench`: throughput of each backend on the same harmonic workload (the default model,
//! 16 kN at 200 Hz, automatic step), measured in one run so the ratios compare like with like.

use super::backend::{select, BackendArg, BackendKind};
use prsm::batch::Engine;
use prsm::model::{Clearances, Params};
use prsm::scenario::{HarmonicCase, Scenario, StepChoice};
use prsm::simulate::Instance;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Instances in the batch (the reference backend runs at most `--reference-instances`).
    #[arg(long, default_value_t = 1024)]
    instances: usize,
    /// Steps per instance (rounded up to whole load periods, at least two).
    #[arg(long, default_value_t = 10_000)]
    steps: u64,
    /// Backends to measure, in order (repeatable). Default: gpu (when an adapter exists) and cpu.
    #[arg(long = "backend", value_enum)]
    backends: Vec<BackendArg>,
    /// GPU adapter: its number in `prsm info --adapters` or part of its name (default
    /// `WGPU_ADAPTER_NAME`, else wgpu's choice).
    #[arg(long)]
    adapter: Option<String>,
    /// Most instances the (slow) reference backend runs.
    #[arg(long, default_value_t = 4)]
    reference_instances: usize,
    /// Print the results as JSON.
    #[arg(long)]
    json: bool,
}

/// Nominal floating-point operations of one RK4 step of the default kernel with every thread
/// pair of every interface engaged (an upper bound; open contacts exit the thread loop early):
/// per engaged flank ~12 (load, compare, δ, K δ √δ, damping, max, three sums), per roller ~40
/// (approach rates, penetrations, normal forces, LuGre with its division, accelerations, the
/// power terms), ~40 global (Stribeck exp, tanh, shaft equations, power balance) per
/// evaluation; four evaluations plus ~10 operations per state entry for the stage updates.
pub fn flops_per_step(rollers: u64, threads: u64) -> u64 {
    let rhs = 40 + rollers * (40 + 2 * threads * 12);
    let states = 10 + 4 * rollers;
    4 * rhs + 10 * states
}

struct Row {
    backend: String,
    hardware: String,
    instances: usize,
    steps: u64,
    wall_s: f64,
    instance_steps_per_s: f64,
    flank_evaluations_per_s: f64,
    nominal_gflops: f64,
    ok: usize,
}

fn workload(n: usize, steps: u64) -> anyhow::Result<Vec<Instance>> {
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
        settle_cycles: cycles - 1,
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

pub fn run(a: Args) -> anyhow::Result<i32> {
    if a.instances == 0 || a.steps == 0 {
        return Err(super::UsageError(format!(
            "--instances and --steps must be >= 1 (got {} and {})",
            a.instances, a.steps
        ))
        .into());
    }
    let mut engines: Vec<Box<dyn Engine>> = Vec::new();
    if a.backends.is_empty() {
        match select(BackendKind::Gpu, a.adapter.as_deref()) {
            Ok(e) => engines.push(e),
            Err(e) => eprintln!("note: no gpu backend in this bench: {e}"),
        }
        engines.push(select(BackendKind::Cpu, None)?);
    } else {
        for &k in &a.backends {
            engines.push(select(k, a.adapter.as_deref())?);
        }
    }
    let batch = workload(a.instances, a.steps)?;
    let steps = batch[0].grid()?.steps;
    let dt = batch[0].grid()?.dt;
    let p = &batch[0].params;
    let (rollers, threads) = (p.rollers as u64, p.threads as u64);
    let flops = flops_per_step(rollers, threads);
    let mut rows = Vec::new();
    for e in &engines {
        let n = if e.name() == "reference" {
            a.instances.min(a.reference_instances.max(1))
        } else {
            a.instances
        };
        let sub = &batch[..n];
        // Warm-up: pipelines compile and buffers are allocated outside the timed run.
        e.run_batch(&sub[..1.min(n)], &|_| {})?;
        let t0 = Instant::now();
        let out = e.run_batch(sub, &|_| {})?;
        let wall = t0.elapsed().as_secs_f64();
        let isteps = out.iter().map(|o| o.metrics.steps).sum::<u64>() as f64;
        let rate = isteps / wall;
        rows.push(Row {
            backend: e.name().to_string(),
            hardware: e.describe(),
            instances: n,
            steps,
            wall_s: wall,
            instance_steps_per_s: rate,
            flank_evaluations_per_s: rate * (4 * 2 * rollers * threads) as f64,
            nominal_gflops: rate * flops as f64 / 1e9,
            ok: out
                .iter()
                .filter(|o| o.metrics.status == prsm::observe::Status::Ok)
                .count(),
        });
    }
    let ratio = |a: &Row, b: &Row| a.instance_steps_per_s / b.instance_steps_per_s;
    if a.json {
        let rows_json: Vec<_> = rows
            .iter()
            .map(|r| {
                serde_json::json!({
                    "backend": r.backend, "hardware": r.hardware, "instances": r.instances,
                    "steps_per_instance": r.steps, "wall_s": r.wall_s,
                    "instance_steps_per_s": r.instance_steps_per_s,
                    "flank_evaluations_per_s": r.flank_evaluations_per_s,
                    "nominal_gflops": r.nominal_gflops, "ok": r.ok,
                })
            })
            .collect();
        let mut ratios = serde_json::Map::new();
        for x in &rows {
            for y in &rows {
                if x.backend != y.backend {
                    ratios.insert(format!("{}/{}", x.backend, y.backend), ratio(x, y).into());
                }
            }
        }
        let doc = serde_json::json!({
            "workload": {
                "scenario": "harmonic", "frequency_hz": 200.0, "load_amplitude_n": 16000.0,
                "rollers": rollers, "threads": threads, "dt_s": dt, "steps_per_instance": steps,
                "nominal_flops_per_step": flops,
            },
            "results": rows_json,
            "ratios": ratios,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(0);
    }
    println!(
        "prsm bench: harmonic 200 Hz, 16 kN, default model ({rollers} rollers x {threads} threads), {steps} steps per instance at dt {}",
        prsm::format::quantity("dt", dt)
    );
    println!("nominal {flops} flop per instance-step (every flank engaged)");
    println!(
        "{:<10} {:>9} {:>9} {:>15} {:>16} {:>9} {:>6}  hardware",
        "backend", "instances", "wall s", "inst-steps/s", "flank evals/s", "GFLOP/s", "ok"
    );
    for r in &rows {
        println!(
            "{:<10} {:>9} {:>9.3} {:>15} {:>16} {:>9.2} {:>6}  {}",
            r.backend,
            r.instances,
            r.wall_s,
            prsm::format::number(r.instance_steps_per_s),
            prsm::format::number(r.flank_evaluations_per_s),
            r.nominal_gflops,
            r.ok,
            r.hardware
        );
    }
    for (i, x) in rows.iter().enumerate() {
        for y in &rows[i + 1..] {
            println!("ratio {}/{}: {:.3}", x.backend, y.backend, ratio(x, y));
        }
    }
    Ok(0)
}
