//! The peaks `prsm bench` measures in its run, and which one each backend is held against.

use super::Args;
use prsm::batch::{Engine, Precision};
use prsm::peak::{CpuPeak, Isa, SqrtCeiling};

/// The peaks measured in this run.
#[derive(Default)]
pub(super) struct Peaks {
    pub(super) cpu_f32: Option<CpuPeak>,
    pub(super) cpu_f64: Option<CpuPeak>,
    /// The square-root ceilings, f32 and f64: what bounds the lane engines' flank loops.
    pub(super) sqrt_f32: Option<SqrtCeiling>,
    pub(super) sqrt_f64: Option<SqrtCeiling>,
    pub(super) gpu: Option<GpuPeaks>,
}

/// The GPU peak of the adapter(s) of `--adapter`: one, or the sum over every adapter (`all`).
pub(super) struct GpuPeaks {
    pub(super) adapters: Vec<prsm::gpu::peak::GpuPeak>,
    pub(super) gflops: f64,
}

/// Which peak a backend is measured against.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum PeakKind {
    CpuF32,
    CpuF64,
    Gpu,
}

impl PeakKind {
    pub(super) fn name(self) -> &'static str {
        match self {
            PeakKind::CpuF32 => "cpu-f32",
            PeakKind::CpuF64 => "cpu-f64",
            PeakKind::Gpu => "gpu-f32",
        }
    }

    /// The relevant peak of a backend: the WGSL peak of the adapter for `gpu`; for the CPU
    /// engines the f32 peak when the engine says it integrates in f32 (its description names
    /// `f32`), else the f64 peak (cpu, reference).
    pub(super) fn of(engine: &dyn Engine) -> PeakKind {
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
    pub(super) fn gflops(&self, k: PeakKind) -> Option<f64> {
        match k {
            PeakKind::CpuF32 => self.cpu_f32.as_ref().map(|p| p.gflops),
            PeakKind::CpuF64 => self.cpu_f64.as_ref().map(|p| p.gflops),
            PeakKind::Gpu => self.gpu.as_ref().map(|g| g.gflops),
        }
    }

    /// Measures the CPU peaks (always) and the GPU's when a backend of `kinds` needs it.
    pub(super) fn measure(a: &Args, kinds: &[PeakKind]) -> anyhow::Result<Peaks> {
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
            sqrt_f32: Some(prsm::peak::sqrt::measure(
                lane_engines_isa(),
                Precision::F32,
                threads,
                a.peak_seconds,
            )?),
            sqrt_f64: Some(prsm::peak::sqrt::measure(
                lane_engines_isa(),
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

    /// Square roots per second (10⁹) at `precision`, where measured.
    pub(super) fn gsqrt_per_s(&self, precision: Precision) -> Option<f64> {
        match precision {
            Precision::F32 => self.sqrt_f32.as_ref(),
            Precision::F64 => self.sqrt_f64.as_ref(),
        }
        .map(|c| c.gsqrt_per_s)
    }

    pub(super) fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "cpu_f32": to_json(&self.cpu_f32),
            "cpu_f64": to_json(&self.cpu_f64),
            "sqrt_f32": to_json(&self.sqrt_f32),
            "sqrt_f64": to_json(&self.sqrt_f64),
            "gpu": self.gpu.as_ref().map(|g| serde_json::json!({
                "gflops": g.gflops,
                "adapters": g.adapters,
            })),
        })
    }
}

/// A measurement as JSON (`null` when not measured).
fn to_json<T: serde::Serialize>(m: &Option<T>) -> serde_json::Value {
    serde_json::to_value(m).unwrap_or_default()
}

/// The square-root kernel at the width the lane engines run (`prsm::simd::Isa`): AVX-512 or
/// AVX2 where they take it, else their baseline build, SSE2 on x86-64.
fn lane_engines_isa() -> Isa {
    match prsm::simd::SimdEngine::new(Precision::F32).isa.available() {
        prsm::simd::Isa::Avx512 => Isa::Avx512,
        prsm::simd::Isa::Avx2 => Isa::Avx2Fma,
        prsm::simd::Isa::Baseline if Isa::Sse2.available() => Isa::Sse2,
        prsm::simd::Isa::Baseline => Isa::Scalar,
    }
}
