//! `prsm bench`: throughput of each backend on the same workloads (today one: the uniform
//! harmonic batch of the default model, 16 kN at 200 Hz, automatic step), measured in one run
//! so the ratios compare like with like, and the fraction of the machine's peak each reaches:
//! the peaks (CPU f32 and f64 FMA at the widest SIMD, the WGSL FMA of the GPU adapter) are
//! measured in the same run (docs/performance.md says how to read them).

mod peaks;
mod report;
mod workloads;

use super::backend::{select, BackendArg, BackendKind};
use super::options::AdapterOpt;
use peaks::{PeakKind, Peaks};
use prsm::batch::Engine;
use report::{print_json, print_text};
use workloads::{workloads, Measured, WorkloadArg};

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
    /// The gpu path on a software adapter (lavapipe, llvmpipe): the adapter's name and the
    /// CPU's f32 peak, the hardware such an adapter runs on (none with `--no-peak`).
    on_cpu: Option<(String, Option<f64>)>,
    /// Most instance-steps/s the square roots allow, for the backends that take one per flank
    /// evaluation on the CPU's vectors: the lane engines and the gpu path on a software
    /// adapter (none with `--no-peak`).
    sqrt_bound: Option<f64>,
}

impl Row {
    fn percent_of_peak(&self) -> Option<f64> {
        self.peak_gflops.map(|p| 100.0 * self.gflops / p)
    }

    /// For the gpu path on a software adapter, its share of the CPU's f32 peak: what the
    /// adapter makes of the machine, beside [`Row::percent_of_peak`], its share of the
    /// adapter's own ceiling.
    fn percent_of_cpu_peak(&self) -> Option<f64> {
        let peak = self.on_cpu.as_ref().and_then(|(_, p)| *p)?;
        Some(100.0 * self.gflops / peak)
    }

    /// Its rate as a share of [`Row::sqrt_bound`].
    fn percent_of_sqrt_bound(&self) -> Option<f64> {
        self.sqrt_bound
            .map(|b| 100.0 * self.instance_steps_per_s / b)
    }
}

/// The square-root bound of an engine on `w`, instance-steps/s: the measured square roots per
/// second over the flank evaluations of one instance-step, one square root each, for the
/// engines that take them on the CPU's vectors ([`Engine::cpu_flank_sqrt`]). An upper bound:
/// a vector of instances with a negative clearance also takes the far flanks.
fn sqrt_bound(e: &dyn Engine, peaks: &Peaks, w: &workloads::Workload) -> Option<f64> {
    peaks
        .gsqrt_per_s(e.cpu_flank_sqrt()?)
        .map(|g| g * 1e9 / w.flank_evaluations_per_step() as f64)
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
    // An engine's own settings (PRSM_SIMD_ISA, a GPU clearance layout) fail before the peaks
    // are measured, which takes seconds per peak.
    for e in &engines {
        e.check_settings()?;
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
                flank_evaluations_per_s: rate * w.flank_evaluations_per_step() as f64,
                gflops: rate * w.flops_per_step as f64 / 1e9,
                peak: kind,
                peak_gflops: peaks.gflops(kind),
                on_cpu: e
                    .software_adapter()
                    .filter(|_| kind == PeakKind::Gpu)
                    .map(|name| (name, peaks.gflops(PeakKind::CpuF32))),
                sqrt_bound: sqrt_bound(e.as_ref(), &peaks, w),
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
