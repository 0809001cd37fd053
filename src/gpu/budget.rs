//! The llvmpipe / lavapipe loop-budget workaround.
//!
//! Mesa's software rasterisers (gallivm, behind llvmpipe and lavapipe) count the iterations of
//! every loop of one shader invocation together and, once the count reaches
//! `LP_MAX_TGSI_LOOP_ITERATIONS` = 65535, end every loop of that invocation, silently. A
//! dispatch of many RK4 steps would then stop mid-chunk with a plausible but wrong state. The
//! engine avoids this in two ways:
//!
//! - by construction: on CPU-type adapters the chunk of steps per dispatch is sized here so that
//!   an upper bound of the kernel's loop iterations stays below the budget ([`budget_chunk`]);
//! - by detection: the kernel marks an instance `STATUS_LOOP_LIMIT` when a dispatch advanced it
//!   fewer steps than asked, and the engine repeats the sub-batch with half the chunk.
//!
//! The `// #unroll` expansion (src/gpu/shader.rs) removes most loops from the count; what stays
//! is counted below.

use super::pack::Prepared;
use super::shader::{ShaderShape, UNROLL_ROLLERS_MAX, UNROLL_THREADS_MAX};

/// gallivm's `LP_MAX_TGSI_LOOP_ITERATIONS`: iterations of all loops of one invocation together.
const LLVMPIPE_LOOP_LIMIT: u64 = 65_535;
/// Kept free of the budget (loops the bound does not count: the probe channel switch and the like).
const LOOP_MARGIN: u64 = 512;

/// The default budget of an adapter: the gallivm limit less a margin on CPU-type adapters (the
/// Mesa software rasterisers), none elsewhere.
pub(super) fn default_loop_budget(device_type: wgpu::DeviceType) -> Option<u64> {
    (device_type == wgpu::DeviceType::Cpu).then_some(LLVMPIPE_LOOP_LIMIT - LOOP_MARGIN)
}

/// Most steps per dispatch such that no invocation of a sub-batch run by the kernel `shape`
/// exceeds `budget`: an upper bound of the kernel's loop iterations (every thread loop running
/// to the end, no unrolling). `u32::MAX` without a budget.
pub(super) fn budget_chunk(
    budget: Option<u64>,
    preps: &[&mut Prepared],
    shape: &ShaderShape,
) -> u32 {
    let Some(budget) = budget else {
        return u32::MAX;
    };
    let r = shape.rollers as usize;
    // Loops left after `// #unroll` expansion: the chunk loop and the 4-stage loop per step
    // (plus the probe check), and per probe sample its while-loop, the 8-channel loop and
    // possibly an energy.
    //
    // Thread loops longer than the unroll limit stay loops: 2R of them per evaluation, twice
    // that in a kernel built for interference (the loop over the other flank). Both clearance
    // layouts have the same loops (they differ in where `clr` reads, not in control flow), so
    // one bound serves both.
    let t = preps.first().map_or(0, |p| p.gpu.threads.max(1)) as u64;
    let flank_loops = if shape.features.interference { 2 } else { 1 };
    let rolled = if t > UNROLL_THREADS_MAX as u64 {
        flank_loops * 2 * r as u64 * (t + 1)
    } else {
        0
    } + if r > UNROLL_ROLLERS_MAX as usize {
        r as u64 + 1
    } else {
        0
    };
    let per_eval = rolled;
    let per_step = 1 + 4 + 1 + 4 * per_eval;
    let per_probe = 1 + 8 + per_eval;
    let rate = preps
        .iter()
        .map(|p| {
            if p.probe_floats == 0 {
                0.0
            } else {
                (p.gpu.probe_samples - 1) as f64 / p.gpu.steps as f64
            }
        })
        .fold(0.0, f64::max);
    let fixed = 2 * per_step + 2 * per_probe + rolled + 2;
    let room = budget.saturating_sub(fixed) as f64;
    ((room / (per_step as f64 + rate * per_probe as f64)).floor() as u32).max(1)
}
