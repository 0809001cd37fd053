//! The CPU's square-root throughput, measured: independent chains of x ← √(x + 1) at the width
//! the lane engines run (AVX-512, else AVX2, else SSE2, else portable), on every worker thread
//! at once. Every flank of an RK4 stage takes one square root, so this bounds what a lane
//! engine can reach (`prsm bench`'s square-root bound, docs/performance.md). The kernels, their
//! timing and their check are those of the FMA peak ([`super::cpu`]).

#[cfg(target_arch = "x86_64")]
use super::cpu::x86_kernel;
use super::cpu::{scalar, time_kernel, Isa, KernelRun};
use super::{Check, PeakError};
use crate::batch::Precision;
use std::hint::black_box;

// The square-root kernels: x ← √(x + b), b = 1, whose fixed point is the golden ratio φ (every
// iterate in [1, φ], the mantissa full: no operand a divider could take a short cut on). Each
// iterate waits for its square root (a latency of 14–20 cycles on current x86 cores, which
// start one every 5 cycles in f32 and every 9 in f64 on the Zen 3 of docs/performance.md): 12
// chains keep the unit busy (16 in the 32 zmm registers of AVX-512). The multiplier is unused.
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx512_sqrt_f32,
    "avx512f",
    f32,
    16,
    16,
    _mm512_set1_ps,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    |x, _a, b| _mm512_sqrt_ps(_mm512_add_ps(x, b))
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx512_sqrt_f64,
    "avx512f",
    f64,
    8,
    16,
    _mm512_set1_pd,
    _mm512_loadu_pd,
    _mm512_storeu_pd,
    |x, _a, b| _mm512_sqrt_pd(_mm512_add_pd(x, b))
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx2_sqrt_f32,
    "avx2,fma",
    f32,
    8,
    12,
    _mm256_set1_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    |x, _a, b| _mm256_sqrt_ps(_mm256_add_ps(x, b))
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx2_sqrt_f64,
    "avx2,fma",
    f64,
    4,
    12,
    _mm256_set1_pd,
    _mm256_loadu_pd,
    _mm256_storeu_pd,
    |x, _a, b| _mm256_sqrt_pd(_mm256_add_pd(x, b))
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    sse2_sqrt_f32,
    "sse2",
    f32,
    4,
    12,
    _mm_set1_ps,
    _mm_loadu_ps,
    _mm_storeu_ps,
    |x, _a, b| _mm_sqrt_ps(_mm_add_ps(x, b))
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    sse2_sqrt_f64,
    "sse2",
    f64,
    2,
    12,
    _mm_set1_pd,
    _mm_loadu_pd,
    _mm_storeu_pd,
    |x, _a, b| _mm_sqrt_pd(_mm_add_pd(x, b))
);

/// Addend of the square-root recurrence x ← √(x + b): its fixed point is φ = (1 + √5) / 2.
pub const RECURRENCE_B: f64 = 1.0;

/// Runs square-root kernel `isa` at `precision` for `iters` iterations on this thread.
///
/// # Panics
/// When `isa` is not [`Isa::available`] (callers check first).
fn run_kernel(isa: Isa, precision: Precision, iters: u64) -> KernelRun {
    assert!(isa.available(), "{isa} kernel on a processor without it");
    let b = black_box(RECURRENCE_B);
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the processor has the kernel's target feature (asserted above).
    unsafe {
        match (isa, precision) {
            (Isa::Avx512, Precision::F32) => return avx512_sqrt_f32(iters, 0.0, b as f32),
            (Isa::Avx512, Precision::F64) => return avx512_sqrt_f64(iters, 0.0, b),
            (Isa::Avx2Fma, Precision::F32) => return avx2_sqrt_f32(iters, 0.0, b as f32),
            (Isa::Avx2Fma, Precision::F64) => return avx2_sqrt_f64(iters, 0.0, b),
            (Isa::Sse2, Precision::F32) => return sse2_sqrt_f32(iters, 0.0, b as f32),
            (Isa::Sse2, Precision::F64) => return sse2_sqrt_f64(iters, 0.0, b),
            (Isa::Scalar, _) => {}
        }
    }
    match precision {
        Precision::F32 => {
            let b = b as f32;
            scalar(iters, |x: f32| (x + b).sqrt())
        }
        Precision::F64 => scalar(iters, |x: f64| (x + b).sqrt()),
    }
}

/// What the square-root chains sum to after `iters` ≥ 64 updates: φ per value. From x₀ in
/// [0, 1) the distance to φ shrinks by 1 / (2φ) ≈ 0.31 per update, below 10⁻³² after 64. So
/// the check proves that each chain computed the recurrence, not how many times (which the
/// recurrence forgets); the compiler cannot skip the loop, which has no closed form it knows.
fn expected_sum(values: u64) -> f64 {
    values as f64 * (1.0 + 5f64.sqrt()) / 2.0
}

/// Relative tolerance of the square-root kernel's sum: every chain ends at the correctly
/// rounded fixed point of x ← √(x + 1), within an ulp or two of φ (1e-7 in f32, 4e-16 in f64),
/// and the sum of a few hundred such values in f64 adds nothing that matters; a kernel that
/// computed anything else (a reciprocal root, a dropped add) is off by far more.
fn check_tolerance(p: Precision) -> f64 {
    match p {
        Precision::F32 => 1e-6,
        Precision::F64 => 1e-13,
    }
}

/// The measured square-root throughput of one precision: how many square roots per second the
/// machine's threads deliver at the lane engines' width. Every flank of an RK4 stage takes one
/// (δ^{3/2} = δ √δ), so it bounds the flank evaluations, and the instance-steps, a lane engine
/// can reach (docs/performance.md).
#[derive(Debug, Clone, serde::Serialize)]
pub struct SqrtCeiling {
    /// Kernel used: the caller's (`prsm bench` passes the lane engines' instruction set).
    pub isa: Isa,
    /// Precision measured (`f32` or `f64`).
    pub precision: &'static str,
    /// Values per vector square root.
    pub lanes: u32,
    /// Threads that ran the kernel at once.
    pub threads: usize,
    /// Iterations per thread of the timed run.
    pub iterations: u64,
    /// Wall time of the best timed repeat, s.
    pub seconds: f64,
    /// Square roots (values, not instructions) per second of the best repeat, in 10⁹.
    pub gsqrt_per_s: f64,
    /// The result check of the best repeat.
    pub check: Check,
}

/// Measures the square-root ceiling of kernel `isa` at `precision` on `threads` threads at
/// once, the timed run calibrated to about `seconds`. Fails when `isa` is not available here
/// or a repeat's sum is not the recurrence's.
pub fn measure(
    isa: Isa,
    precision: Precision,
    threads: usize,
    seconds: f64,
) -> Result<SqrtCeiling, PeakError> {
    if !isa.available() {
        return Err(PeakError::Unsupported(isa.name()));
    }
    let threads = threads.max(1);
    let t = time_kernel(
        &format!("cpu {isa} {} square-root kernel", precision.name()),
        threads,
        seconds,
        check_tolerance(precision),
        |iters| run_kernel(isa, precision, iters),
        |values, _| expected_sum(values),
    )?;
    let roots = (threads as u64 * t.iterations * t.values) as f64;
    Ok(SqrtCeiling {
        isa,
        precision: precision.name(),
        lanes: t.lanes,
        threads,
        iterations: t.iterations,
        seconds: t.seconds,
        gsqrt_per_s: roots / t.seconds / 1e9,
        check: t.check,
    })
}
