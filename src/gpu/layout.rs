//! Structs that cross to the GPU, `#[repr(C)]` and Pod with explicit padding.
//! Kept in sync with `shaders/model.wgsl` (`Dispatch`, `Instance`, `Tracker`, the state layout);
//! `tests/gpu_layout.rs` parses the WGSL with naga and checks every size and offset.

use crate::model::Layout;
use bytemuck::{Pod, Zeroable};

macro_rules! gpu_struct {
    ($(#[doc = $sd:literal])* $name:ident = $wgsl:literal { $( $(#[doc = $d:literal])* $f:ident : $t:ty ),* $(,)? }) => {
        $(#[doc = $sd])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
        pub struct $name {
            $( $(#[doc = $d])* pub $f: $t, )*
        }
        impl $name {
            /// Name of the twin struct in the WGSL.
            pub const WGSL_NAME: &'static str = $wgsl;
            /// (member name, byte offset) of every field, in declaration order.
            pub const MEMBERS: &'static [(&'static str, usize)] =
                &[ $( (stringify!($f), std::mem::offset_of!($name, $f)), )* ];
        }
    };
}

gpu_struct! {
    /// One dispatch's constants (WGSL `Dispatch`, a uniform). Kept in sync with shaders/model.wgsl.
    GpuDispatch = "Dispatch" {
        /// Instances in the batch.
        count: u32,
        /// Steps each live instance advances in this dispatch.
        chunk: u32,
        /// Padding.
        _pad0: u32,
        /// Padding.
        _pad1: u32,
    }
}

gpu_struct! {
    /// Per-instance constants: the f32 [`crate::model::Plant`] plus scenario and grid
    /// (WGSL `Instance`). Kept in sync with shaders/model.wgsl.
    GpuInstance = "Instance" {
        /// a, m/rad.
        a: f32,
        /// K1, N·m/rad.
        k1: f32,
        /// c1, N·m·s/rad.
        c1: f32,
        /// K2, N/m.
        k2: f32,
        /// c2, N·s/m.
        c2: f32,
        /// 1/J_eq, 1/(kg·m²).
        inv_j_eq: f32,
        /// 1/m_S, 1/kg.
        inv_m_s: f32,
        /// 1/m_R, 1/kg.
        inv_m_r: f32,
        /// 1/m_N, 1/kg.
        inv_m_n: f32,
        /// K_SR, N/m^1.5.
        k_sr: f32,
        /// K_RN, N/m^1.5.
        k_rn: f32,
        /// c_SR, N·s/m.
        c_sr: f32,
        /// c_RN, N·s/m.
        c_rn: f32,
        /// 1/(cos β cos λ_S).
        inv_cos_sr: f32,
        /// 1/(cos β cos λ_R).
        inv_cos_rn: f32,
        /// s d_S/2, m/rad.
        slide_lever: f32,
        /// μ_c.
        mu_c: f32,
        /// μ_s.
        mu_s: f32,
        /// v_s, m/s.
        v_s: f32,
        /// k0, N/m.
        k0: f32,
        /// k1 (LuGre), N·s/m.
        k1_lugre: f32,
        /// k2 (LuGre), N·s/m.
        k2_lugre: f32,
        /// F_n,min, N.
        fn_min: f32,
        /// μ_r.
        mu_r: f32,
        /// ρ_roll, m.
        rho_roll: f32,
        /// ω_ε, rad/s.
        omega_eps: f32,
        /// J_eq, kg·m².
        j_eq: f32,
        /// m_S, kg.
        m_s: f32,
        /// m_R, kg.
        m_r: f32,
        /// m_N, kg.
        m_n: f32,
        /// Step dt, s.
        dt: f32,
        /// Speed: ω_0, rad/s.
        omega0: f32,
        /// Speed: ramp duration, s.
        ramp_time: f32,
        /// Speed: constant load; harmonic: amplitude F_0, N.
        load: f32,
        /// Rollers N.
        rollers: u32,
        /// Threads n.
        threads: u32,
        /// 0 speed, 1 harmonic.
        scenario: u32,
        /// 0 step, 1 ramp.
        profile: u32,
        /// Steps of the run.
        steps: u32,
        /// First step of the metric window.
        window_start: u32,
        /// Last step of the metric window.
        window_end: u32,
        /// Steps per load period (harmonic).
        period_steps: u32,
        /// Probe samples S.
        probe_samples: u32,
        /// steps / (S − 1).
        probe_q: u32,
        /// steps mod (S − 1).
        probe_r: u32,
        /// Bit c set: channel `Channel::ALL[c]` is written.
        probe_mask: u32,
        /// First f32 of the instance's probe block.
        probe_offset: u32,
        /// Channels written per sample (popcount of the mask).
        probe_channels: u32,
        /// Padding.
        _pad0: u32,
        /// Padding.
        _pad1: u32,
    }
}

gpu_struct! {
    /// Per-instance running trackers (WGSL `Tracker`), the kernel's `Observer`.
    /// Kept in sync with shaders/model.wgsl.
    GpuTracker = "Tracker" {
        /// Next step index to take.
        step: u32,
        /// 0 running, 1 done, 2 non-finite.
        status: u32,
        /// Next probe sample index.
        next_probe: u32,
        /// Step of the next probe sample (u32::MAX: none).
        next_probe_step: u32,
        /// Steps taken when the run ended.
        steps_done: u32,
        /// Padding.
        _pad0: u32,
        /// Padding.
        _pad1: u32,
        /// Padding.
        _pad2: u32,
        /// Window minimum of x_N, m.
        x_min: f32,
        /// Window maximum of x_N, m.
        x_max: f32,
        /// Largest SR penetration in the window, m.
        pen_sr_window: f32,
        /// Largest RN penetration in the window, m.
        pen_rn_window: f32,
        /// Largest SR penetration over the run, m.
        pen_sr_all: f32,
        /// Largest RN penetration over the run, m.
        pen_rn_all: f32,
        /// Largest Σ F_L, N.
        friction_max: f32,
        /// E(0), J (set by the CPU; the energy-residual probe channel uses it).
        e0: f32,
        /// Padding.
        _pad6: f32,
        /// Padding.
        _pad3: f32,
        /// Padding.
        _pad4: f32,
        /// Padding.
        _pad5: f32,
    }
}

/// Tracker status codes (WGSL `STATUS_*`).
pub mod status {
    /// Still stepping.
    pub const RUNNING: u32 = 0;
    /// Finished, last point observed.
    pub const DONE: u32 = 1;
    /// Stopped on a non-finite state.
    pub const NONFINITE: u32 = 2;
    /// A dispatch was cut short by the driver's loop limit (the runner retries shorter).
    pub const LOOP_LIMIT: u32 = 3;
}

impl GpuTracker {
    /// A tracker at step 0 with the Observer's initial values (±inf) and E(0) = `e0`.
    pub fn start(next_probe_step: u32, e0: f32) -> Self {
        GpuTracker {
            next_probe_step,
            e0,
            x_min: f32::INFINITY,
            x_max: f32::NEG_INFINITY,
            pen_sr_window: f32::NEG_INFINITY,
            pen_rn_window: f32::NEG_INFINITY,
            pen_sr_all: f32::NEG_INFINITY,
            pen_rn_all: f32::NEG_INFINITY,
            friction_max: f32::NEG_INFINITY,
            ..Default::default()
        }
    }
}

/// The kernel's state layout for a roller stride `r` (WGSL `NS`, `i_zsr`, …): docs/model.md §3 order
/// with every roller block `r` wide, then W, A and the window quadratures.
/// Kept in sync with shaders/model.wgsl.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KernelLayout {
    /// Roller stride R.
    pub r: usize,
}

impl KernelLayout {
    /// Entries of the kernel state, 5 + 4R + 5.
    pub const fn len(&self) -> usize {
        5 + 4 * self.r + 5
    }
    /// Always false.
    pub const fn is_empty(&self) -> bool {
        false
    }
    /// Kernel index of entry `k` of an instance state with layout `l` (l.rollers ≤ r).
    pub fn index_of(&self, l: Layout, k: usize) -> usize {
        let n = l.rollers;
        let r = self.r;
        match k {
            0..=3 => k,
            k if k < 4 + n => k,
            k if k < 4 + 2 * n => 4 + r + (k - 4 - n),
            k if k < 4 + 3 * n => 4 + 2 * r + (k - 4 - 2 * n),
            k if k == 4 + 3 * n => 4 + 3 * r,
            k if k < 5 + 4 * n => 5 + 3 * r + (k - 5 - 3 * n),
            k => 5 + 4 * r + (k - l.physical()),
        }
    }
}
