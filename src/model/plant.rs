//! The mechanism prepared for integration in precision `T`: derived constants as the state
//! equations use them, and the clearances sorted per (interface, roller).

use super::clearance::Clearances;
use super::derived::Derived;
use super::layout::Layout;
use super::params::Params;
use super::real::Real;
use crate::error::{PrsmError, Result};

/// Constants of the right-hand side (docs/model.md §4–§6) in precision `T`.
/// The GPU's `Plant` struct in `shaders/model.wgsl` carries the same fields.
#[derive(Debug, Clone)]
pub struct Plant<T> {
    /// State layout.
    pub layout: Layout,
    /// Threads per roller and interface n.
    pub threads: usize,
    /// a, m/rad.
    pub a: T,
    /// K1, N·m/rad.
    pub k1: T,
    /// c1, N·m·s/rad.
    pub c1: T,
    /// K2, N/m.
    pub k2: T,
    /// c2, N·s/m.
    pub c2: T,
    /// 1 / J_eq, 1/(kg·m²).
    pub inv_j_eq: T,
    /// 1 / m_S, 1/kg.
    pub inv_m_s: T,
    /// 1 / m_R, 1/kg.
    pub inv_m_r: T,
    /// 1 / m_N, 1/kg.
    pub inv_m_n: T,
    /// K_SR, N/m^1.5.
    pub k_sr: T,
    /// K_RN, N/m^1.5.
    pub k_rn: T,
    /// c_SR, N·s/m.
    pub c_sr: T,
    /// c_RN, N·s/m.
    pub c_rn: T,
    /// 1 / (cos β cos λ_S).
    pub inv_cos_sr: T,
    /// 1 / (cos β cos λ_R).
    pub inv_cos_rn: T,
    /// s d_S / 2, m/rad.
    pub slide_lever: T,
    /// μ_c.
    pub mu_c: T,
    /// μ_s.
    pub mu_s: T,
    /// v_s, m/s.
    pub v_s: T,
    /// k0, N/m.
    pub k0: T,
    /// k1 (LuGre), N·s/m.
    pub k1_lugre: T,
    /// k2 (LuGre), N·s/m.
    pub k2_lugre: T,
    /// F_n,min, N.
    pub fn_min: T,
    /// μ_r.
    pub mu_r: T,
    /// ρ_roll, m.
    pub rho_roll: T,
    /// ω_ε, rad/s.
    pub omega_eps: T,
    /// J_eq, kg·m² (energy).
    pub j_eq: T,
    /// m_S, kg (energy).
    pub m_s: T,
    /// m_R, kg (energy).
    pub m_r: T,
    /// m_N, kg (energy).
    pub m_n: T,
    /// Clearances `[interface][roller][thread]`, m, ascending within each (interface, roller).
    pub clearances: Vec<T>,
}

impl<T: Real> Plant<T> {
    /// Prepares `d` with the clearance table `c` (whose shape must match the model).
    pub fn new(p: &Params, d: &Derived, c: &Clearances) -> Result<Self> {
        if c.rollers != d.rollers || c.threads != d.threads {
            return Err(PrsmError::Clearances {
                path: "(clearance table)".into(),
                message: format!(
                    "shape {} rollers x {} threads does not match the model's {} x {}",
                    c.rollers, c.threads, d.rollers, d.threads
                ),
            });
        }
        let mut clearances: Vec<f64> = c.values.clone();
        for block in clearances.chunks_mut(d.threads) {
            block.sort_by(f64::total_cmp);
        }
        let t = T::c;
        Ok(Plant {
            layout: Layout::new(d.rollers),
            threads: d.threads,
            a: t(d.a),
            k1: t(d.k1),
            c1: t(d.c1),
            k2: t(d.k2),
            c2: t(d.c2),
            inv_j_eq: t(1.0 / d.j_eq),
            inv_m_s: t(1.0 / d.m_s),
            inv_m_r: t(1.0 / d.m_r),
            inv_m_n: t(1.0 / d.m_n),
            k_sr: t(d.k_sr),
            k_rn: t(d.k_rn),
            c_sr: t(p.damping_sr),
            c_rn: t(p.damping_rn),
            inv_cos_sr: t(1.0 / d.cos_sr),
            inv_cos_rn: t(1.0 / d.cos_rn),
            slide_lever: t(d.slide_lever),
            mu_c: t(p.friction_coulomb),
            mu_s: t(p.friction_static),
            v_s: t(p.stribeck_velocity),
            k0: t(p.bristle_stiffness),
            k1_lugre: t(p.bristle_damping),
            k2_lugre: t(p.viscous_friction),
            fn_min: t(p.normal_force_floor),
            mu_r: t(p.rolling_friction),
            rho_roll: t(d.rho_roll),
            omega_eps: t(p.rolling_sign_eps),
            j_eq: t(d.j_eq),
            m_s: t(d.m_s),
            m_r: t(d.m_r),
            m_n: t(d.m_n),
            clearances: clearances.into_iter().map(t).collect(),
        })
    }

    /// Sorted clearances of roller `i` at interface `k` (0 = SR, 1 = RN).
    #[inline(always)]
    pub fn clearances_of(&self, k: usize, i: usize) -> &[T] {
        let start = (k * self.layout.rollers + i) * self.threads;
        &self.clearances[start..start + self.threads]
    }

    /// Smallest clearance of roller `i` at interface `k`, m.
    #[inline(always)]
    pub fn min_clearance(&self, k: usize, i: usize) -> T {
        self.clearances[(k * self.layout.rollers + i) * self.threads]
    }
}
