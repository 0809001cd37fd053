//! The peak kernels of `prsm bench` (docs/performance.md): the CPU FMA and square-root kernels
//! of every instruction set this processor runs return a positive, finite throughput and a
//! checked result; the WGSL kernel's sums are exactly what the recurrence gives (on lavapipe in
//! CI; with `PRSM_REQUIRE_GPU=1` a missing adapter is a failure); the flop count per step is
//! the one docs/performance.md derives. Speed is never asserted.

use crate::gpu_support::context;
use prsm::batch::Precision;
use prsm::peak::flops::{
    PER_STATE_PER_STAGE, PER_STATE_UPDATE, ROLLER_STATES, SHAFT_STATES, STAGES,
};
use prsm::peak::{cpu, flops_per_step, sqrt, Check, Isa, StepFlops};

/// Seconds of each timed CPU measurement here: enough for the calibration to run its loop,
/// short for CI.
const CPU_SECONDS: f64 = 0.01;
/// Workgroups (of 64 invocations) of the exactness test: a few per core of a software adapter,
/// so that 4096 iterations stay a fraction of a second on lavapipe.
const WORKGROUPS: u32 = 64;
/// Seconds of the timed GPU measurement here.
const GPU_SECONDS: f64 = 0.02;

#[test]
fn cpu_peak_of_every_supported_kernel_is_positive_and_checked() {
    let supported = Isa::supported();
    assert!(
        supported.contains(&Isa::Scalar),
        "the portable kernel runs everywhere"
    );
    #[cfg(target_arch = "x86_64")]
    assert!(supported.contains(&Isa::Sse2), "SSE2 is baseline x86-64");
    assert_eq!(Isa::detect(), supported[0], "detect picks the widest");
    for isa in supported {
        for precision in [Precision::F32, Precision::F64] {
            let p = cpu::measure_isa(isa, precision, 2, CPU_SECONDS)
                .unwrap_or_else(|e| panic!("{isa} {precision:?}: {e}"));
            assert!(
                p.gflops.is_finite() && p.gflops > 0.0,
                "{isa} {precision:?}: {} GFLOP/s",
                p.gflops
            );
            assert!(p.check.ok, "{isa} {precision:?}: {:?}", p.check);
            assert!(p.iterations >= 1024 && p.threads == 2);
        }
    }
}

#[test]
fn cpu_peak_at_the_widest_kernel_uses_it() {
    let p = cpu::measure(Precision::F64, 1, CPU_SECONDS).expect("measures");
    assert_eq!(p.isa, Isa::detect());
    assert_eq!(p.precision, "f64");
    assert!(p.check.ok && p.gflops > 0.0);
}

#[test]
fn sqrt_ceiling_of_every_supported_kernel_is_positive_and_as_wide_as_its_registers() {
    for isa in Isa::supported() {
        for (precision, name, bytes) in [(Precision::F32, "f32", 4), (Precision::F64, "f64", 8)] {
            let c = sqrt::measure(isa, precision, 2, CPU_SECONDS)
                .unwrap_or_else(|e| panic!("{isa} {name}: {e}"));
            assert!(
                c.gsqrt_per_s.is_finite() && c.gsqrt_per_s > 0.0,
                "{isa} {name}"
            );
            assert_eq!((c.precision, c.threads), (name, 2));
            let lanes = match isa {
                Isa::Avx512 => 64 / bytes,
                Isa::Avx2Fma => 32 / bytes,
                Isa::Sse2 => 16 / bytes,
                Isa::Scalar => 1,
            };
            assert_eq!((c.isa, c.lanes), (isa, lanes), "{isa} {name}");
        }
    }
    if let Some(isa) = Isa::ALL.into_iter().find(|i| !i.available()) {
        let e = sqrt::measure(isa, Precision::F32, 1, CPU_SECONDS).unwrap_err();
        assert!(e.to_string().contains(isa.name()), "{e}");
    }
}

#[test]
fn a_kernel_this_processor_lacks_is_an_error_not_a_crash() {
    if let Some(isa) = Isa::ALL.into_iter().find(|i| !i.available()) {
        let e = cpu::measure_isa(isa, Precision::F32, 1, CPU_SECONDS).unwrap_err();
        assert!(e.to_string().contains(isa.name()), "{e}");
    }
}

#[test]
fn a_wrong_result_fails_the_check() {
    let good = Check::new(100.0, 100.0 + 1e-6, 1e-6);
    assert!(good.ok && good.ensure("k").is_ok());
    let bad = Check::new(99.0, 100.0, 1e-6);
    assert!(!bad.ok);
    let msg = bad.ensure("the kernel").unwrap_err().to_string();
    assert!(msg.contains("the kernel") && msg.contains("99"), "{msg}");
    assert!(!Check::new(f64::NAN, 1.0, 1.0).ok, "NaN never passes");
}

#[test]
fn gpu_peak_kernel_sums_are_exact() {
    let Some(ctx) = context() else { return };
    eprintln!("adapter: {}", ctx.describe());
    // 1 and the cap exercise the loop's ends; each invocation's 16 chains start at k / 16 and
    // gain 2^-12 per update, 8 updates per iteration: their sum is 7.5 + 16 * 8 n / 4096.
    for iters in [1, 16, prsm::gpu::peak::MAX_ITERS] {
        let c = prsm::gpu::peak::run_checked(&ctx, iters, WORKGROUPS).expect("kernel runs");
        assert_eq!(
            c.expected,
            7.5 + 16.0 * 8.0 * f64::from(iters) / 4096.0,
            "the host's expected sum"
        );
        assert_eq!(c.got, c.expected, "sums are exact in f32 (iters {iters})");
        assert!(c.ok);
    }
}

#[test]
fn gpu_peak_is_positive_and_checked() {
    let Some(ctx) = context() else { return };
    let p = prsm::gpu::peak::measure(&ctx, GPU_SECONDS).expect("measures");
    assert!(p.gflops.is_finite() && p.gflops > 0.0, "{p:?}");
    assert!(p.check.ok, "{:?}", p.check);
    assert!(p.dispatches >= 1 && p.iterations <= prsm::gpu::peak::MAX_ITERS);
}

#[test]
fn flop_count_is_the_one_docs_performance_derives() {
    let f = StepFlops::new(5, 20);
    assert_eq!(f.total, flops_per_step(5, 20));
    // Relative to the package root, where cargo runs its tests (and benches/device.sh runs a
    // prebuilt copy of this binary: the build machine's absolute path is not there).
    let doc = std::fs::read_to_string("docs/performance.md").expect("docs/performance.md");
    // The doc's summary line and its table's parts, as the code computes them.
    for line in [
        format!("flops_per_step(5, 20) = {}", f.total),
        format!("| one interface_sum | 7 + 7 T | {} |", f.interface),
        format!("| one roller | 36 + 2 (7 + 7 T) | {} |", f.roller),
        format!(
            "| one right-hand side | 50 + R (36 + 2 (7 + 7 T)) | {} |",
            f.rhs
        ),
        format!(
            "| integrator | {} ({SHAFT_STATES} + {ROLLER_STATES} R) | {} |",
            STAGES * PER_STATE_PER_STAGE + PER_STATE_UPDATE,
            f.integrator
        ),
    ] {
        assert!(doc.contains(&line), "docs/performance.md lacks `{line}`");
    }
    // More rollers and threads only add work.
    assert!(flops_per_step(5, 21) > f.total && flops_per_step(6, 20) > f.total);
}
