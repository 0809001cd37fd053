//! The SIMD CPU engine (`cpu-simd`, `cpu-simd-f32`): the generic right-hand side and RK4 step
//! of `crate::model` and `crate::solver` run on lane vectors, several instances per vector, one
//! vector per worker thread, lanes refilled from a longest-first queue as their instances end
//! ([`engine`]). The lanes are AVX-512 registers ([`avx512`]) on x86-64 with AVX-512F, else
//! AVX registers ([`avx`]) with AVX2 and FMA, else the portable [`lanes::Pack`]: 16 f32 or 8
//! f64 lanes at 512 bits, 8 f32 or 4 f64 at 256 (docs/performance.md measured the 512-bit
//! lanes at 1.3 to 1.8 times the 256-bit ones on a Zen 5 EPYC, same bits).
//!
//! The right-hand side has the GPU kernel's structure (docs/model.md §13): the flank sums of
//! every thread without a branch (`contact::Every`; in f32 a fully engaged interface from its
//! series, `series::Engaged`), fused multiply-adds, exp, tanh and sin as
//! lane polynomials ([`math`]). It agrees with the scalar `cpu` backend of the same precision to
//! rounding (tests/simd.rs), and an instance's outcome is the same bits whatever lane, worker or
//! batch order it ran in, and whichever instruction set ([`Isa`]) was detected.

/// Evaluates `$body` with the type `$v` the lanes of `$precision` on the instruction set
/// `$isa` where this CPU has it: the AVX-512 registers, else the AVX registers with AVX2 and
/// FMA, else the portable lanes.
/// The one place that maps the two to a lane type.
macro_rules! with_lanes {
    ($precision:expr, $isa:expr, $v:ident => $body:expr) => {
        match ($precision, $isa.available()) {
            #[cfg(target_arch = "x86_64")]
            ($crate::batch::Precision::F64, $crate::simd::Isa::Avx512) => {
                type $v = $crate::simd::avx512::F64x8;
                $body
            }
            #[cfg(target_arch = "x86_64")]
            ($crate::batch::Precision::F32, $crate::simd::Isa::Avx512) => {
                type $v = $crate::simd::avx512::F32x16;
                $body
            }
            #[cfg(target_arch = "x86_64")]
            ($crate::batch::Precision::F64, $crate::simd::Isa::Avx2) => {
                type $v = $crate::simd::avx::F64x4;
                $body
            }
            #[cfg(target_arch = "x86_64")]
            ($crate::batch::Precision::F32, $crate::simd::Isa::Avx2) => {
                type $v = $crate::simd::avx::F32x8;
                $body
            }
            ($crate::batch::Precision::F64, _) => {
                type $v = $crate::simd::F64s;
                $body
            }
            ($crate::batch::Precision::F32, _) => {
                type $v = $crate::simd::F32s;
                $body
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
pub mod avx;
#[cfg(target_arch = "x86_64")]
pub mod avx512;
mod drive;
pub mod engine;
pub mod eval;
mod isa;
pub mod lanes;
pub mod math;
pub mod pack;
mod queue;

pub use eval::{eval_rhs, LaneRhs};
pub use isa::Isa;
pub use lanes::{F32s, F64s, Lanes, Pack};

use crate::batch::{BatchHint, BatchRun, Engine, FollowUps, Followed, Precision, Progress};
use crate::error::Result;
use crate::simulate::Instance;
use std::sync::atomic::AtomicBool;

/// Throughput of the SIMD engine over the scalar `cpu` one, roughly (measured on a 2-core AMD
/// EPYC: 4× in f64, 8–9× in f32, docs/performance.md): its first batch holds that many times
/// the scalar engine's instance-steps, about 1–2 s per thread, before the clock times the rest.
const SPEEDUP_OVER_SCALAR: u64 = 4;

/// Lane vectors' worth of instances per worker thread a batch holds at least, for vectors of
/// `lanes` lanes. A round of the sweep's stream that holds only cell checks is filled up to it
/// with speculative first runs (kept where the check ends at the spec's step), and a batch's
/// end, where lanes idle until its longest run is back, is a smaller share of a larger batch.
/// Measured on 2-core AMD EPYCs (docs/performance.md): at 8 lanes (Zen 3), fig12 took 52 rounds
/// and 13.7 s with fixed batches, 8 rounds and 7.6 s at 2 vectors; 4 was no faster, on fig12
/// (3 % more instance-steps in first runs made again) or the heterogeneous bench. At 16 lanes
/// (Zen 5), 4 vectors ran the heterogeneous bench 1.08 times as fast as 2 (median of 14 pairs
/// in turns).
fn vectors_per_worker(lanes: usize) -> usize {
    if lanes >= 16 {
        4
    } else {
        2
    }
}

/// The SIMD CPU RK4 backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimdEngine {
    /// Precision of the integration.
    pub precision: Precision,
    /// Instruction set of the hot loop, where this CPU has it, else the widest narrower one
    /// ([`Isa::available`]). The outcomes are the same bits on every one.
    pub isa: Isa,
}

impl SimdEngine {
    /// The engine for `precision` at the widest instruction set this CPU has, capped by
    /// `PRSM_SIMD_ISA` ([`Isa::ENV`]). A value that keys no instruction set leaves the widest,
    /// and every batch fails with a user error naming it ([`Engine::check_settings`]).
    pub fn new(precision: Precision) -> Self {
        SimdEngine {
            precision,
            isa: Isa::from_env().unwrap_or_else(|_| Isa::detect()),
        }
    }

    /// Lanes per vector.
    pub fn lanes(&self) -> usize {
        with_lanes!(self.precision, self.isa, V => V::LANES)
    }
}

impl Engine for SimdEngine {
    fn name(&self) -> &'static str {
        match self.precision {
            Precision::F64 => "cpu-simd",
            Precision::F32 => "cpu-simd-f32",
        }
    }
    fn describe(&self) -> String {
        format!(
            "CPU RK4 ({}), {} lanes ({}), {} threads",
            self.precision.name(),
            self.lanes(),
            self.isa.available().name(),
            rayon::current_num_threads()
        )
    }
    fn run_batch_until(
        &self,
        batch: &[Instance],
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<BatchRun> {
        self.check_settings()?;
        let isa = self.isa.available();
        with_lanes!(self.precision, isa, V => engine::run_batch::<V>(batch, isa, progress, cancel))
    }
    fn follows_up(&self) -> bool {
        true
    }
    fn run_batch_following(
        &self,
        batch: &[Instance],
        follow: &dyn FollowUps,
        progress: Progress<'_>,
        cancel: &AtomicBool,
    ) -> Result<Followed> {
        self.check_settings()?;
        let isa = self.isa.available();
        with_lanes!(self.precision, isa, V => engine::run_lanes::<V>(batch, isa, follow, progress, cancel))
    }
    fn fixed_step(&self) -> bool {
        true
    }
    fn check_settings(&self) -> Result<()> {
        Isa::from_env().map(|_| ())
    }
    fn cpu_flank_sqrt(&self) -> Option<Precision> {
        Some(self.precision)
    }
    fn batch_hint(&self) -> BatchHint {
        let workers = rayon::current_num_threads().max(1);
        BatchHint::cpu_lanes(
            SPEEDUP_OVER_SCALAR,
            self.lanes() * workers * vectors_per_worker(self.lanes()),
        )
    }
}
