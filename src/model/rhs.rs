//! The right-hand side (docs/model.md §6) and the energy terms (§7), generic over the number
//! type: one float (f32, f64) or a vector of lanes (`crate::simd`), branch-free.
//! `shaders/model.wgsl` follows it operation for operation, except inside the flank sums, which
//! are a type parameter of [`rhs_with`] (contact.rs `FlankSums`). The scalar paths ([`rhs`],
//! `Leading`) give both flanks only to the leading threads with a negative clearance and stop
//! at the first thread no lane can touch; the WGSL, and the lane engines with `Every` (the f32
//! lanes through `series::Engaged`, which takes a fully engaged interface from its series and
//! the rest from `Every`'s loop), evaluate z's side of every thread and, where some clearance
//! is negative, the opposite flank (the WGSL of every thread, `Every` of the leading threads
//! with a negative clearance in some lane), which adds the same terms and exact zeros. `rhs_parity_random_states` in tests/gpu.rs and
//! tests/simd.rs proves they agree.

use super::contact::{interface_energy, FlankSums, Leading};
use super::friction::{lugre, rolling_torque, stribeck};
use super::plant::Plant;
use super::real::Value;
use super::series::BLOCK as SERIES_BLOCK;

/// External inputs at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive<T> {
    /// Screw input speed ω_in, rad/s.
    pub omega_in: T,
    /// External load F_a on the nut (positive towards −x), N.
    pub load: T,
    /// 1 inside the metric window, 0 outside (weights the window quadratures).
    pub window: T,
}

/// Quantities the right-hand side computes anyway, reported for metrics and probes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Aux<T> {
    /// Total LuGre friction Σ_i F_L,i, N.
    pub friction: T,
    /// Input torque T_S = K1 φ + c1 (ω_in − ω_S), N·m.
    pub input_torque: T,
    /// Σ_i f_SR,i, N.
    pub force_sr: T,
    /// Σ_i f_RN,i, N.
    pub force_rn: T,
    /// Largest flank penetration at the screw–roller interface, max_i (|z_SR,i| − min_j c), m
    /// (negative while every flank is open).
    pub penetration_sr: T,
    /// Largest flank penetration at the roller–nut interface, m.
    pub penetration_rn: T,
    /// Net input power P_in, W.
    pub power_in: T,
}

/// Sorted clearances of roller `i` at interface `k` (0 = SR, 1 = RN): `Plant::clearances_of`
/// for any [`Value`].
#[inline(always)]
fn block<T>(p: &Plant<T>, k: usize, i: usize) -> &[T] {
    let start = p.clearance_index().block(k, i);
    &p.clearances[start..start + p.threads]
}

/// The series data of roller `i` at interface `k` (`Plant::series`).
#[inline(always)]
fn series<T>(p: &Plant<T>, k: usize, i: usize) -> &[T] {
    let b = p.clearance_index().block(k, i) / p.threads;
    &p.series[b * SERIES_BLOCK..(b + 1) * SERIES_BLOCK]
}

/// Evaluates dy = f(y) for the drive `d` and returns the auxiliary outputs (the flank sums of
/// [`Leading`], as every scalar path forms them).
#[inline(always)]
pub fn rhs<T: Value>(p: &Plant<T>, d: &Drive<T>, y: &[T], dy: &mut [T]) -> Aux<T> {
    rhs_with::<T, Leading>(p, d, y, dy)
}

/// [`rhs`] with the flank sums of `F` (the lane engines use the kernel's, `contact::Every`, the
/// f32 ones through `series::Engaged`).
#[inline(always)]
pub fn rhs_with<T: Value, F: FlankSums>(
    p: &Plant<T>,
    d: &Drive<T>,
    y: &[T],
    dy: &mut [T],
) -> Aux<T> {
    let l = p.layout;
    let n = l.rollers;
    let zero = T::zero();
    let phi = y[0];
    let omega = y[1];
    let x_s = y[2];
    let v_s = y[3];
    let v_n = y[l.v_n()];

    let slip = d.omega_in - omega;
    let torque_in = p.k1 * phi + p.c1 * slip;
    let v_r = p.slide_lever * omega;
    let mu = stribeck(p.mu_c, p.mu_s, p.v_s, v_r);

    let mut sum_f_sr = zero;
    let mut sum_f_rn = zero;
    let mut sum_fl = zero;
    let mut sum_fn = zero;
    let mut pen_sr = T::neg_infinity();
    let mut pen_rn = T::neg_infinity();
    let mut p_flank = zero;
    let mut p_lugre = zero;
    for i in 0..n {
        let z_sr = y[l.z_sr(i)];
        let z_rn = y[l.z_rn(i)];
        let v_ri = y[l.v_r(i)];
        let zd_sr = v_ri - v_s - p.a * omega;
        let zd_rn = v_n - v_ri;
        let (c_sr, c_rn) = (block(p, 0, i), block(p, 1, i));
        let sr = F::sum(p.k_sr, p.c_sr, z_sr, zd_sr, c_sr, series(p, 0, i));
        let rn = F::sum(p.k_rn, p.c_rn, z_rn, zd_rn, c_rn, series(p, 1, i));
        pen_sr = pen_sr.max(z_sr.abs() - c_sr[0]);
        pen_rn = pen_rn.max(z_rn.abs() - c_rn[0]);

        let fn_sr = sr.magnitude * p.inv_cos_sr;
        let fn_rn = rn.magnitude * p.inv_cos_rn;
        let beta = y[l.beta(i)];
        let g = fn_sr.max(p.fn_min) * mu;
        let (beta_dot, f_l) = lugre(p.k0, p.k1_lugre, p.k2_lugre, g, v_r, beta);

        dy[l.z_sr(i)] = zd_sr;
        dy[l.z_rn(i)] = zd_rn;
        dy[l.v_r(i)] = (rn.force - sr.force) * p.inv_m_r;
        dy[l.beta(i)] = beta_dot;

        sum_f_sr += sr.force;
        sum_f_rn += rn.force;
        sum_fl += f_l;
        sum_fn += fn_sr + fn_rn;
        p_flank += zd_sr * (sr.force - sr.elastic) + zd_rn * (rn.force - rn.elastic);
        p_lugre += f_l * v_r - p.k0 * beta * beta_dot;
    }
    let t_rr = rolling_torque(p.mu_r, p.rho_roll, p.omega_eps, sum_fn, omega);

    dy[0] = slip;
    dy[1] = (torque_in + p.a * sum_f_sr - p.slide_lever * sum_fl - t_rr) * p.inv_j_eq;
    dy[2] = v_s;
    dy[3] = (sum_f_sr - p.k2 * x_s - p.c2 * v_s) * p.inv_m_s;
    dy[l.v_n()] = (-sum_f_rn - d.load) * p.inv_m_n;

    let power_in = torque_in * d.omega_in - d.load * v_n;
    let power_diss = p.c1 * slip * slip + p.c2 * v_s * v_s + p_flank + p_lugre + t_rr * omega;
    dy[l.work()] = power_in - power_diss;
    dy[l.abs_work()] = power_in.abs();
    dy[l.q_velocity()] = d.window * v_n;
    dy[l.q_friction()] = d.window * sum_fl;
    dy[l.q_torque()] = d.window * torque_in;

    Aux {
        friction: sum_fl,
        input_torque: torque_in,
        force_sr: sum_f_sr,
        force_rn: sum_f_rn,
        penetration_sr: pen_sr,
        penetration_rn: pen_rn,
        power_in,
    }
}

/// Stored energy E (docs/model.md §7): kinetic, shaft springs, flanks and bristles, J.
pub fn energy<T: Value>(p: &Plant<T>, y: &[T]) -> T {
    let l = p.layout;
    let half = T::c(0.5);
    let mut e = half * p.j_eq * y[1] * y[1]
        + half * p.m_s * y[3] * y[3]
        + half * p.m_n * y[l.v_n()] * y[l.v_n()]
        + half * p.k1 * y[0] * y[0]
        + half * p.k2 * y[2] * y[2];
    for i in 0..l.rollers {
        let v = y[l.v_r(i)];
        let b = y[l.beta(i)];
        e += half * p.m_r * v * v + half * p.k0 * b * b;
        e += interface_energy(p.k_sr, y[l.z_sr(i)], block(p, 0, i));
        e += interface_energy(p.k_rn, y[l.z_rn(i)], block(p, 1, i));
    }
    e
}

/// Nut displacement x_N = x_S + z_SR,1 + z_RN,1 + a (θ_in − φ), m (docs/model.md §6).
/// Inlined, so that the lane engines build it for their instruction set.
#[inline(always)]
pub fn nut_displacement<T: Value>(p: &Plant<T>, y: &[T], theta_in: T) -> T {
    let l = p.layout;
    y[2] + y[l.z_sr(0)] + y[l.z_rn(0)] + p.a * (theta_in - y[0])
}
