//! Friction (docs/model.md §5): the LuGre element at each screw–roller contact and rolling resistance.

use super::real::Value;

/// Stribeck coefficient μ_c + (μ_s − μ_c) exp(−(v/v_s)²).
#[inline(always)]
pub fn stribeck<T: Value>(mu_c: T, mu_s: T, v_s: T, v: T) -> T {
    let r = v / v_s;
    mu_c + (mu_s - mu_c) * (-(r * r)).exp()
}

/// LuGre rates for sliding velocity `v` (m/s), bristle deflection `beta` (m) and level `g` (N):
/// returns (β̇ = v − k0 |v| β / g, F = k0 β + k1 β̇ + k2 v).
#[inline(always)]
pub fn lugre<T: Value>(k0: T, k1: T, k2: T, g: T, v: T, beta: T) -> (T, T) {
    let beta_dot = v - k0 * v.abs() * beta / g;
    (beta_dot, k0 * beta + k1 * beta_dot + k2 * v)
}

/// Rolling-resistance torque μ_r F_n ρ_roll tanh(ω/ω_ε) for a total normal force `fn_total`, N·m.
#[inline(always)]
pub fn rolling_torque<T: Value>(mu_r: T, rho_roll: T, omega_eps: T, fn_total: T, omega: T) -> T {
    mu_r * fn_total * rho_roll * (omega / omega_eps).tanh()
}
