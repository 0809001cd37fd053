//! Thread-flank contact law (docs/model.md §4): switched Hertz spring with damping, pushing only.
//!
//! Written branch-free (comparisons to masks and [`Value::select`]), so the same code runs on one
//! float and on a vector of lanes; on one float the select gives exactly what the branch gave.

use super::real::Value;

/// Force of one flank with penetration `delta` (m) closing at `delta_dot` (m/s):
/// max(K δ^{3/2} + c δ̇, 0) when δ > 0, else 0. N.
#[inline(always)]
pub fn flank_force<T: Value>(k: T, c: T, delta: T, delta_dot: T) -> T {
    let zero = T::zero();
    let f = (k * delta * delta.sqrt() + c * delta_dot).max(zero);
    T::select(delta.gt(zero), f, zero)
}

/// Elastic energy of one flank, (2/5) K δ^{5/2} for δ > 0, J.
#[inline(always)]
pub fn flank_energy<T: Value>(k: T, delta: T) -> T {
    let zero = T::zero();
    let e = T::c(0.4) * k * delta * delta * delta.sqrt();
    T::select(delta.gt(zero), e, zero)
}

/// Sums over the n thread pairs of one roller interface.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlankSum<T> {
    /// Interface force f = Σ_j (F⁺ − F⁻), N (positive pushes the approach z back).
    pub force: T,
    /// Summed flank force Σ_j (F⁺ + F⁻), N (divided by cos β cos λ it is the normal force).
    pub magnitude: T,
    /// Elastic part Σ_j K((δ⁺)^{3/2} − (δ⁻)^{3/2}), N; f minus this is the damping force.
    pub elastic: T,
}

/// Hertz spring K δ^{3/2} of a penetration `d`, m; NaN where d < 0, which the callers mask out
/// (a select, unlike a product with 0, drops a NaN).
#[inline(always)]
fn spring<T: Value>(k: T, d: T) -> T {
    k * d * d.sqrt()
}

/// max(x, 0) where it matters here: x where x > 0, else +0 (also for NaN, as `f64::max`). Only
/// −0 maps differently (to +0), and the sums it feeds never hold −0, so their bits are the
/// same; a compare and a mask instead of the NaN-aware max's three instructions.
#[inline(always)]
fn positive<T: Value>(x: T) -> T {
    let zero = T::zero();
    T::select(x.gt(zero), x, zero)
}

/// Number of leading threads of `clearances` (ascending) with a negative clearance in some lane:
/// only there can the flank on the far side of z touch.
#[inline(always)]
fn interfering<T: Value>(clearances: &[T]) -> usize {
    clearances
        .iter()
        .take_while(|c| T::any(c.lt(T::zero())))
        .count()
}

/// Flank sums of one interface at approach `z` (m) and approach rate `z_dot` (m/s).
///
/// `clearances` must be sorted ascending. Branch-free, split in two: the leading threads with
/// a negative clearance (interference; none without it) get both flanks, F⁺ then F⁻, as docs/model.md §4 writes them; every later thread (c_j ≥ 0) can touch
/// only on z's side, so it costs one square root, and an open flank adds exactly +0, so threads
/// that cannot touch (c_j ≥ |z|, padding) change nothing; the loop stops at the first thread
/// with c_j ≥ |z| in every lane. (The WGSL `interface_sum` instead evaluates z's side for every
/// thread and, in its interference kernel, the opposite flank for every thread too, which adds
/// the same terms and exact zeros.) Unlike the WGSL, the sums keep the
/// order of a loop over the threads that adds F⁺ and subtracts F⁻ as it goes: z's side is
/// accumulated with the sign σ = sign z folded in at both ends (round to nearest is symmetric),
/// so the result is bit for bit that loop's (docs/model.md §13).
#[inline(always)]
pub fn interface_sum<T: Value>(k: T, c: T, z: T, z_dot: T, clearances: &[T]) -> FlankSum<T> {
    let zero = T::zero();
    let lead = interfering(clearances);
    let mut force = zero;
    let mut magnitude = zero;
    let mut elastic = zero;
    for &cj in &clearances[..lead] {
        let dp = z - cj;
        let ep = spring(k, dp);
        let touch = dp.gt(zero);
        let fp = T::select(touch, positive(ep + c * z_dot), zero);
        force += fp;
        magnitude += fp;
        elastic += T::select(touch, ep, zero);
        let dm = -z - cj;
        let em = spring(k, dm);
        let touch = dm.gt(zero);
        let fm = T::select(touch, positive(em - c * z_dot), zero);
        force -= fm;
        magnitude += fm;
        elastic -= T::select(touch, em, zero);
    }
    // z's side: F⁺ for z ≥ 0, F⁻ (subtracted) for z < 0. Accumulating −(running sum) for z < 0
    // and negating at the end gives the same bits as subtracting each term (0 − x, not −x, so
    // that a zero sum stays +0 as in the loop).
    let az = z.abs();
    let pos = z.ge(zero);
    let cz = T::select(pos, c * z_dot, -(c * z_dot));
    let mut fa = T::select(pos, force, zero - force);
    let mut ea = T::select(pos, elastic, zero - elastic);
    for &cj in &clearances[lead..] {
        // Ascending: once no lane has c_j < |z|, no later thread touches either (and adds +0).
        if !T::any(cj.lt(az)) {
            break;
        }
        let d = az - cj;
        let e = spring(k, d);
        let touch = d.gt(zero);
        let f = T::select(touch, positive(e + cz), zero);
        fa += f;
        magnitude += f;
        ea += T::select(touch, e, zero);
    }
    FlankSum {
        force: T::select(pos, fa, zero - fa),
        magnitude,
        elastic: T::select(pos, ea, zero - ea),
    }
}

/// How the right-hand side forms an interface's flank sums ([`super::rhs::rhs_with`]).
pub trait FlankSums {
    /// Flank sums of one interface at approach `z` (m) and rate `z_dot` (m/s), over
    /// `clearances` sorted ascending, whose series data (`Plant::series`) is `series`.
    fn sum<T: Value>(k: T, c: T, z: T, z_dot: T, clearances: &[T], series: &[T]) -> FlankSum<T>;
}

/// [`interface_sum`]: both flanks of the leading threads with a negative clearance, z's side of
/// the rest up to the first thread no lane touches, in the order of the loop of docs/model.md
/// §4 (the scalar CPU paths and the reference).
#[derive(Debug, Clone, Copy)]
pub struct Leading;

impl FlankSums for Leading {
    #[inline(always)]
    fn sum<T: Value>(k: T, c: T, z: T, z_dot: T, clearances: &[T], _: &[T]) -> FlankSum<T> {
        interface_sum(k, c, z, z_dot, clearances)
    }
}

/// One flank of [`Every`] at penetration `d` closing at `cz` (c ż with the flank's sign):
/// (force, elastic part). K δ^{3/2} is exactly +0 for an open flank (K · max(d, 0) = +0), which
/// the force must mask (ż may push).
#[inline(always)]
fn every_flank<T: Value>(k: T, d: T, cz: T) -> (T, T) {
    let zero = T::zero();
    let dp = d.positive();
    let kd = k * dp;
    let s = dp.sqrt();
    (
        T::select(d.gt(zero), kd.mul_add(s, cz).positive(), zero),
        kd * s,
    )
}

/// The GPU kernel's algorithm (shaders/model.wgsl `interface_sum`): z's side of every thread
/// with no branch and no early exit, the damped force fused (`mul_add`), and, with
/// `INTERFERENCE`, the far side of the leading threads with a negative clearance in some lane
/// (the kernel takes the far side of every thread; the threads after those add exactly +0
/// there, so the sums have the same bits). The same sums as [`Leading`] up to rounding: an
/// open flank adds exactly +0, and without a negative clearance the far side never touches
/// (a lane vector takes `INTERFERENCE = false` only while none of its lanes has one). For lane
/// vectors, which run every lane to the end anyway.
#[derive(Debug, Clone, Copy)]
pub struct Every<const INTERFERENCE: bool>;

impl<const INTERFERENCE: bool> FlankSums for Every<INTERFERENCE> {
    #[inline(always)]
    fn sum<T: Value>(k: T, c: T, z: T, z_dot: T, clearances: &[T], _: &[T]) -> FlankSum<T> {
        let side = ZSide::new(c, z, z_dot);
        let sums = every_sums(k, side.az, side.cz, clearances);
        side.with_far_side::<INTERFERENCE>(k, clearances, sums)
    }
}

/// z's side of an interface at approach z: |z|, the sign of z and the z-side flank's closing
/// rate σ c ż (σ = sign z; the far flank closes at −σ c ż). Values, not a closure, cross from
/// the z-side sums to [`ZSide::with_far_side`]: a closure there was compiled out of line,
/// without the vector ISA of its caller, and made interfering lane vectors 30× slower.
#[derive(Clone, Copy)]
pub(super) struct ZSide<T: Value> {
    /// |z|, m.
    pub az: T,
    /// z ≥ 0, per lane.
    pub pos: T::Mask,
    /// σ c ż, N.
    pub cz: T,
}

impl<T: Value> ZSide<T> {
    #[inline(always)]
    pub fn new(c: T, z: T, z_dot: T) -> Self {
        let pos = z.ge(T::zero());
        ZSide {
            az: z.abs(),
            pos,
            cz: T::select(pos, c * z_dot, -(c * z_dot)),
        }
    }

    /// The sums of [`Every`] (and of `series::Engaged`) from their z-side sums `(fa, ea)` =
    /// (Σ force, Σ elastic part): with `INTERFERENCE`, the far side of the leading threads with
    /// a negative clearance in some lane is added.
    #[inline(always)]
    pub fn with_far_side<const INTERFERENCE: bool>(
        self,
        k: T,
        clearances: &[T],
        (fa, ea): (T, T),
    ) -> FlankSum<T> {
        let zero = T::zero();
        let (mut fb, mut eb) = (zero, zero);
        if INTERFERENCE {
            // The far flank opens at −|z| − c_j ≤ 0 wherever c_j ≥ 0, and an open flank adds
            // exactly +0 to sums that start at +0: only the leading threads with a negative
            // clearance in some lane can change them (the clearances are sorted ascending).
            for &cj in &clearances[..interfering(clearances)] {
                let (f, e) = every_flank(k, -self.az - cj, -self.cz);
                fb += f;
                eb += e;
            }
        }
        FlankSum {
            force: T::select(self.pos, fa - fb, fb - fa),
            magnitude: fa + fb,
            elastic: T::select(self.pos, ea - eb, eb - ea),
        }
    }
}

/// The z-side sums of [`Every`] at |z| = `az`, the flank closing at `cz` (c ż with z's sign):
/// (Σ force, Σ elastic part) over every thread, no branch.
#[inline(always)]
pub(super) fn every_sums<T: Value>(k: T, az: T, cz: T, clearances: &[T]) -> (T, T) {
    let (mut fa, mut ea) = (T::zero(), T::zero());
    for &cj in clearances {
        let (f, e) = every_flank(k, az - cj, cz);
        fa += f;
        ea += e;
    }
    (fa, ea)
}

/// Elastic energy stored in one interface's flanks at approach `z`, J: split as
/// [`interface_sum`], the same sum as both flanks of every thread.
#[inline(always)]
pub fn interface_energy<T: Value>(k: T, z: T, clearances: &[T]) -> T {
    let lead = interfering(clearances);
    let mut e = T::zero();
    for &cj in &clearances[..lead] {
        e += flank_energy(k, z - cj) + flank_energy(k, -z - cj);
    }
    let az = z.abs();
    for &cj in &clearances[lead..] {
        e += flank_energy(k, az - cj);
    }
    e
}
