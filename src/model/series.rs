//! The flank sums of a fully engaged interface as a series (docs/model.md §13, "Engaged
//! interfaces"): the f32 lane engines' way round the square root of every thread.
//!
//! Where every thread of an interface touches on z's side, its z-side spring sum is
//! Σ_j (|z| − c_j)^{3/2}. With the midrange m and half-range h of the (sorted) clearances,
//! x_j = (c_j − m) / h ∈ [−1, 1], u = |z| − m and w = h / u,
//!
//! Σ_j (u − h x_j)^{3/2} = u^{3/2} Σ_k b_k P_k w^k,  b_k = (−1)^k binom(3/2, k),  P_k = Σ_j x_j^k,
//!
//! a polynomial in w whose coefficients b_k P_k depend on the clearances alone and are formed
//! once per instance ([`block`]). For w ≤ [`W_MAX`] its [`TERMS`] terms leave less than
//! 2 × 10⁻⁷ of the sum out ([`TRUNCATION`]), below f32 rounding of a 20-thread sum; one square root, one
//! division and [`TERMS`] fused multiply-adds replace one square root and a dozen operations per
//! thread. The series holds only where every lane's sum has no clamp either: the weakest flank's
//! damped force K δ_min^{3/2} + c ż is not negative, so no thread's force is cut at zero.
//! Elsewhere a lane takes the thread loop, and a lane whose flanks are all open takes +0 (what
//! the loop gives there), so a lane's sums never depend on the other lanes of its vector.

use super::contact::{every_sums, FlankSum, FlankSums, ZSide};
use super::real::Value;

/// Terms of the series (powers w⁰ … w^(TERMS−1)).
pub const TERMS: usize = 14;

/// Largest w = h / u the series is taken at: its tail beyond [`TERMS`] terms is then at most
/// [`TRUNCATION`] of the sum (the worst case, every x_j = 1, bounds it).
pub const W_MAX: f64 = 0.5;

/// Bound on the series' relative truncation error for w ≤ [`W_MAX`] (checked by
/// `the_truncation_bound_holds` below): a few f32 ulps, the rounding of the thread loop.
pub const TRUNCATION: f64 = 2e-7;

/// Values per interface block of `Plant::series`: m, m's rounding residual, h, c_max, n, then
/// the [`TERMS`] coefficients b_k P_k.
pub const BLOCK: usize = 5 + TERMS;

/// b_k = (−1)^k binom(3/2, k), k < [`TERMS`].
fn binomials() -> [f64; TERMS] {
    let mut b = [0.0; TERMS];
    let mut c = 1.0;
    for (k, bk) in b.iter_mut().enumerate() {
        *bk = c;
        c *= -(1.5 - k as f64) / (k as f64 + 1.0);
    }
    b
}

/// The series data of one interface block: [m, m − round(m), h, c_max, n, b_0 P_0, …] for its
/// clearances sorted ascending, in f64, where `round` is the rounding to the float the block
/// is evaluated in. u = |z| − m then takes m as round(m) plus its residual: a single rounded m
/// would shift every thread's penetration by the same error (up to half an f32 ulp of the
/// clearance, 1e-12 m at 20 µm), which near contact, at u of a tenth of a micrometre, biased
/// the sums by a few parts per million where the thread loop's own roundings, one per
/// clearance, largely cancel.
pub fn block(sorted: &[f64], round: impl Fn(f64) -> f64) -> [f64; BLOCK] {
    let (lo, hi) = (sorted[0], sorted[sorted.len() - 1]);
    let (m, h) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    let mut out = [0.0; BLOCK];
    out[0] = m;
    out[1] = m - round(m);
    out[2] = h;
    out[3] = hi;
    out[4] = sorted.len() as f64;
    let b = binomials();
    for &c in sorted {
        let x = if h > 0.0 { (c - m) / h } else { 0.0 };
        let mut p = 1.0;
        for k in 0..TERMS {
            out[5 + k] += b[k] * p;
            p *= x;
        }
    }
    out
}

/// Σ_k coef[k] w^k by Estrin's scheme: pairs, then pairs of pairs, so that the chain of
/// dependent operations is 4 fused multiply-adds deep instead of Horner's 13 (the series sits
/// on the right-hand side's critical path between the division and the forces).
#[inline(always)]
fn estrin<T: Value>(w: T, coef: &[T]) -> T {
    debug_assert_eq!(coef.len(), TERMS);
    let w2 = w * w;
    let w4 = w2 * w2;
    let w8 = w4 * w4;
    let q0 = pair(coef, w, 1).mul_add(w2, pair(coef, w, 0));
    let q1 = pair(coef, w, 3).mul_add(w2, pair(coef, w, 2));
    let q2 = pair(coef, w, 5).mul_add(w2, pair(coef, w, 4));
    let r0 = q1.mul_add(w4, q0);
    let r1 = pair(coef, w, 6).mul_add(w4, q2);
    r1.mul_add(w8, r0)
}

/// coef[2i] + coef[2i + 1] w, Estrin's first level. A function, not a closure: a closure is
/// inlined only as LLVM's budget allows, and where the right-hand side grew it was compiled out
/// of line, without the vector ISA of its caller (the lane rate fell to 70 %,
/// docs/performance.md).
#[inline(always)]
fn pair<T: Value>(coef: &[T], w: T, i: usize) -> T {
    coef[2 * i + 1].mul_add(w, coef[2 * i])
}

/// One float as a 0/1 flag of a mask, so that masks combine by products.
#[inline(always)]
fn flag<T: Value>(m: T::Mask) -> T {
    T::select(m, T::c(1.0), T::zero())
}

/// [`super::contact::Every`] with the z-side sums of every lane whose interface is fully
/// engaged taken from the series (module docs), and the thread loop run only where some lane
/// needs it; with `INTERFERENCE`, the far side as `Every` takes it. For the f32 lane engines,
/// where the series is as exact as the loop.
#[derive(Debug, Clone, Copy)]
pub struct Engaged<const INTERFERENCE: bool>;

impl<const INTERFERENCE: bool> FlankSums for Engaged<INTERFERENCE> {
    #[inline(always)]
    fn sum<T: Value>(k: T, c: T, z: T, z_dot: T, clearances: &[T], series: &[T]) -> FlankSum<T> {
        let side = ZSide::new(c, z, z_dot);
        let sums = engaged_sums(k, side.az, side.cz, clearances, series);
        side.with_far_side::<INTERFERENCE>(k, clearances, sums)
    }
}

/// The z-side sums (Σ force, Σ elastic part) at |z| = `az`, the flank closing at `cz`: from the
/// series in every lane where it holds, from the thread loop in the others.
#[inline(always)]
fn engaged_sums<T: Value>(k: T, az: T, cz: T, clearances: &[T], series: &[T]) -> (T, T) {
    let zero = T::zero();
    let one = T::c(1.0);
    let (m, m_lo, h, c_max, n) = (series[0], series[1], series[2], series[3], series[4]);
    // Near contact |z| − m is exact (Sterbenz: the two are within a factor of two), and the
    // residual leaves u with the rounding of |z| alone, as the thread loop's |z| − c_j.
    let u = (az - m) - m_lo;
    // Engaged: u > 0 and w = h / u ≤ W_MAX; then the weakest flank's penetration
    // δ_min = |z| − c_max = u − h is at least h and positive.
    let engaged = flag::<T>(u.gt(zero)) * flag::<T>(u.ge(h * T::c(1.0 / W_MAX)));
    // No clamp: c ż ≥ 0, or K δ_min^{3/2} ≥ −c ż, squared (both sides positive).
    let d = az - c_max;
    let k_d3 = k * k * d * d * d;
    let unclamped = flag::<T>(cz.ge(zero)).max(flag::<T>(k_d3.ge(cz * cz)));
    let series_lane = (engaged * unclamped).gt(zero);
    // Some flank touches (|z| > c_min); where none does, the loop's sums are +0.
    let touching = az.gt(clearances[0]);
    let loop_lane = flag::<T>(touching) * (one - flag::<T>(series_lane));
    let (mut fa, mut ea) = (zero, zero);
    if T::any(loop_lane.gt(zero)) {
        (fa, ea) = every_sums(k, az, cz, clearances);
    }
    if T::any(series_lane) {
        let w = h / u;
        let spring = k * (u * u.sqrt()) * estrin(w, &series[5..]);
        fa = T::select(series_lane, n.mul_add(cz, spring), fa);
        ea = T::select(series_lane, spring, ea);
    }
    (fa, ea)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tail of the series beyond its terms, at w = W_MAX with every x_j = 1 (all terms
    /// from k = 2 on are positive there, so this bounds every other case), relative to the
    /// smallest the sum can be there, (1 − W_MAX)^{3/2} per thread.
    #[test]
    fn the_truncation_bound_holds() {
        let mut c = 1.0;
        let mut tail = 0.0;
        for k in 0..400 {
            if k >= TERMS {
                tail += c * W_MAX.powi(k as i32);
            }
            c *= -(1.5 - k as f64) / (k as f64 + 1.0);
        }
        let rel = tail / (1.0 - W_MAX).powf(1.5);
        assert!(rel <= TRUNCATION, "{rel:e} > {TRUNCATION:e}");
        assert!(
            rel > 0.1 * TRUNCATION,
            "{rel:e}: the bound is loose, TERMS could shrink"
        );
    }

    /// docs/model.md §13 states the series' reach, terms and truncation: those of this module.
    #[test]
    fn the_model_doc_states_these_constants() {
        let doc = include_str!("../../docs/model.md").replace('\n', " ");
        let line =
            format!("w ≤ {W_MAX} with {TERMS} terms (truncation below {TRUNCATION:e} of the sum)");
        assert!(doc.contains(&line), "docs/model.md lacks `{line}`");
    }

    /// The coefficients of a block sum to the series of its clearances: at w → 0 the
    /// polynomial is n, and the first-order coefficient is −(3/2) Σ x_j.
    #[test]
    fn a_block_holds_the_power_sums() {
        let c = [1e-6, 2e-6, 4e-6, 5e-6];
        let f32_round = |v: f64| v as f32 as f64;
        let b = block(&c, f32_round);
        assert_eq!((b[0], b[3], b[4]), (3e-6, 5e-6, 4.0));
        assert!((b[2] - 2e-6).abs() < 1e-18);
        // The residual carries what rounding m to f32 drops: a nonzero part of an ulp here.
        assert_eq!(f32_round(b[0]) + b[1], 3e-6);
        assert!(b[1] != 0.0 && b[1].abs() <= 0.5 * f64::from(f32::EPSILON) * 3e-6);
        assert_eq!(block(&c, |v| v)[1], 0.0);
        assert_eq!(b[5], 4.0);
        let sum_x: f64 = c.iter().map(|&x| (x - 3e-6) / 2e-6).sum();
        assert!((b[6] + 1.5 * sum_x).abs() < 1e-12);
    }
}
