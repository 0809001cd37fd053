//! The mechanism prepared for integration in precision `T`: derived constants as the state
//! equations use them, and the clearances sorted per (interface, roller).

use super::clearance::Clearances;
use super::derived::Derived;
use super::layout::{ClearanceIndex, Layout};
use super::params::Params;
use super::real::Real;
use crate::error::{PrsmError, Result};
use std::ops::Deref;

/// Declares [`PlantConstants`] from one list of fields, with the (name, byte offset) table the
/// GPU side flattens into the WGSL `Instance` (src/gpu/layout.rs).
macro_rules! plant_constants {
    ($( $(#[doc = $d:literal])* $f:ident ),* $(,)?) => {
        /// The scalar constants of the right-hand side (docs/model.md §4–§6) in precision `T`.
        /// `#[repr(C)]` with every member a `T`: the GPU's `GpuInstance` embeds the f32 one as
        /// its first member, and the WGSL `Instance` generated from it lists the same members.
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct PlantConstants<T> {
            $( $(#[doc = $d])* pub $f: T, )*
        }

        impl PlantConstants<f32> {
            /// (member name, byte offset) of every field, in declaration order.
            pub const MEMBERS: &'static [(&'static str, usize)] =
                &[ $( (stringify!($f), std::mem::offset_of!(PlantConstants<f32>, $f)), )* ];
        }
    };
}

plant_constants! {
    /// a, m/rad.
    a,
    /// K1, N·m/rad.
    k1,
    /// c1, N·m·s/rad.
    c1,
    /// K2, N/m.
    k2,
    /// c2, N·s/m.
    c2,
    /// 1 / J_eq, 1/(kg·m²).
    inv_j_eq,
    /// 1 / m_S, 1/kg.
    inv_m_s,
    /// 1 / m_R, 1/kg.
    inv_m_r,
    /// 1 / m_N, 1/kg.
    inv_m_n,
    /// K_SR, N/m^1.5.
    k_sr,
    /// K_RN, N/m^1.5.
    k_rn,
    /// c_SR, N·s/m.
    c_sr,
    /// c_RN, N·s/m.
    c_rn,
    /// 1 / (cos β cos λ_S).
    inv_cos_sr,
    /// 1 / (cos β cos λ_R).
    inv_cos_rn,
    /// s d_S / 2, m/rad.
    slide_lever,
    /// μ_c.
    mu_c,
    /// μ_s.
    mu_s,
    /// v_s, m/s.
    v_s,
    /// k0, N/m.
    k0,
    /// k1 (LuGre), N·s/m.
    k1_lugre,
    /// k2 (LuGre), N·s/m.
    k2_lugre,
    /// F_n,min, N.
    fn_min,
    /// μ_r.
    mu_r,
    /// ρ_roll, m.
    rho_roll,
    /// ω_ε, rad/s.
    omega_eps,
    /// J_eq, kg·m² (energy).
    j_eq,
    /// m_S, kg (energy).
    m_s,
    /// m_R, kg (energy).
    m_r,
    /// m_N, kg (energy).
    m_n,
}

/// The mechanism prepared for the right-hand side in precision `T`: the scalar constants
/// (reached through `Deref`, so `p.k1` reads `p.constants.k1`) and the clearance table.
#[derive(Debug, Clone)]
pub struct Plant<T> {
    /// State layout.
    pub layout: Layout,
    /// Threads per roller and interface n.
    pub threads: usize,
    /// The scalar constants.
    pub constants: PlantConstants<T>,
    /// Clearances `[interface][roller][thread]`, m, ascending within each (interface, roller).
    pub clearances: Vec<T>,
    /// Per (interface, roller) block of [`Plant::clearances`], in its order: the series of its
    /// fully engaged flank sums ([`super::series::block`], `series::BLOCK` values each).
    pub series: Vec<T>,
}

impl<T> Deref for Plant<T> {
    type Target = PlantConstants<T>;
    fn deref(&self) -> &PlantConstants<T> {
        &self.constants
    }
}

impl<T> Plant<T> {
    /// Where each roller's and interface's clearances sit in [`Plant::clearances`].
    #[inline(always)]
    pub fn clearance_index(&self) -> ClearanceIndex {
        ClearanceIndex::new(self.layout.rollers, self.threads)
    }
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
        let series: Vec<f64> = clearances
            .chunks(d.threads)
            .flat_map(|c| super::series::block(c, |v| T::c(v).f64()))
            .collect();
        let t = T::c;
        Ok(Plant {
            layout: Layout::new(d.rollers),
            threads: d.threads,
            constants: PlantConstants {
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
            },
            clearances: clearances.into_iter().map(t).collect(),
            series: series.into_iter().map(t).collect(),
        })
    }

    /// Sorted clearances of roller `i` at interface `k` (0 = SR, 1 = RN).
    #[inline(always)]
    pub fn clearances_of(&self, k: usize, i: usize) -> &[T] {
        let start = self.clearance_index().block(k, i);
        &self.clearances[start..start + self.threads]
    }

    /// Smallest clearance of roller `i` at interface `k`, m.
    #[inline(always)]
    pub fn min_clearance(&self, k: usize, i: usize) -> T {
        self.clearances[self.clearance_index().block(k, i)]
    }
}
