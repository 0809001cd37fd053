//! `prsm bench`: throughput of each backend on the same workloads (today one: the uniform
//! harmonic batch of the default model, 16 kN at 200 Hz, automatic step), measured in one run
//! so the ratios compare like with like, and the fraction of the machine's peak each reaches:
//! the peaks (CPU f32 and f64 FMA at the widest SIMD, the WGSL FMA of the GPU adapter) are
//! measured in the same run (docs/performance.md says how to read them).

use super::backend::{select, BackendArg, BackendKind};
use super::options::AdapterOpt;
use prsm::batch::{Engine, Precision};
use prsm::model::{Clearances, Params};
use prsm::peak::{flops_per_step, CpuPeak};
use prsm::scenario::{HarmonicCase, Scenario, StepChoice};
use prsm::simulate::Instance;
use std::time::Instant;

/// Default seconds of each timed peak measurement.
const PEAK_SECONDS: f64 = 0.2;
/// Longest timed peak measurement `--peak-seconds` accepts, s.
const PEAK_SECONDS_MAX: f64 = 60.0;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Instances in the batch (the reference backend runs at most `--reference-instances`).
    #[arg(long, default_value_t = 1024)]
    instances: usize,
    /// Steps per instance (rounded up to whole load periods, at least two).
    #[arg(long, default_value_t = 10_000)]
    steps: u64,
    /// Backends to measure, in order (repeatable). Default: gpu (when an adapter exists), cpu,
    /// cpu-simd and cpu-simd-f32.
    #[arg(long = "backend", value_enum)]
    backends: Vec<BackendArg>,
    #[command(flatten)]
    adapter: AdapterOpt,
    /// Most instances the (slow) reference backend runs.
    #[arg(long, default_value_t = 4)]
    reference_instances: usize,
    /// Skip the peak measurement (no percent of peak in the results).
    #[arg(long)]
    no_peak: bool,
    /// Seconds of each timed peak measurement (CPU f32, CPU f64, each GPU adapter), 0.01 to 60.
    #[arg(long, default_value_t = PEAK_SECONDS)]
    peak_seconds: f64,
    /// Workloads to measure (repeatable): `uniform` (equal lengths), `heterogeneous` (the Monte
    /// Carlo preset's mix through the sweep scheduler). Default: both.
    #[arg(long = "workload", value_enum)]
    workloads: Vec<WorkloadArg>,
    /// Print the results as JSON.
    #[arg(long)]
    json: bool,
}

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
pub fn time_batch(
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
            })
        }),
    })
}

/// Every workload of this bench, in the order reported; the first one's figures fill the
/// top-level `workload` and `ratios` of `--json` (as before there were several).
fn workloads(a: &Args) -> anyhow::Result<(Vec<Workload>, serde_json::Value)> {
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
enum WorkloadArg {
    /// Every instance of the same length.
    Uniform,
    /// The Monte Carlo preset's mix of lengths, through the sweep scheduler.
    Heterogeneous,
}

/// The peaks measured in this run.
#[derive(Default)]
struct Peaks {
    cpu_f32: Option<CpuPeak>,
    cpu_f64: Option<CpuPeak>,
    gpu: Option<GpuPeaks>,
}

/// The GPU peak of the adapter(s) of `--adapter`: one, or the sum over every adapter (`all`).
struct GpuPeaks {
    adapters: Vec<prsm::gpu::peak::GpuPeak>,
    gflops: f64,
}

/// Which peak a backend is measured against.
#[derive(Clone, Copy, PartialEq, Eq)]
enum PeakKind {
    CpuF32,
    CpuF64,
    Gpu,
}

impl PeakKind {
    fn name(self) -> &'static str {
        match self {
            PeakKind::CpuF32 => "cpu-f32",
            PeakKind::CpuF64 => "cpu-f64",
            PeakKind::Gpu => "gpu-f32",
        }
    }

    /// The relevant peak of a backend: the WGSL peak of the adapter for `gpu`; for the CPU
    /// engines the f32 peak when the engine says it integrates in f32 (its description names
    /// `f32`), else the f64 peak (cpu, reference).
    fn of(engine: &dyn Engine) -> PeakKind {
        if engine.name() == "gpu" {
            PeakKind::Gpu
        } else if engine.describe().contains("f32") {
            PeakKind::CpuF32
        } else {
            PeakKind::CpuF64
        }
    }
}

impl Peaks {
    fn gflops(&self, k: PeakKind) -> Option<f64> {
        match k {
            PeakKind::CpuF32 => self.cpu_f32.as_ref().map(|p| p.gflops),
            PeakKind::CpuF64 => self.cpu_f64.as_ref().map(|p| p.gflops),
            PeakKind::Gpu => self.gpu.as_ref().map(|g| g.gflops),
        }
    }

    /// Measures the CPU peaks (always) and the GPU's when a backend of `kinds` needs it.
    fn measure(a: &Args, kinds: &[PeakKind]) -> anyhow::Result<Peaks> {
        let threads = rayon::current_num_threads();
        let mut p = Peaks {
            cpu_f32: Some(prsm::peak::cpu::measure(
                Precision::F32,
                threads,
                a.peak_seconds,
            )?),
            cpu_f64: Some(prsm::peak::cpu::measure(
                Precision::F64,
                threads,
                a.peak_seconds,
            )?),
            gpu: None,
        };
        if kinds.contains(&PeakKind::Gpu) {
            let ctxs = match prsm::backend::AdapterChoice::parse(a.adapter.get()) {
                prsm::backend::AdapterChoice::All => prsm::gpu::GpuContext::all()?,
                _ => vec![prsm::gpu::GpuContext::new(a.adapter.get())?],
            };
            let mut adapters = Vec::new();
            for c in &ctxs {
                let g = prsm::gpu::peak::measure(c, a.peak_seconds)?;
                g.check
                    .ensure(&format!("gpu peak kernel on {}", g.adapter))?;
                adapters.push(g);
            }
            let gflops = adapters.iter().map(|g| g.gflops).sum();
            p.gpu = Some(GpuPeaks { adapters, gflops });
        }
        Ok(p)
    }

    fn json(&self) -> serde_json::Value {
        let cpu = |c: &Option<CpuPeak>| serde_json::to_value(c).unwrap_or_default();
        serde_json::json!({
            "cpu_f32": cpu(&self.cpu_f32),
            "cpu_f64": cpu(&self.cpu_f64),
            "gpu": self.gpu.as_ref().map(|g| serde_json::json!({
                "gflops": g.gflops,
                "adapters": g.adapters,
            })),
        })
    }
}

struct Row {
    workload: &'static str,
    backend: String,
    hardware: String,
    m: Measured,
    instance_steps_per_s: f64,
    flank_evaluations_per_s: f64,
    gflops: f64,
    peak: PeakKind,
    peak_gflops: Option<f64>,
}

impl Row {
    fn percent_of_peak(&self) -> Option<f64> {
        self.peak_gflops.map(|p| 100.0 * self.gflops / p)
    }
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    if a.instances == 0 || a.steps == 0 {
        return Err(super::UsageError(format!(
            "--instances and --steps must be >= 1 (got {} and {})",
            a.instances, a.steps
        ))
        .into());
    }
    if !(0.01..=PEAK_SECONDS_MAX).contains(&a.peak_seconds) {
        return Err(super::UsageError(format!(
            "--peak-seconds must be in 0.01..={PEAK_SECONDS_MAX} (got {})",
            a.peak_seconds
        ))
        .into());
    }
    let mut engines: Vec<Box<dyn Engine>> = Vec::new();
    if a.backends.is_empty() {
        match select(BackendKind::Gpu, a.adapter.get()) {
            Ok(e) => engines.push(e),
            Err(e) => eprintln!("note: no gpu backend in this bench: {e}"),
        }
        engines.push(select(BackendKind::Cpu, None)?);
        engines.push(select(BackendKind::CpuSimd, None)?);
        engines.push(select(BackendKind::CpuSimdF32, None)?);
    } else {
        for &k in &a.backends {
            engines.push(select(k, a.adapter.get())?);
        }
    }
    let (workloads, workload_json) = workloads(&a)?;
    let kinds: Vec<PeakKind> = engines.iter().map(|e| PeakKind::of(e.as_ref())).collect();
    let peaks = if a.no_peak {
        Peaks::default()
    } else {
        Peaks::measure(&a, &kinds)?
    };
    let mut rows = Vec::new();
    for w in &workloads {
        for (e, &kind) in engines.iter().zip(&kinds) {
            let max = if e.name() == "reference" {
                a.instances.min(a.reference_instances.max(1))
            } else {
                a.instances
            };
            let m = (w.run)(e.as_ref(), max)?;
            let rate = m.instance_steps as f64 / m.wall_s;
            rows.push(Row {
                workload: w.name,
                backend: e.name().to_string(),
                hardware: e.describe(),
                instance_steps_per_s: rate,
                flank_evaluations_per_s: rate * (4 * 2 * w.rollers * w.threads) as f64,
                gflops: rate * w.flops_per_step as f64 / 1e9,
                peak: kind,
                peak_gflops: peaks.gflops(kind),
                m,
            });
        }
    }
    if a.json {
        print_json(&workloads, workload_json, &rows, &peaks)?;
    } else {
        print_text(&workloads, &rows, &peaks);
    }
    Ok(0)
}

/// Per backend, instance-steps/s of every other workload over the first's (`heterogeneous/
/// uniform`: what a real sweep keeps of the ideal batch's throughput).
fn workload_ratios(rows: &[Row]) -> serde_json::Map<String, serde_json::Value> {
    let mut out = serde_json::Map::new();
    let Some(first) = rows.first().map(|r| r.workload) else {
        return out;
    };
    for base in rows.iter().filter(|r| r.workload == first) {
        let mut per = serde_json::Map::new();
        for r in rows
            .iter()
            .filter(|r| r.workload != first && r.backend == base.backend)
        {
            per.insert(
                format!("{}/{}", r.workload, first),
                (r.instance_steps_per_s / base.instance_steps_per_s).into(),
            );
        }
        if !per.is_empty() {
            out.insert(base.backend.clone(), per.into());
        }
    }
    out
}

/// Ratios of instance-steps/s between the backends of one workload, `x/y` keys.
fn ratios(rows: &[&Row]) -> serde_json::Map<String, serde_json::Value> {
    let mut out = serde_json::Map::new();
    for x in rows {
        for y in rows {
            if x.backend != y.backend {
                out.insert(
                    format!("{}/{}", x.backend, y.backend),
                    (x.instance_steps_per_s / y.instance_steps_per_s).into(),
                );
            }
        }
    }
    out
}

fn print_json(
    workloads: &[Workload],
    workload_json: serde_json::Value,
    rows: &[Row],
    peaks: &Peaks,
) -> anyhow::Result<()> {
    let rows_json: Vec<_> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "workload": r.workload,
                "backend": r.backend, "hardware": r.hardware, "instances": r.m.instances,
                "steps_per_instance": r.m.steps_per_instance, "wall_s": r.m.wall_s,
                "instance_steps": r.m.instance_steps,
                "instance_steps_per_s": r.instance_steps_per_s,
                "flank_evaluations_per_s": r.flank_evaluations_per_s,
                "nominal_gflops": r.gflops, "ok": r.m.ok,
                "gflops": r.gflops,
                "peak": r.peak.name(),
                "peak_gflops": r.peak_gflops,
                "percent_of_peak": r.percent_of_peak(),
            })
        })
        .collect();
    let of = |name: &str| {
        rows.iter()
            .filter(|r| r.workload == name)
            .collect::<Vec<_>>()
    };
    let mut by_workload = serde_json::Map::new();
    for w in workloads {
        by_workload.insert(w.name.into(), ratios(&of(w.name)).into());
    }
    let doc = serde_json::json!({
        "workload": workload_json,
        "workloads": workloads.iter().map(|w| serde_json::json!({
            "name": w.name, "description": w.description, "rollers": w.rollers,
            "threads": w.threads, "flops_per_step": w.flops_per_step,
        })).collect::<Vec<_>>(),
        "peaks": peaks.json(),
        "results": rows_json,
        "ratios": ratios(&of(workloads[0].name)),
        "ratios_by_workload": by_workload,
        "workload_ratios": workload_ratios(rows),
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(())
}

fn print_text(workloads: &[Workload], rows: &[Row], peaks: &Peaks) {
    print_workloads(workloads, rows, peaks);
    for (backend, per) in workload_ratios(rows) {
        for (k, v) in per.as_object().into_iter().flatten() {
            println!("{backend}: {k} {:.3}", v.as_f64().unwrap_or(f64::NAN));
        }
    }
}

fn print_workloads(workloads: &[Workload], rows: &[Row], peaks: &Peaks) {
    let mut parts = Vec::new();
    if let (Some(f32p), Some(f64p)) = (&peaks.cpu_f32, &peaks.cpu_f64) {
        parts.push(format!(
            "cpu f32 {:.1}, f64 {:.1} GFLOP/s ({}, {} threads)",
            f32p.gflops, f64p.gflops, f64p.isa, f64p.threads
        ));
    }
    if let Some(g) = &peaks.gpu {
        for p in &g.adapters {
            parts.push(format!("gpu f32 {:.1} GFLOP/s ({})", p.gflops, p.adapter));
        }
    }
    if parts.is_empty() {
        println!("peak: not measured (--no-peak)");
    } else {
        println!("peak (FMA kernels, an FMA = 2 flop): {}", parts.join("; "));
    }
    for w in workloads {
        println!("prsm bench {}: {}", w.name, w.description);
        println!(
            "{} flop per instance-step (docs/performance.md)",
            w.flops_per_step
        );
        println!(
            "{:<10} {:>9} {:>9} {:>15} {:>16} {:>9} {:>7} {:>6}  hardware",
            "backend",
            "instances",
            "wall s",
            "inst-steps/s",
            "flank evals/s",
            "GFLOP/s",
            "% peak",
            "ok"
        );
        let of: Vec<&Row> = rows.iter().filter(|r| r.workload == w.name).collect();
        for r in &of {
            let pct = r
                .percent_of_peak()
                .map_or("-".to_string(), |p| format!("{p:.1}"));
            println!(
                "{:<10} {:>9} {:>9.3} {:>15} {:>16} {:>9.2} {:>7} {:>6}  {} [peak {}]",
                r.backend,
                r.m.instances,
                r.m.wall_s,
                prsm::format::number(r.instance_steps_per_s),
                prsm::format::number(r.flank_evaluations_per_s),
                r.gflops,
                pct,
                r.m.ok,
                r.hardware,
                r.peak.name()
            );
        }
        for (i, x) in of.iter().enumerate() {
            for y in &of[i + 1..] {
                println!(
                    "ratio {}/{}: {:.3}",
                    x.backend,
                    y.backend,
                    x.instance_steps_per_s / y.instance_steps_per_s
                );
            }
        }
    }
}
