//! Thread-flank contact law (docs/model.md §4): switched Hertz spring with damping, pushing only.

use super::real::Real;

/// Force of one flank with penetration `delta` (m) closing at `delta_dot` (m/s):
/// max(K δ^{3/2} + c δ̇, 0) when δ > 0, else 0. N.
#[inline(always)]
pub fn flank_force<T: Real>(k: T, c: T, delta: T, delta_dot: T) -> T {
    if delta > T::zero() {
        (k * delta * delta.sqrt() + c * delta_dot).max(T::zero())
    } else {
        T::zero()
    }
}

/// Elastic energy of one flank, (2/5) K δ^{5/2} for δ > 0, J.
#[inline(always)]
pub fn flank_energy<T: Real>(k: T, delta: T) -> T {
    if delta > T::zero() {
        T::c(0.4) * k * delta * delta * delta.sqrt()
    } else {
        T::zero()
    }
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

/// Flank sums of one interface at approach `z` (m) and approach rate `z_dot` (m/s).
///
/// `clearances` must be sorted ascending: once c_j ≥ |z| neither flank of this or any later
/// thread can touch, so the loop stops there (the sum is order-independent by construction and
/// the order is fixed, so results stay deterministic). Mirrors `interface_sum` in the WGSL.
#[inline(always)]
pub fn interface_sum<T: Real>(k: T, c: T, z: T, z_dot: T, clearances: &[T]) -> FlankSum<T> {
    let mut s = FlankSum {
        force: T::zero(),
        magnitude: T::zero(),
        elastic: T::zero(),
    };
    let az = z.abs();
    for &cj in clearances {
        if cj >= az {
            break;
        }
        let dp = z - cj;
        if dp > T::zero() {
            let e = k * dp * dp.sqrt();
            let f = (e + c * z_dot).max(T::zero());
            s.force += f;
            s.magnitude += f;
            s.elastic += e;
        }
        let dm = -z - cj;
        if dm > T::zero() {
            let e = k * dm * dm.sqrt();
            let f = (e - c * z_dot).max(T::zero());
            s.force -= f;
            s.magnitude += f;
            s.elastic -= e;
        }
    }
    s
}

/// Elastic energy stored in one interface's flanks at approach `z`, J.
pub fn interface_energy<T: Real>(k: T, z: T, clearances: &[T]) -> T {
    let mut e = T::zero();
    for &cj in clearances {
        e += flank_energy(k, z - cj) + flank_energy(k, -z - cj);
    }
    e
}
