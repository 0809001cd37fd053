//! Floating-point operations of one RK4 step of the GPU kernel (shaders/model.wgsl and
//! shaders/rk4.wgsl), counted operation by operation in docs/performance.md ("Flops per
//! step"), whose numbers are these constants.
//!
//! Convention: +, −, × count 1 each, a × b + c counts 2 (fused or not), ÷, √, exp, sin, cos and
//! tanh count 1 each. Comparisons, select, min, max, abs, clamp, negation, conversions,
//! integer and index work, loads and stores count 0. The count is of the harmonic scenario
//! with no interfering thread (every clearance ≥ 0, as the default model has), outside the
//! metric window, with no probe sample due: the steps that make up nearly all of a run.
//!
//! The operation counts restate the WGSL by reading it (docs/performance.md lists each
//! operation); the state entries they multiply come from [`Layout`].

use crate::model::Layout;

/// Flops of one flank of one thread in `interface_sum` (z-side, branch-free, evaluated for
/// every thread whether it touches or not): δ = |z| − c (1), K δ √δ (3), the damped force
/// e + σcż and its sum (2), the elastic sum (1).
pub const PER_FLANK: u64 = 7;
/// Flops of one `interface_sum` call beyond its flanks: σ c ż (2), the returned force, magnitude
/// and elastic sums (5).
pub const PER_INTERFACE: u64 = 7;
/// Flops of one interfering thread's second flank (only where a clearance is negative): as
/// [`PER_FLANK`].
pub const PER_NEGATIVE_CLEARANCE: u64 = 7;
/// Flops per roller in `rhs` beyond its two interface sums: approach rates (4), penetrations
/// (2), normal forces (3), LuGre β̇ (4) and F_L (5), roller acceleration (2), the force,
/// friction and normal-force sums (5), flank and LuGre power (11).
pub const PER_ROLLER: u64 = 36;
/// Flops of `rhs` independent of rollers and threads: the harmonic drive (phase 3, load 2),
/// slip, input torque, slide speed (5), Stribeck (6), rolling torque (5), shaft and nut
/// accelerations (13), power in, dissipated and the net work rate (13), the three window
/// integrands (3).
pub const PER_RHS: u64 = 50;
/// Flops per state entry per stage: the k₂ + k₃ sum (1, computed every stage by the
/// branch-free select) and the next stage's input y + h k (2).
pub const PER_STATE_PER_STAGE: u64 = 3;
/// Flops per state entry of the step's update y + dt/6 (k₁ + 2 (k₂ + k₃) + k₄).
pub const PER_STATE_UPDATE: u64 = 5;
/// Flops of the step point's observation outside the metric window: the nut displacement.
pub const PER_OBSERVATION: u64 = 5;
/// Extra flops of a step point inside the metric window (harmonic): the phase (2), the
/// trapezoid weight (2), cos and sin (2), the weighted terms (2) and two compensated sums (10).
pub const PER_WINDOW_OBSERVATION: u64 = 18;
/// Right-hand-side evaluations per RK4 step.
pub const STAGES: u64 = 4;
/// State entries that are not per roller (docs/model.md §3: φ, ω, x_S, v_S, v_N; then W, A and
/// the three window integrals), from the state layout.
pub const SHAFT_STATES: u64 = Layout::new(0).len() as u64;
/// State entries per roller (z_SR, z_RN, v_R, β), from the state layout.
pub const ROLLER_STATES: u64 = (Layout::new(1).len() - Layout::new(0).len()) as u64;

/// The count of one RK4 step, by part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct StepFlops {
    /// Rollers of the model.
    pub rollers: u64,
    /// Threads per roller and interface.
    pub threads: u64,
    /// One `interface_sum` (both flanks of its threads and the sums), flop.
    pub interface: u64,
    /// One roller's share of one right-hand side (two interfaces and the rest), flop.
    pub roller: u64,
    /// One right-hand side, flop.
    pub rhs: u64,
    /// The four stages' state updates and the step's update, flop.
    pub integrator: u64,
    /// The step point's observation, flop.
    pub observation: u64,
    /// One RK4 step in all, flop.
    pub total: u64,
}

impl StepFlops {
    /// The count for `rollers` rollers of `threads` threads each, no interference.
    pub fn new(rollers: u64, threads: u64) -> Self {
        let interface = PER_INTERFACE + threads * PER_FLANK;
        let roller = PER_ROLLER + 2 * interface;
        let rhs = PER_RHS + rollers * roller;
        let states = SHAFT_STATES + ROLLER_STATES * rollers;
        let integrator = states * (STAGES * PER_STATE_PER_STAGE + PER_STATE_UPDATE);
        let observation = PER_OBSERVATION;
        StepFlops {
            rollers,
            threads,
            interface,
            roller,
            rhs,
            integrator,
            observation,
            total: STAGES * rhs + integrator + observation,
        }
    }
}

/// Flops of one RK4 step of the kernel for `rollers` × `threads` ([`StepFlops::total`]): 7,315
/// for the default 5 × 20.
pub fn flops_per_step(rollers: u64, threads: u64) -> u64 {
    StepFlops::new(rollers, threads).total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integrator's share is per state entry: for every roller count it must cover exactly
    /// the kernel's NS = `Layout::new(R).len()` entries.
    #[test]
    fn the_integrator_counts_every_state_entry() {
        for r in [1, 5, 16] {
            let per_entry = STAGES * PER_STATE_PER_STAGE + PER_STATE_UPDATE;
            assert_eq!(
                StepFlops::new(r, 20).integrator,
                Layout::new(r as usize).len() as u64 * per_entry,
                "R = {r}"
            );
        }
    }

    #[test]
    fn default_model_count_is_the_documented_one() {
        let f = StepFlops::new(5, 20);
        assert_eq!(f.interface, 147);
        assert_eq!(f.roller, 330);
        assert_eq!(f.rhs, 1700);
        assert_eq!(f.integrator, 510);
        assert_eq!(f.total, 7315);
    }
}
