//! How close prsm runs to the machine's limit: the measured floating-point peak of the CPU
//! ([`cpu`]) and of a GPU adapter ([`crate::gpu::peak`]), the CPU's square-root throughput
//! ([`sqrt`]), and the flop count of one RK4 step of the kernel ([`flops`]), from which `prsm
//! bench` reports GFLOP/s, the percent of peak and the lane engines' square-root bound.
//!
//! docs/performance.md derives the flop count and says how to read the figures.

pub mod cpu;
pub mod flops;
pub mod sqrt;

pub use cpu::{CpuPeak, Isa};
pub use flops::{flops_per_step, StepFlops};
pub use sqrt::SqrtCeiling;

/// A peak kernel's result against what it must be: the proof that the timed loop ran in full.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Check {
    /// What the kernel returned (the sum of its chains' final values).
    pub got: f64,
    /// What the recurrence gives, computed in f64 on the host.
    pub expected: f64,
    /// Relative tolerance the two must meet.
    pub tolerance: f64,
    /// True when |got − expected| ≤ tolerance · |expected|.
    pub ok: bool,
}

impl Check {
    /// The check of `got` against `expected` at relative `tolerance`.
    pub fn new(got: f64, expected: f64, tolerance: f64) -> Self {
        let ok = got.is_finite() && (got - expected).abs() <= tolerance * expected.abs();
        Check {
            got,
            expected,
            tolerance,
            ok,
        }
    }

    /// The relative difference |got − expected| / |expected|.
    pub fn relative_error(&self) -> f64 {
        (self.got - self.expected).abs() / self.expected.abs()
    }

    /// `Ok` when the check passed, else [`PeakError::Check`] naming `kernel`.
    pub fn ensure(&self, kernel: &str) -> Result<(), PeakError> {
        if self.ok {
            Ok(())
        } else {
            Err(PeakError::Check {
                kernel: kernel.to_string(),
                got: self.got,
                expected: self.expected,
                tolerance: self.tolerance,
            })
        }
    }
}

/// Errors of a peak measurement.
#[derive(Debug, thiserror::Error)]
pub enum PeakError {
    /// The kernel's result is not the recurrence's: the loop did not run as timed.
    #[error("{kernel}: result {got} differs from the expected {expected} by more than the relative tolerance {tolerance}")]
    Check {
        /// Which kernel.
        kernel: String,
        /// What it returned.
        got: f64,
        /// What it must return.
        expected: f64,
        /// Relative tolerance.
        tolerance: f64,
    },
    /// The kernel asked for does not run on this processor.
    #[error("the {0} peak kernel does not run on this processor")]
    Unsupported(&'static str),
    /// The GPU failed. The cause is a `crate::gpu::GpuError`, boxed because `gpu` sits above
    /// this module (its peak kernel returns a [`Check`]) and converts its errors with `?`.
    #[error("gpu: {0}")]
    Gpu(#[source] Box<dyn std::error::Error + Send + Sync>),
}
