//! The CPU's floating-point peak, measured: independent chains of `x ← a x + b` at the widest
//! vector width the processor has, on every worker thread at once.
//!
//! One kernel per instruction set ([`Isa`]), chosen at run time (`is_x86_feature_detected!`):
//! AVX-512F (`vfmadd` on 512-bit registers), AVX2 with FMA (256-bit), SSE2 (128-bit, a multiply
//! and an add: SSE2 has no fused multiply-add) and a portable scalar loop (every other
//! architecture). Each keeps enough chains in flight to cover the FMA latency times the FMA
//! ports (4 cycles × 2 ports on current x86 cores: 8 vectors; 16 and 12 are used), so the loop
//! is bound by throughput, not latency. `a` and `b` pass through [`std::hint::black_box`] and the
//! chains start from distinct values, so the compiler can neither fold a chain nor merge two;
//! the chains' sum is returned and [`Check`]ed against the recurrence's closed form.
//!
//! The kernel macro, the portable loop and the timing ([`time_kernel`]) also serve the
//! square-root ceiling ([`super::sqrt`]).

use super::{Check, PeakError};
use crate::batch::Precision;
use std::hint::black_box;
use std::time::Instant;

/// Multiplier of the recurrence x ← a x + b: 1 − 2⁻⁶, exact in f32 and f64.
pub const RECURRENCE_A: f64 = 1.0 - 1.0 / 64.0;
/// Addend of the recurrence, 2⁻⁶: its fixed point b / (1 − a) is 1 and every iterate stays in
/// [0, 1] (no overflow, no subnormals however long the loop).
pub const RECURRENCE_B: f64 = 1.0 / 64.0;
/// Shortest single-thread calibration run, s: long enough for the timer and for the core to
/// reach its vector clock (AVX-512 frequency licences).
const CALIBRATION_SECONDS: f64 = 0.02;
/// Timed repeats after calibration; the best counts (a peak is the best the machine does, and
/// other processes only ever slow a repeat down).
const REPEATS: u32 = 3;

/// An instruction set the FMA and square-root kernels run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Isa {
    /// AVX-512F: 512-bit registers, fused multiply-add.
    Avx512,
    /// AVX2 and FMA: 256-bit registers, fused multiply-add.
    Avx2Fma,
    /// SSE2: 128-bit registers, a multiply then an add.
    Sse2,
    /// Portable Rust: one value per operation (as far as the compiler keeps it so).
    Scalar,
}

impl Isa {
    /// Every kernel, widest first.
    pub const ALL: [Isa; 4] = [Isa::Avx512, Isa::Avx2Fma, Isa::Sse2, Isa::Scalar];

    /// The name `prsm bench` prints (`avx512`, `avx2+fma`, `sse2`, `scalar`).
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2Fma => "avx2+fma",
            Isa::Sse2 => "sse2",
            Isa::Scalar => "scalar",
        }
    }

    /// Vector width, bits (64 for the scalar kernel: one f64).
    pub fn bits(self) -> u32 {
        match self {
            Isa::Avx512 => 512,
            Isa::Avx2Fma => 256,
            Isa::Sse2 => 128,
            Isa::Scalar => 64,
        }
    }

    /// True when this processor runs the kernel.
    pub fn available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                Isa::Avx512 => is_x86_feature_detected!("avx512f"),
                Isa::Avx2Fma => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
                Isa::Sse2 => is_x86_feature_detected!("sse2"),
                Isa::Scalar => true,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Isa::Scalar
        }
    }

    /// The widest kernel this processor runs.
    pub fn detect() -> Isa {
        Isa::ALL
            .into_iter()
            .find(|i| i.available())
            .unwrap_or(Isa::Scalar)
    }

    /// Every kernel this processor runs, widest first.
    pub fn supported() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.available()).collect()
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One run of a kernel: what it computed and how many values it updated.
#[derive(Debug, Clone, Copy)]
pub(super) struct KernelRun {
    /// Sum of every chain's final value (every lane), f64.
    pub(super) sum: f64,
    /// Independent values updated per iteration (chains × lanes).
    pub(super) values: u64,
    /// Values per vector register (1 for the portable kernels).
    pub(super) lanes: u32,
}

/// Flops of one update x ← a x + b: a multiply and an add (one FMA where fused).
const FLOPS_PER_UPDATE: u64 = 2;

/// Starting value of value `v` of `n`: distinct per chain and lane, in [0, 1).
pub(super) fn start(v: usize, n: usize) -> f64 {
    v as f64 / n as f64
}

/// What the chains must sum to after `iters` updates: x_n = 1 − (1 − x₀) aⁿ per value (fixed
/// point 1), summed in f64.
fn expected_sum(values: u64, iters: u64) -> f64 {
    let an = RECURRENCE_A.powf(iters as f64);
    (0..values as usize)
        .map(|v| 1.0 - (1.0 - start(v, values as usize)) * an)
        .sum()
}

/// One x86 kernel: `$chains` registers of `$lanes` lanes of `$t`, each updated by `$step` per
/// iteration. Unsafe to call unless the processor has `$feat`.
#[cfg(target_arch = "x86_64")]
macro_rules! x86_kernel {
    ($(#[$meta:meta])* $name:ident, $feat:literal, $t:ty, $lanes:expr, $chains:expr, $set1:ident, $loadu:ident,
     $storeu:ident, |$x:ident, $a:ident, $b:ident| $step:expr) => {
        $(#[$meta])*
        #[target_feature(enable = $feat)]
        unsafe fn $name(iters: u64, a: $t, b: $t) -> $crate::peak::cpu::KernelRun {
            use std::arch::x86_64::*;
            const L: usize = $lanes;
            const C: usize = $chains;
            let $a = $set1(a);
            let $b = $set1(b);
            let mut acc = [$set1(0.0); C];
            for (k, r) in acc.iter_mut().enumerate() {
                let mut init = [0.0 as $t; L];
                for (l, v) in init.iter_mut().enumerate() {
                    *v = $crate::peak::cpu::start(k * L + l, C * L) as $t;
                }
                *r = $loadu(std::hint::black_box(init).as_ptr());
            }
            for _ in 0..iters {
                for r in acc.iter_mut() {
                    let $x = *r;
                    *r = $step;
                }
            }
            let mut sum = 0.0;
            for r in acc {
                let mut out = [0.0 as $t; L];
                $storeu(out.as_mut_ptr(), r);
                sum += out.iter().map(|&v| v as f64).sum::<f64>();
            }
            $crate::peak::cpu::KernelRun {
                sum,
                values: (C * L) as u64,
                lanes: L as u32,
            }
        }
    };
}
#[cfg(target_arch = "x86_64")]
pub(super) use x86_kernel;

// 32 zmm registers: 16 chains and the two constants. The AVX-512 intrinsics and target feature
// are stable since Rust 1.89, above the rust-version of Cargo.toml (1.85), which must be raised.
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx512_f32,
    "avx512f",
    f32,
    16,
    16,
    _mm512_set1_ps,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    |x, a, b| _mm512_fmadd_ps(x, a, b)
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx512_f64,
    "avx512f",
    f64,
    8,
    16,
    _mm512_set1_pd,
    _mm512_loadu_pd,
    _mm512_storeu_pd,
    |x, a, b| _mm512_fmadd_pd(x, a, b)
);
// 16 ymm registers: 12 chains and the two constants.
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx2_f32,
    "avx2,fma",
    f32,
    8,
    12,
    _mm256_set1_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    |x, a, b| _mm256_fmadd_ps(x, a, b)
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    avx2_f64,
    "avx2,fma",
    f64,
    4,
    12,
    _mm256_set1_pd,
    _mm256_loadu_pd,
    _mm256_storeu_pd,
    |x, a, b| _mm256_fmadd_pd(x, a, b)
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    sse2_f32,
    "sse2",
    f32,
    4,
    12,
    _mm_set1_ps,
    _mm_loadu_ps,
    _mm_storeu_ps,
    |x, a, b| _mm_add_ps(_mm_mul_ps(x, a), b)
);
#[cfg(target_arch = "x86_64")]
x86_kernel!(
    sse2_f64,
    "sse2",
    f64,
    2,
    12,
    _mm_set1_pd,
    _mm_loadu_pd,
    _mm_storeu_pd,
    |x, a, b| _mm_add_pd(_mm_mul_pd(x, a), b)
);

/// Chains of the portable kernel.
const SCALAR_CHAINS: usize = 8;

/// The portable kernel: [`SCALAR_CHAINS`] chains of one value, each updated by `step` (the
/// compiler may vectorise them).
pub(super) fn scalar<T: Copy + Into<f64> + FromF64>(
    iters: u64,
    step: impl Fn(T) -> T,
) -> KernelRun {
    let mut acc = [T::from_f64(0.0); SCALAR_CHAINS];
    for (k, v) in acc.iter_mut().enumerate() {
        *v = black_box(T::from_f64(start(k, SCALAR_CHAINS)));
    }
    for _ in 0..iters {
        for v in acc.iter_mut() {
            *v = step(*v);
        }
    }
    KernelRun {
        sum: acc.iter().map(|&v| v.into()).sum(),
        values: SCALAR_CHAINS as u64,
        lanes: 1,
    }
}

/// Conversion from f64 (for the portable kernel's generic starting values).
pub(super) trait FromF64 {
    fn from_f64(v: f64) -> Self;
}
impl FromF64 for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
}
impl FromF64 for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
}

/// Runs kernel `isa` at `precision` for `iters` iterations on this thread.
///
/// # Panics
/// When `isa` is not [`Isa::available`] (callers check first).
fn run_kernel(isa: Isa, precision: Precision, iters: u64) -> KernelRun {
    assert!(isa.available(), "{isa} kernel on a processor without it");
    let (a, b) = (black_box(RECURRENCE_A), black_box(RECURRENCE_B));
    let (a32, b32) = (a as f32, b as f32);
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the processor has the kernel's target feature (asserted above).
    unsafe {
        match (isa, precision) {
            (Isa::Avx512, Precision::F32) => return avx512_f32(iters, a32, b32),
            (Isa::Avx512, Precision::F64) => return avx512_f64(iters, a, b),
            (Isa::Avx2Fma, Precision::F32) => return avx2_f32(iters, a32, b32),
            (Isa::Avx2Fma, Precision::F64) => return avx2_f64(iters, a, b),
            (Isa::Sse2, Precision::F32) => return sse2_f32(iters, a32, b32),
            (Isa::Sse2, Precision::F64) => return sse2_f64(iters, a, b),
            (Isa::Scalar, _) => {}
        }
    }
    match precision {
        Precision::F32 => scalar(iters, |x: f32| x * a32 + b32),
        Precision::F64 => scalar(iters, |x: f64| x * a + b),
    }
}

/// A timed kernel: `threads` threads run `run(iters)` at once, calibrated to about `seconds`
/// in [`REPEATS`] repeats; each repeat's sum is checked against `expected(values, iters)`.
/// Returns the best repeat ([`Timed`]).
pub(super) fn time_kernel(
    name: &str,
    threads: usize,
    seconds: f64,
    tolerance: f64,
    run: impl Fn(u64) -> KernelRun + Sync,
    expected: impl Fn(u64, u64) -> f64,
) -> Result<Timed, PeakError> {
    // Calibrate on one thread: double the iterations until a run is long enough to time.
    let mut iters = 1024u64;
    let per_iter = loop {
        let t0 = Instant::now();
        let r = run(iters);
        let dt = t0.elapsed().as_secs_f64();
        black_box(r.sum);
        if dt >= CALIBRATION_SECONDS.min(seconds) || iters >= 1 << 40 {
            break dt / iters as f64;
        }
        iters *= 2;
    };
    let repeat_s = seconds.max(1e-3) / f64::from(REPEATS);
    let iters = ((repeat_s / per_iter.max(1e-12)) as u64).max(1024);
    let mut best: Option<Timed> = None;
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        let runs: Vec<KernelRun> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..threads).map(|_| s.spawn(|| run(iters))).collect();
            hs.into_iter()
                .map(|h| h.join().expect("peak kernel thread"))
                .collect()
        });
        let wall = t0.elapsed().as_secs_f64();
        let values = runs[0].values;
        let check = Check::new(
            runs.iter().map(|r| r.sum).sum(),
            threads as f64 * expected(values, iters),
            tolerance,
        );
        check.ensure(name)?;
        if best.as_ref().is_none_or(|b| wall < b.seconds) {
            best = Some(Timed {
                iterations: iters,
                seconds: wall,
                check,
                values,
                lanes: runs[0].lanes,
            });
        }
    }
    Ok(best.expect("at least one repeat"))
}

/// A timed kernel's best repeat ([`time_kernel`]).
pub(super) struct Timed {
    pub(super) iterations: u64,
    pub(super) seconds: f64,
    pub(super) check: Check,
    /// Values each thread updates per iteration, and per vector register.
    pub(super) values: u64,
    pub(super) lanes: u32,
}

/// The measured peak of one precision.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CpuPeak {
    /// Kernel used.
    pub isa: Isa,
    /// Precision measured (`f32` or `f64`).
    pub precision: &'static str,
    /// Threads that ran the kernel at once.
    pub threads: usize,
    /// Iterations per thread of the timed run.
    pub iterations: u64,
    /// Wall time of the best timed repeat, s.
    pub seconds: f64,
    /// Achieved throughput of the best repeat, GFLOP/s (10⁹ flop/s; an FMA counts 2).
    pub gflops: f64,
    /// The result check of the best repeat.
    pub check: Check,
}

/// Measures the peak of kernel `isa` at `precision` on `threads` threads at once, the timed run
/// calibrated to about `seconds` (in [`REPEATS`] repeats, the best kept). Fails when `isa` is not
/// available here or a repeat's sum is not what the recurrence gives.
pub fn measure_isa(
    isa: Isa,
    precision: Precision,
    threads: usize,
    seconds: f64,
) -> Result<CpuPeak, PeakError> {
    if !isa.available() {
        return Err(PeakError::Unsupported(isa.name()));
    }
    let threads = threads.max(1);
    let t = time_kernel(
        &format!("cpu {isa} {} peak kernel", precision.name()),
        threads,
        seconds,
        check_tolerance(precision),
        |iters| run_kernel(isa, precision, iters),
        expected_sum,
    )?;
    let flops = (threads as u64 * t.iterations * t.values * FLOPS_PER_UPDATE) as f64;
    Ok(CpuPeak {
        isa,
        precision: precision.name(),
        threads,
        iterations: t.iterations,
        seconds: t.seconds,
        gflops: flops / t.seconds / 1e9,
        check: t.check,
    })
}

/// Relative tolerance of the kernel's sum: each iterate's rounding error stays below
/// ulp(1) / (1 − a) = 64 ulp (the recurrence contracts by a per step), 4e-6 in f32 and 1e-14
/// in f64; a wrong loop count or a dropped chain is off by far more.
pub(super) fn check_tolerance(p: Precision) -> f64 {
    match p {
        Precision::F32 => 1e-4,
        Precision::F64 => 1e-10,
    }
}

/// [`measure_isa`] with the widest kernel here ([`Isa::detect`]).
pub fn measure(precision: Precision, threads: usize, seconds: f64) -> Result<CpuPeak, PeakError> {
    measure_isa(Isa::detect(), precision, threads, seconds)
}
